"""Formation metrics computed from a result Dataset (see :mod:`flowfleet.results.dataset`).

Length tolerances are fractions of the radius 1/|omega0|; the splay tolerance is a
fraction of the ideal gap 2 pi / N. Batch results report the worst run.

The chapter-5 metrics (:func:`estimated_flow_field`, :func:`flow_percent_error`,
:func:`coefficient_metrics`) need a run with a basis-function flow estimator, whose
Dataset holds the coefficient estimates ``a_hat_re``, ``a_hat_im``.
"""

from __future__ import annotations

import json
import math
from collections.abc import Mapping
from types import SimpleNamespace
from typing import TYPE_CHECKING, Any

import numpy as np
import xarray as xr
from numpy.typing import NDArray

from flowfleet.results.convergence import (
    convergence_metrics,
    convergence_verdict,
    convergence_window,
    formation_errors,
    time_within_tolerance,
    tolerances,
)
from flowfleet.results.requirements import _OBSERVERS

if TYPE_CHECKING:
    from flowfleet.models.flows import Basis, Flow

__all__ = [
    "centers",
    "center_spread",
    "center_offset",
    "radius_error",
    "splay_error",
    "position_estimate_error",
    "flow_estimate_error",
    "lyapunov_max_increase",
    "steady_flow_turn_rates",
    "time_to_converge",
    "convergence_indicator",
    "compute_metrics",
    "per_run_metrics",
    "one_run",
    "estimated_flow_field",
    "flow_percent_error",
    "coefficient_metrics",
    "coefficient_errors",
    "true_coefficients_over_time",
    "MAX_DISCONNECTIONS",
]

#: Most disconnection intervals listed by :func:`coefficient_metrics`.
MAX_DISCONNECTIONS = 20


def centers(ds: xr.Dataset) -> NDArray[np.complex128]:
    """Circle centers c_k (3.1), shape (time, run, vehicle)."""
    return ds.variables["center_x"].values + 1j * ds.variables["center_y"].values


def center_spread(ds: xr.Dataset) -> NDArray:
    """Spread of the centers, max_k |c_k - mean(c)|, shape (time, run); zero iff P c = 0 (3.3)."""
    c = centers(ds)
    return np.max(np.abs(c - c.mean(axis=-1, keepdims=True)), axis=-1)


def center_offset(ds: xr.Dataset) -> NDArray:
    """Distance of the centers to the prescribed c0, max_k |c_k - c0|, shape (time, run)."""
    c0 = complex(ds.attrs["center_x"], ds.attrs["center_y"])
    return np.max(np.abs(centers(ds) - c0), axis=-1)


def radius_error(ds: xr.Dataset) -> NDArray:
    """max_k | |r_k - c| - 1/|omega0| | with c the mean center (or c0), shape (time, run)."""
    r = ds.variables["x"].values + 1j * ds.variables["y"].values
    if "center_x" in ds.attrs:
        ref = complex(ds.attrs["center_x"], ds.attrs["center_y"])
    else:
        ref = centers(ds).mean(axis=-1, keepdims=True)
    return np.max(np.abs(np.abs(r - ref) - ds.attrs["radius"]), axis=-1)


def splay_error(ds: xr.Dataset) -> NDArray:
    """Largest deviation of consecutive time-phase gaps from 2 pi/N, shape (time, run)."""
    psi = np.sort(np.mod(ds.variables["psi"].values, 2 * np.pi), axis=-1)
    n = psi.shape[-1]
    gaps = np.diff(np.concatenate([psi, psi[..., :1] + 2 * np.pi], axis=-1), axis=-1)
    return np.max(np.abs(gaps - 2 * np.pi / n), axis=-1)


def position_estimate_error(ds: xr.Dataset) -> NDArray:
    """Position estimate error |z1| = |r_hat - r| (4.3), shape (time, run, vehicle)."""
    return np.hypot(ds.variables["z1_x"].values, ds.variables["z1_y"].values)


def flow_estimate_error(ds: xr.Dataset) -> NDArray:
    """Flow estimate error |z2| = |f_hat - f| (4.3), shape (time, run, vehicle)."""
    return np.hypot(ds.variables["z2_x"].values, ds.variables["z2_y"].values)


def lyapunov_max_increase(values: NDArray, rtol: float) -> tuple[float, bool]:
    """Largest increase between samples of a Lyapunov series (time, run) and whether it
    stays within ``rtol`` times the initial value (integration tolerance)."""
    inc, scale = _lyapunov_increase_by_run(values)
    top, ok = _lyapunov_verdict(float(np.max(inc)), float(np.max(scale)), rtol)
    return float(top), bool(ok)


