"""Cost of flying in the target's frame B (ch. 6) against the same flow given directly.

A target turning at a constant rate makes the equivalent flow of frame B exactly the
rotating flow eta0 e^{i(Omega t + pi)} of Theorem 3, which a careful user could also write
down as :class:`~flowfleet.models.flows.RotatingFlow`: both runs integrate the same equations,
with the same controller (3.10), so the ratio of their wall times is the overhead of the
target frame (the motion evaluated once per RK4 stage, not per vehicle). Also printed:
vehicle-steps per second in frame B for a GPS track target (piecewise velocity, with
the observer (4.2) of fig6.5) and for the smoothed track.

Targets: frame-B overhead at most 10 % at N = 1 000 and at most 25 % at N = 10 (where the
per-stage Python work dominates). Ratios are measured in the same process, the two runs
alternating, median of repeats. Run: ``python benchmarks/bench_targets.py [--quick]`` on an
idle machine.
"""

from __future__ import annotations

import os

for _var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ[_var] = "1"

import argparse  # noqa: E402
import time  # noqa: E402

import numpy as np  # noqa: E402

from flowfleet.core.memory import retain_heap_memory  # noqa: E402
from flowfleet.engines.simulation import SimulationSettings, VehicleModel, simulate  # noqa: E402
from flowfleet.estimation.estimators import ObserverEstimator  # noqa: E402
from flowfleet.laws import CircularController  # noqa: E402
from flowfleet.models.flows import RotatingFlow  # noqa: E402
from flowfleet.models.graphs import AllToAll  # noqa: E402
from flowfleet.targets import TargetFrameFlow, TurnMotion, load_track_motion  # noqa: E402

TARGETS = {10: 1.25, 1000: 1.1}  # largest wall-time ratio frame B / direct flow


def _model(flow, n, estimator=None):
    ctrl = CircularController(0.1, 0.05, AllToAll(n), 0j, np.ones(n))
    return VehicleModel(flow, ctrl, estimator=estimator)


def _start(n):
    rng = np.random.default_rng(0)
    r0 = 20 * (rng.uniform(-1, 1, (1, n)) + 1j * rng.uniform(-1, 1, (1, n)))
    return r0, rng.uniform(0, 2 * np.pi, (1, n))


def _time(model, r0, th0, settings) -> float:
    start = time.perf_counter()
    simulate(model, r0, th0, settings)
    return time.perf_counter() - start


def overhead(n: int, t_final: float, repeats: int) -> tuple[float, float, float]:
    """(median ratio, seconds direct, seconds frame B) for the turning target."""
    settings = SimulationSettings(t_final=t_final, dt=0.1, sample_dt=10.0)
    frame_b = _model(TargetFrameFlow(TurnMotion(0.5, 500.0)), n)
    direct = _model(RotatingFlow(0.5, 2 * np.pi / 500.0, np.pi), n)
    r0, th0 = _start(n)
    _time(frame_b, r0, th0, settings)  # warm-up
    ratios, a, b = [], [], []
    for _ in range(repeats):
        ta = _time(direct, r0, th0, settings)
        tb = _time(frame_b, r0, th0, settings)
        a.append(ta)
        b.append(tb)
        ratios.append(tb / ta)
    return float(np.median(ratios)), float(np.median(a)), float(np.median(b))


def track_speed(n: int, t_final: float, velocity: str, observer: bool) -> float:
    """Vehicle-steps per second about the shipped GPS track."""
    motion, _ = load_track_motion("visnjan", 35.0, velocity=velocity)
    est = ObserverEstimator(2 * np.sqrt(0.2), 0.2) if observer else None
    model = _model(TargetFrameFlow(motion), n, est)
    r0, th0 = _start(n)
    settings = SimulationSettings(t_final=t_final, dt=0.1, sample_dt=10.0)
    seconds = _time(model, r0, th0, settings)
    return n * round(t_final / 0.1) / seconds


def main() -> None:
    retain_heap_memory()  # as `flowfleet run` does
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="shorter runs, fewer repeats")
    args = parser.parse_args()
    t_final = 50.0 if args.quick else 200.0
    repeats = 3 if args.quick else 7
    print("frame-B overhead: turning target vs the same rotating flow given directly (3.10)")
    print(f"  {'N':>6s} {'direct [s]':>12s} {'frame B [s]':>12s} {'ratio':>8s} {'target':>8s}")
    for n, limit in TARGETS.items():
        ratio, ta, tb = overhead(n, t_final, repeats)
        verdict = "MET" if ratio <= limit else "NOT MET"
        print(f"  {n:>6d} {ta:>12.3f} {tb:>12.3f} {ratio:>8.3f} {f'<= {limit:g}':>8s} {verdict}")
    print("vehicle-steps/s about the GPS track (fig6.5 target, N = 5 and 1 000)")
    for velocity, observer in (("piecewise", True), ("piecewise", False), ("smoothed", False)):
        for n in (5, 1000):
            rate = track_speed(n, t_final, velocity, observer)
            label = f"{velocity}{', observer (4.2)' if observer else ''}"
            print(f"  {label:<28s} N = {n:>5d}: {rate:>12.4g} vehicle-steps/s")


if __name__ == "__main__":
    main()
