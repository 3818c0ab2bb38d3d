"""Tests of flowfleet.estimation: flow observers (§4.1-4.3), noise models and Lemma 8 (§4.4).

Equations: (4.2) uniform-flow observer, (4.3) its error dynamics z_dot = A z, Lemma 4
(K1 = 2 sqrt(K2)), Lemma 5 (Q_k(A), (4.4)-(4.5)), (4.6) estimated centers, (4.16)
rotating-flow observer, (4.17) z_dot = B z, Lemma 6 (K2 = (K1² - Omega²)/4), (4.25)-(4.26)
noisy measurements, (4.27) Lyapunov matrix F, Lemma 8 (4.28)-(4.31), (4.32).

Where the dissertation's text disagrees with its own formulas the tests assert the
mathematics; the comment "ERRATUM" marks each such place (see docs/errata.md, ch. 4).
"""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from flowfleet.core.errors import ConfigError, FeasibilityError
from flowfleet.estimation import (
    BoundedNoise,
    GaussianNoise,
    check_lemma4,
    check_lemma6,
    error_bound,
    error_decay_rate,
    error_dynamics_exponentially_stable,
    error_eigenvalues,
    error_envelope,
    error_matrix_rotating,
    error_matrix_symmetric_part,
    error_matrix_uniform,
    error_quadratic_form,
    estimated_centers,
    estimated_kinematics,
    lemma4_error_closed_form,
    lemma4_gains,
    lemma4_holds,
    lemma6_eigenvalue_real_parts,
    lemma6_gains,
    lemma6_holds,
    lemma8_constants,
    lyapunov_matrix,
    lyapunov_matrix_printed,
    observer_error_closed_form,
    perturbation_bound,
    rotating_observer_rates,
    theorem10_b,
    ultimate_bound,
    uniform_observer_rates,
)
from flowfleet.estimation.lemma8 import PRINTED_FIG43
from flowfleet.models.kinematics import course_from_heading, inertial_speed

FAST = settings(max_examples=40, deadline=None)
gain = st.floats(min_value=1e-2, max_value=50.0, allow_nan=False)


# ---------------------------------------------------------------------------
# helpers
# ---------------------------------------------------------------------------


def rk4(rhs, y0, t):
    """Classical RK4 for a tuple of complex arrays on the uniform grid t."""
    ys = [tuple(np.array(y, dtype=complex) for y in y0)]
    for j in range(len(t) - 1):
        h = t[j + 1] - t[j]
        y = ys[-1]
        k1 = rhs(t[j], y)
        k2 = rhs(t[j] + h / 2, tuple(a + h / 2 * b for a, b in zip(y, k1, strict=True)))
        k3 = rhs(t[j] + h / 2, tuple(a + h / 2 * b for a, b in zip(y, k2, strict=True)))
        k4 = rhs(t[j] + h, tuple(a + h * b for a, b in zip(y, k3, strict=True)))
        ys.append(
            tuple(
                a + h / 6 * (p + 2 * q + 2 * r + s)
                for a, p, q, r, s in zip(y, k1, k2, k3, k4, strict=True)
            )
        )
    return [np.stack([y[i] for y in ys]) for i in range(len(y0))]


# vehicles turning at constant, different rates: theta_k(t) = th0_k + w_k t
TH0 = np.array([[0.0, 1.0, 2.0], [-1.0, 0.5, 3.0]])  # (n_runs, n_vehicles)
W = np.array([[0.3, -0.2, 0.5], [0.1, 0.7, -0.4]])
R0 = np.array([[0.0, 1 + 1j, -2.0], [3j, -1 - 1j, 2 + 0.5j]])


def heading_dir(t):
    return np.exp(1j * (TH0 + W * t))


def position_uniform(t, f, v0):
    """Exact r(t) = r0 + int_0^t (v0 e^{i theta} + f) for constant f."""
    return R0 + v0 * (np.exp(1j * (TH0 + W * t)) - np.exp(1j * TH0)) / (1j * W) + f * t