def _lyapunov_increase_by_run(values: NDArray) -> tuple[NDArray, NDArray]:
    """Per run of a series (time, run): the largest increase between samples (0 for a
    single sample) and the scale |V(0)|."""
    v = np.asarray(values, dtype=float)
    if v.shape[0] < 2:
        return np.zeros(v.shape[1:]), np.zeros(v.shape[1:])
    return np.max(np.diff(v, axis=0), axis=0), np.abs(v[0])


def _lyapunov_verdict(inc: Any, scale: Any, rtol: float) -> tuple[Any, Any]:
    """(max(inc, 0), inc <= rtol |V(0)|): scalars or arrays over runs."""
    return np.maximum(inc, 0.0), inc <= rtol * np.maximum(scale, 1e-300) + 1e-12


def time_to_converge(time: NDArray, indicator: NDArray) -> NDArray:
    """First time after which ``indicator <= 1`` holds to the end, per run (NaN if never).

    ``indicator`` has shape (time, run). This is when the metrics *enter* their
    tolerance for good; the convergence verdict (:mod:`flowfleet.results.convergence`) also
    requires them to hold over a trailing window.
    """
    return time_within_tolerance(np.asarray(time), np.asarray(indicator))


def convergence_indicator(ds: xr.Dataset) -> dict[str, NDArray]:
    """Each formation metric divided by its tolerance, shape (time, run); <= 1 is converged."""
    errors = formation_errors(ds)
    tol = tolerances(ds)
    return {name: errors[name] / tol[name] for name in errors}


def steady_flow_turn_rates(ds: xr.Dataset) -> dict[str, float | None]:
    """Lemma 2 and Corollary 2 for a steady uniform flow beta (else all None).

    Not for a run about a moving target: its frame-B flow (6.2) is not steady (the
    target metrics and ``target_feasibility_json`` hold its turn-rate bound).

    ``lemma2_max_turn_rate``: the largest |u| the circle needs, |omega0|(v0 + |beta|)^2/v0
    (3.33); ``smallest_feasible_radius``: (v0 + |beta|)^2 / (v0 u_max) (3.46) when u_max
    is finite.
    """
    from flowfleet.laws import feasibility
    from flowfleet.results.requirements import result_kind

    out: dict[str, float | None] = {"lemma2_max_turn_rate": None,
                                    "smallest_feasible_radius": None}
    if str(ds.attrs.get("flow_kind", "")) != "uniform" or result_kind(ds.attrs) == "target":
        return out  # in a target's frame B the equivalent flow (6.2) is not steady
    value = (_json_attr(ds, "scenario_json") or {}).get("flow", {}).get("value")
    if isinstance(value, list | tuple) and len(value) == 2:
        beta = abs(complex(float(value[0]), float(value[1])))
    elif isinstance(value, int | float):
        beta = abs(float(value))
    else:
        return out
    v0 = float(ds.attrs.get("v0", 1.0))
    out["lemma2_max_turn_rate"] = feasibility.max_turn_rate_steady(float(ds.attrs["omega0"]),
                                                                   beta, v0)
    u_max = float(ds.attrs["u_max"])
    if math.isfinite(u_max) and u_max > 0:
        out["smallest_feasible_radius"] = (v0 + beta) ** 2 / (v0 * u_max)
    return out


def _worst(x: NDArray) -> float:
    x = np.asarray(x, dtype=float)
    return float(np.nanmax(x)) if np.any(np.isfinite(x)) else math.nan


def _worst_by_run(x: NDArray) -> NDArray:
    """:func:`_worst` of each run, ``x`` with the run on axis 0: shape (run,)."""
    x = np.asarray(x, dtype=float)
    x = x.reshape(x.shape[0], -1)
    some = np.isfinite(x).any(axis=1)
    # a run without a finite value is NaN (filled first: no all-NaN warning)
    return np.where(some, np.nanmax(np.where(some[:, None], x, 0.0), axis=1), np.nan)


def _final_errors_by_run(ds: xr.Dataset, errors: dict[str, NDArray]) -> dict[str, NDArray]:
    """The final formation errors of the law and the peak turn rate, per run (run,)."""
    law = str(ds.attrs["law"])
    out = {"final_center_spread": errors["center_spread"][-1],
           "final_radius_error": errors["radius_error"][-1]}
    if law.startswith("prescribed"):
        out["final_center_offset"] = errors["center_offset"][-1]
    if "timesplay" in law:
        out["final_splay_error"] = errors["splay_error"][-1]
    out["max_turn_rate"] = ds["peak_turn_rate"].transpose("run", ...).values
    return {key: _worst_by_run(value) for key, value in out.items()}


