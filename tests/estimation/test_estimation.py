"""Flow estimation inside the simulation loop (ch. 4): observers, estimated-state control,
noisy positions, and the bad inputs of the estimation tables."""

from __future__ import annotations

import copy
import json

import numpy as np
import pytest

from flowfleet.config import parse_scenario
from flowfleet.config.scenarios import load_scenario
from flowfleet.core.errors import ConfigError
from flowfleet.runs.scenario import run


def _short(name: str, t_final: float, **edits) -> dict:
    src = copy.deepcopy(load_scenario(name).to_document())
    src["simulation"]["t_final"] = t_final
    for path, value in edits.items():
        table, key = path.rsplit(".", 1)
        node = src
        for part in table.split("."):
            node = node.setdefault(part, {})
        if value is None:
            node.pop(key, None)
        else:
            node[key] = value
    return src


def _run(src: dict):
    return run(parse_scenario(src))


@pytest.fixture(scope="module")
def fig41():
    return _run(_short("fig4.1", 600.0))


def test_theorem8_estimated_prescribed_center_converges(fig41):
    m = fig41.metrics
    assert m["final_position_estimate_error"] < 1e-6
    assert m["final_flow_estimate_error"] < 1e-6
    assert m["final_center_offset"] < 0.05 * m["radius"]
    assert m["lyapunov_function"] == "S_tilde_hat"


def test_observer_errors_decay_at_the_lemma4_rate(fig41):
    """Uniform observer (4.2) in a steady flow: z obeys the linear error dynamics (4.3)
    whatever the control, so |z2| decays like t e^{-sqrt(K2) t} (double eigenvalue)."""
    ds = fig41.dataset
    z2 = np.hypot(ds["z2_x"].values, ds["z2_y"].values)[:, 0, :]
    t = ds["time"].values
    k2 = float(ds.attrs["estimator_K2"])
    lam = np.sqrt(k2)  # eigenvalue -K1/2 = -sqrt(K2), multiplicity two
    i, j = np.searchsorted(t, 20.0), np.searchsorted(t, 60.0)
    rate = np.log(z2[j] / z2[i]) / (t[j] - t[i])
    expected = -lam + np.log(t[j] / t[i]) / (t[j] - t[i])  # t e^{-lam t}, up to a constant
    np.testing.assert_allclose(rate, expected, atol=0.02)


def test_theorem9_estimated_timesplay_converges():
    res = _run(_short("fig4.2", 1500.0))
    m = res.metrics
    assert m["final_flow_estimate_error"] < 1e-6
    assert m["final_splay_error"] < 0.05 * 2 * np.pi / 5
    assert m["final_center_offset"] < 0.05 * m["radius"]


def test_noisy_positions_keep_the_errors_ultimately_bounded():
    res = _run(_short("fig4.3", 200.0))
    ds = res.dataset
    z1 = np.hypot(ds["z1_x"].values, ds["z1_y"].values)
    sigma = ds.attrs["noise_sigma"]
    late = z1[ds["time"].values > 50.0]
    assert np.all(late < 10 * sigma)  # bounded by the noise level, not growing
    assert np.std(ds["r_measured_x"].values - ds["x"].values) == pytest.approx(sigma, rel=0.1)


def test_same_seed_same_noisy_result():
    a = _run(_short("fig4.3", 20.0)).dataset
    b = _run(_short("fig4.3", 20.0)).dataset
    np.testing.assert_array_equal(a["x"].values, b["x"].values)
    np.testing.assert_array_equal(a["r_measured_x"].values, b["r_measured_x"].values)


@pytest.mark.parametrize(
    ("edits", "field", "words"),
    [
        ({"estimation.K1": 1.5}, "estimation.K1", ["Lemma 4"]),
        ({"estimation.K2": -1.0}, "estimation.K2", [">"]),
        ({"estimation.noise.sigma": 0.0}, "estimation.noise.sigma", ["> 0"]),
        ({"estimation.Kk": 1.0}, "estimation.Kk", ["unknown key"]),
        ({"estimation.epsilon": 1.5}, "estimation.epsilon", ["epsilon < 1"]),
    ],
)
def test_bad_estimation_inputs_refused(edits, field, words):
    src = _short("fig4.1", 10.0, **edits)
    if "estimation.noise.sigma" in edits:
        src["estimation"]["noise"]["kind"] = "gaussian"
    with pytest.raises(ConfigError) as info:
        _run(src)
    assert info.value.field == field, str(info.value)
    for w in words:
        assert w in str(info.value)


def test_uniform_observer_on_a_spatially_varying_flow_refused():
    src = _short("fig4.1", 10.0)
    src["flow"] = {"kind": "periodic", "amplitude": 0.5}
    with pytest.raises(ConfigError, match="steady uniform flow") as info:
        _run(src)
    assert info.value.field == "estimation.kind"
    src["estimation"]["allow_model_mismatch"] = True
    res = _run(src)  # the uniform observer (4.2) runs in the periodic flow it cannot model
    ds, m = res.dataset, res.metrics
    assert ds.attrs["estimator"] == "uniform_observer"
    assert json.loads(ds.attrs["scenario_json"])["flow"]["kind"] == "periodic"
    z1 = np.hypot(ds["z1_x"].values, ds["z1_y"].values)
    z2 = np.hypot(ds["z2_x"].values, ds["z2_y"].values)
    assert np.all(z1[0] == 0.0)  # the estimate starts at the measured position
    assert m["final_position_estimate_error"] == pytest.approx(z1[-1].max(), rel=1e-12)
    assert m["final_flow_estimate_error"] == pytest.approx(z2[-1].max(), rel=1e-12)
    assert m["final_position_estimate_error"] > 0.0 and np.isfinite(z1).all()


def test_rotating_observer_needs_the_rotation_rate():
    src = _short("fig4.2", 10.0)
    src["flow"] = {"kind": "uniform", "value": 0.3}
    with pytest.raises(ConfigError) as info:
        _run(src)
    assert info.value.field == "estimation.Omega"


def test_rotating_observer_gains_checked_against_lemma6():
    src = _short("fig4.2", 10.0, **{"estimation.K1": 0.005})  # K1 < |Omega| = 0.01
    with pytest.raises(ConfigError, match="Lemma 6") as info:
        _run(src)
    assert info.value.field == "estimation.K1"
