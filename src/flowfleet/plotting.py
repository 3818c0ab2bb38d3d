"""Figures of a result Dataset (see :mod:`flowfleet.results`), after Figs. 3.1-3.4, 4.1-4.3
and, for the basis-function flow estimators of chapter 5, Figs. 5.2, 5.3, 5.5 and 5.6.

Every plot is a function of the Dataset alone. The functions build
:class:`matplotlib.figure.Figure` objects directly (no :mod:`matplotlib.pyplot` state,
so they are safe under the Agg backend, in threads and in batch jobs) and return the
Figure, or the Axes when one is passed in with ``ax=``. Batch results are plotted one
run at a time (``run=0`` by default).

:func:`scenario_figures` writes the panels matching the dissertation's figures for the
Dataset's steering law as PNG files, each written atomically.
"""

from __future__ import annotations

import json
import math
import os
import tempfile
import textwrap
import warnings
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np
import xarray as xr
from matplotlib.axes import Axes
from matplotlib.figure import Figure
from matplotlib.patches import Circle, Rectangle
from numpy.typing import ArrayLike, NDArray

from . import metrics as _metrics

__all__ = [
    "plot_tracks",
    "plot_phase_differences",
    "plot_turn_rate",
    "plot_max_turn_rate_vs_radius",
    "plot_lyapunov",
    "plot_convergence",
    "plot_coefficient_errors",
    "plot_flow_comparison",
    "plot_flow_percent_error",
    "scenario_figures",
    "max_required_turn_rate",
    "TRACKS_START_FRACTION",
    "DPI",
]

#: Fraction of the run shown in ``tracks_start.png`` ("initially converge", Fig. 3.2(a)).
TRACKS_START_FRACTION = 0.1
#: Resolution of the PNG files written by :func:`scenario_figures`.
DPI = 110

_TWO_PI = 2.0 * np.pi
_TRACK_SIZE = (8.6, 6.0)
_SERIES_SIZE = (7.0, 4.0)
#: Flow kinds that do not depend on position (no quiver is drawn for them).
_UNIFORM_KINDS = frozenset({"uniform", "rotating", "time_varying_uniform"})
#: The Lyapunov function each law's proof uses (as in :func:`flowfleet.metrics.compute_metrics`).
_LAW_LYAPUNOV = {"circular": "S", "prescribed_center": "S_tilde", "timesplay": "V",
                 "prescribed_timesplay": "V"}
_LYAPUNOV_LABELS = {"S": "S (3.4)", "S_tilde": "S~ = S + S0 (3.8)", "V": "V = S + T U/2π (3.22)",
                    "S_hat": "S^ (4.7), estimated centers + observer errors",
                    "S_tilde_hat": "S~^ (4.12), estimated, prescribed center",
                    "V_hat": "V^ (4.21), estimated, time-splay"}


# --------------------------------------------------------------------------- helpers


def _new_axes(ax: Axes | None, figsize: tuple[float, float]) -> tuple[Figure | None, Axes]:
    """A fresh Figure with one Axes, or ``(None, ax)`` when the caller gave an Axes."""
    if ax is not None:
        return None, ax
    fig = Figure(figsize=figsize, layout="constrained")
    return fig, fig.add_subplot()


def _out(fig: Figure | None, ax: Axes) -> Figure | Axes:
    return ax if fig is None else fig


def _one_run(ds: xr.Dataset, run: int) -> xr.Dataset:
    """The Dataset restricted to one run, keeping a ``run`` dimension of length 1."""
    if "run" not in ds.dims:
        return ds.expand_dims("run", axis=1)
    n = ds.sizes["run"]
    if isinstance(run, bool) or not isinstance(run, int | np.integer):
        raise TypeError(f"run must be an integer index, got {run!r}")
    if not -n <= run < n:
        raise IndexError(f"run={run} is out of range: the dataset holds {n} run(s)")
    run = int(run) % n
    return ds.isel(run=slice(run, run + 1))


def _values(sub: xr.Dataset, name: str) -> NDArray:
    """A (time, vehicle) or (time,) array of the single run in ``sub``."""
    da = sub[name]
    return da.isel(run=0).values if "run" in da.dims else da.values


def _title(ds: xr.Dataset, what: str, run: int) -> str:
    title = str(ds.attrs.get("title") or ds.attrs.get("scenario") or "flowfleet result")
    runs = ds.sizes.get("run", 1)
    tail = f"{what}" + (f", run {run} of {runs}" if runs > 1 else "")
    return "\n".join(textwrap.wrap(title, 90)) + "\n" + tail


def _vehicle_colors(n: int) -> list[Any]:
    from matplotlib import colormaps

    if n <= 10:
        return [colormaps["tab10"](k) for k in range(n)]
    return [colormaps["viridis"](v) for v in np.linspace(0.0, 0.95, n)]


def _legend(ax: Axes, **kwargs: Any) -> None:
    handles, labels = ax.get_legend_handles_labels()
    if handles:
        ax.legend(fontsize=8, **kwargs)


def _positive(values: NDArray, floor: float) -> NDArray:
    """Values clipped below at ``floor`` for a log axis (NaN stays NaN)."""
    return np.where(np.isnan(values), np.nan, np.maximum(values, floor))


def _scenario(ds: xr.Dataset) -> dict[str, Any]:
    try:
        return json.loads(ds.attrs["scenario_json"])
    except (KeyError, TypeError, ValueError):
        return {}


def _uniform_beta(ds: xr.Dataset) -> complex | None:
    """The steady flow ``beta`` of a ``uniform`` flow (from the scenario's flow table)."""
    if str(ds.attrs.get("flow_kind", "")) != "uniform":
        return None
    value = _scenario(ds).get("flow", {}).get("value")
    if isinstance(value, list | tuple) and len(value) == 2:
        return complex(float(value[0]), float(value[1]))
    if isinstance(value, int | float):
        return complex(float(value))
    return None


def _formation_center(ds: xr.Dataset, sub: xr.Dataset, index: int) -> tuple[complex, bool]:
    """c0 when prescribed, else the mean circle center at time index ``index``."""
    if "center_x" in ds.attrs and "center_y" in ds.attrs:
        return complex(float(ds.attrs["center_x"]), float(ds.attrs["center_y"])), True
    cx = _values(sub, "center_x")[index]
    cy = _values(sub, "center_y")[index]
    return complex(float(np.mean(cx)), float(np.mean(cy))), False


def max_required_turn_rate(omega0: ArrayLike, beta: complex | float, v0: float = 1.0) -> NDArray:
    """Maximum turn rate needed on a circle in a steady uniform flow, Lemma 2 (3.33).

    Parameters
    ----------
    omega0 : array_like
        Circle curvature(s) omega0; the radius is ``1/|omega0|``.
    beta : complex or float
        Steady flow velocity; only ``|beta|`` matters.
    v0 : float, optional
        Vehicle speed relative to the flow. Default 1 (the dissertation's unit speed).

    Returns
    -------
    ndarray
        ``|omega0| (v0 + |beta|)^2 / v0``, which is ``|omega0| (1 + |beta|)^2`` for ``v0 = 1``.
    """
    if not v0 > 0:
        raise ValueError(f"v0 must be positive, got {v0!r}")
    return np.abs(np.asarray(omega0, dtype=float)) * (v0 + abs(beta)) ** 2 / v0