def _lyapunov_name(attrs: Mapping[str, Any]) -> str:
    """The Lyapunov function of the law (with the observer's term: ``_hat``)."""
    name = {"circular": "S", "prescribed_center": "S_tilde", "timesplay": "V",
            "prescribed_timesplay": "V"}[attrs["law"]]
    return name + "_hat" if "estimator" in attrs else name


def _head_entries(ds: xr.Dataset) -> dict[str, Any]:
    """What the result is: scenario, law, theorem, fleet size, runs, radius."""
    a = ds.attrs
    return {"scenario": a.get("scenario", ""), "law": a["law"], "theorem": a.get("theorem", ""),
            "n_vehicles": int(a["n_vehicles"]), "runs": int(ds.sizes["run"]),
            "radius": float(a["radius"])}


def _turn_rate_entries(ds: xr.Dataset) -> dict[str, Any]:
    """u_max (None when unbounded), the feasibility verdict and Lemma 2's entries."""
    u_max = float(ds.attrs["u_max"])
    return {"u_max": u_max if math.isfinite(u_max) else None,
            "feasibility": ds.attrs.get("feasibility", ""),
            **{k: v for k, v in steady_flow_turn_rates(ds).items() if v is not None}}


def _extra_kinds(ds: xr.Dataset) -> set[str]:
    """The kinds of entries :func:`compute_metrics` adds to (or, for a bank sweep, puts in
    place of) the formation's of chs. 3-4: ``"bank_sweep"`` (hil7.6), ``"coefficients"``
    (ch. 5 estimators), ``"target"`` (ch. 6), ``"flight"`` (ch. 7 ground station).
    :func:`per_run_metrics` measures a result with any of them run by run."""
    a = ds.attrs
    kinds = set()
    if a.get("experiment") == "bank_sweep":
        kinds.add("bank_sweep")
    if a.get("estimator") in ("information", "consensus"):
        kinds.add("coefficients")
    if "target_vx" in ds:
        kinds.add("target")
    if a.get("method") == "groundstation":
        kinds.add("flight")
    return kinds


def compute_metrics(ds: xr.Dataset) -> dict[str, Any]:
    """All metrics of a run as a JSON-ready dict (worst run for batches).

    Keys include ``converged``, ``time_to_converge``, ``final_center_spread``,
    ``final_radius_error``, ``final_center_offset`` (prescribed center),
    ``final_splay_error`` (time-splay), ``max_turn_rate``, ``lyapunov_nonincreasing``,
    ``integration_error_estimate``, ``wall_time_s`` and ``vehicle_steps_per_s``; the
    convergence verdict of :func:`flowfleet.results.convergence.convergence_metrics` (window and
    tolerance ladder, ``runs_not_converged``). A run about a moving target (ch. 6) adds
    ``target`` (:func:`flowfleet.results.targets.target_metrics`), a ground-station run
    (ch. 7) the flight metrics of :func:`flowfleet.results.flight.flight_metrics`; a bank
    sweep has only :func:`flowfleet.results.flight.bank_sweep_metrics`.

    Raises
    ------
    ConfigError
        If the Dataset lacks a variable or attribute a metric of its kind of result
        needs (:mod:`flowfleet.results.requirements`), naming it.
    """
    from flowfleet.engines.steperror import integration_error_metrics
    from flowfleet.results.requirements import check_result

    check_result(ds, "metrics")
    a = ds.attrs
    extras = _extra_kinds(ds)
    if "bank_sweep" in extras:  # hil7.6: no formation to measure
        from flowfleet.results.flight import bank_sweep_metrics

        return bank_sweep_metrics(ds)
    estimator = a.get("estimator")
    out = _head_entries(ds)
    errors = formation_errors(ds)  # each series once, for the verdict and the final values
    out.update(convergence_metrics(ds, errors))
    out.update({k: _worst(v) for k, v in _final_errors_by_run(ds, errors).items()})
    out.update(_turn_rate_entries(ds))
    lyap = {}
    name = _lyapunov_name(a)
    for key in ("S", "S_tilde", "V", "S_hat", "S_tilde_hat", "V_hat"):
        var = f"lyapunov_{key}"
        if var in ds:
            series = ds.variables[var].values
            inc, ok = lyapunov_max_increase(series, float(a["metrics_lyapunov_rtol"]))
            lyap[key] = {"initial": _worst(series[0]), "final": _worst(series[-1]),
                         "max_increase": inc, "nonincreasing": ok}
    out["lyapunov_function"] = name
    out["lyapunov"] = lyap
    out["lyapunov_nonincreasing"] = bool(lyap[name]["nonincreasing"])
    observer = estimator in _OBSERVERS
    if observer:
        z1, z2 = position_estimate_error(ds), flow_estimate_error(ds)
        out["final_position_estimate_error"] = _worst(z1[-1])
        out["final_flow_estimate_error"] = _worst(z2[-1])
    if "coefficients" in extras:
        out.update(coefficient_metrics(ds))
    lemma8 = {k[len("lemma8_"):]: float(v) for k, v in a.items()
              if k.startswith("lemma8_") and k != "lemma8_epsilon"}
    if "c1" in lemma8:
        lemma8["epsilon"] = float(a["lemma8_epsilon"])
        out["lemma8"] = lemma8
        if observer:
            # Lemma 8 bounds the vector z = (z1, z2) once the envelope (4.29) has decayed
            z = np.sqrt(z1**2 + z2**2)
            t = ds.variables["time"].values
            decay = np.exp(-lemma8["envelope_rate"] * (t - t[0]))[:, None, None]
            bound = np.maximum(lemma8["envelope_gain"] * z[:1] * decay,
                               lemma8["ultimate_bound"])
            out["lemma8"]["fraction_within_bound"] = float(np.mean(z <= bound))
    if "target" in extras:  # ch. 6: a run about a moving target
        from flowfleet.results.targets import target_metrics

        out["target"] = target_metrics(ds)
    wall = float(a.get("wall_time_s", 0.0))
    out["wall_time_s"] = wall
    steps = int(a.get("n_steps", 0)) * int(a["n_vehicles"]) * int(ds.sizes["run"])
    out["vehicle_steps_per_s"] = steps / wall if wall > 0 else None
    out["method"] = a.get("method", "")
    out.update(integration_error_metrics(ds))
    warning = out["integration_error"].get("warning")
    out["warnings"] = [warning] if warning else []
    if "flight" in extras:  # ch. 7: the dissertation's flight metrics
        from flowfleet.results.flight import flight_metrics

        out.update(flight_metrics(ds))
    return out


