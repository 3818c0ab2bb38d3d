"""Flying real autopilots over MAVLink, and simulated aircraft that speak it (ch. 7).

- :class:`MavlinkPlant` (:mod:`.plant`): N ArduPlane (GUIDED) or PX4 (OFFBOARD) aircraft
  behind the :class:`~flowfleet.groundstation.plants.base.Plant` seam: discovery by system id,
  pre-flight checks (:mod:`.preflight`), telemetry decoding (:mod:`.convert`, pymap3d),
  bank streaming with SET_ATTITUDE_TARGET, the safety layer, the tlog;
- :func:`fly` (:mod:`.flight`): a ground-station scenario flown on them, published like any
  run (``flowfleet fly``);
- :class:`SimulatedVehicle` (:mod:`.vehicle`): any one-vehicle plant behind a MAVLink
  endpoint that behaves like ArduPlane (``flowfleet vehicle``);
- :mod:`.protocol`: connection strings, checked frame decoding, modes, tlogs.

The submodules import pymavlink; they are loaded on first use.
"""

from __future__ import annotations

import importlib
from typing import Any

__all__ = ["MavlinkPlant", "MavlinkLink", "FlySettings", "fly", "fly_result",
           "SimulatedVehicle", "VehicleSettings", "FrameReader", "Tlog", "StatusTable"]

_WHERE = {"MavlinkPlant": "plant", "MavlinkLink": "plant", "FlySettings": "preflight",
          "fly": "flight", "fly_result": "flight", "SimulatedVehicle": "vehicle",
          "VehicleSettings": "vehicle", "FrameReader": "protocol", "Tlog": "protocol",
          "StatusTable": "status"}


def __getattr__(name: str) -> Any:
    if name in _WHERE:
        return getattr(importlib.import_module(f".{_WHERE[name]}", __name__), name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
