"""From a scenario's ``[target]`` table to the target motion and the target-frame flow.

The simulator runs in the target's frame B (§6.1): the scenario's ``[flow]`` is the real
wind or current in the inertial frame, and :func:`target_frame_flow` turns it into the
equivalent flow the vehicles see about the target. Tracks are read once per file and
parameters (a small cache keyed on the file's path and SHA-256, which the scenario
records as ``target.sha256``).
"""

from __future__ import annotations

import hashlib
import math
from collections.abc import Iterator, Mapping
from contextlib import contextmanager
from pathlib import Path
from typing import TYPE_CHECKING, Any

from flowfleet.core.errors import ConfigError
from flowfleet.models.flows import Flow
from flowfleet.targets.motions import TargetMotion, TrackMotion, check_target_speed
from flowfleet.targets.tracks import (
    BUNDLED_TRACKS,
    LocalTrack,
    bundled_track_path,
    read_track,
    to_local,
    track_matches_digest,
)

if TYPE_CHECKING:
    from numpy.typing import NDArray

    from flowfleet.config.schema import ScenarioConfig
    from flowfleet.config.schema.target import TrackTarget
    from flowfleet.models.graphs import Coupling
    from flowfleet.targets.control import PiecewiseTimeSplayController
    from flowfleet.targets.frames import TargetFrameFlow
    from flowfleet.targets.tracker import RangeBearingTracker

__all__ = ["motion_from_config", "local_track", "target_frame_flow", "track_file",
           "track_digest", "length_unit", "with_track", "target_attributes",
           "tracker_from_config", "track_timesplay_controller", "relabelled"]

_LOCAL: dict[tuple, LocalTrack] = {}
_MOTION: dict[tuple, TrackMotion] = {}


@contextmanager
def relabelled(paths: Mapping[str, str]) -> Iterator[None]:
    """Report a domain object's :class:`ConfigError` under the scenario's TOML path.

    Domain code names its own parameter (``ConfigError("fix_rate", ...)``); inside this
    block an error whose field is a key of ``paths`` is raised again, of the same class
    and with the same message, under ``paths[field]`` (``"target.fix_rate"``). Other
    errors pass unchanged.
    """
    try:
        yield
    except ConfigError as err:
        if err.field not in paths:
            raise
        raise type(err)(paths[err.field], err.message) from None


def track_file(name: str) -> Path:
    """The file of a ``track`` value: a bundled track's path, else the path as given.

    A relative path resolves against the working directory.
    """
    return bundled_track_path(name) if name in BUNDLED_TRACKS else Path(name)


def track_digest(path: Path) -> str:
    """SHA-256 of a track file ("" if it cannot be read); recorded as ``target.sha256``."""
    try:
        return hashlib.sha256(path.read_bytes()).hexdigest()
    except OSError:
        return ""


def length_unit(target: TrackTarget, fleet_speed: float) -> float:
    """Metres per length unit of a track target: vehicle_speed (m/s) / fleet.speed."""
    return target.length_unit(fleet_speed)


def _file_key(target: TrackTarget) -> tuple:
    path = track_file(target.track)
    try:
        where = str(path.resolve())
    except OSError:
        where = str(path)
    return (where, target.sha256)


def local_track(target: TrackTarget) -> LocalTrack:
    """The track of a ``kind = "track"`` target in metres about its first fix, outliers dropped.

    Read once per file content (SHA-256) and reading parameters; a file that no longer has
    the SHA-256 the scenario records is refused.
    """
    key = (*_file_key(target), target.max_speed, target.fix_rate)
    if key not in _LOCAL:  # read the file, then check that it is the one the scenario names
        path = track_file(target.track)
        local = to_local(read_track(target.track, target.fix_rate), target.max_speed)
        for key_, message in track_matches_digest(target.sha256, track_digest(path)):
            raise ConfigError(f"target.{key_}", message)
        _LOCAL.clear()  # one track at a time is plenty
        _LOCAL[key] = local
    return _LOCAL[key]


def motion_from_config(target: Any, fleet_speed: float = 1.0
                       ) -> tuple[TargetMotion, LocalTrack | None]:
    """The motion of a validated ``[target]`` table, and the track in metres for tracks.

    Refuses (``ConfigError``, exit status 2) a target as fast as the vehicles,
    ``|v_O| >= v0`` (the moderate flow (2.4) in frame B), naming the time and speed.
    """
    if target.kind != "track":
        motion = target.build(fleet_speed)
        check_target_speed(motion, fleet_speed, field=f"target.{target.speed_key}")
        return motion, None
    local = local_track(target)
    unit = target.length_unit(fleet_speed)
    smoothing = target.smoothing_time
    key = (*_file_key(target), target.max_speed, target.fix_rate, unit, target.velocity,
           smoothing)
    if key not in _MOTION:
        positions = (local.east + 1j * local.north) / unit
        motion = TrackMotion(local.time, positions, target.velocity,
                             None if smoothing == "gcv" else smoothing, name=target.track)
        _MOTION.clear()
        _MOTION[key] = motion
    motion = _MOTION[key]
    check_target_speed(motion, fleet_speed, "m/s", unit, field="target.track")
    return motion, local


