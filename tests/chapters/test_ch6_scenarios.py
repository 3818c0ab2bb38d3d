"""The chapter 6 scenarios as the dissertation runs them: Figs. 6.2-6.4 converge in the
target's frame B (Theorem 2, Corollary 1), Fig. 6.5's radius 10 is infeasible for the
shipped track (errata 6.6) and flies with the observer (4.2)."""

from __future__ import annotations

import numpy as np
import pytest

from flowfleet.config.scenarios import load_scenario
from flowfleet.core.errors import FeasibilityError
from flowfleet.runs.scenario import run_scenario


def scenario(name: str, **changes) -> object:
    """A bundled scenario with some ``table__key`` values changed (``with_values``)."""
    return load_scenario(name).with_values({k.replace("__", "."): v
                                            for k, v in changes.items()})


@pytest.mark.parametrize("name,t_final", [("fig6.2", 300.0), ("fig6.3", 400.0),
                                          ("fig6.4", 1000.0)])
def test_dissertation_scenarios_converge_in_the_target_frame(name, t_final):
    cfg = scenario(name, simulation__t_final=t_final)
    m = run_scenario(cfg).metrics
    assert m["converged"], m
    assert m["final_center_offset"] < 0.01 * m["radius"]
    assert m["lyapunov_nonincreasing"]  # Theorem 2 / Corollary 1 hold in frame B
    tm = m["target"]
    assert tm["after_approach"]["fraction_within_tolerance"] > 0.95
    assert tm["whole_run"]["circle_distance_mean_pct"] < 20
    if name == "fig6.4":
        assert m["final_splay_error"] < 0.05 * 2 * np.pi / 5


def test_fig6_5_feasibility_verdict_and_refusal():
    from flowfleet.config.builders import build_simulation

    cfg = load_scenario("fig6.5")
    assert cfg.target.vehicle_speed == 35.0 and cfg.fleet.u_max == 0.23
    verdict = build_simulation(cfg)[-1]
    assert "INFEASIBLE" in verdict and "13.2116" in verdict and "0.303866" in verdict
    strict = scenario("fig6.5", checks__allow_infeasible=False)
    with pytest.raises(FeasibilityError, match="smallest feasible radius 13.2116") as info:
        build_simulation(strict)
    assert info.value.field == "control.omega0"
    ok = scenario("fig6.5", checks__allow_infeasible=False, control__radius=13.5)
    assert "(feasible)" in build_simulation(ok)[-1]
    assert verdict.endswith("run anyway (checks.allow_infeasible = true)")
    assert str(info.value).endswith("; set checks.allow_infeasible = true to run anyway")


def test_fig6_5_runs_with_the_observer():
    cfg = scenario("fig6.5", simulation__t_final=160.0)
    res = run_scenario(cfg)
    ds, tm = res.dataset, res.metrics["target"]
    assert ds.attrs["length_unit_m"] == 35.0 and ds.attrs["target_track"] == "visnjan"
    assert len(ds.attrs["target_track_sha256"]) == 64
    assert ds.sizes["fix"] == 104 and int(ds["fix_kept"].sum()) == 104
    assert tm["target_peak_speed_m_s"] == pytest.approx(26.011, abs=1e-3)
    assert tm["velocity_estimate_error_mean"] < 0.1  # the observer tracks -v_O
    assert 1.0 < tm["peak_turn_rate_over_u_max"]  # saturated: radius 10 is infeasible
    assert tm["peak_turn_rate_over_u_max"] == pytest.approx(
        float(ds["peak_turn_rate"].max()) / 0.23, rel=1e-12)
    # the share of samples (time x vehicle) that command at least u_max = 0.23
    u = np.abs(ds["u"].values)
    assert tm["saturated_fraction"] == pytest.approx(np.mean(u >= 0.23), rel=1e-12)
    assert 0.0 < tm["saturated_fraction"] < 1.0
    assert tm["maneuvers"]
