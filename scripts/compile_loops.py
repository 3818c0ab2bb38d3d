"""Compile flowfleet's numba loops into their on-disk cache ahead of use.

A fresh install compiles each loop at the first run that needs it (the general loop about
10 s, the one-pass loop of large fleets about 15 s, the lane loop of batches of small
fleets about 20 s on an idle core; see
docs/performance.md); every later process loads it from the cache. Compiling ahead helps
where many processes start at once on a cold cache, e.g. the test processes of
``pytest -n auto`` or the workers of a sweep, which would each compile the same loop.

Run: ``python scripts/compile_loops.py [general|fleet|lanes ...]`` (default all, one after
the other; CI starts one process per loop). It first refreshes the cache
(:func:`flowfleet.engines.compiled.loop.refresh_cache`: entries compiled against kernels
that changed since are deleted), then compiles what is missing.
"""

from __future__ import annotations

import argparse
import dataclasses
import time

import numba

from flowfleet.config.builders import build_simulation
from flowfleet.config.scenarios import load_scenario
from flowfleet.engines.compiled.fleet import FLEET_MIN_VEHICLES
from flowfleet.engines.compiled.lanes import LANES
from flowfleet.engines.compiled.loop import refresh_cache
from flowfleet.engines.simulation import simulate

#: The scenario each loop is compiled with and the runs that reach its serial form (on
#: one thread) and its threaded form: the general loop (Fig. 3.2, time-splay), the
#: one-pass loop (Fig. 3.3, circular control of a fleet large enough for it) and the lane
#: loop (Fig. 3.2, a batch of LANES runs; the workers of a process pool run it on one
#: thread each).
LOOPS = {
    "general": ("fig3.2", {}, 1, 2),
    "fleet": ("fig3.3", {"fleet.n_vehicles": FLEET_MIN_VEHICLES}, 1, 2),
    "lanes": ("fig3.2", {}, LANES, LANES),
}


def compile_loop(name: str) -> float:
    """Run the loop ``name`` in its serial and its threaded form, a few steps each;
    returns the seconds it took (compile or cache load)."""
    scenario, values, serial, threaded = LOOPS[name]
    start = time.perf_counter()
    threads = numba.get_num_threads()
    for runs, count in ((serial, 1), (threaded, threads)):
        numba.set_num_threads(count)
        try:
            cfg = load_scenario(scenario).with_values(
                {**values, "fleet.runs": runs, "simulation.t_final": 4.0,
                 "simulation.sample_dt": 2.0})
            model, r0, theta0, settings, _ = build_simulation(cfg)
            simulate(model, r0, theta0, dataclasses.replace(settings, path="compiled"))
        finally:
            numba.set_num_threads(threads)
    return time.perf_counter() - start


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("loops", nargs="*", metavar="LOOP",
                        help=f"loops to compile, of {', '.join(LOOPS)} (default: all)")
    names = parser.parse_args().loops or list(LOOPS)
    unknown = [n for n in names if n not in LOOPS]
    if unknown:
        parser.error(f"unknown loop {unknown[0]!r}; choose from {', '.join(LOOPS)}")
    if refresh_cache():
        print("cache: a kernel changed since the loops were compiled; their entries deleted")
    for name in names:
        print(f"{name} loop: ready in {compile_loop(name):.1f} s")


if __name__ == "__main__":
    main()