def position_rotating(t, eta0, Omega, v0):
    """Exact r(t) for f = eta0 e^{i Omega t}."""
    flow_part = eta0 * (np.exp(1j * Omega * t) - 1.0) / (1j * Omega)
    return R0 + v0 * (np.exp(1j * (TH0 + W * t)) - np.exp(1j * TH0)) / (1j * W) + flow_part


# ---------------------------------------------------------------------------
# observers against the closed-form error solutions
# ---------------------------------------------------------------------------


@pytest.mark.parametrize(
    ("K1", "K2", "v0"),
    [(lemma4_gains(0.2), 0.2, 1.0), (1.5, 0.3, 1.0), (lemma4_gains(2.0), 2.0, 1.7)],
)
def test_uniform_observer_error_matches_expm_solution(K1, K2, v0):
    f = -0.8 + 0.2j
    r_hat0 = R0 + np.array([[1.0, -2j, 0.5], [0.0, 2.0, -1 + 1j]])
    f_hat0 = np.array([[0.8, 0.0, 0.3j], [-0.5j, 0.1, 0.0]])

    def rhs(t, y):
        r_hat, f_hat = y
        return uniform_observer_rates(
            heading_dir(t), r_hat, f_hat, position_uniform(t, f, v0), K1, K2, v0=v0
        )

    t = np.linspace(0.0, 20.0, 2001)
    r_hat, f_hat = rk4(rhs, (r_hat0, f_hat0), t)
    r = np.stack([position_uniform(tj, f, v0) for tj in t])
    z_num = np.stack([r_hat - r, f_hat - f], axis=1)  # (nT, 2, n_runs, n_vehicles)
    z0 = np.stack([r_hat0 - R0, f_hat0 - f])
    z_exact = observer_error_closed_form(z0, K1, K2, t)
    assert z_exact.shape == z_num.shape
    np.testing.assert_allclose(z_num, z_exact, rtol=0, atol=1e-8)


@pytest.mark.parametrize(("K1", "Omega", "v0"), [(1.0, -0.3, 1.0), (0.5, 0.2, 1.3)])
def test_rotating_observer_error_matches_expm_solution(K1, Omega, v0):
    K2 = lemma6_gains(K1, Omega)
    eta0 = 0.5 * np.exp(0.4j)
    r_hat0 = R0 + 0.5
    f_hat0 = -eta0 * np.ones_like(R0)  # opposite direction, as in Fig. 4.2

    def rhs(t, y):
        r_hat, f_hat = y
        meas = position_rotating(t, eta0, Omega, v0)
        return rotating_observer_rates(heading_dir(t), r_hat, f_hat, meas, K1, K2, Omega, v0=v0)

    t = np.linspace(0.0, 30.0, 3001)
    r_hat, f_hat = rk4(rhs, (r_hat0, f_hat0), t)
    r = np.stack([position_rotating(tj, eta0, Omega, v0) for tj in t])
    f = eta0 * np.exp(1j * Omega * t)[:, None, None]
    z_num = np.stack([r_hat - r, f_hat - f], axis=1)
    z0 = np.stack([r_hat0 - R0, f_hat0 - eta0])
    z_exact = observer_error_closed_form(z0, K1, K2, t, Omega=Omega)
    np.testing.assert_allclose(z_num, z_exact, rtol=0, atol=1e-8)
    # the error decays at the Lemma 6 rate (K1 - sqrt(K1 |Omega|))/2
    assert error_decay_rate(K1, K2, Omega) == pytest.approx(
        (K1 - math.sqrt(K1 * abs(Omega))) / 2, rel=1e-12
    )


def test_closed_form_shapes_and_initial_value():
    z0 = np.arange(24).reshape(2, 3, 4) * (1 + 0.5j)
    t = np.array([0.0, 0.5, 1.0, 2.0, 3.0])
    out = observer_error_closed_form(z0, 1.0, 0.25, t)
    assert out.shape == (5, 2, 3, 4)
    np.testing.assert_allclose(out[0], z0)
    with pytest.raises(ConfigError):
        observer_error_closed_form(np.zeros(3), 1.0, 0.25, t)


