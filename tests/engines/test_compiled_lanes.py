"""The lane loop for batches of small fleets (flowfleet.engines.compiled.lanes): the same
trajectories as the NumPy reference and, run by run, as the general compiled loop; the
same errors; and its branch-free kernels against the kernels they stand for."""

from __future__ import annotations

import dataclasses
import math

import numba
import numpy as np
import pytest

from flowfleet.config import parse_scenario
from flowfleet.config.builders import build_simulation
from flowfleet.core.errors import DivergenceError, FlowSpeedError
from flowfleet.core.trig import (
    atan2_kernel,
    atan2_select_kernel,
    cos_sin_kernel,
    cos_sin_select_kernel,
)
from flowfleet.engines.compiled import lanes as compiled_lanes
from flowfleet.engines.compiled.per_run import simulate_runs
from flowfleet.engines.simulation import simulate
from flowfleet.laws.phase import mod_two_pi_kernel, mod_two_pi_select_kernel
from flowfleet.models.flows import RotatingFlow
from flowfleet.models.flows.uniform import (
    rotating_flow_kernel,
    rotating_flow_values,
    time_varying_flow_kernel,
    time_varying_flow_values,
)
from tests.engines.test_compiled import _close, _edit, assert_same_trajectories, divergence_messages

RUNS = compiled_lanes.LANES + 3  # two groups, the second padded
ROTATING = {"kind": "rotating", "eta0": 0.4, "Omega": 0.02, "xi0": 0.3}
VARYING = {"kind": "time_varying_uniform", "eta0": 0.3, "eta_amp": 0.2, "eta_freq": 0.5,
           "xi_rate": 0.05, "xi_amp": 0.3, "xi_freq": 0.2}
# (scenario, t_final, edits): the four laws, the three flows uniform in space, bounded and
# unbounded turn rates, with step doubling (t_final >= 20 s at dt = 0.5)
CASES = [
    ("fig3.2", 200.0, {}),
    ("fig3.2", 100.0, {"control.law": "prescribed_timesplay", "control.center": [0.0, 0.0],
                       "control.informed": "all"}),
    ("fig3.2", 100.0, {"fleet.u_max": 0.23}),
    ("fig3.4a", 200.0, {}),
    ("fig3.4b", 200.0, {"control.informed": [0, 3], "flow": ROTATING}),
    ("fig3.3", 60.0, {"fleet.n_vehicles": 6, "flow": VARYING}),
    ("fig3.3", 60.0, {"fleet.n_vehicles": 4, "flow": ROTATING, "fleet.u_max": 0.25}),
]


@pytest.fixture
def lane_calls(monkeypatch):
    """Counts the calls of the lane loop (serial and threaded)."""
    calls = []
    for name in ("integrate_lanes", "integrate_lanes_serial"):
        loop = getattr(compiled_lanes, name)

        def spy(*args, _loop=loop, _name=name):
            calls.append(_name)
            return _loop(*args)

        monkeypatch.setattr(compiled_lanes, name, spy)
    return calls


def _models(name, t_final, edits, runs=RUNS):
    return build_simulation(parse_scenario(_edit(name, t_final, edits, runs=runs)))


@pytest.mark.parametrize("name,t_final,edits", CASES,
                         ids=[f"{c[0]}-{i}" for i, c in enumerate(CASES)])
def test_lane_loop_and_numpy_give_the_same_trajectories(name, t_final, edits, lane_calls):
    model, r0, th0, settings, _ = _models(name, t_final, edits)
    fast = simulate(model, r0, th0, dataclasses.replace(settings, path="compiled"))
    assert lane_calls
    ref = simulate(model, r0, th0, dataclasses.replace(settings, path="numpy"))
    assert_same_trajectories(fast, ref)


@pytest.mark.parametrize("case", [0, 1, 4, 5, 6])
def test_each_run_of_the_lanes_equals_the_general_loop_alone_bit_for_bit(case, lane_calls):
    name, t_final, edits = CASES[case]
    model, r0, th0, settings, _ = _models(name, t_final, edits)
    fast = dataclasses.replace(settings, path="compiled")
    batch = simulate(model, r0, th0, fast)
    assert lane_calls == [lane_calls[0]]
    for j in (0, RUNS - 1):  # a run of the full group, a run of the padded one
        alone = simulate(model, r0[j:j + 1], th0[j:j + 1], fast)
        assert len(lane_calls) == 1  # one run alone is the general loop's
        for key in ("r", "theta", "nu", "u", "flow", "psi"):
            if getattr(alone, key) is not None:
                np.testing.assert_array_equal(getattr(batch, key)[:, j],
                                              getattr(alone, key)[:, 0], err_msg=key)
        for key in alone.lyapunov:
            np.testing.assert_array_equal(batch.lyapunov[key][:, j],
                                          alone.lyapunov[key][:, 0], err_msg=key)
        assert batch.peak_turn_rate[j] == alone.peak_turn_rate[0]
        assert batch.integration_error["per_run"][j] == alone.integration_error["estimate"]


