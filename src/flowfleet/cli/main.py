"""Command-line interface: ``flowfleet list | show | schema | run | feasibility | study-loop
| plot | view | metrics | aircraft | fly | vehicle | sweep | study``.

The CLI only composes library calls; everything it does can be done from Python.
"""

from __future__ import annotations

import argparse
import contextlib
import json
import math
import os
import signal
import sys
import warnings
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from flowfleet import __version__
from flowfleet.core.errors import ConfigError, FlowfleetError, IntegrationErrorWarning
from flowfleet.core.memory import retain_heap_memory

__all__ = ["main", "build_parser"]


def _cmd_list(args: argparse.Namespace) -> int:
    from flowfleet.config.scenarios import list_scenarios

    for name, title in list_scenarios().items():
        print(f"{name:10s} {title}")
    return 0


def _cmd_show(args: argparse.Namespace) -> int:
    from flowfleet.config.scenarios import scenario_text

    sys.stdout.write(scenario_text(args.scenario))
    return 0


def _cmd_schema(args: argparse.Namespace) -> int:
    from flowfleet.config.schema import scenario_json_schema

    print(json.dumps(scenario_json_schema(args.draft), indent=2, allow_nan=False))
    return 0


def _cmd_run(args: argparse.Namespace) -> int:
    from flowfleet.config.scenarios import load_scenario
    from flowfleet.runs.scenario import run_scenario

    cfg = load_scenario(args.scenario)
    overrides = {}
    if args.runs is not None:
        overrides["runs"] = args.runs
    if args.seed is not None:
        overrides["seed"] = args.seed
    if overrides:
        cfg = cfg.with_overrides(**overrides)
    if args.plant is not None:
        if cfg.loop is None:
            raise ConfigError("--plant", f"{cfg.name} is not a ground-station scenario (it "
                                         "has no [loop] table); --plant applies to the "
                                         "hil* and fly* scenarios")
        cfg = cfg.with_value("aircraft.plant", args.plant)
    if args.track is not None or args.fix_rate is not None:
        from flowfleet.config.targets import with_track

        if args.track is None:
            raise ConfigError("--fix-rate", "only applies with --track (a track without "
                                            "timestamps)")
        cfg = with_track(cfg, args.track, args.fix_rate)
    if args.live:
        return _run_live(cfg, args)
    workers = _workers(args.workers)
    with _run_warnings() as caught:
        result = run_scenario(cfg, args.out, force=args.force, progress=not args.quiet,
                              figures=not args.no_figures, view=args.view, workers=workers)
    _print_run(cfg, result, caught)
    return 0


def _workers(value: int | None) -> int | None:
    """``--workers``: processes of a batch; None (the default) is all cores, or one for a
    batch too small to gain from a process pool (:func:`flowfleet.runs.batch.auto_workers`)."""
    if value is None:
        return None
    if value < 1:
        raise ConfigError("--workers", f"must be an integer >= 1 (processes), got {value}")
    return value


@contextlib.contextmanager
def _run_warnings():
    """Collect the run's integration-error warnings (printed after its verdict)."""
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always", IntegrationErrorWarning)
        yield caught


