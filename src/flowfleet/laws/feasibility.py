"""Turn-rate feasibility of circular formations (dissertation §3.2) and Lemma 1 (§3.1.3).

A vehicle of speed ``v0`` relative to the flow (``v0 = 1`` in chapters 2-6) that
circles a fixed centre with radius ``1/|omega0|`` under the circular control
``nu = omega0 s`` (3.2) needs a flow-relative turn rate ``u`` that varies along the
circle, eqs. (3.37) and (3.49). A turn-rate bound ``u_max`` (2.2) therefore puts a
lower bound on the feasible radius (Theorems 4-6).

Flows
-----
*steady*
    Uniform, time-invariant flow ``f = beta`` (real; a complex steady flow is the same
    problem after rotating the frame, so only ``|beta|`` matters for the bounds).
*rotating*
    Uniform flow ``f(t) = eta0 exp(i Omega t)`` of §3.1.3/§3.2.2, with the rotating
    course ``gamma' = gamma - Omega t`` (3.13).

Generalization to ``v0``
------------------------
With ``c = cos gamma'`` and ``R = sqrt(v0^2 - eta0^2 sin^2 gamma')`` the inertial speed
is ``s = eta0 c + R`` (2.15), the denominator of (2.11) is ``s - <e^{i gamma}, f> = R``
and, since ``f_dot = i Omega f``, ``<i e^{i gamma}, f_dot> = Omega eta0 c``. Hence

    u(gamma') = (omega0 s^2 - Omega eta0 c) / R,

which is (3.49)-(3.50) for ``v0 = 1`` and (3.37) for ``Omega = 0``. ``u`` depends on
``gamma'`` only through ``t = eta0 cos gamma'``; ``du/dt`` has the sign of
``omega0 g(t) - Omega (v0^2 - eta0^2)`` with ``g`` strictly increasing, so the only
interior critical point (it exists iff ``Omega/omega0`` lies in
``((v0-a)(2v0+a)/(v0+a), (v0+a)(2v0-a)/(v0-a))``, ``a = |eta0|``) is a minimum of
``sgn(omega0) u`` and never the maximum of ``|u|`` (one checks
``sgn(omega0) (u(t) + u(-a)) >= 0`` for ``sgn(omega0) Omega >= 0``, and ``u`` is
monotone otherwise). The maximum of ``|u|`` is therefore always at a critical point
``gamma' = 0`` or ``pi`` of (3.51)-(3.52):

    max |u| = (|omega0| (v0^2 + a^2) + a |2 v0 |omega0| - sgn(omega0) Omega|) / v0.

This coincides with the printed (3.47) only when ``sgn(omega0) Omega >= 0`` (and
``v0 = 1``); the printed case split ``2|omega0| > |Omega|`` must read
``2 v0 |omega0| > sgn(omega0) Omega``. For opposite signs of ``omega0`` and ``Omega``
(3.47) underestimates the requirement by ``2 a |Omega|`` (if ``2|omega0| > |Omega|``) or
``4 a |omega0|`` (otherwise). The functions below return the true maximum.

The required maximum ``|u|`` increases strictly with ``|omega0|`` (slope at least
``(v0 - a)^2 / v0 > 0``), so every turn-rate condition is equivalent to an upper bound
on ``|omega0|``, i.e. a lower bound on the radius; the conditions of Theorems 4-6 are
strict, so the smallest feasible radius is an infimum that is not attained.
"""

from __future__ import annotations

import math
from typing import Any, Literal

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.optimize import minimize_scalar

from flowfleet.core.errors import ConfigError, FeasibilityError

__all__ = [
    "lemma1_holds",
    "check_lemma1",
    "lemma1_admissible_radii",
    "required_turn_rate_steady",
    "required_turn_rate_rotating",
    "max_turn_rate_steady",
    "max_steering_steady",
    "argmax_turn_rate_steady",
    "max_turn_rate_rotating",
    "max_steering_rotating",
    "argmax_turn_rate_rotating",
    "numeric_max_turn_rate",
    "omega0_bound_steady",
    "omega0_bound_rotating",
    "theorem4_condition",
    "theorem5_condition",
    "theorem6_condition",
    "check_turn_rate_feasible",
    "smallest_feasible_radius",
    "feasible_radius_intervals",
    "feasibility_report",
]

FlowKind = Literal["steady", "rotating"]


# ---------------------------------------------------------------------------
# input validation
# ---------------------------------------------------------------------------


def _finite(value: Any, name: str, field: str | None = None) -> float:
    """Convert to float and refuse NaN/inf, naming the parameter."""
    try:
        x = float(value)
    except (TypeError, ValueError) as exc:
        raise ConfigError(field or name, f"{name} must be a real number, got {value!r}") from exc
    if not math.isfinite(x):
        raise ConfigError(field or name, f"{name} must be finite, got {x!r}")
    return x


