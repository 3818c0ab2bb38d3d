"""Compiled atan2 and (cos, sin) for the loops of :mod:`flowfleet.engines.compiled.loop`.

Inline replacements of the libm calls the time-splay laws make per vehicle and stage
(the course angle of (3.19), ``e^{i psi}`` of (3.30)), compiled without FMA contraction so
that the lane loop computes the general loop's bits; the ``*_select_kernel`` twins give the
same values without branches. docs/performance.md ("Compiled atan2 and sin/cos") says
why and how fast.

* :func:`atan2_kernel`: octant reduction of (x, y) to t in [-tan(pi/8), tan(pi/8)] with
  one division, then atan t = t + t^3 Q(t^2) (degree 10); relative error within a few
  ulp of the correctly rounded value (tests check < 6e-16 against ``math.atan2``).
* :func:`cos_sin_kernel`: Cody and Waite's reduction by pi/2 split in three doubles, then
  sin r = r + r^3 S(r^2) and cos r = 1 - r^2/2 + r^4 C(r^2) (degree 5 each) on
  |r| <= pi/4; absolute error < 3e-16 (tests check it) for |x| <= ``TRIG_LIMIT``.

Arguments outside the fast path (zeros, infinities, NaN, |x| > ``TRIG_LIMIT`` for the
sine and cosine, magnitudes near overflow for atan2) go to ``math`` itself, so the
special values are the libm ones. Q, S, C and the split of pi/2 come from
``scripts/fit_trig.py`` (least squares on Chebyshev nodes in 60-digit arithmetic).
The NumPy reference path keeps NumPy's own functions; the two paths agree to round-off.
"""

from __future__ import annotations

import math

from numba import njit

__all__ = ["atan2_kernel", "atan2_select_kernel", "cos_sin_kernel",
           "cos_sin_select_kernel", "TRIG_LIMIT"]

#: Largest |x| of the fast path of :func:`cos_sin_kernel`: the quadrant count k then has
#: fewer than 20 bits, so k * _P1 and k * _P2 (33-bit heads) are exact.
TRIG_LIMIT = 1.0e6

# atan t = t + t^3 Q(t^2), |t| <= tan(pi/8)
_Q0, _Q1, _Q2, _Q3, _Q4, _Q5 = (-0.3333333333333333, 0.19999999999995652,
                                -0.1428571428469138, 0.11111111017100327,
                                -0.0909090464769568, 0.07692184699371778)
_Q6, _Q7, _Q8, _Q9, _Q10 = (-0.06664531369805009, 0.05858311810501153,
                            -0.05086254885823143, 0.039253696320618564,
                            -0.01920252926841228)
# sin r = r + r^3 S(r^2), cos r = 1 - r^2/2 + r^4 C(r^2), |r| <= pi/4
_S0, _S1, _S2, _S3, _S4, _S5 = (-0.16666666666666666, 0.00833333333333095,
                                -0.0001984126983675979, 2.7557316103105014e-06,
                                -2.5051131947374594e-08, 1.5918135932869774e-10)
_C0, _C1, _C2, _C3, _C4, _C5 = (0.041666666666666664, -0.0013888888888887398,
                                2.4801587298766363e-05, -2.7557317272036996e-07,
                                2.087614632531677e-09, -1.1382636115964061e-11)
# pi/2 = _P1 + _P2 + _P3 (to 1e-37); _P1, _P2 with 33 significant bits
_P1, _P2, _P3 = 1.5707963267341256, 6.077100506303966e-11, 2.0222662487959506e-21
_TWO_OVER_PI = 0.6366197723675814
_PI_OVER_4 = 0.7853981633974483
_PI_OVER_2 = 1.5707963267948966
_TAN_PI_OVER_8 = 0.41421356237309503
#: Below this magnitude num + den of atan2's reduction cannot overflow.
_ATAN2_BIG = 1.0e300


@njit(cache=True, error_model="numpy", inline="always")
def _atan_series(t):
    """atan t = t + t^3 Q(t^2) for |t| <= tan(pi/8) (Estrin's scheme)."""
    z = t * t
    z2 = z * z
    z4 = z2 * z2
    p = (((_Q0 + _Q1 * z) + (_Q2 + _Q3 * z) * z2)
         + ((_Q4 + _Q5 * z) + (_Q6 + _Q7 * z) * z2) * z4
         + ((_Q8 + _Q9 * z) + _Q10 * z2) * (z4 * z4))
    return t + t * z * p


