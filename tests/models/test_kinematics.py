"""Property tests of the planar particle model in a flowfield (dissertation ch. 2).

Equations: (2.1) r_dot = v0 e^{i theta} + f, (2.2) saturation, (2.5)-(2.7) heading <->
course, (2.9) inertial steering nu from u, (2.11) u from nu, (2.15) inertial speed,
(2.16) the closed form of (2.11) for a uniform flow eta e^{i xi}.
"""

from __future__ import annotations

import math
import re

import numpy as np
import pytest
from hypothesis import assume, given, settings
from hypothesis import strategies as st

from flowfleet.core.errors import FlowSpeedError
from flowfleet.engines.simulation import SimulationSettings, VehicleModel, simulate
from flowfleet.laws import CircularController
from flowfleet.models.flows import PeriodicFlow, TimeVaryingUniformFlow, UniformFlow
from flowfleet.models.graphs import AllToAll
from flowfleet.models.kinematics import (
    check_moderate_flow,
    course_from_heading,
    flow_relative_turn_rate,
    flow_time_derivative,
    heading_from_course,
    inertial_speed,
    inertial_turn_rate,
    inertial_velocity,
    inner,
    saturate,
)

TWO_PI = 2.0 * math.pi

angles = st.floats(-10.0, 10.0, allow_nan=False)
speeds = st.floats(0.5, 2.0, allow_nan=False)
fractions = st.floats(0.0, 0.95, allow_nan=False)  # |f| / v0 (moderate flow)
rates = st.floats(-5.0, 5.0, allow_nan=False)


def _angle_diff(a, b):
    """Signed difference a - b wrapped to (-pi, pi]."""
    return np.angle(np.exp(1j * (np.asarray(a) - np.asarray(b))))


def _state(theta, v0, frac, phi):
    """Flow f (|f| = frac v0), course direction e, speed s and course gamma for a heading."""
    f = frac * v0 * np.exp(1j * phi)
    rdot = inertial_velocity(theta, f, v0)
    gamma = course_from_heading(theta, f, v0)
    s = inertial_speed(gamma, f, v0)
    return f, rdot, np.exp(1j * gamma), s, gamma


# --------------------------------------------------------------------------- inner product


@given(
    st.complex_numbers(max_magnitude=10, allow_nan=False, allow_infinity=False),
    st.complex_numbers(max_magnitude=10, allow_nan=False, allow_infinity=False),
)
def test_inner_is_real_part_of_conj_product(x, y):
    assert inner(x, y) == pytest.approx((np.conj(x) * y).real, abs=1e-12)
    assert inner(x, y) == pytest.approx(inner(y, x), abs=1e-12)


# --------------------------------------------------------------------------- (2.15), (2.5)-(2.7)


@given(angles, speeds, fractions, angles)
def test_inertial_speed_equals_norm_of_inertial_velocity(theta, v0, frac, phi):
    """|v0 e^{i theta} + f| = s(gamma, f) of (2.15) (with v0 as in (7.5))."""
    f, rdot, _, s, _ = _state(theta, v0, frac, phi)
    assert s == pytest.approx(abs(rdot), rel=1e-10, abs=1e-12)
    assert s > 0.0
    # s is bounded by v0 +- |f| (forward motion, below (2.4))
    assert v0 - abs(f) - 1e-12 <= s <= v0 + abs(f) + 1e-12


@given(angles, speeds, fractions, angles)
def test_heading_course_round_trip(theta, v0, frac, phi):
    """heading_from_course(course_from_heading(theta)) == theta (mod 2 pi), (2.5)-(2.7)."""
    f, _, _, _, gamma = _state(theta, v0, frac, phi)
    back = heading_from_course(gamma, f, v0)
    assert abs(_angle_diff(back, theta)) < 1e-9


@given(angles, speeds, fractions, angles)
def test_heading_satisfies_2_5_and_2_6(gamma, v0, frac, phi):
    """v0 sin(theta) = s sin(gamma) - <f, i>, v0 cos(theta) = s cos(gamma) - <f, 1>."""
    f = frac * v0 * np.exp(1j * phi)
    s = inertial_speed(gamma, f, v0)
    theta = heading_from_course(gamma, f, v0)
    assert v0 * math.sin(theta) == pytest.approx(s * math.sin(gamma) - inner(f, 1j), abs=1e-10)
    assert v0 * math.cos(theta) == pytest.approx(s * math.cos(gamma) - inner(f, 1.0), abs=1e-10)
    # and the course of that heading is gamma again (2.7)
    assert abs(_angle_diff(course_from_heading(theta, f, v0), gamma)) < 1e-9