def test_the_lyapunov_function_never_increases_and_the_fleet_converges(lane_calls):
    model, r0, th0, settings, _ = _models("fig3.3", 400.0, {"fleet.n_vehicles": 6})
    traj = simulate(model, r0, th0, dataclasses.replace(settings, path="compiled"))
    assert lane_calls
    s = traj.lyapunov["S"]  # (3.4) of Theorem 1, per run
    assert np.all(np.diff(s, axis=0) <= 1e-9 * s[0])
    assert np.all(s[-1] < 1e-3 * s[0])


def test_small_batches_observers_and_large_fleets_use_the_other_loops(lane_calls):
    for name, edits, runs in (("fig3.2", {}, compiled_lanes.LANES - 1),
                              ("fig4.1", {}, RUNS),
                              ("fig3.4a", {"fleet.n_vehicles": 16}, RUNS)):
        model, r0, th0, settings, _ = _models(name, 20.0, edits, runs=runs)
        traj = simulate(model, r0, th0, dataclasses.replace(settings, path="compiled"))
        assert traj.path == "compiled"
    assert not lane_calls
    assert not compiled_lanes.lanes_loop_applies(2, 0, False, 5, 20,
                                                 compiled_lanes.MAX_HARMONICS + 1)
    assert not compiled_lanes.lanes_loop_applies(0, 3, False, 5, 20, 0)  # periodic flow
    assert compiled_lanes.lanes_loop_applies(3, 2, False, 15, 8, 15)


def test_a_diverging_gain_raises_the_same_error_on_both_paths(lane_calls):
    src = _edit("fig3.2", 200.0, {"control.gain": 5.0}, runs=RUNS)
    messages = divergence_messages(src)
    assert lane_calls
    assert messages[0] == messages[1]


def test_a_vehicle_leaving_the_runaway_box_stops_both_paths_alike(lane_calls):
    src = _edit("fig3.4a", 200.0, {"simulation.runaway_factor": 1.2}, runs=RUNS)
    messages = divergence_messages(src)
    assert lane_calls
    assert messages[0] == messages[1]


def test_a_fast_flow_raises_flow_speed_error_on_both_paths(lane_calls):
    model, r0, th0, settings, _ = _models("fig3.2", 20.0, {"checks.flow_check": True})
    model.flow = RotatingFlow(1.2, 0.01)  # past the build-time check, |f| >= v0
    for path in ("numpy", "compiled"):
        with pytest.raises(FlowSpeedError):
            simulate(model, r0, th0, dataclasses.replace(settings, path=path))
    assert lane_calls


def test_runs_with_their_own_parameters_on_threads_match_separate_runs(lane_calls):
    models, r0s, th0s, singles = [], [], [], []
    points = [(gain, omega0) for gain in (0.02, 0.05, 0.1) for omega0 in (0.08, 0.1, 0.12)]
    for gain, omega0 in points:
        model, r0, th0, settings, _ = _models(
            "fig3.2", 100.0, {"control.gain": gain, "control.omega0": omega0}, runs=1)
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
    assert lane_calls
    for j, ref in enumerate(singles):
        _close(grid.r[:, j], ref.r[:, 0])
        _close(grid.lyapunov["V"][:, j], ref.lyapunov["V"][:, 0], 1e-9)
        _close(grid.peak_turn_rate[j], ref.peak_turn_rate[0])


def test_a_failing_run_of_a_lane_group_names_itself(lane_calls):
    models, r0s, th0s = [], [], []
    for j in range(RUNS):
        model, r0, th0, settings, _ = _models(
            "fig3.2", 200.0, {"control.gain": 5.0 if j == 9 else 0.05}, runs=1)
        models.append(model)
        r0s.append(r0[0])
        th0s.append(th0[0])
    with pytest.raises(DivergenceError, match="run 9 of the batch"):
        simulate_runs(models, np.array(r0s), np.array(th0s), settings)
    assert lane_calls