#: Entries of :func:`compute_metrics` that describe a whole result, not one run of it.
WHOLE_RESULT_KEYS = ("runs", "runs_not_converged", "runs_not_converged_count",
                     "converged_fraction", "wall_time_s", "vehicle_steps_per_s")

_SCALARS = (bool, int, float, str, type(None))


def one_run(ds: xr.Dataset, run: int) -> xr.Dataset:
    """Run ``run`` of a result Dataset as a one-run result: ``runs = 1`` and the run's
    own step-doubling estimate (the other attributes as they are)."""
    one = ds.isel(run=slice(run, run + 1))
    one.attrs = dict(ds.attrs)
    one.attrs["runs"] = 1
    if "integration_error" in one:
        one.attrs["integration_error_estimate"] = float(one["integration_error"].values[0])
    return one


def _run_entries(m: Mapping[str, Any]) -> dict[str, Any]:
    """The scalar entries of one run's :func:`compute_metrics` and its integration
    warning (``integration_error_warning``)."""
    row = {k: v for k, v in m.items() if k not in WHOLE_RESULT_KEYS and isinstance(v, _SCALARS)}
    warning = (m.get("integration_error") or {}).get("warning")
    if warning:
        row["integration_error_warning"] = warning
    return row


def per_run_metrics(ds: xr.Dataset) -> list[dict[str, Any]]:
    """The scalar metrics of every run of a result as if it ran alone, one dict per run.

    Each dict holds the scalar entries of :func:`compute_metrics` of :func:`one_run`
    (``converged``, ``time_to_converge``, ``final_radius_error``, ...; the convergence
    window from the run's own orbit), without those describing a whole result
    (:data:`WHOLE_RESULT_KEYS`), and ``integration_error_warning`` when the run's
    step-doubling estimate exceeds its tolerance. The formation results of chs. 3-4
    are measured for all runs at once, by arrays over the run axis; other results
    (ch. 5 estimators, moving targets, ground-station runs) run by run.

    Raises
    ------
    ConfigError
        As :func:`compute_metrics`.
    """
    from flowfleet.engines.steperror import integration_error_metrics
    from flowfleet.results.requirements import check_result

    check_result(ds, "metrics")
    a = ds.attrs
    runs = int(ds.sizes["run"])
    if _extra_kinds(ds):  # entries beyond the formation's: measured run by run
        return [_run_entries(compute_metrics(one_run(ds, j))) for j in range(runs)]
    errors = formation_errors(ds)
    verdict = convergence_verdict(ds, errors=errors,
                                  window=convergence_window(ds, per_run=True))
    finals = _final_errors_by_run(ds, errors)
    name = _lyapunov_name(a)
    inc, scale = _lyapunov_increase_by_run(ds.variables[f"lyapunov_{name}"].values)
    nonincreasing = _lyapunov_verdict(inc, scale, float(a["metrics_lyapunov_rtol"]))[1]
    head = _head_entries(ds)  # its "runs" describes the whole result: left out of a row
    tail = {**_turn_rate_entries(ds), "lyapunov_function": name}
    observer = {}
    if a.get("estimator") in _OBSERVERS:
        observer = {"final_position_estimate_error": _worst_by_run(position_estimate_error(ds)[-1]),
                    "final_flow_estimate_error": _worst_by_run(flow_estimate_error(ds)[-1])}
    estimates = ds["integration_error"].values if "integration_error" in ds else None
    out = []
    for j in range(runs):  # one dict per run, in the order of compute_metrics
        ttc = float(verdict["time_to_converge"][j])
        m = {**head, "converged": bool(verdict["converged"][j]),
             "time_to_converge": ttc if math.isfinite(ttc) else None,
             **{k: float(v[j]) for k, v in finals.items()}, **tail,
             "lyapunov_nonincreasing": bool(nonincreasing[j]),
             **{k: float(v[j]) for k, v in observer.items()},
             "method": a.get("method", "")}
        attrs = dict(a, runs=1)
        if estimates is not None:
            attrs["integration_error_estimate"] = float(estimates[j])
        # what integration_error_metrics reads of a result: its attributes and sizes
        m.update(integration_error_metrics(SimpleNamespace(attrs=attrs, sizes=ds.sizes)))
        out.append(_run_entries(m))
    return out


