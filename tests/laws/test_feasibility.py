"""Tests of flowfleet.laws.feasibility: turn-rate feasibility (§3.2) and Lemma 1 (§3.1.3)."""

from __future__ import annotations

import itertools
import json
import math

import numpy as np
import pytest
from hypothesis import assume, given, settings
from hypothesis import strategies as st
from scipy.optimize import brentq

from flowfleet.core.errors import ConfigError, FeasibilityError
from flowfleet.laws import feasibility as fz
from flowfleet.laws.circle_inputs import check_direction
from flowfleet.models.kinematics import flow_relative_turn_rate, inertial_speed, inertial_turn_rate

FAST = settings(max_examples=60, deadline=None)


# ---------------------------------------------------------------------------
# helpers: formulas exactly as printed in the dissertation (v0 = 1)
# ---------------------------------------------------------------------------


def printed_347(omega0: float, eta0: float, Omega: float) -> float:
    """(3.47) as printed."""
    w, a, W = abs(omega0), abs(eta0), abs(Omega)
    if 2 * w > W:
        return w * (1 + a) ** 2 - a * W
    return w * (1 - a) ** 2 + a * W


def printed_348(omega0: float, eta0: float, Omega: float) -> float:
    """(3.48) as printed."""
    w, a, W = abs(omega0), abs(eta0), abs(Omega)
    return w * (1 + a) if 2 * w > W else w * (1 - a)


def printed_315(omega0: float, eta0: float, Omega: float) -> bool:
    """(3.15) as printed."""
    sg = math.copysign(1.0, omega0)
    a = abs(eta0)
    return abs(omega0) > sg * Omega / (1 - a) or abs(omega0) < sg * Omega / (1 + a)


def rotating_flow_state(gamma_prime, t, eta0, Omega, v0):
    """Course direction, flow and its rate for f(t) = eta0 e^{i Omega t} (df/dt = i Omega f)."""
    gamma = np.asarray(gamma_prime) + Omega * t
    e = np.exp(1j * gamma)
    f = eta0 * np.exp(1j * Omega * t) * np.ones_like(e)
    fdot = 1j * Omega * f
    s = inertial_speed(gamma, f, v0)
    return e, s, f, fdot


def dense_max_abs(u_fun, n=20001, offset=0.0123):
    g = offset + np.linspace(0.0, 2 * np.pi, n, endpoint=False)
    return float(np.max(np.abs(u_fun(g))))


# ---------------------------------------------------------------------------
# printed numerical values
# ---------------------------------------------------------------------------


def test_smallest_radius_fig34b_is_30_625():
    r = fz.smallest_feasible_radius(0.1, 0.75)
    assert r == pytest.approx(30.625, rel=1e-14)
    assert round(r, 1) == 30.6  # printed value, Fig. 3.4(b)


def test_printed_radius_30_6_slightly_violates_strict_340():
    # 1/30.6 needs u = 0.10008 > 0.1: the printed radius itself is infeasible.
    need = fz.max_turn_rate_steady(1 / 30.6, 0.75)
    assert need == pytest.approx(0.1000817, abs=1e-7)
    assert need > 0.1
    assert not fz.theorem4_condition(1 / 30.6, 0.75, 0.1)
    assert fz.theorem4_condition(1 / 30.63, 0.75, 0.1)


def test_radius_10_in_beta_075_fig33b_fig34a():
    need = fz.max_turn_rate_steady(0.1, 0.75)
    assert need == pytest.approx(0.1 * 1.75**2, rel=1e-14)
    assert need == pytest.approx(0.30625, rel=1e-14)
    # text: u_max = 0.1 makes radius 10 infeasible (Fig. 3.4(a)) ...
    assert not fz.theorem4_condition(0.1, 0.75, 0.1)
    # ... but the caption's u_max = 0.35 would make it feasible (caption/text contradiction),
    assert fz.theorem4_condition(0.1, 0.75, 0.35)
    # and with u_max = 0.35 the smallest radius would be 8.75, not 30.6.
    assert fz.smallest_feasible_radius(0.35, 0.75) == pytest.approx(8.75)


def test_fig32_parameters_satisfy_lemma1():
    assert fz.lemma1_holds(0.1, 0.5, 0.01)
    assert printed_315(0.1, 0.5, 0.01)
    fz.check_lemma1(0.1, 0.5, 0.01)  # no raise


# ---------------------------------------------------------------------------
# steady flow: (3.33), (3.34), (3.37), Lemma 2
# ---------------------------------------------------------------------------


