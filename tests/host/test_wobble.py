"""Wobble amplitude and decay against the free-body model with a damping torque."""

from __future__ import annotations

import numpy as np
import pytest
from freebody_model import BodyThrow, recording

from host.flight.wobble import estimate_wobble
from host.recording import Recording


@pytest.mark.parametrize("rate", [0.4, 1.0, 2.5])
def test_decay_rate_and_release_amplitude(rate):
    p = BodyThrow(wobble_rad_s=3.0, damping_1_s=rate, duration_s=2.5, seed=int(rate * 10))
    w = estimate_wobble(recording(p))
    assert w.fit_ok, w.reason
    assert w.decay_1_s == pytest.approx(rate, rel=0.05)
    assert abs(w.decay_1_s - rate) < 4 * w.decay_sigma_1_s + 0.01
    assert w.release_rad_s == pytest.approx(3.0, rel=0.03)
    assert w.max_rad_s == pytest.approx(3.0, abs=0.1)


def test_constant_wobble_has_no_decay():
    w = estimate_wobble(recording(BodyThrow(wobble_rad_s=2.0, damping_1_s=0.0)))
    assert w.fit_ok
    assert abs(w.decay_1_s) < 0.02
    assert w.mean_rad_s == pytest.approx(2.0, rel=0.02)


def test_model_curve_follows_the_data():
    rec = recording(BodyThrow(wobble_rad_s=3.0, damping_1_s=1.0))
    w = estimate_wobble(rec)
    wxy = np.hypot(rec.gyro_rad_s[:, 0], rec.gyro_rad_s[:, 1])
    assert float(np.sqrt(np.mean((w.model(rec.t_s) - wxy) ** 2))) < 0.05


def test_faster_damping_gives_a_larger_rate():
    slow = estimate_wobble(recording(BodyThrow(damping_1_s=0.3)))
    fast = estimate_wobble(recording(BodyThrow(damping_1_s=1.5)))
    assert fast.decay_1_s > slow.decay_1_s + 0.5


def test_floor_is_fitted_when_wobble_decays_onto_a_constant():
    # a free nutation 2 exp(-2 t) (turning at +40 rad/s in the body frame) and a constant
    # forced precession 0.5 (turning at -50 rad/s): two lines, so |wxy| beats and the
    # powers add, |wxy|^2 = 4 exp(-4 t) + 0.25 on average
    t = np.linspace(0, 3, 121)
    z = 2.0 * np.exp(-2.0 * t) * np.exp(1j * 40 * t) + 0.5 * np.exp(-1j * 50 * t + 0.3j)
    g = np.column_stack([z.real, z.imag, np.full(t.size, -50.0)])
    w = estimate_wobble(_rec(t, g))
    assert w.floor_rad_s == pytest.approx(0.5, abs=0.05)
    # the beat (cross term 2 exp(-2 t) cos(90 t)) is correlated noise on the power:
    # within its sigma, which the lag-1 inflation keeps honest
    assert w.extrap_decay_1_s == pytest.approx(2.0, rel=0.15)
    # the reported decay is the power's without a floor: slower than the nutation's
    assert 0.3 < w.decay_1_s < 1.8
    assert w.release_rad_s == pytest.approx(np.sqrt(4.25), rel=0.06)
    assert abs(w.release_rad_s - np.sqrt(4.25)) < 3 * w.release_sigma_rad_s


def test_too_few_samples_and_all_clipped():
    t = np.linspace(0, 0.1, 5)
    w = estimate_wobble(_rec(t, np.ones((5, 3))))
    assert not w.fit_ok and "few samples" in w.reason
    clipped = _rec(t, np.ones((5, 3)), clip=True)
    w2 = estimate_wobble(clipped)
    assert not w2.fit_ok and np.isnan(w2.mean_rad_s)


def _rec(t, gyro, clip=False):
    n = t.size
    return Recording(source="t", session=1, t_s=t, seq=np.arange(n), acc_mps2=np.zeros((n, 3)),
                     gyro_rad_s=gyro, mag_T=None, acc_clip=np.zeros((n, 3), bool),
                     gyro_clip=np.full((n, 3), clip), nominal_rate_hz=None,
                     gyro_limit_rad_s=None)


