"""A diverged run is never a result: RK4 stability limits, the divergence guard, exit 4."""

from __future__ import annotations

import math
import re

import numpy as np
import pytest

from flowfleet.config import parse_scenario
from flowfleet.config.builders import build_simulation
from flowfleet.config.scenarios import load_scenario
from flowfleet.core.errors import EXIT_CODES, DivergenceError
from flowfleet.engines.simulation import SimulationSettings, simulate
from flowfleet.engines.stability import (
    RK4_REAL_AXIS_LIMIT,
    formation_heading_rate,
    observer_step_limit,
    rk4_stability_function,
    rk4_stable_step,
    stability_limits,
)
from flowfleet.estimation.observers import error_eigenvalues
from flowfleet.laws import TimePhase
from flowfleet.runs.scenario import run
from tests.helpers.scenarios import call, short, toml_text

# --------------------------------------------------------------------------- RK4 limits


def test_rk4_stability_function_is_the_taylor_polynomial_of_exp():
    z = np.array([0.01, -0.03 + 0.02j, 1e-3j])
    np.testing.assert_allclose(rk4_stability_function(z), np.exp(z), rtol=1e-8)  # z^5/120
    assert abs(rk4_stability_function(-RK4_REAL_AXIS_LIMIT)) == pytest.approx(1.0, abs=1e-12)


@pytest.mark.parametrize(("lam", "limit"), [(-1.0, RK4_REAL_AXIS_LIMIT),
                                            (-4.0, RK4_REAL_AXIS_LIMIT / 4),
                                            (2j, math.sqrt(2.0)), (-2j, math.sqrt(2.0))])
def test_rk4_stable_step_on_the_axes(lam, limit):
    assert rk4_stable_step(lam) == pytest.approx(limit, rel=1e-9)


@pytest.mark.parametrize("lam", [-1 + 1j, -0.3 + 2j, -5 - 0.5j])
def test_rk4_stable_step_is_the_boundary_of_the_region(lam):
    h = rk4_stable_step(lam)
    assert abs(rk4_stability_function(h * lam)) == pytest.approx(1.0, abs=1e-9)
    inside = np.linspace(0.01, 0.999, 50) * h * lam
    assert np.all(np.abs(rk4_stability_function(inside)) <= 1.0 + 1e-12)
    assert abs(rk4_stability_function(1.01 * h * lam)) > 1.0


def test_rk4_stable_step_special_cases():
    assert rk4_stable_step(0.0) == math.inf
    assert math.isnan(rk4_stable_step(0.1))


def test_observer_limit_from_the_eigenvalues_of_A():
    # Lemma 4 gains: double eigenvalue -sqrt(K2) of (4.3)
    dt, eig = observer_step_limit(2 * math.sqrt(1000.0), 1000.0)
    np.testing.assert_allclose(eig, -math.sqrt(1000.0), rtol=1e-6)
    assert dt == pytest.approx(RK4_REAL_AXIS_LIMIT / math.sqrt(1000.0), rel=1e-6)
    # the rotating observer (4.17) of Fig. 4.2: complex eigenvalues
    dt, eig = observer_step_limit(0.1, (0.1**2 - 0.01**2) / 4, -0.01)
    np.testing.assert_allclose(eig, error_eigenvalues(0.1, (0.1**2 - 0.01**2) / 4, -0.01))
    assert dt == pytest.approx(min(rk4_stable_step(e) for e in eig))


@pytest.mark.filterwarnings("ignore::flowfleet.core.errors.IntegrationErrorWarning")
def test_observer_limit_is_where_the_run_diverges():
    """fig4.1 with K2 = 1000: limit 0.0881 s. 0.95 x the limit runs, 1.05 x diverges."""
    src = short("fig4.1", **{"estimation.K2": 1000.0})
    limit = stability_limits(build_simulation(parse_scenario(src))[0])[0]
    assert limit.exact and limit.dt_max == pytest.approx(0.08808, rel=1e-3)
    ok = short("fig4.1", dt=0.95 * 0.08808, t_final=0.95 * 0.08808 * 400,
               **{"estimation.K2": 1000.0})
    assert math.isfinite(run(parse_scenario(ok)).metrics["final_radius_error"])
    bad = short("fig4.1", dt=1.05 * 0.08808, t_final=1.05 * 0.08808 * 400,
                **{"estimation.K2": 1000.0})
    with pytest.raises(DivergenceError, match=r"observer error dynamics \(4.3\)"):
        run(parse_scenario(bad))