def test_kinematics_vectorized_over_arrays():
    rng = np.random.default_rng(0)
    theta = rng.uniform(-np.pi, np.pi, (3, 7))
    f = 0.8 * rng.uniform(size=(3, 7)) * np.exp(1j * rng.uniform(0, TWO_PI, (3, 7)))
    gamma = course_from_heading(theta, f)
    s = inertial_speed(gamma, f)
    assert gamma.shape == s.shape == (3, 7)
    for idx in np.ndindex(3, 7):
        assert s[idx] == pytest.approx(float(inertial_speed(gamma[idx], f[idx])), rel=1e-14)
    np.testing.assert_allclose(s, np.abs(inertial_velocity(theta, f)), rtol=1e-12)


# --------------------------------------------------------------------------- (2.9) <-> (2.11)


@given(
    angles,
    speeds,
    fractions,
    angles,
    rates,
    st.complex_numbers(max_magnitude=3, allow_nan=False, allow_infinity=False),
)
def test_turn_rate_round_trip(theta, v0, frac, phi, u, fdot):
    """u -> nu (2.9) -> u (2.11) and nu -> u -> nu give back the input."""
    f, _, e, s, _ = _state(theta, v0, frac, phi)
    nu = inertial_turn_rate(u, e, s, f, fdot)
    assert flow_relative_turn_rate(nu, e, s, f, fdot) == pytest.approx(u, rel=1e-9, abs=1e-9)
    u2 = flow_relative_turn_rate(u, e, s, f, fdot)  # now read u as a nu
    assert inertial_turn_rate(u2, e, s, f, fdot) == pytest.approx(u, rel=1e-9, abs=1e-9)


@given(angles, speeds, fractions, angles)
def test_denominator_of_2_11_positive(theta, v0, frac, phi):
    """s - <e^{i gamma}, f> >= s - |f| > 0 whenever |f| < v0 (below (2.11))."""
    f, _, e, s, _ = _state(theta, v0, frac, phi)
    den = s - inner(e, f)
    assert den >= s - abs(f) - 1e-12
    assert den > 0.0
    # with fdot = 0 the factor u/nu is s/den > 0: turning has the same sign in both frames
    assert flow_relative_turn_rate(1.0, e, s, f, 0j) == pytest.approx(s / den, rel=1e-12)


@settings(max_examples=60, deadline=None)
@given(
    theta0=angles,
    v0=speeds,
    frac=fractions,
    xi0=angles,
    u=st.floats(-2.0, 2.0),
    omega_flow=st.floats(-3.0, 3.0),
    t=st.floats(0.0, 5.0),
)
def test_2_9_matches_finite_difference_of_course(theta0, v0, frac, xi0, u, omega_flow, t):
    """gamma = arg(v0 e^{i theta(t)} + f(t)) with theta_dot = u, f(t) = eta e^{i(Omega t + xi0)}:
    d gamma/dt by central differences equals nu of (2.9) with f_dot = i Omega f."""
    eta = frac * v0

    def flow(tt):
        return eta * np.exp(1j * (omega_flow * tt + xi0))

    def gamma(tt):
        return np.angle(v0 * np.exp(1j * (theta0 + u * tt)) + flow(tt))

    h = 1e-5
    fd = _angle_diff(gamma(t + h), gamma(t - h)) / (2 * h)
    f = flow(t)
    rdot = v0 * np.exp(1j * (theta0 + u * t)) + f
    s = abs(rdot)
    e = rdot / s
    nu = inertial_turn_rate(u, e, s, f, 1j * omega_flow * f)
    assert fd == pytest.approx(nu, rel=1e-5, abs=1e-5)


