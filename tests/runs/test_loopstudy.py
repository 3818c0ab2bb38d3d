"""The update-rate and delay study of the ground-station loop (beyond the dissertation)."""

from __future__ import annotations

import contextlib
import csv
import io
import json

import pytest

from flowfleet.cli.main import main
from flowfleet.config.scenarios import load_scenario
from flowfleet.core.errors import ConfigError
from flowfleet.runs.loopstudy import loop_study, study_point, summarize
from tests.helpers.images import assert_png_drawn


def test_a_slow_loop_fails_where_the_dissertations_rate_converges():
    cfg = load_scenario("hil7.9").with_value("aircraft.plant", "particle")
    fast = study_point(cfg, 3.0, 0.0, runs=2, t_final=200.0)
    slow = study_point(cfg, 0.1, 0.0, runs=2, t_final=200.0)
    assert fast["converged_fraction"] == 1.0 and fast["center_error_percent"] < 1.0
    assert slow["converged_fraction"] == 0.0
    rows = [dict(fast), dict(slow)]
    (s,) = summarize(rows)
    assert s["slowest_converging_rate_hz"] == 3.0


def test_study_cli_writes_table_json_and_figure(tmp_path):
    out = tmp_path / "study"
    buf, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(buf), contextlib.redirect_stderr(err):
        rc = main(["study-loop", "hil7.9", "--out", str(out), "--rates", "3",
                   "--delays", "0.5", "--compensation", "none", "--runs", "1",
                   "--t-final", "60", "--quiet"])
    assert rc == 0, err.getvalue()
    assert "slowest converging rate" in buf.getvalue()
    rows = list(csv.DictReader((out / "loop_study.csv").open()))
    assert {(r["rate_hz"], r["delay_s"]) for r in rows} == {("3.0", "0.0"), ("3.0", "0.5")}
    summary = json.loads((out / "loop_study.json").read_text())["summary"]
    assert summary[0]["law"] == "circular"
    assert_png_drawn(out / "loop_study.png")
    with contextlib.redirect_stdout(io.StringIO()), contextlib.redirect_stderr(err):
        assert main(["study-loop", "hil7.9", "--out", str(out), "--rates", "3",
                     "--delays", "0.5", "--quiet"]) == 2            # a study is there


def test_study_refusals():
    cfg = load_scenario("hil7.9").with_value("aircraft.plant", "particle")
    for kwargs, field in [({"rates": [0.0], "delays": [0.0]}, "--rates"),
                          ({"rates": [3.0], "delays": [-1.0]}, "--delays"),
                          ({"rates": [3.0], "delays": [0.0], "compensations": ["smith"]},
                           "--compensation")]:
        with pytest.raises(ConfigError) as info:
            loop_study([cfg], **kwargs)
        assert info.value.field == field
    with pytest.raises(ConfigError, match="not a ground-station"):
        loop_study([load_scenario("fig3.2")], [3.0], [0.0])
