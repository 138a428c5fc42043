"""The fitting tools under the spin estimators: no estimator in here, only the curves.

- :func:`fit_sinusoid` (:class:`SinusoidFit`): a sinusoid on a polynomial
  baseline, started from a Lomb-Scargle periodogram (the accelerometer fit);
- :func:`phase_slope` / :func:`phase_curve`: the mean rate of an unwrapped
  ``atan2(y, x)`` phase (the gyro and magnetometer phases);
- :func:`two_line_components` / :func:`two_line_rss`: the body-frame wobble
  vector as a free-nutation line plus a forced-precession line;
- small helpers shared by the estimators of ``host.flight.spin_methods``
  (angle wrapping, the lag-1 inflation of sigmas, the weighted mean, the
  Nyquist rate, the circle fit of the magnetometer's hard iron).

Split out of ``host.spin`` unchanged; ``host.flight.spin`` is the public face.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

# scipy is imported lazily, inside fit_sinusoid (the only user here): importing it
# costs about a second of every `host` start-up, and the estimators run on numpy alone


@dataclass(frozen=True)
class SinusoidFit:
    """``amp sin(omega tau + chirp tau^2 + phase) + sum_j baseline[j] tau^j``, tau = t - t_ref.

    With ``baseline`` of degree 1 and ``chirp = 0`` this is the seed's
    ``k1 sin(k2 (t-a) + k3) + k4 + k5 (t-a)``. ``t_ref`` is the middle of the
    window, so ``omega`` is the mean rate over the window even when the rate
    drifts (the chirp term takes the drift).
    """

    t_ref: float
    amp: float                       # >= 0
    omega: float                     # > 0, rad/s
    phase: float
    chirp: float                     # rad/s^2 / 2 (half the rate change per second)
    baseline: tuple                  # polynomial coefficients, increasing powers of tau
    omega_sigma: float
    rms: float                       # residual rms
    n: int

    def __call__(self, t: np.ndarray) -> np.ndarray:
        tau = np.asarray(t, dtype=float) - self.t_ref
        base = np.polyval(self.baseline[::-1], tau)
        return self.amp * np.sin(self.omega * tau + self.chirp * tau**2 + self.phase) + base

    def phase_at(self, t: float) -> float:
        tau = t - self.t_ref
        return self.omega * tau + self.chirp * tau**2 + self.phase


def _wrap(x):
    """Angle(s) into [-pi, pi)."""
    return (np.asarray(x) + np.pi) % (2.0 * np.pi) - np.pi


def _ar1_inflation(resid: np.ndarray) -> float:
    """sqrt((1 + rho) / (1 - rho)) for the lag-1 autocorrelation rho of residuals.

    Least-squares covariances assume independent residuals; correlated ones
    (unmodelled slow drifts) carry fewer independent samples, so the sigmas
    are scaled up by this factor (rho clipped to [0, 0.95]).
    """
    r = np.asarray(resid, dtype=float) - np.mean(resid)
    den = float(np.dot(r, r))
    if r.size < 3 or den <= 0.0:
        return 1.0
    rho = float(np.dot(r[:-1], r[1:]) / den)
    rho = min(max(rho, 0.0), 0.95)
    return math.sqrt((1.0 + rho) / (1.0 - rho))


def nyquist_rad_s(t_s: np.ndarray) -> float:
    """pi / (median sample interval): the highest rate a phase can follow."""
    dt = np.diff(np.asarray(t_s, dtype=float))
    dt = dt[dt > 0]
    if dt.size == 0:
        return float("nan")
    return float(np.pi / np.median(dt))


def fit_sinusoid(t_s: np.ndarray, y: np.ndarray, omega_min: float, omega_max: float,
                 baseline_degree: int = 3, chirp: bool = True,
                 oversample: int = 10) -> SinusoidFit | None:
    """Fit a sinusoid on a polynomial baseline to ``y(t)``; None if there is no usable peak.

    The start frequency is the highest Lomb-Scargle peak in
    [omega_min, omega_max] (angular, rad/s) of the baseline-removed data.
    ``baseline_degree=1, chirp=False`` is the seed's exact form; the default
    (cubic baseline, linear rate drift) follows the slow change of the
    centripetal term and of the spin over a long flight.
    """
    from scipy.optimize import least_squares
    from scipy.signal import lombscargle

    t = np.asarray(t_s, dtype=float)
    y = np.asarray(y, dtype=float)
    ok = np.isfinite(t) & np.isfinite(y)
    t, y = t[ok], y[ok]
    n = t.size
    deg = int(baseline_degree)
    n_par = 3 + (deg + 1) + (1 if chirp else 0)
    if n < n_par + 4 or not omega_max > omega_min > 0:
        return None
    t_ref = 0.5 * (float(t[0]) + float(t[-1]))
    tau = t - t_ref
    span = float(t[-1] - t[0])
    if span <= 0:
        return None
    scale = max(abs(float(tau[0])), abs(float(tau[-1])))
    powers = np.vander(tau / scale, deg + 1, increasing=True)
    base_c, *_ = np.linalg.lstsq(powers, y, rcond=None)
    yd = y - powers @ base_c
    if not np.any(np.abs(yd) > 1e-12 * max(1.0, float(np.max(np.abs(y))))):
        return None
    n_freq = max(64, int(oversample * span * (omega_max - omega_min) / (2 * np.pi)) + 1)
    omegas = np.linspace(omega_min, omega_max, n_freq)
    power = lombscargle(tau, yd, omegas, floating_mean=True)
    w0 = float(omegas[int(np.argmax(power))])
    # amplitude and phase at w0 by linear least squares
    basis = np.column_stack([np.sin(w0 * tau), np.cos(w0 * tau), powers])
    c, *_ = np.linalg.lstsq(basis, y, rcond=None)
    x0 = [math.hypot(c[0], c[1]), w0, math.atan2(c[1], c[0])]
    x0 += [0.0] if chirp else []
    x0 += list(c[2:])

    def unpack(k):
        ch = k[3] if chirp else 0.0
        return k[0], k[1], k[2], ch, k[4 if chirp else 3:]

    def resid(k):
        amp, om, ph, ch, bc = unpack(k)
        return amp * np.sin(om * tau + ch * tau**2 + ph) + powers @ bc - y

    try:
        sol = least_squares(resid, np.array(x0), method="lm", x_scale="jac")
    except (ValueError, np.linalg.LinAlgError):
        return None
    k = sol.x.copy()
    if not np.all(np.isfinite(k)) or k[1] <= 0 or not omega_min * 0.8 <= k[1] <= omega_max * 1.05:
        return None
    r = sol.fun
    s2 = float(np.dot(r, r)) / max(n - n_par, 1)
    try:
        cov = np.linalg.inv(sol.jac.T @ sol.jac) * s2
    except np.linalg.LinAlgError:
        return None
    om_sigma = math.sqrt(max(float(cov[1, 1]), 0.0)) * _ar1_inflation(r)
    amp, om, ph, ch, bc = unpack(k)
    if amp < 0:
        amp, ph = -amp, ph + np.pi
    bc = np.asarray(bc) / scale ** np.arange(deg + 1)
    return SinusoidFit(t_ref=t_ref, amp=float(amp), omega=float(om), phase=float(_wrap(ph)),
                       chirp=float(ch), baseline=tuple(float(v) for v in bc),
                       omega_sigma=float(om_sigma), rms=float(math.sqrt(s2)), n=n)


def _weighted_mean(values, sigmas) -> tuple[float, float, float]:
    """Inverse-variance mean, its sigma inflated by the Birge ratio, and chi2/dof."""
    v = np.asarray(values, dtype=float)
    s = np.asarray(sigmas, dtype=float)
    ok = np.isfinite(v) & np.isfinite(s) & (s > 0)
    if not ok.any():
        return float("nan"), float("nan"), float("nan")
    v, s = v[ok], s[ok]
    w = 1.0 / s**2
    mean = float(np.sum(w * v) / np.sum(w))
    sigma = float(math.sqrt(1.0 / np.sum(w)))
    if v.size < 2:
        return mean, sigma, float("nan")
    chi2_dof = float(np.sum(w * (v - mean) ** 2) / (v.size - 1))
    return mean, sigma * math.sqrt(max(1.0, chi2_dof)), chi2_dof


def phase_slope(t_s: np.ndarray, x: np.ndarray, y: np.ndarray, mask: np.ndarray,
                quadratic: bool = True, clip_sigmas: float = 4.0,
                phase_offset: np.ndarray | None = None) -> dict | None:
    """Mean rate of the unwrapped ``atan2(y, x)`` over the samples in ``mask``.

    Unwrapping across skipped samples uses a first rate estimate (the median
    phase step per second of neighbouring used samples), so gaps in the mask
    are bridged as long as that rate is right. The phase is fitted by weighted
    least squares (weights ``x^2 + y^2``: phase noise goes as 1/amplitude)
    with ``a + b tau + c tau^2``, tau from the middle of the used span, so
    ``b`` is the mean rate over the span even when the rate drifts
    (``quadratic=False``: a straight line). Samples more than ``clip_sigmas``
    robust sigmas off the curve are dropped and the fit repeated (twice at
    most). ``phase_offset`` (one value per sample) is subtracted from the
    unwrapped phase before the fit. Returns None with fewer than 8 usable samples.
    """
    idx = np.flatnonzero(mask)
    if idx.size < 8:
        return None
    t = np.asarray(t_s, dtype=float)[idx]
    z = np.asarray(x, dtype=float)[idx] + 1j * np.asarray(y, dtype=float)[idx]
    dt = np.diff(t)
    step = np.angle(z[1:] * np.conj(z[:-1]))
    neighbours = np.diff(idx) == 1
    if np.count_nonzero(neighbours) >= 4:
        rough = float(np.median(step[neighbours] / dt[neighbours]))
    else:
        rough = float(np.median(step / dt))
    inc = rough * dt + _wrap(step - rough * dt)
    phase = np.concatenate([[np.angle(z[0])], np.angle(z[0]) + np.cumsum(inc)])
    if phase_offset is not None:
        phase = phase - np.asarray(phase_offset, dtype=float)[idx]
    w_all = np.abs(z) ** 2
    w_all = w_all / np.mean(w_all)
    t_ref = 0.5 * (float(t[0]) + float(t[-1]))
    half = max(0.5 * float(t[-1] - t[0]), 1e-9)
    u = (t - t_ref) / half
    basis = np.column_stack([np.ones_like(u), u, u * u] if quadratic else [np.ones_like(u), u])
    keep = np.ones(t.size, dtype=bool)
    for _ in range(3):
        if np.count_nonzero(keep) < basis.shape[1] + 6:
            return None
        sw = np.sqrt(w_all[keep])
        coef, *_ = np.linalg.lstsq(basis[keep] * sw[:, None], phase[keep] * sw, rcond=None)
        res = phase - basis @ coef
        rw = res[keep] * sw
        robust = 1.4826 * float(np.median(np.abs(rw - np.median(rw))))
        new_keep = np.abs(res * np.sqrt(w_all)) <= clip_sigmas * max(robust, 1e-6)
        if np.array_equal(new_keep, keep):
            break
        keep = new_keep
    sw = np.sqrt(w_all[keep])
    a_w = basis[keep] * sw[:, None]
    res_k = (phase[keep] - basis[keep] @ coef) * sw
    dof = max(int(np.count_nonzero(keep)) - basis.shape[1], 1)
    s2 = float(np.dot(res_k, res_k)) / dof
    try:
        cov = np.linalg.inv(a_w.T @ a_w) * s2
    except np.linalg.LinAlgError:
        return None
    infl = _ar1_inflation(phase[keep] - basis[keep] @ coef)
    slope = float(coef[1] / half)
    sigma = math.sqrt(max(float(cov[1, 1]), 0.0)) / half * infl
    rate_change = float(2.0 * coef[2] / half**2) if quadratic else 0.0
    coef_t = tuple(float(c) / half**k for k, c in enumerate(coef))   # in powers of (t - t_ref)
    return dict(slope=slope, sigma=sigma, t=t, phase=phase, t_ref=t_ref, coef=coef_t,
                rate_change_rad_s2=rate_change, rms=math.sqrt(s2), n=int(np.count_nonzero(keep)),
                inliers=float(np.mean(keep)), keep=keep, rough=rough)


def phase_curve(fit: dict, t: np.ndarray) -> np.ndarray:
    """The fitted phase curve of :func:`phase_slope` at times ``t``."""
    tau = np.asarray(t, dtype=float) - fit["t_ref"]
    return sum(c * tau**k for k, c in enumerate(fit["coef"]))


def _runs(mask: np.ndarray, max_gap: int) -> list[tuple[int, int]]:
    """[start, stop) of True runs, bridging False gaps of up to ``max_gap`` samples."""
    idx = np.flatnonzero(mask)
    if idx.size == 0:
        return []
    breaks = np.flatnonzero(np.diff(idx) > max_gap + 1)
    starts = np.concatenate([[idx[0]], idx[breaks + 1]])
    stops = np.concatenate([idx[breaks] + 1, [idx[-1] + 1]])
    return list(zip(starts.tolist(), stops.tolist(), strict=True))


MAX_PHASE_RMS_RAD = 0.6      # a phase fit with a larger residual rms is not a rotation
MIN_INLIERS = 0.7            # ... nor one that had to drop more than 30 % of its samples


def _phase_quality(fit: dict) -> str:
    if fit["rms"] > MAX_PHASE_RMS_RAD:
        return f"phase not smooth (rms {fit['rms']:.2f} rad)"
    if fit["inliers"] < MIN_INLIERS:
        return f"phase has {100 * (1 - fit['inliers']):.0f} % outliers"
    return ""


def two_line_rss(t_s: np.ndarray, z: np.ndarray, spin: float, inertia_ratio: float):
    """Fit of the body-frame wobble vector z = wx + i wy with both lines of a spinning disc.

    ``(a0 + a1 u) exp(i (r-1) s t) + (b0 + b1 u) exp(-i s t) + c0 + c1 u``:
    free nutation (turns at (I3/I1 - 1) s), forced precession (a transverse
    rate fixed in the world, e.g. from the aerodynamic pitching moment, turns
    at -s) and a slowly changing bias; u is time scaled to [-1, 1]. Returns
    (residual sum of squares, rms amplitude of the free line, of the forced line).
    """
    free, forced, res = two_line_components(t_s, z, spin, inertia_ratio)
    amp_a = float(np.sqrt(np.mean(np.abs(free) ** 2)))
    amp_b = float(np.sqrt(np.mean(np.abs(forced) ** 2)))
    return float(np.vdot(res, res).real), amp_a, amp_b


def two_line_components(t_s: np.ndarray, z: np.ndarray, spin: float, inertia_ratio: float,
                        drift: bool | None = None):
    """The free-nutation and forced-precession parts of z (complex, per sample) and the residual.

    ``drift`` (default: with 32 samples or more) lets each amplitude change
    linearly over the window; without it the amplitudes are constant (three
    complex unknowns instead of six, for short flights).
    """
    t = np.asarray(t_s, dtype=float)
    if drift is None:
        drift = t.size >= 32
    tm = 0.5 * (t[0] + t[-1])
    u = (t - tm) / max(0.5 * (t[-1] - t[0]), 1e-9)
    ea = np.exp(1j * (inertia_ratio - 1.0) * spin * (t - tm))
    eb = np.exp(-1j * spin * (t - tm))
    if drift:
        basis = np.column_stack([ea, u * ea, eb, u * eb, np.ones_like(u), u])
        fa, fb = slice(0, 2), slice(2, 4)
    else:
        basis = np.column_stack([ea, eb, np.ones_like(u)])
        fa, fb = slice(0, 1), slice(1, 2)
    coef, *_ = np.linalg.lstsq(basis, z, rcond=None)
    return basis[:, fa] @ coef[fa], basis[:, fb] @ coef[fb], z - basis @ coef


def _refine_line(t, z, guess, r, span):
    """Minimise two_line_rss over spin within +-3 % of ``guess``; (spin, rss, sigma, a, b)."""
    lo, hi = sorted((0.97 * guess, 1.03 * guess))
    # about 8 grid points per resolution width 2 pi / span (at most 61)
    n_grid = int(min(max(0.06 * abs(guess) * span / (2 * np.pi) * 8 + 3, 9), 61))
    grid = np.linspace(lo, hi, n_grid)
    fit = TwoLineFit(t, z)
    rss = fit.rss_many(grid, r)
    i = int(np.argmin(rss))
    best, _ = minimize_bounded(lambda g: fit.rss(g, r), float(grid[max(i - 1, 0)]),
                               float(grid[min(i + 1, grid.size - 1)]), 1e-6)
    f0, amp_a, amp_b = two_line_rss(t, z, best, r)
    h = np.pi / (20.0 * span)
    curv = (two_line_rss(t, z, best + h, r)[0] - 2 * f0 + two_line_rss(t, z, best - h, r)[0]) / h**2
    s2 = f0 / max(2 * t.size - 12, 1)
    sigma = math.sqrt(2.0 * s2 / curv) if curv > 0 else float("nan")
    return best, f0, sigma, amp_a, amp_b


_GOLDEN = 0.5 * (3.0 - math.sqrt(5.0))


def minimize_bounded(f, a: float, b: float, xatol: float,
                     max_iter: int = 200) -> tuple[float, float]:
    """Minimum of a scalar function on [a, b] by Brent's method; (x, f(x)).

    Golden-section steps, parabolic steps where the last three points allow
    (R. P. Brent, Algorithms for Minimization without Derivatives, 1973, ch. 5),
    until the bracket is within ``xatol`` (plus a relative 1.5e-8) of the point.
    """
    x = w = v = a + _GOLDEN * (b - a)
    fx = fw = fv = f(x)
    d = e = 0.0
    for _ in range(max_iter):
        m = 0.5 * (a + b)
        tol1 = 1.5e-8 * abs(x) + xatol / 3.0
        tol2 = 2.0 * tol1
        if abs(x - m) <= tol2 - 0.5 * (b - a):
            break
        golden = True
        if abs(e) > tol1:
            r = (x - w) * (fx - fv)
            q = (x - v) * (fx - fw)
            p = (x - v) * q - (x - w) * r
            q = 2.0 * (q - r)
            if q > 0.0:
                p = -p
            q = abs(q)
            e_old, e = e, d
            if abs(p) < abs(0.5 * q * e_old) and q * (a - x) < p < q * (b - x):
                d = p / q
                golden = False
                if (x + d) - a < tol2 or b - (x + d) < tol2:
                    d = tol1 if x < m else -tol1
        if golden:
            e = (b - x) if x < m else (a - x)
            d = _GOLDEN * e
        u = x + (d if abs(d) >= tol1 else math.copysign(tol1, d))
        fu = f(u)
        if fu <= fx:
            if u < x:
                b = x
            else:
                a = x
            v, fv, w, fw, x, fx = w, fw, x, fx, u, fu
        else:
            if u < x:
                a = u
            else:
                b = u
            if fu <= fw or w == x:
                v, fv, w, fw = w, fw, u, fu
            elif fu <= fv or v in (x, w):
                v, fv = u, fu
    return x, fx


class ProjectedLS:
    """Least squares of a complex signal on [E | B], the real baseline B projected out once.

    The estimators fit the same samples with many sets of line columns E
    (one per trial spin) and the same polynomial baseline B: B's orthonormal
    basis and the signal's part orthogonal to it are computed here once, and
    each trial costs one small solve (:meth:`rss`).
    """

    def __init__(self, z: np.ndarray, base: np.ndarray):
        self.q, _ = np.linalg.qr(np.asarray(base, dtype=float))
        self.zp = z - self.q @ (self.q.T @ z)

    def rss_many(self, e: np.ndarray) -> np.ndarray:
        """:meth:`rss` for a stack of column sets ``e`` (k x n x m), in one batched solve."""
        ep = e - np.einsum("ip,kpm->kim", self.q, np.einsum("ip,kim->kpm", self.q, e))
        g = np.einsum("kim,kin->kmn", ep.conj(), ep)
        rhs = np.einsum("kim,i->km", ep.conj(), self.zp)
        try:
            c = np.linalg.solve(g, rhs[..., None])[..., 0]
        except np.linalg.LinAlgError:
            return np.array([self.rss(x) for x in e])
        r = self.zp[None, :] - np.einsum("kim,km->ki", ep, c)
        return np.einsum("ki,ki->k", r.conj(), r).real

    def rss(self, e: np.ndarray) -> float:
        """Residual sum of squares of z on the columns ``e`` (n x m) and the baseline."""
        ep = e - self.q @ (self.q.T @ e)
        g = ep.conj().T @ ep
        rhs = ep.conj().T @ self.zp
        try:
            c = np.linalg.solve(g, rhs)
        except np.linalg.LinAlgError:
            c, *_ = np.linalg.lstsq(ep, self.zp, rcond=None)
        r = self.zp - ep @ c
        return float(np.vdot(r, r).real)


class TwoLineFit:
    """:func:`two_line_rss`'s residual for many trial spins over the same samples."""

    def __init__(self, t_s: np.ndarray, z: np.ndarray, drift: bool | None = None):
        t = np.asarray(t_s, dtype=float)
        self.drift = t.size >= 32 if drift is None else drift
        tm = 0.5 * (t[0] + t[-1])
        self.tau = t - tm
        self.u = self.tau / max(0.5 * (t[-1] - t[0]), 1e-9)
        base = np.column_stack([np.ones_like(self.u), self.u]) if self.drift else \
            np.ones((t.size, 1))
        self.ls = ProjectedLS(np.asarray(z), base)

    def _cols(self, spins: np.ndarray, inertia_ratio: float) -> np.ndarray:
        """The line columns for every trial spin: k x n x (4 or 2)."""
        ea = np.exp(1j * (inertia_ratio - 1.0) * np.multiply.outer(spins, self.tau))
        eb = np.exp(-1j * np.multiply.outer(spins, self.tau))
        cols = [ea, self.u * ea, eb, self.u * eb] if self.drift else [ea, eb]
        return np.stack(cols, axis=-1)

    def rss(self, spin: float, inertia_ratio: float) -> float:
        return self.ls.rss(self._cols(np.array([spin]), inertia_ratio)[0])

    def rss_many(self, spins: np.ndarray, inertia_ratio: float) -> np.ndarray:
        return self.ls.rss_many(self._cols(np.asarray(spins, dtype=float), inertia_ratio))