@FAST
@given(K2=gain, z=st.lists(st.floats(-5, 5), min_size=4, max_size=4))
def test_lemma4_explicit_formula_equals_expm(K2, z):
    z0 = np.array([z[0] + 1j * z[1], z[2] + 1j * z[3]])
    t = np.linspace(0.0, 10.0 / math.sqrt(K2), 11)
    K1 = lemma4_gains(K2)
    np.testing.assert_allclose(
        lemma4_error_closed_form(z0, K2, t),
        observer_error_closed_form(z0, K1, K2, t),
        rtol=1e-9,
        atol=1e-9 * (1 + np.abs(z0).max()),
    )


# ---------------------------------------------------------------------------
# Lemma 4 and Lemma 5
# ---------------------------------------------------------------------------


@FAST
@given(K2=gain)
def test_lemma4_eigenvalue_is_minus_K1_over_2(K2):
    K1 = lemma4_gains(K2)
    lam = error_eigenvalues(K1, K2)
    np.testing.assert_allclose(lam, [-K1 / 2, -K1 / 2], atol=1e-12 * K1)
    # numerically (a double eigenvalue is sensitive at the sqrt(machine eps) level)
    num = np.linalg.eigvals(error_matrix_uniform(K1, K2))
    np.testing.assert_allclose(num, [-K1 / 2, -K1 / 2], atol=1e-6 * K1)
    # ERRATUM (proof of Lemma 4): the text says lambda = -K1 with multiplicity two.
    assert np.all(np.abs(num + K1) > 0.4 * K1)
    assert error_decay_rate(K1, K2) == pytest.approx(K1 / 2)
    assert lemma4_holds(K1, K2)


@FAST
@given(K1=gain, K2=gain)
def test_any_positive_gains_give_hurwitz_A(K1, K2):
    # Lemma 4's choice is sufficient, not necessary
    assert error_dynamics_exponentially_stable(K1, K2)
    assert np.all(np.linalg.eigvals(error_matrix_uniform(K1, K2)).real < 0)


@pytest.mark.parametrize(("K1", "K2"), [(0.0, 1.0), (-1.0, 1.0), (1.0, 0.0), (1.0, -0.5)])
def test_nonpositive_gains_are_not_exponentially_stable(K1, K2):
    assert not error_dynamics_exponentially_stable(K1, K2)


@FAST
@given(K2=gain.filter(lambda k: abs(k - 1.0) > 1e-3))
def test_lemma5_A_is_not_negative_definite(K2):
    # ERRATUM (Lemma 5): A is not negative definite and Q_k(A) of (4.5) takes positive
    # values for every Lemma 4 gain with K2 != 1.
    K1 = lemma4_gains(K2)
    sym = error_matrix_symmetric_part(K1, K2)
    np.testing.assert_allclose(sym, [[-K1, (1 - K2) / 2], [(1 - K2) / 2, 0.0]])
    assert np.linalg.det(sym) == pytest.approx(-((1 - K2) ** 2) / 4, rel=1e-9)
    assert np.linalg.eigvalsh(sym).max() > 0  # indefinite
    # explicit witness: z1 small, z2 = sgn(1 - K2)
    eps = 0.5 * abs(1 - K2) / K1
    z1, z2 = eps, math.copysign(1.0, 1 - K2)
    q = error_quadratic_form(z1, z2, K1, K2)
    printed_45 = -K1 * z1**2 - K2 * z1 * z2 + z1 * z2  # (4.5) for real errors
    assert q == pytest.approx(printed_45)
    assert q > 0
    # so (|z1|² + |z2|²)/2 increases initially along the true error trajectory
    t = np.array([0.0, 1e-6])
    z = observer_error_closed_form(np.array([z1, z2]), K1, K2, t)
    assert np.sum(np.abs(z[1]) ** 2) > np.sum(np.abs(z[0]) ** 2)


def test_lemma5_K2_equal_one_only_semidefinite():
    # ERRATUM (Lemma 5): with K2 = 1 (K1 = 2) Q_k(A) = -K1 z1² vanishes for z1 = 0, z2 != 0
    assert error_quadratic_form(0.0, 1.0 + 1j, 2.0, 1.0) == 0.0
    assert error_quadratic_form(1.0, 3.0, 2.0, 1.0) < 0


