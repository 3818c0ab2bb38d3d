"""Formation error series of a result Dataset (chs. 3-4), per time sample and run.

The circle centres c_k (3.1) with their spread (3.3) and their distance to a prescribed
centre, the radius error, the splay error of the time-phases and the observer errors
z1, z2 (4.3). Each is a pure function of the Dataset (see
:mod:`flowfleet.results.dataset`); :mod:`flowfleet.results.metrics` reduces them to the
worst run's final values and :mod:`flowfleet.results.convergence` measures when they
enter their tolerance.
"""

from __future__ import annotations

import numpy as np
import xarray as xr
from numpy.typing import NDArray

__all__ = [
    "centers",
    "center_spread",
    "center_offset",
    "radius_error",
    "splay_error",
    "position_estimate_error",
    "flow_estimate_error",
]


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
