"""What the ground station measures: the turn rate of (7.8) over packet intervals, the
arrival time of a packet, time-phases (3.19) of reports of different ages compared at
one tick, the anti-windup of the PID, and the equal-period splay radii (beyond the
dissertation)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from flowfleet.aircraft import PIDGains, TurnRatePID
from flowfleet.core.errors import ConfigError
from flowfleet.groundstation.link import LinkConfig, TelemetryLink
from flowfleet.groundstation.settings import LoopConfig
from flowfleet.laws import TimeSplayController, splay_gains
from flowfleet.laws.phase import TimePhase, equal_period_curvatures
from flowfleet.models.graphs import AllToAll
from flowfleet.results.flight import phase_errors
from flowfleet.runs.scenario import run
from tests.groundstation.test_link import _fly
from tests.groundstation.test_loop import scenario

RATE = 3.0          # packets per second
U = 0.2             # desired turn rate (rad/s)


def _heading(t):
    """A heading whose rate has a 3 Hz component: phase-locked to the packets."""
    return 0.19 * t + 0.01 * np.sin(2 * np.pi * RATE * t + 0.4)


def _rate(t):
    return 0.19 + 0.01 * 2 * np.pi * RATE * np.cos(2 * np.pi * RATE * t + 0.4)


def _integral_pid(measurement: str) -> TurnRatePID:
    return TurnRatePID(1, PIDGains(K_P=0.0, K_D=0.0, K_I=1.0, measurement=measurement))


def test_interval_measurement_integrates_the_heading_error_exactly():
    """(7.8)'s integral on interval means is int u dt - (theta - theta_0), however the
    rate moves between packets; the packets' sampled rate aliases a 3 Hz yaw content
    into a steady bias (here 0.01 * 6 pi cos 0.4 = 0.17 rad/s)."""
    t = np.arange(0, 61) / RATE
    pid_i, pid_s = _integral_pid("interval"), _integral_pid("sample")
    for tk in t:
        z = U - _rate(tk)
        pid_i.update([z], [tk], [tk + 0.2], [True], measured=[_rate(tk)],
                     heading=[_heading(tk)], desired=[U])
        pid_s.update([z], [tk], [tk + 0.2], [True], measured=[_rate(tk)])
    exact = U * t[-1] - (_heading(t[-1]) - _heading(0.0))
    np.testing.assert_allclose(pid_i.integral, [exact], atol=1e-12)
    bias = -0.01 * 2 * np.pi * RATE * math.cos(0.4) * t[-1]
    np.testing.assert_allclose(pid_s.integral, [exact + bias], rtol=1e-6)
    assert abs(bias) > 10 * abs(exact)


def test_interval_measurement_bridges_a_packet_without_a_stamp():
    """A packet without a stamp holds the last rate; the next stamped packet closes the
    interval on the vehicle's clock, so the integral stays exact despite a 0.2 s latency
    the receive times would otherwise mix in."""
    pid = _integral_pid("interval")
    t = np.arange(0, 31) / RATE
    stamps = t.copy()
    stamps[[5, 12, 13]] = np.nan
    recv = t + 0.2 + 0.05 * np.sin(7 * t)                 # jittered arrivals
    for tk, sk, rk in zip(t, stamps, recv, strict=True):
        pid.update([U - _rate(tk)], [sk], [rk], [True], measured=[_rate(tk)],
                   heading=[_heading(tk)], desired=[U])
    exact = U * t[-1] - (_heading(t[-1]) - _heading(0.0))
    np.testing.assert_allclose(pid.integral, [exact], atol=1e-12)
    assert pid.stamp_fallbacks.tolist() == [3]


def test_anti_windup_stops_only_on_the_saturated_side():
    pid = TurnRatePID(2, PIDGains(K_P=0.0, K_D=0.0, K_I=1.0, measurement="sample"))
    pid.update([0.1, -0.1], [0.0, 0.0], [0.0, 0.0], [True, True])
    pid.update([0.1, -0.1], [1.0, 1.0], [1.0, 1.0], [True, True], saturation=[1.0, 1.0])
    # vehicle 0 pushes further into the +limit: held; vehicle 1 pulls out of it: integrates
    np.testing.assert_allclose(pid.integral, [0.0, -0.1])


def test_measurement_and_loop_options_refused():
    with pytest.raises(ConfigError) as info:
        PIDGains(measurement="kalman")
    assert info.value.field == "measurement"
    for kwargs, field in [({"phase_at": "now"}, "phase_at"),
                          ({"splay_radii": "equal"}, "splay_radii")]:
        with pytest.raises(ConfigError) as info:
            LoopConfig(**kwargs)
        assert info.value.field == field


def test_receive_time_is_the_arrival_not_the_tick():
    """The station stamps a packet when it arrives (0.3 s after sending), not when its
    tick (every 0.25 s) reads it."""
    link = TelemetryLink(LinkConfig(rate=1.0, latency=0.3, phase="aligned"), 2)
    seen = 0
    for t, r in _fly(link, 6.0, tick=0.25):
        if r.fresh.any():
            np.testing.assert_allclose(r.receive_time - r.telemetry.stamp, 0.3, atol=1e-9)
            assert np.all(r.receive_time <= t + 1e-12)
            seen += 1
    assert seen == 6


@pytest.mark.parametrize("Omega", [0.0, 0.01])
def test_equal_period_curvatures_give_one_period(Omega):
    omega0, eta0, speeds = -1 / 100.0, 3.0, np.array([14.0, 14.5, 13.0])
    w = equal_period_curvatures(omega0, eta0, Omega, speeds)
    periods = [TimePhase(wk, eta0, Omega, vk).period for wk, vk in zip(w, speeds, strict=True)]
    np.testing.assert_allclose(periods, periods[1], rtol=1e-9)
    assert w[1] == pytest.approx(omega0, rel=1e-12)        # the fastest keeps the circle
    assert np.all(np.sign(w) == -1) and abs(w[2]) > abs(w[0]) > abs(w[1])  # slower: smaller
    if Omega == 0.0:   # T = (2 pi / omega0) mean(1/s): the ratio of the mean slownesses
        g = 2 * np.pi * np.arange(4096) / 4096
        # ground speed along the course g in a flow eta0 along g = 0 (2.2)
        slow = [np.mean(1 / (eta0 * np.cos(g) + np.sqrt(v**2 - (eta0 * np.sin(g))**2)))
                for v in speeds]
        np.testing.assert_allclose(w, omega0 * np.array(slow) / slow[1], rtol=1e-6)
    with pytest.raises(ValueError, match="exceed the flow speed"):
        equal_period_curvatures(omega0, eta0, Omega, [14.0, 2.0])


def test_time_phase_lead_and_per_vehicle_curvatures():
    n, eta0 = 3, 2.0
    course = np.exp(1j * np.array([0.3, 2.0, -1.5]))
    speeds = np.array([14.0, 14.5, 13.5])
    w = equal_period_curvatures(1 / 100.0, eta0, 0.0, speeds)
    ctrl = TimeSplayController(w, 0.1, AllToAll(n), eta0=eta0, Omega=0.0,
                               phase_gains=splay_gains(n, 1.0), v0=speeds)
    np.testing.assert_allclose(ctrl.periods, ctrl.periods[1], rtol=1e-9)
    lead = np.array([0.0, 0.4, 1.0])
    psi = ctrl.time_phase(1.0, course)
    np.testing.assert_allclose(ctrl.time_phase(1.0, course, lead),
                               np.mod(psi + 2 * np.pi * lead / ctrl.periods, 2 * np.pi))
    with pytest.raises(ValueError, match="one curvature per vehicle"):
        TimeSplayController(w[:2], 0.1, AllToAll(n), eta0=eta0, Omega=0.0,
                            phase_gains=splay_gains(n, 1.0), v0=speeds)


def test_equal_period_radii_hold_the_splay_state_with_two_airspeeds():
    """The slower aircraft flies the smaller circle (§7.2) and the phase error of the
    two-airspeed splay (errata 7.7) falls under 1 %."""
    cfg = scenario({"control.law": "prescribed_timesplay", "control.center": [0.0, 0.0],
                    "control.informed": "all", "control.radius": 100.0,
                    "control.gain": 1e-3, "control.phase_gain": 2000.0,
                    "control.harmonics": 1, "aircraft.airspeed": [14.0, 14.5],
                    "flow.value": [3.0, 0.0], "simulation.t_final": 400.0,
                    "loop.splay_radii": "equal_periods",
                    "fleet.initial.positions": [[0.0, -100.0], [86.3, 50.5]],
                    "fleet.initial.headings": [0.0, 2.1]})
    ds = run(cfg).dataset
    late = ds["time"].values > 350
    pe = 100 * phase_errors(ds)[:, 0]
    assert pe[late].mean() < 1.0
    r = np.hypot(ds["x"].values, ds["y"].values)[late, 0]    # distance to the center
    assert r[:, 0].mean() < r[:, 1].mean() - 1.0              # the slower: smaller circle


def test_jsbsim_flight_like_run_on_interval_rates():
    """fly7.16 on the JSBSim Aerosonde (similar conditions), shortened, ideal link, steady
    wind: the loop on interval-mean turn rates holds the 60 m circle within a few %."""
    from flowfleet.config.scenarios import load_scenario
    from flowfleet.results.flight import center_errors
    from flowfleet.runs.groundstation import run_groundstation

    ideal = {"link.latency": 0.0, "link.jitter": 0.0, "link.loss": {"kind": "none"},
             "link.stamp_missing": 0.0, "link.outages": []}
    cfg = load_scenario("fly7.16").with_values({
        **ideal, "flow": {"kind": "uniform", "value": [0.57, 1.39]},
        "aircraft.turbulence": None, "simulation.t_final": 120.0})
    assert cfg.groundstation.loop.pid.measurement == "interval"
    ds = run_groundstation(cfg)
    t = ds["time"].values
    err = 100 * center_errors(ds)[t > 60, 0, 0] / 60.0
    assert ds.attrs["plant"] == "jsbsim"
    assert np.nanmean(err) < 8.0


@pytest.mark.parametrize("path, value", [("loop.pid.measurement", "kalman"),
                                         ("loop.phase_at", "now"),
                                         ("loop.splay_radii", 2.0)])
def test_scenario_keys_refused_with_their_field(path, value):
    with pytest.raises(ConfigError) as info:
        scenario({path: value})
    assert info.value.field == path and info.value.exit_code == 2


def test_auto_measurement_is_interval_in_simulation_and_sample_over_mavlink():
    from flowfleet.config.scenarios import load_scenario
    from flowfleet.runs.fly import with_mavlink_measurement

    cfg = load_scenario("hil7.9").with_values({"simulation.t_final": 10.0})
    assert cfg.loop.pid.measurement == "auto"          # an override keeps the default
    assert cfg.loop.pid.build().measurement == "interval"
    flown = with_mavlink_measurement(cfg)
    assert flown.loop.pid.build().measurement == "sample"
    chosen = cfg.with_values({"loop.pid.measurement": "interval"})
    assert with_mavlink_measurement(chosen).loop.pid.build().measurement == "interval"
