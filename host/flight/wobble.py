"""Wobble of a disc in flight: the size of |wxy| and how fast it decays.

|wxy| = hypot(wx, wy) is the angular velocity across the disc axis (body
frame). For a free symmetric disc it is constant; aerodynamic damping makes it
decay, and the aerodynamic moments force a precession. The free nutation and
the forced precession are two lines that turn at different rates in the body
frame, so |wxy| beats between the difference and the sum of their sizes while
their powers add. The model is therefore fitted to the power:

    |wxy|^2(t) = P exp(-2 k (t - t0)) + Q

by least squares (variable projection: P and Q are linear for a given k, k by
a bounded one-dimensional search), with t0 the window's first sample; Q (the
precession or noise floor) is kept only when it is significant (> 3 sigma).
``A = sqrt(P)`` and ``c = sqrt(Q)``; ``sqrt(P exp(2 k L) + Q)`` is the rms
wobble L seconds before the window (at the release) as the window sees it.
The wobble at the release itself comes from the samples right after it
(:func:`_two_line_release`): the nutation can decay within a few samples,
before the window starts.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from host.recording import Recording


@dataclass(frozen=True)
class WobbleEstimate:
    """Wobble of one flight window. Decay values are NaN when the fit is not usable."""

    mean_rad_s: float            # mean |wxy| over the window
    max_rad_s: float             # largest |wxy| (unclipped samples)
    release_rad_s: float         # |wxy| at the release: the two-line fit (NaN: undecided) or,
                                 # without the samples after the release, the window's
                                 # exponential extrapolated (window start without release_s)
    release_sigma_rad_s: float
    decay_1_s: float             # k of |wxy|^2 ~ exp(-2 k t) without a floor, 1/s (negative:
                                 # growing); the extrapolation's own k can differ (floor)
    decay_sigma_1_s: float
    floor_rad_s: float           # c = sqrt(Q), 0 when not significant
    fit_ok: bool
    reason: str = ""
    t0_s: float = float("nan")
    amplitude_rad_s: float = float("nan")   # A
    start_rad_s: float = float("nan")       # rms |wxy| over the window's first START_S
    start_sigma_rad_s: float = float("nan")

    extrap_decay_1_s: float = float("nan")  # k of the window's model (extrap_release_rad_s)
    release_method: str = "extrapolated"    # or "two-line" (from the samples after release;
                                            # release_rad_s NaN when undecided, see reason)
    extrap_release_rad_s: float = float("nan")  # the window's extrapolation, always
    # the two-line fit's wobble at release and sigma, also when undecided (release_rad_s
    # NaN); NaN when the fit was impossible or not asked for
    two_line_rad_s: float = float("nan")
    two_line_sigma_rad_s: float = float("nan")

    def model(self, t_s: np.ndarray) -> np.ndarray:
        """The fitted rms |wxy| at times t_s: sqrt(A^2 exp(-2 k (t - t0)) + c^2), the model
        that gives extrap_release_rad_s (NaN everywhere when the fit failed)."""
        t = np.asarray(t_s, dtype=float)
        if not self.fit_ok:
            return np.full(t.shape, np.nan)
        power = (self.amplitude_rad_s ** 2 * np.exp(-2.0 * self.extrap_decay_1_s * (t - self.t0_s))
                 + self.floor_rad_s ** 2)
        return np.sqrt(power)


#: the stretch at the window's start whose rms |wxy| is the model-free wobble at the
#: start of free flight (``start_rad_s``)
START_S = 0.2


def _start_rms(tau: np.ndarray, wxy: np.ndarray) -> tuple[float, float]:
    """rms |wxy| over the first START_S of the window and its sigma (scatter of |wxy|^2,
    lag-1 inflated)."""
    sel = tau <= START_S
    if np.count_nonzero(sel) < 3:
        sel = np.arange(tau.size) < 3
    p = wxy[sel] ** 2
    ms = float(np.mean(p))
    if not ms > 0:
        return 0.0, float("nan")
    d = p - ms
    den = float(np.dot(d, d))
    rho = float(np.dot(d[:-1], d[1:]) / den) if den > 0 and p.size > 2 else 0.0
    rho = min(max(rho, 0.0), 0.95)
    s_ms = float(np.std(p, ddof=1)) / math.sqrt(p.size) * math.sqrt((1 + rho) / (1 - rho))
    rms = math.sqrt(ms)
    return rms, s_ms / (2.0 * rms)


def estimate_wobble(rec: Recording, min_samples: int = 10,
                    release_s: float | None = None, early: Recording | None = None,
                    spin_rad_s: float | None = None) -> WobbleEstimate:
    """Amplitude and exponential decay rate of the wobble power over one flight window.

    ``release_rad_s`` is the fitted rms wobble at ``release_s`` when given (the
    window starts after the release: the fit is extrapolated back with its
    decay, the sigma propagated from the fit's covariance), else at the
    window's first sample. The extrapolation assumes the window's exponential
    holds back to the release, which the window cannot check.

    ``early`` (the samples from the release to EARLY_SPAN_S after it) and
    ``spin_rad_s`` (the spin at release) give ``release_rad_s`` directly
    instead (``release_method`` "two-line"): :func:`_two_line_release`, from
    the EARLY_S after the release when it holds EARLY_MIN_SAMPLES usable
    samples (100 Hz and faster), else the EARLY_LOW_S after it. When that fit
    is impossible or its sigma exceeds UNDECIDED_REL_SIGMA times its value, the
    wobble at release is undecided: NaN, ``reason`` says why (the fit's value
    stays in ``two_line_rad_s``). ``extrap_release_rad_s`` always keeps the
    window's extrapolation.
    """
    nan = float("nan")
    t = np.asarray(rec.t_s, dtype=float)
    wxy = np.hypot(rec.gyro_rad_s[:, 0], rec.gyro_rad_s[:, 1])
    ok = ~(rec.gyro_clip[:, 0] | rec.gyro_clip[:, 1]) & np.isfinite(wxy) & np.isfinite(t)
    if np.count_nonzero(ok) == 0:
        return WobbleEstimate(nan, nan, nan, nan, nan, nan, nan, False, "no usable gyro x/y")
    t, wxy = t[ok], wxy[ok]
    mean, peak = float(np.mean(wxy)), float(np.max(wxy))
    if t.size < min_samples or t[-1] - t[0] <= 0:
        return WobbleEstimate(mean, peak, nan, nan, nan, nan, nan, False,
                              f"too few samples ({t.size}) for a decay fit")
    t0 = float(t[0])
    tau = t - t0
    span = float(tau[-1])
    start, start_sigma = _start_rms(tau, wxy)
    pw = wxy * wxy
    # the fastest decay the samples resolve: at most 1/e in power per sampling interval
    k_max = min(50.0, 0.5 / float(np.median(np.diff(tau))))
    two = _power_fit(tau, pw, span, k_max, with_floor=False)
    three = _power_fit(tau, pw, span, k_max, with_floor=True)
    # the floor only when it is significant and leaves a measurable decay above it
    use = two
    if three is not None and (two is None or (three["p"][2] > 3.0 * three["s"][2]
                                              and three["s"][1] < abs(three["p"][1]))):
        use = three
    if use is None:
        return WobbleEstimate(mean, peak, nan, nan, nan, nan, nan, False, "decay fit failed")
    p_amp, k, q = use["p"]
    # the reported decay is the power's without a floor (one definition for every flight,
    # whichever model the extrapolation uses)
    k_dec, sk = (two["p"][1], two["s"][1]) if two is not None else (k, use["s"][1])
    reason = ""
    if sk > abs(k_dec) and k_dec * span < 0.05:
        reason = "no measurable decay in this window"
    lever = 0.0 if release_s is None or not np.isfinite(release_s) else t0 - float(release_s)
    lever = max(lever, 0.0)
    grow = math.exp(2.0 * k * lever)
    power = p_amp * grow + q
    jac = np.array([grow, 2.0 * p_amp * lever * grow, 1.0])
    s_pow = math.sqrt(max(float(jac @ use["cov"] @ jac), 0.0))
    rel = math.sqrt(power) if power > 0 else nan
    rel_sigma = s_pow / (2.0 * rel) if power > 0 else nan
    method, extrap = "extrapolated", rel
    notes = []
    two_line, two_line_sigma = nan, nan
    if early is not None and release_s is not None and spin_rad_s is not None:
        direct = _two_line_release(early, float(release_s), float(spin_rad_s))
        method = "two-line"
        two_line, two_line_sigma = direct.value, direct.sigma
        if not np.isfinite(direct.value):
            # the window's extrapolation cannot see a nutation damped away before the
            # window: not a substitute (wobble_extrap_release_rad_s keeps it)
            rel, rel_sigma = nan, nan
            notes.append(f"wobble at release undecided: {direct.why}")
        elif not direct.sigma <= UNDECIDED_REL_SIGMA * direct.value:
            rel, rel_sigma = nan, nan
            notes.append(f"wobble at release undecided: {direct.value:.3g} +- "
                         f"{direct.sigma:.2g} rad/s from {direct.n} samples (the release time, "
                         "known to a sampling interval, or the fit leaves it open)")
        else:
            rel, rel_sigma = direct.value, direct.sigma
    elif lever > 0:
        notes.append(f"wobble at release extrapolated {lever:.2f} s back from the window: a "
                     "faster decay right after the release is not seen")
    if notes:
        reason = "; ".join(([reason] if reason else []) + notes)
    return WobbleEstimate(
        mean_rad_s=mean, max_rad_s=peak, release_rad_s=rel, release_sigma_rad_s=rel_sigma,
        decay_1_s=k_dec, decay_sigma_1_s=sk, floor_rad_s=math.sqrt(q), fit_ok=True, reason=reason,
        t0_s=t0, amplitude_rad_s=math.sqrt(p_amp), start_rad_s=start,
        start_sigma_rad_s=start_sigma, extrap_decay_1_s=k, release_method=method,
        extrap_release_rad_s=extrap, two_line_rad_s=two_line, two_line_sigma_rad_s=two_line_sigma,
    )


def _profile(tau: np.ndarray, y: np.ndarray, k: np.ndarray, with_floor: bool):
    """For each decay rate in ``k``: the least-squares P (and Q) of y = P e^{-2 k tau} (+ Q)
    and the residual sum of squares. Arrays over k."""
    e = np.exp(-2.0 * np.outer(k, tau))             # (K, n)
    see = np.einsum("ij,ij->i", e, e)
    sey = e @ y
    syy = float(y @ y)
    if not with_floor:
        p = sey / see
        return p, np.zeros_like(p), syy - p * sey
    n = float(tau.size)
    se = e.sum(axis=1)
    sy = float(y.sum())
    det = see * n - se * se
    with np.errstate(divide="ignore", invalid="ignore"):
        p = (sey * n - se * sy) / det
        q = (see * sy - se * sey) / det
    sse = syy - p * sey - q * sy
    return p, q, np.where(np.isfinite(sse), sse, np.inf)


def _power_fit(tau: np.ndarray, y: np.ndarray, span: float, k_max: float,
               with_floor: bool) -> dict | None:
    """Least-squares fit of y = P exp(-2 k tau) (+ Q), k in [-5/span, k_max] 1/s: a grid
    over k, then golden-section refinement of the best cell. Parameters (P, k, Q),
    their 1-sigma errors (inflated for the residuals' lag-1 correlation) and the
    covariance; None when no fit with P > 0 (and Q >= 0) exists."""
    lo, hi = -5.0 / span, k_max
    grid = np.concatenate([np.linspace(lo, 0.0, 6, endpoint=False),
                           np.geomspace(1e-3, hi, 40)])
    p, q, sse = _profile(tau, y, grid, with_floor)
    good = (p > 0) & (q >= 0)
    if not good.any():
        return None
    sse = np.where(good, sse, np.inf)
    i = int(np.argmin(sse))
    a, b = grid[max(i - 1, 0)], grid[min(i + 1, grid.size - 1)]
    g = 0.5 * (math.sqrt(5.0) - 1.0)

    def f(kk: float) -> float:
        pp, qq, ss = _profile(tau, y, np.array([kk]), with_floor)
        return float(ss[0]) if pp[0] > 0 and qq[0] >= 0 else math.inf

    c, d = b - g * (b - a), a + g * (b - a)
    fc, fd = f(c), f(d)
    for _ in range(40):
        if b - a < 1e-7 * max(1.0, abs(a)):
            break
        if fc < fd:
            b, d, fd = d, c, fc
            c = b - g * (b - a)
            fc = f(c)
        else:
            a, c, fc = c, d, fd
            d = a + g * (b - a)
            fd = f(d)
    k = 0.5 * (a + b)
    if not f(k) <= float(sse[i]):
        k = float(grid[i])
    pk, qk, _ = _profile(tau, y, np.array([k]), with_floor)
    pv, qv = float(pk[0]), float(qk[0])
    if not (pv > 0 and qv >= 0):
        return None
    e = np.exp(-2.0 * k * tau)
    r = pv * e + qv - y
    cols = [e, -2.0 * tau * pv * e] + ([np.ones_like(tau)] if with_floor else [])
    jac = np.column_stack(cols)
    n_par = jac.shape[1]
    s2 = float(r @ r) / max(tau.size - n_par, 1)
    cov = np.linalg.pinv(jac.T @ jac) * s2
    rr = r - np.mean(r)
    den = float(rr @ rr)
    rho = float(rr[:-1] @ rr[1:] / den) if den > 0 else 0.0
    rho = min(max(rho, 0.0), 0.95)
    infl2 = (1 + rho) / (1 - rho)
    if not with_floor:
        cov = np.pad(cov, ((0, 1), (0, 1)))
    cov = cov * infl2
    sig = [math.sqrt(max(float(v), 0.0)) for v in np.diag(cov)]
    return dict(p=[pv, k, qv], s=sig, cov=cov)


#: the direct wobble at release: samples from the release to EARLY_S after it ...
EARLY_S = 0.2
#: ... at least this many (a rate of 100 Hz or more); ...
EARLY_MIN_SAMPLES = 18
#: ... else (below 100 Hz: the nutation, damped at tens per second in the rigid model, is
#: seen in the first few samples only) those to EARLY_LOW_S after it, at least
#: EARLY_LOW_MIN_SAMPLES of them (8 real unknowns: 6 linear, r and k)
EARLY_LOW_S = 0.3
EARLY_LOW_MIN_SAMPLES = 6
#: the samples ``measure_flight`` hands over as ``early``: the release to this after it
EARLY_SPAN_S = max(EARLY_S, EARLY_LOW_S)
#: a wobble at release whose sigma is above this share of its value is undecided (NaN):
#: its 1-sigma interval reaches zero, the data do not tell it from no wobble
UNDECIDED_REL_SIGMA = 1.0
#: the release time's 1-sigma, in sampling intervals (docs/ingest.md "Release time":
#: median |error| 0.3-0.7, p95 0.7-1.3 intervals at 25-400 Hz, late by 0.6 on average at
#: 25 Hz; half an interval covered 85 % of 25 Hz wobbles within 3 sigma, one 97 %)
RELEASE_SIGMA_INTERVALS = 1.0
#: the free nutation's body-frame rate is (I3/I1 - 1) spin: I3/I1 searched over this
_RATIO_GRID = np.linspace(1.80, 2.10, 13)
_K_GRID = np.concatenate([[0.0], np.geomspace(0.5, 80.0, 40)])


@dataclass(frozen=True)
class _Direct:
    """The two-line fit's wobble at release, or why there is none (value NaN)."""

    value: float
    sigma: float
    n: int                       # samples used
    why: str = ""


def _two_line_release(early: Recording, release_s: float, spin_rad_s: float) -> _Direct:
    """|wxy| at the release from the first samples after it (:func:`_two_line`):
    the samples to EARLY_S after it when there are EARLY_MIN_SAMPLES of them, else
    to EARLY_LOW_S (below 100 Hz)."""
    return _two_line(early, release_s, spin_rad_s,
                     ((EARLY_S, EARLY_MIN_SAMPLES), (EARLY_LOW_S, EARLY_LOW_MIN_SAMPLES)))[0]


def release_wobble_vector(early: Recording, release_s: float, spin_rad_s: float,
                          early_s: float = EARLY_S,
                          min_samples: int = EARLY_MIN_SAMPLES) -> tuple[complex, float] | None:
    """The body-frame wobble wx + i wy at the release from the first samples after it
    and the sigma of its size: (value, sigma) or None. The samples: those from the
    release to ``early_s`` after it, at least ``min_samples``."""
    direct, w0 = _two_line(early, release_s, spin_rad_s, ((early_s, min_samples),))
    return (w0, direct.sigma) if math.isfinite(direct.value) else None


def _two_line(early: Recording, release_s: float, spin_rad_s: float,
              spans: tuple[tuple[float, int], ...]) -> tuple[_Direct, complex]:
    """The two-line fit at the release: its |wxy| (a :class:`_Direct`) and the
    body-frame wobble wx + i wy itself; the samples to the first of ``spans``
    (seconds after the release, samples needed) that holds enough of them.

    Right after the release the body-frame wobble w = wx + i wy is two lines:
    the free nutation, turning at (r - 1) spin (r = I3/I1) and damped at k, and
    the precession forced by the aerodynamic moments, turning at -spin and
    changing slowly with the speed:

        w(tau) = N exp((-k + i (r - 1) spin) tau) + (P0 + P1 tau) exp(-i spin tau)

    with tau the time since the release. N, P0, P1 are linear; r (1.8-2.1) and
    k (0-80 /s) by a grid, all cells solved in one batch. The model is
    evaluated at the sample times, so a line aliased by a slow rate (25 Hz: the
    nutation at (r - 1) spin is above the Nyquist rate for spins over about 85
    rad/s) is fitted where it falls; where
    the two lines alias onto each other (r spin a multiple of the sampling rate)
    N and P0 separate only through the decay, and their covariance and the
    grid's spread say so. The wobble at release is |N + P0|. Sigma: the linear
    fit's (residual scatter, inflated for its lag-1 correlation), half the
    spread of |N + P0| over the cells whose fit is as good within 4 residual
    variances (the grid's r and k uncertain), and the release time's own
    uncertainty, one sampling interval: the larger change of the fitted |w|
    from the release to one interval before or after it (the nutation's decay
    is exponential: a slow rate's interval can change |w| by a factor of two),
    in quadrature.
    """
    nan = float("nan")
    none = complex(nan, nan)
    t = np.asarray(early.t_s, dtype=float)
    g = np.asarray(early.gyro_rad_s, dtype=float)
    if t.size < 2:
        return _Direct(nan, nan, int(t.size), "no samples after the release"), none
    if not np.isfinite(spin_rad_s) or spin_rad_s == 0:
        return _Direct(nan, nan, 0, "no spin at release"), none
    dt = float(np.median(np.diff(t)))
    # a sample within half an interval of the release may still have felt the hand
    usable = ((t > release_s + 0.5 * dt) & np.all(np.isfinite(g[:, :2]), axis=1)
              & ~(early.gyro_clip[:, 0] | early.gyro_clip[:, 1]))
    ok = usable
    for span_s, need in spans:
        ok = usable & (t <= release_s + span_s)
        if np.count_nonzero(ok) >= need:
            break
    else:
        return (_Direct(nan, nan, int(np.count_nonzero(ok)),
                        f"{np.count_nonzero(ok)} usable gyro samples in the {span_s:g} s "
                        f"after the release (at least {need} needed)"), none)
    tau = t[ok] - release_s
    w = g[ok, 0] + 1j * g[ok, 1]
    n = tau.size
    rr, kk = np.meshgrid(_RATIO_GRID, _K_GRID, indexing="ij")
    rr, kk = rr.ravel(), kk.ravel()
    nut = np.exp((-kk[:, None] + 1j * (rr[:, None] - 1.0) * spin_rad_s) * tau[None, :])
    pre = np.exp(-1j * spin_rad_s * tau)
    a = np.stack([nut, np.broadcast_to(pre, nut.shape),
                  np.broadcast_to(tau * pre, nut.shape)], axis=2)       # (cells, n, 3)
    ah = np.conj(a).transpose(0, 2, 1)
    gram = ah @ a
    h = ah @ w
    lam = 1e-12 * np.trace(gram, axis1=1, axis2=2).real[:, None, None]
    fail = _Direct(nan, nan, n, "two-line fit singular"), none
    try:
        c = np.linalg.solve(gram + lam * np.eye(3)[None], h[..., None])[..., 0]
    except np.linalg.LinAlgError:
        return fail
    resid = np.einsum("cnj,cj->cn", a, c) - w[None, :]
    sse = np.sum(np.abs(resid) ** 2, axis=1)
    best = int(np.argmin(sse))
    dof = 2 * n - 8
    if dof <= 0 or not np.isfinite(sse[best]):
        return fail
    s2 = float(sse[best]) / dof
    est = np.abs(c[:, 0] + c[:, 1])
    value = float(est[best])
    # linear part: the variance of N + P0 at the best cell
    try:
        cov = np.linalg.inv(gram[best]) * s2
    except np.linalg.LinAlgError:
        return fail
    u = np.array([1.0, 1.0, 0.0])
    var_sum = float(np.real(u @ cov @ u))
    r = resid[best]
    rc = r - r.mean()
    den = float(np.sum(np.abs(rc) ** 2))
    rho = float(np.real(np.sum(rc[1:] * np.conj(rc[:-1])))) / den if den > 0 else 0.0
    rho = min(max(rho, 0.0), 0.95)
    s_lin = math.sqrt(max(var_sum, 0.0) * (1 + rho) / (1 - rho))
    near = sse <= sse[best] + 4.0 * s2 * (1 + rho) / (1 - rho)
    spread = float(np.max(est[near]) - np.min(est[near]))
    # the release time is known to about a sampling interval: |w| one interval either side
    nb, p0, p1 = c[best]
    nut_rate = -kk[best] + 1j * (rr[best] - 1.0) * spin_rad_s

    def size(x: float) -> float:
        return float(abs(nb * np.exp(nut_rate * x) + (p0 + p1 * x) * np.exp(-1j * spin_rad_s * x)))

    st = RELEASE_SIGMA_INTERVALS * dt
    s_time = max(abs(size(-st) - value), abs(size(st) - value))
    return (_Direct(value, math.sqrt(s_lin ** 2 + (0.5 * spread) ** 2 + s_time ** 2), n),
            complex(nb + p0))