def test_quadratic_form_complex_is_real_part():
    rng = np.random.default_rng(0)
    z1, z2 = rng.normal(size=(2, 50)) + 1j * rng.normal(size=(2, 50))
    K1, K2, Om = 1.2, 0.3, 0.4
    b = error_matrix_rotating(K1, K2, Om)
    zz = np.stack([z1, z2])
    direct = np.einsum("in,ij,jn->n", zz.conj(), b, zz).real
    np.testing.assert_allclose(error_quadratic_form(z1, z2, K1, K2, Om), direct, atol=1e-12)


# ---------------------------------------------------------------------------
# Lemma 6 (and Lemma 7)
# ---------------------------------------------------------------------------


@FAST
@given(K1=st.floats(1e-2, 20.0), ratio=st.floats(-0.999, 0.999))
def test_lemma6_gains_give_hurwitz_B(K1, ratio):
    Omega = ratio * K1
    K2 = lemma6_gains(K1, Omega)
    assert lemma6_holds(K1, K2, Omega)
    num = np.linalg.eigvals(error_matrix_rotating(K1, K2, Omega))
    assert np.all(num.real < 0)
    assert error_dynamics_exponentially_stable(K1, K2, Omega)
    # closed-form eigenvalues agree with numerics
    lam = error_eigenvalues(K1, K2, Omega)
    np.testing.assert_allclose(np.sort_complex(lam), np.sort_complex(num), atol=1e-7 * K1)
    # Re(lambda) = (-K1 ± sqrt(K1 |Omega|))/2
    np.testing.assert_allclose(
        np.sort(num.real),
        np.sort(lemma6_eigenvalue_real_parts(K1, Omega)),
        atol=1e-7 * K1,
    )


def test_lemma6_printed_real_parts_are_wrong():
    # ERRATUM (proof of Lemma 6): Re(lambda) printed as (-K1 ± sqrt(K1² - Omega²))/2;
    # the discriminant is 2 i K1 Omega, giving (-K1 ± sqrt(K1 |Omega|))/2.
    K1, Omega = 0.1, -0.01  # Fig. 4.2
    K2 = lemma6_gains(K1, Omega)
    num = np.sort(np.linalg.eigvals(error_matrix_rotating(K1, K2, Omega)).real)
    correct = np.sort(
        [(-K1 + math.sqrt(K1 * abs(Omega))) / 2, (-K1 - math.sqrt(K1 * abs(Omega))) / 2]
    )
    printed = np.sort(
        [(-K1 + math.sqrt(K1**2 - Omega**2)) / 2, (-K1 - math.sqrt(K1**2 - Omega**2)) / 2]
    )
    np.testing.assert_allclose(num, correct, atol=1e-12)
    assert np.abs(num - printed).max() > 0.01
    # Fig. 4.2 error decay rate
    assert error_decay_rate(K1, K2, Omega) == pytest.approx((0.1 - math.sqrt(0.001)) / 2)


@FAST
@given(K1=st.floats(1e-2, 10.0), ratio=st.floats(1.0, 10.0), sign=st.sampled_from([-1, 1]))
def test_lemma6_family_unstable_when_K1_not_above_Omega(K1, ratio, sign):
    # within the family K2 = (K1² - Omega²)/4 the condition K1 > |Omega| is sharp
    Omega = sign * ratio * K1
    K2 = (K1**2 - Omega**2) / 4
    assert np.linalg.eigvals(error_matrix_rotating(K1, K2, Omega)).real.max() >= -1e-9 * K1


def test_lemma7_hermitian_part_of_B_is_indefinite():
    # ERRATUM (Lemma 7): Re(z^H B z) = -K1|z1|² + (1-K2) Re(conj(z1) z2), indefinite for K2 != 1;
    # (4.20) also compares the complex number ... + Omega i z2² with 0.
    K1, Omega = 0.1, -0.01
    K2 = lemma6_gains(K1, Omega)
    assert error_quadratic_form(1e-3, 1.0, K1, K2, Omega) > 0
    assert error_quadratic_form(0.0, 1.0, K1, K2, Omega) == 0.0


