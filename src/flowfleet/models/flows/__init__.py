"""Flowfield models and their construction from scenario tables.

Every flow maps complex positions ``r`` (any shape) and a time ``t`` to the
flow velocity and its analytic derivatives (:class:`FlowSample`), as needed by
the flow rate (2.10). :func:`flow_from_config` builds any flow from a
TOML-style table such as ``{kind = "rotating", eta0 = 0.5, Omega = -0.01}``
and is the inverse of :meth:`Flow.to_config`.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

from flowfleet.models.flows.base import Flow, FlowSample, SumFlow
from flowfleet.models.flows.basis import (
    Basis,
    BasisFlow,
    CosineBasis,
    IndexedCosineBasis,
    SinCosBasis,
    random_cosine_flow,
)
from flowfleet.models.flows.periodic import PeriodicFlow
from flowfleet.models.flows.uniform import RotatingFlow, TimeVaryingUniformFlow, UniformFlow

__all__ = [
    "FlowSample",
    "Flow",
    "SumFlow",
    "UniformFlow",
    "TimeVaryingUniformFlow",
    "RotatingFlow",
    "PeriodicFlow",
    "Basis",
    "SinCosBasis",
    "CosineBasis",
    "IndexedCosineBasis",
    "BasisFlow",
    "random_cosine_flow",
    "FLOWS",
    "DriftingBasisFlow",
    "GustFlow",
    "BASES",
    "basis_from_config",
    "flow_from_config",
]

#: Flow classes by their ``kind`` (the ``kind`` key of a ``[flow]`` table).
from flowfleet.models.flows.drifting import DriftingBasisFlow  # noqa: E402  (needs basis_from_config below)
from flowfleet.models.flows.gusts import GustFlow  # noqa: E402

FLOWS: dict[str, type[Flow]] = {
    cls.kind: cls
    for cls in (
        UniformFlow,
        TimeVaryingUniformFlow,
        RotatingFlow,
        PeriodicFlow,
        BasisFlow,
        SumFlow,
        DriftingBasisFlow,
        GustFlow,
    )
}

#: Basis classes by their ``kind`` (the ``kind`` key of a ``flow.basis`` table).
BASES: dict[str, type[Basis]] = {
    cls.kind: cls for cls in (SinCosBasis, CosineBasis, IndexedCosineBasis)
}


def basis_from_config(value: Any, field: str = "basis") -> Basis:
    """A basis from its table, ``{kind = "sincos"}`` or ``{kind = "cosine", X, Y, n_x, n_y}``.

    The table is validated by :func:`flowfleet.config.schema.parse_basis`; a bad one raises
    :class:`~flowfleet.core.errors.ConfigError` naming the key under ``field``.
    """
    from flowfleet.config.schema import parse_basis

    return parse_basis(value, field).build()


def flow_from_config(table: Mapping[str, Any], field: str = "flow") -> Flow:
    """Build a flow from a TOML-style table; inverse of :meth:`Flow.to_config`.

    Parameters
    ----------
    table : mapping
        Must contain ``kind`` (a key of :data:`FLOWS`) and only that kind's
        parameters, e.g. ``{kind = "rotating", eta0 = 0.5, Omega = -0.01}``,
        ``{kind = "uniform", value = [0.3, 0.1]}``,
        ``{kind = "sum", parts = [{...}, {...}]}``,
        ``{kind = "basis", basis = {kind = "cosine", X = 50, Y = 50, n_x = 3, n_y = 3},
        random = {seed = 3, max_speed = 0.5}}``.
    field : str, optional
        Dotted name of the table, used in error messages. Default ``"flow"``.

    Returns
    -------
    Flow

    Raises
    ------
    ConfigError
        Unknown kind or key, missing or non-finite parameter, wrong coefficient
        count; the error names the offending field (e.g. ``flow.parts[1].eta0``).
    """
    from flowfleet.config.schema import parse_flow

    return parse_flow(table, field).build()
