"""Helpers shared by the tests: shortened bundled scenarios and the CLI in-process."""

from __future__ import annotations

import contextlib
import copy
import io
import os
import re
import subprocess
import sys
import time
import tomllib
from pathlib import Path

from flowfleet.cli.main import main
from flowfleet.config.scenarios import load_scenario, scenario_text
from flowfleet.runs.outdir import LOCK_NAME
from tests.helpers import REPO

SRC = REPO / "src"


def short(name: str, *, t_final: float | None = None, dt: float | None = None,
          sample_dt: float | None = None, plant: str | None = None, **edits) -> dict:
    """A bundled scenario with ``table.key`` edits, e.g. ``{"control.gain": 2.0}``;
    ``plant`` flies a ground-station scenario on that plant (its own keys switched)."""
    src = copy.deepcopy(load_scenario(name).to_document())
    if plant is not None and "aircraft" in src:
        from flowfleet.config.schema.groundstation import switch_plant

        src["aircraft"] = switch_plant(src["aircraft"], plant)
    sim = src["simulation"]
    if dt is not None:
        sim["dt"] = dt
    if t_final is not None:
        sim["t_final"] = t_final
    sim["sample_dt"] = sample_dt if sample_dt is not None else sim["dt"] * 10
    for path, value in edits.items():
        table, key = path.rsplit(".", 1)
        node = src
        for part in table.split("."):
            node = node.setdefault(part, {})
        node[key] = value
    return src


def toml_text(name: str, **subs: str) -> str:
    """``flowfleet show NAME`` with single lines ``key = value`` replaced."""
    text = scenario_text(name)
    for key, value in subs.items():
        text, n = re.subn(rf"(?m)^{re.escape(key)} = .*$", f"{key} = {value}", text)
        assert n == 1, key
    tomllib.loads(text)
    return text


def call(*argv) -> tuple[int, str, str]:
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        rc = main([str(a) for a in argv])
    return rc, out.getvalue(), err.getvalue()


def spawn(*argv: str | Path) -> subprocess.Popen:
    env = dict(os.environ, PYTHONPATH=os.pathsep.join(
        [str(SRC)] + ([os.environ["PYTHONPATH"]] if os.environ.get("PYTHONPATH") else [])))
    return subprocess.Popen([sys.executable, "-m", "flowfleet.cli", *map(str, argv)],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env)


def wait_for_lock(out: Path, proc: subprocess.Popen, timeout: float = 60.0) -> str:
    """Wait until ``proc`` holds the folder's lock; return the pid written in it."""
    lock = out / LOCK_NAME
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if proc.poll() is not None:
            raise AssertionError(f"run ended early: {proc.communicate()}")
        try:
            text = lock.read_text().strip()
        except FileNotFoundError:
            text = ""
        if text == str(proc.pid) and any(p.name.startswith(".partial-")
                                         for p in out.iterdir()):
            return text
        time.sleep(0.05)
    raise AssertionError("the run never took the lock")
