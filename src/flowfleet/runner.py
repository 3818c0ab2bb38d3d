"""Run a scenario end to end: config -> simulation -> Dataset -> metrics and figures on disk.

Nothing is written until the simulation has finished; each file is written to a
temporary name and renamed when complete, so a failed run leaves no file that looks
like a result.
"""

from __future__ import annotations

import json
import os
import shutil
import tempfile
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import xarray as xr

from .build import build_simulation
from .config import ScenarioConfig
from .errors import ConfigError
from .metrics import compute_metrics
from .results import publish_file, save_dataset, to_dataset
from .simulation import Trajectory, simulate

__all__ = ["RunResult", "run", "run_scenario", "check_output_dir", "RESULT_FILES"]

#: Files whose presence marks a directory as holding a result.
RESULT_FILES = ("result.nc", "metrics.json")


@dataclass
class RunResult:
    """What a run produced: the Dataset, its metrics and the files written."""

    dataset: xr.Dataset
    metrics: dict[str, Any]
    files: list[Path] = field(default_factory=list)
    #: Finished files made during the run (e.g. a flight's tlog), published with it.
    attachments: list[Path] = field(default_factory=list)


def run(cfg: ScenarioConfig, *, progress: bool = False,
        on_sample: Callable[[Trajectory], None] | None = None) -> RunResult:
    """Simulate a validated scenario in memory (no files).

    ``on_sample`` is passed to :func:`~flowfleet.simulation.simulate` (called with the
    trajectory so far after each recorded sample, e.g. by the live page); for a
    ground-station scenario to :func:`~flowfleet.groundstation.run_groundstation` (called
    with a :class:`~flowfleet.live.LoopSamples`).
    """
    if getattr(cfg, "loop", None) is not None:  # ch. 7: the ground-station loop
        from .groundstation import run_groundstation

        ds = run_groundstation(cfg, progress=progress, on_sample=on_sample)
        return RunResult(ds, compute_metrics(ds))
    model, r0, th0, settings, verdict = build_simulation(cfg)
    bar = None
    callback = None
    if progress:
        from tqdm import tqdm

        bar = tqdm(total=settings.t_final, unit="s(sim)", desc=cfg.name, leave=False,
                   mininterval=0.5, disable=None)  # disable=None: no bar when not a terminal

        def callback(t: float) -> None:
            bar.update(min(t, settings.t_final) - bar.n)

    try:
        traj = simulate(model, r0, th0, settings, callback, on_sample)
    finally:
        if bar is not None:
            bar.close()
    params = None
    if model.estimator is not None:
        params = model.estimator.to_config()
        lemma8 = getattr(model.estimator, "lemma8", None)
        constants = lemma8(cfg.estimation.epsilon) if lemma8 is not None else None
        if constants is not None:
            params.update({f"lemma8_{k}": v for k, v in constants.items()})
    ds = to_dataset(traj, cfg, verdict, params)
    if cfg.target is not None:  # ch. 6: the inertial frame and the target's track as well
        from .targets.dataset import add_target_frames

        tracker = params if cfg.target.tracker is not None else None
        ds = add_target_frames(ds, model.flow, cfg, tracker)
    return RunResult(ds, compute_metrics(ds))


def check_output_dir(out: Path, force: bool) -> None:
    """Refuse an output directory that already holds a result, unless ``force``."""
    if out.exists() and not out.is_dir():
        raise ConfigError("--out", f"{out} exists and is not a directory")
    parent = out
    while not parent.exists() and parent != parent.parent:
        parent = parent.parent
    if not parent.is_dir() or not os.access(parent, os.W_OK | os.X_OK):
        raise ConfigError("--out", f"{out} cannot be created: {parent} is not a writable "
                                   "directory")
    existing = [name for name in RESULT_FILES if (out / name).exists()]
    if existing and not force:
        raise ConfigError("--out", f"{out} already holds a result ({', '.join(existing)}); "
                                   "choose another folder or pass --force to overwrite")


def _write_json(data: dict, path: Path) -> None:
    with path.open("w") as fh:
        json.dump(data, fh, indent=2, sort_keys=True, allow_nan=False, default=lambda o: None)
        fh.write("\n")


def _clean(obj: Any) -> Any:
    """Replace NaN/inf by None so the JSON is strict."""
    if isinstance(obj, dict):
        return {k: _clean(v) for k, v in obj.items()}
    if isinstance(obj, list | tuple):
        return [_clean(v) for v in obj]
    if isinstance(obj, float) and (obj != obj or obj in (float("inf"), float("-inf"))):
        return None
    return obj


def run_scenario(cfg: ScenarioConfig, out: str | Path | None = None, *, force: bool = False,
                 progress: bool = False, figures: bool = True, view: bool = False,
                 on_sample: Callable[[Trajectory], None] | None = None,
                 runner: Callable[[ScenarioConfig], RunResult] | None = None) -> RunResult:
    """Run a scenario and, if ``out`` is given, write ``result.nc``, ``metrics.json`` and PNGs.

    Parameters
    ----------
    cfg : ScenarioConfig
        Validated scenario (see :func:`flowfleet.scenarios.load_scenario`).
    out : path, optional
        Output folder; refused if it already holds a result unless ``force``.
    force : bool
        Overwrite an existing result.
    progress : bool
        Show a progress bar.
    figures : bool
        Also draw the scenario's figures.
    view : bool
        Also write the interactive page ``view.html`` (:mod:`flowfleet.plotting.viewer`).
    on_sample : callable, optional
        Called after each recorded sample with the trajectory so far (see :func:`run`).
    runner : callable, optional
        Produces the result instead of :func:`run` (``flowfleet fly``: real aircraft);
        its :attr:`RunResult.attachments` are published with the result.
    """
    out_path = Path(out) if out is not None else None
    if out_path is not None:
        check_output_dir(out_path, force)
    result = (run(cfg, progress=progress, on_sample=on_sample) if runner is None
              else runner(cfg))
    if out_path is None:
        return result
    out_path.mkdir(parents=True, exist_ok=True)
    # Everything is written into a staging folder first and moved into place only when all
    # of it exists, result.nc last of all: an interrupted write leaves no partial result.
    staging = Path(tempfile.mkdtemp(prefix=".partial-", dir=out_path))
    try:
        names = []
        for path in result.attachments:  # copied: the original survives a failed publish
            shutil.copy2(path, staging / path.name)
            names.append(path.name)
        if figures:
            from .plotting import scenario_figures

            names.extend(p.name for p in scenario_figures(result.dataset, staging))
        if view:
            from .plotting.viewer import write_view

            names.append(write_view(result.dataset, staging / "view.html").path.name)
        result.metrics["files"] = sorted(names + list(RESULT_FILES))
        _write_json(_clean(result.metrics), staging / "metrics.json")
        save_dataset(result.dataset, staging / "result.nc")
        _remove_previous(out_path)
        for name in names + ["metrics.json", "result.nc"]:
            publish_file(staging / name, out_path / name)
            result.files.append(out_path / name)
    finally:
        shutil.rmtree(staging, ignore_errors=True)
    return result


def _remove_previous(out: Path) -> None:
    """Before overwriting (``force``), remove the files the previous run listed as its own."""
    old = out / "metrics.json"
    if not old.exists():
        return
    try:
        files = json.loads(old.read_text()).get("files", [])
    except (OSError, ValueError):
        files = []
    for name in [*files, "view.html"]:  # and a page `flowfleet view` drew of the old result
        if isinstance(name, str) and "/" not in name and not name.startswith("."):
            (out / name).unlink(missing_ok=True)