def _check_v0(v0: Any) -> float:
    x = _finite(v0, "v0")
    if x <= 0.0:
        raise ConfigError("v0", f"speed relative to the flow must satisfy v0 > 0, got v0 = {x:.6g}")
    return x


def _check_flow(flow: Any, v0: float, name: str) -> float:
    """Flow magnitude |beta| or |eta0|; refuse |flow| >= v0 (moderate flow, eq. (2.4))."""
    x = _finite(flow, name, "flow")
    if abs(x) >= v0:
        raise ConfigError(
            "flow",
            f"moderate-flow assumption |f| < v0 (eq. (2.4)) violated: |{name}| = {abs(x):.6g}"
            f" >= v0 = {v0:.6g}; admissible |{name}| < {v0:.6g}",
        )
    return x


def _check_u_max(u_max: Any) -> float:
    x = _finite(u_max, "u_max")
    if x <= 0.0:
        raise ConfigError(
            "u_max", f"turn-rate bound must satisfy u_max > 0 (eq. (2.2)), got u_max = {x:.6g}"
        )
    return x


def _check_omega0(omega0: Any, field: str = "omega0") -> float:
    x = _finite(omega0, "omega0", field)
    if x == 0.0:
        raise FeasibilityError(
            field,
            "the circular control requires ω0 ≠ 0 (Theorem 1, eq. (3.6); radius |ω0|^-1 must be"
            " finite); admissible: any finite ω0 ≠ 0",
        )
    return x


def _check_radius(radius: Any) -> float:
    x = _finite(radius, "radius")
    if x <= 0.0:
        raise ConfigError(
            "radius", f"circle radius |ω0|^-1 must satisfy radius > 0, got radius = {x:.6g}"
        )
    return x


def _check_direction(direction: Any, Omega: float) -> int:
    """sgn(omega0); ``None`` means the sign of Omega (+1 when Omega = 0)."""
    if direction is None:
        return -1 if Omega < 0 else 1
    if direction not in (1, -1) or isinstance(direction, bool):
        raise ConfigError("direction", f"direction = sgn(ω0) must be +1 or -1, got {direction!r}")
    return int(direction)


# ---------------------------------------------------------------------------
# Lemma 1
# ---------------------------------------------------------------------------


def lemma1_holds(omega0: float, eta0: float, Omega: float, v0: float = 1.0) -> bool:
    """Whether (3.13) has no fixed point, Lemma 1, eq. (3.15).

    ``gamma'_dot = omega0 s(gamma') - Omega`` never vanishes iff
    ``Omega/omega0`` is outside the range ``[v0 - |eta0|, v0 + |eta0|]`` of ``s`` (3.14);
    for ``v0 = 1`` this is (3.15):
    ``|omega0| > sgn(omega0) Omega/(1 - |eta0|)`` or ``|omega0| < sgn(omega0) Omega/(1 + |eta0|)``.

    Parameters
    ----------
    omega0 : float
        Signed curvature of the circle (nonzero).
    eta0 : float
        Flow magnitude, ``|eta0| < v0``.
    Omega : float
        Rotation rate of the flow direction.
    v0 : float
        Speed relative to the flow.

    Returns
    -------
    bool
        True if the time-phase (3.19) is nonsingular.

    Raises
    ------
    FeasibilityError
        If ``omega0 == 0``.
    ConfigError
        For non-finite inputs or ``|eta0| >= v0``.
    """
    v0 = _check_v0(v0)
    a = abs(_check_flow(eta0, v0, "eta0"))
    Omega = _finite(Omega, "Omega")
    omega0 = _check_omega0(omega0)
    ratio = Omega / omega0
    return not (v0 - a <= ratio <= v0 + a)


def lemma1_admissible_radii(
    eta0: float, Omega: float, v0: float = 1.0, direction: int | None = None
) -> list[tuple[float, float]]:
    """Radii ``1/|omega0|`` allowed by Lemma 1, eq. (3.15), as open intervals.

    With ``sigma = sgn(omega0) Omega``: every radius if ``sigma <= 0``; otherwise
    ``(0, (v0 - |eta0|)/sigma)`` and ``((v0 + |eta0|)/sigma, inf)``.

    Parameters
    ----------
    eta0, Omega, v0 : float
        Rotating flow ``eta0 exp(i Omega t)`` and vehicle speed.
    direction : {+1, -1} or None
        ``sgn(omega0)``; None takes the sign of ``Omega``.
    """
    v0 = _check_v0(v0)
    a = abs(_check_flow(eta0, v0, "eta0"))
    Omega = _finite(Omega, "Omega")
    d = _check_direction(direction, Omega)
    sigma = d * Omega
    if sigma <= 0.0:
        return [(0.0, math.inf)]
    return [(0.0, (v0 - a) / sigma), ((v0 + a) / sigma, math.inf)]