@pytest.mark.filterwarnings("ignore::flowfleet.core.errors.IntegrationErrorWarning")
def test_formation_heading_rate_is_a_conservative_estimate():
    """fig3.2 with K = 100: the estimate (3.25) says dt <= 0.0083 s; 0.01 s still runs
    (estimate within a factor 2) and 0.04 s diverges."""
    cfg = parse_scenario(short("fig3.2", **{"control.gain": 100.0}))
    model = build_simulation(cfg)[0]
    rate, formula = formation_heading_rate(model.controller, 1.0, 0.5)
    assert "omega0 s - Omega" in formula
    (limit,) = stability_limits(model)
    assert not limit.exact and limit.dt_max == pytest.approx(RK4_REAL_AXIS_LIMIT / rate)
    assert 0.004 < limit.dt_max < 0.01
    run(parse_scenario(short("fig3.2", dt=0.01, t_final=5.0, **{"control.gain": 100.0})))
    with pytest.raises(DivergenceError, match="heading response of the timesplay law"):
        run(parse_scenario(short("fig3.2", dt=0.04, t_final=20.0, **{"control.gain": 100.0})))


# --------------------------------------------------------------------------- the guard


def test_k2_1000_in_fig41_exits_4_names_the_observer_and_publishes_nothing(tmp_path):
    scenario = tmp_path / "k2.toml"
    scenario.write_text(toml_text("fig4.1", K2="1000.0", t_final="20.0"))
    out = tmp_path / "out"
    rc, stdout, stderr = call("run", scenario, "--out", out, "--quiet")
    assert rc == EXIT_CODES["diverged"] == 4
    assert stderr.startswith("flowfleet: run stopped: the run diverged at t = ")
    assert re.search(r"run 0, vehicle \d", stderr)
    assert "f_hat" in stderr  # the blow-up started in the flow estimate
    assert "observer error dynamics (4.3)" in stderr and "passes the limit" in stderr
    assert "dt <= 0.08808" in stderr and "simulation.dt <= 0.079" in stderr
    assert "Traceback" not in stderr and "wrote" not in stdout
    assert not out.exists() or not any(out.iterdir())


def test_huge_gain_in_fig32_exits_4_instead_of_a_traceback(tmp_path):
    scenario = tmp_path / "g.toml"
    scenario.write_text(toml_text("fig3.2", gain="1e12", t_final="20.0"))
    rc, _, stderr = call("run", scenario, "--out", tmp_path / "out", "--quiet")
    assert rc == 4
    assert "IndexError" not in stderr and "Traceback" not in stderr
    assert "heading response of the timesplay law" in stderr and "passes the limit" in stderr
    assert "turn-rate command" in stderr


def test_fast_gain_in_fig31_is_a_divergence_not_a_flow_speed_violation(tmp_path):
    scenario = tmp_path / "g31.toml"
    scenario.write_text(toml_text("fig3.1", gain="5000.0", t_final="2.0"))
    rc, _, stderr = call("run", scenario, "--out", tmp_path / "out", "--quiet")
    assert rc == 4, stderr
    assert "|f| < v0" not in stderr and "flow is NaN" not in stderr
    assert "heading response of the circular law" in stderr


def test_runaway_vehicle_stops_the_run():
    # the formation scale is 20 m (the initial spread); a bound of 0.5 scales is crossed
    src = short("fig3.2", t_final=200.0, **{"simulation.runaway_factor": 0.5})
    with pytest.raises(DivergenceError, match=r"ran away: .* beyond 0.5 x the formation"):
        run(parse_scenario(src))
    src["simulation"]["runaway_factor"] = "inf"
    assert parse_scenario(src).simulation.runaway_factor == math.inf
    run(parse_scenario(src))


@pytest.mark.parametrize("value", [0.0, -1.0, "big"])
def test_bad_runaway_factor_refused(value):
    from flowfleet.core.errors import ConfigError

    with pytest.raises(ConfigError) as info:
        parse_scenario(short("fig3.2", **{"simulation.runaway_factor": value}))
    assert info.value.field == "simulation.runaway_factor"


