"""Speed of JSBSim aircraft in the loop: aircraft-seconds simulated per wall-clock second.

Target (issue 10): >= 100 aircraft-seconds per second with JSBSim, printed for N = 1, 2
and 10 Aerosonde aircraft at 25 m/s in a veering 5 m/s wind (the rotating flow
5 e^{i 0.01 t}) sampled every FDM step (120 Hz), the bank command changing at the ground
station's 3 Hz. An extra row flies N = 10 in a space- and time-varying field (the same
wind plus a 1.5 m/s periodic field of Fig. 3.1's form, 500 m wavelength, 126 s period),
sampled at every aircraft's own position every FDM step.

Beside it:

* where the time goes, for N = 10: the FDM steps alone (``FGFDMExec.run``), the property
  reads and writes through cached nodes, the flowfield samples and the compiled autopilot
  and bookkeeping kernels, each timed on its own over the same number of steps;
* a peer, as a careful user would write the same loop with the jsbsim package: string
  property access (``fdm["attitude/phi-rad"]``) and the NumPy autopilot
  (:class:`flowfleet.groundstation.plants.autopilot.Autopilot`, vectorized over aircraft), timed in
  the same process, alternating with the plant, median of repeats.

Run: ``python benchmarks/bench_jsbsim.py [--quick]``. Wall-clock; run it on an idle machine.
"""

from __future__ import annotations

import os

for _var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ[_var] = "1"  # one core, set before numpy loads BLAS

import argparse  # noqa: E402
import math  # noqa: E402
import statistics  # noqa: E402
import time  # noqa: E402

import numpy as np  # noqa: E402

from flowfleet.groundstation.plants import jsbsim as jp  # noqa: E402
from flowfleet.groundstation.plants.jsbsim import JSBSimPlant  # noqa: E402
from flowfleet.models.flows import PeriodicFlow, RotatingFlow  # noqa: E402

TARGET = 100.0  # aircraft-seconds per wall-clock second
TICK = 1.0 / 3.0  # ground-station update period (s)
V0, H0 = 25.0, 100.0


def _row(label: str, value: str, target: str = "", verdict: str = "") -> None:
    print(f"  {label:<44s} {value:>14s}   {target:>12s} {verdict}")


def make_plant(n: int, gusts: bool = False) -> JSBSimPlant:
    positions = 400.0 * np.arange(n) + 0j
    flow = RotatingFlow(eta0=5.0, Omega=0.01)
    if gusts:
        flow = flow + PeriodicFlow(amplitude=1.5, time_freq=0.05, space_freq=1 / 500.0,
                                   phase=0.0)
    return JSBSimPlant(positions, np.full(n, math.pi / 2), V0, H0, flow=flow)


def fly_plant(plant: JSBSimPlant, seconds: float) -> float:
    """Wall time to fly ``seconds`` with a bank command every tick."""
    t0 = time.perf_counter()
    t_end = plant.time + seconds
    while plant.time < t_end - 1e-9:
        bank = math.radians(20.0) * math.sin(0.05 * plant.time)
        plant.command_bank(np.full(plant.n_vehicles, bank))
        plant.advance(plant.time + TICK)
        plant.telemetry()
    return time.perf_counter() - t0


def fly_peer(plant: JSBSimPlant, seconds: float) -> float:
    """The same flight written plainly: string property access and the NumPy autopilot."""
    fdms, ap, flow = plant._fdms, plant.autopilot, plant.flow
    n, ft = plant.n_vehicles, 0.3048
    names = jp._READ
    h_ref, v_ref = plant.altitude_ref.copy(), plant.airspeed_ref.copy()
    t = plant.time
    t0 = time.perf_counter()
    steps_per_tick = int(round(TICK / plant.dt))
    t_end = t + seconds
    while t < t_end - 1e-9:
        bank_ref = -np.full(n, math.radians(20.0) * math.sin(0.05 * t))
        for _ in range(steps_per_tick):
            x = np.array([[f[p] for p in names] for f in fdms]).T
            r = jp.local_from_geodetic(x[jp._LAT], x[jp._LON], plant.origin)
            wind = flow.velocity(r, t)
            da, de, dr, dt = ap.step(bank_ref, h_ref, v_ref, x[jp._PHI], x[jp._THETA],
                                     x[jp._P], x[jp._Q], x[jp._R], x[jp._H] * ft,
                                     x[jp._VT] * ft, x[jp._BETA])
            for k, f in enumerate(fdms):
                f["atmosphere/wind-north-fps"] = wind[k].imag / ft
                f["atmosphere/wind-east-fps"] = wind[k].real / ft
                f["fcs/aileron-cmd-norm"] = da[k]
                f["fcs/elevator-cmd-norm"] = de[k]
                f["fcs/rudder-cmd-norm"] = dr[k]
                f["fcs/throttle-cmd-norm"] = dt[k]
                f.run()
            t += plant.dt
    return time.perf_counter() - t0


