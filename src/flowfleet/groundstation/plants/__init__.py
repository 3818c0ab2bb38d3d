"""Vehicles that a ground-station loop steers (ch. 7): one small interface, several backends.

A :class:`~flowfleet.groundstation.plants.base.Plant` is whatever flies: the ch. 2 particle with a
first-order bank response, a JSBSim 6-DOF aircraft with an inner autopilot, or an
autopilot over MAVLink. The ground-station loop sees only :class:`Telemetry` and sends
only bank commands, as the dissertation's ground station did (§7.1, Fig. 7.4).
"""

from __future__ import annotations

from flowfleet.groundstation.plants.base import (
    GRAVITY,
    RELEASE_MODES,
    Plant,
    PlantDefaults,
    Telemetry,
)

__all__ = ["GRAVITY", "Plant", "PlantDefaults", "RELEASE_MODES", "Telemetry"]
