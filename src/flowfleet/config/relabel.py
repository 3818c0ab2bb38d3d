"""Domain errors reported under the scenario's TOML keys.

Domain code names its own parameter and condition (``ConfigError("path", ...)`` from
:class:`~flowfleet.engines.model.SimulationSettings`, ``"fix_rate"`` from a track reader);
the code that built the domain object from a scenario knows which key of which table that
parameter came from, and relabels the error with :func:`relabelled`. The message stays as
the domain wrote it.
"""

from __future__ import annotations

from collections.abc import Iterator, Mapping
from contextlib import contextmanager

from flowfleet.core.errors import ConfigError

__all__ = ["relabelled", "SIMULATION_KEYS"]

#: The simulator's parameters (:func:`flowfleet.engines.simulation.simulate`, its settings
#: and the compiled drivers) -> the scenario keys they are read from.
SIMULATION_KEYS: Mapping[str, str] = {
    "path": "simulation.path",
    "method": "simulation.method",
    "control_dt": "simulation.control_dt",
    "sample_dt": "simulation.sample_dt",
    "t_final": "simulation.t_final",
    "replicates": "fleet.runs",
    "r0": "fleet.initial",
    "estimator": "estimation",
    "harmonics": "control.harmonics",
    "models": "batch",
}


@contextmanager
def relabelled(keys: Mapping[str, str]) -> Iterator[None]:
    """Report a domain object's :class:`ConfigError` under the scenario's TOML key.

    Inside this block an error whose field is a key of ``keys`` is raised again, of the
    same class and with the same message, under ``keys[field]`` (``"fix_rate"`` ->
    ``"target.fix_rate"``). Other errors pass unchanged.
    """
    try:
        yield
    except ConfigError as err:
        if err.field not in keys:
            raise
        raise type(err)(keys[err.field], err.message) from None