# --------------------------------------------------------------------------- chapter 5


def _require_coefficients(ds: Any, what: str) -> None:
    """Raise unless ``ds`` is a result Dataset of a basis-function flow estimator."""
    if not isinstance(ds, xr.Dataset):
        raise TypeError(f"{what} expects a flowfleet result xarray.Dataset, "
                        f"got {type(ds).__name__}")
    missing = [name for name in ("a_hat_re", "a_hat_im") if name not in ds]
    if missing:
        raise ValueError(f"{what} needs a run with a basis-function flow estimator "
                         "([estimation] kind = 'information' or 'consensus', ch. 5); the "
                         f"Dataset has no {' or '.join(missing)}")


def _index(value: Any, size: int, name: str, noun: str) -> int:
    """``value`` as a non-negative index into ``size`` items (negative counts from the end)."""
    if isinstance(value, bool) or not isinstance(value, int | np.integer):
        raise TypeError(f"{name} must be an integer index, got {value!r}")
    if not -size <= value < size:
        raise IndexError(f"{name}={value} is out of range: the dataset holds {size} {noun}")
    return int(value) % size


def _json_attr(ds: xr.Dataset, key: str) -> Any:
    """A JSON-valued attribute decoded (``None`` when absent)."""
    value = ds.attrs.get(key)
    if isinstance(value, bytes):
        value = value.decode()
    if not isinstance(value, str):
        return value
    try:
        return json.loads(value)
    except ValueError as err:
        raise ValueError(f"attribute {key!r} is not valid JSON: {err}") from None


def _true_flow(ds: xr.Dataset) -> Flow:
    """The true flow, rebuilt from the ``flow`` table of ``scenario_json``."""
    from flowfleet.config.tables import flow_from_config

    table = (_json_attr(ds, "scenario_json") or {}).get("flow")
    if not table:
        raise ValueError("the Dataset records no true flow (no 'flow' table in the "
                         "scenario_json attribute)")
    return flow_from_config(table)


def _estimator_basis(ds: xr.Dataset) -> Basis:
    """The basis the estimator uses: ``basis_json``, else the scenario's estimation basis.

    ``basis = "flow"`` in the scenario (or no basis recorded at all) means the true
    flow's own basis (Tables 5.1-5.3).
    """
    from flowfleet.config.tables import basis_from_config
    from flowfleet.models import flows

    table = _json_attr(ds, "basis_json")
    if table is None:
        spec = (_json_attr(ds, "scenario_json") or {}).get("estimation", {}).get("basis", "flow")
        if isinstance(spec, Mapping):
            table = spec
        else:
            flow = _true_flow(ds)
            if isinstance(flow, flows.BasisFlow):
                return flow.basis
            raise ValueError("the Dataset records no estimator basis (attribute basis_json) "
                             "and the true flow is not a basis flow")
    return basis_from_config(table, "basis_json")


