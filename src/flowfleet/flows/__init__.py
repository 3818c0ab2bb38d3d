"""Flowfield models and their construction from scenario tables.

Every flow maps complex positions ``r`` (any shape) and a time ``t`` to the
flow velocity and its analytic derivatives (:class:`FlowSample`), as needed by
the flow rate (2.10). :func:`flow_from_config` builds any flow from a
TOML-style table such as ``{kind = "rotating", eta0 = 0.5, Omega = -0.01}``
and is the inverse of :meth:`Flow.to_config`.
"""

from __future__ import annotations

import difflib
import math
from collections.abc import Callable, Mapping
from typing import Any

import numpy as np

from ..errors import ConfigError
from .base import Flow, FlowSample, SumFlow
from .basis import (
    Basis,
    BasisFlow,
    CosineBasis,
    IndexedCosineBasis,
    SinCosBasis,
    random_cosine_flow,
)
from .periodic import PeriodicFlow
from .uniform import RotatingFlow, TimeVaryingUniformFlow, UniformFlow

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
    "BASES",
    "basis_from_config",
    "flow_from_config",
]

#: Flow classes by their ``kind`` (the ``kind`` key of a ``[flow]`` table).
from .drifting import DriftingBasisFlow  # noqa: E402  (needs basis_from_config below)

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
    )
}

#: Basis classes by their ``kind`` (the ``kind`` key of a ``flow.basis`` table).
BASES: dict[str, type[Basis]] = {
    cls.kind: cls for cls in (SinCosBasis, CosineBasis, IndexedCosineBasis)
}

_REQUIRED = object()


# --------------------------------------------------------------------------- helpers


def _check_table(value: Any, field: str) -> Mapping[str, Any]:
    if not isinstance(value, Mapping):
        raise ConfigError(field, f"must be a table (mapping), got {value!r}")
    return value


def _check_keys(table: Mapping[str, Any], allowed: tuple[str, ...], field: str) -> None:
    for key in table:
        if key not in allowed:
            close = difflib.get_close_matches(str(key), allowed, n=1)
            hint = f" (did you mean {close[0]!r}?)" if close else ""
            raise ConfigError(
                f"{field}.{key}",
                f"unknown key {key!r}{hint}; allowed keys are {', '.join(allowed)}",
            )


def _real(table: Mapping[str, Any], key: str, field: str, default: Any = _REQUIRED) -> float:
    name = f"{field}.{key}"
    if key not in table:
        if default is _REQUIRED:
            raise ConfigError(name, "is required (a finite real number)")
        return float(default)
    value = table[key]
    if isinstance(value, bool) or not isinstance(value, int | float | np.integer | np.floating):
        raise ConfigError(name, f"must be a finite real number, got {value!r}")
    out = float(value)
    if not math.isfinite(out):
        raise ConfigError(name, f"must be a finite real number, got {out!r}")
    return out


def _integer(table: Mapping[str, Any], key: str, field: str, default: Any = _REQUIRED) -> int:
    name = f"{field}.{key}"
    if key not in table:
        if default is _REQUIRED:
            raise ConfigError(name, "is required (an integer)")
        return int(default)
    value = table[key]
    if isinstance(value, bool) or not isinstance(value, int | np.integer):
        raise ConfigError(name, f"must be an integer, got {value!r}")
    return int(value)


def _number_or_pair(value: Any, name: str) -> complex:
    if isinstance(value, list | tuple):
        if len(value) != 2:
            raise ConfigError(name, f"must be a number or a [re, im] pair, got {value!r}")
        parts = []
        for part in value:
            if isinstance(part, bool) or not isinstance(
                part, int | float | np.integer | np.floating
            ):
                raise ConfigError(name, f"[re, im] entries must be real numbers, got {value!r}")
            parts.append(float(part))
        re, im = parts
    elif isinstance(value, bool) or not isinstance(value, int | float | np.integer | np.floating):
        raise ConfigError(name, f"must be a number or a [re, im] pair, got {value!r}")
    else:
        re, im = float(value), 0.0
    if not (math.isfinite(re) and math.isfinite(im)):
        raise ConfigError(name, f"must be finite, got {value!r}")
    return complex(re, im)


def _build(field: str, factory: Callable[..., Any], *args: Any, **kwargs: Any) -> Any:
    """Call a constructor; re-issue its ``ConfigError`` on ``flow...`` under ``field``."""
    try:
        return factory(*args, **kwargs)
    except ConfigError as err:
        if field != "flow" and (err.field == "flow" or err.field.startswith("flow.")):
            raise type(err)(field + err.field[len("flow") :], err.message) from None
        raise


# --------------------------------------------------------------------------- parsers


def _parse_uniform(table: Mapping[str, Any], field: str) -> Flow:
    _check_keys(table, ("kind", "value"), field)
    if "value" not in table:
        raise ConfigError(f"{field}.value", "is required (a number or a [re, im] pair)")
    return _build(field, UniformFlow, _number_or_pair(table["value"], f"{field}.value"))


def _parse_time_varying(table: Mapping[str, Any], field: str) -> Flow:
    params = TimeVaryingUniformFlow.PARAMS
    _check_keys(table, ("kind", *params), field)
    values = {p: _real(table, p, field, _REQUIRED if p == "eta0" else 0.0) for p in params}
    eta0 = values.pop("eta0")
    return _build(field, TimeVaryingUniformFlow, eta0, **values)