def _print_run(cfg, result, caught=()) -> None:
    m = result.metrics
    if "batch" in m:  # a [batch]: parameter points x replicates
        b = m["batch"]
        bad = b["runs_not_converged"]
        listed = ", ".join(f"{e['run']} (point {e['point']}, replicate {e['replicate']})"
                           for e in bad[:5]) + (" ..." if len(bad) > 5 else "")
        print(f"{cfg.name}: batch of {b['runs']} runs ({b['points']} points x "
              f"{b['replicates']} replicates): converged fraction "
              f"{b['converged_fraction']:.3g}"
              + (f"; not converged: {listed}" if bad else "")
              + f"; wall time {m['wall_time_s']:.2f} s (summed over workers)")
    elif "summary" in m:  # ch. 7 ground-station runs report the dissertation's metrics
        print(m["summary"] + f"; wall time {m['wall_time_s']:.2f} s")
        if "convergence" in m:  # a formation flown by the loop (not a bank sweep)
            print(f"  formation: {verdict_line(m)}")
    else:
        print(f"{cfg.name}: {verdict_line(m)}"
              + f"; Lyapunov {m['lyapunov_function']} non-increasing: "
                f"{m['lyapunov_nonincreasing']}"
              + f"; wall time {m['wall_time_s']:.2f} s")
    if "convergence" in m:
        ladder = m["convergence"]["ladder"]
        print("  tolerance ladder: " + "; ".join(_ladder_entry(e) for e in ladder))
    est = m.get("integration_error_estimate")
    if est is not None:
        tol = m["integration_error"]["tolerance"]
        print(f"  integration error estimate {est:.3g} (tolerance {tol:.3g})")
    if "target" in m:
        from flowfleet.results.targets import summary_line

        print(summary_line(m["target"], cfg.simulation.t_final))
    for w in caught:
        if issubclass(w.category, IntegrationErrorWarning):
            print(f"flowfleet: warning: {w.message}", file=sys.stderr)
        else:
            warnings.showwarning(w.message, w.category, w.filename, w.lineno)
    for path in result.files:
        print(f"  wrote {path}")


def _run_live(cfg, args: argparse.Namespace) -> int:
    """``run --live``: serve the live page while the run goes on (read-only)."""
    from flowfleet.runs.live import LiveFeed, scenario_page, serve_live
    from flowfleet.runs.scenario import check_output_dir, run_scenario

    check_output_dir(Path(args.out), args.force)
    if args.live_linger is not None and not args.live_linger >= 0:
        raise ConfigError("--live-linger", f"must be >= 0 seconds, got {args.live_linger}")
    feed = LiveFeed.for_scenario(cfg)

    def work():
        with _run_warnings() as caught:
            result = run_scenario(cfg, args.out, force=args.force, progress=not args.quiet,
                                  figures=not args.no_figures, view=args.view,
                                  on_sample=feed)
        return result, caught

    serve_live(feed, scenario_page(cfg), work, host=args.live_host, port=args.live_port,
               linger=args.live_linger, done=lambda done: _print_run(cfg, *done))
    return 0


def _cmd_view(args: argparse.Namespace) -> int:
    from flowfleet.figures.viewer import write_view
    from flowfleet.results.dataset import load_dataset

    result = Path(args.result)
    if result.is_dir():
        result = result / "result.nc"
    out = Path(args.out) if args.out else result.parent / "view.html"
    report = write_view(load_dataset(result), out, max_vehicles=args.max_vehicles,
                        max_frames=args.max_frames, max_runs=args.max_runs)
    print(report.path)
    print(f"  {report.size_bytes / 1e6:.2f} MB, self-contained (works offline); "
          f"{report.statement}")
    print(f"  panels: {', '.join(report.panels)}")
    if report.left_out:
        print(f"  left out for want of data (the page says why): {', '.join(report.left_out)}")
    return 0


def _positive_int(text: str) -> int:
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"must be a positive integer, got {text!r}") from None
    if value < 1:
        raise argparse.ArgumentTypeError(f"must be a positive integer, got {value}")
    return value


