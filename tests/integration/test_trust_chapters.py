"""The trust guarantees of issue 7 for the runs of chapters 6 and 7: a moving target's run
(the simulator in frame B) and the ground-station loop (particle plant).

Divergence stops the run (exit 4, naming time, run, vehicle, quantity and the limit
passed) and publishes nothing; "converged" rests on a trailing window; the error
estimate covers target runs; the ch. 7 output goes through the same locked, staged
folder; read-back refuses a result that lacks what its kind needs. Also: a sparse
warm-up that does not end before the run is refused at load.
"""

from __future__ import annotations

import math
import signal
import warnings

import numpy as np
import pytest
import tomli_w

from flowfleet.config import parse_scenario
from flowfleet.config.scenarios import load_scenario
from flowfleet.core.errors import ConfigError, DivergenceError, IntegrationErrorWarning
from flowfleet.results.dataset import load_dataset, save_dataset
from flowfleet.results.flight import center_error_verdict, center_errors, reconvergence_times
from flowfleet.results.requirements import missing_requirements, result_kind
from flowfleet.runs.outdir import LOCK_NAME, OutputFolder
from flowfleet.runs.scenario import run
from tests.helpers.scenarios import call, short, spawn, wait_for_lock


def scenario_file(tmp_path, name: str, t_final: float, **edits) -> str:
    """A shortened bundled scenario as a file; ch. 7 on the particle plant."""
    plant = "particle" if "loop" in load_scenario(name).to_document() else None
    src = short(name, t_final=t_final, plant=plant, **edits)
    if "loop" in src:
        src["simulation"]["sample_dt"] = 0.5
    path = tmp_path / f"{name}.toml"
    path.write_text(tomli_w.dumps(src))
    return str(path)


def listing(folder) -> set[str]:
    return {p.name for p in folder.iterdir()} if folder.exists() else set()


def quiet_run(src: dict):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", IntegrationErrorWarning)
        return run(parse_scenario(src))


# --------------------------------------------------------------------------- chapter 6


def test_target_observer_too_stiff_for_dt_exits_4_and_names_the_limit(tmp_path):
    out = tmp_path / "out"
    path = scenario_file(tmp_path, "fig6.5", 60.0, **{"estimation.K2": 1000.0})
    rc, stdout, err = call("run", path, "--out", out, "--quiet")
    assert rc == 4 and "Traceback" not in err and "wrote" not in stdout
    assert "the run diverged at t = " in err and "vehicle" in err
    assert "observer error dynamics (4.3)" in err and "dt <= 0.08808 s" in err
    assert not out.exists()


def test_target_window_verdict_on_the_frame_b_formation():
    """fig6.2 enters its tolerance at t = 159 s: a run ending at 165 s has its last samples
    within tolerance but not the window, so it has not converged; at 300 s it has."""
    early = quiet_run(short("fig6.2", t_final=165.0, sample_dt=1.0)).metrics
    scen = early["convergence"]["ladder"][0]
    assert not early["converged"] and early["time_to_converge"] is None
    assert scen["within_tolerance_from"] is not None
    assert scen["within_tolerance_from"] > 165.0 - early["convergence"]["window_s"]
    late = quiet_run(short("fig6.2", t_final=300.0, sample_dt=1.0)).metrics
    assert late["converged"]
    assert late["time_to_converge"] == pytest.approx(scen["within_tolerance_from"])
    assert late["time_to_converge"] <= 300.0 - late["convergence"]["window_s"]
    assert "lemma2_max_turn_rate" not in late  # frame B's flow (6.2) is not steady


def test_target_run_reports_an_error_estimate_that_scales_as_dt4():
    est = {dt: quiet_run(short("fig6.2", t_final=100.0, dt=dt, sample_dt=1.0))
           .metrics["integration_error_estimate"] for dt in (0.5, 0.1)}
    assert est[0.1] is not None and est[0.1] > 0
    assert 100.0 < est[0.5] / est[0.1] < 5000.0  # (0.5 / 0.1)^4 = 625


def test_target_result_missing_its_track_is_refused_naming_it(tmp_path):
    res = quiet_run(short("fig6.2", t_final=30.0, sample_dt=1.0))
    ds = res.dataset
    assert result_kind(ds.attrs) == "target"
    assert missing_requirements(ds, "metrics") == []
    assert missing_requirements(ds, "figures") == []
    path = save_dataset(ds.drop_vars(["target_vx"]), tmp_path / "edited.nc")
    for command in ("metrics", "plot"):
        rc, _, err = call(command, path)
        assert rc == 2 and "Traceback" not in err
        assert "'target_vx' needed by the target's track (ch. 6" in err
    path = save_dataset(ds.drop_vars(["inertial_x"]), tmp_path / "edited2.nc")
    assert call("metrics", path)[0] == 0  # only the figures need the inertial frame
    rc, _, err = call("plot", path)
    assert rc == 2 and "'inertial_x'" in err


