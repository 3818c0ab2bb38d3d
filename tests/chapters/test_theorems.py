"""Short small-N runs illustrating the convergence results of dissertation ch. 3.

Theorem 1 (3.6), Theorem 2 (3.10), Theorem 3 (3.25), Corollary 1 (3.31), Theorem 4 /
Corollary 2 (saturated turn rate, (3.40)/(3.46)), plus reproducibility, the run-batch
vectorization contract, the adaptive integrator, the zero-order hold and the printed
value 0.30625 of Lemma 2 (Fig. 3.3).
"""

from __future__ import annotations

import copy
import math

import numpy as np
import pytest

from flowfleet.config import parse_scenario
from flowfleet.config.builders import build_simulation, initial_conditions
from flowfleet.config.scenarios import load_scenario
from flowfleet.core.errors import ConfigError, FeasibilityError
from flowfleet.engines.simulation import simulate
from flowfleet.laws import TimePhase
from flowfleet.results.formation import center_offset, center_spread, radius_error, splay_error
from flowfleet.runs.scenario import run

PERIODIC = {
    "kind": "periodic",
    "amplitude": 0.7,
    "time_freq": 10.0,
    "space_freq": 1.0,
    "phase": 10.0,
}  # Fig. 3.1 flow with A = 0.7 (sup |f| = 0.99 < 1)
STEADY = {"kind": "uniform", "value": 0.5}
BETA = {"kind": "uniform", "value": 0.75}  # Figs. 3.3-3.4
ROTATING = {"kind": "rotating", "eta0": 0.5, "Omega": 0.05}


def scenario(
    *,
    n=4,
    law="circular",
    flow=STEADY,
    omega0=0.5,
    gain=0.5,
    t_final=20.0,
    dt=0.05,
    sample_dt=0.5,
    seed=3,
    spread=5.0,
    runs=1,
    u_max=None,
    simulation=None,
    checks=None,
    **control,
):
    d = {
        "scenario": {"name": "test"},
        "fleet": {"n_vehicles": n, "seed": seed, "runs": runs, "initial": {"spread": spread}},
        "flow": dict(flow),
        "control": {"law": law, "omega0": omega0, "gain": gain, **control},
        "simulation": {"t_final": t_final, "dt": dt, "sample_dt": sample_dt, **(simulation or {})},
    }
    if u_max is not None:
        d["fleet"]["u_max"] = u_max
    if checks:
        d["checks"] = checks
    return d


def run_dict(d):
    return run(parse_scenario(d))


def timesplay(**kw):
    params = dict(
        n=4,
        law="timesplay",
        flow=ROTATING,
        omega0=0.5,
        gain=0.5,
        phase_gain=1.0,
        t_final=100.0,
        dt=0.1,
        sample_dt=0.5,
        spread=4.0,
        seed=1,
    )
    params.update(kw)
    return scenario(**params)


def assert_nonincreasing(values, rtol=1e-9):
    v = np.asarray(values)
    assert np.max(np.diff(v, axis=0)) <= rtol * np.max(np.abs(v[0])) + 1e-12


# --------------------------------------------------------------------------- Theorem 1


def test_theorem1_periodic_flow():
    """N = 4 in the time-varying nonuniform Fig. 3.1 flow: S (3.4) never increases and
    the centers (3.1) merge; the vehicles end on the circle of radius 1/omega0 = 2."""
    # 32 s: the centers merge by t = 17 and must then hold for an orbit (12.6 s) to count
    res = run_dict(scenario(flow=PERIODIC, dt=0.005, sample_dt=0.1, t_final=32.0))
    ds, m = res.dataset, res.metrics
    assert m["lyapunov_function"] == "S"
    assert m["lyapunov_nonincreasing"]
    assert_nonincreasing(ds["lyapunov_S"].values)
    spread = center_spread(ds)[:, 0]
    assert spread[0] > 4.0
    assert spread[-1] < spread[0] / 100
    assert m["converged"]
    assert m["final_radius_error"] < 0.05 * 2.0
    assert ds["lyapunov_S"].values[-1, 0] < 1e-3 * ds["lyapunov_S"].values[0, 0]
    # the flow really is fast and nonuniform: turn rates far above omega0 s
    assert m["max_turn_rate"] > 5.0