def test_wobble_at_release_is_extrapolated_back_with_an_honest_sigma():
    # free body (Euler's equations integrated) with the wobble damped at 0.8 /s; the window
    # starts 0.1 s after the release, as measure_flight's does
    import sys
    from pathlib import Path
    sys.path.insert(0, str(Path(__file__).parent))
    from freebody_model import BodyThrow, recording
    pulls = []
    for seed in range(6):
        p = BodyThrow(spin_rad_s=-45.0, wobble_rad_s=2.0 + seed * 0.5, damping_1_s=0.8,
                      duration_s=2.5, seed=seed)
        rec = recording(p)
        i = int(np.searchsorted(rec.t_s, 0.1))
        w = estimate_wobble(rec.slice(i, rec.n), release_s=0.0)
        assert w.release_rad_s == pytest.approx(p.wobble_rad_s, rel=0.01)
        assert w.decay_1_s == pytest.approx(0.8, rel=0.05)
        # at the window's start it would be exp(-0.08) lower: 7.7 %
        assert estimate_wobble(rec.slice(i, rec.n)).release_rad_s < 0.95 * p.wobble_rad_s
        pulls.append((w.release_rad_s - p.wobble_rad_s) / w.release_sigma_rad_s)
    assert float(np.sqrt(np.mean(np.square(pulls)))) < 3.0


def test_wobble_at_the_window_start_is_the_rms_of_its_first_samples():
    # two lines that beat: |wxy| swings between 1 and 3, its rms is sqrt(1 + 4) = 2.236
    t = np.linspace(0, 2, 81)
    z = 2.0 * np.exp(1j * 46.0 * t) + 1.0 * np.exp(-1j * 50.0 * t)
    g = np.column_stack([z.real, z.imag, np.full(t.size, -50.0)])
    w = estimate_wobble(_rec(t, g))
    # over the whole window the fit of |wxy|^2 averages the beat out
    assert w.release_rad_s == pytest.approx(np.sqrt(5.0), rel=0.02)
    # nine samples (0.2 s at 40 Hz) of the beat: a few per cent, within the sigma
    assert w.start_rad_s == pytest.approx(np.sqrt(5.0), rel=0.1)
    assert abs(w.start_rad_s - np.sqrt(5.0)) < 3 * w.start_sigma_rad_s


def _two_lines(rate, spin=-45.0, ratio=1.93, k=25.0, n0=3.0, p0=0.8, dur=2.0, seed=0):
    """A nutation damped at k (turning at (ratio - 1) spin) and a slowly growing
    precession (at -spin), sampled at ``rate`` from the release at t = 0, with gyro noise."""
    rng = np.random.default_rng(seed)
    t = np.arange(1, int(dur * rate)) / rate + rng.uniform(-0.1, 0.1) / rate
    tau = t
    w = (n0 * np.exp((-k + 1j * (ratio - 1) * spin) * tau + 0.7j)
         + p0 * (1 + 0.8 * tau) * np.exp(-1j * spin * tau))
    w = w + rng.normal(0, 0.01, t.size) + 1j * rng.normal(0, 0.01, t.size)
    g = np.column_stack([w.real, w.imag, np.full(t.size, spin)])
    return _rec(t, g), abs(n0 * np.exp(0.7j) + p0)


@pytest.mark.parametrize("rate", [100.0, 200.0, 400.0])
def test_wobble_at_release_from_the_samples_after_it(rate):
    pulls = []
    for seed in range(4):
        rec, true = _two_lines(rate, k=15.0 + 10 * seed, seed=seed)
        win = rec.slice(int(np.searchsorted(rec.t_s, 0.1)), rec.n)
        w = estimate_wobble(win, release_s=0.0, early=rec, spin_rad_s=-45.0)
        assert w.release_method == "two-line"
        assert w.release_rad_s == pytest.approx(true, rel=0.05)
        pulls.append((w.release_rad_s - true) / w.release_sigma_rad_s)
        # the window alone cannot see the nutation damped away before it starts
        assert abs(w.extrap_release_rad_s / true - 1) > 0.2
    assert np.all(np.abs(pulls) <= 3.0), pulls


