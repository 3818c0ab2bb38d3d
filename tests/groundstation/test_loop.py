"""The ground-station loop on the particle plant: it reproduces the continuous simulator,
the theorems' convergence holds in the loop, and each link fault re-converges."""

from __future__ import annotations

import copy

import numpy as np
import pytest

from flowfleet.config import parse_scenario
from flowfleet.config.builders import build_simulation
from flowfleet.engines.simulation import simulate
from flowfleet.results.flight import center_errors, phase_errors
from flowfleet.runs.scenario import run

BASE = {
    "scenario": {"name": "loop-test"},
    "fleet": {"n_vehicles": 2, "speed": 14.0,
              "initial": {"kind": "given", "positions": [[0.0, 0.0], [120.0, -260.0]],
                          "headings": [0.0, 1.5708]}},
    "flow": {"kind": "uniform", "value": [0.0, 0.0]},
    "control": {"law": "circular", "radius": 150.0, "gain": 0.2},
    "simulation": {"t_final": 200.0, "dt": 0.1, "sample_dt": 0.5},
    "aircraft": {"bank_time_constant": 0.5},
    "link": {"rate": 3.0},
    "loop": {"rate": 3.0, "wind": "autopilot", "metrics_after": 100.0},
}


def scenario(changes: dict | None = None, **tables):
    """BASE with dotted-path ``changes`` and whole tables replaced by keyword."""
    d = copy.deepcopy(BASE)
    d.update(copy.deepcopy(tables))
    for path, value in (changes or {}).items():
        node = d
        keys = path.split(".")
        for k in keys[:-1]:
            node = node.setdefault(k, {})
        node[keys[-1]] = value
    return parse_scenario(d)


def test_loop_reproduces_the_continuous_simulator():
    """Fast ticks, a fast bank response and an ideal link: the loop flies (2.1)-(2.11)."""
    cfg = scenario({"simulation.dt": 0.02, "simulation.t_final": 30.0, "loop.rate": 50.0,
                    "link.rate": 50.0, "link.phase": "aligned",
                    "aircraft.bank_time_constant": 0.02, "aircraft.bank_max": 80.0,
                    "loop.bank_max": 79.0, "loop.wind": "known",
                    "loop.pid": {"K_P": 0.0, "K_D": 0.0, "K_I": 0.0}})
    loop = run(cfg).dataset
    plain = copy.deepcopy(cfg.to_document())
    for key in ("aircraft", "link", "loop"):
        plain.pop(key)
    plain["simulation"] = {"t_final": 30.0, "dt": 0.02, "sample_dt": 0.5}
    model, r0, th0, settings, _ = build_simulation(parse_scenario(plain))
    traj = simulate(model, r0, th0, settings)
    r_loop = loop["x"].values + 1j * loop["y"].values
    # metres after 30 s (420 m flown): bank held between 50 Hz ticks, 0.02 s bank lag
    assert np.max(np.abs(r_loop - traj.r)) < 2.0
    assert np.max(np.abs(r_loop - traj.r)) > 0.0


def test_theorem1_in_the_loop_centers_converge_and_S_decreases():
    cfg = scenario()
    res = run(cfg)
    ds, m = res.dataset, res.metrics
    err = center_errors(ds)[:, 0, 0]
    assert err[0] > 300 and err[-1] < 0.01 * 150.0
    s = ds["lyapunov_S"].values[:, 0]
    assert s[-1] < 1e-4 * s[0]
    assert m["center_error_mean_percent"][0] < 1.0            # target: <= 1 % without wind
    assert m["time_at_bank_limit_fraction"][0] < 0.2
    assert m["converged"]


def test_theorem2_prescribed_center_in_wind_within_two_percent():
    cfg = scenario({"control.law": "prescribed_center", "control.center": [0.0, 0.0],
                    "control.informed": "all", "control.gain": 0.1,
                    "flow.value": [5.0, 0.0], "simulation.t_final": 300.0})
    m = run(cfg).metrics
    assert max(m["center_error_mean_percent"]) < 2.0             # target: <= 2 % in 5 m/s


def test_timesplay_two_airspeeds_reaches_the_splay_state():
    cfg = scenario({"control.law": "prescribed_timesplay", "control.center": [0.0, 0.0],
                    "control.informed": "all", "control.radius": 100.0,
                    "control.gain": 1e-3, "control.phase_gain": 2000.0,
                    "control.harmonics": 1, "aircraft.airspeed": [14.0, 14.5],
                    "flow.value": [3.0, 0.0], "simulation.t_final": 400.0,
                    "fleet.initial.positions": [[0.0, -100.0], [86.3, 50.5]],
                    "fleet.initial.headings": [0.0, 2.1]})      # on the circle, 1 rad off
    ds = run(cfg).dataset
    t = ds["time"].values
    early, late = (t > 100) & (t < 150), t > 350
    pe, ce = 100 * phase_errors(ds)[:, 0], center_errors(ds)[:, 0]
    assert pe[late].mean() < 1.5 < pe[early].mean()
    assert ce[late].max() < 0.08 * 100.0 < ce[early].max()


