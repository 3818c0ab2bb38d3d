"""Batches: runs that differ in parameters as well as seeds, on all cores.

A batch is a list of parameter *points* (dotted TOML path -> number, e.g.
``{"control.gain": 0.1, "control.omega0": 0.05}``) crossed with *replicates* (seeds).
Its runs are point-major: run ``k`` is point ``k // len(replicates)``, replicate
``replicates[k % len(replicates)]``. Replicate j draws every random stream (initial
conditions, measurement noise) from ``SeedSequence(seed, spawn_key=(j,))``
(:mod:`flowfleet.streams`), and every run's parameters are its own, so a (point,
replicate) run gives the same numbers whatever batch it is in and whatever the worker
count: the runs of one point are simulated together, vectorized over replicates, and
the run axis is split across a process pool of ``workers``.

A scenario file says which values to cross in its ``[batch]`` table::

    [batch]
    "control.gain" = [0.05, 0.1, 0.2]
    "control.radius" = [10.0, 20.0]

gives 3 x 2 points (the first list varies slowest), each run ``fleet.runs`` times.
Every point is validated (schema and the build-time conditions of the dissertation:
Lemma 1, Theorems 4-6, Lemmas 4/6) before anything runs. The result Dataset carries
each varied path and ``replicate`` as coordinates on ``run``.
"""

from __future__ import annotations

import itertools
import json
import math
import os
import warnings
from collections.abc import Mapping, Sequence
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass
from multiprocessing import get_context
from typing import Any

import numpy as np
import xarray as xr

from .config import ScenarioConfig
from .errors import ConfigError, FlowfleetError, IntegrationErrorWarning
from .schema.batch import FIXED_PATHS, fixed_path_reason
from .schema.render import ScenarioError

__all__ = ["BatchPoint", "BatchResult", "batch_points", "validate_points", "run_batch",
           "batch_metrics", "batch_summary", "batch_result_metrics", "select_run",
           "scenario_batch", "is_batch", "default_workers", "FIXED_PATHS"]

@dataclass(frozen=True)
class BatchPoint:
    """One parameter point of a batch: dotted TOML path -> value."""

    values: Mapping[str, float | int]


@dataclass(frozen=True)
class BatchResult:
    """What a batch produced.

    Attributes
    ----------
    dataset : xarray.Dataset
        ``time x run x vehicle``; coordinates on ``run``: ``point``, ``replicate`` and
        one per varied path (named by the dotted path).
    metrics : list of dict
        One per run (JSON-able): the varied values, ``point``, ``replicate``,
        ``converged``, ``time_to_converge`` and the scalar error metrics of
        :func:`flowfleet.metrics.compute_metrics`.
    summary : dict
        ``runs``, ``points``, ``replicates``, ``converged_fraction`` and
        ``runs_not_converged`` (each with its run, point values and replicate).
    """

    dataset: xr.Dataset
    metrics: list[dict]
    summary: dict


def batch_points(table: Mapping[str, Sequence[float | int]]) -> list[dict[str, float | int]]:
    """The points of a ``[batch]`` table: its lists crossed, the first varying slowest."""
    paths = list(table)
    return [dict(zip(paths, values, strict=True))
            for values in itertools.product(*(table[p] for p in paths))]


def default_workers() -> int:
    """All cores this process may use (``os.process_cpu_count``, else ``os.cpu_count``)."""
    count = getattr(os, "process_cpu_count", None)
    n = count() if count is not None else None
    if n is None:
        try:
            n = len(os.sched_getaffinity(0))
        except (AttributeError, OSError):
            n = os.cpu_count()
    return max(1, int(n or 1))


def _is_number(value: Any) -> bool:
    return (isinstance(value, int | float | np.integer | np.floating)
            and not isinstance(value, bool | np.bool_))


