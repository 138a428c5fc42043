"""The one cubic Hermite interpolation of the integrators, and ground contact on it.

`hermite` gives every dense output (the seed models' grid, the rigid model's
steps, the batch's landing point); `hermite_slope` its derivative.
`ground_crossing` (one step, bisection) and `cubic_root` (arrays of steps,
safeguarded Newton) find where the height's cubic meets the ground.
"""

from __future__ import annotations

import numpy as np


def hermite(y0, f0, y1, f1, h, s):
    """Cubic Hermite interpolant between (y0, f0) and (y1, f1) over a step h at s in [0, 1].

    f0 and f1 are the time derivatives at the ends. Floats or numpy arrays
    (broadcasting: s and h of shape (M, 1) against rows of shape (M, n)).
    """
    return ((1 + 2 * s) * (1 - s) ** 2 * y0 + s * (1 - s) ** 2 * h * f0
            + s * s * (3 - 2 * s) * y1 + s * s * (s - 1) * h * f1)


def hermite_slope(y0, f0, y1, f1, h, s):
    """Derivative of `hermite` with respect to s (same arguments; divide by h for the
    time derivative)."""
    return (6 * s * (s - 1) * (y0 - y1) + (1 - s) * (1 - 3 * s) * h * f0
            + s * (3 * s - 2) * h * f1)


# --- ground contact: where the height's cubic meets the ground ----------------------------


def ground_crossing(t0, y0, f0, t1, y1, f1, zg) -> float:
    """Time where the Hermite cubic of the height (component 2) crosses zg in [t0, t1]
    (bisection to 1e-12 s)."""
    a, b = t0, t1
    h = t1 - t0
    za = y0[2] - zg
    for _ in range(60):
        m = 0.5 * (a + b)
        zm = hermite(y0[2], f0[2], y1[2], f1[2], h, (m - t0) / h) - zg
        if (zm > 0) == (za > 0):
            a, za = m, zm
        else:
            b = m
        if b - a < 1e-12:
            break
    return 0.5 * (a + b)


def cubic_root(za, va, zb, vb, h):
    """s in [0, 1] where the Hermite cubic (za, va) -> (zb, vb) over h crosses 0 (arrays).

    za > 0 >= zb. Newton from the secant guess, kept inside the shrinking
    bracket (bisection when a Newton step would leave it), on the cubic's
    power-series coefficients in s. Each element stops on its own (step or
    bracket below 1e-13), so its root does not depend on the other elements of
    the arrays (a batch split over processes gives the same landing points).
    """
    hva = h * va
    hvb = h * vb
    c1 = hva
    c2 = 3.0 * (zb - za) - 2.0 * hva - hvb
    c3 = 2.0 * (za - zb) + hva + hvb
    d2 = 2.0 * c2
    d3 = 3.0 * c3
    lo = np.zeros_like(za)
    hi = np.ones_like(za)
    s = za / (za - zb)
    live = np.ones(np.shape(s), dtype=bool)
    for _ in range(50):
        f = za + s * (c1 + s * (c2 + s * c3))
        above = f > 0
        lo = np.where(live & above, s, lo)
        hi = np.where(live & ~above, s, hi)
        df = c1 + s * (d2 + s * d3)
        with np.errstate(divide="ignore", invalid="ignore"):
            sn = s - f / df
        bad = ~np.isfinite(sn) | (sn < lo) | (sn > hi)
        sn = np.where(bad, 0.5 * (lo + hi), sn)
        sn = np.where(live, sn, s)
        live &= ~((np.abs(sn - s) < 1e-13) | ((hi - lo) < 1e-13))
        s = sn
        if not live.any():
            break
    return s
