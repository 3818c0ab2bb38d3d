"""Figures of the JSBSim flight tests (:mod:`flowfleet.groundstation.plants.flight_tests`).

Each is a function of the test's Dataset alone and returns a Matplotlib Figure.
"""

from __future__ import annotations

import numpy as np
import xarray as xr
from matplotlib.figure import Figure

__all__ = ["plot_bank_step", "plot_turn_rate_vs_bank"]


def plot_bank_step(ds: xr.Dataset) -> Figure:
    """Bank step response: commanded and measured bank, turn rate, altitude and airspeed."""
    fig = Figure(figsize=(7.0, 6.0), layout="constrained")
    axes = fig.subplots(3, 1, sharex=True)
    t = ds["time"].values
    ax = axes[0]
    ax.plot(t, np.degrees(ds["bank_command"]), "k--", lw=1, label="commanded")
    ax.plot(t, np.degrees(ds["bank"]), lw=1.5, label="measured")
    ax.set_ylabel("bank (deg)")
    ax.legend(loc="lower right")
    ax2 = ax.twinx()
    ax2.plot(t, ds["turn_rate"], color="tab:green", lw=1, label="turn rate")
    ax2.set_ylabel("turn rate (rad/s)", color="tab:green")
    axes[1].plot(t, ds["altitude"], color="tab:red")
    axes[1].axhline(ds.attrs["altitude_command"], color="k", ls="--", lw=0.8)
    axes[1].set_ylabel("altitude (m)")
    axes[2].plot(t, ds["airspeed"], color="tab:purple")
    axes[2].axhline(ds.attrs["airspeed_command"], color="k", ls="--", lw=0.8)
    axes[2].set_ylabel("airspeed (m/s)")
    axes[2].set_xlabel("time (s)")
    for a in axes[1:]:
        a.ticklabel_format(useOffset=False, axis="y")
    fig.suptitle(f"{ds.attrs['aircraft']}: bank step of "
                 f"{np.degrees(ds.attrs['bank_step']):.0f} deg at "
                 f"{ds.attrs['airspeed_command']:g} m/s")
    return fig


def plot_turn_rate_vs_bank(ds: xr.Dataset) -> Figure:
    """Measured steady turn rate against commanded bank and the prediction (7.6), as Fig. 7.6."""
    fig = Figure(figsize=(6.4, 4.4), layout="constrained")
    ax = fig.add_subplot()
    banks = np.degrees(ds["bank_command"].values)
    ax.plot(banks, ds["turn_rate_76"].isel(wind=0), "k-", lw=1.5,
            label="(7.6)  g tan(φ) / v0")
    for i, w in enumerate(ds["wind"].values):
        ax.plot(banks, ds["turn_rate"].isel(wind=i), "o", ms=4, mfc="none" if i else None,
                label=f"JSBSim, wind {w:g} m/s")
    ax.set_xlabel("commanded bank φ (deg)")
    ax.set_ylabel("steady turn rate (rad/s)")
    ax.set_title(f"{ds.attrs['aircraft']} at {ds.attrs['airspeed_command']:g} m/s")
    ax.legend()
    ax.grid(alpha=0.3)
    return fig