def test_theorem1_steady_flow_direction_from_sign_of_omega0():
    for omega0 in (0.5, -0.5):
        res = run_dict(scenario(omega0=omega0, gain=1.0, t_final=40.0))
        ds, m = res.dataset, res.metrics
        assert m["lyapunov_nonincreasing"] and m["converged"]
        assert center_spread(ds)[-1, 0] < center_spread(ds)[0, 0] / 100
        # direction of rotation about the common center is the sign of omega0
        r = ds["x"].values[-20:, 0] + 1j * ds["y"].values[-20:, 0]
        c = (ds["center_x"].values[-1, 0] + 1j * ds["center_y"].values[-1, 0]).mean()
        turning = np.diff(np.unwrap(np.angle(r - c), axis=0), axis=0)
        assert np.all(np.sign(turning) == np.sign(omega0))


def test_theorem1_ring_graph():
    """Limited communication (ring, P = L/N): same result, S still non-increasing."""
    res = run_dict(scenario(n=6, gain=2.0, t_final=55.0, graph={"kind": "ring"}))
    ds, m = res.dataset, res.metrics
    assert m["lyapunov_nonincreasing"]
    assert_nonincreasing(ds["lyapunov_S"].values)
    assert center_spread(ds)[-1, 0] < center_spread(ds)[0, 0] / 100
    assert m["converged"]


# --------------------------------------------------------------------------- Theorem 2


def test_theorem2_prescribed_center_one_informed_vehicle():
    c0 = 1.0 - 2.0j
    res = run_dict(
        scenario(law="prescribed_center", center=[1.0, -2.0], informed=[2], gain=1.0, t_final=150.0)
    )
    ds, m = res.dataset, res.metrics
    assert m["lyapunov_function"] == "S_tilde"
    assert m["lyapunov_nonincreasing"]
    assert_nonincreasing(ds["lyapunov_S_tilde"].values)
    offset = center_offset(ds)[:, 0]
    assert offset[0] > 3.0
    assert offset[-1] < 0.02 * 2.0
    c_final = ds["center_x"].values[-1, 0] + 1j * ds["center_y"].values[-1, 0]
    np.testing.assert_allclose(c_final, c0, atol=0.04)
    assert m["converged"]


# --------------------------------------------------------------------------- Theorem 3, Cor. 1


@pytest.mark.parametrize("n", [3, 4, 5])
def test_theorem3_time_splay_rotating_flow(n):
    res = run_dict(timesplay(n=n))
    ds, m = res.dataset, res.metrics
    assert m["lyapunov_function"] == "V"
    assert m["lyapunov_nonincreasing"]
    assert_nonincreasing(ds["lyapunov_V"].values)
    err = splay_error(ds)[:, 0]
    assert err[-1] < 0.05 * 2 * np.pi / n
    assert err[-1] < err[0] / 100
    assert center_spread(ds)[-1, 0] < 0.02 * 2.0
    assert m["converged"]
    # the splay state is the minimum of U^(N,N) = -K/(2N) (phase_gain K = 1)
    assert ds["lyapunov_U"].values[-1, 0] == pytest.approx(-1.0 / (2 * n), abs=1e-4)


@pytest.mark.parametrize(
    "variant", ["steady_complex_flow", "speed_1.5", "negative_eta0", "xi0", "two_harmonics"]
)
def test_theorem3_variants(variant):
    """Omega = 0 (steady flow of any direction), v0 != 1, eta0 < 0, xi0 != 0 and M < N."""
    kw = {}
    if variant == "steady_complex_flow":
        kw["flow"] = {"kind": "uniform", "value": [0.3, 0.4]}
    elif variant == "negative_eta0":
        kw["flow"] = {"kind": "rotating", "eta0": -0.5, "Omega": 0.05}
    elif variant == "xi0":
        kw["flow"] = {"kind": "rotating", "eta0": 0.5, "Omega": 0.05, "xi0": 1.0}
    elif variant == "two_harmonics":
        kw["harmonics"] = 2  # M = floor(N/2), all K_m > 0: splay is still the minimum
    d = timesplay(**kw)
    if variant == "speed_1.5":
        d["fleet"]["speed"] = 1.5
    res = run_dict(d)
    assert res.metrics["lyapunov_nonincreasing"]
    assert res.metrics["converged"]
    assert res.metrics["final_splay_error"] < 0.01 * 2 * np.pi / 4