@pytest.mark.parametrize("beta", [-0.9, -0.75, -0.3, 0.0, 0.3, 0.75, 0.9])
@pytest.mark.parametrize("omega0", [-0.5, -0.1, 0.02, 0.1, 1.0])
def test_333_closed_form_matches_dense_max(beta, omega0):
    closed = fz.max_turn_rate_steady(omega0, beta)
    assert closed == pytest.approx(abs(omega0) * (1 + abs(beta)) ** 2, rel=1e-14)
    dense = dense_max_abs(lambda g: fz.required_turn_rate_steady(g, omega0, beta))
    num = fz.numeric_max_turn_rate("steady", omega0, beta=beta, offset=0.01)
    assert dense <= closed * (1 + 1e-12)
    assert dense == pytest.approx(closed, rel=1e-6)
    assert num == pytest.approx(closed, rel=1e-10)


@FAST
@given(
    beta=st.floats(-0.97, 0.97),
    omega0=st.floats(0.001, 5.0),
    sign=st.sampled_from([-1, 1]),
    v0=st.floats(0.2, 5.0),
)
def test_333_property_general_v0(beta, omega0, sign, v0):
    beta *= v0
    omega0 *= sign
    closed = fz.max_turn_rate_steady(omega0, beta, v0)
    assert closed == pytest.approx(abs(omega0) * (v0 + abs(beta)) ** 2 / v0, rel=1e-13)
    num = fz.numeric_max_turn_rate("steady", omega0, beta=beta, v0=v0, n=1024, offset=0.37)
    assert num == pytest.approx(closed, rel=1e-8)
    assert num <= closed * (1 + 1e-12)


@FAST
@given(
    beta=st.floats(-0.95, 0.95),
    omega0=st.floats(-3.0, 3.0).filter(lambda x: abs(x) > 1e-3),
    v0=st.floats(0.3, 3.0),
)
def test_337_matches_kinematics_211(beta, omega0, v0):
    beta *= v0
    g = np.linspace(0, 2 * np.pi, 97)
    e = np.exp(1j * g)
    f = np.full_like(e, beta)
    s = inertial_speed(g, f, v0)
    expected = flow_relative_turn_rate(omega0 * s, e, s, f, np.zeros_like(e))
    got = fz.required_turn_rate_steady(g, omega0, beta, v0)
    np.testing.assert_allclose(got, expected, rtol=1e-12, atol=1e-14)


def test_337_printed_v0_1():
    g = np.linspace(0, 2 * np.pi, 33)
    b, w = 0.6, 0.2
    printed = (
        w
        * (b * np.cos(g) + np.sqrt(1 - b**2 * np.sin(g) ** 2)) ** 2
        / np.sqrt(1 - b**2 * np.sin(g) ** 2)
    )
    np.testing.assert_allclose(fz.required_turn_rate_steady(g, w, b), printed, rtol=1e-14)


@pytest.mark.parametrize("beta", [-0.75, -0.2, 0.2, 0.75])
def test_lemma2_location_is_reversed_in_text(beta):
    # Text: "gamma = 0 if beta < 0 or gamma = pi if beta > 0". The maximum is with the flow.
    _, g = fz.numeric_max_turn_rate("steady", 0.1, beta=beta, offset=0.001, return_course=True)
    true_loc = 0.0 if beta > 0 else math.pi
    text_loc = 0.0 if beta < 0 else math.pi
    dist = abs(math.remainder(g - true_loc, 2 * math.pi))
    assert dist < 1e-4
    assert abs(math.remainder(g - text_loc, 2 * math.pi)) > 3.0
    assert fz.argmax_turn_rate_steady(beta) == true_loc


@pytest.mark.parametrize("beta", [-0.8, -0.1, 0.0, 0.4, 0.75])
@pytest.mark.parametrize("omega0", [-0.2, 0.05, 0.1])
@pytest.mark.parametrize("v0", [1.0, 2.5])
def test_334_nu_max_consistent_with_29(beta, omega0, v0):
    beta *= v0
    g = fz.argmax_turn_rate_steady(beta, v0)
    u = float(fz.required_turn_rate_steady(g, omega0, beta, v0))
    assert abs(u) == pytest.approx(fz.max_turn_rate_steady(omega0, beta, v0), rel=1e-13)
    e = np.exp(1j * g)
    s = inertial_speed(g, beta, v0)
    nu = float(inertial_turn_rate(u, e, s, beta, 0.0))
    nu_max = fz.max_steering_steady(omega0, beta, v0)
    assert abs(nu) == pytest.approx(nu_max, rel=1e-13)
    assert nu_max == pytest.approx(abs(omega0) * (v0 + abs(beta)), rel=1e-14)