# ---------------------------------------------------------------------------
# gain checks
# ---------------------------------------------------------------------------


def test_check_lemma4_refuses_and_allows():
    assert check_lemma4(lemma4_gains(2.0), 2.0)
    with pytest.raises(FeasibilityError) as ei:
        check_lemma4(1.0, 2.0)
    msg = str(ei.value)
    assert ei.value.field == "K1"  # the function's own parameter; a caller may prefix it
    assert "Lemma 4" in msg and "K1 = 2√K2" in msg and "2.828427125" in msg
    assert msg.endswith("Pass allow=True to run anyway.")
    assert "Hurwitz" in msg  # says the error dynamics are still exponentially stable
    assert check_lemma4(1.0, 2.0, allow=True) is False
    # Fig. 4.3 prints K1 = 2.83 for K2 = 2: a rounding of 2√2 that the 1e-9 check refuses
    with pytest.raises(FeasibilityError, match="Lemma 4"):
        check_lemma4(2.83, 2.0)
    with pytest.raises(FeasibilityError, match=r"Lemma 4 requires K2 > 0") as ei:
        check_lemma4(1.0, -1.0, field="observer")
    assert ei.value.field == "observer.K2"
    with pytest.raises(FeasibilityError, match="Lemma 4"):
        lemma4_gains(0.0)
    for bad in (math.nan, math.inf, "x"):
        with pytest.raises(ConfigError, match="K1"):
            check_lemma4(bad, 1.0, allow=True)
    # within tolerance
    assert check_lemma4(2.0 * math.sqrt(2.0) * (1 + 1e-12), 2.0)


def test_check_lemma6_refuses_and_allows():
    K1, Omega = 0.1, -0.01
    K2 = lemma6_gains(K1, Omega)
    assert K2 == pytest.approx(0.002475)
    assert check_lemma6(K1, K2, Omega)
    with pytest.raises(FeasibilityError) as ei:
        check_lemma6(K1, 0.003, Omega)
    msg = str(ei.value)
    assert ei.value.field == "K2"
    assert "Lemma 6" in msg and "(K1² − Ω²)/4" in msg and "0.002475" in msg
    assert check_lemma6(K1, 0.003, Omega, allow=True) is False
    with pytest.raises(FeasibilityError) as ei:
        check_lemma6(0.005, 0.001, Omega)
    assert ei.value.field == "K1"
    assert "Lemma 6" in str(ei.value) and "K1 > 0.01" in str(ei.value)
    with pytest.raises(FeasibilityError, match="K1 > 0.01"):
        lemma6_gains(0.01, Omega)
    with pytest.raises(ConfigError, match="Omega"):
        check_lemma6(K1, K2, math.nan, allow=True)


# ---------------------------------------------------------------------------
# estimated kinematics and centers
# ---------------------------------------------------------------------------


def test_estimated_kinematics_is_velocity_without_correction():
    theta = np.array([[0.0, 1.0, -2.0]])
    f_hat = np.array([[0.3 - 0.2j, -0.5, 0.1j]])
    v0 = 1.4
    s_hat, e_hat = estimated_kinematics(np.exp(1j * theta), f_hat, v0)
    np.testing.assert_allclose(s_hat * e_hat, v0 * np.exp(1j * theta) + f_hat)
    np.testing.assert_allclose(np.abs(e_hat), 1.0)
    # with a correct estimate these are the inertial speed (2.15) and course (2.7)
    gamma = course_from_heading(theta, f_hat, v0)
    np.testing.assert_allclose(e_hat, np.exp(1j * gamma))
    np.testing.assert_allclose(s_hat, inertial_speed(gamma, f_hat, v0))
    # degenerate: the estimate cancels the own velocity -> fall back to the heading
    s0, e0 = estimated_kinematics(np.array([1j]), np.array([-1j]))
    assert s0[0] == 0.0 and e0[0] == 1j


