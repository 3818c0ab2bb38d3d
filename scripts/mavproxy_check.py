"""Check a simulated flowfleet vehicle with MAVProxy, a MAVLink client not written here.

Starts ``flowfleet vehicle`` (particle plant) on a loopback UDP port, runs MAVProxy headless
(``--non-interactive``) against it for a few seconds, then reads MAVProxy's own telemetry
log and prints the vehicle's system id, flight mode, arming state and position as MAVProxy
received them. Exits 0 when MAVProxy saw a fixed-wing ArduPlane in GUIDED with a position
near the scenario's start, 1 otherwise, 77 when MAVProxy is not installed.

    pip install MAVProxy        # large (it pulls in OpenCV and VTK): not a test dependency
    python scripts/mavproxy_check.py
"""

from __future__ import annotations

import shutil
import socket
import subprocess
import sys
import tempfile
import time
from pathlib import Path


def main() -> int:
    mavproxy = shutil.which("mavproxy.py")
    if mavproxy is None:
        print("MAVProxy is not installed (pip install MAVProxy)")
        return 77
    from pymavlink import mavutil

    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    work = Path(tempfile.mkdtemp(prefix="mavproxy-check-"))
    vehicle = subprocess.Popen([sys.executable, "-m", "flowfleet.cli", "vehicle", "--aircraft",
                                "particle", "--mavlink", f"udpout:127.0.0.1:{port}",
                                "--sysid", "3", "--quiet"])
    proxy = subprocess.Popen([mavproxy, f"--master=udpin:127.0.0.1:{port}", "--non-interactive",
                              f"--state-basedir={work}", "--cmd=module unload console"],
                             stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    try:
        time.sleep(12)
    finally:
        proxy.terminate()
        vehicle.terminate()
        try:
            out, _ = proxy.communicate(timeout=20)
        except subprocess.TimeoutExpired:
            proxy.kill()
            out, _ = proxy.communicate()
        vehicle.wait(timeout=20)
    print("\n".join(line for line in out.splitlines() if "Unloading" not in line))
    logs = sorted(work.rglob("*.tlog"))
    if not logs:
        print("MAVProxy wrote no telemetry log")
        return 1
    log = mavutil.mavlink_connection(str(logs[0]))
    hb = pos = None
    while (m := log.recv_match(type=["HEARTBEAT", "GLOBAL_POSITION_INT"])) is not None:
        if m.get_srcSystem() != 3:
            continue
        if m.get_type() == "HEARTBEAT":
            hb = m
        else:
            pos = m
    shutil.rmtree(work, ignore_errors=True)
    if hb is None or pos is None:
        print("MAVProxy received no HEARTBEAT or position from system 3")
        return 1
    mode = mavutil.mode_mapping_bynumber(hb.type).get(hb.custom_mode, hb.custom_mode)
    armed = bool(hb.base_mode & 128)
    print(f"MAVProxy saw system 3: type {hb.type}, autopilot {hb.autopilot}, mode {mode}, "
          f"armed {armed}, position {pos.lat / 1e7:.6f} {pos.lon / 1e7:.6f}, "
          f"{pos.relative_alt / 1000:.1f} m")
    ok = (hb.type == 1 and hb.autopilot == 3 and mode == "GUIDED" and armed
          and abs(pos.lat / 1e7 - 39.16) < 0.01 and abs(pos.lon / 1e7 + 76.90) < 0.01)
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