def test_339_middle_expression_is_a_misprint():
    w, b = 0.1, 0.75
    u_max = fz.max_turn_rate_steady(w, b)
    nu_max = fz.max_steering_steady(w, b)
    assert nu_max == pytest.approx(w * 1.75)
    assert nu_max == pytest.approx(u_max / (1 + b))  # correct middle expression
    assert u_max / (1 + b) ** 2 == pytest.approx(w)  # printed one gives |omega0|
    assert abs(u_max / (1 + b) ** 2 - nu_max) > 0.05


# ---------------------------------------------------------------------------
# rotating flow: (3.47)-(3.52), Lemma 3
# ---------------------------------------------------------------------------


@FAST
@given(
    eta0=st.floats(-0.95, 0.95),
    omega0=st.floats(-3.0, 3.0).filter(lambda x: abs(x) > 1e-3),
    Omega=st.floats(-3.0, 3.0),
    t=st.floats(0.0, 100.0),
    v0=st.floats(0.3, 3.0),
)
def test_349_matches_kinematics_211(eta0, omega0, Omega, t, v0):
    eta0 *= v0
    gp = np.linspace(0, 2 * np.pi, 61)
    e, s, f, fdot = rotating_flow_state(gp, t, eta0, Omega, v0)
    expected = flow_relative_turn_rate(omega0 * s, e, s, f, fdot)
    got = fz.required_turn_rate_rotating(gp, omega0, eta0, Omega, v0)
    np.testing.assert_allclose(got, expected, rtol=1e-10, atol=1e-12)


def test_351_352_critical_values_v0_1():
    w, a, W = 0.3, 0.4, 0.05
    u = fz.required_turn_rate_rotating(np.array([0.0, np.pi]), w, a, W)
    assert u[0] == pytest.approx(w * (1 + a) ** 2 - a * W, rel=1e-14)
    assert u[1] == pytest.approx(w * (1 - a) ** 2 + a * W, rel=1e-14)


@FAST
@given(
    eta0=st.floats(-0.95, 0.95),
    omega0=st.floats(0.002, 3.0),
    Omega=st.floats(-3.0, 3.0),
    sign=st.sampled_from([-1, 1]),
    v0=st.floats(0.3, 3.0),
    offset=st.floats(0.0, 0.01),
)
def test_max_turn_rate_rotating_is_true_max_property(eta0, omega0, Omega, sign, v0, offset):
    eta0 *= v0
    omega0 *= sign
    closed = fz.max_turn_rate_rotating(omega0, eta0, Omega, v0)
    num = fz.numeric_max_turn_rate(
        "rotating", omega0, eta0=eta0, Omega=Omega, v0=v0, n=1024, offset=offset
    )
    assert num == pytest.approx(closed, rel=1e-8, abs=1e-12)
    assert num <= closed * (1 + 1e-12) + 1e-15
    # compact form (|omega0| (v0^2 + a^2) + a |2 v0 |omega0| - sgn(omega0) Omega|) / v0
    a, w = abs(eta0), abs(omega0)
    compact = (w * (v0**2 + a**2) + a * abs(2 * v0 * w - math.copysign(1, omega0) * Omega)) / v0
    assert closed == pytest.approx(compact, rel=1e-12, abs=1e-15)


def test_347_printed_vs_true_sweep():
    """(3.47) is right iff sgn(omega0) Omega >= 0; for opposite signs it is too small."""
    mags_w = [0.01, 0.05, 0.1, 0.3, 1.0]
    mags_eta = [0.0, 0.2, 0.5, 0.9]
    mags_W = [0.0, 0.004, 0.01, 0.1, 0.3, 1.0, 3.0]
    n_right = n_wrong = 0
    for w, a, W, sw, se, sW in itertools.product(
        mags_w, mags_eta, mags_W, [-1, 1], [-1, 1], [-1, 1]
    ):
        omega0, eta0, Omega = sw * w, se * a, sW * W
        g = 0.0123 + np.linspace(0.0, 2 * np.pi, 20001, endpoint=False)
        true = float(np.max(np.abs(fz.required_turn_rate_rotating(g, omega0, eta0, Omega))))
        closed = fz.max_turn_rate_rotating(omega0, eta0, Omega)
        assert true == pytest.approx(closed, rel=1e-6)
        printed = printed_347(omega0, eta0, Omega)
        if sw * Omega >= 0 or a == 0:
            assert printed == pytest.approx(closed, rel=1e-12, abs=1e-15)
            n_right += 1
        else:
            assert printed < true - 1e-9
            deficit = 2 * a * W if 2 * w > W else 4 * a * w
            assert closed - printed == pytest.approx(deficit, rel=1e-9)
            n_wrong += 1
    assert n_right > 0 and n_wrong > 0


