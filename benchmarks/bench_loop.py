"""Speed of the ground-station loop of ch. 7 on the kinematic particle plant.

Prints aircraft-seconds simulated per wall-clock second for one hil7.12 run (two aircraft,
3 Hz loop, 20 Hz base step) and for a batch of 64 random starts flown as one vectorized
plant, against the same 64 runs flown one after another the way a user would write the
loop over seeds (``run_groundstation`` per seed). The issue sets no speed target for the
particle plant (the 100 aircraft-seconds per second target is for JSBSim, in its own
benchmark); the batch speed-up is printed beside the 10x one would want from a
vectorized sweep. Median of repeats, alternating, in the same process.
Run: ``python benchmarks/bench_loop.py [--quick]``.

Timings are wall-clock on whatever machine runs this; run it on an idle machine.
"""

from __future__ import annotations

import argparse
import copy
import statistics
import time

from flowfleet.config import parse_scenario
from flowfleet.config.scenarios import load_scenario
from flowfleet.runs.groundstation import run_groundstation

TARGET_BATCH = 10.0  # x faster per run than one run at a time (a wish, not the issue's)


def _variant(runs: int, seed: int, t_final: float):
    src = copy.deepcopy(load_scenario("hil7.12").to_document())
    src["fleet"].update({"runs": runs, "seed": seed,
                         "initial": {"kind": "random", "spread": 300.0}})
    src["simulation"]["t_final"] = t_final
    return parse_scenario(src)


def _time(fn) -> float:
    start = time.perf_counter()
    fn()
    return time.perf_counter() - start


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="shorter runs, fewer repeats")
    args = parser.parse_args()
    t_final = 60.0 if args.quick else 200.0
    batch = 16 if args.quick else 64
    repeats = 1 if args.quick else 3
    n = 2
    single = _variant(1, 0, t_final)
    many = _variant(batch, 0, t_final)
    one_at_a_time = [_variant(1, s, t_final) for s in range(batch)]
    t_single, t_batch, t_loop = [], [], []
    for _ in range(repeats):
        t_single.append(_time(lambda: run_groundstation(single)))
        t_batch.append(_time(lambda: run_groundstation(many)))
        t_loop.append(_time(lambda: [run_groundstation(c) for c in one_at_a_time]))
    s, b, lp = (statistics.median(x) for x in (t_single, t_batch, t_loop))
    print("ground-station loop, particle plant (hil7.12: 2 aircraft, 3 Hz loop, dt = 0.05 s)")
    print(f"  {'one run':<44s} {n * t_final / s:>12.0f} aircraft-s/s")
    print(f"  {f'batch of {batch} runs, one vectorized plant':<44s} "
          f"{batch * n * t_final / b:>12.0f} aircraft-s/s")
    print(f"  {f'{batch} runs one after another (the peer)':<44s} "
          f"{batch * n * t_final / lp:>12.0f} aircraft-s/s")
    speedup = lp / b
    print(f"  {'batch speed-up over the peer':<44s} {speedup:>12.1f} x     target "
          f">= {TARGET_BATCH:g} x {'MET' if speedup >= TARGET_BATCH else 'NOT MET'}")


if __name__ == "__main__":
    main()
