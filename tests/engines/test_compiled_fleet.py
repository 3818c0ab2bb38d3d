"""The one-pass compiled loop for large fleets (flowfleet.engines.compiled.fleet) against the
NumPy reference: circular laws (3.6), (3.10) in flows uniform in space."""

from __future__ import annotations

import dataclasses

import numba
import numpy as np
import pytest

from flowfleet.config import parse_scenario
from flowfleet.config.builders import build_simulation
from flowfleet.core.errors import FlowSpeedError
from flowfleet.engines.compiled import fleet as compiled_fleet
from flowfleet.engines.compiled.per_run import simulate_runs
from flowfleet.engines.simulation import simulate
from flowfleet.models.flows import RotatingFlow
from tests.engines.test_compiled import (
    _close,
    _edit,
    assert_points_equal_alone,
    assert_same_trajectories,
    divergence_messages,
)

N = 40  # above FLEET_MIN_VEHICLES

ROTATING = {"kind": "rotating", "eta0": 0.4, "Omega": 0.02, "xi0": 0.3}
VARYING = {"kind": "time_varying_uniform", "eta0": 0.3, "eta_amp": 0.2, "eta_freq": 0.5,
           "xi_rate": 0.05, "xi_amp": 0.3, "xi_freq": 0.2}
# (scenario, t_final, edits): both laws, the three flows uniform in space, a bounded and
# an unbounded turn rate, steps with and without step doubling
CASES = [
    ("fig3.3", 60.0, {}),
    ("fig3.3", 40.0, {"flow": VARYING}),
    ("fig3.3", 40.0, {"flow": ROTATING, "fleet.u_max": 0.25}),
    ("fig3.4b", 300.0, {}),
    ("fig3.4b", 300.0, {"control.informed": [0, 3, 7], "flow": ROTATING}),
    ("fig3.4a", 200.0, {}),
]


@pytest.fixture
def fleet_calls(monkeypatch):
    """Counts the calls of the one-pass loop (serial and threaded)."""
    calls = []
    for name in ("integrate_fleet", "integrate_fleet_serial"):
        loop = getattr(compiled_fleet, name)

        def spy(*args, _loop=loop, _name=name):
            calls.append(_name)
            return _loop(*args)

        monkeypatch.setattr(compiled_fleet, name, spy)
    return calls


def _models(name, t_final, edits, n=N, runs=2):
    src = _edit(name, t_final, {"fleet.n_vehicles": n, **edits}, runs=runs)
    return build_simulation(parse_scenario(src))


@pytest.mark.parametrize("name,t_final,edits", CASES,
                         ids=[f"{c[0]}-{i}" for i, c in enumerate(CASES)])
def test_one_pass_loop_and_numpy_give_the_same_trajectories(name, t_final, edits,
                                                            fleet_calls):
    model, r0, th0, settings, _ = _models(name, t_final, edits)
    fast = simulate(model, r0, th0, dataclasses.replace(settings, path="compiled"))
    ref = simulate(model, r0, th0, dataclasses.replace(settings, path="numpy"))
    assert fleet_calls
    assert fast.psi is None and ref.psi is None
    assert_same_trajectories(fast, ref)


def test_a_saturated_turn_rate_is_clipped_as_on_the_numpy_path(fleet_calls):
    # u_max = 0.1 with a radius-10 circle in beta = 0.75 (Fig. 3.4(a)): the bound is hit
    model, r0, th0, settings, _ = _models("fig3.4a", 100.0, {})
    fast = simulate(model, r0, th0, dataclasses.replace(settings, path="compiled"))
    ref = simulate(model, r0, th0, dataclasses.replace(settings, path="numpy"))
    assert fleet_calls
    assert np.max(np.abs(ref.u)) > 0.1  # the unsaturated rate exceeds the bound ...
    _close(fast.u, ref.u)
    _close(fast.r, ref.r)  # ... and the clipped one steers both runs alike


def test_the_lyapunov_function_never_increases_and_the_fleet_converges(fleet_calls):
    # (3.4): dS/dt = -K sum <r_dot, P c>^2 <= 0 under (3.6) in a steady uniform flow
    model, r0, th0, settings, _ = _models("fig3.3", 400.0, {"control.gain": 0.1}, runs=1)
    traj = simulate(model, r0, th0, dataclasses.replace(settings, path="compiled"))
    assert fleet_calls
    s = traj.lyapunov["S"][:, 0]
    assert np.all(np.diff(s) <= 1e-9 * s[0])
    assert s[-1] < 1e-6 * s[0]


def test_small_fleets_stay_on_the_general_loop(fleet_calls):
    model, r0, th0, settings, _ = _models("fig3.3", 20.0, {},
                                          n=compiled_fleet.FLEET_MIN_VEHICLES - 1)
    traj = simulate(model, r0, th0, dataclasses.replace(settings, path="compiled"))
    assert traj.path == "compiled" and not fleet_calls
    model, r0, th0, settings, _ = _models("fig3.3", 20.0, {},
                                          n=compiled_fleet.FLEET_MIN_VEHICLES)
    simulate(model, r0, th0, dataclasses.replace(settings, path="compiled"))
    assert fleet_calls