def _lemma1_text(a: float, Omega: float, v0: float, d: int) -> str:
    sigma = d * Omega
    if sigma <= 0.0:
        return "every ω0 of this sign is admissible"
    return (
        f"admissible |ω0| > sgn(ω0)Ω/(v0-|η0|) = {sigma / (v0 - a):.6g} or"
        f" |ω0| < sgn(ω0)Ω/(v0+|η0|) = {sigma / (v0 + a):.6g}"
        f" (radius < {(v0 - a) / sigma:.6g} or radius > {(v0 + a) / sigma:.6g})"
    )


def check_lemma1(
    omega0: float,
    eta0: float,
    Omega: float,
    v0: float = 1.0,
    field: str = "control.omega0",
) -> None:
    """Raise unless Lemma 1, eq. (3.15), holds.

    Raises
    ------
    FeasibilityError
        Naming Lemma 1 / (3.15), the offending ``Omega/omega0`` and the admissible
        ``|omega0|`` ranges; also for ``omega0 == 0``.
    """
    omega0 = _check_omega0(omega0, field)
    if lemma1_holds(omega0, eta0, Omega, v0):
        return
    a = abs(float(eta0))
    d = 1 if omega0 > 0 else -1
    raise FeasibilityError(
        field,
        f"Lemma 1, eq. (3.15) violated: Ω/ω0 = {Omega / omega0:.6g} lies in the range"
        f" [v0-|η0|, v0+|η0|] = [{v0 - a:.6g}, {v0 + a:.6g}] of the inertial speed (3.14),"
        f" so (3.13) has a fixed point and the time-phase (3.19) is singular;"
        f" {_lemma1_text(a, float(Omega), float(v0), d)}",
    )


# ---------------------------------------------------------------------------
# required turn rate along the circle
# ---------------------------------------------------------------------------


def required_turn_rate_steady(
    gamma: ArrayLike, omega0: float, beta: float, v0: float = 1.0
) -> NDArray[np.float64]:
    """Turn rate u on a circle in the steady flow ``f = beta``, Lemma 2, eq. (3.37).

    ``u = omega0 s^2 / sqrt(v0^2 - beta^2 sin^2 gamma)``, ``s`` from (3.36)
    (``s = beta cos gamma + sqrt(v0^2 - beta^2 sin^2 gamma)``).

    Parameters
    ----------
    gamma : array_like
        Inertial course (rad).
    omega0 : float
        Signed curvature, radius ``1/|omega0|``.
    beta : float
        Real flow, ``|beta| < v0``.
    v0 : float
        Speed relative to the flow.
    """
    v0 = _check_v0(v0)
    beta = _check_flow(beta, v0, "beta")
    omega0 = _check_omega0(omega0)
    return _turn_rate_on_circle(gamma, omega0, beta, 0.0, v0)


def required_turn_rate_rotating(
    gamma_prime: ArrayLike, omega0: float, eta0: float, Omega: float, v0: float = 1.0
) -> NDArray[np.float64]:
    """Turn rate u on a circle in the rotating flow ``eta0 e^{i Omega t}``, eqs. (3.49)-(3.50).

    ``u = (omega0 s^2 - Omega eta0 cos gamma') / sqrt(v0^2 - eta0^2 sin^2 gamma')`` with
    ``s = eta0 cos gamma' + sqrt(v0^2 - eta0^2 sin^2 gamma')`` and ``gamma' = gamma - Omega t``.

    Parameters
    ----------
    gamma_prime : array_like
        Course relative to the flow direction (rad).
    omega0 : float
        Signed curvature, radius ``1/|omega0|``.
    eta0, Omega : float
        Flow magnitude (``|eta0| < v0``) and rotation rate.
    v0 : float
        Speed relative to the flow.
    """
    v0 = _check_v0(v0)
    eta0 = _check_flow(eta0, v0, "eta0")
    Omega = _finite(Omega, "Omega")
    omega0 = _check_omega0(omega0)
    return _turn_rate_on_circle(gamma_prime, omega0, eta0, Omega, v0)


def _turn_rate_on_circle(
    gamma_prime: ArrayLike, omega0: float, eta0: float, Omega: float, v0: float
) -> NDArray[np.float64]:
    """(3.49) with validated inputs; (3.37) when ``Omega = 0``."""
    g = np.asarray(gamma_prime, dtype=float)
    c = np.cos(g)
    root = np.sqrt(v0**2 - (eta0 * np.sin(g)) ** 2)
    s = eta0 * c + root
    return (omega0 * s**2 - Omega * eta0 * c) / root


# ---------------------------------------------------------------------------
# closed-form maxima
# ---------------------------------------------------------------------------