def test_347_opposite_sign_example():
    # omega0 = 0.1, eta0 = 0.5, Omega = -0.01: printed 0.22, true 0.23 (at gamma' = 0).
    assert printed_347(0.1, 0.5, -0.01) == pytest.approx(0.22)
    assert fz.max_turn_rate_rotating(0.1, 0.5, -0.01) == pytest.approx(0.23)
    u0 = float(fz.required_turn_rate_rotating(0.0, 0.1, 0.5, -0.01))
    assert u0 == pytest.approx(0.23)
    # and printed (3.48) picks the wrong branch when 2|omega0| <= |Omega| with opposite signs
    assert printed_348(0.01, 0.5, -0.1) == pytest.approx(0.005)
    assert fz.max_steering_rotating(0.01, 0.5, -0.1) == pytest.approx(0.015)


def test_interior_critical_points_exist_but_never_give_max():
    """Lemma 3's proof lists only gamma' = 0, pi; there can be an interior critical point."""
    v0, a = 1.0, 0.5
    lo = (v0 - a) * (2 * v0 + a) / (v0 + a)
    hi = (v0 + a) * (2 * v0 - a) / (v0 - a)
    g = np.linspace(1e-6, np.pi - 1e-6, 200001)
    for omega0 in [0.1, -0.1]:
        for ratio in [lo + 0.1 * (hi - lo), 0.5 * (lo + hi), hi - 0.05 * (hi - lo)]:
            Omega = ratio * omega0
            u = fz.required_turn_rate_rotating(g, omega0, a, Omega, v0)
            du = np.diff(u)
            assert np.any(du > 0) and np.any(du < 0)  # interior extremum on (0, pi)
            k = int(np.argmin(np.sign(omega0) * u))
            assert 0 < k < g.size - 1  # it is an interior minimum of sgn(omega0) u
            true = np.max(np.abs(u))
            end = np.max(np.abs(fz.required_turn_rate_rotating([0.0, np.pi], omega0, a, Omega)))
            assert true <= end * (1 + 1e-12)
    # outside (lo, hi) u is monotone on (0, pi)
    u = fz.required_turn_rate_rotating(g, 0.1, a, 0.1 * (lo - 0.05), v0)
    assert np.all(np.diff(u) > 0) or np.all(np.diff(u) < 0)


@pytest.mark.parametrize("v0", [1.0, 0.7, 2.0])
@pytest.mark.parametrize("eta_frac", [-0.6, 0.3, 0.8])
@pytest.mark.parametrize("omega0", [-0.3, -0.02, 0.02, 0.3])
@pytest.mark.parametrize("Omega", [-0.5, -0.01, 0.0, 0.01, 0.5])
def test_348_nu_max_consistent_with_29(v0, eta_frac, omega0, Omega):
    eta0 = eta_frac * v0
    gp = fz.argmax_turn_rate_rotating(omega0, eta0, Omega, v0)
    u = float(fz.required_turn_rate_rotating(gp, omega0, eta0, Omega, v0))
    assert abs(u) == pytest.approx(fz.max_turn_rate_rotating(omega0, eta0, Omega, v0), rel=1e-12)
    e, s, f, fdot = rotating_flow_state(gp, 3.7, eta0, Omega, v0)
    nu = float(inertial_turn_rate(u, e, s, f, fdot))
    assert abs(nu) == pytest.approx(fz.max_steering_rotating(omega0, eta0, Omega, v0), rel=1e-12)
    if v0 == 1.0 and np.sign(omega0) * Omega >= 0:
        assert fz.max_steering_rotating(omega0, eta0, Omega) == pytest.approx(
            printed_348(omega0, eta0, Omega), rel=1e-12
        )


@pytest.mark.parametrize("Omega", [0.0, 0.01, -0.01, 0.3])
@pytest.mark.parametrize("direction", [1, -1])
def test_max_turn_rate_increases_with_abs_omega0(Omega, direction):
    ws = np.geomspace(1e-4, 10, 400)
    vals = [fz.max_turn_rate_rotating(direction * w, 0.6, Omega) for w in ws]
    assert np.all(np.diff(vals) > 0)


def test_rotating_reduces_to_steady():
    for w, b in [(0.1, 0.75), (-0.3, -0.2)]:
        assert fz.max_turn_rate_rotating(w, b, 0.0) == pytest.approx(fz.max_turn_rate_steady(w, b))
        assert fz.max_steering_rotating(w, b, 0.0) == pytest.approx(fz.max_steering_steady(w, b))


# ---------------------------------------------------------------------------
# Lemma 1
# ---------------------------------------------------------------------------


