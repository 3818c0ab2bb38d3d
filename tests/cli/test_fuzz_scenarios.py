"""Property-based fuzz of the scenario reader and ``flowfleet run``: no input ends in a traceback.

Valid scenario documents are mutated (wrong types, extremes, NaN/inf, missing,
duplicated and extra keys, keys moved to another table, bytes that are not TOML) and
run through the command line in-process. Whatever the input, the command ends with a
status of the exit table (0 ok, 2 refused, 3 |f| >= v0, 4 diverged) and a message,
and a refused input leaves no result. The fuzz is derandomized and bounded.
"""

from __future__ import annotations

import contextlib
import copy
import io
import math
import subprocess
import sys
import tempfile
from pathlib import Path
from typing import Any

import pytest
import tomli_w
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from flowfleet.cli.main import main
from flowfleet.config.schema import parse_scenario
from flowfleet.core.errors import ConfigError
from tests.helpers import REPO

SRC = REPO / "src"

BASES: list[dict[str, Any]] = [
    {"scenario": {"name": "circle"}, "fleet": {"n_vehicles": 3, "seed": 1},
     "flow": {"kind": "uniform", "value": 0.3},
     "control": {"law": "circular", "omega0": 0.2, "gain": 0.1},
     "simulation": {"t_final": 2.0, "dt": 0.5}},
    {"scenario": {"name": "splay"}, "fleet": {"n_vehicles": 3, "initial": {"spread": 5.0}},
     "flow": {"kind": "rotating", "eta0": 0.3, "Omega": 0.01},
     "control": {"law": "prescribed_timesplay", "radius": 5.0, "gain": 0.1, "phase_gain": 1.0,
                 "center": [0.0, 0.0], "graph": {"kind": "ring"}},
     "simulation": {"t_final": 2.0, "dt": 0.5}, "checks": {"flow_check": True}},
    {"scenario": {"name": "observer"}, "fleet": {"n_vehicles": 2, "runs": 2},
     "flow": {"kind": "uniform", "value": [0.2, -0.1]},
     "control": {"law": "prescribed_center", "omega0": 0.2, "gain": 0.1, "center": [1.0, 0.0]},
     "simulation": {"t_final": 2.0, "dt": 0.5},
     "estimation": {"kind": "uniform_observer", "K2": 0.2,
                    "noise": {"kind": "gaussian", "sigma": 0.1}}},
    {"scenario": {"name": "consensus"}, "fleet": {"n_vehicles": 4},
     "flow": {"kind": "basis", "basis": {"kind": "sincos"}, "coefficients": [0.1, 0.1, 0.1, 0.1]},
     "control": {"law": "circular", "omega0": 0.2, "gain": 0.1},
     "simulation": {"t_final": 2.0, "dt": 0.5},
     "estimation": {"kind": "consensus", "p": 2, "graph": {"kind": "circulant", "offsets": [1]},
                    "resolution": 5}},
    {"scenario": {"name": "target"}, "fleet": {"n_vehicles": 3, "seed": 2},
     "target": {"kind": "turn", "speed": 0.3, "period": 200.0, "frame_times": [1.0],
                "tracker": {"range_sigma": 0.1, "bearing_sigma": 0.02}},
     "control": {"law": "prescribed_center", "omega0": 0.2, "gain": 0.1, "center": [0.0, 0.0],
                 "informed": "all"},
     "simulation": {"t_final": 2.0, "dt": 0.5}},
    {"scenario": {"name": "track"}, "fleet": {"n_vehicles": 2},
     "flow": {"kind": "uniform", "value": [0.05, 0.0]},
     "target": {"kind": "track", "track": "visnjan", "vehicle_speed": 35.0,
                "velocity": "smoothed", "max_speed": 70.0},
     "control": {"law": "prescribed_center", "radius": 14.0, "gain": 0.05, "center": [0.0, 0.0]},
     "simulation": {"t_final": 2.0, "dt": 0.5},
     "estimation": {"kind": "uniform_observer", "K2": 0.2, "allow_model_mismatch": True}},
]

