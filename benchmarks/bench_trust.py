"""Cost of trusting a run: the divergence test and the integration-error estimate per step,
and the figures of a 10^5-vehicle run.

1. The RK4 loop of :func:`flowfleet.engines.simulation.simulate` (divergence test every step, full
   test every 16 steps, step doubling on sampled steps) against the same loop without
   them, written the plain way around the same step function: alternating runs, median of
   repeats of the process CPU time, at N = 5 for fig3.2 (time-splay) and fig4.1 (observer
   in the loop).
   Target: at most 10 % dearer.
2. The ground-station loop of ch. 7 (hil7.12, a batch of 20 runs on the particle plant)
   with its divergence guard (station outputs every tick, plant state every sample)
   against the same loop without it, alternating, median of the process CPU time.
   Target: at most 10 % dearer.
3. ``scenario_figures`` of a 10^5-vehicle time-splay run. Target: well under a minute.

Run: ``python benchmarks/bench_trust.py [--quick]`` (quick: 2 x 10^4 vehicles). Timings are
wall-clock on whatever machine runs this; run it on an idle machine.
"""

from __future__ import annotations

import argparse
import copy
import statistics
import tempfile
import time
import warnings

import numpy as np

from flowfleet.config import parse_scenario
from flowfleet.config.builders import build_simulation
from flowfleet.config.scenarios import load_scenario
from flowfleet.core.errors import IntegrationErrorWarning
from flowfleet.core.memory import retain_heap_memory
from flowfleet.engines.simulation import SimulationSettings, _rk4_step, simulate
from flowfleet.figures import scenario_figures
from flowfleet.runs.scenario import run

TARGET_OVERHEAD = 1.10  # guarded loop / plain loop
TARGET_FIGURES_S = 60.0  # all figures of a 10^5-vehicle run


def _row(label: str, value: str, target: str = "", verdict: str = "") -> None:
    print(f"  {label:<56s} {value:>14s}   {target:>12s} {verdict}")


def plain_loop(model, r0, th0, dt: float, n_steps: int) -> None:
    """RK4 around the same step function, no divergence test, no error estimate: the
    loop as it was before them (estimator hooks and the peak turn rate included, no
    samples, as the guarded run records only its first and last)."""
    rng = np.random.default_rng(0)
    r = np.array(r0, dtype=complex)
    z = np.exp(1j * np.asarray(th0, dtype=float))
    est = {} if model.estimator is None else model.estimator.initial_state(r, z, rng)
    peak = np.zeros(r.shape[0])
    for step in range(n_steps):
        t = step * dt
        if model.estimator is not None:
            model.estimator.begin_step(t, r, rng)
        r, z, est, u = _rk4_step(t, dt, r, z, est, model, None)
        np.maximum(peak, np.max(np.abs(u), axis=-1), out=peak)
        if model.estimator is not None:
            est = model.estimator.end_step(t + dt, r, z, est, rng)


def bench_overhead(quick: bool) -> None:
    print("divergence test + step doubling, per RK4 step at N = 5")
    n_steps = 1000 if quick else 2500
    repeats = 5 if quick else 11
    for name in ("fig3.2", "fig4.1"):
        model, r0, th0, settings, _ = build_simulation(load_scenario(name))
        dt = settings.dt
        guarded = SimulationSettings(n_steps * dt, dt, n_steps * dt)
        times = {"guarded": [], "plain": []}
        # CPU time of this process: on a shared machine it is less disturbed by the
        # others than the wall clock
        for _ in range(repeats):
            start = time.process_time()
            with np.errstate(all="ignore"):
                plain_loop(model, r0, th0, dt, n_steps)
            times["plain"].append(time.process_time() - start)
            start = time.process_time()
            simulate(model, r0, th0, guarded)
            times["guarded"].append(time.process_time() - start)
        g = statistics.median(times["guarded"]) / n_steps
        p = statistics.median(times["plain"]) / n_steps
        ratio = g / p
        _row(f"{name}: guarded {g * 1e6:.0f} us/step, plain {p * 1e6:.0f} us/step",
             f"{ratio:.3f} x", f"<= {TARGET_OVERHEAD:.2f} x",
             "MET" if ratio <= TARGET_OVERHEAD else "NOT MET")


def bench_loop_guard(quick: bool) -> None:
    from flowfleet.runs.groundstation import build_groundstation, run_groundstation

    runs = 20
    t_final = 100.0 if quick else 300.0
    repeats = 3 if quick else 7
    print(f"ground-station loop guard (ch. 7): hil7.12, {runs} runs x 2 aircraft, "
          f"{t_final:g} s")
    cfg = load_scenario("hil7.12").with_values({"aircraft.plant": "particle",
                                                "simulation.t_final": t_final,
                                                "fleet.runs": runs})
    times = {"guarded": [], "plain": []}
    for _ in range(repeats):
        for kind in ("plain", "guarded"):
            prepared = build_groundstation(cfg)
            if kind == "plain":
                prepared.guard = None
            start = time.process_time()
            run_groundstation(cfg, prepared=prepared)
            times[kind].append(time.process_time() - start)
    g, p = statistics.median(times["guarded"]), statistics.median(times["plain"])
    ratio = g / p
    _row(f"hil7.12: guarded {g:.2f} s, plain {p:.2f} s", f"{ratio:.3f} x",
         f"<= {TARGET_OVERHEAD:.2f} x", "MET" if ratio <= TARGET_OVERHEAD else "NOT MET")


def bench_figures(quick: bool) -> None:
    n = 20_000 if quick else 100_000
    print(f"figures of a {n}-vehicle time-splay run (M = 2 harmonics, 41 samples)")
    src = copy.deepcopy(load_scenario("fig3.2").to_document())
    src["fleet"]["n_vehicles"] = n
    src["fleet"]["initial"]["spread"] = 200.0
    src["control"]["harmonics"] = 2
    src["simulation"].update(t_final=80.0, dt=0.5, sample_dt=2.0)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", IntegrationErrorWarning)
        start = time.perf_counter()
        ds = run(parse_scenario(src)).dataset
        sim = time.perf_counter() - start
    _row("simulation (for reference)", f"{sim:.1f} s")
    with tempfile.TemporaryDirectory() as tmp:
        start = time.perf_counter()
        paths = scenario_figures(ds, tmp)
        figs = time.perf_counter() - start
    _row(f"all {len(paths)} figures", f"{figs:.1f} s", f"< {TARGET_FIGURES_S:.0f} s",
         "MET" if figs < TARGET_FIGURES_S else "NOT MET")


def main() -> None:
    retain_heap_memory()  # as `flowfleet run` does
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="fewer repeats, 2e4 vehicles")
    parser.add_argument("--overhead-only", action="store_true", help="skip the figures")
    args = parser.parse_args()
    bench_overhead(args.quick)
    bench_loop_guard(args.quick)
    if not args.overhead_only:
        bench_figures(args.quick)


if __name__ == "__main__":
    main()