def _check_ds(ds: Any) -> None:
    if not isinstance(ds, xr.Dataset):
        raise TypeError(f"expected a flowfleet result xarray.Dataset, got {type(ds).__name__}")


# --------------------------------------------------------------------------- tracks


def _flow_quiver(ax: Axes, ds: xr.Dataset, t: float, bounds: tuple[float, ...]) -> None:
    """Faint quiver of a spatially varying flow at time ``t`` over ``bounds``."""
    from .flows import flow_from_config

    table = _scenario(ds).get("flow")
    if not table:
        return
    try:
        flow = flow_from_config(table)
    except Exception as err:  # a flow this version cannot rebuild: draw the tracks anyway
        warnings.warn(f"flow not drawn: cannot rebuild it from the scenario ({err})",
                      stacklevel=3)
        return
    if getattr(flow, "spatially_uniform", False):
        return
    x0, x1, y0, y1 = bounds
    n_long = 25
    span = max(x1 - x0, y1 - y0)
    nx = max(2, round(n_long * (x1 - x0) / span))
    ny = max(2, round(n_long * (y1 - y0) / span))
    gx, gy = np.meshgrid(np.linspace(x0, x1, nx), np.linspace(y0, y1, ny))
    f = np.asarray(flow.velocity(gx + 1j * gy, float(t)), dtype=complex)
    peak = float(np.nanmax(np.abs(f))) if f.size else 0.0
    if not np.isfinite(peak) or peak <= 0.0:
        return
    # longest arrow = 90 % of the grid spacing, so arrows never overlap
    spacing = min((x1 - x0) / max(nx - 1, 1), (y1 - y0) / max(ny - 1, 1))
    ax.quiver(gx, gy, f.real, f.imag, angles="xy", scale_units="xy",
              scale=peak / (0.9 * spacing), color="tab:blue", alpha=0.3, width=0.0025,
              zorder=0)
    ax.text(0.01, 0.01, f"faint arrows: flow at t = {t:.4g} s (max |f| = {peak:.2g})",
            transform=ax.transAxes, fontsize=7, color="tab:blue", va="bottom")


def plot_tracks(
    ds: xr.Dataset,
    run: int = 0,
    t_range: tuple[float, float] | None = None,
    ax: Axes | None = None,
    flow_arrows: bool = True,
) -> Figure | Axes:
    """Vehicle tracks in the plane, as in Figs. 3.1, 3.2(a,b) and 3.4.

    Draws each vehicle's track over the time window, its final position with an arrow
    along its heading theta, the formation circle of radius ``1/|omega0|`` at the end of
    the window (about the prescribed center c0 if there is one, else about the mean of
    the vehicles' circle centers (3.1)), c0 itself when prescribed, and, for spatially
    varying flows, a faint quiver of the flow at the window's end time.

    Parameters
    ----------
    ds : xarray.Dataset
        A result Dataset.
    run : int, optional
        Which run of a batch to draw. Default 0.
    t_range : (float, float), optional
        Time window ``(t_start, t_end)`` in seconds; the whole run by default.
    ax : matplotlib.axes.Axes, optional
        Draw into this Axes instead of a new Figure.
    flow_arrows : bool, optional
        Draw the flow quiver for spatially varying flows. Default True.

    Returns
    -------
    matplotlib.figure.Figure or matplotlib.axes.Axes
        The new Figure, or ``ax`` when given.

    Raises
    ------
    ValueError
        If the time window holds no sample.
    """
    _check_ds(ds)
    sub = _one_run(ds, run)
    time = sub["time"].values
    if t_range is None:
        mask = np.ones(time.shape, dtype=bool)
    else:
        t0, t1 = (float(v) for v in t_range)
        if t1 < t0:
            raise ValueError(f"t_range must be (start, end) with start <= end, got {t_range!r}")
        mask = (time >= t0) & (time <= t1)
    if not mask.any():
        raise ValueError(f"t_range={t_range!r} holds no sample; the run spans "
                         f"[{time[0]:.4g}, {time[-1]:.4g}] s")
    idx = np.flatnonzero(mask)
    end = int(idx[-1])
    x = _values(sub, "x")[mask]
    y = _values(sub, "y")[mask]
    theta = _values(sub, "theta")[end]
    n = x.shape[1]
    radius = float(ds.attrs["radius"])
    center, prescribed = _formation_center(ds, sub, end)

    fig, ax = _new_axes(ax, _TRACK_SIZE)
    colors = _vehicle_colors(n)
    label_vehicles = n <= 8
    for k in range(n):
        ax.plot(x[:, k], y[:, k], color=colors[k], lw=0.9,
                label=f"vehicle {k}" if label_vehicles else None)
        ax.plot(x[0, k], y[0, k], "o", ms=3, mfc="none", color=colors[k], alpha=0.6)
    ax.plot([], [], "o", ms=3, mfc="none", color="0.4", label="start of window")

    # bounds of everything drawn, then the arrows' length from them
    xs = np.concatenate([x.ravel(), [center.real - radius, center.real + radius]])
    ys = np.concatenate([y.ravel(), [center.imag - radius, center.imag + radius]])
    x0, x1 = float(np.nanmin(xs)), float(np.nanmax(xs))
    y0, y1 = float(np.nanmin(ys)), float(np.nanmax(ys))
    span = max(x1 - x0, y1 - y0, 1e-9)
    half = 0.56 * span  # a square window, 6 % margin on the longer side
    xm, ym = 0.5 * (x0 + x1), 0.5 * (y0 + y1)
    bounds = (xm - half, xm + half, ym - half, ym + half)
    arrow = 0.06 * span
    ax.quiver(x[-1], y[-1], np.cos(theta), np.sin(theta), color=colors, angles="xy",
              scale_units="xy", scale=1.0 / arrow, width=0.005, zorder=4)
    ax.scatter(x[-1], y[-1], s=22, c=colors, edgecolors="k", linewidths=0.5, zorder=5,
               label="final position, heading θ")

    ax.add_patch(Circle((center.real, center.imag), radius, fill=False, ls="--", lw=1.1,
                        color="k", zorder=3,
                        label=f"circle radius 1/|ω0| = {radius:.4g}"))
    if prescribed:
        ax.plot(center.real, center.imag, "kx", ms=9, mew=2, zorder=6,
                label=f"prescribed center c0 = ({center.real:.3g}, {center.imag:.3g})")
    else:
        ax.plot(center.real, center.imag, "k+", ms=9, mew=1.5, zorder=6,
                label="mean circle center")

    if flow_arrows and str(ds.attrs.get("flow_kind", "")) not in _UNIFORM_KINDS:
        _flow_quiver(ax, ds, float(time[end]), bounds)

    ax.set_xlim(bounds[0], bounds[1])
    ax.set_ylim(bounds[2], bounds[3])
    ax.set_aspect("equal", adjustable="box")
    ax.set_xlabel("x (east) [m]")
    ax.set_ylabel("y (north) [m]")
    ax.grid(True, lw=0.3, alpha=0.5)
    _legend(ax, loc="upper left", bbox_to_anchor=(1.02, 1.0), borderaxespad=0.0)
    window = f"t ∈ [{time[idx[0]]:.4g}, {time[end]:.4g}] s"
    ax.set_title(_title(ds, f"tracks, {window}", run), fontsize=9)
    return _out(fig, ax)