def _cmd_bank_feasibility(args: argparse.Namespace) -> int:
    """SI bank feasibility of a circle in a steady wind, (7.10)-(7.11)."""
    from flowfleet.aircraft.bank import bank_feasibility_report

    for name in ("u_max", "flow", "omega_flow", "timesplay", "direction", "track"):
        value = getattr(args, name)
        if value not in (None, False, 0.0):
            flag = "--" + name.replace("_", "-")
            raise ConfigError(flag, "belongs to the dimensionless check (--u-max, --flow); "
                                    "with --airspeed give --wind, --radius and --bank-max")
    bank_max = None if args.bank_max is None else math.radians(args.bank_max)
    if args.bank_max is not None and not 0 < args.bank_max < 90:
        raise ConfigError("--bank-max", f"bank limit must lie in (0, 90) deg, got "
                                        f"{args.bank_max:g}")
    wind = 0.0 if args.wind is None else args.wind
    report = bank_feasibility_report(args.airspeed, wind, args.radius, bank_max,
                                     fields={"airspeed": "--airspeed", "wind": "--wind",
                                             "radius": "--radius", "bank_max": "--bank-max"})
    if args.figure:
        from flowfleet.figures.aircraft import plot_bank_feasibility
        from flowfleet.figures.common import save_png

        path = Path(args.figure)
        path.parent.mkdir(parents=True, exist_ok=True)
        save_png(plot_bank_feasibility(args.airspeed, wind, radius=args.radius,
                                        bank_max_deg=args.bank_max), path, 110)
        report["figure"] = str(path)
    if args.json:
        print(json.dumps(report, indent=2))
        return 0
    print(f"condition: {report['condition']}")
    head = f"airspeed {report['airspeed']:g} m/s, wind {report['wind']:g} m/s"
    if bank_max is not None:
        print(f"{head}, bank limit {args.bank_max:g} deg: smallest radius "
              f"{report['smallest_radius']:.6g} m (turn rate up to "
              f"{report['max_turn_rate']:.4g} rad/s by (7.6))")
    else:
        print(head)
    if args.radius is not None:
        line = (f"radius {args.radius:g} m: needs up to {report['required_bank_deg']:.4g} deg "
                f"of bank (7.11), turn rate up to {report['required_turn_rate']:.4g} rad/s "
                "(7.10)")
        if "feasible" in report:
            line += f" -> {'feasible' if report['feasible'] else 'INFEASIBLE'}"
        print(line)
    if args.figure:
        print(f"  wrote {report['figure']}")
    return 0


def verdict_line(m: dict[str, Any]) -> str:
    """The convergence verdict in words: at the scenario's tolerances, with the window."""
    conv = m["convergence"]
    window = f"{conv['window_s']:.4g} s window"
    runs = m.get("runs", 1)
    if m["converged"]:
        return f"converged at t = {m['time_to_converge']:g} (held over the last {window})"
    first = conv["ladder"][0]
    if runs > 1:
        bad = m["runs_not_converged"]
        listed = ", ".join(str(j) for j in bad[:10]) + (" ..." if len(bad) > 10 else "")
        return (f"did NOT converge in {m['runs_not_converged_count']} of {runs} runs "
                f"(runs {listed}; converged fraction {m['converged_fraction']:.3g}, "
                f"{window})")
    entered = first["within_tolerance_from"]
    if entered is None:
        return f"did NOT converge (outside tolerance at the end; {window})"
    return (f"did NOT converge (within tolerance only from t = {entered:g}, after the start "
            f"t = {conv['window_start']:g} of the last {window})")


def _ladder_entry(entry: dict[str, Any]) -> str:
    t = entry["time_to_converge"]
    return f"{entry['level']}: " + (f"t = {t:g}" if entry["converged"] else "not converged")


