"""Aircraft in SI units (dissertation §7.1): airspeed and wind, bank and turn rate, the PID.

- :mod:`.model` — the constant-airspeed particle (7.1)-(7.5), metres and m/s;
- :mod:`.bank` — coordinated turn (7.6)-(7.7) and the bank a circle needs in a wind
  (7.10)-(7.11), with the feasibility check behind ``flowfleet feasibility --airspeed``;
- :mod:`.pid` — the turn-rate PID and bank command (7.8)-(7.9).
"""

from flowfleet.aircraft.bank import (
    bank_feasibility_report,
    bank_from_turn_rate,
    check_bank_feasible,
    max_required_bank,
    max_required_turn_rate,
    min_radius_for_bank,
    turn_rate_from_bank,
)
from flowfleet.aircraft.model import (
    ground_speed,
    ground_speed_from_course,
    ground_speed_from_heading,
    ground_speed_quadratic,
    ground_velocity,
    heading_from_course,
    turn_rate_from_steering,
    wind_from_velocities,
)
from flowfleet.aircraft.pid import (
    PIDGains,
    TurnRatePID,
    commanded_bank,
    packet_interval,
    pid_bank_correction,
    smoothed_error,
)

__all__ = [
    "ground_velocity",
    "ground_speed_from_heading",
    "ground_speed_quadratic",
    "ground_speed_from_course",
    "ground_speed",
    "heading_from_course",
    "wind_from_velocities",
    "turn_rate_from_steering",
    "turn_rate_from_bank",
    "bank_from_turn_rate",
    "max_required_turn_rate",
    "max_required_bank",
    "min_radius_for_bank",
    "check_bank_feasible",
    "bank_feasibility_report",
    "PIDGains",
    "TurnRatePID",
    "smoothed_error",
    "pid_bank_correction",
    "commanded_bank",
    "packet_interval",
]