# --------------------------------------------------------------------------- time phases


def _phase_gaps(psi: NDArray) -> NDArray:
    """Consecutive time-phase gaps, shape (time, N), in cyclic order starting at vehicle 0.

    At each time the phases are sorted (mod 2 pi) and the gaps taken with wrap-around,
    exactly as :func:`flowfleet.metrics.splay_error` does; the gaps are then rotated so
    column 0 is the gap ahead of vehicle 0, which keeps the curves continuous when a
    phase wraps past 2 pi.
    """
    p = np.mod(psi, _TWO_PI)
    n = p.shape[-1]
    order = np.argsort(p, axis=-1)
    ps = np.take_along_axis(p, order, axis=-1)
    gaps = np.diff(np.concatenate([ps, ps[:, :1] + _TWO_PI], axis=-1), axis=-1)
    start = np.argmax(order == 0, axis=-1)
    cols = (start[:, None] + np.arange(n)[None, :]) % n
    return np.take_along_axis(gaps, cols, axis=-1)


def plot_phase_differences(ds: xr.Dataset, run: int = 0, ax: Axes | None = None) -> Figure | Axes:
    """Consecutive time-phase differences vs time with the 2 pi/N target, Fig. 3.2(c).

    The time phases psi (3.19) are sorted at each time and the gaps between neighbours
    (with wrap-around, so they sum to 2 pi) are drawn; a time-splay formation has all
    gaps equal to ``2 pi / N``.

    Parameters
    ----------
    ds : xarray.Dataset
        A result Dataset of a time-splay law (it must hold ``psi``).
    run : int, optional
        Which run of a batch to draw. Default 0.
    ax : matplotlib.axes.Axes, optional
        Draw into this Axes instead of a new Figure.

    Returns
    -------
    matplotlib.figure.Figure or matplotlib.axes.Axes

    Raises
    ------
    ValueError
        If the Dataset has no time-phase variable ``psi``.
    """
    _check_ds(ds)
    if "psi" not in ds:
        raise ValueError(
            "plot_phase_differences needs the time-phase variable 'psi', which only the "
            "'timesplay' and 'prescribed_timesplay' laws record; this dataset's law is "
            f"{ds.attrs.get('law', 'unknown')!r}")
    sub = _one_run(ds, run)
    time = sub["time"].values
    gaps = _phase_gaps(_values(sub, "psi"))
    n = gaps.shape[1]
    target = _TWO_PI / n
    fig, ax = _new_axes(ax, _SERIES_SIZE)
    colors = _vehicle_colors(n)
    for j in range(n):
        label = ("gap ahead of vehicle 0" if j == 0 else f"gap {j} (cyclic order)")
        ax.plot(time, gaps[:, j], color=colors[j], lw=1.0, label=label if n <= 8 else None)
    ax.axhline(target, color="k", ls="--", lw=1.2, label=f"2π/N = {target:.4g} rad")
    tol = ds.attrs.get("metrics_splay_tolerance")
    if tol is not None and n > 1:
        ax.axhspan(target * (1 - float(tol)), target * (1 + float(tol)), color="0.5",
                   alpha=0.15, lw=0, label=f"±{float(tol):.3g}·2π/N tolerance")
    ax.set_ylim(0.0, _TWO_PI)
    ax.set_yticks(np.linspace(0.0, _TWO_PI, 5), ["0", "π/2", "π", "3π/2", "2π"])
    ax.set_xlabel("time t [s]")
    ax.set_ylabel("time-phase gap ψ(next) − ψ [rad]")
    ax.grid(True, lw=0.3, alpha=0.5)
    _legend(ax, loc="upper right", ncols=2)
    ax.set_title(_title(ds, "consecutive time-phase differences (sorted ψ)", run), fontsize=9)
    return _out(fig, ax)


# --------------------------------------------------------------------------- turn rate


def plot_turn_rate(
    ds: xr.Dataset,
    run: int = 0,
    vehicles: Sequence[int] | None = None,
    ax: Axes | None = None,
) -> Figure | Axes:
    """Commanded turn rate u (2.11) vs time per vehicle, as in Fig. 3.3(b).

    Draws ``±u_max`` when the turn rate is bounded (``u`` is the commanded, unsaturated
    value; the vehicle applies ``sat(u; u_max)``) and, for steady uniform flows, the
    maximum turn rate Lemma 2 (3.33) requires on the circle,
    ``omega0 (v0 + |beta|)^2 / v0`` (``|omega0| (1 + |beta|)^2`` for unit speed).

    Parameters
    ----------
    ds : xarray.Dataset
        A result Dataset.
    run : int, optional
        Which run of a batch to draw. Default 0.
    vehicles : sequence of int, optional
        Vehicle indices to draw; all by default.
    ax : matplotlib.axes.Axes, optional
        Draw into this Axes instead of a new Figure.

    Returns
    -------
    matplotlib.figure.Figure or matplotlib.axes.Axes
    """
    _check_ds(ds)
    sub = _one_run(ds, run)
    time = sub["time"].values
    u = _values(sub, "u")
    n = u.shape[1]
    chosen = list(range(n)) if vehicles is None else [int(k) for k in vehicles]
    bad = [k for k in chosen if not 0 <= k < n]
    if bad:
        raise IndexError(f"vehicles {bad} out of range: the dataset holds {n} vehicle(s)")
    fig, ax = _new_axes(ax, _SERIES_SIZE)
    colors = _vehicle_colors(n)
    for k in chosen:
        ax.plot(time, u[:, k], color=colors[k], lw=0.9,
                label=f"vehicle {k}" if len(chosen) <= 8 else None)
    u_max = float(ds.attrs.get("u_max", math.inf))
    if math.isfinite(u_max):
        ax.axhline(u_max, color="tab:red", lw=1.2, label=f"±u_max = ±{u_max:.4g} rad/s")
        ax.axhline(-u_max, color="tab:red", lw=1.2)
    beta = _uniform_beta(ds)
    if beta is not None:
        omega0 = float(ds.attrs["omega0"])
        v0 = float(ds.attrs.get("v0", 1.0))
        need = float(max_required_turn_rate(omega0, beta, v0)) * math.copysign(1.0, omega0)
        ax.axhline(need, color="k", ls="--", lw=1.2,
                   label=f"Lemma 2 max on circle (3.33): {need:.4g} rad/s (|β| = {abs(beta):.3g})")
    ax.set_xlabel("time t [s]")
    ax.set_ylabel("commanded turn rate u [rad/s]")
    ax.grid(True, lw=0.3, alpha=0.5)
    _legend(ax, loc="best")
    ax.set_title(_title(ds, "turn rate u (2.11)", run), fontsize=9)
    return _out(fig, ax)