def test_guard_names_the_vehicle_of_a_batch():
    """A NaN steering planted in run 1, vehicle 2 from t = 5 s on is reported there: the
    last RK4 stage of the step from 4.5 s evaluates it first."""
    cfg = parse_scenario(short("fig3.2", t_final=10.0))
    cfg = cfg.with_overrides(runs=3)
    model, r0, th0, settings, _ = build_simulation(cfg)
    controller = model.controller
    steer = controller.steer

    def poisoned(t, r, e, s):
        nu = steer(t, r, e, s)
        if t >= 5.0:
            nu = nu.copy()
            nu[1, 2] = np.nan
        return nu

    controller.steer = poisoned  # a Python-level poison: only the NumPy path calls steer
    with pytest.raises(DivergenceError) as info:
        simulate(model, r0, th0, SimulationSettings(10.0, 0.5, 5.0, path="numpy"))
    text = str(info.value)
    assert "t = 5 s (in the step from 4.5 s), run 1, vehicle 2" in text
    assert "non-finite" in text
    # the same facts as data, which the layers above relabel without reading the text
    failure = info.value.failure
    assert (failure.kind, failure.run, failure.vehicle) == ("diverged", 1, 2)
    assert (failure.time, failure.step_from) == (5.0, 4.5)
    assert text == failure.message()


def test_nan_heading_gives_a_nan_time_phase_not_an_index_error():
    phase = TimePhase(0.1, 0.5, 0.01)
    with np.errstate(invalid="ignore"):
        out = phase.time_phase(np.array([0.3, np.nan, np.inf]))
    assert np.isfinite(out[0]) and np.isnan(out[1:]).all()


def test_adaptive_failure_is_a_divergence(monkeypatch):
    import flowfleet.engines.simulation as sim

    cfg = parse_scenario(short("fig3.2", t_final=20.0, **{"simulation.method": "adaptive"}))
    model, r0, th0, settings, _ = build_simulation(cfg)
    real = sim._rates

    def nan_after_10(t, r, z, est, model, u_hold=None):
        out = real(t, r, z, est, model, u_hold)
        rdot = out[0].copy()
        if t > 10.0:
            rdot[0, 3] = np.nan
        return (rdot,) + out[1:]

    monkeypatch.setattr(sim, "_rates", nan_after_10)
    with pytest.raises(DivergenceError) as info:
        simulate(model, r0, th0, settings)
    assert re.search(r"diverged at t = 10\.\d+ s, run 0, vehicle 3: position r became "
                     "non-finite inside the adaptive integrator", str(info.value))


def test_divergence_guard_costs_two_reductions_per_step():
    """The per-step test is max/min of the positions' float view; document and check it."""
    from flowfleet.engines.divergence import DivergenceGuard

    cfg = load_scenario("fig3.2")
    model, r0, _, _, _ = build_simulation(cfg)
    guard = DivergenceGuard(model, r0, 0.5)
    assert guard.positions_ok(r0)
    far = r0.copy()
    far[0, 1] += 1e6
    assert not guard.positions_ok(far)
    nan = r0.copy()
    nan[0, 3] = complex(np.nan, 0.0)
    assert not guard.positions_ok(nan)
    assert guard.scale == pytest.approx(max(10.0, float(np.max(np.abs(r0 - r0.mean())))))


def test_a_run_failure_is_relabelled_as_data_and_crosses_processes_whole():
    import pickle

    from flowfleet.core.errors import RunFailure

    failure = RunFailure("diverged", "became non-finite (NaN or infinite)", "position r",
                         time=12.5, step_from=12.0, run=3, vehicle=1)
    error = DivergenceError(failure)
    assert str(error) == ("the run diverged at t = 12.5 s (in the step from 12 s), run 3, "
                          "vehicle 1: position r became non-finite (NaN or infinite). "
                          "Nothing was published.")
    moved = failure.with_run(17).within("batch run 17 (point 2: control.gain = 5; "
                                        "replicate 0)")
    assert moved.run == 17 and moved.vehicle == 1 and failure.run == 3  # a copy
    assert DivergenceError(moved).args[0] == (
        "batch run 17 (point 2: control.gain = 5; replicate 0): the run diverged at "
        "t = 12.5 s (in the step from 12 s), run 17, vehicle 1: position r became "
        "non-finite (NaN or infinite). Nothing was published.")
    again = pickle.loads(pickle.dumps(DivergenceError(moved)))
    assert type(again) is DivergenceError and again.failure == moved
    assert str(again) == str(DivergenceError(moved))
    # a message written whole (a flight model's report) keeps its text
    lost = DivergenceError("the bank sweep diverged")
    assert lost.failure.kind == "diverged" and str(lost) == "the bank sweep diverged"