def breakdown(plant: JSBSimPlant, steps: int) -> dict[str, float]:
    """Seconds per FDM step (all aircraft) of each part of the plant's step, timed alone."""
    out: dict[str, float] = {}
    fdms, getters, setters = plant._fdms, plant._getters, plant._setters
    values = plant._out.ravel().tolist()
    t0 = time.perf_counter()
    for _ in range(steps):
        for f in fdms:
            f.run()
    out["FDM steps (FGFDMExec.run)"] = (time.perf_counter() - t0) / steps
    t0 = time.perf_counter()
    for _ in range(steps):
        np.fromiter((g() for g in getters), dtype=float, count=len(getters))
        for s, v in zip(setters, values, strict=True):
            s(v)
    out["property reads + writes (cached nodes)"] = (time.perf_counter() - t0) / steps
    t0 = time.perf_counter()
    for _ in range(steps):
        plant.flow.velocity(plant.position, 0.0)
    out["flowfield samples"] = (time.perf_counter() - t0) / steps
    t0 = time.perf_counter()
    wind = plant.flow.velocity(plant.position, 0.0)
    lat0, lon0, k_e, k_n = plant._frame
    for _ in range(steps):
        jp._control_step(plant._G, plant._trim_rows, plant._trim_surfaces, plant._limit,
                         plant._ref, plant._x, plant.origin[2], plant._integ.copy(), plant.dt,
                         wind, plant._meas, plant._ctl, plant._out)
        jp._observe_step(plant._x, lat0, lon0, k_e, k_n, 0.0, plant.position.copy(),
                         plant.wind_estimate.copy(), 10.0, plant._stall_time.copy(), plant.dt)
    out["autopilot + bookkeeping kernels"] = (time.perf_counter() - t0) / steps
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="shorter flights, fewer repeats")
    args = ap.parse_args()
    seconds, repeats = (10.0, 3) if args.quick else (30.0, 5)
    print(f"JSBSim in the loop: Aerosonde at {V0:g} m/s, veering 5 m/s wind sampled every "
          f"FDM step (120 Hz), bank command at {1 / TICK:g} Hz; {seconds:g} s flights, "
          f"median of {repeats}")
    _row("aircraft", "aircraft-s / s", "target", "")
    for n in (1, 2, 10):
        t0 = time.perf_counter()
        plant = make_plant(n)
        setup = time.perf_counter() - t0
        fly_plant(plant, 1.0)  # warm-up (compiled kernels are cached after the first run)
        rates, peer = [], []
        for _ in range(repeats):  # alternate plant and peer
            rates.append(n * seconds / fly_plant(plant, seconds))
            peer.append(n * (seconds / 3) / fly_peer(plant, seconds / 3))
        rate, prate = statistics.median(rates), statistics.median(peer)
        verdict = "MET" if rate >= TARGET else "NOT MET"
        _row(f"N = {n:2d}  JSBSimPlant", f"{rate:,.0f}", f">= {TARGET:g}", verdict)
        _row(f"N = {n:2d}  peer (string properties, NumPy AP)", f"{prate:,.0f}", "",
             f"plant is {rate / prate:.1f}x faster")
        _row(f"N = {n:2d}  set-up (load, trim, linearize)", f"{setup:.2f} s")
        plant.close()
    plant = make_plant(10, gusts=True)
    fly_plant(plant, 1.0)
    rate = statistics.median(10 * seconds / fly_plant(plant, seconds) for _ in range(repeats))
    _row("N = 10  + periodic gust field (per position)", f"{rate:,.0f}", f">= {TARGET:g}",
         "MET" if rate >= TARGET else "NOT MET")
    plant.close()
    plant = make_plant(10, gusts=True)
    fly_plant(plant, 1.0)
    steps = 600 if args.quick else 2400
    parts = breakdown(plant, steps)
    total = sum(parts.values())
    print("where the time of one FDM step goes (N = 10 with the gust field, each part alone):")
    for label, sec in parts.items():
        _row(label, f"{sec * 1e6:,.1f} us", f"{100 * sec / total:.0f} %")
    plant.close()


if __name__ == "__main__":
    main()