def _true_coefficients(ds: xr.Dataset, basis: Basis | None = None) -> NDArray | None:
    """True coefficients ``a`` when the true flow lies in the estimator's basis, else None.

    Read from the ``a_true_re``, ``a_true_im`` attributes; without them, taken from the
    scenario's flow when it is a basis flow on the same basis.
    """
    size = int(ds.sizes["coefficient"]) if "coefficient" in ds.dims else None
    if "a_true_re" in ds.attrs:
        re = np.atleast_1d(np.asarray(ds.attrs["a_true_re"], dtype=float))
        im = np.atleast_1d(np.asarray(ds.attrs.get("a_true_im", np.zeros_like(re)), dtype=float))
        a = re + 1j * im
    else:
        from flowfleet.models.flows import BasisFlow

        try:
            flow = _true_flow(ds)
            basis = _estimator_basis(ds) if basis is None else basis
        except ValueError:
            return None
        if not (isinstance(flow, BasisFlow) and flow.basis.to_config() == basis.to_config()):
            return None
        a = np.asarray(flow.coefficients, dtype=complex)
    if size is not None and a.shape != (size,):
        raise ValueError(f"the true coefficients have shape {a.shape} but the Dataset holds "
                         f"{size} coefficient(s)")
    return a


def _region(ds: xr.Dataset, basis: Basis | None = None) -> tuple[float, float, float, float]:
    """``(xmin, xmax, ymin, ymax)`` of the ``region`` attribute.

    Without one: ``[0, X] x [0, Y]`` of a cosine basis (5.10), else the bounding box of
    all tracks.
    """
    value = _json_attr(ds, "region")
    if value is not None:
        try:
            box = tuple(float(v) for v in np.asarray(value, dtype=float).ravel())
        except (TypeError, ValueError):
            box = ()
        if (len(box) != 4 or not all(math.isfinite(v) for v in box)
                or not (box[0] < box[1] and box[2] < box[3])):
            raise ValueError(f"attribute region must be [xmin, xmax, ymin, ymax] with "
                             f"xmin < xmax and ymin < ymax, got {value!r}")
        return box  # type: ignore[return-value]
    if basis is not None and getattr(basis, "kind", "") in ("cosine", "cosine_indexed"):
        return 0.0, float(basis.X), 0.0, float(basis.Y)
    x, y = ds["x"].values, ds["y"].values
    return (float(np.nanmin(x)), float(np.nanmax(x)), float(np.nanmin(y)), float(np.nanmax(y)))


def estimated_flow_field(
    ds: xr.Dataset, run: int = 0, vehicle: int = -1, time_index: int = -1, grid: int = 41
) -> tuple[NDArray, NDArray, NDArray[np.complex128], NDArray[np.complex128]]:
    """True and estimated flowfields over the assessment region (Fig. 5.6).

    The estimate of vehicle k at sample ``time_index`` is ``f^_k(r) = psi(r)^T a^_k``
    (5.1) with the Dataset's basis (attribute ``basis_json``) and that vehicle's
    coefficient estimates ``a_hat``; the true flow is rebuilt from the scenario's
    ``flow`` table and evaluated at the sample's time.

    Parameters
    ----------
    ds : xarray.Dataset
        A result Dataset of a run with a basis-function flow estimator.
    run : int, optional
        Which run of a batch. Default 0.
    vehicle : int, optional
        Which vehicle's estimate; default the last (the dissertation's k = 15 of N = 15).
    time_index : int, optional
        Index of the time sample; default the last.
    grid : int, optional
        Grid points per axis (>= 2). Default 41.

    Returns
    -------
    X, Y : ndarray, shape (grid, grid)
        Grid coordinates over the ``region`` attribute ``[xmin, xmax, ymin, ymax]``
        (``X`` varies along axis 1, ``Y`` along axis 0, as for ``pcolormesh``). Without
        a ``region`` attribute: ``[0, X] x [0, Y]`` of a cosine basis, else the
        bounding box of the tracks.
    f_true, f_hat : ndarray of complex, shape (grid, grid)
        True flow ``f`` and estimated flow ``f^_k`` on the grid (NaN where the estimate
        is not finite).

    Raises
    ------
    ValueError
        If the Dataset has no coefficient estimates, ``grid < 2``, or the basis,
        region or true flow cannot be rebuilt.
    IndexError
        If ``run``, ``vehicle`` or ``time_index`` is out of range.
    """
    _require_coefficients(ds, "estimated_flow_field")
    if isinstance(grid, bool) or not isinstance(grid, int | np.integer) or grid < 2:
        raise ValueError(f"grid must be an integer >= 2, got {grid!r}")
    re = ds["a_hat_re"].transpose("time", "run", "vehicle", "coefficient").values
    im = ds["a_hat_im"].transpose("time", "run", "vehicle", "coefficient").values
    i = _index(time_index, re.shape[0], "time_index", "time sample(s)")
    j = _index(run, re.shape[1], "run", "run(s)")
    k = _index(vehicle, re.shape[2], "vehicle", "vehicle(s)")
    a_hat = re[i, j, k] + 1j * im[i, j, k]
    basis = _estimator_basis(ds)
    if a_hat.shape != (basis.size,):
        raise ValueError(f"the Dataset holds {a_hat.size} coefficient(s) but its basis "
                         f"{basis!r} has {basis.size}")
    x0, x1, y0, y1 = _region(ds, basis)
    gx, gy = np.meshgrid(np.linspace(x0, x1, int(grid)), np.linspace(y0, y1, int(grid)))
    r = gx + 1j * gy
    t = float(ds["time"].values[i])
    f_true = np.asarray(_true_flow(ds).velocity(r, t), dtype=np.complex128)
    if np.all(np.isfinite(a_hat)):
        f_hat = np.asarray(basis.combine(r, a_hat)[0], dtype=np.complex128)
    else:  # e.g. a singular information matrix before enough measurements
        f_hat = np.full(r.shape, complex(np.nan, np.nan))
    return gx, gy, f_true, f_hat