# ----------------------------------------------------------------- branch-free kernels

# compiled as the loops that call them (NumPy's error model, no fast-math flags)
@numba.njit(error_model="numpy")
def _select_angles(x, y, a):
    out = np.empty((6, x.size))
    for i in range(x.size):
        out[0, i] = atan2_kernel(y[i], x[i])
        out[1, i] = atan2_select_kernel(y[i], x[i])
        out[2, i], out[3, i] = cos_sin_kernel(a[i])
        out[4, i], out[5, i] = cos_sin_select_kernel(a[i])
    return out


@numba.njit(error_model="numpy")
def _select_mods(x):
    out = np.empty((2, x.size))
    for i in range(x.size):
        out[0, i] = mod_two_pi_kernel(x[i])
        out[1, i] = mod_two_pi_select_kernel(x[i])
    return out


def test_the_select_kernels_return_the_kernels_values_bit_for_bit():
    rng = np.random.default_rng(3)
    x = np.concatenate([rng.normal(size=4000), rng.uniform(-1e3, 1e3, 2000),
                        [1.0, -1.0, 1e-300, -1e-300, 2.0, 3.0]])
    y = np.concatenate([rng.normal(size=4000), rng.uniform(-1e3, 1e3, 2000),
                        [0.0, -0.0, 1.0, -1.0, 2.0, -3.0]])
    a = np.concatenate([rng.uniform(-50, 50, 5000), rng.uniform(-1e6, 1e6, 1000),
                        [0.0, -0.0, math.pi / 4, -math.pi / 2, 1e-320, 3 * math.pi / 4]])
    out = _select_angles(x, y, a)
    np.testing.assert_array_equal(out[1], out[0])
    np.testing.assert_array_equal(out[4:], out[2:4])
    np.testing.assert_array_equal(np.signbit(out[4:]), np.signbit(out[2:4]))
    assert np.all(np.isnan(_select_angles(np.array([np.nan]), np.array([1.0]),
                                          np.array([np.nan]))[[1, 4, 5]]))


def test_the_select_reduction_mod_two_pi_is_the_kernels_inside_four_pi():
    two_pi = 2 * math.pi
    rng = np.random.default_rng(5)
    inside = np.concatenate([rng.uniform(-2 * two_pi, 2 * two_pi, 20000),
                             [0.0, -0.0, two_pi, -two_pi, np.nextafter(two_pi, 0),
                              -np.nextafter(0, 1), np.nextafter(-2 * two_pi, 0),
                              np.nextafter(2 * two_pi, 0)]])
    out = _select_mods(inside)
    np.testing.assert_array_equal(out[1], out[0])
    np.testing.assert_array_equal(np.signbit(out[1]), np.signbit(out[0]))
    far = np.concatenate([rng.uniform(-1e4, -2 * two_pi, 500), rng.uniform(2 * two_pi, 1e4, 500)])
    out = _select_mods(far)
    np.testing.assert_allclose(out[1], np.mod(far, two_pi), rtol=0, atol=1e-11)
    assert np.isnan(_select_mods(np.array([np.nan]))[1, 0])


@numba.njit(error_model="numpy")
def _flow_pairs(t, pv, pr):
    a, _, _, at = time_varying_flow_kernel(0.0, 0.0, t, pv)
    b, bt = time_varying_flow_values(t, pv[0], pv[1], pv[2], pv[3], pv[4], pv[5], pv[6],
                                     pv[7], pv[8])
    c, _, _, ct = rotating_flow_kernel(0.0, 0.0, t, pr)
    d, dt = rotating_flow_values(t, pr[0], pr[1], pr[2])
    return a, at, b, bt, c, ct, d, dt


def test_the_scalar_flow_values_are_the_flow_kernels():
    """The per-run flows of the lane loop are the flow kernels' equations."""
    pv = np.array([0.3, 0.2, 0.5, 0.1, 0.4, 0.05, 0.3, 0.2, 0.7])
    pr = np.array([0.4, 0.02, 0.3])
    for t in (0.0, 1.3, 250.0):
        a, at, b, bt, c, ct, d, dt = _flow_pairs(t, pv, pr)
        # the same operations; compiled in another function they may round apart by an ulp
        np.testing.assert_allclose([b, bt, d, dt], [a, at, c, ct], rtol=4e-16, atol=1e-300)
