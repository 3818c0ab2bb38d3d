"""flowfleet fly against simulated MAVLink vehicles: does the real-time path keep up, and
does it fly like the in-process run?

Starts two ``flowfleet vehicle`` processes on loopback UDP (JSBSim Aerosonde by default,
``--aircraft particle`` for the fast plant), flies ``hil7.9`` on them with ``flowfleet fly``
at ``--speedup`` times real time, and prints the run's metrics beside those of the same
scenario flown in process on the same plant (``aircraft.plant`` switched to match), with the
issue's target: the same metrics within a few per cent. It also prints the simulated
seconds each vehicle flew per wall-clock second against the speed-up asked for (a vehicle
that cannot keep up falls behind its own clock). No timing is asserted anywhere.
Run: ``python benchmarks/bench_mavlink.py [--aircraft particle] [--speedup 4] [--t-final 200]``.
"""

from __future__ import annotations

import argparse
import json
import os
import socket
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from flowfleet.config.scenarios import load_scenario
from flowfleet.runs.scenario import run_scenario

TARGET_REL = 0.05   # "within a few %"


def _port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _scenario(aircraft: str, folder: Path) -> Path:
    """hil7.9, on the JSBSim Aerosonde at dynamically similar conditions (README, ch. 7):
    25 m/s, radius and start scaled by (25/14)^2, K_D = 0; as printed for the particle."""
    import tomli_w

    from flowfleet.groundstation.plants.envelope import similar_conditions

    doc = load_scenario("hil7.9").to_document()
    if aircraft != "particle":
        sim = similar_conditions(14.0, 0.0, 150.0, 25.0)
        k2 = sim["radius"] / 150.0
        doc["fleet"]["speed"] = 25.0
        doc["fleet"]["initial"]["positions"] = [[k2 * x, k2 * y] for x, y in
                                                doc["fleet"]["initial"]["positions"]]
        doc["control"]["radius"] = sim["radius"]
        doc["aircraft"] = {"plant": "jsbsim", "model": aircraft if aircraft != "jsbsim"
                           else "aerosonde", "altitude": 100.0}
        doc["loop"]["pid"]["K_D"] = 0.0
        doc["scenario"]["name"] = "hil7.9-aerosonde"
    path = folder / "scenario.toml"
    path.write_text(tomli_w.dumps(doc))
    return path


def main() -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("--aircraft", default="jsbsim")
    ap.add_argument("--speedup", type=float, default=4.0)
    ap.add_argument("--t-final", type=float, default=200.0)
    args = ap.parse_args()
    env = {**os.environ, "MPLBACKEND": "Agg"}
    cli = [sys.executable, "-m", "flowfleet.cli.main"]
    out = Path(tempfile.mkdtemp(prefix="bench-mavlink-"))
    scenario = _scenario(args.aircraft, out)
    ports = [_port(), _port()]
    vehicles = [subprocess.Popen(cli + ["vehicle", "--aircraft", args.aircraft, "--mavlink",
                                        f"udpout:127.0.0.1:{p}", "--sysid", str(k + 1),
                                        "--index", str(k), "--speedup", str(args.speedup),
                                        "--scenario", str(scenario),
                                        "--start-on-command"], env=env,
                                 stdout=subprocess.PIPE, text=True)
                for k, p in enumerate(ports)]
    start = time.perf_counter()
    try:
        fly = subprocess.run(cli + ["fly", str(scenario), "--out", str(out / "fly"), "--t-final",
                                    str(args.t_final), "--speedup", str(args.speedup),
                                    "--stream-rate", "5", "--no-keys", "--no-figures",
                                    "--discover-timeout", "120", "--status", "off"]
                             + [x for p in ports for x in ("--connect", f"udp:127.0.0.1:{p}")],
                             env=env, capture_output=True, text=True)
    finally:
        for v in vehicles:
            v.terminate()
        logs = [v.communicate(timeout=60)[0] for v in vehicles]
    wall = time.perf_counter() - start
    if fly.returncode != 0:
        print(fly.stderr)
        return 1
    flown = json.loads((out / "fly" / "metrics.json").read_text())
    cfg = load_scenario(str(scenario)).with_values({"simulation.t_final": args.t_final})
    ref = run_scenario(cfg, figures=False).metrics
    print(f"{cfg.name} on two {args.aircraft} vehicles over loopback UDP at {args.speedup:g}x, "
          f"{args.t_final:g} s simulated, {wall:.1f} s wall")
    print(f"{'metric':34s} {'fly':>12s} {'in process':>12s}   target")
    for key in ("time_to_converge", "max_turn_rate", "center_error_fleet_percent"):
        a, b = flown.get(key), ref.get(key)
        rel = "" if not (a and b) else f"{100 * (a - b) / b:+.1f} %"
        print(f"{key:34s} {a!s:>12.8} {b!s:>12.8}   within {100 * TARGET_REL:g} % ({rel})")
    s0, s1 = flown["lyapunov"]["S"]["initial"], ref["lyapunov"]["S"]["initial"]
    print(f"{'Lyapunov S(0)':34s} {s0:12.6g} {s1:12.6g}")
    for line in logs:
        print("  " + line.strip().splitlines()[-1])
    return 0


if __name__ == "__main__":
    sys.exit(main())