def max_turn_rate_steady(omega0: float, beta: float, v0: float = 1.0) -> float:
    """Maximum required |u| in a steady flow, Lemma 2, eqs. (3.33)/(3.38).

    ``max |u| = |omega0| (v0 + |beta|)^2 / v0``, i.e. ``|omega0| (1 + |beta|)^2`` for ``v0 = 1``,
    attained on the downstream course (see :func:`argmax_turn_rate_steady`).
    """
    v0 = _check_v0(v0)
    b = abs(_check_flow(beta, v0, "beta"))
    w = abs(_check_omega0(omega0))
    return w * (v0 + b) ** 2 / v0


def max_steering_steady(omega0: float, beta: float, v0: float = 1.0) -> float:
    """Steering ``nu_max = nu(u_max)`` in a steady flow, Lemma 2, eqs. (3.34)/(3.39).

    ``nu_max = |omega0| (v0 + |beta|) = u_max v0 / (v0 + |beta|)``. (The middle
    expression of the printed (3.39), ``u_max/(1 + |beta|)^2``, equals ``|omega0|``
    and is a misprint for ``u_max/(1 + |beta|)``.)
    """
    v0 = _check_v0(v0)
    b = abs(_check_flow(beta, v0, "beta"))
    w = abs(_check_omega0(omega0))
    return w * (v0 + b)


def argmax_turn_rate_steady(beta: float, v0: float = 1.0) -> float:
    """Course where the steady-flow |u| is largest, Lemma 2 (after eq. (3.38)).

    Returns ``0`` if ``beta >= 0`` and ``pi`` if ``beta < 0`` (``beta cos gamma = |beta|``:
    travelling with the flow). The printed text has the two cases swapped.
    """
    v0 = _check_v0(v0)
    b = _check_flow(beta, v0, "beta")
    return 0.0 if b >= 0.0 else math.pi


def _rotating_case1(w: float, sigma: float, v0: float) -> bool:
    """Whether the max is at the downstream point (3.51): ``2 v0 |omega0| > sgn(omega0) Omega``."""
    return 2.0 * v0 * w > sigma


def max_turn_rate_rotating(omega0: float, eta0: float, Omega: float, v0: float = 1.0) -> float:
    """True maximum of |u| over gamma' in a rotating flow, Lemma 3, eq. (3.47) corrected.

    From the critical points (3.51)-(3.52), generalized to ``v0``:
    ``u(0) = (omega0 (v0 + eta0)^2 - eta0 Omega)/v0`` and
    ``u(pi) = (omega0 (v0 - eta0)^2 + eta0 Omega)/v0``; the maximum of ``|u|`` over the whole
    circle is ``max(|u(0)|, |u(pi)|)`` (interior critical points are never the maximum,
    see the module docstring), i.e. with ``a = |eta0|``, ``sigma = sgn(omega0) Omega``::

        (|omega0| (v0 + a)^2 - a sigma) / v0   if 2 v0 |omega0| > sigma
        (|omega0| (v0 - a)^2 + a sigma) / v0   otherwise.

    Equal to the printed (3.47) iff ``sgn(omega0) Omega >= 0`` (for ``v0 = 1``); for
    opposite signs the printed formula is too small.
    """
    v0 = _check_v0(v0)
    eta0 = _check_flow(eta0, v0, "eta0")
    Omega = _finite(Omega, "Omega")
    omega0 = _check_omega0(omega0)
    u0 = (omega0 * (v0 + eta0) ** 2 - eta0 * Omega) / v0
    upi = (omega0 * (v0 - eta0) ** 2 + eta0 * Omega) / v0
    return max(abs(u0), abs(upi))


def max_steering_rotating(omega0: float, eta0: float, Omega: float, v0: float = 1.0) -> float:
    """Steering ``nu_max = nu(u_max)`` in a rotating flow, Lemma 3, eq. (3.48) corrected.

    ``nu = omega0 s`` at the maximizing course: ``|omega0| (v0 + |eta0|)`` if
    ``2 v0 |omega0| > sgn(omega0) Omega``, else ``|omega0| (v0 - |eta0|)``. The printed case
    split ``2|omega0| > |Omega|`` is right only for ``sgn(omega0) Omega >= 0`` and ``v0 = 1``.
    """
    v0 = _check_v0(v0)
    a = abs(_check_flow(eta0, v0, "eta0"))
    Omega = _finite(Omega, "Omega")
    omega0 = _check_omega0(omega0)
    w = abs(omega0)
    sigma = math.copysign(1.0, omega0) * Omega
    return w * (v0 + a) if _rotating_case1(w, sigma, v0) else w * (v0 - a)