@FAST
@given(
    omega0=st.floats(-2.0, 2.0).filter(lambda x: abs(x) > 1e-3),
    eta0=st.floats(-0.95, 0.95),
    Omega=st.floats(-3.0, 3.0),
)
def test_lemma1_equivalent_to_315_both_signs(omega0, eta0, Omega):
    a = abs(eta0)
    r = Omega / omega0
    assume(min(abs(r - (1 - a)), abs(r - (1 + a))) > 1e-9)
    assert fz.lemma1_holds(omega0, eta0, Omega) == printed_315(omega0, eta0, Omega)
    # ground truth: does omega0 s(gamma') - Omega change sign or vanish on the circle?
    g = np.linspace(0, 2 * np.pi, 2001)
    s = eta0 * np.cos(g) + np.sqrt(1 - eta0**2 * np.sin(g) ** 2)
    rate = omega0 * s - Omega
    no_fixed_point = bool(np.all(rate > 0) or np.all(rate < 0))
    if min(abs(r - (1 - a)), abs(r - (1 + a))) > 1e-3:
        assert fz.lemma1_holds(omega0, eta0, Omega) == no_fixed_point


@pytest.mark.parametrize("omega0", [0.3, -0.3])
def test_lemma1_both_signs_explicit(omega0):
    eta0 = 0.5
    # sgn(omega0) Omega <= 0: always fine
    assert fz.lemma1_holds(omega0, eta0, -np.sign(omega0) * 0.2)
    # Omega/omega0 in [0.5, 1.5]: fixed point
    assert not fz.lemma1_holds(omega0, eta0, omega0 * 1.0)
    assert not fz.lemma1_holds(omega0, eta0, omega0 * 0.5)  # boundary excluded
    assert not fz.lemma1_holds(omega0, eta0, omega0 * 1.5)
    assert fz.lemma1_holds(omega0, eta0, omega0 * 0.49)
    assert fz.lemma1_holds(omega0, eta0, omega0 * 1.51)
    for k in [0.49, 1.0, 1.51]:
        assert fz.lemma1_holds(omega0, eta0, omega0 * k) == printed_315(omega0, eta0, omega0 * k)


def test_lemma1_proof_intermediate_inequality_wrong_for_negative_omega0():
    # Proof of Lemma 1 writes (3.17) as sgn(omega0)|omega0| < Omega/(1+|eta0|), i.e.
    # omega0 < Omega/(1+|eta0|). For omega0 < 0 this is not equivalent to (3.17).
    omega0, eta0, Omega = -0.1, 0.5, -0.2  # Omega/omega0 = 2 > 1.5: max s < Omega/omega0
    assert fz.lemma1_holds(omega0, eta0, Omega)
    assert not (omega0 < Omega / (1 + abs(eta0)))  # the proof's form says otherwise
    assert printed_315(omega0, eta0, Omega)  # (3.15) itself is right


def test_lemma1_general_v0():
    v0 = 2.0
    assert not fz.lemma1_holds(0.1, 0.5, 0.2, v0)  # ratio 2 in [1.5, 2.5]
    assert fz.lemma1_holds(0.1, 0.5, 0.14, v0)
    assert fz.lemma1_holds(0.1, 0.5, 0.26, v0)


def test_check_lemma1_message_and_zero_omega0():
    with pytest.raises(FeasibilityError) as ei:
        fz.check_lemma1(0.01, 0.5, 0.01)
    msg = str(ei.value)
    assert msg.startswith("omega0:") and "Lemma 1" in msg and "(3.15)" in msg
    assert "0.02" in msg and "0.00666667" in msg  # admissible |omega0| ranges
    for func in (fz.lemma1_holds, fz.check_lemma1):
        with pytest.raises(FeasibilityError, match="ω0 ≠ 0"):
            func(0.0, 0.5, 0.01)
    with pytest.raises(ConfigError, match="ω0 ≠ 0"):
        fz.max_turn_rate_rotating(0.0, 0.5, 0.01)


# ---------------------------------------------------------------------------
# Theorems 4-6 and the smallest radius
# ---------------------------------------------------------------------------


def test_theorem5_equals_printed_353_for_same_signs():
    for w, a, W, u_max in itertools.product(
        [0.005, 0.05, 0.2], [0.0, 0.3, 0.7], [0.0, 0.01, 0.2], [0.02, 0.1, 0.5]
    ):
        if 2 * w > W:
            printed = w < (u_max + a * W) / (1 + a) ** 2
        else:
            printed = w < (u_max - a * W) / (1 - a) ** 2
        assert fz.theorem5_condition(w, a, W, u_max) == printed
        assert fz.theorem5_condition(-w, -a, -W, u_max) == printed


