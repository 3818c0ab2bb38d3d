"""Derive the polynomial coefficients and the split of pi/2 used by flowfleet.core.trig.

Each kernel of :mod:`flowfleet.core.trig` evaluates a polynomial on a reduced interval:

* atan t = t + t^3 Q(t^2) for |t| <= tan(pi/8),
* sin r = r + r^3 S(r^2) and cos r = 1 - r^2/2 + r^4 C(r^2) for |r| <= pi/4.

Q, S and C are fitted here by least squares on Chebyshev nodes of z = t^2 (or r^2) in
60-digit arithmetic (mpmath), not by a minimax (Remez) fit: at these degrees the fits'
own error is far below a double's rounding. The script prints them rounded to double,
with each fit's largest relative error of the approximated function (before the double
rounding of the kernel's own arithmetic). It
also prints pi/2 split into three doubles whose first two have 33 significant bits, so
that k * P1 and k * P2 are exact for the quadrant counts |k| < 2^20 the sin/cos reduction
accepts (Cody and Waite's reduction).

Run: ``python scripts/fit_trig.py`` (needs mpmath, which flowfleet itself does not).
"""

from __future__ import annotations

import struct

import mpmath as mp

mp.mp.dps = 60


def _fit(g, upper, degree: int, nodes: int = 300) -> list:
    """Least-squares polynomial of ``degree`` in z on [0, upper] fitting g(z)."""
    zs = [upper / 2 * (1 + mp.cos(mp.pi * (k + 0.5) / nodes)) for k in range(nodes)]
    a = mp.matrix(nodes, degree + 1)
    b = mp.matrix(nodes, 1)
    for i, z in enumerate(zs):
        for j in range(degree + 1):
            a[i, j] = z**j
        b[i] = g(z)
    c = mp.lu_solve(a.T * a, a.T * b)
    return [c[j] for j in range(degree + 1)]


def _poly(c, z):
    p = mp.mpf(0)
    for x in reversed(c):
        p = p * z + x
    return p


def _worst(c, value, exact, upper, samples: int = 4000) -> float:
    worst = mp.mpf(0)
    for k in range(1, samples + 1):
        z = upper * k / samples
        worst = max(worst, abs(value(_poly(c, z), z) / exact(z) - 1))
    return float(worst)


def _head(x, bits: int) -> float:
    """x rounded to double, then cut to its leading ``bits`` significant bits."""
    word = struct.unpack("<Q", struct.pack("<d", float(x)))[0]
    word &= ~((1 << (53 - bits)) - 1)
    return struct.unpack("<d", struct.pack("<Q", word))[0]


def main() -> None:
    t8 = mp.tan(mp.pi / 8) ** 2
    q4 = (mp.pi / 4) ** 2
    fits = {
        "ATAN (Q, degree 10)": (
            lambda z: (mp.atan(mp.sqrt(z)) - mp.sqrt(z)) / mp.sqrt(z) ** 3, t8, 10,
            lambda p, z: mp.sqrt(z) + mp.sqrt(z) ** 3 * p, lambda z: mp.atan(mp.sqrt(z))),
        "SIN (S, degree 5)": (
            lambda z: (mp.sin(mp.sqrt(z)) - mp.sqrt(z)) / mp.sqrt(z) ** 3, q4, 5,
            lambda p, z: mp.sqrt(z) + mp.sqrt(z) ** 3 * p, lambda z: mp.sin(mp.sqrt(z))),
        "COS (C, degree 5)": (
            lambda z: (mp.cos(mp.sqrt(z)) - 1 + z / 2) / z**2, q4, 5,
            lambda p, z: 1 - z / 2 + z**2 * p, lambda z: mp.cos(mp.sqrt(z))),
    }
    for name, (g, upper, degree, value, exact) in fits.items():
        c = _fit(lambda z, g=g: g(z) if z > 0 else g(mp.mpf(10) ** -30), upper, degree)
        print(f"{name}: relative error {_worst(c, value, exact, upper):.1e}")
        print("    " + ", ".join(repr(float(x)) for x in c))
    half_pi = mp.pi / 2
    p1 = _head(half_pi, 33)
    p2 = _head(half_pi - p1, 33)
    p3 = float(half_pi - p1 - p2)
    print(f"PIO2 split: {p1!r}, {p2!r}, {p3!r} "
          f"(remainder {float(half_pi - p1 - p2 - p3):.1e})")
    print(f"2/pi: {float(2 / mp.pi)!r}, pi/4: {float(mp.pi / 4)!r}, "
          f"tan(pi/8): {float(mp.tan(mp.pi / 8))!r}")


if __name__ == "__main__":
    main()