def flow_percent_error(
    ds: xr.Dataset, run: int = 0, vehicle: int = -1, time_index: int = -1, grid: int = 41
) -> tuple[NDArray, float]:
    """Percent flowfield error of one vehicle's estimate over the region, Fig. 5.6(b).

    ``100 |f^_k(r) - f(r)| / rms_region |f|``, where ``rms_region |f|`` is the
    root-mean-square true flow speed over the grid. Normalising by the region's RMS
    speed rather than by the local ``|f(r)|`` keeps the map finite (and meaningful)
    where the true flow nearly vanishes; a perfect estimate gives 0 and ``f^ = 0``
    gives ``100 |f| / rms|f|`` (region mean ``100 mean|f| / rms|f|``, at most 100).

    Parameters
    ----------
    ds, run, vehicle, time_index, grid
        As for :func:`estimated_flow_field`.

    Returns
    -------
    percent : ndarray, shape (grid, grid)
        The percent-error map on the grid of :func:`estimated_flow_field`; all NaN when
        the true flow is zero over the whole region (no scale to compare with).
    mean : float
        Its mean over the grid (the region mean); NaN when the map is.
    """
    _, _, f_true, f_hat = estimated_flow_field(ds, run, vehicle, time_index, grid)
    return _percent_error(f_true, f_hat)


def _percent_error(f_true: NDArray, f_hat: NDArray) -> tuple[NDArray, float]:
    """``100 |f_hat - f_true| / rms|f_true|`` and its mean (all NaN if ``f_true`` is 0)."""
    rms = float(np.sqrt(np.mean(np.abs(f_true) ** 2)))
    if not (math.isfinite(rms) and rms > 0.0):
        return np.full(np.shape(f_true), np.nan), math.nan
    percent = 100.0 * np.abs(f_hat - f_true) / rms
    return percent, float(np.mean(percent))


def _disconnections(time: NDArray, comps: NDArray) -> list[dict[str, Any]]:
    """Intervals with more than one graph component, per run, in time order.

    ``start`` is the first disconnected sample; ``end`` the first connected sample
    after it (the reconnection), or the last sample when the run ends disconnected.
    """
    out = []
    for j in range(comps.shape[1]):  # loop over runs, not a time step
        bad = np.asarray(comps[:, j] > 1, dtype=np.int8)
        edges = np.diff(np.concatenate([[0], bad, [0]]))
        for s, e in zip(np.flatnonzero(edges == 1), np.flatnonzero(edges == -1), strict=True):
            t0 = float(time[s])
            t1 = float(time[min(e, time.size - 1)])
            out.append({"run": int(j), "start": t0, "end": t1, "duration": t1 - t0})
    return out


def _finite_or_none(value: float) -> float | None:
    return float(value) if math.isfinite(value) else None