def test_a_tracker_that_blows_up_is_named(monkeypatch):
    """urban_tracker: a NaN in the range-bearing EKF (planted at t = 5 s) stops the run
    naming the tracker, within the 16 steps of the full test."""
    from flowfleet.targets.tracker import RangeBearingTracker

    end_step = RangeBearingTracker.end_step

    def poisoned(self, t, r, z, state, rng):
        out = end_step(self, t, r, z, state, rng)
        if t >= 5.0:
            self.P[0, 2, 2] = np.nan
        return out

    monkeypatch.setattr(RangeBearingTracker, "end_step", poisoned)
    with pytest.raises(DivergenceError) as info:
        quiet_run(short("urban_tracker", t_final=20.0, sample_dt=1.0))
    text = str(info.value)
    assert "target estimate of the range-bearing tracker" in text and ", run 0:" in text
    t = float(text.split("diverged at t = ")[1].split(" s")[0])
    assert 5.0 <= t <= 5.0 + 17 * 0.1


# --------------------------------------------------------------------------- chapter 7


@pytest.mark.parametrize("edits, words", [
    ({"loop.wind": "observer", "loop.observer": {"K2": 5000.0}},
     ["estimate", "(4.2) of the ground station's observer became non-finite",
      "stably by RK4 only for steps <= 0.03939 s", "up to 0.1 s"]),
    ({"aircraft.bank_time_constant": 0.01},
     ["bank phi left (-90, 90) deg", "aircraft.bank_time_constant = 0.01 s",
      "steps <= 2.785 x 0.01 = 0.02785 s"]),
    ({"link.outages": [[1.0, 1.0e6]], "loop.on_stale": "level",
      "loop.loiter_after": math.inf, "simulation.runaway_factor": 2.0},
     ["position r (the plant's true state) ran away", "beyond 2 x the formation scale"]),
], ids=["observer", "bank-response", "runaway"])
def test_ground_station_divergence_exits_4_names_it_and_publishes_nothing(tmp_path, edits,
                                                                         words):
    out = tmp_path / "out"
    out.mkdir()
    (out / "notes.txt").write_text("mine")
    path = scenario_file(tmp_path, "hil7.12", 200.0, **edits)
    rc, stdout, err = call("run", path, "--out", out, "--quiet")
    assert rc == 4 and "Traceback" not in err and "wrote" not in stdout
    assert err.startswith("flowfleet: run stopped: the run diverged at t = ")
    assert "run 0, vehicle " in err and err.rstrip().endswith("Nothing was published.")
    for w in words:
        assert w in err
    assert listing(out) == {"notes.txt"}  # no result, no staging folder, no lock


def test_a_nan_command_is_never_sent():
    """A NaN wind reaching (2.11) stops the run before the plant (which reads NaN as "keep
    the last bank") could hide it."""
    from flowfleet.runs.groundstation import build_groundstation
    from flowfleet.runs.groundstation import run_groundstation as fly

    cfg = parse_scenario(short("hil7.12", plant="particle", t_final=60.0, sample_dt=0.5))
    prepared = build_groundstation(cfg)
    station = prepared.station
    tick = station.tick

    def poisoned(t, seen):
        out = tick(t, seen)
        if t > 10.0:
            station.diagnostics["u"][1] = np.nan
        return out

    station.tick = poisoned
    with pytest.raises(DivergenceError, match=r"run 0, vehicle 1: turn-rate command u \(2.11\) "
                                              r"became non-finite"):
        fly(cfg, prepared=prepared)


def test_ground_station_verdict_needs_the_window():
    res = quiet_run(short("hil7.12", plant="particle", t_final=200.0, sample_dt=0.5))
    m, ds = res.metrics, res.dataset
    verdict = m["center_error_verdict"]
    assert verdict["converged"] and verdict["window_s"] > 50.0
    assert verdict["within_tolerance_from"] <= 200.0 - verdict["window_s"]
    assert "center error within 5 % over the last" in m["summary"]
    # the same run cut 5 s after it entered the tolerance: not converged
    entered = verdict["within_tolerance_from"]
    cut = ds.sel(time=slice(None, entered + 5.0))
    late = center_error_verdict(cut)
    assert float(np.max(center_errors(cut)[-1])) <= 0.05 * 150.0
    assert not late["converged"] and late["within_tolerance_from"] == pytest.approx(entered)


def test_reconvergence_rests_on_a_window_not_a_sample():
    """A vehicle back within tolerance only in the last samples has not re-converged."""
    import xarray as xr

    n, radius = 40, 100.0
    dims = ("time", "run", "vehicle")
    c = np.zeros((n, 1, 2), complex)
    c[10:37, 0, 0] = 30.0                        # disturbed until t = 37
    stale = np.zeros((n, 1, 2))
    stale[10:14, 0, 0] = 1                       # outage 10 .. 14
    ds = xr.Dataset({"center_x": (dims, c.real), "center_y": (dims, c.imag),
                     "stale": (dims, stale)}, coords={"time": np.arange(n, dtype=float)},
                    attrs={"radius": radius, "reconverge_tolerance": 0.05})
    from flowfleet.results.flight import stale_intervals

    intervals = stale_intervals(ds)
    assert reconvergence_times(ds, intervals, window=0.0) == [pytest.approx(23.0)]
    assert reconvergence_times(ds, intervals, window=10.0) == [None]  # 2 s of hold only