def test_2_9_matches_finite_difference_in_nonuniform_flow():
    """Same check along a straight-heading path in the Fig. 3.1 flow, f_dot from (2.10)."""
    flow = PeriodicFlow(0.6, 10.0, 1.0, 10.0)
    v0, theta0, u = 1.0, 0.4, 0.8
    # integrate r_dot = v0 e^{i theta} + f(r, t) with a small RK4 step around t = 1
    dt = 1e-4

    def rhs(tt, r):
        return v0 * np.exp(1j * (theta0 + u * tt)) + flow.velocity(r, tt)

    r, tt = 0.3 + 0.2j, 0.0
    path = {}
    for _ in range(10001):
        path[round(tt / dt)] = r
        k1 = rhs(tt, r)
        k2 = rhs(tt + dt / 2, r + dt / 2 * k1)
        k3 = rhs(tt + dt / 2, r + dt / 2 * k2)
        k4 = rhs(tt + dt, r + dt * k3)
        r = r + dt / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
        tt += dt

    def gamma(i):
        return np.angle(rhs(i * dt, path[i]))

    for i in (2000, 5000, 9000):
        fd = _angle_diff(gamma(i + 1), gamma(i - 1)) / (2 * dt)
        t_i, r_i = i * dt, path[i]
        sample = flow.evaluate(np.array(r_i), t_i)
        rdot = v0 * np.exp(1j * (theta0 + u * t_i)) + sample.f
        fdot = flow_time_derivative(sample.dfdx, sample.dfdy, sample.dfdt, rdot)
        s = abs(rdot)
        nu = inertial_turn_rate(u, rdot / s, s, sample.f, fdot)
        assert fd == pytest.approx(float(nu), rel=1e-4, abs=1e-4)


@given(angles, fractions, angles, st.floats(-2, 2), st.floats(-1, 1), st.floats(-3, 3))
def test_2_11_equals_closed_form_2_16(gamma, eta, xi, nu, eta_dot, xi_dot):
    """For f = eta e^{i xi}, f_dot = (eta_dot + i eta xi_dot) e^{i xi}, (2.11) is (2.16)."""
    f = eta * np.exp(1j * xi)
    fdot = (eta_dot + 1j * eta * xi_dot) * np.exp(1j * xi)
    s = inertial_speed(gamma, f)
    d = gamma - xi
    printed = (nu * s + eta_dot * math.sin(d) - eta * xi_dot * math.cos(d)) / (
        s - eta * math.cos(d)
    )
    u = flow_relative_turn_rate(nu, np.exp(1j * gamma), s, f, fdot)
    assert u == pytest.approx(printed, rel=1e-10, abs=1e-10)


@given(angles, st.floats(-0.95, 0.95))
def test_steady_flow_turn_rate_3_35_and_3_37(gamma, beta):
    """Steady real flow beta: u = nu/(1 - beta cos(gamma)/s) (3.35), and on the circle
    nu = omega0 s: u = omega0 s^2 / sqrt(1 - beta^2 sin^2 gamma) (3.37), <= |omega0|(1+|beta|)^2."""
    omega0 = 0.1
    s = inertial_speed(gamma, beta)
    nu = omega0 * s
    u = flow_relative_turn_rate(nu, np.exp(1j * gamma), s, beta, 0j)
    assert u == pytest.approx(nu / (1 - beta * math.cos(gamma) / s), rel=1e-10)
    assert u == pytest.approx(
        omega0 * s**2 / math.sqrt(1 - beta**2 * math.sin(gamma) ** 2), rel=1e-10
    )
    assert u <= omega0 * (1 + abs(beta)) ** 2 * (1 + 1e-12)


# --------------------------------------------------------------------------- (2.10)


def test_flow_time_derivative_matches_finite_difference_along_path():
    flow = PeriodicFlow(0.6, 10.0, 1.0, 10.0)
    r, t, rdot = 0.37 - 0.81j, 0.23, 0.6 + 0.9j
    sample = flow.evaluate(np.array(r), t)
    fdot = flow_time_derivative(sample.dfdx, sample.dfdy, sample.dfdt, rdot)
    h = 1e-6
    fd = (
        flow.velocity(np.array(r + h * rdot), t + h) - flow.velocity(np.array(r - h * rdot), t - h)
    ) / (2 * h)
    assert abs(complex(fdot) - complex(fd)) < 1e-6


# --------------------------------------------------------------------------- (2.2)


@given(st.floats(-100, 100), st.floats(0.01, 10))
def test_saturate(u, u_max):
    out = float(saturate(u, u_max))
    if u < -u_max:
        assert out == -u_max
    elif u > u_max:
        assert out == u_max
    else:
        assert out == u
    assert abs(out) <= u_max