def test_corollary1_prescribed_time_splay():
    res = run_dict(timesplay(law="prescribed_timesplay", center=[2.0, 1.0], informed="all"))
    ds, m = res.dataset, res.metrics
    assert m["lyapunov_function"] == "V"
    assert m["lyapunov_nonincreasing"]
    assert_nonincreasing(ds["lyapunov_V"].values)
    # V of the prescribed law is built on S~ (3.8): V = S~ + T U / (2 pi)
    period = TimePhase(0.5, 0.5, 0.05).period
    np.testing.assert_allclose(
        ds["lyapunov_V"].values,
        ds["lyapunov_S_tilde"].values + period / (2 * np.pi) * ds["lyapunov_U"].values,
        rtol=1e-12,
        atol=1e-12,
    )
    assert m["converged"]
    assert m["final_center_offset"] < 0.05 * 2.0
    assert m["final_splay_error"] < 0.05 * 2 * np.pi / 4


def _mirrored(d):
    """The mirror image (y -> -y) of a time-splay scenario with the mirrored start."""
    cfg = parse_scenario(d)
    r0, th0 = initial_conditions(cfg)
    m = copy.deepcopy(d)
    m["control"]["omega0"] = -d["control"]["omega0"]
    m["flow"]["Omega"] = -d["flow"]["Omega"]
    m["fleet"]["initial"] = {
        "kind": "given",
        "positions": [[float(z.real), -float(z.imag)] for z in r0[0]],
        "headings": [float(-t) for t in th0[0]],
    }
    return m


@pytest.mark.parametrize("case", ["clockwise_mirror", "flow_rotating_faster"])
def test_theorem3_negative_period(case):
    if case == "clockwise_mirror":
        ccw = timesplay()
        assert run_dict(ccw).metrics["converged"]  # the counterclockwise original converges
        d = _mirrored(ccw)
    else:  # omega0 s - Omega < 0 for every gamma': Lemma 1 holds with T < 0
        d = timesplay(
            omega0=0.2,
            flow={"kind": "rotating", "eta0": 0.5, "Omega": 0.5},
            t_final=200.0,
            spread=10.0,
        )
    res = run_dict(d)
    assert res.metrics["final_splay_error"] < 0.05 * 2 * np.pi / 4


def test_mirror_image_of_theorem3_keeps_formation_radius():
    """The clockwise mirror still reaches a circular formation (only the phases go wrong)."""
    res = run_dict(_mirrored(timesplay()))
    assert res.metrics["lyapunov_nonincreasing"]
    assert res.metrics["final_center_spread"] < 0.05 * 2.0
    assert res.metrics["final_radius_error"] < 0.05 * 2.0


# --------------------------------------------------------------------------- Theorem 4, Cor. 2


def test_theorem4_saturated_feasible_radius():
    """u_max = 1, beta = 0.75: radius 4 satisfies (3.40) (|omega0| = 0.25 < 1/1.75^2 = 0.327);
    control (3.6) with sat(u) still converges and S never increases."""
    res = run_dict(
        scenario(flow=BETA, omega0=0.25, gain=0.5, u_max=1.0, t_final=130.0, dt=0.1, spread=10.0)
    )
    ds, m = res.dataset, res.metrics
    assert "Theorem 4" in ds.attrs["feasibility"]
    assert m["max_turn_rate"] > 1.5  # the commanded u is saturated at times
    # the heading never turns faster than u_max
    dtheta = np.diff(np.unwrap(ds["theta"].values, axis=0), axis=0) / 0.5
    assert np.max(np.abs(dtheta)) <= 1.0 + 1e-9
    assert m["lyapunov_nonincreasing"]
    assert_nonincreasing(ds["lyapunov_S"].values)
    assert center_spread(ds)[-1, 0] < center_spread(ds)[0, 0] / 100
    assert m["converged"]


def test_corollary2_saturated_prescribed_center():
    res = run_dict(
        scenario(
            law="prescribed_center",
            center=[0.0, 0.0],
            informed="all",
            flow=BETA,
            omega0=0.25,
            gain=0.5,
            u_max=1.0,
            t_final=200.0,
            dt=0.1,
            spread=10.0,
        )
    )
    ds, m = res.dataset, res.metrics
    assert "Corollary 2" in ds.attrs["feasibility"]
    assert m["lyapunov_nonincreasing"]
    assert_nonincreasing(ds["lyapunov_S_tilde"].values)
    assert m["converged"]
    assert m["final_center_offset"] < 0.05 * 4.0