def argmax_turn_rate_rotating(omega0: float, eta0: float, Omega: float, v0: float = 1.0) -> float:
    """Rotating course gamma' in ``{0, pi}`` where |u| is largest, Lemma 3 ((3.51)-(3.52)).

    The maximum is at ``eta0 cos gamma' = +|eta0|`` (with the flow) if
    ``2 v0 |omega0| > sgn(omega0) Omega`` and at ``eta0 cos gamma' = -|eta0|`` otherwise.
    """
    v0 = _check_v0(v0)
    eta0 = _check_flow(eta0, v0, "eta0")
    Omega = _finite(Omega, "Omega")
    omega0 = _check_omega0(omega0)
    sigma = math.copysign(1.0, omega0) * Omega
    downstream = _rotating_case1(abs(omega0), sigma, v0)
    with_flow = 0.0 if eta0 >= 0.0 else math.pi
    against = math.pi - with_flow
    return with_flow if downstream else against


def numeric_max_turn_rate(
    flow_kind: FlowKind,
    omega0: float,
    *,
    beta: float | None = None,
    eta0: float | None = None,
    Omega: float = 0.0,
    v0: float = 1.0,
    n: int = 4096,
    offset: float = 0.0,
    return_course: bool = False,
) -> float | tuple[float, float]:
    """Dense-grid maximum of |u| along the circle, refined with scipy, eqs. (3.37)/(3.49).

    Parameters
    ----------
    flow_kind : {"steady", "rotating"}
        Which turn-rate law to maximize: (3.37) with ``beta`` or (3.49) with ``eta0``, ``Omega``.
    omega0 : float
        Signed curvature.
    beta, eta0, Omega, v0 : float
        Flow parameters (``beta`` for steady flow, ``eta0`` and ``Omega`` for rotating).
    n : int
        Number of grid points on ``[0, 2 pi)``.
    offset : float
        Shift of the grid (rad), to test that the maximum is not an artefact of the grid.
    return_course : bool
        If True also return the maximizing course.

    Returns
    -------
    float or (float, float)
        ``max |u|`` (and the course gamma or gamma' where it occurs).
    """
    if flow_kind == "steady":
        if beta is None:
            raise ConfigError("beta", "flow_kind='steady' needs beta")

        def fun(g: ArrayLike) -> NDArray[np.float64]:
            return np.abs(required_turn_rate_steady(g, omega0, beta, v0))

    elif flow_kind == "rotating":
        if eta0 is None:
            raise ConfigError("eta0", "flow_kind='rotating' needs eta0")

        def fun(g: ArrayLike) -> NDArray[np.float64]:
            return np.abs(required_turn_rate_rotating(g, omega0, eta0, Omega, v0))

    else:
        raise ConfigError(
            "flow_kind", f"flow_kind must be 'steady' or 'rotating', got {flow_kind!r}"
        )
    if int(n) < 8:
        raise ConfigError("n", f"grid size must satisfy n >= 8, got {n!r}")
    n = int(n)
    h = 2.0 * math.pi / n
    grid = offset + h * np.arange(n)
    vals = fun(grid)
    i = int(np.argmax(vals))
    best_g, best = float(grid[i]), float(vals[i])
    res = minimize_scalar(
        lambda g: -float(fun(g)),
        bounds=(best_g - h, best_g + h),
        method="bounded",
        options={"xatol": 1e-12},
    )
    if res.success and -res.fun > best:
        best_g, best = float(res.x), float(-res.fun)
    best_g = best_g % (2.0 * math.pi)
    return (best, best_g) if return_course else best


# ---------------------------------------------------------------------------
# Theorems 4-6
# ---------------------------------------------------------------------------


def omega0_bound_steady(u_max: float, beta: float, v0: float = 1.0) -> float:
    """Supremum of admissible |omega0| in a steady flow, Theorem 4, eq. (3.40).

    ``|omega0| < v0 u_max / (v0 + |beta|)^2`` (``u_max/(1 + |beta|)^2`` for ``v0 = 1``).
    """
    u_max = _check_u_max(u_max)
    v0 = _check_v0(v0)
    b = abs(_check_flow(beta, v0, "flow"))
    return v0 * u_max / (v0 + b) ** 2