def _positions(cfg: ScenarioConfig, path: str, value: Any) -> str:
    """``[i]``: where ``value`` sits in the scenario's ``[batch]`` list of ``path``."""
    table = getattr(cfg, "batch", None) or {}
    values = list(table.get(path, ()))
    return f"[{values.index(value)}]" if value in values else ""


def _base(cfg: ScenarioConfig) -> ScenarioConfig:
    """The scenario without its ``[batch]`` table (what every point starts from)."""
    if getattr(cfg, "batch", None) is None:
        return cfg
    return cfg.with_values({"batch": None})


def validate_points(cfg: ScenarioConfig,
                    points: Sequence[Mapping[str, object]]) -> list[ScenarioConfig]:
    """The scenario of every point, each re-validated; every bad point refused at once.

    Each point goes through :meth:`ScenarioConfig.with_values` (the schema) and then the
    build-time conditions of the dissertation (the moderate flow (2.4), Lemma 1 (3.15),
    Theorems 4-6, Lemmas 4/6), as a single run would.

    Parameters
    ----------
    cfg : ScenarioConfig
        The base scenario (its own ``[batch]`` table, if any, is dropped from the points).
    points : sequence of mapping
        Dotted TOML path -> number (or :class:`BatchPoint`).

    Returns
    -------
    list of ScenarioConfig
        One per point, in order.

    Raises
    ------
    ConfigError
        A :class:`~flowfleet.schema.render.ScenarioError` listing every bad point: the
        path and the value's position in ``[batch]``, the point, the condition broken.
    """
    from .build import build_controller, build_estimator, build_flow, check_conditions

    if len(points) == 0:
        raise ConfigError("batch", "a batch needs at least one point")
    base = _base(cfg)
    problems: list[tuple[str, str]] = []
    out: list[ScenarioConfig] = []
    for k, point in enumerate(points):
        values = point.values if isinstance(point, BatchPoint) else point
        if not isinstance(values, Mapping):
            problems.append((f"batch point {k}", f"must be a table path -> number, got "
                                                 f"{values!r}"))
            continue
        bad = False
        for path, value in values.items():
            where = f'batch."{path}"{_positions(cfg, path, value)}'
            reason = fixed_path_reason(str(path))
            if reason is not None:
                problems.append((where, f"{path} cannot vary within one batch: {reason}"))
                bad = True
            elif not _is_number(value) or not math.isfinite(float(value)):
                problems.append((where, f"point {k}: must be a finite number, got {value!r}"))
                bad = True
        if bad:
            continue
        label = ", ".join(f"{p} = {v!r}" for p, v in values.items())
        try:
            one = base.with_values({**values, "fleet.runs": 1})
            flow = build_flow(one)
            if one.target is not None:
                from .targets.scenario import target_frame_flow

                flow = target_frame_flow(one, flow)
            build_controller(one, flow)
            check_conditions(one, flow)
            build_estimator(one, flow)
        except ConfigError as exc:
            for field, message in getattr(exc, "problems", [(exc.field, exc.message)]):
                hits = [p for p in values if field == p or field.startswith(f"{p}.")]
                where = (f'batch."{hits[0]}"{_positions(cfg, hits[0], values[hits[0]])}'
                         if hits else f"batch point {k}")
                problems.append((where, f"point {k} ({label}): {field}: {message}"))
            continue
        out.append(base.with_values(dict(values)))
    if problems:
        raise ScenarioError(problems)
    return out


# --------------------------------------------------------------------------- running


def _groups(n_points: int, replicates: Sequence[int], start: int, stop: int,
            single: bool) -> list[tuple[int, tuple[int, ...], int]]:
    """Runs ``start..stop-1`` as (point, replicates, first run) groups simulated together."""
    reps = list(replicates)
    out: list[tuple[int, tuple[int, ...], int]] = []
    for k in range(start, stop):
        point, rep = divmod(k, len(reps))
        if out and not single and out[-1][0] == point:
            p, rr, first = out[-1]
            out[-1] = (p, rr + (reps[rep],), first)
        else:
            out.append((point, (reps[rep],), k))
    return out