def _circle_centre(x: np.ndarray, y: np.ndarray) -> tuple[float, float, float]:
    """Algebraic (Kasa) circle fit: centre x, centre y, radius."""
    a = np.column_stack([2 * x, 2 * y, np.ones_like(x)])
    b = x * x + y * y
    (cx, cy, c), *_ = np.linalg.lstsq(a, b, rcond=None)
    r2 = c + cx * cx + cy * cy
    return float(cx), float(cy), float(math.sqrt(max(r2, 0.0)))


#: relative Nyquist margin of a regressor line: a line closer to pi/dt than this is aliased
#: onto other frequencies and left out of the model
_LINE_NYQ = 0.9


@dataclass(frozen=True)
class LineModel:
    """Fitted model of the accelerometer's in-plane vector ``z = ax + i ay`` over one piece.

    ``z(t) = a e^{i w_air tau} + b e^{i w_nut tau} + c e^{2 i w_nut tau} + B(u)``:
    the aerodynamic force (fixed in the world, so it turns at ``w_air = -spin`` in the
    disc), the wobble line (the lift and the rigid-body terms of a sensor off the
    disc plane turn with the wobble vector at ``w_nut = (I3/I1 - 1) spin``), its
    harmonic (the centripetal term of an in-plane offset) and a cubic baseline
    ``B(u)``, ``u = tau / half``. Constant complex amplitudes, by least squares: a
    line whose amplitude may drift would also take up a frequency shift (the
    drift's imaginary part), and the lines would no longer be told apart by
    their frequencies.
    """

    t_ref: float
    half: float
    w_air: float
    w_nut: float
    nyq: float
    coef: tuple

    def complex(self, t: np.ndarray) -> np.ndarray:
        tau = np.asarray(t, dtype=float) - self.t_ref
        return _line_basis(tau, self.half, self.w_air, self.w_nut, self.nyq) @ np.asarray(
            self.coef)


