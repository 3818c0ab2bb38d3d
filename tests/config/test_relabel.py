"""Domain errors name the domain's parameter; the layer that read the scenario relabels
them with the TOML key, the message unchanged."""

from __future__ import annotations

import dataclasses

import pytest

from flowfleet.config import parse_scenario
from flowfleet.config.builders import build_simulation
from flowfleet.config.relabel import SIMULATION_KEYS, relabelled
from flowfleet.core.errors import ConfigError, FeasibilityError
from flowfleet.engines.simulation import simulate
from flowfleet.runs.scenario import run
from tests.helpers.scenarios import short


def test_relabelled_keeps_class_and_message_and_passes_other_fields():
    with pytest.raises(FeasibilityError) as info, relabelled({"omega0": "control.omega0"}):
        raise FeasibilityError("omega0", "breaks Lemma 1 (3.15); admissible: |omega0| < 0.1")
    assert info.value.field == "control.omega0"
    assert str(info.value) == ("control.omega0: breaks Lemma 1 (3.15); admissible: "
                               "|omega0| < 0.1")
    with pytest.raises(ConfigError) as info, relabelled({"omega0": "control.omega0"}):
        raise ConfigError("gain", "must be > 0")
    assert info.value.field == "gain"


def test_the_simulator_names_its_parameters_and_a_scenario_run_its_keys():
    src = short("fig4.3", t_final=20.0, **{"simulation.path": "compiled"})
    model, r0, th0, settings, _ = build_simulation(parse_scenario(src))
    with pytest.raises(ConfigError) as direct:
        simulate(model, r0, th0, settings)
    assert direct.value.field == "path" and "not available" in direct.value.message
    with pytest.raises(ConfigError) as scenario:
        run(parse_scenario(src))
    assert scenario.value.field == SIMULATION_KEYS["path"] == "simulation.path"
    assert scenario.value.message == direct.value.message
    with pytest.raises(ConfigError) as steps:
        simulate(model, r0, th0, dataclasses.replace(settings, path="numpy", t_final=10.01))
    assert steps.value.field == "t_final" and "multiple of simulation.dt" in steps.value.message