def _cmd_feasibility(args: argparse.Namespace) -> int:
    from flowfleet.laws.feasibility import feasibility_report

    if args.airspeed is not None:
        return _cmd_bank_feasibility(args)
    for name in ("wind", "bank_max", "figure"):
        if getattr(args, name) is not None:
            raise ConfigError("--" + name.replace("_", "-"),
                              "belongs to the aircraft check: give --airspeed (m/s) too")
    if args.u_max is None:
        raise ConfigError("--u-max", "is required: the turn-rate bound (rad/s) (or give "
                                     "--airspeed, --wind, --radius and --bank-max for the "
                                     "aircraft check (7.11))")
    if args.track is not None:
        from flowfleet.cli.track_feasibility import print_track_feasibility

        return print_track_feasibility(args)
    if args.flow is None:
        raise ConfigError("--flow", "is required: the flow speed |beta| or |eta0| (or give "
                                    "--track for a moving target's GPS track, or --airspeed "
                                    "for the aircraft check)")
    report = feasibility_report(args.u_max, args.flow, Omega=args.omega_flow, v0=args.v0,
                                radius=args.radius, timesplay=args.timesplay,
                                direction=args.direction)
    if args.json:
        print(json.dumps(report, indent=2))
        return 0
    r_min = report["smallest_feasible_radius"]
    print(f"condition: {report['condition']}")
    if r_min is None or (isinstance(r_min, float) and math.isinf(r_min)):
        print("smallest feasible radius: none (no radius is feasible for this u_max and flow)")
    else:
        print(f"smallest feasible radius: {r_min:.6g}  (|omega0| < {report['max_abs_omega0']:.6g},"
              f" nu_max = {report['nu_max']:.6g})")
        intervals = report.get("feasible_radius_intervals") or []
        if len(intervals) > 1:
            parts = [f"({a:.6g}, {'inf' if b is None else f'{b:.6g}'})" for a, b in intervals]
            print("feasible radii: " + " U ".join(parts))
    if args.radius is not None:
        print(f"radius {args.radius:g}: needs max |u| = {report['required_max_turn_rate']:.6g}"
              f" vs u_max = {args.u_max:g} -> {'feasible' if report['feasible'] else 'INFEASIBLE'}")
        if report.get("lemma1_holds") is not None:
            print(f"Lemma 1 (3.15): {'holds' if report['lemma1_holds'] else 'VIOLATED'}")
    return 0


def _floats(text: str, flag: str) -> list[float]:
    try:
        return [float(x) for x in text.split(",") if x.strip()]
    except ValueError:
        raise ConfigError(flag, f"must be a comma-separated list of numbers, got "
                                f"{text!r}") from None


def _cmd_study_loop(args: argparse.Namespace) -> int:
    from flowfleet.config.scenarios import load_scenario
    from flowfleet.runs.loopstudy import STUDY_FILES, loop_study, summarize, write_study
    from flowfleet.runs.outdir import OutputFolder

    out = Path(args.out)
    OutputFolder(out, args.force, result_files=STUDY_FILES).check()
    if args.runs < 1:
        raise ConfigError("--runs", f"must be >= 1, got {args.runs}")
    if args.t_final is not None and not args.t_final > 0:
        raise ConfigError("--t-final", f"must be > 0 s, got {args.t_final}")
    scenarios = [load_scenario(name) for name in args.scenarios]
    scenarios = [c if c.loop is None or c.aircraft is None or c.aircraft.plant == args.plant
                 else c.with_value("aircraft.plant", args.plant) for c in scenarios]
    rates, delays = _floats(args.rates, "--rates"), _floats(args.delays, "--delays")
    # the study is published like a run: folder checked and locked before any flight,
    # files staged and moved into place only when all of them exist
    with OutputFolder(out, args.force, result_files=STUDY_FILES) as folder:
        rows = loop_study(scenarios, rates, delays,
                          [c.strip() for c in args.compensation.split(",") if c.strip()],
                          runs=args.runs, seed=args.seed, t_final=args.t_final,
                          tolerance=args.tolerance, progress=not args.quiet)
        write_study(rows, folder.staging)
        paths = folder.publish(list(STUDY_FILES))
    for item in summarize(rows):
        rate = item["slowest_converging_rate_hz"]
        delay = item["largest_converging_delay_s"]
        print(f"{item['scenario']} ({item['law']}, {item['compensation']}): slowest converging "
              f"rate {'none' if rate is None else f'{rate:g} Hz'}; largest converging delay "
              f"{'none' if delay is None else f'{delay:g} s'} at {item['at_rate_hz']:g} Hz")
    for path in paths:
        print(f"  wrote {path}")
    return 0


