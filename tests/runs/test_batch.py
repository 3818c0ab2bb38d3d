"""Batches of parameter points x replicates (flowfleet.runs.batch): same numbers whatever the
batch or the worker count, every bad point refused before anything runs."""

from __future__ import annotations

import numpy as np
import pytest

from flowfleet.config.scenarios import load_scenario
from flowfleet.core.errors import ConfigError, DivergenceError
from flowfleet.runs.batch import batch_points, run_batch, select_run, validate_points
from tests.helpers.images import assert_png_drawn


def _short(name: str = "fig3.2", t_final: float = 20.0, **values):
    return load_scenario(name).with_values({"simulation.t_final": t_final,
                                            "simulation.sample_dt": 2.0, **values})


def _same(a, b) -> None:
    assert set(a.data_vars) == set(b.data_vars)
    for name in a.data_vars:
        np.testing.assert_array_equal(a[name].values, b[name].values, err_msg=name)


def test_points_cross_lists_first_slowest():
    pts = batch_points({"control.gain": [0.05, 0.1], "control.omega0": [0.1, 0.05, 0.2]})
    assert len(pts) == 6
    assert pts[0] == {"control.gain": 0.05, "control.omega0": 0.1}
    assert pts[1] == {"control.gain": 0.05, "control.omega0": 0.05}
    assert pts[3] == {"control.gain": 0.1, "control.omega0": 0.1}


def test_run_in_batch_equals_run_alone_and_coordinates():
    cfg = _short()
    pts = batch_points({"control.gain": [0.05, 0.1], "control.omega0": [0.1, 0.05]})
    res = run_batch(cfg, pts, [0, 1, 2])
    ds = res.dataset
    assert ds.sizes["run"] == 12
    assert list(ds["replicate"].values) == [0, 1, 2] * 4
    assert list(ds["point"].values) == [0, 0, 0, 1, 1, 1, 2, 2, 2, 3, 3, 3]
    np.testing.assert_array_equal(ds["control.gain"].values, [0.05] * 6 + [0.1] * 6)
    np.testing.assert_array_equal(ds["control.omega0"].values, [0.1] * 3 + [0.05] * 3
                                  + [0.1] * 3 + [0.05] * 3)
    alone = run_batch(cfg, [{"control.gain": 0.1, "control.omega0": 0.05}], [2])
    _same(select_run(ds, 11), alone.dataset)
    # radius 1/omega0 of the run's own point, in its metrics and its one-run Dataset
    assert res.metrics[11]["radius"] == pytest.approx(20.0)
    assert select_run(ds, 11).attrs["radius"] == pytest.approx(20.0)
    assert res.metrics[0]["radius"] == pytest.approx(10.0)
    for key in ("final_radius_error", "final_splay_error", "converged", "time_to_converge"):
        assert res.metrics[11][key] == alone.metrics[0][key]
    assert res.summary["runs"] == 12
    assert res.summary["points"] == 4
    # the workers' metrics are those of the Dataset alone (flowfleet metrics result.nc)
    from flowfleet.runs.batch import batch_metrics

    assert batch_metrics(ds) == res.metrics


def test_replicate_equals_fleet_runs_of_the_plain_run():
    """Replicate j of a batch is run j of the scenario run with fleet.runs > j."""
    from flowfleet.runs.scenario import run

    cfg = _short(**{"fleet.runs": 3})
    plain = run(cfg).dataset
    res = run_batch(cfg, [{}], [1])
    for name in ("x", "y", "theta", "psi"):
        np.testing.assert_array_equal(res.dataset[name].values[:, 0], plain[name].values[:, 1])


def test_noisy_observer_run_alone_equals_run_in_batch():
    """The measurement noise (4.25) of replicate j is its own stream."""
    cfg = _short("fig4.3", t_final=10.0)
    res = run_batch(cfg, batch_points({"estimation.K1": [2.83, 3.0]}), [0, 1, 2])
    alone = run_batch(cfg, [{"estimation.K1": 3.0}], [1])
    _same(select_run(res.dataset, 4), alone.dataset)
    assert not np.array_equal(res.dataset["r_measured_x"].values[:, 3],
                              res.dataset["r_measured_x"].values[:, 4])