def test_theorem5_printed_353_wrong_for_opposite_signs():
    # omega0 = 0.1, eta0 = 0.5, Omega = -0.01, u_max = 0.225: printed (3.53) accepts
    # (0.1 < (0.225 + 0.005)/2.25 = 0.1022) although the circle needs 0.23 > 0.225.
    w, a, W, u_max = 0.1, 0.5, -0.01, 0.225
    assert w < (u_max + a * abs(W)) / (1 + a) ** 2
    assert fz.max_turn_rate_rotating(w, a, W) > u_max
    assert not fz.theorem5_condition(w, a, W, u_max)


def test_theorem6_is_theorem5_and_lemma1():
    for w, W, u_max in itertools.product([0.001, 0.01, 0.05, 0.1], [0.01, -0.01], [0.05, 0.3]):
        assert fz.theorem6_condition(w, 0.5, W, u_max) == (
            fz.theorem5_condition(w, 0.5, W, u_max) and fz.lemma1_holds(w, 0.5, W)
        )


def _feasible(radius, u_max, flow, Omega, v0, timesplay, direction):
    omega0 = direction / radius
    if timesplay:
        return fz.theorem6_condition(omega0, flow, Omega, u_max, v0)
    if Omega == 0.0:
        return fz.theorem4_condition(omega0, flow, u_max, v0)
    return fz.theorem5_condition(omega0, flow, Omega, u_max, v0)


CASES = [
    # u_max, flow, Omega, v0, timesplay, direction
    (0.1, 0.75, 0.0, 1.0, False, 1),
    (0.1, -0.75, 0.0, 1.0, False, -1),
    (0.35, 0.3, 0.0, 2.0, False, 1),
    (0.1, 0.5, 0.01, 1.0, False, 1),
    (0.1, 0.5, 0.01, 1.0, False, -1),
    (0.1, 0.5, -0.01, 1.0, False, None),
    (0.006, 0.5, 0.01, 1.0, False, 1),  # below the case switch of (3.53)
    (0.3, 0.8, 0.2, 1.5, False, 1),
    (0.1, 0.5, 0.01, 1.0, True, 1),  # two intervals; smallest in the small-radius branch
    (0.02, 0.5, 0.01, 1.0, True, 1),  # infimum is Lemma 1's boundary (v0+a)/Omega = 150
    (0.008, 0.5, 0.01, 1.0, True, 1),  # turn rate dominates beyond the gap
    (0.1, 0.5, 0.01, 1.0, True, -1),  # opposite sign: Lemma 1 always holds
]


@pytest.mark.parametrize(("u_max", "flow", "Omega", "v0", "timesplay", "direction"), CASES)
def test_smallest_radius_just_above_feasible_just_below_not(
    u_max, flow, Omega, v0, timesplay, direction
):
    r = fz.smallest_feasible_radius(u_max, flow, Omega, v0, timesplay, direction)
    d = check_direction(direction, Omega)
    assert math.isfinite(r) and r > 0
    assert _feasible(r * (1 + 1e-9), u_max, flow, Omega, v0, timesplay, d)
    assert not _feasible(r * (1 - 1e-9), u_max, flow, Omega, v0, timesplay, d)
    assert not _feasible(r * 0.5, u_max, flow, Omega, v0, timesplay, d)
    assert not _feasible(r, u_max, flow, Omega, v0, timesplay, d)  # strict inequality


def test_smallest_radius_specific_values():
    # below the case switch of (3.53): 0.25 w + 0.005 = 0.006 -> radius 250
    assert fz.smallest_feasible_radius(0.006, 0.5, 0.01) == pytest.approx(250.0)
    # Lemma 1 boundary (v0 + |eta0|)/Omega = 150 is the infimum with timesplay
    assert fz.smallest_feasible_radius(0.02, 0.5, 0.01, timesplay=True) == pytest.approx(150.0)
    assert fz.smallest_feasible_radius(0.02, 0.5, 0.01) == pytest.approx(2.25 / 0.025)
    # default direction = sgn(Omega): Omega < 0 and direction -1 give the same-sign case
    assert fz.smallest_feasible_radius(0.1, 0.5, -0.01) == pytest.approx(
        fz.smallest_feasible_radius(0.1, 0.5, 0.01)
    )
    # opposite signs need a larger radius: (1.5^2)/(0.1 - 0.005)
    assert fz.smallest_feasible_radius(0.1, 0.5, 0.01, direction=-1) == pytest.approx(2.25 / 0.095)


def test_smallest_radius_steady_closed_form_general_v0():
    for u_max, b, v0 in [(0.1, 0.75, 1.0), (0.2, 0.5, 2.0), (1.0, -1.2, 3.0)]:
        expected = (v0 + abs(b)) ** 2 / (v0 * u_max)
        assert fz.smallest_feasible_radius(u_max, b, 0.0, v0) == pytest.approx(expected)


