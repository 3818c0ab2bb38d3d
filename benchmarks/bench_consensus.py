"""Speed of the PI information-consensus filter (5.7), Table 5.2, on one core.

One filter step = the information of one measurement per vehicle (packed ``C_k``,
``y_k``), ``p`` consensus iterations (5.7) and the batched solve for every vehicle's
``a^_k``, for all vehicles. Printed beside the targets:

* N = 15 vehicles, l = 10 coefficients, p = 40 (Fig. 5.6): >= 1 000 steps/s;
* N = 100, l = 100, p = 40: >= 20 steps/s;

for each method of :class:`~flowfleet.estimation.consensus.ConsensusOperator` (``auto``
is the default), and the speed of the consensus update against the loop-per-vehicle,
per-entry reference :func:`~flowfleet.estimation.consensus.direct_consensus_update`
(timed on fewer steps / iterations; its cost is linear in p). ``l`` counts real unknowns
(the packed vector has l(l+1)/2 + l entries); Fig. 5.6's 10 complex cosine coefficients
are 20 real unknowns, reported as an extra row. Topology: vehicle k hears k +/- 1, k +/- 2
(Fig. 5.3). Run: ``python benchmarks/bench_consensus.py [--quick]``. Wall-clock; run it
on an idle machine.
"""

from __future__ import annotations

import os

for _var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ[_var] = "1"  # one core, set before numpy loads BLAS

import argparse  # noqa: E402
import time  # noqa: E402

import numpy as np  # noqa: E402

from flowfleet.estimation.consensus import (  # noqa: E402
    ConsensusFilter,
    ConsensusGains,
    ConsensusOperator,
    consensus_laplacian,
    consensus_update,
    direct_consensus_update,
    packed_size,
)
from flowfleet.models.graphs import circulant_graph  # noqa: E402

TARGETS = {(15, 10): 1000.0, (100, 100): 20.0}  # steps/s at p = 40
P = 40
METHODS = ("auto", "propagator", "dense", "sparse")


def _row(label: str, value: str, target: str = "", verdict: str = "") -> None:
    print(f"  {label:<46s} {value:>16s}   {target:>12s} {verdict}")


def _ok(flag: bool) -> str:
    return "MET" if flag else "NOT MET"


def steps_per_second(n: int, n_coef: int, method: str, seconds: float) -> tuple[float, str]:
    """Filter steps per second (best of three timed batches) and the method auto chose."""
    rng = np.random.default_rng(0)
    graph = circulant_graph(n, [1, 2])
    filt = ConsensusFilter(graph, n, n_coef, p=P, method=method)
    H = rng.normal(size=(4, n, 2, n_coef))
    z = rng.normal(size=(4, n, 2))
    filt.step(H[0], 0.01, z[0])  # first step initializes the consensus state
    start = time.perf_counter()
    filt.step(H[1], 0.01, z[1])
    once = time.perf_counter() - start
    reps = max(1, int(seconds / 3 / max(once, 1e-6)))
    best = np.inf
    for _ in range(3):
        start = time.perf_counter()
        for k in range(reps):
            filt.step(H[k % 4], 0.01, z[k % 4])
        best = min(best, (time.perf_counter() - start) / reps)
    return 1.0 / best, filt.operator.method


def consensus_ratio(n: int, n_coef: int, direct_iterations: int) -> tuple[float, float, float]:
    """Seconds per p-iteration consensus update: direct loops, consensus_update, auto operator."""
    rng = np.random.default_rng(1)
    graph = circulant_graph(n, [1, 2])
    L = consensus_laplacian(graph, n)
    m = packed_size(n_coef)
    tau, eta, u = rng.normal(size=(3, n, m))
    gains = ConsensusGains()
    start = time.perf_counter()
    direct_consensus_update(tau, eta, u, graph, gains, direct_iterations)
    t_direct = (time.perf_counter() - start) * P / direct_iterations

    def best_of(fn, reps: int) -> float:
        best = np.inf
        for _ in range(3):
            start = time.perf_counter()
            for _ in range(reps):
                fn()
            best = min(best, (time.perf_counter() - start) / reps)
        return best

    reps = 50 if n <= 20 else 3
    t_sparse = best_of(lambda: consensus_update(tau, eta, u, L, gains, P), reps)
    op = ConsensusOperator(L, gains, P)
    t_auto = best_of(lambda: op.propagate(tau, eta, u), reps * 4)
    return t_direct, t_sparse, t_auto


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="shorter timings")
    args = parser.parse_args()
    seconds = 0.6 if args.quick else 2.0

    print(f"Information-consensus filter steps/s, p = {P}, one core")
    for n, n_coef in [(15, 10), (15, 20), (100, 100)]:
        target = TARGETS.get((n, n_coef))
        print(f"N = {n}, l = {n_coef} (m = {packed_size(n_coef)} packed entries per vehicle)")
        for method in METHODS:
            rate, chosen = steps_per_second(
                n, n_coef, method, seconds if method != "sparse" else 1.0
            )
            label = f"method={method}" + (f" (-> {chosen})" if method == "auto" else "")
            if target is None:
                _row(label, f"{rate:,.1f} steps/s")
            else:
                _row(label, f"{rate:,.1f} steps/s", f">= {target:,.0f}", _ok(rate >= target))

    print(f"Consensus update (p = {P} iterations of (5.7), all vehicles) vs direct loops")
    for n, n_coef, direct_iterations in [(15, 10, P if not args.quick else 8), (100, 100, 1)]:
        t_direct, t_sparse, t_auto = consensus_ratio(n, n_coef, direct_iterations)
        note = "" if direct_iterations == P else f" (timed {direct_iterations} it., x{P})"
        print(f"N = {n}, l = {n_coef}")
        _row("direct_consensus_update" + note, f"{t_direct * 1e3:,.2f} ms")
        _row(
            "consensus_update (sparse L @ X loop)",
            f"{t_sparse * 1e3:,.3f} ms",
            f"{t_direct / t_sparse:,.0f}x faster",
        )
        _row(
            "ConsensusOperator (auto)",
            f"{t_auto * 1e3:,.3f} ms",
            f"{t_direct / t_auto:,.0f}x faster",
        )


if __name__ == "__main__":
    main()