def test_workers_give_identical_datasets():
    cfg = _short(t_final=10.0)
    pts = batch_points({"control.gain": [0.05, 0.1, 0.2]})
    one = run_batch(cfg, pts, [0, 1], workers=1)
    two = run_batch(cfg, pts, [0, 1], workers=2)
    _same(one.dataset, two.dataset)
    assert one.metrics == two.metrics


def test_bad_values_named_with_their_position():
    cfg = _short().with_values({"batch": {"control.gain": [0.1, -0.2, 0.3, -1.0]}})
    with pytest.raises(ConfigError) as err:
        validate_points(cfg, batch_points(cfg.batch))
    text = str(err.value)
    assert 'batch."control.gain"[1]' in text
    assert 'batch."control.gain"[3]' in text
    assert "-0.2" in text and "-1.0" in text


def test_lemma1_violation_refused_per_point():
    # Omega/omega0 = 0.01/0.01 = 1 lies inside [1 - eta0, 1 + eta0]: Lemma 1 (3.15)
    cfg = _short()
    with pytest.raises(ConfigError) as err:
        validate_points(cfg, batch_points({"control.omega0": [0.1, 0.01]}))
    assert 'batch."control.omega0"[1]' not in str(err.value)  # not from the table
    assert "point 1" in str(err.value)
    assert "3.15" in str(err.value) or "Lemma 1" in str(err.value)


@pytest.mark.parametrize("path", ["fleet.n_vehicles", "fleet.runs", "simulation.dt",
                                  "control.graph.offsets"])
def test_shape_changing_paths_refused(path):
    with pytest.raises(ConfigError, match="cannot vary within one batch"):
        validate_points(_short(), [{path: 3}])


def test_non_numbers_and_bad_replicates_refused():
    with pytest.raises(ConfigError, match="finite number"):
        validate_points(_short(), [{"control.gain": float("nan")}])
    with pytest.raises(ConfigError, match="replicates"):
        run_batch(_short(), [{}], [0, 0])
    with pytest.raises(ConfigError, match="workers"):
        run_batch(_short(), [{}], [0], workers=0)


def test_failing_run_raises_its_error_naming_run_and_point():
    cfg = _short(t_final=10.0, **{"simulation.runaway_factor": 1e-3})
    with pytest.raises(DivergenceError, match=r"batch run.*point 0") as info:
        run_batch(cfg, [{"control.gain": 0.1}], [0])
    failure = info.value.failure
    assert failure.kind == "diverged" and failure.run == 0
    assert failure.context and failure.context[0].startswith("batch run 0 (point 0: ")
    assert str(info.value) == failure.message()


# --------------------------------------------------------------------------- CLI


def _grid_file(tmp_path, batch: str, t_final: float = 20.0):
    from flowfleet.config.scenarios import scenario_text

    text = scenario_text("fig3.2").replace("t_final = 2000.0", f"t_final = {t_final}")
    text = text.replace("runs = 1", "runs = 2")
    path = tmp_path / "grid.toml"
    path.write_text(text + "\n[batch]\n" + batch)
    return path


