"""The Python entry points of docs/architecture.md (section 5) run as written, from the
packages' new homes."""

from __future__ import annotations

import re

import pytest

from tests.helpers import REPO

DOC = REPO / "docs" / "architecture.md"


def _examples() -> list[str]:
    return re.findall(r"```python\n(.*?)```", DOC.read_text(), flags=re.S)


def _run(code: str) -> dict:
    namespace: dict = {"__name__": "architecture_example"}
    exec(compile(code, str(DOC), "exec"), namespace)  # noqa: S102 - our own docs
    return namespace


def _example(needle: str) -> str:
    (code,) = [b for b in _examples() if needle in b]
    return code


def test_every_example_is_covered_here():
    needles = ("result = run(cfg)  ", "build_simulation(cfg)", "run_batch(cfg, points",
               "run_sweep(", '"hil7.12").with_values({"aircraft.plant": "particle",\n'
               "                                            \"simulation.t_final\": 120.0})\n"
               "result = run(cfg)", "plant_factory=my_plant", "run_loop(plant, link")
    assert len(_examples()) == len(needles)
    for needle in needles:
        _example(needle)


@pytest.mark.slow
def test_a_scenario_in_memory_and_layer_by_layer_agree(capsys):
    whole = _run(_example("result = run(cfg)  "))
    layers = _run(_example("build_simulation(cfg)"))
    assert whole["ds"]["x"].dims == ("time", "run", "vehicle")
    # the same run, through the layers by hand: the same trajectory and verdict
    assert (whole["ds"]["x"].values == layers["ds"]["x"].values).all()
    assert whole["metrics"]["converged"] == layers["metrics"]["converged"]
    assert layers["r0"].shape == (1, 5) and layers["traj"].path == "compiled"


@pytest.mark.slow
def test_a_batch_from_python(capsys):
    ns = _run(_example("run_batch(cfg, points"))
    result, one = ns["result"], ns["one"]
    assert result.dataset.sizes["run"] == 12 and one.sizes["run"] == 1
    assert list(result.dataset["control.gain"].values) == [0.05] * 6 + [0.1] * 6
    assert (result.metrics[4]["point"], result.metrics[4]["replicate"]) == (1, 1)


@pytest.mark.slow
def test_a_ground_station_scenario_and_a_plant_of_ones_own(capsys):
    scenario = _run(_example("result = run(cfg)\nprint(result.dataset.attrs[\"method\"]"))
    assert scenario["result"].dataset.attrs["plant"] == "particle"
    own = _run(_example("plant_factory=my_plant"))
    # a plant built by the caller flies the same run as the scenario's own plant
    assert (own["ds"]["x"].values == scenario["result"].dataset["x"].values).all()


@pytest.mark.slow
def test_a_loop_assembled_by_hand(capsys):
    ns = _run(_example("run_loop(plant, link"))
    assert abs(ns["c"][-1, 0] - ns["c"][-1, 1]) < abs(ns["c"][0, 0] - ns["c"][0, 1])
    assert "m between the centers at t = 200 s" in capsys.readouterr().out