def test_estimated_centers_constant_on_circle():
    omega0 = 0.25
    t = np.linspace(0, 20, 7)
    c = 1 - 2j
    e = np.exp(1j * (omega0 * t + 0.3))  # course direction of a counterclockwise circle
    r = c - 1j * e / omega0
    np.testing.assert_allclose(estimated_centers(r, e, omega0), c)


# ---------------------------------------------------------------------------
# noise models
# ---------------------------------------------------------------------------


def test_noise_seeded_reproducible():
    for model in (GaussianNoise(0.3), BoundedNoise(0.5)):
        a = model.sample((4, 5), np.random.default_rng(7))
        b = model.sample((4, 5), np.random.default_rng(7))
        c = model.sample((4, 5), np.random.default_rng(8))
        assert a.shape == (4, 5) and a.dtype == complex
        np.testing.assert_array_equal(a, b)
        assert not np.array_equal(a, c)
        assert model.sample(6, np.random.default_rng(1)).shape == (6,)


def test_gaussian_noise_statistics_and_quantile_bound():
    sigma = 0.4
    g = GaussianNoise(sigma).sample(200_000, np.random.default_rng(11))
    assert np.var(g.real) == pytest.approx(sigma**2, rel=0.02)
    assert np.var(g.imag) == pytest.approx(sigma**2, rel=0.02)
    assert abs(np.mean(g)) < 0.01
    assert abs(np.corrcoef(g.real, g.imag)[0, 1]) < 0.01
    for p in (0.5, 0.9, 0.99):
        radius = GaussianNoise(sigma).bound_for(p)
        assert radius == pytest.approx(sigma * math.sqrt(-2 * math.log(1 - p)))
        assert np.mean(np.abs(g) <= radius) == pytest.approx(p, abs=0.005)
    with pytest.raises(ConfigError, match="probability"):
        GaussianNoise(sigma).bound_for(1.0)


def test_bounded_noise_within_disk_and_uniform():
    bound = 0.25
    g = BoundedNoise(bound).sample((100, 1000), np.random.default_rng(3))
    assert np.abs(g).max() <= bound
    assert np.mean(np.abs(g) ** 2) == pytest.approx(bound**2 / 2, rel=0.02)
    assert np.mean(np.abs(g) <= bound / 2) == pytest.approx(0.25, abs=0.01)
    assert abs(np.mean(g)) < 0.005
    assert BoundedNoise(bound).bound_for() == bound


@pytest.mark.parametrize("bad", [0.0, -1.0, math.nan, math.inf, "abc", None])
def test_noise_bad_inputs_refused(bad):
    with pytest.raises(ConfigError) as ei:
        GaussianNoise(bad)
    assert ei.value.field == "sigma"
    assert "(4.25)" in str(ei.value) and "σ > 0" in str(ei.value)
    with pytest.raises(ConfigError) as ei:
        BoundedNoise(bad)
    assert ei.value.field == "bound"
    assert "Lemma 8" in str(ei.value) and "bound > 0" in str(ei.value)


# ---------------------------------------------------------------------------
# Lemma 8
# ---------------------------------------------------------------------------


@FAST
@given(K1=gain, K2=gain)
def test_lyapunov_matrix_solves_427_and_matches_printed(K1, K2):
    F = lyapunov_matrix(K1, K2)
    A = error_matrix_uniform(K1, K2)
    np.testing.assert_allclose(F @ A + A.T @ F, -np.eye(2), atol=1e-8 * (1 + np.abs(F).max()))
    np.testing.assert_allclose(F, lyapunov_matrix_printed(K1, K2), rtol=1e-8, atol=1e-12)
    assert np.linalg.eigvalsh(F).min() > 0


