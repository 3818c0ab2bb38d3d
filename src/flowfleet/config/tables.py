"""Domain objects rebuilt from their scenario tables: flows, bases and the coupling graph.

The inverse of the objects' ``to_config``: a table (as in a scenario file, or as a result
Dataset records it in ``scenario_json``) is validated by the schema and built into the
object the domain code takes. Errors name the table's field in TOML terms.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

from flowfleet.config.schema import parse_basis, parse_control_graph, parse_flow
from flowfleet.config.schema.control import graph_arguments
from flowfleet.models.flows import Basis, Flow
from flowfleet.models.graphs import Coupling, coupling_of_kind

__all__ = ["basis_from_config", "coupling_from_config", "flow_from_config"]


def basis_from_config(value: Any, field: str = "basis") -> Basis:
    """A basis from its table, ``{kind = "sincos"}`` or ``{kind = "cosine", X, Y, n_x, n_y}``.

    The table is validated by :func:`flowfleet.config.schema.parse_basis`; a bad one raises
    :class:`~flowfleet.core.errors.ConfigError` naming the key under ``field``.
    """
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
    return parse_flow(table, field).build()


def coupling_from_config(spec: str | Mapping[str, Any], n_vehicles: int,
                         field: str = "control.graph") -> Coupling:
    """Build the coupling from a scenario's ``graph`` entry.

    ``"all"`` (default) is the O(N) projection (3.3); ``"ring"``, ``"complete"`` or a
    table ``{kind = "ring" | "circulant" | "complete" | "edges", ...}`` gives a graph
    Laplacian. The entry is validated by :func:`flowfleet.config.schema.parse_control_graph`;
    a graph that is not connected (or, if directed, not balanced) is refused by
    :class:`GraphCoupling` unless ``allow_disconnected``.
    """
    graph = parse_control_graph(spec, field)
    return coupling_of_kind(n_vehicles=n_vehicles, field=field, **graph_arguments(graph))