def omega0_bound_rotating(
    u_max: float, eta0: float, Omega: float, v0: float = 1.0, direction: int | None = None
) -> float:
    """Supremum of |omega0| with max |u| < u_max, rotating flow, Theorem 5, eq. (3.53) corrected.

    Inverts the (strictly increasing, piecewise linear) true maximum of
    :func:`max_turn_rate_rotating` in ``|omega0|``. With ``a = |eta0|`` and
    ``sigma = sgn(omega0) Omega``:

    * ``sigma <= 0``: ``(v0 u_max - a |Omega|)/(v0 + a)^2``;
    * ``sigma > 0`` and ``u_max >= sigma (v0^2 + a^2)/(2 v0^2)`` (the value at the case
      switch ``|omega0| = sigma/(2 v0)``): ``(v0 u_max + a sigma)/(v0 + a)^2``;
    * otherwise ``(v0 u_max - a sigma)/(v0 - a)^2``.

    Returns 0 when no ``omega0 != 0`` is feasible (``u_max <= a |Omega| / v0``).
    For ``sigma >= 0`` and ``v0 = 1`` this is (3.53) as printed.
    """
    u_max = _check_u_max(u_max)
    v0 = _check_v0(v0)
    a = abs(_check_flow(eta0, v0, "flow"))
    Omega = _finite(Omega, "Omega")
    d = _check_direction(direction, Omega)
    sigma = d * Omega
    if sigma <= 0.0:
        w = (v0 * u_max - a * abs(Omega)) / (v0 + a) ** 2
    elif u_max >= sigma * (v0**2 + a**2) / (2.0 * v0**2):
        w = (v0 * u_max + a * sigma) / (v0 + a) ** 2
    else:
        w = (v0 * u_max - a * sigma) / (v0 - a) ** 2
    return max(w, 0.0)


def theorem4_condition(omega0: float, beta: float, u_max: float, v0: float = 1.0) -> bool:
    """Turn-rate condition of Theorem 4 / Corollary 2, eqs. (3.40)/(3.46) (strict).

    ``|omega0| < v0 u_max / (v0 + |beta|)^2``.
    """
    w = abs(_check_omega0(omega0))
    return w < omega0_bound_steady(u_max, beta, v0)


def theorem5_condition(
    omega0: float, eta0: float, Omega: float, u_max: float, v0: float = 1.0
) -> bool:
    """Turn-rate condition of Theorem 5, eq. (3.53) corrected (strict).

    True iff the true maximum required turn rate (corrected (3.47)) is ``< u_max``;
    equivalently ``|omega0| <`` :func:`omega0_bound_rotating`. Identical to the printed
    (3.53) when ``sgn(omega0) Omega >= 0`` and ``v0 = 1``.
    """
    omega0 = _check_omega0(omega0)
    d = 1 if omega0 > 0 else -1
    return abs(omega0) < omega0_bound_rotating(u_max, eta0, Omega, v0, direction=d)


def theorem6_condition(
    omega0: float, eta0: float, Omega: float, u_max: float, v0: float = 1.0
) -> bool:
    """Condition of Theorem 6, eq. (3.54) and Lemma 1 (3.15): Theorem 5's condition and Lemma 1."""
    return theorem5_condition(omega0, eta0, Omega, u_max, v0) and lemma1_holds(
        omega0, eta0, Omega, v0
    )


def _fmt_radius(r: float) -> str:
    return "none (no radius is feasible)" if not math.isfinite(r) else f"{r:.6g}"


def check_turn_rate_feasible(
    omega0: float,
    u_max: float,
    *,
    beta: float | None = None,
    eta0: float | None = None,
    Omega: float = 0.0,
    timesplay: bool = False,
    v0: float = 1.0,
    field: str = "control.omega0",
) -> None:
    """Raise unless the circle of radius ``1/|omega0|`` is feasible with turn rate ``u_max``.

    Steady flow (``beta``): Theorem 4, eq. (3.40). Rotating flow (``eta0``, ``Omega``):
    Theorem 5, eq. (3.53) (corrected), and with ``timesplay`` Theorem 6, eq. (3.54), which
    adds Lemma 1 (3.15). ``timesplay`` with ``beta`` is Theorem 6 with ``Omega = 0``.

    Raises
    ------
    FeasibilityError
        Naming the theorem and equation, the required ``max |u|`` against the given
        ``u_max``, and the admissible ``|omega0|`` bound (smallest radius).
    ConfigError
        For invalid inputs (both or neither of ``beta``/``eta0``, ``beta`` with
        ``Omega != 0``, non-finite values, ``|flow| >= v0``, ``u_max <= 0``).
    """
    if (beta is None) == (eta0 is None):
        raise ConfigError("flow", "give exactly one of beta (steady flow) or eta0 (rotating flow)")
    omega0 = _check_omega0(omega0, field)
    u_max = _check_u_max(u_max)
    v0 = _check_v0(v0)
    Omega = _finite(Omega, "Omega")
    d = 1 if omega0 > 0 else -1
    if beta is not None:
        if Omega != 0.0:
            raise ConfigError(
                "Omega", "beta is a steady flow (Omega = 0); use eta0 for a rotating flow"
            )
        b = _check_flow(beta, v0, "beta")
        need = max_turn_rate_steady(omega0, b, v0)
        bound = omega0_bound_steady(u_max, b, v0)
        name = "Theorem 4, eq. (3.40)" if not timesplay else "Theorem 6, eq. (3.54)"
        lemma = "Lemma 2, eq. (3.33)"
        flow = b
    else:
        flow = _check_flow(eta0, v0, "eta0")
        need = max_turn_rate_rotating(omega0, flow, Omega, v0)
        bound = omega0_bound_rotating(u_max, flow, Omega, v0, direction=d)
        name = "Theorem 5, eq. (3.53)" if not timesplay else "Theorem 6, eq. (3.54)"
        lemma = "Lemma 3, eq. (3.47) (corrected)"
    if not abs(omega0) < bound:
        rmin = smallest_feasible_radius(u_max, flow, Omega, v0, timesplay=timesplay, direction=d)
        raise FeasibilityError(
            field,
            f"{name} violated: a circle of radius 1/|ω0| = {1.0 / abs(omega0):.6g} needs a"
            f" maximum turn rate max|u| = {need:.6g} ({lemma}) but u_max = {u_max:.6g} is"
            f" given (strict condition max|u| < u_max); admissible |ω0| < {bound:.6g},"
            f" i.e. radius > {1.0 / bound if bound > 0 else math.inf:.6g}"
            + (f"; smallest feasible radius {_fmt_radius(rmin)}" if timesplay else ""),
        )
    if timesplay and Omega != 0.0:
        try:
            check_lemma1(omega0, flow, Omega, v0, field)
        except FeasibilityError as exc:
            rmin = smallest_feasible_radius(u_max, flow, Omega, v0, timesplay=True, direction=d)
            raise FeasibilityError(
                field,
                f"Theorem 6, eq. (3.54) requires Lemma 1: {exc.message};"
                f" smallest feasible radius (turn rate and Lemma 1) {_fmt_radius(rmin)}",
            ) from None