def test_theorem6_saturated_time_splay():
    """Rotating flow, u_max = 1.2 > max|u| = omega0 (1 + eta0)^2 - eta0 Omega = 1.1 (3.47):
    the saturated time-splay control still decreases V and reaches the splay state."""
    d = timesplay()
    d["fleet"]["u_max"] = 1.2
    res = run_dict(d)
    ds, m = res.dataset, res.metrics
    assert "Theorem 6" in ds.attrs["feasibility"]
    assert m["max_turn_rate"] > 1.2  # saturation is active
    assert m["lyapunov_nonincreasing"]
    assert m["converged"]
    d["fleet"]["u_max"] = 1.0  # below 1.1: refused
    with pytest.raises(FeasibilityError, match=r"Theorem 6"):
        run_dict(d)


def test_infeasible_radius_fig34a_does_not_converge():
    """Fig. 3.4(a): u_max = 0.1 cannot hold radius 10 in beta = 0.75 (needs 0.30625)."""
    cfg = load_scenario("fig3.4a")
    src = copy.deepcopy(cfg.to_document())
    src["simulation"].update({"t_final": 600.0, "dt": 0.5, "sample_dt": 1.0})
    res = run_dict(src)
    ds, m = res.dataset, res.metrics
    assert "violated" in ds.attrs["feasibility"]
    assert not m["converged"]
    assert m["final_radius_error"] > 10.0
    assert radius_error(ds)[-100:, 0].min() > 5.0  # not approaching the circle either
    # without the explicit permission the run is refused before it starts
    src["checks"]["allow_infeasible"] = False
    with pytest.raises(FeasibilityError, match=r"3\.40"):
        run_dict(src)


# --------------------------------------------------------------------------- reproducibility


def test_same_seed_same_dataset():
    d = scenario(n=3, t_final=5.0, runs=2)
    a, b = run_dict(d).dataset, run_dict(d).dataset
    for name in a.data_vars:
        np.testing.assert_array_equal(a[name].values, b[name].values, err_msg=name)
    c = run_dict(scenario(n=3, t_final=5.0, runs=2, seed=4)).dataset
    assert not np.array_equal(a["x"].values, c["x"].values)


def test_initial_conditions_spawn_semantics():
    """Run j draws from SeedSequence(seed).spawn(runs)[j]: it does not depend on the batch."""
    small = parse_scenario(scenario(runs=1, seed=7))
    big = small.with_overrides(runs=5)
    r1, t1 = initial_conditions(small)
    r5, t5 = initial_conditions(big)
    assert r5.shape == t5.shape == (5, 4)
    np.testing.assert_array_equal(r5[:1], r1)
    np.testing.assert_array_equal(t5[:1], t1)
    np.testing.assert_array_equal(initial_conditions(small.with_overrides(runs=3))[0], r5[:3])
    # the runs differ from each other, and stay within the initial spread
    assert len({complex(z) for z in r5[:, 0]}) == 5
    assert np.all(np.abs(r5) <= 5.0)
    assert np.all((t5 >= 0) & (t5 < 2 * np.pi))


@pytest.mark.parametrize("kind", ["circular_periodic", "timesplay"])
def test_batch_equals_individual_runs(kind):
    """The vectorization contract over runs: simulating R runs at once gives, for each run,
    what simulating that run alone gives; run 0 equals the single run with the same seed."""
    if kind == "circular_periodic":
        d = scenario(flow=PERIODIC, dt=0.005, sample_dt=0.05, t_final=1.0, runs=3)
    else:
        d = timesplay(t_final=10.0, runs=3)
    cfg = parse_scenario(d)
    model, r0, th0, settings, _ = build_simulation(cfg)
    batch = simulate(model, r0, th0, settings)
    for j in range(3):
        one = simulate(model, r0[j : j + 1], th0[j : j + 1], settings)
        for name in ("r", "theta", "nu", "u", "flow"):
            np.testing.assert_allclose(
                getattr(batch, name)[:, j],
                getattr(one, name)[:, 0],
                rtol=1e-12,
                atol=1e-12,
                err_msg=name,
            )
        for key, value in batch.lyapunov.items():
            np.testing.assert_allclose(
                value[:, j], one.lyapunov[key][:, 0], rtol=1e-11, atol=1e-12, err_msg=key
            )
        assert batch.peak_turn_rate[j] == pytest.approx(one.peak_turn_rate[0], rel=1e-12)
    single = run(cfg.with_overrides(runs=1)).dataset
    full = run(cfg).dataset
    for name in ("x", "y", "theta", "u"):
        np.testing.assert_allclose(
            full[name].values[:, :1], single[name].values, rtol=1e-12, atol=1e-12, err_msg=name
        )