def plot_max_turn_rate_vs_radius(
    beta: complex | float,
    radii: ArrayLike | None = None,
    v0: float = 1.0,
    u_max: float | None = None,
    ax: Axes | None = None,
    *,
    mark_radius: float | None = None,
) -> Figure | Axes:
    """Maximum required turn rate (3.33) as a function of the circle radius, Fig. 3.3(a).

    The curve is ``u(R) = (v0 + |beta|)^2 / (v0 R)``, i.e. ``|omega0| (1 + |beta|)^2`` with
    ``R = 1/|omega0|`` for unit speed (its line carries the label ``"required"`` as gid).
    With a finite ``u_max`` the bound is drawn and the smallest feasible radius
    ``(v0 + |beta|)^2 / (v0 u_max)`` of Corollary 2 (3.46) is marked; radii at or below
    it are shaded (the inequality is strict).

    Parameters
    ----------
    beta : complex or float
        Steady uniform flow; only ``|beta|`` matters.
    radii : array_like, optional
        Radii to evaluate (positive); 400 points from 5 to 100 by default.
    v0 : float, optional
        Vehicle speed relative to the flow. Default 1.
    u_max : float, optional
        Turn-rate bound to draw; none (or an infinite one) draws no bound.
    ax : matplotlib.axes.Axes, optional
        Draw into this Axes instead of a new Figure.
    mark_radius : float, optional
        A radius to mark on the curve (e.g. the scenario's).

    Returns
    -------
    matplotlib.figure.Figure or matplotlib.axes.Axes

    Raises
    ------
    ValueError
        If a radius or ``v0`` is not positive, or ``u_max`` is not positive.
    """
    r = np.linspace(5.0, 100.0, 400) if radii is None else np.asarray(radii, dtype=float).ravel()
    if r.size == 0 or not np.all(np.isfinite(r)) or np.any(r <= 0):
        raise ValueError("radii must be finite and positive")
    r = np.sort(r)
    b = abs(complex(beta))
    need = max_required_turn_rate(1.0 / r, b, v0)
    fig, ax = _new_axes(ax, _SERIES_SIZE)
    (line,) = ax.plot(r, need, color="k", lw=1.5,
                      label=f"max required |u| (3.33), |β| = {b:.3g}, v0 = {v0:.3g}")
    line.set_gid("required")
    if u_max is not None and math.isfinite(float(u_max)):
        u_max = float(u_max)
        if u_max <= 0:
            raise ValueError(f"u_max must be positive, got {u_max!r}")
        r_min = (v0 + b) ** 2 / (v0 * u_max)
        ax.axhline(u_max, color="tab:red", lw=1.2, label=f"u_max = {u_max:.4g} rad/s")
        lo = min(float(r[0]), r_min)
        if r_min >= r[0]:
            ax.axvspan(lo, min(r_min, float(r[-1])), color="tab:red", alpha=0.08, lw=0,
                       label="infeasible (3.46)")
        if r[0] <= r_min <= r[-1]:
            ax.axvline(r_min, color="tab:red", ls=":", lw=1.0)
            ax.plot([r_min], [u_max], "o", color="tab:red", zorder=5,
                    label=f"smallest feasible radius: > {r_min:.5g}")
        else:
            ax.plot([], [], " ", label=f"smallest feasible radius: > {r_min:.5g} (off plot)")
    if mark_radius is not None:
        mr = float(mark_radius)
        ax.plot([mr], max_required_turn_rate([1.0 / mr], b, v0), "s", color="tab:blue",
                zorder=6, label=f"this scenario: radius {mr:.4g}")
    ax.set_xlabel("circle radius 1/|ω0| [m]")
    ax.set_ylabel("max required turn rate [rad/s]")
    ax.set_ylim(bottom=0.0)
    ax.grid(True, lw=0.3, alpha=0.5)
    _legend(ax, loc="upper right")
    ax.set_title("Maximum required turn rate vs radius (Fig. 3.3(a), Lemma 2 (3.33))",
                 fontsize=9)
    return _out(fig, ax)


# --------------------------------------------------------------------------- Lyapunov


def plot_lyapunov(ds: xr.Dataset, run: int = 0, ax: Axes | None = None) -> Figure | Axes:
    """The recorded Lyapunov functions (S, S~, V) vs time on a log axis.

    Values are clipped at a tiny positive floor (``1e-14`` times the largest value) so
    the log axis shows convergence to zero. ``V`` (3.22) contains the phase potential,
    whose minimum is negative (K_N < 0); a series that goes negative is drawn as
    ``V - min V`` and labelled so. The function the law's proof uses is drawn thicker.

    Parameters
    ----------
    ds : xarray.Dataset
        A result Dataset.
    run : int, optional
        Which run of a batch to draw. Default 0.
    ax : matplotlib.axes.Axes, optional
        Draw into this Axes instead of a new Figure.

    Returns
    -------
    matplotlib.figure.Figure or matplotlib.axes.Axes
    """
    _check_ds(ds)
    sub = _one_run(ds, run)
    time = sub["time"].values
    series: dict[str, tuple[NDArray, str]] = {}
    for key in ("S", "S_tilde", "V", "S_hat", "S_tilde_hat", "V_hat"):
        name = f"lyapunov_{key}"
        if name not in sub:
            continue
        v = np.asarray(_values(sub, name), dtype=float)
        label = _LYAPUNOV_LABELS[key]
        vmin = float(np.nanmin(v)) if v.size else 0.0
        scale = float(np.nanmax(np.abs(v))) if v.size else 0.0
        if vmin < -1e-12 * max(scale, 1.0):
            v = v - vmin
            label = f"{key} − min_t {key} (min = {vmin:.4g}, < 0)"
        series[key] = (v, label)
    fig, ax = _new_axes(ax, _SERIES_SIZE)
    peak = max((float(np.nanmax(v)) for v, _ in series.values() if v.size), default=0.0)
    floor = 1e-14 * peak if peak > 0 else 1e-12 * float(ds.attrs.get("radius", 1.0)) ** 2
    main = _LAW_LYAPUNOV.get(str(ds.attrs.get("law", "")))
    if main is not None and "estimator" in ds.attrs:
        main += "_hat"
    for key, (v, label) in series.items():
        if np.all(v == 0):
            label += " (≡ 0)"
        ax.plot(time, _positive(v, floor), lw=2.0 if key == main else 1.0,
                label=label + (" — the law's" if key == main else ""))
    if not series:
        ax.text(0.5, 0.5, "no Lyapunov series recorded", ha="center", transform=ax.transAxes)
    elif peak <= 0:
        note = ("identically zero: a single vehicle is always on its own circle (P c = 0)"
                if sub.sizes["vehicle"] == 1 else "identically zero")
        ax.text(0.5, 0.6, note, ha="center", transform=ax.transAxes, fontsize=9)
    ax.set_yscale("log")
    ax.set_xlabel("time t [s]")
    ax.set_ylabel("Lyapunov function [m²]")
    ax.grid(True, which="both", lw=0.3, alpha=0.5)
    _legend(ax, loc="upper right")
    ax.set_title(_title(ds, f"Lyapunov functions (log scale, floor {floor:.1e})", run),
                 fontsize=9)
    return _out(fig, ax)


# --------------------------------------------------------------------------- estimation