# ---------------------------------------------------------------------------
# smallest radius and report
# ---------------------------------------------------------------------------


def feasible_radius_intervals(
    u_max: float,
    flow_speed: float,
    Omega: float = 0.0,
    v0: float = 1.0,
    timesplay: bool = False,
    direction: int | None = None,
) -> list[tuple[float, float]]:
    """Feasible radii ``1/|omega0|`` as disjoint open intervals (Theorems 4-6).

    Turn rate: radius ``> 1/|omega0|_sup`` (:func:`omega0_bound_steady`,
    :func:`omega0_bound_rotating`). With ``timesplay`` (Theorem 6) the Lemma 1 gap
    ``[(v0 - a)/sigma, (v0 + a)/sigma]`` (``sigma = sgn(omega0) Omega > 0``) is removed, which
    can leave two intervals. An empty list means nothing is feasible.
    """
    u_max = _check_u_max(u_max)
    v0 = _check_v0(v0)
    flow_speed = _check_flow(flow_speed, v0, "flow_speed")
    Omega = _finite(Omega, "Omega")
    d = _check_direction(direction, Omega)
    w = omega0_bound_rotating(u_max, flow_speed, Omega, v0, direction=d)
    if w <= 0.0:
        return []
    r_turn = 1.0 / w
    if not timesplay:
        return [(r_turn, math.inf)]
    out = []
    for lo, hi in lemma1_admissible_radii(flow_speed, Omega, v0, d):
        lo2 = max(lo, r_turn)
        if lo2 < hi:
            out.append((lo2, hi))
    return out


def smallest_feasible_radius(
    u_max: float,
    flow_speed: float,
    Omega: float = 0.0,
    v0: float = 1.0,
    timesplay: bool = False,
    direction: int | None = None,
) -> float:
    """Infimum of the feasible radii ``1/|omega0|`` (Theorems 4-6).

    Steady flow (``Omega = 0``): ``(v0 + |beta|)^2 / (v0 u_max)`` (Theorem 4, (3.40);
    ``(1 + |beta|)^2 / u_max`` for ``v0 = 1``). Rotating flow: inverse of the corrected
    (3.53) bound; with ``timesplay`` the set also has to satisfy Lemma 1 (3.15) and may be
    two disjoint intervals, in which case the infimum of the whole set (the lower end
    of the small-radius interval) is returned. The conditions are strict, so the returned
    radius itself is *not* feasible; every radius slightly above it is.

    Parameters
    ----------
    u_max : float
        Turn-rate bound, ``> 0``.
    flow_speed : float
        ``|beta|`` or ``|eta0|`` (sign ignored), ``< v0``.
    Omega : float
        Rotation rate of the flow (0 for steady flow).
    v0 : float
        Speed relative to the flow.
    timesplay : bool
        Also require Lemma 1 (Theorem 6).
    direction : {+1, -1} or None
        ``sgn(omega0)``; None means the sign of ``Omega`` (+1 if ``Omega = 0``).

    Returns
    -------
    float
        The infimum radius, ``math.inf`` if no radius is feasible.
    """
    iv = feasible_radius_intervals(u_max, flow_speed, Omega, v0, timesplay, direction)
    return iv[0][0] if iv else math.inf


