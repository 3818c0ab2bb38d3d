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


def test_the_sparse_selection_names_its_parameters_and_a_scenario_run_its_keys():
    """The terms are chosen during the run: the estimator's steps run in the builder's
    relabelling, so the scenario's message is the one it was when the domain named it."""
    import numpy as np

    from flowfleet.estimation.sparse import select_cosine_terms

    r = np.array([10 + 10j, 20 + 30j, 40 + 5j])
    with pytest.raises(ConfigError) as direct:
        select_cosine_terms(r, np.ones(3, complex), 50.0, 50.0, 6, 6, 8)
    assert direct.value.field == "n_terms"
    # three vehicles measure once before the terms are chosen: three samples for 8 terms
    src = short("fig5.6_sparse", t_final=2.0, **{"fleet.n_vehicles": 3,
                                                 "estimation.sparse.warmup": 0.01})
    with pytest.raises(ConfigError) as scenario:
        run(parse_scenario(src))
    assert str(scenario.value) == (
        "estimation.sparse.n_terms: only 3 dictionary terms are linearly independent at the "
        "3 sample(s); ask for at most that many terms or add samples")


def test_the_filters_and_noise_name_their_parameters_and_the_builder_the_keys():
    from types import SimpleNamespace

    from flowfleet.config.builders import _basis_filters, _noise
    from flowfleet.estimation.information import InformationFilter
    from flowfleet.estimation.noise import GaussianNoise
    from flowfleet.models.flows.basis import CosineBasis

    with pytest.raises(ConfigError) as direct:
        GaussianNoise(0.0)
    assert direct.value.field == "sigma"
    with pytest.raises(ConfigError) as built:
        _noise(SimpleNamespace(kind="gaussian", sigma=0.0))
    assert built.value.field == "estimation.noise.sigma"
    assert built.value.message == direct.value.message
    with pytest.raises(ConfigError) as direct:
        InformationFilter(4, prior=-1.0)
    assert direct.value.field == "prior"
    est = SimpleNamespace(kind="information", prior=-1.0, forgetting=1.0)
    make_filter, _, _ = _basis_filters(est, 4, 1)
    with pytest.raises(ConfigError) as built:
        make_filter(CosineBasis(50.0, 50.0, 2, 2))
    assert str(built.value) == ("estimation.prior: prior information eps must be a finite "
                                "number >= 0, got -1.0")
