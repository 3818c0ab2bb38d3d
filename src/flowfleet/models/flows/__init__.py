"""Flowfield models and their construction from scenario tables.

Every flow maps complex positions ``r`` (any shape) and a time ``t`` to the
flow velocity and its analytic derivatives (:class:`FlowSample`), as needed by
the flow rate (2.10). :data:`FLOWS` names each flow class by the ``kind`` of its table;
:func:`flowfleet.config.tables.flow_from_config` builds any flow from such a table and is
the inverse of :meth:`Flow.to_config`.
"""

from __future__ import annotations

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
]

#: Flow classes by their ``kind`` (the ``kind`` key of a ``[flow]`` table).
from flowfleet.models.flows.drifting import DriftingBasisFlow  # noqa: E402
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
