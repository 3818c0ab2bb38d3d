"""Chapter 7 aircraft math: SI model (7.1)-(7.5), bank <-> turn rate (7.6)-(7.7),
bank feasibility (7.10)-(7.11) and the turn-rate PID (7.8)-(7.9)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from flowfleet.aircraft import (
    PIDGains,
    TurnRatePID,
    bank_feasibility_report,
    bank_from_turn_rate,
    check_bank_feasible,
    commanded_bank,
    ground_speed,
    ground_speed_from_course,
    ground_speed_from_heading,
    ground_speed_quadratic,
    ground_velocity,
    heading_from_course,
    max_required_bank,
    max_required_turn_rate,
    min_radius_for_bank,
    packet_interval,
    smoothed_error,
    turn_rate_from_bank,
    turn_rate_from_steering,
    wind_from_velocities,
)
from flowfleet.core.errors import ConfigError, FeasibilityError
from flowfleet.groundstation.plants import GRAVITY
from flowfleet.models.kinematics import flow_relative_turn_rate

RNG = np.random.default_rng(7)


def _states(n=200):
    theta = RNG.uniform(-np.pi, np.pi, n)
    v0 = RNG.uniform(10.0, 25.0, n)            # one airspeed per vehicle (m/s)
    wind = RNG.uniform(0, 0.9, n) * v0 * np.exp(1j * RNG.uniform(-np.pi, np.pi, n))
    return theta, v0, wind


def test_ground_speed_forms_agree():
    theta, v0, wind = _states()
    rdot = ground_velocity(theta, wind, v0)                      # (7.1)
    s, gamma = np.abs(rdot), np.angle(rdot)
    np.testing.assert_allclose(ground_speed_from_heading(theta, wind, v0), s, rtol=1e-12)  # (7.2)
    np.testing.assert_allclose(ground_speed_quadratic(s, gamma, wind, v0), 0.0,
                               atol=1e-9 * np.max(v0) ** 2)       # (7.3)
    np.testing.assert_allclose(ground_speed_from_course(gamma, wind, v0), s, rtol=1e-12)  # (7.4)
    np.testing.assert_allclose(ground_speed(gamma, wind, v0), s, rtol=1e-12)              # (7.5)
    np.testing.assert_allclose(np.exp(1j * heading_from_course(gamma, wind, v0)),
                               np.exp(1j * theta), atol=1e-10)
    np.testing.assert_allclose(wind_from_velocities(rdot, theta, v0), wind, atol=1e-12)


def test_si_model_scales_from_the_unit_speed_model():
    # (7.5) is (2.15) in units of v0: s(gamma, f, v0) = v0 s(gamma, f / v0, 1)
    _, v0, wind = _states()
    gamma = RNG.uniform(-np.pi, np.pi, v0.size)
    np.testing.assert_allclose(ground_speed(gamma, wind, v0),
                               v0 * ground_speed(gamma, wind / v0, 1.0), rtol=1e-12)


def test_turn_rate_from_steering_in_steady_wind_is_2_16():
    theta, v0, wind = _states()
    rdot = ground_velocity(theta, wind, v0)
    s, e = np.abs(rdot), rdot / np.abs(rdot)
    nu = RNG.normal(0, 0.2, v0.size)
    eta, xi, gamma = np.abs(wind), np.angle(wind), np.angle(rdot)
    expected = nu * s / (s - eta * np.cos(gamma - xi))           # (2.16) with constant wind
    np.testing.assert_allclose(turn_rate_from_steering(nu, e, s, wind), expected, rtol=1e-10)
    np.testing.assert_allclose(turn_rate_from_steering(nu, e, s, wind, 0.3j),
                               flow_relative_turn_rate(nu, e, s, wind, 0.3j), rtol=1e-12)


def test_coordinated_turn_7_6_and_its_inverse_7_7():
    bank = np.radians(np.arange(-40, 41, 5.0))
    u = turn_rate_from_bank(bank, 14.0)
    np.testing.assert_allclose(bank_from_turn_rate(u, 14.0), bank, atol=1e-14)
    assert turn_rate_from_bank(math.radians(30), 14.0) == pytest.approx(
        GRAVITY * math.tan(math.radians(30)) / 14.0)
    assert turn_rate_from_bank(math.radians(30), 14.0) == pytest.approx(0.40442, abs=1e-5)
    assert np.all(np.sign(u) == np.sign(bank))       # bank > 0 turns counter-clockwise


def test_max_required_turn_rate_7_10_is_the_maximum_along_the_circle():
    # On the circle nu = omega0 s (Theorem 4's set); u along it from (2.11), steady wind
    v0, eta, radius = 14.0, 5.0, 150.0
    gamma = np.linspace(-np.pi, np.pi, 20001)
    e = np.exp(1j * gamma)
    s = ground_speed(gamma, eta, v0)
    u = turn_rate_from_steering(s / radius, e, s, eta)
    assert np.max(u) == pytest.approx(float(max_required_turn_rate(radius, v0, eta)), rel=1e-8)
    assert gamma[np.argmax(u)] == pytest.approx(0.0, abs=1e-3)  # flying downwind
    assert max_required_turn_rate(radius, v0, eta) == pytest.approx(19.0**2 / (14.0 * 150.0))


def test_fig_7_5_banks_for_50_100_150_m_circles():
    """Fig. 7.5: v0 = 14 m/s, eta = 5 m/s; phi_max = arctan(361 / (g R))."""
    radii = np.array([50.0, 100.0, 150.0])
    banks = np.degrees(max_required_bank(radii, 14.0, 5.0))
    np.testing.assert_allclose(banks, [36.36, 20.21, 13.79], atol=0.005)
    np.testing.assert_allclose(banks, np.degrees(np.arctan(361.0 / (GRAVITY * radii))),
                               rtol=1e-12)
    # (7.11) is (7.10) substituted into (7.7)
    np.testing.assert_allclose(
        max_required_bank(radii, 14.0, 5.0),
        bank_from_turn_rate(max_required_turn_rate(radii, 14.0, 5.0), 14.0), rtol=1e-12)
    # the curve of Fig. 7.5 inverts (7.11)
    np.testing.assert_allclose(min_radius_for_bank(np.radians(banks), 14.0, 5.0), radii,
                               rtol=1e-3)
    assert min_radius_for_bank(math.radians(30), 14.0, 5.0) == pytest.approx(
        361.0 / (GRAVITY * math.tan(math.radians(30))))


def test_check_bank_feasible_and_refusals():
    need = check_bank_feasible(150.0, 14.0, 5.0, math.radians(30))
    assert math.degrees(need) == pytest.approx(13.79, abs=0.01)
    with pytest.raises(FeasibilityError) as info:
        check_bank_feasible(50.0, 14.0, 5.0, math.radians(30),
                            fields={"radius": "control.radius", "bank_max": "loop.bank_max_deg"},
                            who="aircraft 1")
    msg = str(info.value)
    assert info.value.field == "control.radius"
    assert "(7.11)" in msg and "36.36" in msg and "aircraft 1" in msg
    assert "radius > 63.7" in msg and "loop.bank_max_deg" in msg
    bad = [(150.0, 14.0, 14.0, 0.5, "wind"), (150.0, -3.0, 1.0, 0.5, "airspeed"),
           (150.0, 14.0, 5.0, math.pi / 2, "bank_max"), (math.nan, 14.0, 5.0, 0.5, "radius"),
           (150.0, 14.0, math.inf, 0.5, "wind"), (0.0, 14.0, 5.0, 0.5, "radius")]
    for radius, v0, eta, phi, field in bad:
        with pytest.raises(ConfigError) as info:
            check_bank_feasible(radius, v0, eta, phi)
        assert info.value.field == field


def test_bank_feasibility_report():
    rep = bank_feasibility_report(14.0, 5.0, radius=150.0, bank_max=math.radians(30))
    assert rep["feasible"] is True
    assert rep["required_bank_deg"] == pytest.approx(13.79, abs=0.01)
    assert rep["smallest_radius"] == pytest.approx(63.76, abs=0.01)
    assert rep["required_turn_rate"] == pytest.approx(361.0 / (14 * 150))
    rep = bank_feasibility_report(14.0, 5.0, radius=50.0, bank_max=math.radians(30))
    assert rep["feasible"] is False


# --------------------------------------------------------------------------- PID (7.8)-(7.9)


def test_smoothing_and_pid_formulas():
    assert smoothed_error(1.0, 3.0, 0.25) == pytest.approx(0.25 * 3 + 0.75 * 1)
    g = PIDGains()
    assert (g.K_P, g.K_D, g.K_I) == (0.2, 0.2, 1.0)        # the HIL gains of §7.2
    assert commanded_bank(0.1, 0.02) == pytest.approx(0.12)


def test_packet_interval_falls_back_on_bad_stamps():
    dt, fb = packet_interval([1.3, np.nan, 0.9, 9.0, 2.0], [1.0, 1.0, 1.0, 1.0, 1.7],
                             [5.4, 5.4, 5.4, 5.4, 5.4], [5.0, 5.0, 5.0, 5.0, 5.0], 1.0)
    np.testing.assert_allclose(dt, [0.3, 0.4, 0.4, 0.4, 0.3])
    assert fb.tolist() == [False, True, True, True, False]


def _drive(pid, z_of_t, stamps, recv, times=None):
    """Feed packets stamped ``stamps``, received at ``recv``, with errors z(times)."""
    times = stamps if times is None else times
    out = None
    for k in range(len(stamps)):
        out = pid.update(z_of_t(times[k]), stamps[k], recv[k], np.ones(pid.n, bool))
    return out


def test_pid_proportional_integral_derivative_on_known_errors():
    n = 3
    # exact stamps every 1/3 s, receive times jittered: the stamps are used, not the jitter
    stamps = np.arange(0, 31) / 3.0
    recv = stamps + RNG.uniform(0.0, 0.1, stamps.size)
    st = np.repeat(stamps[:, None], n, axis=1)
    rc = np.repeat(recv[:, None], n, axis=1)
    a = np.array([0.0, 0.01, -0.02])
    # z = a t: derivative a, integral (rectangle rule on the packet grid) a sum(t_k dt)
    pid = TurnRatePID(n, PIDGains(K_P=0.0, K_D=1.0, K_I=0.0, alpha=0.5, derivative="printed"))
    out = _drive(pid, lambda t: a * t, st, rc)
    np.testing.assert_allclose(out, a, rtol=1e-9, atol=1e-15)
    assert pid.stamp_fallbacks.sum() == 0
    pid = TurnRatePID(n, PIDGains(K_P=0.0, K_D=0.0, K_I=1.0))
    out = _drive(pid, lambda t: np.full(n, 0.05), st, rc)
    np.testing.assert_allclose(out, 0.05 * 10.0, rtol=1e-9)  # int of 0.05 over 10 s
    pid = TurnRatePID(n, PIDGains(K_P=0.2, K_D=0.0, K_I=0.0))
    out = _drive(pid, lambda t: np.array([0.1, -0.2, 0.3]), st, rc)
    np.testing.assert_allclose(out, [0.02, -0.04, 0.06])


def test_pid_exponential_smoothing_derivative_of_a_ramp():
    # recursive smoothing of z = a t lags by a dt alpha/(1-alpha) but has slope a
    stamps = np.arange(0, 200) * 0.25
    pid = TurnRatePID(1, PIDGains(K_P=0.0, K_D=1.0, K_I=0.0, alpha=0.8, smoothing="exponential",
                                  derivative="printed"))
    out = _drive(pid, lambda t: np.array([0.03 * t]), stamps[:, None], stamps[:, None])
    assert out[0] == pytest.approx(0.03, rel=1e-6)


def test_pid_missing_and_backward_stamps_fall_back_and_are_counted():
    stamps = np.arange(0, 10) / 3.0
    bad = stamps.copy()
    bad[3] = np.nan          # unpopulated stamp
    bad[6] = bad[5] - 2.0    # goes backwards: this packet and the next one fall back
    pid = TurnRatePID(1, PIDGains(K_P=0.0, K_D=1.0, K_I=0.0, derivative="printed"))
    out = _drive(pid, lambda t: np.array([0.02 * t]), bad[:, None], stamps[:, None],
                 stamps[:, None])
    assert pid.stamp_fallbacks.tolist() == [4]     # packets 3, 4 (after NaN), 6 and 7
    assert out[0] == pytest.approx(0.02)           # receive times still give the right rate


def test_filtered_derivative_on_the_measurement():
    # u~ = a t measured on irregular stamps: the filtered derivative of u~ tends to a, so
    # phi_P = -K_D a; the law's u stepping (z jumps, u~ smooth) does not kick the bank
    rng = np.random.default_rng(5)
    stamps = np.cumsum(rng.uniform(0.25, 0.45, 120))
    a = 0.01
    pid = TurnRatePID(1, PIDGains(K_P=0.0, K_D=0.5, K_I=0.0, derivative_time=1.0))
    for k, t in enumerate(stamps):
        z = np.array([0.3 if k > 60 else 0.0])              # a step of the desired rate
        out = pid.update(z, [t], [t], [True], measured=[a * t])
    assert out[0] == pytest.approx(-0.5 * a, rel=1e-6)
    # alternating measurements (content at the sampling rate): gain at most K_D / tau_d
    pid = TurnRatePID(1, PIDGains(K_P=0.0, K_D=1.0, K_I=0.0, derivative_time=2.0))
    peak = 0.0
    for k in range(200):
        y = 0.01 * (-1) ** k
        peak = max(peak, abs(pid.update([0.0], [k / 3], [k / 3], [True], measured=[y])[0]))
    assert peak <= 0.02 / 2.0 + 1e-12          # |step| 0.02 through gain 1 / tau_d
    # the printed form differentiates the same content with gain 1 / dt
    printed = TurnRatePID(1, PIDGains(K_P=0.0, K_D=1.0, K_I=0.0, derivative="printed",
                                      alpha=0.0))
    for k in range(20):
        out = printed.update([-0.01 * (-1) ** k], [k / 3], [k / 3], [True])
    assert abs(out[0]) == pytest.approx(0.02 * 3.0)


def test_filtered_derivative_time_defaults_to_the_derivative_time():
    assert PIDGains().tau_d == pytest.approx(1.0)              # K_D / K_P = 0.2 / 0.2
    assert PIDGains(K_P=0.4, K_D=0.2).tau_d == pytest.approx(0.5)
    assert PIDGains(derivative_time=0.7).tau_d == 0.7
    with pytest.raises(ConfigError, match="derivative"):
        PIDGains(derivative="kalman")


def test_pid_holds_between_packets_freezes_and_resets():
    pid = TurnRatePID(2, PIDGains(K_P=0.0, K_D=0.0, K_I=1.0))
    pid.update([0.1, 0.1], [0.0, 0.0], [0.0, 0.0], [True, True])
    pid.update([0.1, 0.1], [1.0, 1.0], [1.0, 1.0], [True, True], freeze_integral=[False, True])
    np.testing.assert_allclose(pid.output, [0.1, 0.0])
    held = pid.update([5.0, 5.0], [2.0, 2.0], [2.0, 2.0], [False, False])
    np.testing.assert_allclose(held, [0.1, 0.0])        # no new packet: output held
    pid.reset([True, False])
    assert pid.output[0] == 0.0 and pid.integral[0] == 0.0
    out = pid.update([0.1, 0.1], [3.0, 3.0], [3.0, 3.0], [True, True])
    # vehicle 0 restarts without history; vehicle 1 integrates the 2 s since its last packet
    np.testing.assert_allclose(out, [0.0, 0.2])


def test_pid_gains_refused():
    for kwargs, field in [({"K_P": -1.0}, "K_P"), ({"alpha": 1.0}, "alpha"),
                          ({"K_I": math.nan}, "K_I"), ({"smoothing": "kalman"}, "smoothing")]:
        with pytest.raises(ConfigError) as info:
            PIDGains(**kwargs)
        assert info.value.field == field