def target_frame_flow(cfg: ScenarioConfig, wind: Flow) -> TargetFrameFlow:
    """The equivalent flow of frame B for a scenario with a ``[target]`` table (§6.1)."""
    from flowfleet.targets.frames import TargetFrameFlow  # the flows' compiled kernels

    if cfg.target is None:
        raise ConfigError("target", "the scenario has no [target] table")
    motion, _ = motion_from_config(cfg.target, cfg.fleet.speed)
    return TargetFrameFlow(motion, wind)


def tracker_from_config(cfg: ScenarioConfig, flow: TargetFrameFlow) -> RangeBearingTracker:
    """The range-bearing tracker of ``[target.tracker]`` (beyond the dissertation).

    The schema has checked its conditions (a steady uniform wind, the RK4 integrator,
    no ``[estimation]`` beside it: :mod:`flowfleet.config.schema.conditions`).
    """
    from flowfleet.targets.tracker import RangeBearingTracker  # the estimators' base class

    t = cfg.target.tracker
    return RangeBearingTracker(flow, t.range_sigma, t.bearing_sigma, t.acceleration_noise,
                               t.interval, t.initial_velocity_sigma)


def track_timesplay_controller(cfg: ScenarioConfig, flow: TargetFrameFlow,
                               coupling: Coupling, informed: NDArray | None
                               ) -> PiecewiseTimeSplayController:
    """The time-splay controller of ``[control]`` about a piecewise-constant track target.

    Refuses, on ``control.law``, a law without a time-phase and a scenario whose vehicles
    estimate the target (``[estimation]`` or ``[target.tracker]``): the segment
    velocities are the known GPS ones.
    """
    from flowfleet.laws import splay_gains
    from flowfleet.targets.control import PiecewiseTimeSplayController

    c = cfg.control
    if "timesplay" not in c.law:
        raise ConfigError("control.law", f"law {c.law!r} does not use a time-phase")
    if cfg.estimation is not None or (cfg.target is not None and cfg.target.tracker is not None):
        raise ConfigError("control.law", "time-splay about a track target uses the known "
                                         "segment velocities (GPS on the target): the "
                                         "time-phase (3.19) of an estimated flow is not "
                                         "implemented; remove the estimator or use "
                                         "law = 'prescribed_center'")
    gains = splay_gains(cfg.fleet.n_vehicles, c.phase_gain, c.harmonics)
    with relabelled({"flow": "target.velocity"}):
        return PiecewiseTimeSplayController(c.omega0, c.gain, coupling, flow=flow,
                                            phase_gains=gains, v0=cfg.fleet.speed,
                                            center=c.center, informed=informed)


def with_track(cfg: ScenarioConfig, track: str, fix_rate: float | None = None,
               whole_track: bool = True) -> ScenarioConfig:
    """Copy of a track scenario flying another track (``flowfleet run fig6.5 --track my.gpx``).

    Parameters
    ----------
    cfg : ScenarioConfig
        A scenario whose ``[target]`` has ``kind = "track"``.
    track : str
        Path of a .gpx/.csv file (relative to the working directory), or a bundled
        track's name; recorded as given, with its SHA-256.
    fix_rate : float, optional
        Fixes per second for a track without timestamps.
    whole_track : bool
        Set ``simulation.t_final`` to the track's duration (rounded down to a multiple of
        ``simulation.sample_dt``), so the run covers the whole track.
    """
    if cfg.target is None or cfg.target.kind != "track":
        raise ConfigError("--track", f"scenario {cfg.name!r} has no track target ([target] "
                                     "kind = 'track'); --track applies to e.g. fig6.5")
    new = cfg.with_values({"target.track": str(track), "target.fix_rate": fix_rate})
    if whole_track:
        motion, _ = motion_from_config(new.target, new.fleet.speed)
        sim = new.simulation
        step = sim.sample_dt if sim.sample_dt is not None else sim.dt
        every = max(1, round(step / sim.dt))
        t_final = math.floor(motion.horizon() / (every * sim.dt) + 1e-9) * every * sim.dt
        if t_final <= 0:
            raise ConfigError("--track", f"the track lasts {motion.horizon():.6g} s, shorter "
                                         f"than one sample (simulation.sample_dt = {step:g} s)")
        new = new.with_value("simulation.t_final", float(t_final))
    return new


def target_attributes(cfg: ScenarioConfig) -> dict[str, Any]:
    """Provenance of the target for result attributes (track as given and its SHA-256)."""
    out: dict[str, Any] = {}
    if cfg.target is not None and cfg.target.kind == "track":
        out["target_track"] = str(cfg.target.track)
        out["target_track_sha256"] = cfg.target.sha256 or ""
    return out