NAN, INF = math.nan, math.inf
NUMBERS = st.one_of(
    st.sampled_from([NAN, INF, -INF, 0.0, -0.0, 1e308, -1e308, 1e-300, 0.5, 1.0, 2.0]),
    st.floats(-10, 10, allow_nan=False),
    st.sampled_from([0, -1, 1, 2, 3, 2**63, -(2**63), 10**30]),
    st.integers(-5, 50),
)
VALUES = st.one_of(
    NUMBERS,
    st.booleans(),
    st.text(max_size=6),
    st.sampled_from(["all", "ring", "inf", "uniform", "circular", "gaussian", "given",
                     "visnjan", "gcv", "track", "shuttle", "constant"]),
    st.lists(NUMBERS, max_size=4),
    st.dictionaries(st.sampled_from(["kind", "value", "sigma"]),
                    st.one_of(st.text(max_size=6), NUMBERS), max_size=2),
)
KEYS = st.one_of(st.sampled_from(["dt", "gain", "kind", "law", "seed", "n_vehicles", "eta0",
                                  "sample_dt", "phase_gain", "noise", "graph", "positions",
                                  "offsets", "center", "K1", "basis", "runs", "speed",
                                  "target", "tracker", "period", "radius", "track",
                                  "fix_rate", "sha256", "vehicle_speed", "peak_speed"]),
                 st.text("abcdefghijklmnopqrstuvwxyz_", min_size=1, max_size=8))


def paths(node: Any, prefix: tuple = ()) -> list[tuple]:
    """Every key path of a document (tables and values)."""
    out = []
    if isinstance(node, dict):
        for k, v in node.items():
            out.append(prefix + (k,))
            out.extend(paths(v, prefix + (k,)))
    return out


def tables(node: Any, prefix: tuple = ()) -> list[tuple]:
    out = [prefix] if isinstance(node, dict) else []
    if isinstance(node, dict):
        for k, v in node.items():
            out.extend(tables(v, prefix + (k,)))
    return out


def get(doc: dict, path: tuple) -> Any:
    for k in path:
        doc = doc[k]
    return doc


@st.composite
def mutated_documents(draw) -> tuple[dict[str, Any], str | None]:
    """A base document with 1-3 mutations; optionally a text-level mutation (None: none)."""
    doc = copy.deepcopy(draw(st.sampled_from(BASES)))
    for _ in range(draw(st.integers(1, 3))):
        op = draw(st.sampled_from(["set", "set", "delete", "extra", "move"]))
        all_paths = paths(doc)
        if not all_paths:
            break
        path = draw(st.sampled_from(all_paths))
        parent = get(doc, path[:-1])
        if op == "set":
            parent[path[-1]] = draw(VALUES)
        elif op == "delete":
            del parent[path[-1]]
        elif op == "extra":
            target = get(doc, draw(st.sampled_from(tables(doc))))
            target[draw(KEYS)] = draw(VALUES)
        else:  # move a key into another table
            target = get(doc, draw(st.sampled_from(tables(doc))))
            value = parent.pop(path[-1])
            target[path[-1]] = value
    text_op = draw(st.sampled_from([None, None, None, None, "duplicate", "garbage",
                                    "truncate"]))
    return doc, text_op


def scenario_bytes(doc: dict[str, Any], text_op: str | None, rnd: int) -> bytes:
    text = tomli_w.dumps(doc)
    lines = text.splitlines(keepends=True)
    if text_op == "duplicate":
        keyed = [i for i, line in enumerate(lines) if " = " in line]
        if keyed:
            i = keyed[rnd % len(keyed)]
            lines.insert(i + 1, lines[i])
        return "".join(lines).encode()
    if text_op == "garbage":
        return bytes([0xFF, 0x00, 0xFE]) + text.encode()[: rnd % 40]
    if text_op == "truncate":
        return text.encode()[: rnd % max(len(text), 1)]
    return text.encode()


def too_long_to_run(doc: dict[str, Any]) -> bool:
    """A valid document whose run would take long (many steps, vehicles or iterations)."""
    try:
        cfg = parse_scenario(doc)
    except ConfigError:
        return False
    sim, fleet = cfg.simulation, cfg.fleet
    steps = sim.t_final / sim.dt
    est = cfg.estimation
    return (steps > 400 or fleet.runs * fleet.n_vehicles > 64
            or getattr(est, "p", 1) > 50 or getattr(est, "resolution", 3) > 101
            or (sim.control_dt is not None and sim.t_final / sim.control_dt > 400))