def _run_groups(cfgs: Sequence[ScenarioConfig], groups: Sequence[tuple[int, tuple[int, ...], int]],
                labels: Sequence[str], progress: bool = False) -> list[xr.Dataset]:
    """Simulate each group (one point, some replicates, vectorized over them)."""
    from .build import build_simulation
    from .runner import simulate_dataset

    fused = None if progress or len(groups) < 2 else _compiled_groups(cfgs, groups)
    if fused is not None:
        return fused
    out = []
    for point, reps, first in groups:
        cfg = cfgs[point].with_values({"fleet.runs": len(reps)})
        try:
            ds = simulate_dataset(cfg, prepared=build_simulation(cfg, reps), progress=progress)
        except FlowfleetError as exc:
            runs = f"run {first}" if len(reps) == 1 else f"runs {first}-{first + len(reps) - 1}"
            detail = str(exc)
            if len(reps) > 1:
                detail += (f" ('run i' there is batch run {first} + i, replicate "
                           f"{list(reps)}[i])")
            raise type(exc)(*_error_args(exc, f"batch {runs} (point {point}: "
                                              f"{labels[point]}; replicate"
                                              f"{'s' if len(reps) > 1 else ''} "
                                              f"{', '.join(map(str, reps))}): {detail}"
                                         )) from exc
        out.append(ds)
    return out


def _compiled_groups(cfgs: Sequence[ScenarioConfig],
                     groups: Sequence[tuple[int, tuple[int, ...], int]]) -> list | None:
    """All groups in one call of the compiled loop, with parameter arrays over the run
    axis (:func:`flowfleet.compiled.simulate_groups`); None when they cannot share one
    (then each group runs alone, and a failing run raises its own error)."""
    from . import compiled
    from .build import build_simulation
    from .runner import dataset_of

    prepared = []
    for point, reps, _ in groups:
        cfg = cfgs[point].with_values({"fleet.runs": len(reps)})
        prepared.append((cfg, build_simulation(cfg, reps)))
    settings = prepared[0][1][3]
    if any(p[1][3] != settings for p in prepared):
        return None
    trajs = compiled.simulate_groups(
        [p[1][0] for p in prepared], [len(g[1]) for g in groups],
        np.concatenate([p[1][1] for p in prepared]),
        np.concatenate([p[1][2] for p in prepared]), settings)
    if trajs is None:
        return None
    return [dataset_of(traj, cfg, prep) for traj, (cfg, prep) in
            zip(trajs, prepared, strict=True)]


def _error_args(exc: Exception, message: str) -> tuple:
    """Constructor arguments of ``type(exc)`` carrying ``message``."""
    if isinstance(exc, ConfigError):
        return (exc.field, message)
    return (message,)


def _chunk(cfgs: list[ScenarioConfig], groups: list, labels: list[str]) -> list[xr.Dataset]:
    """A worker's share of the batch (top level, so that a process pool can call it)."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", IntegrationErrorWarning)
        return _run_groups(cfgs, groups, labels)


def _point_attrs(pieces: Sequence[xr.Dataset], point_of: Sequence[int],
                 n_points: int) -> list[dict[str, Any]]:
    """Per point, the scalar attributes that differ from the first point's."""
    first = pieces[0].attrs
    seen: dict[int, dict[str, Any]] = {}
    for ds, point in zip(pieces, point_of, strict=True):
        if point in seen:
            continue
        diff = {}
        for key, value in ds.attrs.items():
            if key in ("created", "wall_time_s", "runs", "scenario_json",
                       "integration_error_estimate", "integration_error_json"):
                continue
            if isinstance(value, np.generic):
                value = value.item()
            if isinstance(value, int | float | str) and first.get(key) != value:
                diff[key] = value
        seen[point] = diff
    return [seen.get(k, {}) for k in range(n_points)]


