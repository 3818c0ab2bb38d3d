"""The HIL tests and flights of ch. 7 on JSBSim, against the dissertation and issue 10's targets.

Flies ``hil7.9``-``hil7.13`` and ``fly7.16``-``fly7.20`` as bundled (JSBSim, the
Aerosonde at dynamically similar conditions), ``hil7.13+eq`` (hil7.13 with
``loop.splay_radii = "equal_periods"``, beyond the dissertation) and, with
``--plant particle`` or ``both``, on the kinematic particle plant, and prints each
metric beside the dissertation's figure and the target. The metrics are
``metrics.json``'s: the mean center error after ``loop.metrics_after`` (distance
between the instantaneous centers (3.1), or to the prescribed center) in % of the
radius, per aircraft, and for splay the phase error.

Targets (issue 10): <= 1 % of the radius without wind, <= 2 % in wind, splay phase error
<= 1 %, and in the flight-like runs "well under the flights' 13-43 %", read here as under
the best flight's 13 %. The targets are bounds to beat: no run here is tuned to them.

Run: ``python benchmarks/bench_hil.py [--plant jsbsim|particle|both] [--only hil7.9 ...]``.
``--measurement sample`` flies every run with the packets' sampled turn rate in (7.8)
(``loop.pid.measurement``), the form that leaves the flight-like runs at 20-50 % on JSBSim.
"""

from __future__ import annotations

import argparse
import time

from flowfleet.config.scenarios import load_scenario
from flowfleet.results.flight import flight_metrics
from flowfleet.runs.groundstation import run_groundstation

#: scenario -> (metric, dissertation's figures, target bound, what the target reads)
TABLE = {
    "hil7.9": ("center", (1.3,), 1.0, "no wind: <= 1 %"),
    "hil7.10": ("center", (6.7,), 2.0, "in wind: <= 2 %"),
    "hil7.11": ("center", (1.7, 0.9), 1.0, "no wind: <= 1 %"),
    "hil7.12": ("center", (4.8, 8.2), 2.0, "5 m/s wind: <= 2 %"),
    "hil7.13": ("phase", (3.0,), 1.0, "splay phase: <= 1 %"),
    "fly7.16": ("center", (32.0,), 13.0, "flights: well under 13-43 %"),
    "fly7.17": ("center", (21.0,), 13.0, "flights: well under 13-43 %"),
    "fly7.18": ("center", (13.0,), 13.0, "flights: well under 13-43 %"),
    "fly7.19": ("center", (17.0, 28.0), 13.0, "flights: well under 13-43 %"),
    "fly7.20": ("phase", (14.0,), 13.0, "flights: well under 13-43 %"),
    "hil7.13+eq": ("phase", (3.0,), 1.0, "splay phase: <= 1 %"),
}
#: variants: a bundled scenario with keys changed (beyond the dissertation)
VARIANTS = {"hil7.13+eq": ("hil7.13", {"loop.splay_radii": "equal_periods"})}
#: splay runs also report their center errors (dissertation: 12, 14 % and 43, 53 %)
CENTERS_OF_SPLAY = {"hil7.13": (12.0, 14.0), "fly7.20": (43.0, 53.0),
                    "hil7.13+eq": (12.0, 14.0)}


def measure(name: str, plant: str, measurement: str | None = None) -> dict:
    """Fly one scenario (or variant) on one plant; its metrics and wall time."""
    base, changes = VARIANTS.get(name, (name, {}))
    cfg = load_scenario(base).with_values(changes) if changes else load_scenario(base)
    if measurement is not None:
        cfg = cfg.with_value("loop.pid.measurement", measurement)
    if plant != cfg.aircraft.plant:
        cfg = cfg.with_value("aircraft.plant", plant)
    t0 = time.perf_counter()
    m = flight_metrics(run_groundstation(cfg))
    m["wall_s"] = time.perf_counter() - t0
    m["t_final"] = cfg.simulation.t_final
    return m


def verdict_words(m: dict) -> str:
    """The center-error verdict of one run in words (as the README's verdict table)."""
    v, link = m["center_error_verdict"], m["link"]
    if v["converged"]:
        out = f"from {v['within_tolerance_from']:g} s"
    elif v["within_tolerance_from"] is not None:
        out = f"not converged: within only from {v['within_tolerance_from']:g} s"
    else:
        out = "not converged (outside at the end)"
    if link["outage_count"]:
        done = link["reconvergence_time_max"]
        out += (f"; {link['outage_count']} stale-data intervals, "
                + ("all" if link["reconverged_all"] else "not all") + " re-converged"
                + (f" (within {done:.4g} s)" if done is not None else ""))
    return out


def _fmt(values) -> str:
    return ", ".join(f"{v:.2f}" for v in values)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--plant", choices=("jsbsim", "particle", "both"), default="both")
    ap.add_argument("--only", nargs="*", help="scenarios to fly (default all)")
    ap.add_argument("--measurement", choices=("interval", "sample"), default=None,
                    help="override loop.pid.measurement in every run")
    args = ap.parse_args()
    plants = ("particle", "jsbsim") if args.plant == "both" else (args.plant,)
    names = args.only or list(TABLE)
    print(f"{'scenario':<9} {'metric':<7} {'dissertation':>13} "
          + " ".join(f"{p:>14}" for p in plants) + f"  {'target':>7}  verdict")
    for name in names:
        kind, diss, bound, reads = TABLE[name]
        got, centers, verdicts = {}, {}, {}
        for p in plants:
            m = measure(name, p, args.measurement)
            verdicts[p] = verdict_words(m)
            if kind == "phase":
                got[p] = (m["phase_error_mean_percent"],)
                centers[p] = tuple(m["center_error_mean_percent"])
            else:
                got[p] = tuple(m["center_error_mean_percent"])
        worst = max(got[plants[-1]])
        verdict = "beats" if worst <= bound else "MISSES"
        print(f"{name:<9} {kind + ' %':<7} {_fmt(diss):>13} "
              + " ".join(f"{_fmt(got[p]):>14}" for p in plants)
              + f"  {'<= ' + format(bound, 'g'):>7}  {verdict} ({reads}; "
              f"{plants[-1]} judged)", flush=True)
        if name in CENTERS_OF_SPLAY:
            print(f"{'':<9} {'center %':<7} {_fmt(CENTERS_OF_SPLAY[name]):>13} "
                  + " ".join(f"{_fmt(centers[p]):>14}" for p in plants), flush=True)
        for p in plants:
            tol = 100 * m["center_error_verdict"]["tolerance"]
            print(f"{'':<9} verdict at {tol:g} %, {p}: {verdicts[p]}", flush=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