@pytest.mark.parametrize("fault", [
    {"link.outages": [[60.0, 71.0]]},                                       # 11 s outage
    {"link.loss": {"kind": "gilbert_elliott", "p_good_bad": 0.05, "p_bad_good": 0.2,
                   "loss_bad": 0.9}},
    {"link.stamp_missing": 0.5, "link.stamp_wrong": 0.2},
    {"link.latency": 0.3, "link.jitter": 0.3},                              # out of order
    {"link.uplink_latency": 0.3, "link.uplink_loss": 0.3},
], ids=["outage", "bursty-loss", "bad-stamps", "out-of-order", "uplink"])
def test_each_link_fault_reconverges(fault):
    cfg = scenario({"simulation.t_final": 260.0, **fault})
    res = run(cfg)
    m, ds = res.metrics, res.dataset
    err = center_errors(ds)[:, 0, 0]
    assert err[-1] < 0.02 * 150.0, f"final center distance {err[-1]:.3g} m"
    link = m["link"]
    assert link["reconverged_all"]
    if "link.outages" in fault:
        assert link["outage_count"] >= 1 and link["releases"] == [1, 1]
        assert link["reengagements"] == [1, 1]
        assert 10.0 <= max(link["outage_time_s"]) <= 13.0
        # each vehicle's outage ended and re-converged before the run did; the max is theirs
        times = [o["reconvergence_time"] for o in link["outages"]]
        assert all(o["ended"] for o in link["outages"]) and len(times) == 2
        assert link["reconvergence_time_max"] == max(times)
        assert 0.0 < link["reconvergence_time_max"] < 260.0 - 71.0
        # 11 s without a packet at 3 packets/s, as counted in the result
        assert link["packets_lost"] == ds["packets_lost"].values[-1, 0].tolist()
        assert all(n in (33, 34) for n in link["packets_lost"])
    if "link.loss" in fault:
        assert min(link["packets_lost"]) > 0
    if "link.stamp_missing" in fault:
        assert min(link["stamp_fallbacks"]) > 0
    if "link.jitter" in fault:
        assert sum(link["packets_out_of_order"]) > 0
    if "link.uplink_loss" in fault:
        assert min(link["commands_lost"]) > 0


@pytest.mark.parametrize("policy", ["hold", "level"])
def test_stale_policy_holds_or_levels_the_bank(policy):
    cfg = scenario({"simulation.t_final": 80.0, "link.outages": [[40.0, 50.0]],
                    "loop.loiter_after": "inf", "loop.on_stale": policy})
    ds = run(cfg).dataset
    t = ds["time"].values
    during = (t > 42.0) & (t < 50.0)
    cmd = ds["bank_command"].values[during, 0, :]
    before = ds["bank_command"].values[(t > 38.0) & (t < 40.0), 0, :][-1]
    assert ds["stale"].values[during, 0, :].all()
    assert ds["released"].values[:, 0, :].max() == 0
    if policy == "level":
        np.testing.assert_allclose(cmd, 0.0)
    else:
        np.testing.assert_allclose(cmd, np.broadcast_to(before, cmd.shape), atol=0.02)


def test_observer_wind_source_learns_the_wind():
    cfg = scenario({"loop.wind": "observer", "loop.observer": {"K2": 0.04},
                    "flow.value": [3.0, -2.0], "simulation.t_final": 200.0,
                    "control.law": "prescribed_center", "control.center": [0.0, 0.0],
                    "control.informed": "all", "control.gain": 0.1})
    ds = run(cfg).dataset
    w = ds["wind_estimate_x"].values[-1, 0] + 1j * ds["wind_estimate_y"].values[-1, 0]
    np.testing.assert_allclose(w, 3.0 - 2.0j, atol=0.05)       # (4.2) converges (Lemma 4)
    assert center_errors(ds)[-1, 0].max() < 0.02 * 150.0


def test_predictive_compensation_beats_plain_loop_under_delay():
    changes = {"link.latency": 1.0, "link.uplink_latency": 0.5, "simulation.t_final": 300.0,
               "control.law": "prescribed_center", "control.center": [0.0, 0.0],
               "control.informed": "all", "control.gain": 0.1, "flow.value": [4.0, 0.0]}
    plain = run(scenario(changes)).metrics
    pred = run(scenario({**changes, "loop.compensation": "predict"})).metrics
    assert max(pred["center_error_mean_percent"]) < 0.5 * max(plain["center_error_mean_percent"])


def test_batch_of_runs_is_vectorized_and_matches_single_runs():
    """Run 0 of a batch is the run flown alone, sample for sample in every variable (run j
    draws its start and its link from SeedSequence(seed).spawn(runs)[j], whatever the
    batch size: tests/core/test_streams.py); the runs of the batch differ."""
    changes = {"fleet.initial": {"kind": "random", "spread": 200.0}, "simulation.t_final": 30.0}
    ds = run(scenario({**changes, "fleet.runs": 3})).dataset
    assert ds["x"].shape == (61, 3, 2)
    again = run(scenario({**changes, "fleet.runs": 3})).dataset
    np.testing.assert_array_equal(ds["x"].values, again["x"].values)   # seeded, reproducible
    alone = run(scenario({**changes, "fleet.runs": 1})).dataset
    per_run = [name for name, var in ds.data_vars.items() if "run" in var.dims]
    assert {"x", "y", "theta", "bank", "bank_command", "turn_rate", "lyapunov_S"} <= set(per_run)
    for name in per_run:
        assert alone[name].sizes["run"] == 1, name
        np.testing.assert_array_equal(ds[name].isel(run=0).values, alone[name].isel(run=0).values,
                                      err_msg=name)
    assert not np.allclose(ds["x"].values[:, 0], ds["x"].values[:, 1])
    assert not np.allclose(ds["x"].values[:, 1], ds["x"].values[:, 2])
    assert np.isfinite(ds["lyapunov_S"].values).all()