@njit(cache=True, error_model="numpy")
def atan2_kernel(y, x):
    """Angle of (x, y) in [-pi, pi], as ``math.atan2(y, x)`` to a few ulp; the course
    angle gamma of (2.1) from e^{i gamma}."""
    ax = abs(x)
    ay = abs(y)
    swap = ay > ax
    num = ax if swap else ay
    den = ay if swap else ax
    if not (den > 0.0 and den < _ATAN2_BIG):  # zeros, infinities, NaN in x, overflow
        return math.atan2(y, x)
    if num > _TAN_PI_OVER_8 * den:  # angle in (pi/8, pi/4]: pi/4 + atan t
        r = _PI_OVER_4 + _atan_series((num - den) / (num + den))
    else:
        r = 0.0 + _atan_series(num / den)
    if swap:
        r = _PI_OVER_2 - r
    if x < 0.0:
        r = math.pi - r
    return math.copysign(r, y)


@njit(cache=True, error_model="numpy", inline="always")
def atan2_select_kernel(y, x):
    """Angle of (x, y) in [-pi, pi], the same value as :func:`atan2_kernel` for (x, y) not
    both zero and below 1e300 in magnitude, without a branch (selects only, no libm
    fallback), so that a loop over SIMD lanes vectorizes; NaN in, NaN out. For unit
    vectors, the course directions e^{i gamma} of (2.1)."""
    ax = abs(x)
    ay = abs(y)
    swap = ay > ax
    num = ax if swap else ay
    den = ay if swap else ax
    mid = num > _TAN_PI_OVER_8 * den
    t = ((num - den) if mid else num) / ((num + den) if mid else den)
    r = (_PI_OVER_4 if mid else 0.0) + _atan_series(t)
    r = (_PI_OVER_2 - r) if swap else r
    r = (math.pi - r) if x < 0.0 else r
    return math.copysign(r, y)


@njit(cache=True, error_model="numpy", inline="always")
def _reduced_sin_cos(x):
    """(k, sin r, cos r) of x = k pi/2 + r, |r| <= pi/4 (Cody and Waite's reduction)."""
    k = math.floor(x * _TWO_OVER_PI + 0.5)
    r = ((x - k * _P1) - k * _P2) - k * _P3
    z = r * r
    z2 = z * z
    s = r + r * z * ((_S0 + _S1 * z) + ((_S2 + _S3 * z) + (_S4 + _S5 * z) * z2) * z2)
    c = 1.0 - 0.5 * z + z2 * ((_C0 + _C1 * z) + ((_C2 + _C3 * z) + (_C4 + _C5 * z) * z2) * z2)
    return k, s, c


@njit(cache=True, error_model="numpy", inline="always")
def cos_sin_kernel(x):
    """(cos x, sin x), as ``(math.cos(x), math.sin(x))`` to < 3e-16; e^{i psi} of the
    phase potential (3.30)."""
    if x == 0.0 or not abs(x) <= TRIG_LIMIT:  # signed zero, large, infinite or NaN
        return math.cos(x), math.sin(x)
    k, s, c = _reduced_sin_cos(x)
    q = int(k) & 3  # the quadrant: (cos, sin) of x = k pi/2 + r
    odd = q & 1
    sin_part = c if odd else s
    cos_part = s if odd else c
    return (cos_part * (1.0 - 2.0 * (((q + 1) >> 1) & 1)),
            sin_part * (1.0 - 2.0 * ((q >> 1) & 1)))


@njit(cache=True, error_model="numpy", inline="always")
def cos_sin_select_kernel(x):
    """(cos x, sin x), the same values as :func:`cos_sin_kernel` for |x| <= ``TRIG_LIMIT``
    (signed zeros included), without a branch or an integer (the quadrant k mod 4 in
    floating point), so that a loop over SIMD lanes vectorizes; NaN in, NaN out. Not for
    |x| > ``TRIG_LIMIT``. e^{i psi} of (3.30) and the rotating flows' e^{i Omega t}."""
    k, s, c = _reduced_sin_cos(x)
    q = k - 4.0 * math.floor(k * 0.25)  # k mod 4, exact
    odd = q == 1.0 or q == 3.0
    sin_part = c if odd else s
    cos_part = s if odd else c
    sin_value = -sin_part if q >= 2.0 else sin_part
    return (-cos_part if (q == 1.0 or q == 2.0) else cos_part,
            x if x == 0.0 else sin_value)  # sin(-0) = -0, as math.sin
