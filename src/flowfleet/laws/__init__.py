"""Steering laws (pure functions), time-phase tools and controllers for known flows (ch. 3).

The names below are imported from their modules on first use
(:mod:`flowfleet.core.lazy`), so that importing one module of the package does not compile
the others' kernels.
"""

from typing import TYPE_CHECKING

from flowfleet.core.lazy import lazy_exports

if TYPE_CHECKING:
    from flowfleet.laws.controllers import CircularController, Controller, TimeSplayController
    from flowfleet.laws.phase import (
        TimePhase,
        equal_period_curvatures,
        phase_gradient_kernel,
        phase_order_parameters,
        phase_potential,
        phase_potential_gradient,
        phase_potential_kernel,
        rotating_flow_speed,
        splay_gains,
    )
    from flowfleet.laws.steering import (
        circle_centers,
        circular_steering,
        prescribed_center_potential,
        prescribed_center_steering,
        prescribed_timesplay_steering,
        timesplay_steering,
    )

__all__ = [
    "Controller",
    "CircularController",
    "TimeSplayController",
    "circle_centers",
    "circular_steering",
    "prescribed_center_steering",
    "prescribed_center_potential",
    "timesplay_steering",
    "prescribed_timesplay_steering",
    "TimePhase",
    "equal_period_curvatures",
    "rotating_flow_speed",
    "splay_gains",
    "phase_order_parameters",
    "phase_potential",
    "phase_potential_gradient",
    "phase_potential_kernel",
    "phase_gradient_kernel",
]

__getattr__, __dir__ = lazy_exports(__name__, {
    ".controllers": ["CircularController", "Controller", "TimeSplayController"],
    ".phase": ["TimePhase", "equal_period_curvatures", "phase_gradient_kernel",
               "phase_order_parameters", "phase_potential", "phase_potential_gradient",
               "phase_potential_kernel", "rotating_flow_speed", "splay_gains"],
    ".steering": ["circle_centers", "circular_steering", "prescribed_center_potential",
                  "prescribed_center_steering", "prescribed_timesplay_steering",
                  "timesplay_steering"],
})