def run_batch(cfg: ScenarioConfig, points: Sequence[Mapping[str, object]],
              replicates: Sequence[int], *, workers: int = 1,
              progress: bool = False) -> BatchResult:
    """Run every point of a batch ``len(replicates)`` times, split across ``workers``.

    Parameters
    ----------
    cfg : ScenarioConfig
        The base scenario (a simulator scenario of ch. 3-6; its ``[batch]`` is ignored:
        ``points`` says what varies).
    points : sequence of mapping
        Dotted TOML path -> number, one mapping per point (:func:`batch_points`).
    replicates : sequence of int
        Replicate (seed) indices; replicate j draws from ``SeedSequence(cfg.seed,
        spawn_key=(j,))``.
    workers : int
        Processes; 1 runs in this process. Results are identical for every count.
    progress : bool
        Progress bars (in-process runs only).

    Returns
    -------
    BatchResult
        Runs point-major: run k is point ``k // len(replicates)``, replicate
        ``replicates[k % len(replicates)]``.

    Raises
    ------
    ConfigError
        A bad point (all listed, before anything runs), or bad ``replicates``/``workers``.
    DivergenceError, FlowSpeedError
        The error of the first failing run, naming its run, point and replicate.
    """
    from .memory import require_memory, run_memory

    if getattr(cfg, "loop", None) is not None:
        raise ConfigError("batch", "a ground-station scenario ([loop], ch. 7) has no batch "
                                   "axis; a batch runs the simulator of ch. 3-6")
    reps = [int(j) for j in replicates]
    if not reps or any(j < 0 for j in reps) or len(set(reps)) != len(reps):
        raise ConfigError("replicates", f"must be distinct integers >= 0, got {list(replicates)}")
    if isinstance(workers, bool) or not isinstance(workers, int | np.integer) or workers < 1:
        raise ConfigError("--workers", f"must be an integer >= 1, got {workers!r}")
    cfgs = validate_points(cfg, points)
    values = [dict(p.values if isinstance(p, BatchPoint) else p) for p in points]
    one = cfgs[0].memory_estimate()
    require_memory(run_memory(one.samples, len(cfgs) * len(reps), one.vehicles, one.variables,
                              one.extra_bytes // max(cfgs[0].fleet.runs, 1)
                              * len(cfgs) * len(reps)))
    labels = [", ".join(f"{p} = {v!r}" for p, v in pt.items()) or "the scenario"
              for pt in values]
    n_runs = len(cfgs) * len(reps)
    single = cfg.simulation.method == "adaptive"  # an adaptive step couples stacked runs
    workers = int(min(workers, n_runs))
    bounds = np.linspace(0, n_runs, workers + 1).round().astype(int)
    shares = [_groups(len(cfgs), reps, int(a), int(b), single)
              for a, b in zip(bounds[:-1], bounds[1:], strict=True) if b > a]
    if workers == 1:
        pieces = _run_groups(cfgs, shares[0], labels, progress)
    else:
        with ProcessPoolExecutor(max_workers=workers, mp_context=_context()) as pool:
            futures = [pool.submit(_chunk, cfgs, share, labels) for share in shares]
            try:
                results = [f.result() for f in futures]
            except BaseException:
                for f in futures:
                    f.cancel()
                raise
        pieces = [ds for result in results for ds in result]
    groups = [g for share in shares for g in share]
    ds = _assemble(cfg, pieces, groups, values, reps)
    metrics = batch_metrics(ds)
    return BatchResult(ds, metrics, batch_summary(metrics))


def _context():
    """forkserver where there is one (Linux), else spawn: never fork a threaded process."""
    try:
        return get_context("forkserver")
    except ValueError:
        return get_context("spawn")