@dataclass(frozen=True)
class LinePart:
    """One axis of a :class:`LineModel` as a curve (``part``: 0 = x, 1 = y), for plots."""

    model: LineModel
    part: int

    @property
    def omega(self) -> float:
        return abs(self.model.w_air)

    def __call__(self, t: np.ndarray) -> np.ndarray:
        z = self.model.complex(t)
        return z.real if self.part == 0 else z.imag


def _alias(w: float, nyq: float) -> float:
    """The frequency a line at ``w`` shows at when sampled with Nyquist rate ``nyq``."""
    return float((w + nyq) % (2.0 * nyq) - nyq)


def _line_freqs(half: float, w_air: float, w_nut: float, nyq: float) -> list[float]:
    """Frequencies of the line columns of :class:`LineModel`'s basis (the air line first)."""
    out = [w_air]
    # the wobble line at the frequency it aliases to (above the Nyquist rate it shows up
    # folded, and left out it would pull the air line), its harmonic (small: the
    # centripetal term of an in-plane offset) only below the Nyquist rate; a line
    # within two resolution widths of the air line cannot be told from it: left out
    for w, fold in ((w_nut, True), (2.0 * w_nut, False)):
        if abs(w) >= _LINE_NYQ * nyq and not fold:
            continue
        wa = _alias(w, nyq) if abs(w) >= _LINE_NYQ * nyq else w
        if abs(wa - w_air) > 2.0 / half and abs(abs(wa) - nyq) > 0.05 * nyq:
            out.append(wa)
    return out