def run_cli(path: Path, out: Path) -> tuple[int, str]:
    err = io.StringIO()
    with contextlib.redirect_stdout(io.StringIO()), contextlib.redirect_stderr(err):
        rc = main(["run", str(path), "--out", str(out), "--quiet", "--no-figures"])
    return rc, err.getvalue()


@settings(max_examples=200, derandomize=True, deadline=None, database=None,
          suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large])
@given(mutated_documents(), st.integers(0, 10**6))
def test_no_input_ends_in_a_traceback(case, rnd):
    doc, text_op = case
    try:
        data = scenario_bytes(doc, text_op, rnd)
    except (TypeError, ValueError):  # a value TOML cannot hold (e.g. a key tomli-w refuses)
        return
    if text_op is None and too_long_to_run(doc):
        return  # valid and slow: nothing to learn about bad input
    with tempfile.TemporaryDirectory() as tmp:
        path, out = Path(tmp) / "s.toml", Path(tmp) / "out"
        path.write_bytes(data)
        rc, stderr = run_cli(path, out)
        assert rc in (0, 2, 3, 4), (rc, stderr)
        assert "Traceback" not in stderr
        if rc == 0:
            assert (out / "result.nc").is_file()
        else:
            assert stderr.startswith("flowfleet: "), stderr
            assert not (out / "result.nc").exists() and not (out / "metrics.json").exists()
        if rc == 2:
            assert stderr.startswith("flowfleet: error: "), stderr


def _file(name: str, content: bytes | str | None):
    def make(folder: Path) -> Path:
        path = folder / name
        if content is None:
            path.mkdir()
        elif isinstance(content, bytes):
            path.write_bytes(content)
        else:
            path.write_text(content)
        return path

    return make


@pytest.mark.parametrize(
    ("make", "words"),
    [
        (_file("bin.toml", b"\x00\xff\xfe\x80 not text"), "not UTF-8"),
        (_file("sub", None), "is a directory"),
        (_file("big.toml", tomli_w.dumps(BASES[0]).replace("n_vehicles = 3",
                                                           "n_vehicles = " + "9" * 400)),
         "fleet.n_vehicles: the run needs about"),
        (_file("deep.toml", "a = " + "[" * 5000 + "]" * 5000 + "\n"), "not valid TOML"),
    ],
    ids=["binary", "directory", "huge-integer", "nested"],
)
def test_command_answers_in_one_line_without_traceback(tmp_path, make, words):
    path = make(tmp_path)
    rc, stderr = run_cli(path, tmp_path / "out")
    assert rc == 2 and stderr.count("\n") == 1, stderr
    assert stderr.startswith("flowfleet: error: ") and words in stderr, stderr
    assert not (tmp_path / "out").exists()


@pytest.mark.parametrize(
    "make",
    [_file("bin.toml", b"\x00\xff\xfe\x80 not text"),
     _file("big.toml", tomli_w.dumps(BASES[0]).replace("n_vehicles = 3",
                                                       "n_vehicles = " + "9" * 400))],
    ids=["binary", "huge-integer"],
)
def test_installed_command_prints_no_traceback(tmp_path, make):
    path = make(tmp_path)
    proc = subprocess.run([sys.executable, "-m", "flowfleet.cli", "run", str(path), "--out",
                           str(tmp_path / "out"), "--quiet"], capture_output=True, text=True,
                          env={"PYTHONPATH": str(SRC), "PATH": ""}, timeout=120)
    assert proc.returncode == 2, proc.stderr
    assert "Traceback" not in proc.stderr
    assert proc.stderr.startswith("flowfleet: error: ") and proc.stderr.count("\n") == 1
    assert not (tmp_path / "out").exists()


def test_run_too_large_for_the_machine_is_refused_before_any_work(tmp_path):
    err = io.StringIO()
    with contextlib.redirect_stdout(io.StringIO()), contextlib.redirect_stderr(err):
        rc = main(["run", "fig3.2", "--out", str(tmp_path / "out"), "--runs", str(10**12)])
    assert rc == 2
    stderr = err.getvalue()
    assert stderr.count("\n") == 1 and "fleet.runs" in stderr and "available" in stderr
    assert "sample_dt" in stderr and "n_vehicles" in stderr
    assert not (tmp_path / "out").exists()