def _cmd_plot(args: argparse.Namespace) -> int:
    from flowfleet.figures import scenario_figures
    from flowfleet.results.dataset import load_dataset
    from flowfleet.results.requirements import check_result
    from flowfleet.runs.outdir import OutputFolder

    ds = load_dataset(args.result)
    check_result(ds, "figures", str(args.result))
    from flowfleet.runs.batch import is_batch, select_run

    if is_batch(ds):
        ds = select_run(ds, 0)  # the figures of a [batch] are those of its first run
    out = Path(args.out) if args.out else Path(args.result).parent
    with OutputFolder(out, force=True, staging=False):
        paths = scenario_figures(ds, out, progress=not args.quiet)
    for path in paths:
        print(f"  wrote {path}")
    return 0


def _cmd_metrics(args: argparse.Namespace) -> int:
    from flowfleet.results.dataset import load_dataset
    from flowfleet.results.metrics import compute_metrics, strict_json
    from flowfleet.results.requirements import check_result

    ds = load_dataset(args.result)
    check_result(ds, "metrics", str(args.result))
    from flowfleet.runs.batch import batch_result_metrics, is_batch

    metrics = batch_result_metrics(ds) if is_batch(ds) else compute_metrics(ds)
    print(json.dumps(strict_json(metrics), indent=2))
    return 0


def _cmd_aircraft(args: argparse.Namespace) -> int:
    from flowfleet.groundstation.plants.envelope import check_directional_stability
    from flowfleet.groundstation.plants.jsbsim import (
        aircraft_envelope,
        check_flight_conditions,
        resolve_aircraft,
    )

    resolve_aircraft(args.model)
    env = aircraft_envelope(args.model, args.altitude)
    if env is None:
        print(f"{args.model}: a JSBSim aircraft without flowfleet envelope data "
              "(checked by JSBSim's trim; bank limit 45 deg)")
    else:
        print(f"{args.model} at {args.altitude:g} m: stall {env.stall_speed:.2f} m/s, "
              f"airspeed {env.min_airspeed:.2f} to {env.max_airspeed:.2f} m/s, bank limit "
              f"{math.degrees(env.bank_max):.0f} deg, stall angle "
              f"{math.degrees(env.alpha_stall):.1f} deg")
    if args.airspeed is None:
        return 0
    bank_max = None if args.bank_max is None else math.radians(args.bank_max)
    limit = check_flight_conditions(args.model, args.airspeed, args.altitude, bank_max)
    check_directional_stability(args.model)
    banks = [float(b) for b in args.banks.split(",")]
    for b in banks:
        if not 0 <= b <= math.degrees(limit):
            raise ConfigError("--banks", f"bank {b:g} deg is outside 0..{math.degrees(limit):.4g}"
                              " deg, the bank limit at this airspeed")
    from flowfleet.groundstation.plants.flight_tests import bank_step_response, turn_rate_vs_bank

    ds = turn_rate_vs_bank(np.radians(banks), args.airspeed, args.wind, args.altitude,
                           aircraft=args.model, bank_limit=limit)
    print(f"steady turn rate at {args.airspeed:g} m/s, measured vs (7.6) g tan(phi)/v0:")
    for i, w in enumerate(ds["wind"].values):
        for j, b in enumerate(banks):
            u = float(ds["turn_rate"][i, j])
            u76 = float(ds["turn_rate_76"][i, j])
            rel = f"{100 * (u - u76) / u76:+.2f} %" if u76 else ""
            print(f"  wind {w:4g} m/s  bank {b:5.1f} deg: {u:.5f} rad/s vs {u76:.5f}  {rel}")
    if args.out:
        from flowfleet.figures.common import DPI, save_png
        from flowfleet.figures.jsbsim import plot_bank_step, plot_turn_rate_vs_bank

        out = Path(args.out)
        out.mkdir(parents=True, exist_ok=True)
        step = bank_step_response(math.radians(max(banks)), args.airspeed, args.altitude,
                                  aircraft=args.model, bank_limit=limit)
        for name, fig in (("bank_step.png", plot_bank_step(step)),
                          ("turn_rate_vs_bank.png", plot_turn_rate_vs_bank(ds))):
            print(f"  wrote {save_png(fig, out / name, DPI)}")
    return 0


