"""Exceptions raised by flowfleet.

Every error says which field or quantity is at fault, which condition of the
dissertation it breaks and what value would be admissible.
"""

from __future__ import annotations


class FlowfleetError(Exception):
    """Base class of all flowfleet errors."""


class ConfigError(FlowfleetError, ValueError):
    """A scenario or parameter is invalid.

    Parameters
    ----------
    field : str
        Dotted path of the offending field, e.g. ``"control.gain"``.
    message : str
        What is wrong, including the condition and the admissible value.
    """

    def __init__(self, field: str, message: str) -> None:
        self.field = field
        self.message = message
        super().__init__(f"{field}: {message}")


class FeasibilityError(ConfigError):
    """Parameters break a condition of a lemma or theorem (e.g. Lemma 1, Theorem 4)."""


class FlowSpeedError(FlowfleetError, FloatingPointError):
    """The moderate-flow assumption |f| < v0 of (2.4) is violated during a run."""