def plot_estimated_tracks(ds: xr.Dataset, run: int = 0, t_range: tuple[float, float] | None = None,
                          ax: Axes | None = None) -> Figure | Axes:
    """True (light) and estimated (dark) tracks, and noisy measurements if any (Figs. 4.1-4.3).

    Parameters
    ----------
    ds : xarray.Dataset
        A result Dataset of a run with an estimator (variables ``r_hat_x``, ``r_hat_y``).
    run : int, optional
        Which run of a batch to draw. Default 0.
    t_range : (float, float), optional
        Time window; default the whole run.
    ax : matplotlib.axes.Axes, optional
        Draw into this Axes instead of a new Figure.
    """
    _check_ds(ds)
    if "r_hat_x" not in ds:
        raise ValueError("plot_estimated_tracks needs a run with an estimator ([estimation])")
    sub = _one_run(ds, run)
    time = sub["time"].values
    lo, hi = (time[0], time[-1]) if t_range is None else t_range
    sel = (time >= lo) & (time <= hi)
    if np.count_nonzero(sel) < 1:
        raise ValueError(f"no samples in the window {t_range}")
    fig, ax = _new_axes(ax, _TRACK_SIZE)
    n = sub.sizes["vehicle"]
    colors = _vehicle_colors(n)
    x, y = _values(sub, "x")[sel], _values(sub, "y")[sel]
    xh, yh = _values(sub, "r_hat_x")[sel], _values(sub, "r_hat_y")[sel]
    noisy = "noise_kind" in ds.attrs and "r_measured_x" in sub
    for k in range(n):
        if noisy:
            ax.plot(_values(sub, "r_measured_x")[sel, k], _values(sub, "r_measured_y")[sel, k],
                    ".", ms=1.0, color="tab:red", alpha=0.25,
                    label="measured r + g (4.25)" if k == 0 else None)
        ax.plot(x[:, k], y[:, k], color=colors[k], lw=2.2, alpha=0.35,
                label="actual r" if k == 0 else None)
        ax.plot(xh[:, k], yh[:, k], color=colors[k], lw=0.9,
                label="estimated r^ (4.2)" if k == 0 else None)
    ax.set_aspect("equal", adjustable="datalim")
    ax.set_xlabel("x (east) [m]")
    ax.set_ylabel("y (north) [m]")
    ax.grid(True, lw=0.3, alpha=0.5)
    _legend(ax, loc="upper right")
    ax.set_title(_title(ds, f"actual and estimated tracks, t ∈ [{lo:g}, {hi:g}] s", run),
                 fontsize=9)
    return _out(fig, ax)


def plot_estimator_errors(ds: xr.Dataset, run: int = 0, vehicle: int | None = None,
                          lemma8: dict[str, float] | None = None,
                          ax: Axes | None = None) -> Figure | Axes:
    """Estimator errors |z1| = |r^ - r|, |z2| = |f^ - f| of a vehicle vs time (Figs. 4.1-4.3).

    With ``lemma8`` (from :func:`flowfleet.estimation.lemma8.lemma8_constants`) the
    exponential envelopes (4.29) and the ultimate bound (4.31) are drawn as in Fig. 4.3(b).

    Parameters
    ----------
    ds : xarray.Dataset
        A result Dataset of a run with an estimator.
    run : int, optional
        Which run. Default 0.
    vehicle : int, optional
        Which vehicle; default the dissertation's k = 3 (index 2) when it exists.
    lemma8 : dict, optional
        Lemma 8 constants with keys ``c1``, ``c2``, ``envelope_rate``, ``ultimate_bound``.
    ax : matplotlib.axes.Axes, optional
        Draw into this Axes instead of a new Figure.
    """
    _check_ds(ds)
    if "z1_x" not in ds:
        raise ValueError("plot_estimator_errors needs a run with an estimator ([estimation])")
    sub = _one_run(ds, run)
    n = sub.sizes["vehicle"]
    k = (2 if n > 2 else 0) if vehicle is None else int(vehicle)
    time = sub["time"].values
    z1 = np.hypot(_values(sub, "z1_x")[:, k], _values(sub, "z1_y")[:, k])
    z2 = np.hypot(_values(sub, "z2_x")[:, k], _values(sub, "z2_y")[:, k])
    fig, ax = _new_axes(ax, _SERIES_SIZE)
    ax.plot(time, z1, color="black", lw=1.0, label="|z1| = |r^ - r| [m]")
    ax.plot(time, z2, color="tab:blue", lw=1.0, label="|z2| = |f^ - f| [m/s]")
    if lemma8 is not None:
        gain = np.sqrt(lemma8["c2"] / lemma8["c1"])
        rate = lemma8["envelope_rate"]
        # (4.29) bounds the vector z = (z1, z2), hence each component, by one envelope
        z0 = float(np.hypot(z1[0], z2[0]))
        env = gain * z0 * np.exp(-abs(rate) * (time - time[0]))
        ax.plot(time, env, "--", color="tab:gray", lw=1.0,
                label=f"envelope (4.29): {gain * z0:.4g} e^(-{abs(rate):.3g} t)")
        ax.axhline(lemma8["ultimate_bound"], color="tab:red", lw=1.0,
                   label=f"ultimate bound (4.31) = {lemma8['ultimate_bound']:.4g}")
    ax.set_yscale("log")
    ax.set_xlabel("time t [s]")
    ax.set_ylabel("estimator error")
    ax.grid(True, which="both", lw=0.3, alpha=0.5)
    _legend(ax, loc="upper right")
    ax.set_title(_title(ds, f"estimator errors of vehicle k = {k + 1}", run), fontsize=9)
    return _out(fig, ax)


# --------------------------------------------------------------------------- flow coefficients

#: Color of the estimated-flow arrows (the dissertation's gold arrows, Fig. 5.6(a)).
_ESTIMATE_COLOR = "goldenrod"
#: Color of the actual-flow arrows (gray, Fig. 5.6(a)).
_ACTUAL_COLOR = "0.45"
#: Most coefficients labelled one by one in :func:`plot_coefficient_errors`.
_MAX_COEFFICIENT_LABELS = 12


def _coefficient_names(ds: xr.Dataset, size: int) -> list[str]:
    """``a1 .. al`` (1-based as in (5.1)); with the ``(j, k)`` modes of a cosine basis (5.10)."""
    try:
        basis = _metrics._estimator_basis(ds)
    except ValueError:
        basis = None
    indices = getattr(basis, "indices", None)
    if indices is not None and len(indices) == size:
        return [f"a{n + 1} (j={j}, k={k})" for n, (j, k) in enumerate(indices)]
    return [f"a{n + 1}" for n in range(size)]