def test_cli_runs_a_batch_and_draws_run_0(tmp_path, capsys):
    import json

    import xarray as xr

    from flowfleet.cli.main import main

    path = _grid_file(tmp_path, '"control.gain" = [0.05, 0.1]\n"control.radius" = [10.0, 20.0]\n')
    out = tmp_path / "out"
    rc = main(["run", str(path), "--out", str(out), "--workers", "1", "--quiet"])
    assert rc == 0
    printed = capsys.readouterr().out
    assert "batch of 8 runs (4 points x 2 replicates)" in printed
    metrics = json.loads((out / "metrics.json").read_text())
    assert metrics["batch"]["runs"] == 8 and len(metrics["runs"]) == 8
    assert metrics["runs"][3]["control.radius"] == 20.0
    assert metrics["runs"][3]["radius"] == 20.0
    for name in ("tracks.png", "phase_differences.png"):
        assert_png_drawn(out / name)
    with xr.open_dataset(out / "result.nc") as ds:
        assert list(ds["control.gain"].values) == [0.05] * 4 + [0.1] * 4
        assert list(ds["replicate"].values) == [0, 1] * 4
    assert main(["metrics", str(out / "result.nc")]) == 0
    again = json.loads(capsys.readouterr().out)
    assert again["runs"][5]["final_radius_error"] == metrics["runs"][5]["final_radius_error"]


def test_cli_bad_point_exits_2_before_any_folder(tmp_path, capsys):
    from flowfleet.cli.main import main

    path = _grid_file(tmp_path, '"control.omega0" = [0.1, 0.01]\n')
    out = tmp_path / "out"
    assert main(["run", str(path), "--out", str(out), "--workers", "1", "--quiet"]) == 2
    err = capsys.readouterr().err
    assert "point 1" in err and "control.omega0" in err
    assert not out.exists()
    assert main(["run", str(path), "--out", str(out), "--workers", "0", "--quiet"]) == 2


def test_bad_batch_tables_refused_at_load():
    base = _short()
    for table, needle in [({"control.gian": [1.0]}, "did you mean 'control.gain'"),
                          ({"fleet.n_vehicles": [3, 4]}, "vehicle axis"),
                          ({"control.gain": []}, "at least one value"),
                          ({"control.gain": [True]}, "must be a number"),
                          ({"control.gain": [0.1, 0.1]}, "twice")]:
        with pytest.raises(ConfigError, match=needle):
            base.with_values({"batch": table})


def test_memory_estimate_covers_every_point():
    from flowfleet.core.memory import available_memory

    avail = available_memory()
    if avail is None:
        pytest.skip("the machine does not say how much memory it has")
    cfg = _short(t_final=2000.0, **{"simulation.sample_dt": 0.5, "fleet.runs": 1000})
    values = list(np.linspace(0.01, 0.5, 200))
    needed = cfg.memory_estimate().bytes * len(values) ** 2
    assume = needed > avail
    if not assume:
        pytest.skip("this machine holds even that batch")
    with pytest.raises(ConfigError, match="more than the"):
        cfg.with_values({"batch": {"control.gain": values, "control.phase_gain": values}})


# --------------------------------------------------------------------------- stacked points


@pytest.mark.parametrize("name, table", [
    ("fig3.1", {"control.gain": [0.05, 0.1], "control.radius": [5.0, 8.0]}),
    ("fig3.4b", {"fleet.u_max": [0.1, 0.2]}),
    ("fig4.1", {"estimation.K2": [0.2, 0.3]}),
    ("fig3.2", {"control.gain": [0.05, 0.1], "control.omega0": [0.1, 0.05]}),
    ("fig4.2", {"control.radius": [10.0, 12.0]}),
])
def test_stacked_parameters_equal_one_point_at_a_time(name, table, monkeypatch):
    """Points stacked as per-run parameter arrays (runs, 1) give, bit for bit, what
    simulating each point on its own gives."""
    import flowfleet.runs.batch as batch

    cfg = load_scenario(name)
    cfg = cfg.with_values({"simulation.t_final": 40 * cfg.simulation.dt,
                           "simulation.sample_dt": 4 * cfg.simulation.dt})
    pts = batch_points(table)
    assert batch.stacks(cfg, pts)
    stacked = run_batch(cfg, pts, [0, 2])
    monkeypatch.setattr(batch, "stacks", lambda c, p: False)
    apart = run_batch(cfg, pts, [0, 2])
    _same(stacked.dataset, apart.dataset)
    assert stacked.metrics == apart.metrics