def test_lemma8_constants_fig43():
    p = PRINTED_FIG43
    d = lemma8_constants(p["K1"], p["K2"], noise_bound=0.1, epsilon=p["epsilon"])
    json.dumps(d)
    assert all(type(v) is float for v in d.values())
    # reproduced: c2, c3, c4 (to the printed digits) and c1 to within 1e-3
    assert round(d["c2"], 3) == p["c2"]
    assert d["c3"] == p["c3"]
    assert round(d["c4"], 1) == p["c4"]
    # c1 = 0.204515...: the text's 0.204 is truncated (rounding gives 0.205)
    assert abs(d["c1"] - p["c1"]) < 1e-3 and round(d["c1"], 3) == 0.205
    # ERRATUM (text after Fig. 4.3): zeta = (1 - eps) c3/(2 c2) of (4.30) is 0.003852,
    # not the printed 0.0051 (0.0051 would follow with F_22 = 0.9725 in place of c2).
    assert d["envelope_rate"] == pytest.approx(0.01 / (2 * d["c2"]))
    assert d["envelope_rate"] == pytest.approx(0.0038520, abs=1e-7)
    assert abs(d["envelope_rate"] - p["envelope_rate"]) > 1e-3
    # sqrt(c2/c1) is the (4.29) gain; 2.5193 for K1 = 2.83 (2.5184 for K1 = 2√2)
    assert d["envelope_gain"] == pytest.approx(2.5193, abs=1e-4)
    # ultimate bound (4.31) with delta = |g| sqrt(K1² + K2²)
    delta = 0.1 * math.hypot(2.83, 2.0)
    assert d["delta"] == pytest.approx(delta)
    assert d["ultimate_bound"] == pytest.approx(d["c4"] * d["envelope_gain"] * delta / 0.99)
    assert d["delta_max_norm"] == pytest.approx(0.283)
    # the printed b = 2.83 cannot be checked: sigma of Fig. 4.3 is not given. (4.31) gives
    # 2.83 for |g| <= 0.1236; (4.32) for delta = 0.117.
    assert ultimate_bound(2.83, 2.0, 0.12362, 0.99) == pytest.approx(2.83, abs=1e-3)
    assert theorem10_b(2.83, 2.0, 0.11702) == pytest.approx(2.83, abs=2e-3)


def test_lemma8_khalil_inequalities():
    K1, K2 = 2.83, 2.0
    d = lemma8_constants(K1, K2, 0.0)
    F = lyapunov_matrix(K1, K2)
    A = error_matrix_uniform(K1, K2)
    rng = np.random.default_rng(5)
    z = rng.normal(size=(2, 500))
    n2 = np.sum(z**2, axis=0)
    V = np.einsum("in,ij,jn->n", z, F, z)
    assert np.all(d["c1"] * n2 <= V * (1 + 1e-12)) and np.all(V <= d["c2"] * n2 * (1 + 1e-12))
    Vdot = np.einsum("in,ij,jn->n", z, F @ A + A.T @ F, z)
    np.testing.assert_allclose(Vdot, -d["c3"] * n2, atol=1e-10)
    grad = 2 * F @ z
    assert np.all(np.linalg.norm(grad, axis=0) <= d["c4"] * np.sqrt(n2) * (1 + 1e-12))
    # ERRATUM (proof of Lemma 8): the printed |dV/dz|² <= c4 |z|² fails with c4 = 2 lambda_max
    v = np.linalg.eigh(F)[1][:, 1]
    assert np.sum((2 * F @ v) ** 2) > d["c4"] * np.sum(v**2)
    # ERRATUM (4.28): |g| max(K1, K2) under-bounds the perturbation norm |g| sqrt(K1²+K2²)
    assert perturbation_bound(K1, K2, 1.0) > max(K1, K2)
    assert perturbation_bound(K1, K2, 1.0) == pytest.approx(np.linalg.norm([K1, K2]))