def build_parser() -> argparse.ArgumentParser:
    """The argument parser of the ``flowfleet`` command."""
    p = argparse.ArgumentParser(
        prog="flowfleet",
        description="Cooperative control of autonomous vehicles in flowfields.",
    )
    p.add_argument("--version", action="version", version=f"flowfleet {__version__}")
    sub = p.add_subparsers(dest="command", required=True)

    s = sub.add_parser("list", help="list the bundled scenarios")
    s.set_defaults(func=_cmd_list)

    s = sub.add_parser("show", help="print a bundled scenario's TOML (to copy and edit)")
    s.add_argument("scenario")
    s.set_defaults(func=_cmd_show)

    s = sub.add_parser("schema", help="print the JSON Schema of a scenario file (for editors)")
    s.add_argument("--draft", choices=("2020-12", "4"), default="2020-12",
                   help="JSON Schema dialect; taplo / Even Better TOML read draft 4")
    s.set_defaults(func=_cmd_schema)

    s = sub.add_parser("run", help="run a scenario (bundled name or path to a .toml file)")
    s.add_argument("scenario")
    s.add_argument("--out", required=True, help="output folder for result.nc, metrics.json, PNGs")
    s.add_argument("--force", action="store_true", help="overwrite a result already in --out")
    s.add_argument("--runs", type=int,
                   help="number of independent runs (batch), overrides fleet.runs")
    s.add_argument("--seed", type=int, help="random seed, overrides fleet.seed")
    s.add_argument("--workers", type=int,
                   help="processes a batch ([batch] table or several runs) is split across; "
                        "default all cores (one for a batch too small to gain from a "
                        "process pool). The result is the same for every count")
    s.add_argument("--plant", choices=("particle", "jsbsim"),
                   help="fly a ground-station scenario on this plant (aircraft.plant; the "
                        "plant's own keys come from [aircraft.<plant>])")
    s.add_argument("--no-figures", action="store_true", help="skip the PNG figures")
    s.add_argument("--track", help="fly this GPS track (.gpx/.csv, or a bundled name) in a "
                                   "scenario with a track target (fig6.5); the run covers "
                                   "the whole track")
    s.add_argument("--fix-rate", type=float,
                   help="fixes per second, for a --track without timestamps")
    s.add_argument("--quiet", action="store_true", help="no progress bar")
    s.add_argument("--view", action="store_true",
                   help="also write the interactive page view.html (see `flowfleet view`)")
    s.add_argument("--live", action="store_true",
                   help="serve a read-only page that updates while the run goes on")
    s.add_argument("--live-host", default="127.0.0.1",
                   help="address the live page is served on (default: loopback 127.0.0.1)")
    s.add_argument("--live-port", type=int, default=8765,
                   help="port of the live page (default 8765; 0 picks a free one)")
    s.add_argument("--live-linger", type=float, default=None, metavar="SECONDS",
                   help="keep serving this long after the run (default: until Ctrl-C)")
    s.set_defaults(func=_cmd_run)

    s = sub.add_parser("feasibility",
                       help="smallest feasible radius for a turn-rate bound (Lemmas 1-3, "
                            "Theorems 4-6), or, with --airspeed, the bank a circle needs "
                            "in a wind (7.10)-(7.11)")
    s.add_argument("--u-max", type=float, help="turn-rate bound u_max (rad/s)")
    s.add_argument("--flow", type=float,
                   help="flow speed |beta| (steady) or |eta0| (rotating); not with --track")
    s.add_argument("--omega-flow", type=float, default=0.0,
                   help="flow rotation rate Omega (rad/s); 0 for a steady flow")
    s.add_argument("--airspeed", type=float,
                   help="aircraft check (ch. 7, SI): airspeed v0 (m/s)")
    s.add_argument("--wind", type=float, help="steady wind speed (m/s), with --airspeed")
    s.add_argument("--bank-max", type=float, help="bank limit (deg), with --airspeed")
    s.add_argument("--figure", help="with --airspeed: write Fig. 7.5 (PNG) to this path")
    s.add_argument("--v0", type=float, default=1.0, help="vehicle speed relative to the flow")
    s.add_argument("--radius", type=float, help="also check this radius (m with --airspeed)")
    s.add_argument("--timesplay", action="store_true", help="also require Lemma 1 (3.15)")
    s.add_argument("--direction", type=int, choices=(-1, 1), default=None,
                   help="sign of omega0 (default: sign of Omega, or +1)")
    s.add_argument("--json", action="store_true", help="print the full report as JSON")
    g = s.add_argument_group("moving target (ch. 6)")
    g.add_argument("--track", help="GPS track of a target (.gpx/.csv or a bundled name): "
                                   "smallest radius it permits")
    g.add_argument("--vehicle-speed", type=float, default=35.0,
                   help="vehicle speed in m/s with --track, normalized to 1 (default 35, "
                        "fig6.5)")
    g.add_argument("--max-speed", type=float, default=70.0,
                   help="outlier bound for GPS jumps (m/s, default 70)")
    g.add_argument("--fix-rate", type=float, help="fixes per second of a track without times")
    g.add_argument("--smoothing-time", type=float, default=5.0,
                   help="also check the smoothed track (spline, seconds; default 5)")
    s.set_defaults(func=_cmd_feasibility)

    s = sub.add_parser("study-loop",
                       help="update rate and delay study of the ground-station loop (ch. 7, "
                            "particle plant): where each law stops converging")
    s.add_argument("scenarios", nargs="+", help="ground-station scenarios, e.g. hil7.9 hil7.13")
    s.add_argument("--out", required=True, help="folder for loop_study.csv, .json and .png")
    s.add_argument("--rates", default="0.25,0.5,1,2,3,5,10",
                   help="loop and telemetry rates (Hz), comma-separated")
    s.add_argument("--delays", default="0.25,0.5,1,2,4",
                   help="downlink delays (s) at each scenario's own rate, comma-separated")
    s.add_argument("--compensation", default="none,predict",
                   help="forms of the laws: none, predict (comma-separated)")
    s.add_argument("--runs", type=int, default=4, help="random starts per grid point")
    s.add_argument("--seed", type=int, default=0)
    s.add_argument("--t-final", type=float, help="duration of each run (s)")
    s.add_argument("--tolerance", type=float, default=0.05,
                   help="converged: center error within this fraction of the radius")
    s.add_argument("--force", action="store_true", help="overwrite a study in --out")
    s.add_argument("--quiet", action="store_true", help="no progress lines")
    s.add_argument("--plant", choices=("particle", "jsbsim"), default="particle",
                   help="plant of every grid point (default the fast particle plant)")
    s.set_defaults(func=_cmd_study_loop)

    s = sub.add_parser("plot", help="draw the figures of a saved result.nc")
    s.add_argument("result")
    s.add_argument("--out", help="folder for the PNGs (default: beside the result)")
    s.add_argument("--quiet", action="store_true", help="no progress bar")
    s.set_defaults(func=_cmd_plot)

    s = sub.add_parser("view", help="write an interactive, self-contained page (view.html) "
                                    "of a saved result")
    s.add_argument("result", help="a result.nc, or the folder holding it")
    s.add_argument("--out", help="the page to write (default: view.html beside the result)")
    s.add_argument("--max-vehicles", type=_positive_int, default=200,
                   help="most vehicles drawn (evenly spaced; metrics use all). Default 200")
    s.add_argument("--max-frames", type=_positive_int, default=1000,
                   help="most slider frames. Default 1000")
    s.add_argument("--max-runs", type=_positive_int, default=10,
                   help="most runs offered by the run selector. Default 10")
    s.set_defaults(func=_cmd_view)

    s = sub.add_parser("metrics", help="print the metrics of a saved result.nc as JSON")
    s.add_argument("result")
    s.set_defaults(func=_cmd_metrics)

    s = sub.add_parser("aircraft",
                       help="a JSBSim aircraft's envelope; with --airspeed, trim it and fly "
                            "the turn-rate test of Fig. 7.6 against (7.6)")
    s.add_argument("--model", default="aerosonde",
                   help="bundled airframe, jsbsim package aircraft, or model file path")
    s.add_argument("--altitude", type=float, default=100.0, help="altitude (m)")
    s.add_argument("--airspeed", type=float, help="trim airspeed (m/s)")
    s.add_argument("--bank-max", type=float, help="bank limit (deg)")
    s.add_argument("--banks", default="10,20,30", help="commanded banks (deg), comma-separated")
    s.add_argument("--wind", type=float, nargs="+", default=[0.0],
                   help="east wind speeds (m/s), one test each")
    s.add_argument("--out", help="folder for bank_step.png and turn_rate_vs_bank.png")
    s.set_defaults(func=_cmd_aircraft)

    from flowfleet.cli.mavlink import add_parsers

    add_parsers(sub)  # fly, vehicle (ch. 7 on MAVLink aircraft)
    from flowfleet.cli.study import add_parsers as add_study_parsers

    add_study_parsers(sub)  # sweep, study (parameter studies on Dask)
    return p


