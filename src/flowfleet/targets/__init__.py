"""Encircling moving targets (dissertation ch. 6).

The formation is flown in the target's non-rotating frame B (§6.1), where the target's
motion is the equivalent flow f' = f_I - v_O (:class:`TargetFrameFlow`), so every law and
observer of chapters 3-4 applies there unchanged.

* :mod:`.motions` -- constant velocity, shuttling (6.16), constant-rate turn, tracks;
* :mod:`.tracks` -- GPS tracks (GPX with gpxpy, CSV) -> local East-North (pymap3d);
* :mod:`.frames` -- the target-frame flow, frame transforms and (6.9)-(6.15);
* :mod:`.feasibility` -- Lemma 2 (3.38) in the accelerating frame, smallest radii;
* :mod:`.tracker` -- the target from range and bearing only (beyond the dissertation);
* :mod:`.control` -- time-splay about a track target (beyond the dissertation);

The ``[target]`` table is built by :mod:`flowfleet.config.targets`; the target metrics
and both frames in a result are :mod:`flowfleet.results.targets` and
:mod:`flowfleet.results.target_frames`. The names below are imported from their modules on
first use (:mod:`flowfleet.core.lazy`): reading a track does not load SciPy.
"""

from typing import TYPE_CHECKING

from flowfleet.core.lazy import lazy_exports

if TYPE_CHECKING:
    from flowfleet.targets.feasibility import (
        max_turn_rate_for_motion,
        max_turn_rate_moving_target,
        moving_target_turn_rate_bound,
        required_turn_rate_on_circle,
        smallest_radius_for_motion,
        smallest_radius_moving_target,
        target_feasibility,
    )
    from flowfleet.targets.frames import (
        TargetFrameFlow,
        equivalent_flow,
        relative_course_rate,
        relative_speed_rate,
        relative_speed_rate_from_steering,
        relative_velocity,
        to_inertial_frame,
        to_target_frame,
    )
    from flowfleet.targets.motions import (
        ConstantVelocityMotion,
        ShuttleMotion,
        TargetMotion,
        TrackMotion,
        TurnMotion,
        shuttle_acceleration,
        shuttle_position,
        shuttle_velocity,
    )
    from flowfleet.targets.tracks import (
        GpsTrack,
        LocalTrack,
        load_track_motion,
        read_csv,
        read_gpx,
        read_track,
    )

__all__ = [
    "TargetMotion",
    "ConstantVelocityMotion",
    "ShuttleMotion",
    "TurnMotion",
    "TrackMotion",
    "shuttle_acceleration",
    "shuttle_velocity",
    "shuttle_position",
    "GpsTrack",
    "LocalTrack",
    "read_gpx",
    "read_csv",
    "read_track",
    "load_track_motion",
    "TargetFrameFlow",
    "to_target_frame",
    "to_inertial_frame",
    "equivalent_flow",
    "relative_velocity",
    "relative_speed_rate",
    "relative_course_rate",
    "relative_speed_rate_from_steering",
    "required_turn_rate_on_circle",
    "max_turn_rate_moving_target",
    "moving_target_turn_rate_bound",
    "max_turn_rate_for_motion",
    "smallest_radius_moving_target",
    "smallest_radius_for_motion",
    "target_feasibility",
]

__getattr__, __dir__ = lazy_exports(__name__, {
    ".feasibility": ["max_turn_rate_for_motion", "max_turn_rate_moving_target",
                     "moving_target_turn_rate_bound", "required_turn_rate_on_circle",
                     "smallest_radius_for_motion", "smallest_radius_moving_target",
                     "target_feasibility"],
    ".frames": ["TargetFrameFlow", "equivalent_flow", "relative_course_rate",
                "relative_speed_rate", "relative_speed_rate_from_steering", "relative_velocity",
                "to_inertial_frame", "to_target_frame"],
    ".motions": ["ConstantVelocityMotion", "ShuttleMotion", "TargetMotion", "TrackMotion",
                 "TurnMotion", "shuttle_acceleration", "shuttle_position", "shuttle_velocity"],
    ".tracks": ["GpsTrack", "LocalTrack", "load_track_motion", "read_csv", "read_gpx",
                "read_track"],
})