def plot_coefficient_errors(ds: xr.Dataset, run: int = 0, vehicle: int = -1,
                            ax: Axes | None = None) -> Figure | Axes:
    """Each coefficient's error |a^_k,n - a_n| vs time for one vehicle (Figs. 5.2(b)-5.5(b)).

    Drawn on a log axis, clipped at a tiny positive floor (``1e-12`` times the largest
    error or coefficient) so that exact convergence shows. When the true flow is not in
    the estimator's basis (no true coefficients, e.g. Fig. 5.6) the estimates a^_k,n
    themselves are drawn instead on a linear axis: real parts solid, imaginary parts
    dashed (when any is nonzero).

    Parameters
    ----------
    ds : xarray.Dataset
        A result Dataset of a run with a basis-function flow estimator (variables
        ``a_hat_re``, ``a_hat_im``).
    run : int, optional
        Which run of a batch to draw. Default 0.
    vehicle : int, optional
        Which vehicle; default the last (the dissertation's k = 15 of N = 15).
    ax : matplotlib.axes.Axes, optional
        Draw into this Axes instead of a new Figure.

    Returns
    -------
    matplotlib.figure.Figure or matplotlib.axes.Axes

    Raises
    ------
    ValueError
        If the Dataset holds no coefficient estimates.
    IndexError
        If ``run`` or ``vehicle`` is out of range.
    """
    _check_ds(ds)
    _metrics._require_coefficients(ds, "plot_coefficient_errors")
    sub = _one_run(ds, run)
    k = _metrics._index(vehicle, sub.sizes["vehicle"], "vehicle", "vehicle(s)")
    time = sub["time"].values
    dims = ("time", "run", "vehicle", "coefficient")
    a_hat = (sub["a_hat_re"].transpose(*dims).values[:, 0, k]
             + 1j * sub["a_hat_im"].transpose(*dims).values[:, 0, k])  # (time, l)
    size = a_hat.shape[1]
    a_true = _metrics._true_coefficients(ds)
    names = _coefficient_names(ds, size)
    labelled = size <= _MAX_COEFFICIENT_LABELS
    colors = _vehicle_colors(size)
    fig, ax = _new_axes(ax, _SERIES_SIZE)
    if a_true is not None:
        err = np.abs(a_hat - a_true[None, :])
        finite = err[np.isfinite(err)]
        peak = float(finite.max()) if finite.size else 0.0
        floor = 1e-12 * max(peak, float(np.max(np.abs(a_true), initial=0.0)), 1e-300)
        for n in range(size):
            mode = names[n][len(f"a{n + 1}"):]  # " (j=.., k=..)" of a cosine basis
            label = f"|â{n + 1} − a{n + 1}|{mode}" + (" (≡ 0)" if np.all(err[:, n] == 0) else "")
            ax.plot(time, _positive(err[:, n], floor), color=colors[n], lw=1.0,
                    label=label if labelled else None)
        final = err[-1]
        ax.plot([], [], " ", label=f"final max_n error = {np.nanmax(final):.3g}"
                if np.any(np.isfinite(final)) else "final error: not finite")
        ax.set_yscale("log")
        ax.set_ylabel("coefficient error |â_k,n − a_n|")
        what = f"coefficient errors of vehicle k = {k + 1} (log scale, floor {floor:.1e})"
    else:
        imaginary = bool(np.any(np.nan_to_num(a_hat.imag) != 0))
        for n in range(size):
            ax.plot(time, a_hat[:, n].real, color=colors[n], lw=1.0,
                    label=names[n] if labelled else None)
            if imaginary:
                ax.plot(time, a_hat[:, n].imag, color=colors[n], lw=1.0, ls="--")
        ax.plot([], [], color="0.3", lw=1.0, label="solid: Re â_k,n")
        if imaginary:
            ax.plot([], [], color="0.3", lw=1.0, ls="--", label="dashed: Im â_k,n")
        ax.axhline(0.0, color="k", lw=0.5)
        ax.set_ylabel("coefficient estimate â_k,n")
        what = (f"coefficient estimates of vehicle k = {k + 1} "
                "(true flow not in the basis: no true coefficients)")
    if not labelled:
        ax.plot([], [], " ", label=f"{size} coefficients (colors from a1 to a{size})")
    ax.set_xlabel("time t [s]")
    ax.grid(True, which="both", lw=0.3, alpha=0.5)
    _legend(ax, loc="upper left", bbox_to_anchor=(1.02, 1.0), borderaxespad=0.0)
    ax.set_title(_title(ds, what, run), fontsize=9)
    return _out(fig, ax)


def _time_index(sub: xr.Dataset, time_index: int) -> int:
    return _metrics._index(time_index, sub.sizes["time"], "time_index", "time sample(s)")


def plot_flow_comparison(ds: xr.Dataset, run: int = 0, vehicle: int = -1, time_index: int = -1,
                         grid: int = 15, ax: Axes | None = None) -> Figure | Axes:
    """Formation tracks with the actual (gray) and estimated (gold) flow arrows, Fig. 5.6(a).

    The tracks up to sample ``time_index`` are drawn light, the positions at that
    sample as dots (the chosen vehicle as a star). Both flows are evaluated on a
    ``grid x grid`` lattice over the Dataset's ``region`` (see
    :func:`flowfleet.metrics.estimated_flow_field`) and drawn to the same scale, the
    longest arrow being 90 % of the lattice spacing.

    Parameters
    ----------
    ds : xarray.Dataset
        A result Dataset of a run with a basis-function flow estimator.
    run : int, optional
        Which run of a batch to draw. Default 0.
    vehicle : int, optional
        Whose estimate to draw; default the last vehicle (the dissertation's k = 15).
    time_index : int, optional
        Time sample; default the last.
    grid : int, optional
        Arrows per axis. Default 15.
    ax : matplotlib.axes.Axes, optional
        Draw into this Axes instead of a new Figure.

    Returns
    -------
    matplotlib.figure.Figure or matplotlib.axes.Axes

    Raises
    ------
    ValueError
        If the Dataset holds no coefficient estimates, or ``grid < 2``.
    IndexError
        If ``run``, ``vehicle`` or ``time_index`` is out of range.
    """
    _check_ds(ds)
    gx, gy, f, f_hat = _metrics.estimated_flow_field(ds, run, vehicle, time_index, grid)
    sub = _one_run(ds, run)
    n = sub.sizes["vehicle"]
    k = _metrics._index(vehicle, n, "vehicle", "vehicle(s)")
    i = _time_index(sub, time_index)
    t = float(sub["time"].values[i])
    x = _values(sub, "x")[: i + 1]
    y = _values(sub, "y")[: i + 1]
    x0, x1, y0, y1 = float(gx[0, 0]), float(gx[0, -1]), float(gy[0, 0]), float(gy[-1, 0])

    fig, ax = _new_axes(ax, _TRACK_SIZE)
    colors = _vehicle_colors(n)
    for j in range(n):
        ax.plot(x[:, j], y[:, j], color=colors[j], lw=0.8, alpha=0.35, zorder=3)
    ax.plot([], [], color="0.5", lw=0.8, alpha=0.5, label=f"tracks to t = {t:.4g} s")
    others = [j for j in range(n) if j != k]
    ax.scatter(x[-1, others], y[-1, others], s=18, c=[colors[j] for j in others],
               edgecolors="k", linewidths=0.4, zorder=5, label="positions at t")
    ax.scatter(x[-1, k], y[-1, k], s=90, marker="*", c=[colors[k]], edgecolors="k",
               linewidths=0.6, zorder=6, label=f"vehicle k = {k + 1} (its estimate)")

    speeds = np.concatenate([np.abs(f).ravel(), np.abs(f_hat).ravel()])
    speeds = speeds[np.isfinite(speeds)]
    peak = float(speeds.max()) if speeds.size else 0.0
    spacing = min((x1 - x0) / (gx.shape[1] - 1), (y1 - y0) / (gy.shape[0] - 1))
    if peak > 0.0:
        scale = peak / (0.9 * spacing)
        # the gold arrows are drawn thinner, over the gray ones, so both stay visible
        for field, color, label, z, width in (
                (f, _ACTUAL_COLOR, "actual flow f", 1, 0.0045),
                (f_hat, _ESTIMATE_COLOR, "estimated flow f^_k", 2, 0.0022)):
            ax.quiver(gx, gy, field.real, field.imag, angles="xy", scale_units="xy",
                      scale=scale, color=color, width=width, zorder=z)
            ax.plot([], [], color=color, lw=2.5, label=f"{label} (arrows)")
        ax.text(0.01, 0.01, f"arrows to scale: longest = {peak:.3g} m/s", fontsize=7,
                transform=ax.transAxes, va="bottom")
    else:
        ax.text(0.5, 0.5, "actual and estimated flows are zero over the region",
                ha="center", transform=ax.transAxes)
    ax.add_patch(Rectangle((x0, y0), x1 - x0, y1 - y0, fill=False, ls=":", lw=0.8,
                           color="k", zorder=0, label="assessment region"))
    xs = np.concatenate([x.ravel(), [x0, x1]])
    ys = np.concatenate([y.ravel(), [y0, y1]])
    lo_x, hi_x = float(np.nanmin(xs)), float(np.nanmax(xs))
    lo_y, hi_y = float(np.nanmin(ys)), float(np.nanmax(ys))
    pad = 0.04 * max(hi_x - lo_x, hi_y - lo_y)
    ax.set_xlim(lo_x - pad, hi_x + pad)
    ax.set_ylim(lo_y - pad, hi_y + pad)
    ax.set_aspect("equal", adjustable="box")
    ax.set_xlabel("x (east) [m]")
    ax.set_ylabel("y (north) [m]")
    _legend(ax, loc="upper left", bbox_to_anchor=(1.02, 1.0), borderaxespad=0.0)
    ax.set_title(_title(ds, f"actual (gray) and estimated (gold) flow of vehicle k = {k + 1}, "
                            f"t = {t:.4g} s", run), fontsize=9)
    return _out(fig, ax)