def test_lemma8_bound_holds_in_noisy_simulation():
    K1, K2, eps, gmax = 2.83, 2.0, 0.5, 0.05
    noise = BoundedNoise(gmax)
    rng = np.random.default_rng(2024)
    f = -0.5
    dt = 0.01
    t = np.arange(0.0, 30.0 + dt / 2, dt)
    z0 = np.stack(
        [
            np.array([[12.0, -9j, 7 + 7j], [-10.0, 4 - 9j, 11j]]),
            np.array([[0.9j, -0.8, 0.5], [0.7, 0.2 - 0.6j, -0.9]]),
        ]
    )
    r_hat = R0 + z0[0]
    f_hat = f + z0[1]
    z_norm = [np.sqrt(np.sum(np.abs(z0) ** 2, axis=0))]
    for j in range(len(t) - 1):
        g = noise.sample(R0.shape, rng)  # zero-order hold over the step

        def rhs(s, y, g=g):
            return uniform_observer_rates(
                heading_dir(s), y[0], y[1], position_uniform(s, f, 1.0) + g, K1, K2
            )

        y = (r_hat, f_hat)
        h, s = dt, t[j]
        k1 = rhs(s, y)
        k2 = rhs(s + h / 2, tuple(a + h / 2 * b for a, b in zip(y, k1, strict=True)))
        k3 = rhs(s + h / 2, tuple(a + h / 2 * b for a, b in zip(y, k2, strict=True)))
        k4 = rhs(s + h, tuple(a + h * b for a, b in zip(y, k3, strict=True)))
        r_hat, f_hat = (
            a + h / 6 * (p + 2 * q + 2 * r + w)
            for a, p, q, r, w in zip(y, k1, k2, k3, k4, strict=True)
        )
        z1 = r_hat - position_uniform(t[j + 1], f, 1.0)
        z2 = f_hat - f
        z_norm.append(np.sqrt(np.abs(z1) ** 2 + np.abs(z2) ** 2))
    z_norm = np.stack(z_norm)  # (nT, n_runs, n_vehicles)
    n0 = z_norm[0]
    bound = error_bound(t[:, None, None], n0, K1, K2, gmax, eps)
    assert np.all(z_norm <= bound)
    b = ultimate_bound(K1, K2, gmax, eps)
    env = error_envelope(t[:, None, None], n0, K1, K2, eps)
    decayed = env <= b
    assert decayed[-1].all()  # the envelope has fallen below the bound by the end
    assert np.all(z_norm[decayed] <= b)
    # the noise keeps the error away from zero
    assert z_norm[-1].min() > 1e-4


def test_lemma8_refusals():
    with pytest.raises(FeasibilityError, match="Lemma 8"):
        lemma8_constants(0.0, 1.0, 0.1)
    with pytest.raises(FeasibilityError, match="Lemma 8"):
        lemma8_constants(1.0, -1.0, 0.1)
    with pytest.raises(ConfigError, match="0 < epsilon < 1"):
        lemma8_constants(1.0, 1.0, 0.1, epsilon=1.0)
    with pytest.raises(ConfigError, match="bound"):
        lemma8_constants(1.0, 1.0, -0.1)
    with pytest.raises(ConfigError, match="bound"):
        lemma8_constants(1.0, 1.0, math.nan)
    assert lemma8_constants(1.0, 1.0, 0.0)["ultimate_bound"] == 0.0


def test_observer_gains_are_completed_by_the_lemmas_and_waived_in_the_callers_words():
    from flowfleet.estimation.observer_gains import observer_gains

    assert observer_gains(None, 2.0) == (lemma4_gains(2.0), 2.0)
    assert observer_gains(2.0, None) == (2.0, 1.0)
    assert observer_gains(0.1, None, -0.01) == (0.1, lemma6_gains(0.1, -0.01))
    # a rotating observer chosen with Omega = 0 is checked by Lemma 6 (K2 = K1^2 / 4)
    assert observer_gains(0.2, None, 0.0, rotating=True) == (0.2, 0.2**2 / 4)
    with pytest.raises(ConfigError, match="give the observer gain K2 > 0") as ei:
        observer_gains(None, None, field="estimation")
    assert ei.value.field == "estimation.K2"
    with pytest.raises(FeasibilityError) as ei:
        observer_gains(1.0, 2.0, field="loop.observer",
                       waiver="Set loop.observer.allow_gains = true to run anyway")
    assert ei.value.field == "loop.observer.K1"
    assert str(ei.value).endswith("Set loop.observer.allow_gains = true to run anyway.")
    assert observer_gains(1.0, 2.0, allow=True) == (1.0, 2.0)