@pytest.mark.parametrize(
    ("u_max", "eta0", "Omega", "direction", "v0"),
    [
        (0.1, 0.5, 0.01, 1, 1.0),
        (0.1, 0.5, 0.01, -1, 1.0),
        (0.006, 0.5, 0.01, 1, 1.0),
        (0.3, 0.8, 0.2, 1, 1.5),
        (0.3, 0.8, 0.2, -1, 1.5),
    ],
)
def test_smallest_radius_rotating_matches_brentq_on_numeric_max(u_max, eta0, Omega, direction, v0):
    def excess(w):
        return (
            fz.numeric_max_turn_rate(
                "rotating", direction * w, eta0=eta0, Omega=Omega, v0=v0, n=512, offset=0.003
            )
            - u_max
        )

    w_star = brentq(excess, 1e-9, 100.0, xtol=1e-14, rtol=1e-13)
    r = fz.smallest_feasible_radius(u_max, eta0, Omega, v0, direction=direction)
    assert r == pytest.approx(1 / w_star, rel=1e-8)


def test_timesplay_feasible_set_not_connected():
    # eta0 = 0.5, Omega = 0.01 (Fig. 3.2 flow): Lemma 1 forbids radii in [50, 150].
    iv = fz.feasible_radius_intervals(0.1, 0.5, 0.01, timesplay=True)
    assert len(iv) == 2
    r_turn = 1 / ((0.1 + 0.5 * 0.01) / 1.5**2)
    assert iv[0][0] == pytest.approx(r_turn)
    assert iv[0][1] == pytest.approx(50.0)
    assert iv[1] == (pytest.approx(150.0), math.inf)
    assert fz.smallest_feasible_radius(0.1, 0.5, 0.01, timesplay=True) == pytest.approx(r_turn)
    assert fz.theorem6_condition(1 / 10, 0.5, 0.01, 0.3)  # Fig. 3.2 radius 10 with u_max 0.3
    assert not fz.theorem6_condition(1 / 100, 0.5, 0.01, 0.1)  # in the gap
    assert fz.theorem6_condition(1 / 200, 0.5, 0.01, 0.1)
    assert fz.theorem5_condition(1 / 100, 0.5, 0.01, 0.1)  # Theorem 5 alone is fine


def test_no_feasible_radius_when_flow_rotation_too_fast():
    # u_max <= |eta0||Omega|/v0: even an infinitely large circle needs more.
    assert fz.smallest_feasible_radius(0.004, 0.5, 0.01) == math.inf
    assert fz.smallest_feasible_radius(0.005, 0.5, 0.01) == math.inf
    assert math.isfinite(fz.smallest_feasible_radius(0.0051, 0.5, 0.01))
    rep = fz.feasibility_report(0.004, 0.5, 0.01)
    assert rep["smallest_feasible_radius"] is None and rep["feasible_radius_intervals"] == []
    json.dumps(rep, allow_nan=False)


# ---------------------------------------------------------------------------
# check_turn_rate_feasible and the report
# ---------------------------------------------------------------------------


def test_check_turn_rate_feasible_messages():
    fz.check_turn_rate_feasible(1 / 31, 0.1, beta=0.75)
    with pytest.raises(FeasibilityError) as ei:
        fz.check_turn_rate_feasible(0.1, 0.1, beta=0.75)
    msg = str(ei.value)
    assert msg.startswith("omega0:")
    assert "Theorem 4, eq. (3.40)" in msg and "0.30625" in msg and "u_max = 0.1" in msg
    assert "0.0326531" in msg and "30.625" in msg
    with pytest.raises(FeasibilityError, match=r"Theorem 5, eq\. \(3\.53\)"):
        fz.check_turn_rate_feasible(0.1, 0.2, eta0=0.5, Omega=0.01)
    fz.check_turn_rate_feasible(0.1, 0.3, eta0=0.5, Omega=0.01, timesplay=True)
    with pytest.raises(FeasibilityError, match=r"Theorem 6, eq\. \(3\.54\).*Lemma 1"):
        fz.check_turn_rate_feasible(0.01, 0.3, eta0=0.5, Omega=0.01, timesplay=True)
    with pytest.raises(FeasibilityError, match="ω0 ≠ 0"):
        fz.check_turn_rate_feasible(0.0, 0.3, beta=0.5, field="x.omega0")
    with pytest.raises(ConfigError, match="exactly one"):
        fz.check_turn_rate_feasible(0.1, 0.3)
    with pytest.raises(ConfigError, match="Omega"):
        fz.check_turn_rate_feasible(0.1, 0.3, beta=0.5, Omega=0.1)


