"""The compiled atan2 and (cos, sin) kernels against libm (flowfleet.core.trig)."""

from __future__ import annotations

import math

import numpy as np
import pytest
from numba import njit

from flowfleet.core.trig import TRIG_LIMIT, atan2_kernel, cos_sin_kernel


@njit(cache=False)
def _atan2_all(y, x):
    out = np.empty(y.size)
    for i in range(y.size):
        out[i] = atan2_kernel(y[i], x[i])
    return out


@njit(cache=False)
def _cos_sin_all(x):
    out = np.empty((2, x.size))
    for i in range(x.size):
        out[0, i], out[1, i] = cos_sin_kernel(x[i])
    return out


def _rng():
    return np.random.default_rng(20121215)


def test_atan2_is_within_a_few_ulp_of_libm_on_every_octant():
    rng = _rng()
    angle = rng.uniform(-math.pi, math.pi, 400_000)
    radius = 10.0 ** rng.uniform(-200, 200, angle.size)
    # octant boundaries and the reduction's switch at tan(pi/8) exactly
    edges = np.arange(-8, 9) * (math.pi / 8)
    angle = np.concatenate([angle, edges, np.nextafter(edges, 10), np.nextafter(edges, -10)])
    radius = np.concatenate([radius, np.ones(3 * edges.size)])
    y, x = radius * np.sin(angle), radius * np.cos(angle)
    got, want = _atan2_all(y, x), np.arctan2(y, x)
    rel = np.abs(got - want) / np.maximum(np.abs(want), np.finfo(float).tiny)
    assert rel.max() < 6e-16
    # unit vectors, as the loops pass them (e = v / |v|)
    y, x = np.sin(angle), np.cos(angle)
    np.testing.assert_allclose(_atan2_all(y, x), np.arctan2(y, x), rtol=6e-16, atol=0)


def test_atan2_small_ratios_keep_their_relative_accuracy():
    y = 10.0 ** np.linspace(-300, -1, 3000)
    x = np.ones_like(y)
    for sy, sx in ((1, 1), (-1, 1), (1, -1), (-1, -1)):
        got, want = _atan2_all(sy * y, sx * x), np.arctan2(sy * y, sx * x)
        np.testing.assert_allclose(got, want, rtol=6e-16, atol=0)


@pytest.mark.parametrize("y, x", [
    (0.0, 0.0), (-0.0, 0.0), (0.0, -0.0), (-0.0, -0.0), (0.0, 1.0), (-0.0, 1.0),
    (0.0, -1.0), (-0.0, -1.0), (1.0, 0.0), (-1.0, -0.0), (math.inf, 1.0),
    (1.0, math.inf), (1.0, -math.inf), (-1.0, -math.inf), (math.inf, math.inf),
    (-math.inf, -math.inf), (math.nan, 1.0), (1.0, math.nan), (1e308, 9e307),
    (-1e308, -1.7e308), (5e-324, 1.0), (1.0, 5e-324), (5e-324, 5e-324),
])
def test_atan2_special_values_are_libm_s(y, x):
    got = float(_atan2_all(np.array([y]), np.array([x]))[0])
    want = math.atan2(y, x)
    if math.isnan(want):
        assert math.isnan(got)
    else:
        assert got == pytest.approx(want, rel=6e-16, abs=0)
        assert math.copysign(1.0, got) == math.copysign(1.0, want)  # signed zeros


def test_cos_sin_are_within_3e_16_of_libm():
    rng = _rng()
    x = np.concatenate([rng.uniform(0.0, 2 * math.pi, 300_000),  # the time-phases
                        rng.uniform(-TRIG_LIMIT, TRIG_LIMIT, 300_000),
                        np.arange(-40, 41) * (math.pi / 4),  # the quadrant switches
                        np.nextafter(np.arange(-40, 41) * (math.pi / 4), 1e9),
                        10.0 ** rng.uniform(-300, 0, 10_000)])
    got = _cos_sin_all(x)
    assert np.max(np.abs(got[0] - np.cos(x))) < 3e-16
    assert np.max(np.abs(got[1] - np.sin(x))) < 3e-16
    # small arguments: the sine keeps its relative accuracy
    small = 10.0 ** np.linspace(-300, -2, 2000)
    np.testing.assert_allclose(_cos_sin_all(small)[1], np.sin(small), rtol=3e-16, atol=0)
    np.testing.assert_allclose(_cos_sin_all(-small)[1], np.sin(-small), rtol=3e-16, atol=0)


@pytest.mark.parametrize("x", [0.0, -0.0, math.inf, -math.inf, math.nan, TRIG_LIMIT,
                               np.nextafter(TRIG_LIMIT, math.inf), -3e7, 1e22])
def test_cos_sin_outside_the_fast_path_are_libm_s(x):
    c, s = _cos_sin_all(np.array([x]))[:, 0]
    for got, want in ((c, math.cos(x) if math.isfinite(x) else math.nan),
                      (s, math.sin(x) if math.isfinite(x) else math.nan)):
        if math.isnan(want):
            assert math.isnan(got)
        else:
            assert got == pytest.approx(want, rel=0, abs=3e-16)
            assert math.copysign(1.0, got) == math.copysign(1.0, want)
