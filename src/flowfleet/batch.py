"""TEMPORARY stand-in for the batch interface (replaced by the real module on merge).

Implements the agreed signatures of ``validate_points`` / ``run_batch`` / ``BatchResult``
naively (one run per point, replicates selected from a larger batch), only so that the
sweep can be developed and tested before the real module lands.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
import xarray as xr

from .config import ScenarioConfig
from .errors import ConfigError


@dataclass(frozen=True)
class BatchPoint:
    values: Mapping[str, float | int]


@dataclass(frozen=True)
class BatchResult:
    dataset: xr.Dataset
    metrics: list[dict]
    summary: dict


def validate_points(cfg: ScenarioConfig,
                    points: Sequence[Mapping[str, object]]) -> list[ScenarioConfig]:
    out, bad = [], []
    for k, point in enumerate(points):
        try:
            out.append(cfg.with_values(dict(point)))
        except ConfigError as exc:
            bad.append(f"point {k} {dict(point)}: {exc}")
    if bad:
        raise ConfigError("batch.points", "; ".join(bad))
    return out


def run_batch(cfg: ScenarioConfig, points: Sequence[Mapping[str, object]],
              replicates: Sequence[int], *, workers: int = 1,
              progress: bool = False) -> BatchResult:
    from .metrics import compute_metrics
    from .runner import run

    reps = [int(j) for j in replicates]
    parts, metrics = [], []
    for point, c in zip(points, validate_points(cfg, points), strict=True):
        c = c.with_values({"fleet.runs": max(reps) + 1})
        ds = run(c).dataset.isel(run=reps)
        ds = ds.assign_coords(run=np.arange(len(reps)))
        for k, j in enumerate(reps):
            m: dict[str, Any] = compute_metrics(ds.isel(run=[k]))
            m = {key: v for key, v in m.items() if isinstance(v, bool | int | float | str)}
            metrics.append({**dict(point), "replicate": j, **m})
        ds = ds.assign_coords(replicate=("run", reps),
                              **{p: ("run", [v] * len(reps)) for p, v in point.items()})
        ds.attrs = {k: v for k, v in ds.attrs.items() if k in ("scenario", "law")}
        parts.append(ds)
    ds = xr.concat(parts, dim="run", combine_attrs="drop_conflicts")
    ds = ds.assign_coords(run=np.arange(ds.sizes["run"]))
    conv = [m["converged"] for m in metrics]
    return BatchResult(ds, metrics, {"converged_fraction": float(np.mean(conv)),
                                     "runs_not_converged": [k for k, c in enumerate(conv)
                                                            if not c]})