class _Terminated(KeyboardInterrupt):
    """SIGTERM, turned into an interrupt so that the same cleanup runs as for Ctrl-C."""


def _on_sigterm(signum: int, frame: Any) -> None:
    raise _Terminated()


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the ``flowfleet`` console command; returns the exit status.

    Exit status: 0 success, 2 invalid input (scenario, option, output folder, file read
    back), 3 flow as fast as the vehicles, 4 diverged, 5 vehicle lost, 130 interrupted
    (Ctrl-C or SIGTERM: one line on stderr, nothing published); see
    :mod:`flowfleet.core.errors`.
    """
    parser = build_parser()
    args = parser.parse_args(argv)
    previous = None
    try:
        previous = signal.signal(signal.SIGTERM, _on_sigterm)
    except ValueError:  # not the main thread: leave SIGTERM alone
        previous = None
    retain_heap_memory()  # process-wide allocator setting for the simulations below
    try:
        return int(args.func(args))
    except ConfigError as exc:
        for line in str(exc).splitlines() or [""]:
            print(f"flowfleet: error: {line}", file=sys.stderr)
        return 2
    except FlowfleetError as exc:
        print(f"flowfleet: run stopped: {exc}", file=sys.stderr)
        return exc.exit_code if exc.exit_code > 1 else 3
    except MemoryError:
        print("flowfleet: error: not enough memory for this run; raise simulation.sample_dt, "
              "or lower fleet.runs or fleet.n_vehicles (nothing was written)", file=sys.stderr)
        return 2
    except BrokenPipeError:  # the reader of stdout went away (e.g. `flowfleet schema | head`)
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
        return 0
    except KeyboardInterrupt as exc:
        what = "terminated (SIGTERM)" if isinstance(exc, _Terminated) else "interrupted"
        tail = "; nothing was published" if args.command == "run" else ""
        print(f"flowfleet: {what}{tail}", file=sys.stderr)
        return 130
    finally:
        if previous is not None:
            signal.signal(signal.SIGTERM, previous)


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
