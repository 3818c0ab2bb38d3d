"""Observers of an unknown uniform flow from position measurements (dissertation §4.1-§4.3).

Each vehicle k runs its own observer of its position and of the flow it is in:

* uniform, time-invariant flow, eq. (4.2)::

      r_hat_dot = v0 e^{i theta} + f_hat - K1 (r_hat - r)
      f_hat_dot = -K2 (r_hat - r)

* uniform flow rotating at a known rate, f = eta0 e^{i Omega t}, eq. (4.16)::

      f_hat_dot = -K2 (r_hat - r) + i Omega f_hat

With ``z1 = r_hat - r`` and ``z2 = f_hat - f`` the errors obey the linear equations
``z_dot = A z`` (4.3) and ``z_dot = B z`` (4.17),

    A = [[-K1, 1], [-K2, 0]],        B = [[-K1, 1], [-K2, i Omega]].

Both are independent of the heading theta(t), so the error of every vehicle decays in the
same way whatever the steering. ``v0`` generalizes the unit speed ``e^{i theta}`` of the
dissertation to ``v0 e^{i theta}``; it cancels from the error equations.

Mathematical notes (checked in ``tests/test_observers.py``)
-----------------------------------------------------------
* Lemma 4. The eigenvalues of A are ``(-K1 ± sqrt(K1² - 4 K2))/2``. With
  ``K1 = 2 sqrt(K2)`` they coincide at ``-K1/2 = -sqrt(K2)`` (the proof prints
  ``-K1``). A is Hurwitz for *every* ``K1 > 0, K2 > 0`` (second-order Routh-Hurwitz);
  Lemma 4's choice (critical damping) is sufficient, not necessary.
* Lemma 5. ``A`` is not negative definite for any gains: ``z^T A z`` depends only on
  the symmetric part ``[[-K1, (1-K2)/2], [(1-K2)/2, 0]]`` whose determinant is
  ``-(1-K2)²/4 <= 0``. It is indefinite for ``K2 != 1`` and negative *semi*-definite
  (zero on the whole line ``z1 = 0``) for ``K2 = 1``. For complex errors the quantity
  that appears in the Lyapunov derivative is ``Re(z^H A z)``, with the same symmetric
  part. Lemma 7 (for B) fails for the same reason: ``Re(z^H B z)`` has the same
  symmetric part (the ``i Omega |z2|²`` term is imaginary).
* Lemma 6. With ``K2 = (K1² - Omega²)/4`` the discriminant of B's characteristic
  polynomial ``lambda² + (K1 - i Omega) lambda + K2 - i K1 Omega`` is ``2 i K1 Omega``, so
  ``Re(lambda) = (-K1 ± sqrt(K1 |Omega|))/2`` (the proof prints ``sqrt(K1² - Omega²)``).
  The conclusion ``Re(lambda) < 0`` iff ``K1 > |Omega|`` is nevertheless right.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.linalg import expm

from flowfleet.core.errors import ConfigError, FeasibilityError

__all__ = [
    "uniform_observer_rates",
    "rotating_observer_rates",
    "error_matrix_uniform",
    "error_matrix_rotating",
    "error_eigenvalues",
    "error_decay_rate",
    "error_dynamics_exponentially_stable",
    "lemma4_gains",
    "lemma4_holds",
    "check_lemma4",
    "lemma6_gains",
    "lemma6_holds",
    "check_lemma6",
    "lemma6_eigenvalue_real_parts",
    "error_quadratic_form",
    "error_matrix_symmetric_part",
    "estimated_kinematics",
    "estimated_centers",
    "observer_error_closed_form",
    "lemma4_error_closed_form",
]

#: Relative tolerance for the gain equalities of Lemma 4 and Lemma 6.
GAIN_RTOL = 1e-9


# ---------------------------------------------------------------------------
# observer right-hand sides
# ---------------------------------------------------------------------------


def uniform_observer_rates(
    theta_dir: ArrayLike,
    r_hat: ArrayLike,
    f_hat: ArrayLike,
    r_meas: ArrayLike,
    K1: ArrayLike,
    K2: ArrayLike,
    v0: float = 1.0,
) -> tuple[NDArray[np.complex128], NDArray[np.complex128]]:
    """Uniform-flow observer rates, eq. (4.2).

    ``r_hat_dot = v0 e^{i theta} + f_hat - K1 (r_hat - r_meas)``,
    ``f_hat_dot = -K2 (r_hat - r_meas)``. With a noisy measurement
    ``r_meas = r + g`` this is (4.25).

    Parameters
    ----------
    theta_dir : array_like of complex, shape (..., n_vehicles)
        ``exp(i theta)``, the unit flow-relative heading.
    r_hat, f_hat : array_like of complex, shape (..., n_vehicles)
        Estimated position and flow.
    r_meas : array_like of complex, shape (..., n_vehicles)
        Measured position (exact ``r`` in §4.1-4.3, ``r + g`` in §4.4).
    K1, K2 : array_like of float
        Observer gains, broadcastable against the state (e.g. ``(n_runs, 1)``).
    v0 : float
        Speed relative to the flow.

    Returns
    -------
    r_hat_dot, f_hat_dot : ndarray of complex, broadcast shape
    """
    innovation = np.asarray(r_hat) - np.asarray(r_meas)
    r_hat_dot = v0 * np.asarray(theta_dir) + np.asarray(f_hat) - np.asarray(K1) * innovation
    f_hat_dot = -np.asarray(K2) * innovation
    return np.asarray(r_hat_dot, dtype=complex), np.asarray(f_hat_dot, dtype=complex)


def rotating_observer_rates(
    theta_dir: ArrayLike,
    r_hat: ArrayLike,
    f_hat: ArrayLike,
    r_meas: ArrayLike,
    K1: ArrayLike,
    K2: ArrayLike,
    Omega: ArrayLike,
    v0: float = 1.0,
) -> tuple[NDArray[np.complex128], NDArray[np.complex128]]:
    """Rotating-flow observer rates, eq. (4.16).

    ``r_hat_dot = v0 e^{i theta} + f_hat - K1 (r_hat - r_meas)``,
    ``f_hat_dot = -K2 (r_hat - r_meas) + i Omega f_hat`` for a flow
    ``f = eta0 e^{i Omega t}`` with known rotation rate ``Omega``.

    Parameters
    ----------
    theta_dir, r_hat, f_hat, r_meas : array_like of complex, shape (..., n_vehicles)
        As in :func:`uniform_observer_rates`.
    K1, K2 : array_like of float
        Observer gains.
    Omega : array_like of float
        Known rotation rate of the flow direction (rad/s).
    v0 : float
        Speed relative to the flow.

    Returns
    -------
    r_hat_dot, f_hat_dot : ndarray of complex, broadcast shape
    """
    r_hat_dot, f_hat_dot = uniform_observer_rates(theta_dir, r_hat, f_hat, r_meas, K1, K2, v0)
    return r_hat_dot, f_hat_dot + 1j * np.asarray(Omega) * np.asarray(f_hat)


# ---------------------------------------------------------------------------
# error dynamics
# ---------------------------------------------------------------------------


def error_matrix_uniform(K1: ArrayLike, K2: ArrayLike) -> NDArray[np.float64]:
    """Observer error matrix A = [[-K1, 1], [-K2, 0]], eq. (4.3).

    Parameters
    ----------
    K1, K2 : array_like of float
        Gains; any broadcastable shapes ``S``.

    Returns
    -------
    ndarray of float, shape S + (2, 2)
    """
    k1, k2 = np.broadcast_arrays(np.asarray(K1, dtype=float), np.asarray(K2, dtype=float))
    out = np.zeros(k1.shape + (2, 2))
    out[..., 0, 0] = -k1
    out[..., 0, 1] = 1.0
    out[..., 1, 0] = -k2
    return out


def error_matrix_rotating(K1: ArrayLike, K2: ArrayLike, Omega: ArrayLike) -> NDArray[np.complex128]:
    """Observer error matrix B = [[-K1, 1], [-K2, i Omega]], eq. (4.17).

    Parameters
    ----------
    K1, K2, Omega : array_like of float
        Gains and rotation rate; any broadcastable shapes ``S``.

    Returns
    -------
    ndarray of complex, shape S + (2, 2)
    """
    k1, k2, om = np.broadcast_arrays(
        np.asarray(K1, dtype=float), np.asarray(K2, dtype=float), np.asarray(Omega, dtype=float)
    )
    out = error_matrix_uniform(k1, k2).astype(complex)
    out[..., 1, 1] = 1j * om
    return out


def _error_matrix(K1: ArrayLike, K2: ArrayLike, Omega: ArrayLike = 0.0) -> NDArray:
    """A of (4.3) when Omega is identically 0, else B of (4.17)."""
    if np.all(np.asarray(Omega) == 0.0):
        return error_matrix_uniform(K1, K2)
    return error_matrix_rotating(K1, K2, Omega)


def error_eigenvalues(
    K1: ArrayLike, K2: ArrayLike, Omega: ArrayLike = 0.0
) -> NDArray[np.complex128]:
    """Eigenvalues of the error matrix A (4.3) or B (4.17), proofs of Lemmas 4 and 6.

    Computed from the characteristic polynomial
    ``lambda² + (K1 - i Omega) lambda + (K2 - i K1 Omega) = 0`` (``Omega = 0`` gives A).

    Parameters
    ----------
    K1, K2, Omega : array_like of float
        Broadcastable shapes ``S``.

    Returns
    -------
    ndarray of complex, shape S + (2,)
        Roots ``(-(K1 - i Omega) ± sqrt(disc))/2`` with the principal square root, the
        ``+`` root first (it has the larger real part).
    """
    k1, k2, om = np.broadcast_arrays(
        np.asarray(K1, dtype=float), np.asarray(K2, dtype=float), np.asarray(Omega, dtype=float)
    )
    b = k1 - 1j * om
    disc = b * b - 4.0 * (k2 - 1j * k1 * om)
    root = np.sqrt(disc.astype(complex))
    return np.stack([(-b + root) / 2.0, (-b - root) / 2.0], axis=-1)


def error_decay_rate(K1: ArrayLike, K2: ArrayLike, Omega: ArrayLike = 0.0) -> NDArray[np.float64]:
    """Exponential decay rate -max Re(lambda) of the observer error, eqs. (4.3)/(4.17).

    Positive iff the error dynamics are exponentially stable. For Lemma 4 gains it is
    ``K1/2``; for Lemma 6 gains ``(K1 - sqrt(K1 |Omega|))/2``.
    """
    return -np.max(error_eigenvalues(K1, K2, Omega).real, axis=-1)


def error_dynamics_exponentially_stable(K1: float, K2: float, Omega: float = 0.0) -> bool:
    """Whether the error matrix A (4.3) / B (4.17) is Hurwitz (exponential stability).

    For ``Omega = 0`` this holds iff ``K1 > 0`` and ``K2 > 0`` -- much weaker than the
    gain equality of Lemma 4, which is sufficient but not necessary. For ``Omega != 0`` it
    holds for Lemma 6 gains and for many others; it is decided from the eigenvalues of
    :func:`error_eigenvalues`.
    """
    return bool(error_decay_rate(K1, K2, Omega) > 0.0)


def error_matrix_symmetric_part(K1: ArrayLike, K2: ArrayLike) -> NDArray[np.float64]:
    """Symmetric part (A + A^T)/2 = [[-K1, (1-K2)/2], [(1-K2)/2, 0]] of A, Lemma 5 / (4.4).

    It is also the Hermitian part of B (4.17) up to the imaginary ``i Omega`` diagonal
    term, which does not contribute to ``Re(z^H B z)``. Its determinant is
    ``-(1-K2)²/4 <= 0``: never negative definite.
    """
    a = error_matrix_uniform(K1, K2)
    return 0.5 * (a + np.swapaxes(a, -1, -2))


def error_quadratic_form(
    z1: ArrayLike, z2: ArrayLike, K1: ArrayLike, K2: ArrayLike, Omega: ArrayLike = 0.0
) -> NDArray[np.float64]:
    """Rate of (|z1|² + |z2|²)/2 along (4.3)/(4.17): Re(z^H A z), the Q_k(A) of (4.4)-(4.5).

    ``Re(conj(z1) (-K1 z1 + z2) + conj(z2) (-K2 z1 + i Omega z2))
    = -K1 |z1|² + (1 - K2) Re(conj(z1) z2)``. For real errors this is the printed
    (4.5) ``-K1 z1² - K2 z1 z2 + z1 z2``; it is *not* ``<= 0`` in general (Lemma 5).

    Parameters
    ----------
    z1, z2 : array_like of complex, shape (..., n_vehicles)
        Position and flow estimation errors.
    K1, K2, Omega : array_like of float
        Gains and rotation rate (Omega does not enter the real part).

    Returns
    -------
    ndarray of float, broadcast shape
    """
    z1 = np.asarray(z1)
    z2 = np.asarray(z2)
    w1 = -np.asarray(K1) * z1 + z2
    w2 = -np.asarray(K2) * z1 + 1j * np.asarray(Omega) * z2
    return (np.conj(z1) * w1 + np.conj(z2) * w2).real


# ---------------------------------------------------------------------------
# gain conditions: Lemma 4 and Lemma 6
# ---------------------------------------------------------------------------


def _finite(value: Any, field: str, name: str) -> float:
    try:
        x = float(value)
    except (TypeError, ValueError) as exc:
        raise ConfigError(field, f"{name} must be a real number, got {value!r}") from exc
    if not math.isfinite(x):
        raise ConfigError(field, f"{name} must be finite, got {x!r}")
    return x


def lemma4_gains(K2: float, field: str = "estimation") -> float:
    """Gain K1 = 2 sqrt(K2) of Lemma 4 (critical damping of (4.3)).

    Parameters
    ----------
    K2 : float
        Flow-estimate gain, ``K2 > 0``.
    field : str
        Prefix of the configuration field named in errors (``field + ".K2"``).

    Raises
    ------
    FeasibilityError
        If ``K2 <= 0``.
    """
    k2 = _finite(K2, f"{field}.K2", "K2")
    if k2 <= 0.0:
        raise FeasibilityError(
            f"{field}.K2",
            f"Lemma 4 requires K2 > 0 (with K1 = 2√K2); got K2 = {k2:.6g}; admissible: any K2 > 0",
        )
    return 2.0 * math.sqrt(k2)


def lemma4_holds(K1: float, K2: float) -> bool:
    """Whether K2 > 0 and K1 = 2 sqrt(K2) (relative tolerance 1e-9), Lemma 4."""
    k1 = float(K1)
    k2 = float(K2)
    if not (math.isfinite(k1) and math.isfinite(k2)) or k2 <= 0.0:
        return False
    return math.isclose(k1, 2.0 * math.sqrt(k2), rel_tol=GAIN_RTOL, abs_tol=0.0)


def check_lemma4(K1: float, K2: float, field: str = "estimation", allow: bool = False) -> bool:
    """Refuse observer gains that break Lemma 4 (K2 > 0, K1 = 2 sqrt(K2)) for (4.2).

    Parameters
    ----------
    K1, K2 : float
        Observer gains of (4.2).
    field : str
        Prefix of the configuration fields named in errors (``field.K1``, ``field.K2``).
    allow : bool
        Run anyway: do not raise when Lemma 4 is broken (non-finite gains are always
        refused).

    Returns
    -------
    bool
        True if Lemma 4 holds; False if it is broken and ``allow`` is true.

    Raises
    ------
    ConfigError
        For non-finite gains.
    FeasibilityError
        If Lemma 4 is broken and ``allow`` is false. The message names Lemma 4, gives the
        admissible K1 and says whether the error matrix A of (4.3) is still Hurwitz.
    """
    k1 = _finite(K1, f"{field}.K1", "K1")
    k2 = _finite(K2, f"{field}.K2", "K2")
    if lemma4_holds(k1, k2):
        return True
    if allow:
        return False
    if k2 <= 0.0:
        raise FeasibilityError(
            f"{field}.K2",
            f"Lemma 4 requires K2 > 0 and K1 = 2√K2; got K2 = {k2:.6g}; admissible: any "
            "K2 > 0 (then K1 = 2√K2); with K2 <= 0 the error dynamics (4.3) are not "
            "exponentially stable. Pass allow=True to run anyway.",
        )
    stable = error_dynamics_exponentially_stable(k1, k2)
    note = (
        "A of (4.3) is still Hurwitz (any K1, K2 > 0 is), but Theorems 7-8 assume Lemma 4"
        if stable
        else "with K1 <= 0 the error dynamics (4.3) are not exponentially stable"
    )
    raise FeasibilityError(
        f"{field}.K1",
        f"Lemma 4 requires K1 = 2√K2; got K1 = {k1:.10g}, K2 = {k2:.10g}; admissible "
        f"K1 = {2.0 * math.sqrt(k2):.10g} (= 2√K2); {note}. Pass allow=True to run anyway.",
    )


def lemma6_gains(K1: float, Omega: float, field: str = "estimation") -> float:
    """Gain K2 = (K1² - Omega²)/4 of Lemma 6 for the rotating-flow observer (4.16).

    Raises
    ------
    FeasibilityError
        If ``K1 <= |Omega|``.
    """
    k1 = _finite(K1, f"{field}.K1", "K1")
    om = _finite(Omega, f"{field}.Omega", "Omega")
    if not k1 > abs(om):
        raise FeasibilityError(
            f"{field}.K1",
            f"Lemma 6 requires K1 > |Ω|; got K1 = {k1:.6g}, |Ω| = {abs(om):.6g}; admissible: "
            f"K1 > {abs(om):.6g}",
        )
    return (k1 * k1 - om * om) / 4.0


def lemma6_holds(K1: float, K2: float, Omega: float) -> bool:
    """Whether K1 > |Omega| and K2 = (K1² - Omega²)/4 (relative tolerance 1e-9), Lemma 6."""
    k1, k2, om = float(K1), float(K2), float(Omega)
    if not all(math.isfinite(x) for x in (k1, k2, om)) or not k1 > abs(om):
        return False
    return math.isclose(k2, (k1 * k1 - om * om) / 4.0, rel_tol=GAIN_RTOL, abs_tol=0.0)


def check_lemma6(
    K1: float, K2: float, Omega: float, field: str = "estimation", allow: bool = False
) -> bool:
    """Refuse gains that break Lemma 6 (K1 > |Omega|, K2 = (K1² - Omega²)/4) for (4.16).

    Parameters
    ----------
    K1, K2 : float
        Observer gains of (4.16).
    Omega : float
        Known rotation rate of the flow.
    field : str
        Prefix of the configuration fields named in errors (``field.K1``, ``field.K2``).
    allow : bool
        Run anyway: do not raise when Lemma 6 is broken (non-finite values are always
        refused).

    Returns
    -------
    bool
        True if Lemma 6 holds; False if broken and ``allow`` is true.

    Raises
    ------
    ConfigError
        For non-finite inputs.
    FeasibilityError
        If Lemma 6 is broken and ``allow`` is false.
    """
    k1 = _finite(K1, f"{field}.K1", "K1")
    k2 = _finite(K2, f"{field}.K2", "K2")
    om = _finite(Omega, f"{field}.Omega", "Omega")
    if lemma6_holds(k1, k2, om):
        return True
    if allow:
        return False
    if not k1 > abs(om):
        raise FeasibilityError(
            f"{field}.K1",
            f"Lemma 6 requires K1 > |Ω| and K2 = (K1² − Ω²)/4; got K1 = {k1:.10g}, "
            f"|Ω| = {abs(om):.10g}; admissible: K1 > {abs(om):.10g}. Pass allow=True to run "
            "anyway.",
        )
    stable = error_dynamics_exponentially_stable(k1, k2, om)
    note = (
        "B of (4.17) is still Hurwitz for these gains"
        if stable
        else "B of (4.17) is then not Hurwitz (the error does not decay)"
    )
    raise FeasibilityError(
        f"{field}.K2",
        f"Lemma 6 requires K2 = (K1² − Ω²)/4; got K2 = {k2:.10g} with K1 = {k1:.10g}, "
        f"Ω = {om:.10g}; admissible K2 = {(k1 * k1 - om * om) / 4.0:.10g}; {note}. Pass "
        "allow=True to run anyway.",
    )


def lemma6_eigenvalue_real_parts(K1: ArrayLike, Omega: ArrayLike) -> NDArray[np.float64]:
    """Real parts (-K1 ± sqrt(K1 |Omega|))/2 of B's eigenvalues for Lemma 6 gains, (4.18)-(4.19).

    With ``K2 = (K1² - Omega²)/4`` the discriminant in (4.18) is ``2 i K1 Omega`` and (4.19)
    gives ``Re sqrt(2 i K1 Omega) = sqrt(K1 |Omega|)``. (The proof of Lemma 6 prints
    ``sqrt(K1² - Omega²)`` instead; both are ``< K1`` exactly when ``K1 > |Omega|``.)

    Returns
    -------
    ndarray of float, shape S + (2,)
        ``+`` root first.
    """
    k1 = np.asarray(K1, dtype=float)
    root = np.sqrt(k1 * np.abs(np.asarray(Omega, dtype=float)))
    return np.stack(np.broadcast_arrays((-k1 + root) / 2.0, (-k1 - root) / 2.0), axis=-1)


# ---------------------------------------------------------------------------
# estimated kinematics and centers
# ---------------------------------------------------------------------------


def estimated_kinematics(
    theta_dir: ArrayLike, f_hat: ArrayLike, v0: float = 1.0
) -> tuple[NDArray[np.float64], NDArray[np.complex128]]:
    """Estimated inertial speed and course, s_hat e^{i gamma_hat} = v0 e^{i theta} + f_hat, (4.1).

    (4.1) calls ``s_hat`` and ``gamma_hat`` the magnitude and phase of the *estimated
    inertial velocity*; the proof of Theorem 7 adds that they "are functions of f_hat and
    theta", so they cannot include the correction term ``-K1 (r_hat - r)`` of (4.2). This
    function implements that reading: the velocity the vehicle would have if the flow
    estimate were right. (Taken literally, (4.1) would be ``r_hat_dot`` of (4.2) including
    the correction; then the derivative (4.8) of (4.6) would need no extra term, while with
    the reading used here (4.8) misses ``-K1 <z1, P_k c_hat>`` -- see the errata.) Both
    readings agree once ``z1 = 0``.

    Parameters
    ----------
    theta_dir : array_like of complex, shape (..., n_vehicles)
        ``exp(i theta)``.
    f_hat : array_like of complex, shape (..., n_vehicles)
        Flow estimate.
    v0 : float
        Speed relative to the flow.

    Returns
    -------
    s_hat : ndarray of float
        ``|v0 e^{i theta} + f_hat|``.
    course_dir_hat : ndarray of complex
        ``e^{i gamma_hat}``; where ``s_hat == 0`` (only possible if ``|f_hat| >= v0``) the
        heading ``theta_dir`` is returned instead.
    """
    theta_dir = np.asarray(theta_dir, dtype=complex)
    vel = v0 * theta_dir + np.asarray(f_hat)
    s_hat = np.abs(vel)
    theta_dir, vel, s_hat = np.broadcast_arrays(theta_dir, vel, s_hat)
    positive = s_hat > 0.0
    course = np.where(positive, vel / np.where(positive, s_hat, 1.0), theta_dir)
    return np.asarray(s_hat, dtype=float), np.asarray(course, dtype=complex)


def estimated_centers(
    r_hat: ArrayLike, course_dir_hat: ArrayLike, omega0: ArrayLike
) -> NDArray[np.complex128]:
    """Estimated circle centers c_hat = r_hat + i e^{i gamma_hat}/omega0, eq. (4.6).

    Parameters
    ----------
    r_hat : array_like of complex, shape (..., n_vehicles)
    course_dir_hat : array_like of complex, shape (..., n_vehicles)
        ``e^{i gamma_hat}`` from :func:`estimated_kinematics`.
    omega0 : array_like of float
        Signed curvature ``omega0 != 0`` (broadcastable).
    """
    return np.asarray(r_hat) + 1j * np.asarray(course_dir_hat) / np.asarray(omega0)


# ---------------------------------------------------------------------------
# closed-form error solutions
# ---------------------------------------------------------------------------


def observer_error_closed_form(
    z0: ArrayLike, K1: float, K2: float, t: ArrayLike, Omega: float = 0.0
) -> NDArray[np.complex128]:
    """Solution z(t) = expm(M t) z0 of the error dynamics (4.3) (M = A) or (4.17) (M = B).

    Parameters
    ----------
    z0 : array_like of complex, shape (2, *batch)
        Initial errors ``[z1(0), z2(0)]`` (e.g. batch = (n_runs, n_vehicles)).
    K1, K2 : float
        Observer gains.
    t : array_like of float, shape T
        Times since the initial instant.
    Omega : float
        Rotation rate; 0 gives the uniform observer (4.3).

    Returns
    -------
    ndarray of complex, shape T + (2, *batch)
    """
    z0 = np.asarray(z0, dtype=complex)
    if z0.shape[:1] != (2,):
        raise ConfigError("z0", f"initial error must have shape (2, ...), got {z0.shape}")
    t = np.asarray(t, dtype=float)
    m = _error_matrix(K1, K2, Omega).astype(complex)
    props = expm(t.reshape(-1, 1, 1) * m)  # (nT, 2, 2)
    out = props @ z0.reshape(2, -1)  # (nT, 2, m)
    return out.reshape(t.shape + z0.shape)


def lemma4_error_closed_form(z0: ArrayLike, K2: float, t: ArrayLike) -> NDArray[np.complex128]:
    """Explicit solution of (4.3) for Lemma 4 gains: z(t) = e^{-lam t} (I + N t) z0.

    With ``K1 = 2 sqrt(K2)`` the eigenvalue ``-lam = -sqrt(K2) = -K1/2`` is double and
    ``N = A + lam I = [[-lam, 1], [-lam², lam]]`` is nilpotent (``N² = 0``), so
    ``z1(t) = e^{-lam t} (z1 + t (z2 - lam z1))`` and
    ``z2(t) = e^{-lam t} (z2 - t lam (lam z1 - z2))``.

    Parameters
    ----------
    z0 : array_like of complex, shape (2, *batch)
    K2 : float
        ``K2 > 0``; ``K1 = 2 sqrt(K2)`` is implied.
    t : array_like of float, shape T

    Returns
    -------
    ndarray of complex, shape T + (2, *batch)
    """
    z0 = np.asarray(z0, dtype=complex)
    if z0.shape[:1] != (2,):
        raise ConfigError("z0", f"initial error must have shape (2, ...), got {z0.shape}")
    lam = lemma4_gains(K2) / 2.0  # = sqrt(K2); validates K2 > 0
    t = np.asarray(t, dtype=float)
    tt = t.reshape(t.shape + (1,) * (z0.ndim - 1))
    z1, z2 = z0[0], z0[1]
    decay = np.exp(-lam * tt)
    w1 = decay * (z1 + tt * (z2 - lam * z1))
    w2 = decay * (z2 - tt * lam * (lam * z1 - z2))
    return np.stack([w1, w2], axis=t.ndim)