def test_a_diverging_gain_raises_the_same_error_on_both_paths(fleet_calls):
    messages = divergence_messages(_edit("fig3.3", 200.0, {
        "fleet.n_vehicles": N, "control.gain": 40.0, "simulation.dt": 0.5}))
    assert fleet_calls
    assert messages[0] == messages[1]


def test_a_fast_flow_raises_flow_speed_error_on_both_paths(fleet_calls):
    model, r0, th0, settings, _ = _models("fig3.3", 20.0, {"checks.flow_check": True})
    model.flow = RotatingFlow(1.2, 0.01)  # past the build-time check, |f| >= v0
    for path in ("numpy", "compiled"):
        with pytest.raises(FlowSpeedError):
            simulate(model, r0, th0, dataclasses.replace(settings, path=path))
    assert fleet_calls


def test_runs_with_their_own_parameters_on_threads_match_separate_runs(fleet_calls):
    models, r0s, th0s, singles = [], [], [], []
    for gain, omega0 in ((0.05, 0.1), (0.1, 0.1), (0.05, 0.08), (0.02, 0.12)):
        model, r0, th0, settings, _ = _models(
            "fig3.3", 50.0, {"control.gain": gain, "control.omega0": omega0}, runs=1)
        models.append(model)
        r0s.append(r0[0])
        th0s.append(th0[0])
        singles.append(simulate(model, r0, th0, dataclasses.replace(settings, path="numpy")))
    threads = numba.get_num_threads()
    numba.set_num_threads(numba.config.NUMBA_NUM_THREADS)
    try:
        grid = simulate_runs(models, np.array(r0s), np.array(th0s), settings)
    finally:
        numba.set_num_threads(threads)
    if numba.config.NUMBA_NUM_THREADS > 1:
        assert "integrate_fleet" in fleet_calls
    for j, ref in enumerate(singles):
        _close(grid.r[:, j], ref.r[:, 0])
        _close(grid.lyapunov["S"][:, j], ref.lyapunov["S"][:, 0], 1e-9)
        _close(grid.peak_turn_rate[j], ref.peak_turn_rate[0])


def test_a_vehicle_leaving_the_runaway_box_stops_both_paths_alike(fleet_calls):
    # finite all along: only the runaway box (DivergenceGuard) stops this run
    messages = divergence_messages(_edit("fig3.3", 200.0, {
        "fleet.n_vehicles": N, "simulation.runaway_factor": 1.5}))
    assert fleet_calls
    assert messages[0] == messages[1]
    assert "run away" in messages[0] or "runaway" in messages[0]


def test_the_cli_runs_a_large_fleet_on_the_one_pass_loop(tmp_path, fleet_calls):
    import json

    import xarray as xr

    from flowfleet.figures import DPI, scenario_figure_jobs
    from tests.helpers.images import assert_png_drawn, figure_pixels
    from tests.helpers.scenarios import call, toml_text

    scenario = tmp_path / "fleet.toml"
    scenario.write_text(toml_text("fig3.3", n_vehicles="200", t_final="1200.0",
                                  sample_dt="1.0"))
    rc, out, err = call("run", scenario, "--out", tmp_path / "out", "--quiet")
    assert rc == 0, err
    assert fleet_calls
    with xr.open_dataset(tmp_path / "out" / "result.nc") as ds:
        assert ds.attrs["integrator_path"] == "compiled"
        assert ds.sizes["vehicle"] == 200
        s = ds["lyapunov_S"].values[:, 0]
    assert np.all(np.diff(s) <= 1e-9 * s[0])  # (3.4) never increases
    metrics = json.loads((tmp_path / "out" / "metrics.json").read_text())
    assert metrics["converged"] is True  # all 200 on one circle of radius 10 (Theorem 1)
    with xr.open_dataset(tmp_path / "out" / "result.nc") as ds:
        ds.load()
    figures = dict(scenario_figure_jobs(ds))
    assert_png_drawn(tmp_path / "out" / "tracks.png", figure_pixels(figures["tracks.png"](), DPI))


def test_a_batch_grid_of_a_large_fleet_equals_its_points_alone(fleet_calls):
    from flowfleet.runs.batch import run_batch

    cfg = parse_scenario(_edit("fig3.3", 60.0, {"fleet.n_vehicles": N}))
    points = [{"control.gain": 0.05}, {"control.gain": 0.1, "control.omega0": 0.08}]
    res = run_batch(cfg, points, [0, 3], workers=1)
    assert fleet_calls  # the four runs in one call of the one-pass loop
    ds = res.dataset
    assert ds.attrs["integrator_path"] == "compiled"
    assert list(ds["control.gain"].values) == [0.05, 0.05, 0.1, 0.1]
    assert_points_equal_alone(cfg, ds, points, (0, 3),
                              ("x", "y", "nu", "u", "center_x", "center_y", "lyapunov_S"))