def _parse_rotating(table: Mapping[str, Any], field: str) -> Flow:
    _check_keys(table, ("kind", "eta0", "Omega", "xi0"), field)
    return _build(
        field,
        RotatingFlow,
        _real(table, "eta0", field),
        _real(table, "Omega", field),
        _real(table, "xi0", field, 0.0),
    )


def _parse_periodic(table: Mapping[str, Any], field: str) -> Flow:
    _check_keys(table, ("kind", *PeriodicFlow.PARAMS), field)
    defaults = {"amplitude": 0.75, "time_freq": 10.0, "space_freq": 1.0, "phase": 10.0}
    return _build(
        field, PeriodicFlow, **{p: _real(table, p, field, d) for p, d in defaults.items()}
    )


def _parse_sum(table: Mapping[str, Any], field: str) -> Flow:
    _check_keys(table, ("kind", "parts"), field)
    parts = table.get("parts")
    if not isinstance(parts, list | tuple) or not parts:
        raise ConfigError(
            f"{field}.parts", f"must be a non-empty list of flow tables, got {parts!r}"
        )
    return SumFlow([flow_from_config(p, f"{field}.parts[{i}]") for i, p in enumerate(parts)])


def _parse_basis_table(value: Any, field: str) -> Basis:
    table = _check_table(value, field)
    kind = table.get("kind")
    if kind == "sincos":
        _check_keys(table, ("kind",), field)
        return SinCosBasis()
    if kind == "cosine":
        _check_keys(table, ("kind", "X", "Y", "n_x", "n_y"), field)
        return _build(
            field[: -len(".basis")],
            CosineBasis,
            _real(table, "X", field),
            _real(table, "Y", field),
            _integer(table, "n_x", field),
            _integer(table, "n_y", field),
        )
    if kind == "cosine_indexed":
        _check_keys(table, ("kind", "X", "Y", "indices"), field)
        if "indices" not in table:
            raise ConfigError(f"{field}.indices", "is required (a list of [j, k] pairs)")
        return IndexedCosineBasis(_real(table, "X", field), _real(table, "Y", field),
                                  table["indices"], field=field)
    raise ConfigError(
        f"{field}.kind", f"unknown basis kind {kind!r}; known kinds are {', '.join(BASES)}"
    )


def basis_from_config(value: Any, field: str = "basis") -> Basis:
    """A basis from its table, ``{kind = "sincos"}`` or ``{kind = "cosine", X, Y, n_x, n_y}``."""
    return _parse_basis_table(value, field)


def _parse_basis_flow(table: Mapping[str, Any], field: str) -> Flow:
    _check_keys(table, ("kind", "basis", "coefficients", "random"), field)
    if "basis" not in table:
        raise ConfigError(
            f"{field}.basis", 'is required, e.g. {kind = "sincos"} or {kind = "cosine", ...}'
        )
    basis = _parse_basis_table(table["basis"], f"{field}.basis")
    has_coef, has_random = "coefficients" in table, "random" in table
    if has_coef == has_random:
        raise ConfigError(
            f"{field}.coefficients",
            "give exactly one of 'coefficients' (a list) and 'random' (a table)",
        )
    if has_random:
        rfield = f"{field}.random"
        if not isinstance(basis, CosineBasis):
            raise ConfigError(rfield, "a random flow needs a cosine basis (basis.kind = 'cosine')")
        rtable = _check_table(table["random"], rfield)
        _check_keys(rtable, ("seed", "max_speed", "decay"), rfield)
        seed = _integer(rtable, "seed", rfield)
        if seed < 0:
            raise ConfigError(f"{rfield}.seed", f"must be an integer >= 0, got {seed}")
        return _build(
            field,
            random_cosine_flow,
            basis.X,
            basis.Y,
            basis.n_x,
            basis.n_y,
            _real(rtable, "max_speed", rfield),
            np.random.default_rng(seed),
            _real(rtable, "decay", rfield, 1.0),
        )
    coef = table["coefficients"]
    cfield = f"{field}.coefficients"
    if not isinstance(coef, list | tuple):
        raise ConfigError(cfield, f"must be a list of numbers or [re, im] pairs, got {coef!r}")
    values = [_number_or_pair(v, f"{cfield}[{i}]") for i, v in enumerate(coef)]
    return _build(field, BasisFlow, basis, np.array(values, dtype=np.complex128))


_PARSERS: dict[str, Callable[[Mapping[str, Any], str], Flow]] = {
    "uniform": _parse_uniform,
    "time_varying_uniform": _parse_time_varying,
    "rotating": _parse_rotating,
    "periodic": _parse_periodic,
    "sum": _parse_sum,
    "basis": _parse_basis_flow,
}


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
    table = _check_table(table, field)
    if "kind" not in table:
        raise ConfigError(f"{field}.kind", f"is required; known kinds are {', '.join(FLOWS)}")
    kind = table["kind"]
    if not isinstance(kind, str) or kind not in FLOWS:
        raise ConfigError(
            f"{field}.kind", f"unknown flow kind {kind!r}; known kinds are {', '.join(FLOWS)}"
        )
    parser = _PARSERS.get(kind)
    if parser is None:  # a kind registered in FLOWS by another module
        from_config = getattr(FLOWS[kind], "from_config", None)
        if from_config is None:
            raise ConfigError(f"{field}.kind", f"flow kind {kind!r} cannot be built from a table")
        return from_config(table, field)
    return parser(table, field)