def test_ground_station_run_publishes_through_the_locked_folder(tmp_path):
    path = scenario_file(tmp_path, "hil7.9", 40.0)
    out = tmp_path / "out"
    with OutputFolder(out):
        rc, stdout, err = call("run", path, "--out", out, "--quiet")
        assert rc == 2 and stdout == "" and "is in use by another flowfleet run" in err
    (out / ".partial-left-by-a-kill").mkdir(parents=True)
    (out / LOCK_NAME).write_text("999999\n")
    rc, stdout, err = call("run", path, "--out", out, "--quiet", "--no-figures")
    assert rc == 0, err
    assert listing(out) == {"result.nc", "metrics.json"}
    assert "formation:" in stdout and "center error within" in stdout


def test_sigterm_ends_a_ground_station_run_like_ctrl_c(tmp_path):
    path = scenario_file(tmp_path, "hil7.9", 100000.0)
    out = tmp_path / "out"
    proc = spawn("run", path, "--out", out, "--quiet", "--no-figures")
    try:
        wait_for_lock(out, proc)
        proc.send_signal(signal.SIGTERM)
        stdout, err = proc.communicate(timeout=120)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.communicate()
    assert proc.returncode == 130
    assert err == "flowfleet: terminated (SIGTERM); nothing was published\n"
    assert "wrote" not in stdout and not out.exists()


def test_loop_study_is_published_through_a_locked_folder(tmp_path):
    out = tmp_path / "study"
    argv = ("study-loop", "hil7.9", "--out", out, "--rates", "3", "--delays", "0.5",
            "--runs", "1", "--t-final", "40", "--compensation", "none", "--quiet")
    with OutputFolder(out):
        rc, _, err = call(*argv)
        assert rc == 2 and "is in use by another flowfleet run" in err
    rc, stdout, err = call(*argv)
    assert rc == 0, err
    assert listing(out) == {"loop_study.csv", "loop_study.json", "loop_study.png"}
    rc, _, err = call(*argv)
    assert rc == 2 and "already holds a result (loop_study.png, loop_study.json" in err


def test_ground_station_results_read_back_by_kind(tmp_path):
    res = quiet_run(short("hil7.9", plant="particle", t_final=40.0, sample_dt=0.5))
    ds = res.dataset
    assert result_kind(ds.attrs) == "groundstation"
    path = save_dataset(ds, tmp_path / "gs.nc")
    rc, out, err = call("metrics", path)
    assert rc == 0, err
    assert '"center_error_verdict"' in out and '"link"' in out
    edited = save_dataset(load_dataset(path).drop_vars(["bank_command"]), tmp_path / "e.nc")
    for command in ("metrics", "plot"):
        rc, _, err = call(command, edited)
        assert rc == 2 and "Traceback" not in err
        assert "'bank_command' needed by the ground-station metrics (ch. 7" in err
    edited = save_dataset(load_dataset(path).drop_vars(["packets_lost"]), tmp_path / "f.nc")
    rc, _, err = call("metrics", edited)
    assert rc == 2 and "'packets_lost' needed by the link counters" in err


def test_bank_sweep_reads_back_by_its_own_needs(tmp_path):
    res = quiet_run(short("hil7.6", plant="particle", t_final=6.0, sample_dt=0.5))
    ds = res.dataset
    assert result_kind(ds.attrs) == "bank_sweep"
    assert missing_requirements(ds, "metrics") == []  # no formation asked of it
    path = save_dataset(ds, tmp_path / "sweep.nc")
    rc, out, err = call("metrics", path)
    assert rc == 0 and '"per_wind"' in out, err
    edited = save_dataset(load_dataset(path).drop_vars(["measured_turn_rate"]),
                          tmp_path / "e.nc")
    rc, _, err = call("metrics", edited)
    assert rc == 2 and "'measured_turn_rate' needed by the bank sweep (ch. 7" in err


# --------------------------------------------------------------------------- chapter 5 fix


@pytest.mark.parametrize("t_final", [30.0, 60.0])
def test_sparse_warmup_must_end_before_the_run(t_final):
    with pytest.raises(ConfigError) as exc:
        parse_scenario(short("fig5.6_sparse", t_final=t_final))
    assert exc.value.field == "estimation.sparse.warmup"
    assert f"not before the end of the run simulation.t_final = {t_final:g} s" in str(exc.value)


def test_sparse_warmup_refused_from_the_cli_in_one_line(tmp_path):
    path = scenario_file(tmp_path, "fig5.6_sparse", 30.0)
    rc, out, err = call("run", path, "--out", tmp_path / "out", "--quiet")
    assert rc == 2 and out == "" and "Traceback" not in err
    assert err.count("\n") == 1 and "estimation.sparse.warmup" in err
    assert not (tmp_path / "out").exists()