def plot_flow_percent_error(ds: xr.Dataset, run: int = 0, vehicle: int = -1,
                            time_index: int = -1, grid: int = 41,
                            ax: Axes | None = None) -> Figure | Axes:
    """Map of the percent flowfield error of one vehicle's estimate, Fig. 5.6(b).

    ``100 |f^_k - f| / rms_region |f|`` over the Dataset's ``region`` (see
    :func:`flowfleet.metrics.flow_percent_error`: relative to the RMS true flow speed
    over the region, so the map stays finite where ``f`` vanishes), with a colorbar,
    the region mean in the title and the vehicles' positions at that time.

    Parameters
    ----------
    ds : xarray.Dataset
        A result Dataset of a run with a basis-function flow estimator.
    run : int, optional
        Which run of a batch to draw. Default 0.
    vehicle : int, optional
        Whose estimate; default the last vehicle (the dissertation's k = 15).
    time_index : int, optional
        Time sample; default the last.
    grid : int, optional
        Grid points per axis. Default 41.
    ax : matplotlib.axes.Axes, optional
        Draw into this Axes instead of a new Figure (the colorbar takes room from it).

    Returns
    -------
    matplotlib.figure.Figure or matplotlib.axes.Axes

    Raises
    ------
    ValueError
        If the Dataset holds no coefficient estimates, or ``grid < 2``.
    IndexError
        If ``run``, ``vehicle`` or ``time_index`` is out of range.
    """
    _check_ds(ds)
    gx, gy, f, f_hat = _metrics.estimated_flow_field(ds, run, vehicle, time_index, grid)
    percent, mean = _metrics._percent_error(f, f_hat)
    sub = _one_run(ds, run)
    n = sub.sizes["vehicle"]
    k = _metrics._index(vehicle, n, "vehicle", "vehicle(s)")
    i = _time_index(sub, time_index)
    t = float(sub["time"].values[i])
    fig, ax = _new_axes(ax, (7.4, 6.0))
    finite = percent[np.isfinite(percent)]
    vmax = float(finite.max()) if finite.size and finite.max() > 0 else 1.0
    mesh = ax.pcolormesh(gx, gy, percent, shading="nearest", cmap="viridis", vmin=0.0,
                         vmax=vmax)
    ax.figure.colorbar(mesh, ax=ax, label="flow error 100 |f^_k − f| / rms|f|  [%]")
    if not finite.size:
        ax.text(0.5, 0.5, "undefined: the true flow is zero over the region", ha="center",
                transform=ax.transAxes, color="w")
    xk, yk = _values(sub, "x")[i], _values(sub, "y")[i]
    x0, x1, y0, y1 = float(gx[0, 0]), float(gx[0, -1]), float(gy[0, 0]), float(gy[-1, 0])
    inside = (xk >= x0) & (xk <= x1) & (yk >= y0) & (yk <= y1)
    others = inside & (np.arange(n) != k)
    ax.scatter(xk[others], yk[others], s=12, c="w", edgecolors="k", linewidths=0.4, zorder=3,
               label="vehicles at t")
    if inside[k]:
        ax.scatter(xk[k], yk[k], s=80, marker="*", c="w", edgecolors="k", linewidths=0.6,
                   zorder=4, label=f"vehicle k = {k + 1}")
    ax.set_xlim(x0, x1)
    ax.set_ylim(y0, y1)
    ax.set_aspect("equal", adjustable="box")
    ax.set_xlabel("x (east) [m]")
    ax.set_ylabel("y (north) [m]")
    _legend(ax, loc="upper right")
    mean_text = f"{mean:.3g} %" if math.isfinite(mean) else "undefined"
    ax.set_title(_title(ds, f"percent flow error of vehicle k = {k + 1}, t = {t:.4g} s; "
                            f"region mean {mean_text}", run), fontsize=9)
    return _out(fig, ax)


# --------------------------------------------------------------------------- convergence