def test_what_stacks():
    from flowfleet.runs.batch import stacks

    assert stacks(_short(), [{"control.gain": 0.1}])
    assert stacks(_short(), [{"control.omega0": 0.05}])  # one time-phase table (3.19) per run
    assert not stacks(_short(), [{"flow.eta0": 0.3}])
    assert stacks(_short("fig3.1"), [{"control.radius": 5.0, "fleet.u_max": 1.0}])


def test_automatic_worker_count():
    from flowfleet.runs.batch import auto_workers, default_workers

    assert auto_workers(_short(), 4) == 1  # 4 x 5 vehicles x 40 steps: no pool
    big = load_scenario("fig3.2")  # 4 000 steps x 5 vehicles
    # the compiled loop's threads use every core of this process: no pool
    assert auto_workers(big, 1000) == 1
    reference = big.with_values({"simulation.path": "numpy"})
    assert auto_workers(reference, 1000) == min(default_workers(), 1000)
    assert auto_workers(reference, 1) == 1


def test_sparse_selection_needs_one_replicate():
    cfg = load_scenario("fig5.6_sparse").with_values({"fleet.runs": 2})
    with pytest.raises(ConfigError, match="one fleet's survey"):
        validate_points(cfg, [{"estimation.R": 0.02}])


def test_tiled_view_joins_consecutive_views_without_copying_and_refuses_the_rest():
    from flowfleet.runs.batch import tiled_view

    rec = np.arange(2 * 7 * 3 * 5, dtype=complex).reshape(2, 7, 3, 5)[0].transpose(1, 0, 2)
    pieces = [rec[:, 0:2].real, rec[:, 2:3].real, rec[:, 3:7].real]  # (3, 7, 5) by run
    joined = tiled_view(pieces, 1)
    assert joined is not None and np.shares_memory(joined, rec)
    np.testing.assert_array_equal(joined, np.concatenate(pieces, axis=1))
    assert tiled_view([rec[:, 0:2].real, rec[:, 3:7].real], 1) is None  # a gap
    assert tiled_view([rec[:, 2:3].real, rec[:, 0:2].real], 1) is None  # out of order
    assert tiled_view([rec[:, 0:2].real, rec[:, 2:4].imag], 1) is None  # another part
    assert tiled_view([np.ones((3, 2)), np.ones((3, 2))], 1) is None  # separate arrays
    assert tiled_view([rec[:, 0:2].real], 1) is None


def test_a_compiled_batch_dataset_shares_the_recorded_samples_and_equals_the_points_alone():
    cfg = _short(t_final=20.0)
    points = batch_points({"control.gain": [0.05, 0.1], "control.omega0": [0.1, 0.12]})
    res = run_batch(cfg, points, [0, 1], workers=1)
    assert res.dataset.attrs["integrator_path"] == "compiled"
    for k, point in enumerate(points):
        alone = run_batch(cfg, [point], [0, 1], workers=1).dataset
        one = res.dataset.isel(run=slice(2 * k, 2 * k + 2))
        for name in ("x", "y", "theta", "gamma", "center_x", "psi", "lyapunov_V"):
            np.testing.assert_array_equal(one[name].values, alone[name].values, err_msg=name)



def test_a_radius_batch_with_progress_bars_runs_its_stacked_model_compiled():
    # with progress shown the batch integrates one stacked model (a time-phase table per
    # run, (3.19)); the compiled loop packs each run's table, as it does for one model per
    # run in the quiet batch (it used to fail on the per-run period), to the same bits
    cfg = _short(t_final=20.0)
    points = batch_points({"control.radius": [10.0, 12.0]})
    shown = run_batch(cfg, points, [0, 1], workers=1, progress=True)
    quiet = run_batch(cfg, points, [0, 1], workers=1)
    assert shown.dataset.attrs["integrator_path"] == "compiled"
    assert quiet.dataset.attrs["integrator_path"] == "compiled"
    for name in ("x", "y", "theta", "psi", "lyapunov_V"):
        np.testing.assert_array_equal(shown.dataset[name].values, quiet.dataset[name].values)