def _line_basis(tau: np.ndarray, half: float, w_air: float, w_nut: float,
                nyq: float) -> np.ndarray:
    u = tau / half
    cols = [np.exp(1j * w * tau) for w in _line_freqs(half, w_air, w_nut, nyq)]
    cols += [np.ones_like(u), u, u * u, u**3]
    return np.column_stack(cols).astype(complex)


class LineFit:
    """:func:`line_rss` for many trial lines over one piece (cubic baseline projected out once)."""

    def __init__(self, tau: np.ndarray, z: np.ndarray, half: float, nyq: float):
        self.tau, self.half, self.nyq = tau, half, nyq
        self.ls = ProjectedLS(z, np.vander(tau / half, 4, increasing=True))

    def rss(self, w_air: float, w_nut: float) -> float:
        ws = np.asarray(_line_freqs(self.half, w_air, w_nut, self.nyq))
        return self.ls.rss(np.exp(1j * np.multiply.outer(self.tau, ws)))

    def rss_many(self, pairs: list[tuple[float, float]]) -> np.ndarray:
        """:meth:`rss` for many (w_air, w_nut), batched by the number of line columns."""
        freqs = [_line_freqs(self.half, a, b, self.nyq) for a, b in pairs]
        out = np.empty(len(pairs))
        for m in {len(f) for f in freqs}:
            idx = [i for i, f in enumerate(freqs) if len(f) == m]
            ws = np.array([freqs[i] for i in idx])                      # k x m
            e = np.exp(1j * self.tau[None, :, None] * ws[:, None, :])  # k x n x m
            out[idx] = self.ls.rss_many(e)
        return out