def test_saturate_infinite_bound_is_identity_and_vectorized():
    u = np.array([-1e9, -0.3, 0.0, 2.5, 1e9])
    np.testing.assert_array_equal(saturate(u, math.inf), u)
    np.testing.assert_array_equal(saturate(u, 1.0), [-1.0, -0.3, 0.0, 1.0, 1.0])
    # per-vehicle bounds broadcast
    np.testing.assert_array_equal(saturate(u, [1, 1, 1, 2, 3]), [-1.0, -0.3, 0.0, 2.0, 3.0])


# --------------------------------------------------------------------------- |f| < v0


def test_check_moderate_flow_message_names_time_place_and_speed():
    f = np.array([[0.1, 0.2j], [1.25 + 0j, 0.3]])
    r = np.array([[0.0, 1.0], [3.25 - 1.5j, 7.0]])
    with pytest.raises(FlowSpeedError) as info:
        check_moderate_flow(f, 1.0, 12.5, r)
    msg = str(info.value)
    assert "t = 12.5" in msg
    assert "(3.25, -1.5)" in msg
    assert re.search(r"\|f\| = 1\.25\b", msg)
    assert "v0 = 1" in msg
    assert "(1, 0)" in msg  # index of the worst vehicle


def test_check_moderate_flow_equal_speed_and_v0_scaling():
    # |f| == v0 is refused (strict inequality below (2.4)), v0 != 1 honoured
    with pytest.raises(FlowSpeedError, match=r"\|f\| = 2 >= v0 = 2"):
        check_moderate_flow(np.array([2.0j]), 2.0, 0.0)
    assert check_moderate_flow(np.array([1.99j, -1.5]), 2.0, 0.0) is None


@given(st.lists(st.tuples(fractions, angles), min_size=1, max_size=8), speeds, st.floats(0, 1e4))
def test_check_moderate_flow_passes_below_v0(parts, v0, t):
    f = np.array([frac * v0 * np.exp(1j * phi) for frac, phi in parts])
    assume(np.all(np.abs(f) < v0))
    assert check_moderate_flow(f, v0, t, np.zeros_like(f)) is None


def test_check_moderate_flow_refuses_nan():
    with pytest.raises(FlowSpeedError, match="NaN"):
        check_moderate_flow(np.array([0.1, np.nan]), 1.0, 3.0)


def test_simulation_stops_when_flow_reaches_vehicle_speed():
    """The Fig. 3.1 flow with the printed A = 0.75 reaches |f| = 1.06 > 1: the run must stop
    with a FlowSpeedError naming the place (the flow is nonuniform)."""
    flow = PeriodicFlow(0.75, 10.0, 1.0, 10.0)
    ctrl = CircularController(0.5, 0.5, AllToAll(3))
    model = VehicleModel(flow, ctrl)
    rng = np.random.default_rng(1)
    r0 = rng.uniform(-2, 2, (1, 3)) + 1j * rng.uniform(-2, 2, (1, 3))
    with pytest.raises(FlowSpeedError, match=r"at t = .* at r = \("):
        simulate(model, r0, np.zeros((1, 3)), SimulationSettings(40.0, 0.002, 0.1))


def test_simulation_stops_when_uniform_flow_speeds_up_to_v0():
    """eta(t) = 0.6 + 0.5 sin t reaches 1 at t = asin(0.8) = 0.927: the error names that time."""
    flow = TimeVaryingUniformFlow(0.6, eta_amp=0.5, eta_freq=1.0)
    model = VehicleModel(flow, CircularController(0.5, 0.5, AllToAll(2)))
    with pytest.raises(FlowSpeedError) as info:
        simulate(model, np.array([[0, 1j]]), np.zeros((1, 2)), SimulationSettings(5, 0.01, 0.1))
    t = float(re.search(r"at t = ([0-9.eE+-]+)", str(info.value)).group(1))
    assert math.asin(0.8) <= t <= math.asin(0.8) + 0.011


def test_simulation_accepts_moderate_uniform_flow():
    model = VehicleModel(UniformFlow(0.9), CircularController(0.5, 0.5, AllToAll(2)))
    traj = simulate(model, np.array([[0, 1j]]), np.zeros((1, 2)), SimulationSettings(1, 0.1, 0.5))
    assert np.all(np.isfinite(traj.r))