def true_coefficients_over_time(ds: xr.Dataset) -> NDArray[np.complex128] | None:
    """True coefficients a(t) at every sample, shape (time, l); None if not in the basis.

    Constant coefficients are repeated; a drifting flow (``coefficients_at``) gives the
    drifting ones, the values the estimates are meant to track.
    """
    a = _true_coefficients(ds)
    if a is None:
        return None
    time = np.asarray(ds["time"].values, dtype=float)
    try:
        flow = _true_flow(ds)
    except ValueError:
        flow = None
    at = getattr(flow, "coefficients_at", None)
    if at is None:
        return np.broadcast_to(a, (time.size, a.size)).copy()
    values = np.asarray(at(time[:, None]), dtype=complex)
    if values.shape != (time.size, a.size):
        raise ValueError(f"the drifting coefficients have shape {values.shape}, expected "
                         f"{(time.size, a.size)}")
    return values


def coefficient_errors(ds: xr.Dataset) -> NDArray[np.float64] | None:
    """|a^_k,n(t) - a_n(t)| of every vehicle and coefficient, shape (time, run, vehicle, l).

    Against the true coefficients at each sample (:func:`true_coefficients_over_time`,
    so a drifting flow is compared with its drifting coefficients); None when the true
    flow is not in the estimator's basis.
    """
    _require_coefficients(ds, "coefficient_errors")
    a = true_coefficients_over_time(ds)
    if a is None:
        return None
    dims = ("time", "run", "vehicle", "coefficient")
    a_hat = ds["a_hat_re"].transpose(*dims).values + 1j * ds["a_hat_im"].transpose(*dims).values
    return np.abs(a_hat - a[:, None, None, :])


def coefficient_metrics(ds: xr.Dataset) -> dict[str, Any]:
    """Metrics of a basis-function flow estimator run (ch. 5) as a JSON-ready dict.

    A pure function of the Dataset; batch results report the worst run for the
    coefficient error and pool all runs for the graph statistics.

    Parameters
    ----------
    ds : xarray.Dataset
        A result Dataset of a run with a basis-function flow estimator.

    Returns
    -------
    dict
        With the keys below (floats, ints, lists and None only).

        final_coefficient_error : float or None
            Largest final ``max_n |a^_k,n - a_n(t)|`` over vehicles and runs, from
            :func:`coefficient_errors` (the drifting coefficients of a drifting flow);
            None when the true flow is not in the basis.
        flow_percent_error : float or None
            Region mean of :func:`flow_percent_error` of the last vehicle (the
            dissertation's k = 15), run 0, at the final time; None when the true flow is
            zero over the region.
        graph_connected_fraction : float or None
            Fraction of (time, run) samples with ``graph_components == 1``; None without
            a ``graph_components`` variable.
        disconnections : list of dict
            The first :data:`MAX_DISCONNECTIONS` intervals with more than one component,
            each ``{run, start, end, duration}`` (seconds): ``start`` is the first
            disconnected sample, ``end`` the first connected one after it (or the last
            sample if the run ends disconnected).
        disconnection_count : int
            How many such intervals there are in all.

    Raises
    ------
    ValueError
        If the Dataset has no coefficient estimates.
    """
    _require_coefficients(ds, "coefficient_metrics")
    errors = coefficient_errors(ds)
    err = np.full((1,), np.nan) if errors is None else np.max(errors, axis=-1)
    final = np.asarray(err[-1], dtype=float)
    out: dict[str, Any] = {
        "final_coefficient_error": (float(np.nanmax(final)) if np.any(np.isfinite(final))
                                    else None),
        "flow_percent_error": _finite_or_none(flow_percent_error(ds, 0, -1, -1)[1]),
    }
    if "graph_components" in ds:
        comps = np.asarray(ds["graph_components"].transpose("time", "run").values, dtype=float)
        known = np.isfinite(comps)
        out["graph_connected_fraction"] = (float(np.mean(comps[known] == 1)) if known.any()
                                           else None)
        # an unknown (NaN) component count is left out of the fraction and counts as
        # connected in the intervals
        intervals = _disconnections(ds["time"].values, np.where(known, comps, 1.0))
    else:
        out["graph_connected_fraction"] = None
        intervals = []
    if "graph_label" in ds:
        labels = ds["graph_label"].transpose("time", "run", "vehicle").values
        times = ds["time"].values
        for item in intervals[:MAX_DISCONNECTIONS]:
            i = int(np.searchsorted(times, item["start"]))
            row = labels[i, int(item["run"])].astype(int)
            main = np.bincount(row).argmax()
            item["vehicles"] = [int(k) for k in np.flatnonzero(row != main)]
    out["disconnections"] = intervals[:MAX_DISCONNECTIONS]
    out["disconnection_count"] = len(intervals)
    return out
