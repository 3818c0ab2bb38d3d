"""Helpers of the MAVLink tests: free loopback ports, vehicles in threads, a fake link."""

from __future__ import annotations

import os
import signal
import socket
import subprocess
import sys
import threading
import time
from collections.abc import Iterator
from contextlib import contextmanager

from flowfleet.cli.mavlink import build_vehicle_plant
from flowfleet.config.scenarios import load_scenario
from flowfleet.groundstation.mavlink.protocol import open_connection, parse_connection
from flowfleet.groundstation.mavlink.vehicle import SimulatedVehicle, VehicleSettings


def free_udp_port() -> int:
    """A UDP port on 127.0.0.1 that nothing is bound to now."""
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


class FakeConnection:
    """Stands in for a pymavlink connection: records writes, serves queued reads."""

    def __init__(self) -> None:
        self.written: list[bytes] = []
        self.inbox: list[bytes] = []
        self.fd = None

    def write(self, buf: bytes) -> None:
        self.written.append(bytes(buf))

    def recv(self, n: int | None = None) -> bytes:
        return self.inbox.pop(0) if self.inbox else b""

    def close(self) -> None:
        pass


@contextmanager
def vehicles_in_threads(specs: list[dict], scenario: str = "hil7.9",
                        aircraft: str = "particle") -> Iterator[list[SimulatedVehicle]]:
    """Run simulated vehicles (``{"port":, "index":, **VehicleSettings}``) in threads."""
    cfg = load_scenario(scenario)
    stop = threading.Event()
    out, threads, conns = [], [], []
    try:
        for spec in specs:
            spec = dict(spec)
            port = spec.pop("port")
            index = spec.pop("index", 0)
            plant, c = build_vehicle_plant(cfg, index, aircraft)
            ep = parse_connection(f"udpout:127.0.0.1:{port}")
            settings = VehicleSettings(**spec)
            conn = open_connection(ep, settings.sysid, 1)
            conns.append(conn)
            v = SimulatedVehicle(plant, conn, settings, (39.16, -76.90, 0.0))
            out.append(v)
            th = threading.Thread(target=v.run, kwargs={"stop": stop.is_set, "tick": 0.005},
                                  daemon=True)
            threads.append(th)
            th.start()
        yield out
    finally:
        stop.set()
        for th in threads:
            th.join(timeout=5)
        for c in conns:
            c.close()


def interrupt_fly(argv: list[str], vehicles: list) -> tuple[int, str]:
    """Run ``flowfleet fly argv`` in a subprocess, send it SIGINT once every vehicle has
    accepted a few commands; its exit status and stderr. Unless ``argv`` sets it, the
    discovery waits 20 s (not 10): the vehicles' threads share a test process, and the
    machine other tests."""
    if "--discover-timeout" not in argv:
        argv = [*argv, "--discover-timeout", "20"]
    proc = subprocess.Popen([sys.executable, "-m", "flowfleet.cli", "fly", *argv],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            env={**os.environ, "MPLBACKEND": "Agg"})
    try:
        deadline = time.monotonic() + 60
        while not all(v.commands_accepted > 5 for v in vehicles):
            if proc.poll() is not None:
                _, err = proc.communicate()
                raise AssertionError(f"fly exited ({proc.returncode}) before every vehicle "
                                     f"accepted 6 commands: {err}")
            assert time.monotonic() < deadline, (
                "no 6 commands accepted by every vehicle within 60 s: "
                f"{[v.commands_accepted for v in vehicles]}")
            time.sleep(0.2)
        proc.send_signal(signal.SIGINT)
        _, err = proc.communicate(timeout=30)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    return proc.returncode, err
