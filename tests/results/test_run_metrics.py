"""Per-run metrics (flowfleet.results.metrics.per_run_metrics): vectorized over the run axis, each
run's row is what compute_metrics gives of that run alone."""

from __future__ import annotations

import math

import numpy as np
import pytest

from flowfleet.config.scenarios import load_scenario
from flowfleet.results.metrics import _run_entries, compute_metrics, one_run, per_run_metrics
from flowfleet.runs.scenario import run


def _alone(ds):
    return [_run_entries(compute_metrics(one_run(ds, j))) for j in range(ds.sizes["run"])]


def _assert_rows_equal(got, expected) -> None:
    assert len(got) == len(expected)
    for j, (g, e) in enumerate(zip(got, expected, strict=True)):
        assert list(g) == list(e), f"run {j}: keys or their order differ"
        for key, value in e.items():
            if isinstance(value, float) and not isinstance(value, bool):
                assert isinstance(g[key], float), (j, key)
                if math.isnan(value):
                    assert math.isnan(g[key]), (j, key)
                else:
                    assert g[key] == pytest.approx(value, rel=1e-12, abs=1e-15), (j, key)
            else:
                assert g[key] == value, (j, key)


def _result(name: str, t_final: float, runs: int = 3, **values):
    cfg = load_scenario(name).with_values({"simulation.t_final": t_final,
                                           "fleet.runs": runs, **values})
    return run(cfg).dataset


@pytest.mark.parametrize("name, t_final", [
    ("fig3.2", 60.0),    # time-splay (3.25), rotating flow
    ("fig3.1", 40.0),    # circular (3.6), periodic flow
    ("fig3.3", 100.0),   # circular, uniform flow: Lemma 2 entries; converges
    ("fig3.4a", 60.0),   # prescribed center (3.10)
    ("fig4.1", 40.0),    # with the observer (4.2): estimate errors, S_tilde_hat
    ("fig4.2", 40.0),    # prescribed time-splay (3.31) with the observer (4.16)
])
def test_each_row_is_the_run_alone(name, t_final):
    ds = _result(name, t_final)
    _assert_rows_equal(per_run_metrics(ds), _alone(ds))


def test_converged_and_not_in_one_result():
    """Runs of one result differ in their verdicts and times: each row has its own."""
    ds = _result("fig3.3", 300.0, runs=4, **{"fleet.n_vehicles": 3})
    rows = per_run_metrics(ds)
    _assert_rows_equal(rows, _alone(ds))
    assert [r["converged"] for r in rows] == [True, True, False, True]
    assert rows[2]["time_to_converge"] is None
    times = [rows[j]["time_to_converge"] for j in (0, 1, 3)]
    assert len(set(times)) == 3 and all(50.0 < t < 150.0 for t in times)
    ds2 = ds.copy(deep=True)
    ds2["x"][-20:, 1] += 5.0  # run 1 leaves its circle in the window: not converged
    rows2 = per_run_metrics(ds2)
    _assert_rows_equal(rows2, _alone(ds2))
    assert [r["converged"] for r in rows2] == [True, False, False, True]
    assert rows2[1]["time_to_converge"] is None


def test_non_finite_samples_as_alone():
    """A NaN in one run's samples makes only that run's metric NaN; the other runs keep
    the values they had without it."""
    clean = _result("fig3.2", 40.0)
    before = per_run_metrics(clean)
    ds = clean.copy(deep=True)
    ds["x"][-1, 2, 0] = np.nan
    ds["peak_turn_rate"][1] = np.nan
    rows = per_run_metrics(ds)
    _assert_rows_equal(rows, _alone(ds))
    assert math.isnan(rows[2]["final_radius_error"])
    assert math.isnan(rows[1]["max_turn_rate"])
    for j, key in [(0, "final_radius_error"), (1, "final_radius_error"),
                   (0, "max_turn_rate"), (2, "max_turn_rate")]:
        assert math.isfinite(rows[j][key]) and rows[j][key] == before[j][key], (j, key)
    assert rows[0] == before[0]  # run 0 has no NaN: every entry as before


def test_integration_warning_per_run():
    """The step-doubling warning is the run's own (run 1's estimate made too large)."""
    ds = _result("fig3.3", 200.0, runs=2)
    assert float(ds["integration_error"].max()) < 1e-6
    ds["integration_error"][1] = 0.1
    rows = per_run_metrics(ds)
    _assert_rows_equal(rows, _alone(ds))
    assert "integration_error_warning" in rows[1]
    assert "integration_error_warning" not in rows[0]


def test_results_of_chapter_5_run_by_run():
    """A basis-function estimator's result (ch. 5) is measured run by run, the same."""
    ds = _result("fig5.2", 20.0, runs=2)
    _assert_rows_equal(per_run_metrics(ds), _alone(ds))


def test_not_a_result_is_refused():
    import xarray as xr

    from flowfleet.core.errors import ConfigError

    with pytest.raises(ConfigError, match="not a flowfleet result"):
        per_run_metrics(xr.Dataset({"a": ("x", [1.0])}))