def _assemble(cfg: ScenarioConfig, pieces: list[xr.Dataset], groups: list,
              values: list[dict], reps: list[int]) -> xr.Dataset:
    """One Dataset of the batch: pieces along ``run``, coordinates of the varied paths."""
    point_of = [g[0] for g in groups]
    attrs_by_point = _point_attrs(pieces, point_of, len(values))
    ds = xr.concat(pieces, dim="run", data_vars="minimal", coords="minimal",
                   compat="override", combine_attrs="override", join="override")
    point = np.repeat(np.arange(len(values)), len(reps))
    ds = ds.assign_coords(run=np.arange(point.size))
    coords: dict[str, Any] = {
        "point": ("run", point, {"long_name": "parameter point of the batch"}),
        "replicate": ("run", np.tile(np.asarray(reps), len(values)),
                      {"long_name": "replicate: seeds SeedSequence(seed, spawn_key=(j,))"}),
    }
    for path in dict.fromkeys(p for pt in values for p in pt):
        column = np.array([pt.get(path, np.nan) for pt in values], dtype=float)
        coords[path] = ("run", column[point], {"long_name": f"{path} of the run"})
    ds = ds.assign_coords(coords)
    first = pieces[0].attrs
    ds.attrs = dict(first)
    for key, value in attrs_by_point[0].items():
        ds.attrs[key] = value
    _merge_integration_error(ds, pieces)
    ds.attrs.update({
        "runs": int(point.size),
        "scenario_json": cfg.to_json(),
        "wall_time_s": float(sum(float(p.attrs.get("wall_time_s", 0.0)) for p in pieces)),
        "batch_json": json.dumps({"points": values, "replicates": reps}, sort_keys=True),
        "batch_point_attrs_json": json.dumps(attrs_by_point, sort_keys=True, default=float),
    })
    return ds


def _merge_integration_error(ds: xr.Dataset, pieces: list[xr.Dataset]) -> None:
    """The batch's step-doubling estimate: the largest run's, whatever the split."""
    if "integration_error" in ds:
        ds.attrs["integration_error_estimate"] = float(np.max(ds["integration_error"].values))
    details = [json.loads(p.attrs["integration_error_json"]) for p in pieces
               if "integration_error_json" in p.attrs]
    if not details:
        return
    merged = dict(details[0])
    comps: dict[str, float] = {}
    for d in details:
        for key, value in (d.get("components") or {}).items():
            comps[key] = max(comps.get(key, -math.inf), float(value))
    if comps:
        merged["components"] = comps
    peaks = [d["max_local"] for d in details if d.get("max_local") is not None]
    if peaks:
        merged["max_local"] = max(peaks)
    ds.attrs["integration_error_json"] = json.dumps(merged, sort_keys=True, default=float)


def _batch_info(ds: xr.Dataset) -> tuple[list[dict], list[int], list[dict]]:
    info = json.loads(ds.attrs["batch_json"])
    return info["points"], info["replicates"], json.loads(ds.attrs["batch_point_attrs_json"])


def select_run(ds: xr.Dataset, run: int) -> xr.Dataset:
    """Run ``run`` of a batch Dataset as a one-run result, with its point's attributes.

    Its metrics and figures are those of that run alone (radius, gains, Lemma 8
    constants of its point). A Dataset that is not a batch is returned as
    ``ds.isel(run=[run])``.
    """
    n = int(ds.sizes["run"])
    if isinstance(run, bool) or not isinstance(run, int | np.integer) or not -n <= run < n:
        raise ConfigError("--run", f"must be a run index 0..{n - 1}, got {run!r}")
    one = ds.isel(run=[int(run)])
    if "batch_json" not in ds.attrs:
        return one
    points, reps, attrs_by_point = _batch_info(ds)
    point = int(ds["point"].values[int(run)])
    one.attrs = {k: v for k, v in ds.attrs.items()
                 if k not in ("batch_json", "batch_point_attrs_json")}
    one.attrs.update(attrs_by_point[0])
    one.attrs.update(attrs_by_point[point])
    one.attrs["runs"] = 1
    if "integration_error" in one:
        one.attrs["integration_error_estimate"] = float(one["integration_error"].values[0])
    return one


