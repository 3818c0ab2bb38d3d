"""Exceptions raised by flowfleet, and the exit status the command line gives each.

Every error says which field or quantity is at fault, which condition of the
dissertation it breaks and what value would be admissible.

Exit status of the ``flowfleet`` command (:data:`EXIT_CODES`):

====  =====================================================================
0     success
2     invalid input: a scenario, option or file is refused before any work
3     a run stopped because the flow became as fast as the vehicles (|f| >= v0)
4     a run diverged: a state, estimate or derived quantity became non-finite,
      or a vehicle ran away from the formation
5     a vehicle was lost mid-run: an aircraft stalled, spun, or hit the ground
130   interrupted (Ctrl-C or SIGTERM); nothing is published
====  =====================================================================

Exit 2 also covers an output folder that cannot be created or written, or that another
run holds locked, and a file read back (``flowfleet plot``/``metrics``) that is not a
flowfleet result or lacks a variable a metric or figure needs.
"""

from __future__ import annotations


class FlowfleetError(Exception):
    """Base class of all flowfleet errors."""

    #: Exit status of the command line for this kind of error.
    exit_code: int = 1


class ConfigError(FlowfleetError, ValueError):
    """A scenario or parameter is invalid.

    Parameters
    ----------
    field : str
        Dotted path of the offending field, e.g. ``"control.gain"``.
    message : str
        What is wrong, including the condition and the admissible value.
    """

    exit_code = 2

    def __init__(self, field: str, message: str) -> None:
        self.field = field
        self.message = message
        super().__init__(f"{field}: {message}")


class FeasibilityError(ConfigError):
    """Parameters break a condition of a lemma or theorem (e.g. Lemma 1, Theorem 4)."""


class FlowSpeedError(FlowfleetError, FloatingPointError):
    """The moderate-flow assumption |f| < v0 of (2.4) is violated during a run."""

    exit_code = 3


class DivergenceError(FlowfleetError, FloatingPointError):
    """A run diverged: a non-finite state, estimate or derived quantity, or a runaway vehicle."""

    exit_code = 4


class VehicleLostError(FlowfleetError):
    """A vehicle left its flight envelope mid-run (stall, spin, ground contact)."""

    exit_code = 5


class IntegrationErrorWarning(UserWarning):
    """A run's integration-error estimate exceeds its tolerance: its numbers may be
    artefacts of the step size (the message suggests a smaller ``simulation.dt``)."""


#: Exit status of the command line by outcome.
EXIT_CODES = {
    "success": 0,
    "invalid input": ConfigError.exit_code,
    "flow as fast as the vehicles": FlowSpeedError.exit_code,
    "diverged": DivergenceError.exit_code,
    "vehicle lost": VehicleLostError.exit_code,
    "interrupted": 130,
}
