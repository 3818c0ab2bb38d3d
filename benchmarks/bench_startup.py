"""Start-up of the light commands: ``flowfleet show fig3.2`` and ``flowfleet schema``.

Each command runs in a fresh process (``python -m flowfleet.cli``) ``--repeats`` times; the
median wall time is printed beside the target, with the number of modules the command
imported and the heavy packages among them (numba, SciPy, JSBSim, networkx, xarray,
matplotlib: the config layer imports none, docs/performance.md). No timing is asserted anywhere.
Run: ``python benchmarks/bench_startup.py [--repeats 5]``.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import time

TARGET_S = 1.0  # "flowfleet show fig3.2 answers in well under a second"

COMMANDS = (("show", "fig3.2"), ("schema",))
HEAVY = {"numba", "scipy", "jsbsim", "networkx", "xarray", "matplotlib"}

# sys.modules at the exit of the command, as JSON on stderr
_MODULES = ("import atexit, json, runpy, sys; "
            "atexit.register(lambda: sys.stderr.write('\\nMODULES ' + json.dumps(sorted("
            "sys.modules)) + '\\n')); "
            "sys.argv = sys.argv[1:]; runpy.run_module('flowfleet.cli', run_name='__main__')")


def _wall(argv: list[str]) -> float:
    start = time.perf_counter()
    subprocess.run(argv, check=True, stdout=subprocess.DEVNULL)
    return time.perf_counter() - start


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--repeats", type=int, default=5)
    args = p.parse_args()
    print(f"load average {os.getloadavg()[0]:.2f}, {args.repeats} runs each, median")
    for command in COMMANDS:
        times = [_wall([sys.executable, "-m", "flowfleet.cli", *command])
                 for _ in range(args.repeats)]
        probe = subprocess.run([sys.executable, "-c", _MODULES, "flowfleet", *command],
                               check=True, capture_output=True, text=True)
        line = [x for x in probe.stderr.splitlines() if x.startswith("MODULES ")][-1]
        modules = json.loads(line[len("MODULES "):])
        heavy = sorted({m.partition(".")[0] for m in modules} & HEAVY)
        print(f"flowfleet {' '.join(command):12s} {statistics.median(times):6.3f} s "
              f"(target < {TARGET_S:g} s)   {len(modules)} modules, "
              f"heavy: {', '.join(heavy) or 'none'}")


if __name__ == "__main__":
    main()
