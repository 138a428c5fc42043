"""The numerical tools under the spin estimators against their plain definitions."""

from __future__ import annotations

import math

import numpy as np
import pytest

from host.flight.spin_fit import (
    LineFit,
    TwoLineFit,
    _dft_power,
    line_rss,
    minimize_bounded,
    nyquist_rad_s,
    two_line_rss,
)


def _signal(n=160, rate=100.0, seed=1):
    rng = np.random.default_rng(seed)
    t = np.arange(n) / rate + rng.uniform(0, 0.3 / rate, n)
    z = (2.0 * np.exp(-1j * 50.0 * t) + 0.7 * np.exp(1j * 46.5 * t) + 0.3 + 0.1 * t
         + rng.normal(0, 0.05, n) + 1j * rng.normal(0, 0.05, n))
    return t, z


@pytest.mark.parametrize(("f", "a", "b", "x_min"), [
    (lambda x: (x - 1.234567) ** 2, 0.0, 3.0, 1.234567),
    (lambda x: math.cosh(x + 0.5), -2.0, 1.0, -0.5),
    (lambda x: x, 2.0, 5.0, 2.0),                      # the minimum at the bound
    (lambda x: abs(x - 0.3), 0.0, 1.0, 0.3),           # a kink: golden steps only
])
def test_minimize_bounded_finds_the_minimum(f, a, b, x_min):
    x, fx = minimize_bounded(f, a, b, 1e-7)
    assert x == pytest.approx(x_min, abs=1e-5)
    assert fx == pytest.approx(f(x))
    assert a <= x <= b


def test_line_fit_rss_equals_the_full_least_squares():
    t, z = _signal()
    tau = t - 0.5 * (t[0] + t[-1])
    half = 0.5 * (t[-1] - t[0])
    nyq = nyquist_rad_s(t)
    lf = LineFit(tau, z, half, nyq)
    for s in (-50.0, -49.0, 48.0, 30.0, 120.0):   # 120: the wobble line aliased
        full = line_rss(tau, z, half, -s, 0.93 * s, nyq)[0]
        assert lf.rss(-s, 0.93 * s) == pytest.approx(full, rel=1e-9)
    pairs = [(-s, k * s) for s in (-50.0, 48.0, 120.0) for k in (0.85, 0.93, 1.05)]
    np.testing.assert_allclose(lf.rss_many(pairs), [lf.rss(a, b) for a, b in pairs], rtol=1e-9)


def test_two_line_fit_rss_equals_the_full_least_squares():
    t, z = _signal(n=200)
    fit = TwoLineFit(t, z)           # 200 samples: amplitudes drift, as two_line_rss's
    for s in (50.0, -50.0, 40.0):
        assert fit.rss(s, 1.93) == pytest.approx(two_line_rss(t, z, s, 1.93)[0], rel=1e-9)
    spins = np.linspace(45.0, 55.0, 7)
    np.testing.assert_allclose(fit.rss_many(spins, 1.93), [fit.rss(x, 1.93) for x in spins],
                               rtol=1e-9)
    # without drift: against a direct least squares of [e_a, e_b, 1]
    fit = TwoLineFit(t, z, drift=False)
    tm = 0.5 * (t[0] + t[-1])
    basis = np.column_stack([np.exp(1j * 0.93 * 50.0 * (t - tm)), np.exp(-1j * 50.0 * (t - tm)),
                             np.ones_like(t)])
    c, *_ = np.linalg.lstsq(basis, z, rcond=None)
    r = z - basis @ c
    assert fit.rss(50.0, 1.93) == pytest.approx(float(np.vdot(r, r).real), rel=1e-9)


@pytest.mark.parametrize("n_f", [1, 7, 64, 101])
def test_factorised_dft_equals_the_direct_sum(n_f):
    t, z = _signal(n=90)
    f0, step = -130.0, 0.9
    freqs = f0 + step * np.arange(n_f)
    direct = np.abs(np.exp(-1j * np.outer(freqs, t)) @ z) ** 2
    np.testing.assert_allclose(_dft_power(t, z, f0, step, n_f), direct, rtol=1e-9)