def test_feasibility_report_fig34():
    rep = fz.feasibility_report(0.1, 0.75, radius=10.0)
    json.dumps(rep, allow_nan=False)
    assert rep["condition"] == "Theorem 4, eq. (3.40)"
    assert rep["smallest_feasible_radius"] == pytest.approx(30.625)
    assert rep["max_abs_omega0"] == pytest.approx(1 / 30.625)
    assert rep["nu_max"] == pytest.approx(1.75 / 30.625)  # (3.34)
    assert rep["nu_max"] == pytest.approx(0.1 / 1.75)  # u_max/(1+|beta|), cf. (3.39)
    assert rep["required_max_turn_rate"] == pytest.approx(0.30625)
    assert rep["feasible"] is False and rep["lemma1_holds"] is None
    assert rep["margin"] == pytest.approx(0.1 - 0.30625)


def test_feasibility_report_rotating_timesplay():
    rep = fz.feasibility_report(0.3, 0.5, Omega=0.01, radius=10.0, timesplay=True)
    json.dumps(rep, allow_nan=False)
    assert rep["condition"].startswith("Theorem 6, eq. (3.54)")
    assert rep["lemma1_holds"] is True and rep["feasible"] is True
    assert rep["required_max_turn_rate"] == pytest.approx(0.22)
    assert rep["nu_max_at_radius"] == pytest.approx(0.15)
    assert len(rep["feasible_radius_intervals"]) == 2
    assert rep["feasible_radius_intervals"][1][1] is None
    rep2 = fz.feasibility_report(0.3, 0.5, Omega=0.01, radius=100.0, timesplay=True)
    assert rep2["turn_rate_condition_holds"] is True
    assert rep2["lemma1_holds"] is False and rep2["feasible"] is False
    rep3 = fz.feasibility_report(0.3, 0.5, Omega=0.01, radius=100.0)
    assert rep3["condition"] == "Theorem 5, eq. (3.53)" and rep3["feasible"] is True


# ---------------------------------------------------------------------------
# bad inputs
# ---------------------------------------------------------------------------


@pytest.mark.parametrize(
    ("kwargs", "field", "text"),
    [
        ({"u_max": 0.0}, "u_max", "u_max > 0"),
        ({"u_max": -1.0}, "u_max", "u_max > 0"),
        ({"u_max": float("nan")}, "u_max", "finite"),
        ({"u_max": float("inf")}, "u_max", "finite"),
        ({"flow_speed": 1.0}, "flow", "(2.4)"),
        ({"flow_speed": -1.5}, "flow", "(2.4)"),
        ({"flow_speed": 1.5, "v0": 2.0, "radius": 0.0}, "radius", "radius > 0"),
        ({"flow_speed": 2.0, "v0": 2.0}, "flow", "< 2"),
        ({"flow_speed": float("nan")}, "flow", "finite"),
        ({"radius": 0.0}, "radius", "radius > 0"),
        ({"radius": -3.0}, "radius", "radius > 0"),
        ({"radius": float("inf")}, "radius", "finite"),
        ({"Omega": float("nan")}, "Omega", "finite"),
        ({"v0": 0.0}, "v0", "v0 > 0"),
        ({"direction": 0}, "direction", "+1 or -1"),
    ],
)
def test_bad_inputs_raise_config_error(kwargs, field, text):
    args = {"u_max": 0.1, "flow_speed": 0.5, "Omega": 0.01, "v0": 1.0} | kwargs
    with pytest.raises(ConfigError) as ei:
        fz.feasibility_report(**args)
    assert ei.value.field == field
    assert text in str(ei.value)
    assert str(ei.value).startswith(field + ":")


def test_bad_inputs_other_functions():
    with pytest.raises(ConfigError, match="u_max"):
        fz.smallest_feasible_radius(-0.1, 0.5)
    with pytest.raises(ConfigError, match=r"flow: moderate-flow.*\(2\.4\)"):
        fz.smallest_feasible_radius(0.1, 1.0)
    with pytest.raises(ConfigError, match="flow"):
        fz.max_turn_rate_steady(0.1, 1.2)
    with pytest.raises(ConfigError, match="flow"):
        fz.lemma1_holds(0.1, 1.0, 0.01)
    with pytest.raises(ConfigError, match="finite"):
        fz.theorem4_condition(float("nan"), 0.5, 0.1)
    with pytest.raises(ConfigError, match="flow_kind"):
        fz.numeric_max_turn_rate("gusty", 0.1, beta=0.5)
    with pytest.raises(ConfigError, match="radius > 0"):
        fz.feasibility_report(0.1, 0.5, radius=-1.0)
    assert issubclass(FeasibilityError, ConfigError) and issubclass(ConfigError, ValueError)