def plot_convergence(ds: xr.Dataset, run: int = 0, ax: Axes | None = None) -> Figure | Axes:
    """Formation metrics vs time with their tolerances, on a log axis.

    Draws center spread (3.3), radius error, center offset from c0 (prescribed center
    only) and splay error (time-splay only) of :mod:`flowfleet.metrics`, each with its
    tolerance as a dashed line of the same color (``metrics_*_tolerance`` times the
    radius, or times ``2 pi / N`` for the splay error), and the convergence time when
    all of them stay within tolerance to the end.

    Parameters
    ----------
    ds : xarray.Dataset
        A result Dataset.
    run : int, optional
        Which run of a batch to draw. Default 0.
    ax : matplotlib.axes.Axes, optional
        Draw into this Axes instead of a new Figure.

    Returns
    -------
    matplotlib.figure.Figure or matplotlib.axes.Axes
    """
    _check_ds(ds)
    sub = _one_run(ds, run)
    time = sub["time"].values
    a = ds.attrs
    radius = float(a["radius"])
    n = sub.sizes["vehicle"]
    rows: list[tuple[str, NDArray, float]] = [
        ("center spread max|c_k − mean c|", _metrics.center_spread(sub)[:, 0],
         float(a.get("metrics_center_tolerance", 0.05)) * radius),
        ("radius error max| |r_k − c| − 1/|ω0| |", _metrics.radius_error(sub)[:, 0],
         float(a.get("metrics_radius_tolerance", 0.05)) * radius),
    ]
    if "center_x" in a:
        rows.append(("center offset max|c_k − c0|", _metrics.center_offset(sub)[:, 0],
                     float(a.get("metrics_offset_tolerance", 0.05)) * radius))
    if "psi" in sub:
        rows.append(("splay error [rad]", _metrics.splay_error(sub)[:, 0],
                     float(a.get("metrics_splay_tolerance", 0.05)) * _TWO_PI / n))
    fig, ax = _new_axes(ax, _SERIES_SIZE)
    peak = max(float(np.nanmax(v)) for _, v, _ in rows)
    floor = 1e-12 * max(peak, radius, 1.0)
    colors = _vehicle_colors(10)
    for j, (label, v, tol) in enumerate(rows):
        ax.plot(time, _positive(v, floor), color=colors[j], lw=1.1,
                label=label + (" (≡ 0)" if np.all(v == 0) else ""))
        ax.axhline(tol, color=colors[j], ls="--", lw=0.9, alpha=0.8)
    ax.plot([], [], color="0.3", ls="--", lw=0.9, label="tolerances (same color)")
    ind = _metrics.convergence_indicator(sub)
    combined = np.max(np.stack([v[:, 0] for v in ind.values()]), axis=0)
    ttc = _metrics.time_to_converge(time, combined[:, None])[0]
    if np.isfinite(ttc):
        ax.axvline(ttc, color="k", ls=":", lw=1.0, label=f"within tolerance from t = {ttc:.4g} s")
    else:
        ax.plot([], [], " ", label="not within tolerance at the end")
    ax.set_yscale("log")
    ax.set_xlabel("time t [s]")
    ax.set_ylabel("formation error [m] (splay: rad)")
    ax.grid(True, which="both", lw=0.3, alpha=0.5)
    _legend(ax, loc="best")
    ax.set_title(_title(ds, "convergence to the formation", run), fontsize=9)
    return _out(fig, ax)


# --------------------------------------------------------------------------- files


def _lemma8_of(ds: xr.Dataset) -> dict[str, float] | None:
    """Lemma 8 constants recorded in a noisy uniform-observer run's attributes, if any."""
    keys = ("c1", "c2", "envelope_rate", "ultimate_bound")
    if all(f"lemma8_{k}" in ds.attrs for k in keys):
        return {k: float(ds.attrs[f"lemma8_{k}"]) for k in keys}
    return None


def _save_png(fig: Figure, path: Path, dpi: int) -> Path:
    """Save ``fig`` to ``path`` atomically (temporary ``.partial-*`` file, then rename)."""
    fd, tmp = tempfile.mkstemp(prefix=".partial-", suffix=".png", dir=path.parent)
    try:
        with os.fdopen(fd, "wb") as fh:
            fig.savefig(fh, format="png", dpi=dpi)
        os.chmod(tmp, 0o644)
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
    finally:
        fig.clear()
    return path


def scenario_figures(ds: xr.Dataset, out_dir: str | os.PathLike[str],
                     run: int = 0, dpi: int = DPI) -> list[Path]:
    """Write the PNG panels of the dissertation's figure for this Dataset's law.

    Always ``tracks.png`` (whole run), ``tracks_start.png`` (first 10 % of the run, the
    initial convergence of Fig. 3.2(a)), ``tracks_end.png`` (the last ``2 pi R / v0``
    seconds, about one revolution, Fig. 3.2(b)), ``turn_rate.png`` (Fig. 3.3(b)),
    ``lyapunov.png`` and ``convergence.png``; ``phase_differences.png`` (Fig. 3.2(c))
    when the Dataset holds time phases; ``max_turn_rate_vs_radius.png`` (Fig. 3.3(a))
    for steady uniform flows, with the ``u_max`` bound when it is finite. Runs with an
    estimator add ``estimated_tracks.png``, ``estimated_tracks_start.png`` and
    ``estimator_errors.png``; runs with a basis-function flow estimator (variable
    ``a_hat_re``, ch. 5) add ``coefficient_errors.png`` (Figs. 5.2(b), 5.3(b), 5.5(b)),
    ``flow_comparison.png`` (Fig. 5.6(a)) and ``flow_percent_error.png`` (Fig. 5.6(b)),
    all for the last vehicle at the final time. Each file is written to a
    ``.partial-*`` temporary in ``out_dir`` and renamed when complete.

    Parameters
    ----------
    ds : xarray.Dataset
        A result Dataset.
    out_dir : path
        Folder for the PNGs (created if missing).
    run : int, optional
        Which run of a batch to draw. Default 0.
    dpi : int, optional
        Resolution. Default :data:`DPI`.

    Returns
    -------
    list of pathlib.Path
        The files written, in the order above.
    """
    _check_ds(ds)
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    time = ds["time"].values
    t0, t1 = float(time[0]), float(time[-1])
    radius = float(ds.attrs["radius"])
    v0 = float(ds.attrs.get("v0", 1.0))
    start_end = t0 + TRACKS_START_FRACTION * (t1 - t0)
    if np.count_nonzero(time <= start_end) < 2:
        start_end = float(time[min(1, time.size - 1)])
    end_start = max(t0, t1 - _TWO_PI * radius / v0)

    jobs: list[tuple[str, Any]] = [
        ("tracks.png", lambda: plot_tracks(ds, run)),
        ("tracks_start.png", lambda: plot_tracks(ds, run, t_range=(t0, start_end))),
        ("tracks_end.png", lambda: plot_tracks(ds, run, t_range=(end_start, t1))),
        ("turn_rate.png", lambda: plot_turn_rate(ds, run)),
        ("lyapunov.png", lambda: plot_lyapunov(ds, run)),
        ("convergence.png", lambda: plot_convergence(ds, run)),
    ]
    if "psi" in ds:
        jobs.append(("phase_differences.png", lambda: plot_phase_differences(ds, run)))
    if "r_hat_x" in ds:
        lemma8 = _lemma8_of(ds)
        jobs.append(("estimated_tracks.png", lambda: plot_estimated_tracks(ds, run)))
        jobs.append(("estimated_tracks_start.png",
                     lambda: plot_estimated_tracks(ds, run, t_range=(t0, start_end))))
        jobs.append(("estimator_errors.png",
                     lambda: plot_estimator_errors(ds, run, lemma8=lemma8)))
    if "a_hat_re" in ds:
        jobs.append(("coefficient_errors.png", lambda: plot_coefficient_errors(ds, run)))
        jobs.append(("flow_comparison.png", lambda: plot_flow_comparison(ds, run)))
        jobs.append(("flow_percent_error.png", lambda: plot_flow_percent_error(ds, run)))
    beta = _uniform_beta(ds)
    if beta is not None:
        u_max = float(ds.attrs.get("u_max", math.inf))
        r_hi = 100.0
        if math.isfinite(u_max) and u_max > 0:
            r_hi = max(r_hi, 1.3 * (v0 + abs(beta)) ** 2 / (v0 * u_max))
        r_hi = max(r_hi, 1.3 * radius)
        radii = np.linspace(min(5.0, 0.5 * radius), r_hi, 400)
        jobs.append(("max_turn_rate_vs_radius.png", lambda: plot_max_turn_rate_vs_radius(
            beta, radii, v0=v0, u_max=u_max if math.isfinite(u_max) else None,
            mark_radius=radius)))
    paths = []
    for name, make in jobs:
        paths.append(_save_png(make(), out / name, dpi))
    return paths