def line_rss(tau: np.ndarray, z: np.ndarray, half: float, w_air: float, w_nut: float,
             nyq: float) -> tuple[float, np.ndarray, int]:
    """Residual sum of squares of :class:`LineModel` at the given lines; (rss, coef, n_cols)."""
    basis = _line_basis(tau, half, w_air, w_nut, nyq)
    coef, *_ = np.linalg.lstsq(basis, z, rcond=None)
    res = z - basis @ coef
    return float(np.vdot(res, res).real), coef, basis.shape[1]


def complex_peaks(tau: np.ndarray, z: np.ndarray, half: float, w_lo: float, w_hi: float,
                  n_peaks: int = 2, oversample: int = 6) -> list[float]:
    """Signed frequencies (rad/s) of the strongest lines of ``z`` with w_lo <= |w| <= w_hi.

    A plain Fourier sum over the (possibly uneven) sample times after a cubic
    baseline is taken off; a positive frequency turns counter-clockwise.
    """
    u = tau / half
    powers = np.vander(u, 4, increasing=True).astype(complex)
    c, *_ = np.linalg.lstsq(powers, z, rcond=None)
    zd = z - powers @ c
    step = 2.0 * np.pi / (2.0 * half * oversample)
    mags = np.arange(w_lo, w_hi + step, step)
    freqs = np.concatenate([-mags[::-1], mags])
    power = np.concatenate([_dft_power(tau, zd, -float(mags[-1]), step, mags.size),
                            _dft_power(tau, zd, float(mags[0]), step, mags.size)])
    order = np.argsort(power)[::-1]
    sep = 2.0 * np.pi / (2.0 * half)
    out: list[float] = []
    for i in order:
        if 0 < i < freqs.size - 1 and not (power[i] >= power[i - 1] and power[i] >= power[i + 1]):
            continue
        if all(abs(freqs[i] - f) > sep for f in out):
            out.append(float(freqs[i]))
        if len(out) >= n_peaks:
            break
    return out


def _dft_power(tau: np.ndarray, z: np.ndarray, f0: float, step: float, n_f: int) -> np.ndarray:
    """|sum_t z(t) exp(-i f tau_t)|^2 at f = f0 + k step, k < n_f.

    The grid is split as k = j m + l, so exp(-i f tau) = exp(-i (f0 + j m step) tau)
    exp(-i l step tau): (J + m) n exponentials and one matrix product instead of
    n_f n exponentials.
    """
    m = max(math.ceil(math.sqrt(n_f)), 1)
    n_j = -(-n_f // m)
    coarse = np.exp(-1j * np.multiply.outer(f0 + step * m * np.arange(n_j), tau)) * z
    fine = np.exp(-1j * np.multiply.outer(step * np.arange(m), tau))
    return (np.abs(coarse @ fine.T) ** 2).ravel()[:n_f]
