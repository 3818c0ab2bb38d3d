"""Formation metrics computed from a result Dataset (see :mod:`flowfleet.results`).

Length tolerances are fractions of the radius 1/|omega0|; the splay tolerance is a
fraction of the ideal gap 2 pi / N. Batch results report the worst run.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import xarray as xr
from numpy.typing import NDArray

__all__ = [
    "centers",
    "center_spread",
    "center_offset",
    "radius_error",
    "splay_error",
    "lyapunov_max_increase",
    "time_to_converge",
    "convergence_indicator",
    "compute_metrics",
]


def centers(ds: xr.Dataset) -> NDArray[np.complex128]:
    """Circle centers c_k (3.1), shape (time, run, vehicle)."""
    return ds["center_x"].values + 1j * ds["center_y"].values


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
    r = ds["x"].values + 1j * ds["y"].values
    if "center_x" in ds.attrs:
        ref = complex(ds.attrs["center_x"], ds.attrs["center_y"])
    else:
        ref = centers(ds).mean(axis=-1, keepdims=True)
    return np.max(np.abs(np.abs(r - ref) - ds.attrs["radius"]), axis=-1)


def splay_error(ds: xr.Dataset) -> NDArray:
    """Largest deviation of consecutive time-phase gaps from 2 pi/N, shape (time, run)."""
    psi = np.sort(np.mod(ds["psi"].values, 2 * np.pi), axis=-1)
    n = psi.shape[-1]
    gaps = np.diff(np.concatenate([psi, psi[..., :1] + 2 * np.pi], axis=-1), axis=-1)
    return np.max(np.abs(gaps - 2 * np.pi / n), axis=-1)


def lyapunov_max_increase(values: NDArray, rtol: float) -> tuple[float, bool]:
    """Largest increase between samples of a Lyapunov series (time, run) and whether it
    stays within ``rtol`` times the initial value (integration tolerance)."""
    v = np.asarray(values, dtype=float)
    if v.shape[0] < 2:
        return 0.0, True
    inc = float(np.max(np.diff(v, axis=0)))
    scale = float(np.max(np.abs(v[0])))
    return max(inc, 0.0), inc <= rtol * max(scale, 1e-300) + 1e-12


def time_to_converge(time: NDArray, indicator: NDArray) -> NDArray:
    """First time after which ``indicator <= 1`` holds to the end, per run (NaN if never).

    ``indicator`` has shape (time, run).
    """
    ok = np.asarray(indicator) <= 1.0
    # index of the last sample that is not ok; convergence is the one after it
    bad_rev = np.argmax(~ok[::-1], axis=0)
    out = np.full(ok.shape[1], np.nan)
    for j in range(ok.shape[1]):  # loop over runs, not a time step
        if ok[:, j].all():
            out[j] = time[0]
        elif ok[-1, j]:
            out[j] = time[ok.shape[0] - bad_rev[j]]
    return out


def convergence_indicator(ds: xr.Dataset) -> dict[str, NDArray]:
    """Each formation metric divided by its tolerance, shape (time, run); <= 1 is converged."""
    radius = ds.attrs["radius"]
    a = ds.attrs
    out = {
        "center_spread": center_spread(ds) / (a["metrics_center_tolerance"] * radius),
        "radius_error": radius_error(ds) / (a["metrics_radius_tolerance"] * radius),
    }
    if "center_x" in a:
        out["center_offset"] = center_offset(ds) / (a["metrics_offset_tolerance"] * radius)
    if "psi" in ds:
        n = ds.sizes["vehicle"]
        out["splay_error"] = splay_error(ds) / (a["metrics_splay_tolerance"] * 2 * np.pi / n)
    return out


def _worst(x: NDArray) -> float:
    x = np.asarray(x, dtype=float)
    return float(np.nanmax(x)) if np.any(np.isfinite(x)) else math.nan


def compute_metrics(ds: xr.Dataset) -> dict[str, Any]:
    """All metrics of a run as a JSON-ready dict (worst run for batches).

    Keys include ``converged``, ``time_to_converge``, ``final_center_spread``,
    ``final_radius_error``, ``final_center_offset`` (prescribed center),
    ``final_splay_error`` (time-splay), ``max_turn_rate``, ``lyapunov_nonincreasing``,
    ``wall_time_s`` and ``vehicle_steps_per_s``.
    """
    a = ds.attrs
    time = ds["time"].values
    ind = convergence_indicator(ds)
    combined = np.max(np.stack(list(ind.values())), axis=0)
    ttc = time_to_converge(time, combined)
    converged_runs = combined[-1] <= 1.0
    out: dict[str, Any] = {
        "scenario": a.get("scenario", ""),
        "law": a["law"],
        "theorem": a.get("theorem", ""),
        "n_vehicles": int(a["n_vehicles"]),
        "runs": int(ds.sizes["run"]),
        "radius": float(a["radius"]),
        "converged": bool(np.all(converged_runs)),
        "converged_fraction": float(np.mean(converged_runs)),
        "time_to_converge": _worst(ttc) if np.all(np.isfinite(ttc)) else None,
        "final_center_spread": _worst(center_spread(ds)[-1]),
        "final_radius_error": _worst(radius_error(ds)[-1]),
    }
    if "center_x" in a:
        out["final_center_offset"] = _worst(center_offset(ds)[-1])
    if "psi" in ds:
        out["final_splay_error"] = _worst(splay_error(ds)[-1])
    peak = ds["peak_turn_rate"].values if "peak_turn_rate" in ds else np.abs(ds["u"].values)
    out["max_turn_rate"] = _worst(peak)
    u_max = float(a["u_max"])
    out["u_max"] = u_max if math.isfinite(u_max) else None
    out["feasibility"] = a.get("feasibility", "")
    lyap = {}
    name = {"circular": "S", "prescribed_center": "S_tilde", "timesplay": "V",
            "prescribed_timesplay": "V"}[a["law"]]
    if "estimator" in a:
        name += "_hat"
    for key in ("S", "S_tilde", "V", "S_hat", "S_tilde_hat", "V_hat"):
        var = f"lyapunov_{key}"
        if var in ds:
            inc, ok = lyapunov_max_increase(ds[var].values, float(a["metrics_lyapunov_rtol"]))
            lyap[key] = {"initial": _worst(ds[var].values[0]), "final": _worst(ds[var].values[-1]),
                         "max_increase": inc, "nonincreasing": ok}
    out["lyapunov_function"] = name
    out["lyapunov"] = lyap
    out["lyapunov_nonincreasing"] = bool(lyap[name]["nonincreasing"])
    if "z1_x" in ds:
        z1 = np.hypot(ds["z1_x"].values, ds["z1_y"].values)
        z2 = np.hypot(ds["z2_x"].values, ds["z2_y"].values)
        out["final_position_estimate_error"] = _worst(z1[-1])
        out["final_flow_estimate_error"] = _worst(z2[-1])
    lemma8 = {k[len("lemma8_"):]: float(v) for k, v in a.items()
              if k.startswith("lemma8_") and k != "lemma8_epsilon"}
    if "c1" in lemma8:
        lemma8["epsilon"] = float(a["lemma8_epsilon"])
        out["lemma8"] = lemma8
        if "z1_x" in ds:
            # Lemma 8 bounds the vector z = (z1, z2) once the envelope (4.29) has decayed
            z = np.sqrt(z1**2 + z2**2)
            t = ds["time"].values
            decay = np.exp(-lemma8["envelope_rate"] * (t - t[0]))[:, None, None]
            bound = np.maximum(lemma8["envelope_gain"] * z[:1] * decay,
                               lemma8["ultimate_bound"])
            out["lemma8"]["fraction_within_bound"] = float(np.mean(z <= bound))
    wall = float(a.get("wall_time_s", 0.0))
    out["wall_time_s"] = wall
    steps = int(a.get("n_steps", 0)) * int(a["n_vehicles"]) * int(ds.sizes["run"])
    out["vehicle_steps_per_s"] = steps / wall if wall > 0 else None
    out["method"] = a.get("method", "")
    return out