@pytest.mark.parametrize("rate", [25.0, 40.0])
def test_below_100_hz_the_wobble_at_release_is_fitted_to_the_first_samples(rate):
    # 7 (25 Hz) or 11 (40 Hz) samples in the 0.3 s after the release; a nutation damped
    # at 4-13 /s changes |w| by 15-40 % over one 25 Hz interval, which the sigma carries
    pulls = []
    for seed in range(4):
        k = 4.0 + 3 * seed
        rec, true = _two_lines(rate, k=k, seed=seed)
        win = rec.slice(int(np.searchsorted(rec.t_s, 0.1)), rec.n)
        w = estimate_wobble(win, release_s=0.0, early=rec, spin_rad_s=-45.0)
        assert w.release_method == "two-line"
        assert np.isfinite(w.release_rad_s), w.reason
        assert w.release_rad_s == pytest.approx(true, rel=0.05)
        assert w.two_line_rad_s == w.release_rad_s
        pulls.append((w.release_rad_s - true) / w.release_sigma_rad_s)
        # the release time's interval dominates the sigma at these rates
        assert w.release_sigma_rad_s > 0.5 * (np.exp(k / rate) - 1) * true
    assert np.all(np.abs(pulls) <= 3.0), pulls


@pytest.mark.parametrize("spin", [110.0, -81.4])
def test_aliased_lines_at_25_hz_are_fitted_where_they_fall_or_left_undecided(spin):
    # spin 110: the nutation at 0.93 x 110 = 102 rad/s (16 Hz) and the precession (17.5 Hz)
    # are both above 25 Hz's Nyquist rate; spin -81.4: r spin = 2 pi 25, the two lines
    # fall on one another and separate only through the nutation's decay
    for seed in range(3):
        rec, true = _two_lines(25.0, spin=spin, k=6.0, seed=seed)
        win = rec.slice(int(np.searchsorted(rec.t_s, 0.1)), rec.n)
        w = estimate_wobble(win, release_s=0.0, early=rec, spin_rad_s=spin)
        assert w.release_method == "two-line"
        if np.isfinite(w.release_rad_s):
            assert abs(w.release_rad_s - true) <= 3.0 * w.release_sigma_rad_s
        else:
            assert "undecided" in w.reason
        if spin > 0:
            assert w.release_rad_s == pytest.approx(true, rel=0.05)


def test_a_wobble_decaying_within_a_sample_is_undecided_not_a_confident_number():
    # damped at 60 /s: one 25 Hz interval is a factor exp(2.4) = 11 in |w|
    rec, _ = _two_lines(25.0, k=60.0)
    win = rec.slice(int(np.searchsorted(rec.t_s, 0.1)), rec.n)
    w = estimate_wobble(win, release_s=0.0, early=rec, spin_rad_s=-45.0)
    assert w.release_method == "two-line"
    assert np.isnan(w.release_rad_s) and np.isnan(w.release_sigma_rad_s)
    assert "undecided" in w.reason and "samples" in w.reason
    # the fit's own value stays on record with a sigma larger than itself
    assert w.two_line_sigma_rad_s > w.two_line_rad_s > 0
    # the window's fit is still there
    assert np.isfinite(w.start_rad_s) and np.isfinite(w.decay_1_s)


def test_no_usable_samples_after_the_release_is_undecided():
    rec, _ = _two_lines(40.0)
    win = rec.slice(int(np.searchsorted(rec.t_s, 0.1)), rec.n)
    early = rec.slice(0, int(np.searchsorted(rec.t_s, 0.3)))
    clipped = Recording(**{**early.__dict__, "gyro_clip": np.ones((early.n, 3), bool)})
    w = estimate_wobble(win, release_s=0.0, early=clipped, spin_rad_s=-45.0)
    assert np.isnan(w.release_rad_s) and np.isnan(w.two_line_rad_s)
    assert "undecided" in w.reason and "usable gyro samples" in w.reason
    assert np.isfinite(w.extrap_release_rad_s)
    # without a spin at release no fit either
    w = estimate_wobble(win, release_s=0.0, early=rec, spin_rad_s=float("nan"))
    assert np.isnan(w.release_rad_s) and "no spin at release" in w.reason


def test_without_the_samples_after_the_release_the_window_is_extrapolated():
    rec, _ = _two_lines(40.0)
    win = rec.slice(int(np.searchsorted(rec.t_s, 0.1)), rec.n)
    w = estimate_wobble(win, release_s=0.0)
    assert w.release_method == "extrapolated"
    assert w.release_rad_s == w.extrap_release_rad_s
    assert "extrapolated" in w.reason and np.isnan(w.two_line_rad_s)