def _condition_name(Omega: float, timesplay: bool) -> str:
    if timesplay:
        return "Theorem 6, eq. (3.54) (Theorem 5 and Lemma 1, eq. (3.15))"
    if Omega == 0.0:
        return "Theorem 4, eq. (3.40)"
    return "Theorem 5, eq. (3.53)"


def _required_max(w: float, d: int, flow: float, Omega: float, v0: float) -> tuple[float, float]:
    """(max |u|, nu_max) on the circle with |omega0| = w, sgn omega0 = d."""
    omega0 = d * w
    if Omega == 0.0:
        return max_turn_rate_steady(omega0, flow, v0), max_steering_steady(omega0, flow, v0)
    return (
        max_turn_rate_rotating(omega0, flow, Omega, v0),
        max_steering_rotating(omega0, flow, Omega, v0),
    )


def feasibility_report(
    u_max: float,
    flow_speed: float,
    Omega: float = 0.0,
    v0: float = 1.0,
    radius: float | None = None,
    timesplay: bool = False,
    direction: int | None = None,
) -> dict[str, Any]:
    """JSON-ready summary of the turn-rate feasibility of circles (§3.2).

    Parameters
    ----------
    u_max : float
        Turn-rate bound (2.2), ``0 < u_max < inf``.
    flow_speed : float
        ``|beta|`` (steady) or ``|eta0|`` (rotating), ``< v0`` (2.4).
    Omega : float
        Rotation rate of the flow direction; 0 for a steady flow.
    v0 : float
        Speed relative to the flow.
    radius : float or None
        If given (``> 0``), also evaluate this radius.
    timesplay : bool
        Use Theorem 6 (turn rate and Lemma 1) instead of Theorem 4/5.
    direction : {+1, -1} or None
        ``sgn(omega0)``; None means the sign of ``Omega`` (+1 if ``Omega = 0``).

    Returns
    -------
    dict
        Keys ``condition``, ``smallest_feasible_radius`` (None if nothing is feasible),
        ``max_abs_omega0``, ``nu_max`` (3.34)/(3.48) at that radius,
        ``feasible_radius_intervals`` (``[lo, hi]`` with ``hi = None`` for infinity),
        ``inputs``; with ``radius`` also ``radius``, ``omega0``, ``required_max_turn_rate``,
        ``turn_rate_condition_holds``, ``lemma1_holds`` (None if ``Omega == 0``),
        ``feasible`` and ``margin`` (``u_max`` minus the requirement).
    """
    u_max = _check_u_max(u_max)
    v0 = _check_v0(v0)
    flow = abs(_check_flow(flow_speed, v0, "flow_speed"))
    Omega = _finite(Omega, "Omega")
    d = _check_direction(direction, Omega)
    if radius is not None:
        radius = _check_radius(radius)
    iv = feasible_radius_intervals(u_max, flow, Omega, v0, timesplay, d)
    rmin = iv[0][0] if iv else math.inf
    report: dict[str, Any] = {
        "condition": _condition_name(Omega, timesplay),
        "flow_kind": "steady" if Omega == 0.0 else "rotating",
        "inputs": {
            "u_max": u_max,
            "flow_speed": flow,
            "Omega": Omega,
            "v0": v0,
            "timesplay": bool(timesplay),
            "direction": d,
        },
        "smallest_feasible_radius": rmin if math.isfinite(rmin) else None,
        "max_abs_omega0": 1.0 / rmin if math.isfinite(rmin) else 0.0,
        "nu_max": None,
        "required_max_turn_rate_at_smallest_radius": None,
        "feasible_radius_intervals": [[lo, hi if math.isfinite(hi) else None] for lo, hi in iv],
    }
    if math.isfinite(rmin):
        need, nu = _required_max(1.0 / rmin, d, flow, Omega, v0)
        report["nu_max"] = nu
        report["required_max_turn_rate_at_smallest_radius"] = need
    if radius is not None:
        w = 1.0 / radius
        need, nu = _required_max(w, d, flow, Omega, v0)
        turn_ok = w < omega0_bound_rotating(u_max, flow, Omega, v0, direction=d)
        l1 = None if Omega == 0.0 else lemma1_holds(d * w, flow, Omega, v0)
        report.update(
            {
                "radius": radius,
                "omega0": d * w,
                "required_max_turn_rate": need,
                "nu_max_at_radius": nu,
                "turn_rate_condition_holds": bool(turn_ok),
                "lemma1_holds": l1,
                "feasible": bool(turn_ok and (not timesplay or l1 is None or l1)),
                "margin": u_max - need,
            }
        )
    return report