# --------------------------------------------------------------------------- integrators


@pytest.mark.parametrize("kind", ["circular_periodic", "timesplay"])
def test_adaptive_and_rk4_agree(kind):
    if kind == "circular_periodic":
        d = scenario(n=3, flow=PERIODIC, dt=0.001, sample_dt=0.1, t_final=1.0)
    else:
        d = timesplay(n=3, dt=0.01, sample_dt=1.0, t_final=10.0)
    rk4 = run_dict(d).dataset
    d["simulation"].update({"method": "adaptive", "rtol": 1e-10, "atol": 1e-10})
    ada = run_dict(d).dataset
    assert ada.attrs["method"] == "adaptive"
    np.testing.assert_array_equal(ada["time"].values, rk4["time"].values)
    for name in ("x", "y"):
        np.testing.assert_allclose(ada[name].values[-1], rk4[name].values[-1], atol=1e-6)
    np.testing.assert_allclose(
        np.exp(1j * ada["theta"].values[-1]), np.exp(1j * rk4["theta"].values[-1]), atol=1e-6
    )


def test_zero_order_hold_control():
    """A held command (control_dt = 2 steps) still converges, to within the hold-induced
    residual, which shrinks with the hold."""
    residual = {}
    for hold in (0.1, 0.25):
        d = scenario(
            gain=1.0, t_final=40.0, dt=0.05, sample_dt=0.05, simulation={"control_dt": hold}
        )
        res = run_dict(d)
        ds, m = res.dataset, res.metrics
        k = round(hold / 0.05)
        u = ds["u"].values[:-1, 0]  # the last sample is after the final step
        # the command changes only every control_dt = k steps
        blocks = u.reshape(-1, k, u.shape[-1])
        np.testing.assert_array_equal(blocks, np.repeat(blocks[:, :1], k, axis=1))
        assert np.any(blocks[1:, 0] != blocks[:-1, 0])
        assert m["converged"]
        residual[hold] = center_spread(ds)[-1, 0]
        assert residual[hold] < center_spread(ds)[0, 0] / 50
    assert residual[0.1] < residual[0.25] / 2


def test_zero_order_hold_refused_with_adaptive_and_off_grid():
    d = scenario(t_final=1.0, simulation={"control_dt": 0.25, "method": "adaptive"})
    with pytest.raises(ConfigError, match="control_dt"):
        run_dict(d)
    d = scenario(t_final=1.0, simulation={"control_dt": 0.12})
    with pytest.raises(ConfigError, match="control_dt"):
        run_dict(d)


# --------------------------------------------------------------------------- printed values


def test_fig33_peak_turn_rate_is_lemma2_value():
    """Fig. 3.3: one vehicle on nu = omega0 s in beta = 0.75 needs at most
    |omega0| (1 + |beta|)^2 = 0.1 * 1.75^2 = 0.30625 (Lemma 2, (3.33)), reached flying with the
    flow, gamma = 0 (the text after (3.38) says pi: docs/errata.md item 4)."""
    cfg = load_scenario("fig3.3")
    src = copy.deepcopy(cfg.to_document())
    src["simulation"]["t_final"] = 100.0
    res = run_dict(src)
    ds, m = res.dataset, res.metrics
    bound = 0.1 * 1.75**2
    assert bound == pytest.approx(0.30625)
    assert m["max_turn_rate"] == pytest.approx(bound, rel=1e-4)
    assert m["max_turn_rate"] <= bound * (1 + 1e-9)
    assert np.max(np.abs(ds["u"].values)) <= bound * (1 + 1e-9)
    # the maximum is where the vehicle flies with the flow (gamma = 0), the minimum
    # omega0 (1 - beta)^2 against it; the speed is 1 +- beta there (3.36)
    i = np.argmax(ds["u"].values[:, 0, 0])
    assert math.cos(ds["gamma"].values[i, 0, 0]) > 0.99
    j = np.argmin(ds["u"].values[:, 0, 0])
    assert math.cos(ds["gamma"].values[j, 0, 0]) < -0.99
    assert ds["u"].values[:, 0, 0].min() == pytest.approx(0.1 * 0.25**2, rel=1e-2)
    np.testing.assert_allclose(ds["speed"].values.max(), 1.75, rtol=1e-3)
    np.testing.assert_allclose(ds["speed"].values.min(), 0.25, rtol=1e-2)