_SCALARS = (bool, int, float, str, type(None))


def batch_metrics(ds: xr.Dataset) -> list[dict[str, Any]]:
    """Metrics of every run of a batch Dataset (a pure function of it), one dict per run.

    Each holds the run's varied values, ``run``, ``point``, ``replicate`` and the
    scalar metrics of :func:`flowfleet.metrics.compute_metrics` of that run alone
    (``converged``, ``time_to_converge``, ``final_radius_error``, ...).
    """
    from .metrics import compute_metrics

    points, _, _ = _batch_info(ds)
    out = []
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", IntegrationErrorWarning)
        for k in range(int(ds.sizes["run"])):
            m = compute_metrics(select_run(ds, k))
            point = int(ds["point"].values[k])
            row: dict[str, Any] = dict(points[point])
            row.update({"run": k, "point": point,
                        "replicate": int(ds["replicate"].values[k])})
            for key, value in m.items():
                if key in ("runs", "runs_not_converged", "runs_not_converged_count",
                           "converged_fraction", "wall_time_s", "vehicle_steps_per_s"):
                    continue
                if isinstance(value, _SCALARS):
                    row[key] = value
            warning = (m.get("integration_error") or {}).get("warning")
            if warning:
                row["integration_error_warning"] = warning
            out.append(row)
    return out


def batch_summary(metrics: Sequence[Mapping[str, Any]]) -> dict[str, Any]:
    """Fraction of runs converged and the runs that did not (with point and replicate)."""
    n = len(metrics)
    bad = [m for m in metrics if not m.get("converged")]
    fixed = ("run", "point", "replicate")
    return {
        "runs": n,
        "points": len({m["point"] for m in metrics}),
        "replicates": len({m["replicate"] for m in metrics}),
        "converged_fraction": (n - len(bad)) / n if n else math.nan,
        "runs_not_converged": [
            {"run": m["run"], "point": m["point"], "replicate": m["replicate"],
             "values": {k: v for k, v in m.items() if "." in k and k not in fixed}}
            for m in bad],
    }


def scenario_batch(cfg: ScenarioConfig) -> tuple[list[dict[str, float | int]], list[int]]:
    """The points (its ``[batch]`` crossed; one empty point without) and replicates."""
    table = getattr(cfg, "batch", None)
    return (batch_points(table) if table else [{}]), list(range(cfg.fleet.runs))


def is_batch(ds: xr.Dataset) -> bool:
    """Whether a result Dataset was written by a batch with a ``[batch]`` table."""
    if "batch_json" not in ds.attrs:
        return False
    return any(json.loads(ds.attrs["batch_json"])["points"])


def batch_result_metrics(ds: xr.Dataset) -> dict[str, Any]:
    """``metrics.json`` of a ``[batch]`` result: the summary and one entry per run.

    Keys: ``scenario``, ``law``, ``batch`` (:func:`batch_summary`), ``runs`` (the list
    of :func:`batch_metrics`), ``converged`` (every run), ``converged_fraction``,
    ``wall_time_s`` and ``warnings``. A pure function of the Dataset.
    """
    per_run = batch_metrics(ds)
    summary = batch_summary(per_run)
    return {
        "scenario": ds.attrs.get("scenario", ""),
        "law": ds.attrs.get("law", ""),
        "batch": summary,
        "runs": per_run,
        "converged": not summary["runs_not_converged"],
        "converged_fraction": summary["converged_fraction"],
        "wall_time_s": float(ds.attrs.get("wall_time_s", 0.0)),
        "warnings": sorted({f"run {m['run']}: {w}" for m in per_run
                            for w in ([m["integration_error_warning"]]
                                      if m.get("integration_error_warning") else [])}),
    }
