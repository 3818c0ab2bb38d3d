"""The batch-parameter interface (flowfleet.core.batching): what a law, an observer, a flow,
a coupling and the vehicle model let the runs of one model vary, by their own names; the
configuration's map from [batch] keys to them; a batch validated and built once."""

from __future__ import annotations

import numpy as np
import pytest

from flowfleet.config.builders import build_simulation
from flowfleet.config.scenarios import load_scenario
from flowfleet.core.batching import per_run
from flowfleet.core.errors import ConfigError


def _model(name: str = "fig3.2", **values):
    cfg = load_scenario(name).with_values({"simulation.t_final": 1.0, "fleet.runs": 1,
                                           **values})
    return build_simulation(cfg)[0]


def test_per_run_keeps_a_common_value_and_repeats_the_others():
    assert per_run([0.1, 0.1], [2, 3]) == 0.1
    column = per_run([0.1, 0.2], [2, 1])
    assert column.shape == (3, 1)
    np.testing.assert_array_equal(column[:, 0], [0.1, 0.1, 0.2])


def test_what_each_part_lists():
    model = _model("fig4.1")
    assert set(model.controller.batch_parameters()) == {"gain", "omega0"}
    assert set(model.estimator.batch_parameters()) == {"K1", "K2"}
    assert model.flow.batch_parameters() == {}
    assert model.controller.coupling.batch_parameters() == {}
    assert set(model.batch_parameters()) == {"u_max", "controller.gain", "controller.omega0",
                                             "estimator.K1", "estimator.K2"}
    assert "estimator.K1" not in _model().batch_parameters()  # no estimator


def test_with_parameters_is_a_new_object_and_names_the_domain_parameter():
    model = _model()
    ctrl = model.controller
    before = ctrl.gain
    gains = np.array([[before + 0.1], [before + 0.2]])
    other = ctrl.with_parameters(gain=gains)
    assert other is not ctrl and other.gain is gains and ctrl.gain == before
    with pytest.raises(ConfigError) as err:
        ctrl.with_parameters(phase_gain=1.0)
    assert err.value.field == "phase_gain"
    with pytest.raises(ConfigError) as err:
        ctrl.with_parameters(gain=np.ones(3))  # one per vehicle is no batch parameter
    assert err.value.field == "gain"
    with pytest.raises(ConfigError) as err:  # a part's error under the model's name
        model.with_parameters(**{"controller.omega0": np.ones((2, 3))})
    assert err.value.field == "controller.omega0"
    assert model.flow.with_parameters() is model.flow
    with pytest.raises(ConfigError, match="not a batch parameter"):
        model.flow.with_parameters(eta0=0.3)


def test_a_time_splay_law_gets_each_runs_time_phase_table():
    from flowfleet.laws.phase import StackedTimePhase, TimePhase

    a, b = _model(**{"control.omega0": 0.1}), _model(**{"control.omega0": 0.05})
    both = a.stacked([a, b], [2, 1])
    ctrl = both.controller
    np.testing.assert_array_equal(ctrl.omega0[:, 0], [0.1, 0.1, 0.05])
    assert isinstance(ctrl.phase, StackedTimePhase)
    assert ctrl.phase_tables == (ctrl.phase,) and ctrl.vehicle_table is None
    np.testing.assert_array_equal(ctrl.phase.period[:, 0],
                                  [a.controller.phase.period] * 2 + [b.controller.phase.period])
    gamma = np.linspace(-7.0, 7.0, 15)
    psi = ctrl.time_phase(2.0, np.exp(1j * np.broadcast_to(gamma, (3, 15))))
    np.testing.assert_array_equal(psi[0], a.controller.time_phase(2.0, np.exp(1j * gamma)))
    np.testing.assert_array_equal(psi[2], b.controller.time_phase(2.0, np.exp(1j * gamma)))
    assert isinstance(a.controller.phase, TimePhase)  # the parts are not changed
    assert a.controller.phase.cells.shape == (a.controller.phase.n_grid, 4)
    assert not a.controller.phase.cells.flags.writeable
    assert a.controller.phase.step == pytest.approx(2 * np.pi / a.controller.phase.n_grid)
    # only the gain differs: one curvature, the same table
    g = _model(**{"control.gain": 0.3})
    same = a.stacked([a, g], [1, 1])
    assert same.controller.phase is a.controller.phase
    assert same.controller.gain.shape == (2, 1)


def test_config_maps_batch_keys_to_model_parameters_and_relabels():
    from flowfleet.config.parameters import model_parameter, scenario_key, under_scenario_key

    assert model_parameter("control.radius") == "controller.omega0"
    assert model_parameter("flow.eta0") is None
    assert scenario_key("controller.omega0", ["control.gain", "control.radius"]) \
        == "control.radius"
    exc = under_scenario_key(ConfigError("estimator.K1", "must be > 0"), ["estimation.K1"])
    assert (exc.field, exc.message) == ("estimation.K1", "must be > 0")
    plain = ConfigError("flow", "x")
    assert under_scenario_key(plain, ["control.gain"]) is plain
    # every key the batch stacks sets a parameter the built model lists
    listed = set(_model("fig4.1", **{"fleet.u_max": 1.0}).batch_parameters())
    from flowfleet.config.parameters import MODEL_PARAMETERS

    assert set(MODEL_PARAMETERS.values()) <= listed


def test_a_batch_is_validated_once_and_runs_n_are_not_built_before_the_batch(monkeypatch):
    import flowfleet.runs.batch as batch
    import flowfleet.runs.scenario as scenario

    calls = []
    real = batch.validate_points
    monkeypatch.setattr(batch, "validate_points", lambda *a: calls.append(1) or real(*a))
    cfg = load_scenario("fig3.2").with_values({
        "simulation.t_final": 4.0, "simulation.sample_dt": 2.0,
        "batch": {"control.gain": [0.05, 0.1]}})
    prepared = scenario.prepare(cfg, batch=True)
    assert isinstance(prepared, scenario.PreparedBatch) and len(prepared.configs) == 2
    scenario._run_batch(cfg, prepared, 1, False)
    assert calls == [1]
    built = []
    monkeypatch.setattr(scenario, "build_simulation", lambda *a: built.append(a))
    runs = cfg.with_values({"batch": None, "fleet.runs": 3})
    prepared = scenario.prepare(runs, batch=True)
    assert isinstance(prepared, scenario.PreparedBatch) and prepared.points == [{}]
    assert built == []
    with pytest.raises(ConfigError, match="control.omega0"):  # the checks still run
        scenario.prepare(runs.with_values({"control.omega0": 0.01}), batch=True)
