"""The four spin estimators, each on one flight window (``host.recording.Recording``).

``spin_from_accel`` (sinusoid fits of accelerometer x and y),
``spin_from_gyro_phase`` (the wobble vector's phase rate, nutation or
precession line), ``spin_from_mag_phase`` (the magnetometer's x/y phase) and
``spin_from_gyro_z`` (the gyro's own z rate). Each returns a
:class:`SpinEstimate`; ``host.flight.spin`` runs them and combines their
answers. The constants they share (inertia ratio, systematic uncertainties,
Nyquist margins) live here, so the combination can import them without a
cycle. The curves they fit are in ``host.flight.spin_fit``.

Split out of ``host.spin`` unchanged; docs/ingest.md explains the methods.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from host.flight.signal_model import FRAME_TURN_RAD_S, PRECESSION_REL
from host.flight.spin_fit import (
    LineFit,
    LineModel,
    LinePart,
    _ar1_inflation,
    _circle_centre,
    _line_basis,
    _line_freqs,
    _phase_quality,
    _refine_line,
    _runs,
    _weighted_mean,
    complex_peaks,
    line_rss,
    minimize_bounded,
    nyquist_rad_s,
    phase_slope,
    two_line_components,
)
from host.recording import Recording

#: Izz/Ixx of a 175 g Ultra-Star (Hummel 2003: 0.002352 / 0.001219 kg m^2).
ULTRASTAR_INERTIA_RATIO = 0.002352 / 0.001219
#: Default inertia ratio I3/I1: the project's disc is an Ultra-Star. A thin
#: uniform disc (the seed's assumption) would be 2.0.
DEFAULT_INERTIA_RATIO = 1.93
#: Default 1-sigma uncertainty of the inertia ratio (a recorder box changes it
#: by a few hundredths), propagated into the gyro-phase estimate.
DEFAULT_INERTIA_RATIO_SIGMA = 0.05

METHODS = ("accel_fit", "gyro_phase", "mag_phase", "gyro_z")
#: slowest spin the accelerometer fit searches for (rad/s); flights spin faster
DEFAULT_MIN_SPIN_RAD_S = 10.0
#: fastest spin it searches for (rad/s, 2400 rpm): well above any throw measured (the
#: flatball throws 52-69 rad/s); at high sample rates the search would otherwise run to
#: the Nyquist rate (1250 rad/s at 400 Hz) for nothing
MAX_SPIN_RAD_S = 250.0
#: relative systematic uncertainties added to the statistical sigmas, from the
#: synthetic cards (docs/ingest.md): the aerodynamic force is not fixed in the
#: world while the axis precesses, and the wobble puts centripetal lines next to
#: the spin (accelerometer); the precession line follows the flight frame, not
#: the world (gyro phase, precession reading); the hard-iron z offset and the
#: two-line split of the tilt correction (magnetometer)
SYSTEMATIC_REL = {"accel_fit": 0.01, "gyro_phase_precession": PRECESSION_REL,
                  "mag_phase": 0.002}
#: a rate above this fraction of the Nyquist rate pi/dt is not trusted: the phase
#: advances nearly half a turn per sample and an alias cannot be told from it
#: (the gyro phase, with two lines in play, gets a wider margin)
MAX_NYQUIST_FRACTION = 0.97
#: relative uncertainty of the magnetometer's precession (tilt) correction: the
#: forced line is modelled with a linearly changing amplitude over the window
TILT_CORRECTION_REL = 0.15
MAX_NYQUIST_FRACTION_GYRO = 0.85
#: the accelerometer's sign is taken from amplitudes alone when, in the better reading,
#: the air line is this many times the wobble line (the aerodynamic force is always
#: there; the wobble line needs wobble and a sensor tilted or off the disc plane)
AIR_LINE_RATIO = 3.0


@dataclass(frozen=True)
class SpinEstimate:
    """One estimator's answer. ``spin_rad_s`` and ``sigma_rad_s`` are NaN when invalid."""

    method: str
    spin_rad_s: float
    sigma_rad_s: float
    valid: bool
    reason: str = ""                 # why it is invalid (or a caveat), "" when fine
    diagnostics: dict = field(default_factory=dict, compare=False, repr=False)


def _invalid(method: str, reason: str, **diag) -> SpinEstimate:
    return SpinEstimate(method, float("nan"), float("nan"), False, reason, dict(diag))


def nutation_factor(rec: Recording, spin_rad_s: float,
                    inertia_ratio: float = DEFAULT_INERTIA_RATIO) -> float:
    """Rate of a world-fixed vector in the disc frame divided by the spin w3.

    For a torque-free axisymmetric body with nutation angle theta
    (``tan theta = |wxy| / (I3/I1 |w3|)``) the disc turns about its axis at
    ``psi' = -(I3/I1 - 1) w3`` relative to a frame that precesses at
    ``phi' = (I3/I1) w3 / cos theta``; a world-fixed horizontal vector
    therefore turns in the disc frame at ``-(psi' + phi') =
    -w3 (1 + (I3/I1)(sec theta - 1))`` on average. Averaged over the window.
    """
    if not np.isfinite(spin_rad_s) or spin_rad_s == 0:
        return 1.0
    wxy = np.hypot(rec.gyro_rad_s[:, 0], rec.gyro_rad_s[:, 1])
    theta = np.arctan(wxy / (inertia_ratio * abs(spin_rad_s)))
    return float(1.0 + inertia_ratio * np.mean(1.0 / np.cos(theta) - 1.0))


def _nutation_corrected(rec: Recording, raw: float, inertia_ratio: float) -> tuple[float, float]:
    f = nutation_factor(rec, raw, inertia_ratio)
    f = nutation_factor(rec, raw / f, inertia_ratio)
    return raw / f, f


def _ratio_grid(inertia_ratio: float, inertia_ratio_sigma: float) -> np.ndarray:
    """I3/I1 values the wobble line is tried at: the prior's mean +- 2 sigma, 9 steps."""
    s = max(inertia_ratio_sigma, 0.0)
    return np.unique(inertia_ratio + s * np.linspace(-2.0, 2.0, 9))


def _refine_spin(lf: LineFit, guess, k, lo, hi):
    """Spin (signed) minimising the line model's rss within +-3 % of ``guess`` and [lo, hi]."""
    a, b = sorted((0.97 * guess, 1.03 * guess))
    if guess > 0:
        a, b = max(a, lo), min(b, hi)
    else:
        a, b = max(a, -hi), min(b, -lo)
    if not b > a:
        return None
    s, rss = minimize_bounded(lambda s: lf.rss(-s, k * s), a, b, 2e-5 * abs(guess))
    return float(s), rss, k


def _with_ratio(lf: LineFit, fit, ks, lo, hi):
    """One fit with its wobble-line factor chosen from the prior's grid ``ks``, s refined."""
    s, rss, k = fit
    rss_k = lf.rss_many([(-s, kk * s) for kk in ks])
    kb = float(ks[int(np.argmin(rss_k))])
    if kb != k:
        out = _refine_spin(lf, s, kb, lo, hi)
        if out is not None and out[1] < rss:
            return out
    return s, rss, k


def _best_of_sign(lf: LineFit, fits, ks, lo, hi):
    """The best fit of one sign, each candidate's wobble-line factor fitted first."""
    return min((_with_ratio(lf, f, ks, lo, hi) for f in fits), key=lambda f: f[1])


def _accel_piece(t, z, low, top, ks, k0, decisive_chi2):
    """Joint line fit of one stretch of z = ax + i ay; a dict, or a reason string.

    Hypotheses: each of the two strongest lines is the air line (spin = -its
    frequency) or the wobble line (spin = its frequency / (I3/I1 - 1)); each
    is refined with the whole line model, then the best of each sign with
    I3/I1 profiled over its prior. The best is the answer; the best of the
    opposite sign says how decisive its sign is (chi2 difference).
    """
    n = t.size
    t_ref = 0.5 * (float(t[0]) + float(t[-1]))
    half = max(0.5 * float(t[-1] - t[0]), 1e-9)
    tau = t - t_ref
    nyq = nyquist_rad_s(t)
    peaks = complex_peaks(tau, z, half, low * min(float(ks.min()), 1.0), top)
    lf = LineFit(tau, z, half, nyq)
    fits = []
    for w in peaks:
        for g in (-w, w / k0):
            if low * 0.97 <= abs(g) <= top * 1.03:
                out = _refine_spin(lf, g, k0, low, top)
                if out is not None:
                    fits.append(out)
    if not fits:
        return "no line in the search range"
    pos = [f for f in fits if f[0] > 0]
    neg = [f for f in fits if f[0] < 0]
    best = [_best_of_sign(lf, fs, ks, low, top) for fs in (pos, neg) if fs]
    best.sort(key=lambda f: f[1])
    details = [_line_details(tau, z, half, f, nyq, n, t_ref) for f in best]
    if any(d is None for d in details):
        return "line fit without a usable curvature"
    main = details[0]
    alt = details[1] if len(details) > 1 else None
    dchi2 = math.inf
    if alt is not None:
        # residuals correlated from sample to sample carry fewer independent samples
        dchi2 = (alt["rss"] - main["rss"]) / main["s2"] / main["infl"] ** 2
        if dchi2 < decisive_chi2 and not main["air_big"] and alt["air_big"]:
            # not decisive, and the better fit makes the smaller line the air force:
            # the other reading is kept as the main one
            main, alt, dchi2 = alt, main, -dchi2
    if alt is not None and dchi2 < decisive_chi2 and main["line_ratio"] >= AIR_LINE_RATIO:
        # the frequencies cannot tell the readings apart (one line only, or I3/I1 near 2),
        # but the air line is clearly the larger: decided by amplitude
        dchi2 = max(dchi2, decisive_chi2)
    main.update(dchi2=dchi2, alt=alt["spin"] if alt else math.nan, t0=float(t[0]),
                t1=float(t[-1]))
    return main


#: the wobble line's frequency is searched within these factors of (I3/I1 - 1) spin (I3/I1
#: about 1.6-2.3): the air line (-spin) and the harmonic (2 (I3/I1 - 1) spin) stay outside
WOBBLE_SEARCH_K = (0.6, 1.3)
#: the wobble line counts as seen (its frequency measures I3/I1) when adding it lowers the
#: residual by this chi2, summed over the pieces
WOBBLE_LINE_CHI2 = 25.0


def _wobble_line(pieces: list[dict]) -> dict:
    """The accelerometer's wobble line, its frequency fitted freely (the air line held).

    Per piece the frequency of the wobble line is searched over
    ``WOBBLE_SEARCH_K`` times (I3/I1 - 1) spin with the air line at the piece's
    fitted -spin (Brent on the residual; sigma from its curvature, lag-1
    inflated); the line's chi2 is the residual drop it gives over the air line
    (and harmonic) alone. Pieces overlap by half: the inverse-variance mean's
    sigma is multiplied by sqrt(2). Returns ``wobble_rate_rad_s`` (signed,
    NaN when no piece has the line), its sigma, ``wobble_line_chi2`` (summed)
    and ``wobble_ratio`` = 1 + rate / air-line spin (the accelerometer alone).
    """
    rates, sigmas, spins, chi2 = [], [], [], 0.0
    for p in pieces:
        model: LineModel = p["model"]
        t, z = p["tz"]
        tau = t - model.t_ref
        lf = LineFit(tau, z, model.half, model.nyq)
        s = -model.w_air
        lo, hi = sorted((WOBBLE_SEARCH_K[0] * model.w_nut, WOBBLE_SEARCH_K[1] * model.w_nut))
        if not hi > lo or abs(hi) >= _LINE_NYQ_WOBBLE * model.nyq:
            continue
        step = np.pi / (4.0 * model.half)      # 4 points per resolution width 2 pi / span
        grid = np.arange(lo, hi + step, step)
        rss = lf.rss_many([(model.w_air, float(g)) for g in grid])
        i = int(np.argmin(rss))
        if i in (0, grid.size - 1):
            continue                       # at the search's edge: no line inside it
        w_air = model.w_air
        w, r0 = minimize_bounded(lambda g, lf=lf, w_air=w_air: lf.rss(w_air, g),
                                 float(grid[i - 1]), float(grid[i + 1]), 1e-6 * abs(s))
        freqs = _line_freqs(lf.half, w_air, w, lf.nyq)
        if len(freqs) < 2 or abs(freqs[1] - w) > 1e-9:
            continue                       # the line folded or dropped next to the air line
        without = [f for k, f in enumerate(freqs) if k != 1]
        r_without = lf.ls.rss(np.exp(1j * np.multiply.outer(tau, np.asarray(without))))
        n = tau.size
        dof = max(2 * n - 2 * (len(freqs) + 4) - 1, 1)
        s2 = r0 / dof
        h = np.pi / (20.0 * 2.0 * model.half)
        curv = (lf.rss(model.w_air, w + h) - 2 * r0 + lf.rss(model.w_air, w - h)) / h**2
        if not (s2 > 0 and curv > 0):
            continue
        basis = np.exp(1j * np.multiply.outer(tau, np.asarray(freqs)))
        coef, *_ = np.linalg.lstsq(np.column_stack([basis, np.vander(tau / model.half, 4,
                                                                     increasing=True)]),
                                   z, rcond=None)
        res = z - np.column_stack([basis, np.vander(tau / model.half, 4, increasing=True)]) @ coef
        infl = max(_ar1_inflation(res.real), _ar1_inflation(res.imag))
        line_chi2 = (r_without - r0) / s2 / infl**2
        chi2 += line_chi2
        if line_chi2 < 4.0:
            continue                       # this piece does not see the line
        rates.append(w)
        sigmas.append(math.sqrt(2.0 * s2 / curv) * infl)
        spins.append(s)
    out = dict(wobble_rate_rad_s=math.nan, wobble_rate_sigma_rad_s=math.nan,
               wobble_line_chi2=chi2, wobble_ratio=math.nan)
    if not rates or chi2 < WOBBLE_LINE_CHI2:
        return out
    w, sig, _ = _weighted_mean(rates, sigmas)
    sig *= math.sqrt(2.0) if len(rates) > 1 else 1.0
    if len(rates) >= 3:
        sig = max(sig, float(np.std(rates, ddof=1)) / math.sqrt(len(rates) / 2.0))
    out.update(wobble_rate_rad_s=float(w), wobble_rate_sigma_rad_s=float(sig),
               wobble_ratio=float(1.0 + w / np.mean(spins)))
    return out


#: the wobble line is measured only below this fraction of the Nyquist rate (closer, it
#: folds onto other frequencies)
_LINE_NYQ_WOBBLE = 0.9


def _line_details(tau, z, half, fit, nyq, n, t_ref) -> dict | None:
    """Sigma (curvature of the rss), the model and which line is the larger, of one fit."""
    s, rss, k = fit
    _, coef, n_cols = line_rss(tau, z, half, -s, k * s, nyq)
    dof = max(2 * n - 2 * n_cols - 1, 1)
    s2 = rss / dof
    h = np.pi / (20.0 * 2.0 * half)
    r_p = line_rss(tau, z, half, -(s + h), k * (s + h), nyq)[0]
    r_m = line_rss(tau, z, half, -(s - h), k * (s - h), nyq)[0]
    curv = (r_p - 2 * rss + r_m) / h**2
    if not (s2 > 0 and curv > 0):
        return None
    basis = _line_basis(tau, half, -s, k * s, nyq)
    res = z - basis @ coef
    infl = max(_ar1_inflation(res.real), _ar1_inflation(res.imag))
    sigma = math.sqrt(2.0 * s2 / curv) * infl
    model = LineModel(t_ref, half, -s, k * s, nyq, tuple(complex(c) for c in coef))
    # which line is the larger: the air force is always there, the wobble line only
    # with wobble and a tilted or offset sensor
    line_ratio = float(abs(coef[0]) / max(abs(coef[1]), 1e-12)) if n_cols > 5 else math.inf
    return dict(spin=s, sigma=sigma, rss=rss, s2=s2, infl=infl, ratio=1.0 + k, model=model,
                air_big=line_ratio >= 1.0, line_ratio=line_ratio)


def _piece_bounds(t: np.ndarray, piece_s: float) -> list[tuple[int, int]]:
    span = float(t[-1] - t[0])
    if span < 1.5 * piece_s:
        return [(0, t.size)]
    n_pieces = math.floor((span - piece_s) / (0.5 * piece_s)) + 1
    step = (span - piece_s) / max(n_pieces - 1, 1)
    out = []
    for k in range(n_pieces):
        t0 = t[0] + k * step
        out.append((int(np.searchsorted(t, t0)), int(np.searchsorted(t, t0 + piece_s,
                                                                      side="right"))))
    return out


def _most_common(reasons: list[str]) -> str:
    """The most frequent reason; ties go to the one seen first (deterministic)."""
    counts: dict[str, int] = {}
    for r in reasons:
        counts[r] = counts.get(r, 0) + 1
    return max(counts, key=lambda r: (counts[r], -reasons.index(r)))


def spin_from_accel(rec: Recording, omega_min: float = DEFAULT_MIN_SPIN_RAD_S,
                    omega_max: float | None = None,
                    inertia_ratio: float = DEFAULT_INERTIA_RATIO,
                    inertia_ratio_sigma: float = DEFAULT_INERTIA_RATIO_SIGMA,
                    piece_s: float = 1.0, decisive_chi2: float = 25.0) -> SpinEstimate:
    """Estimator 1: the accelerometer's in-plane vector, its lines assigned jointly.

    ``ax + i ay`` holds the aerodynamic force (fixed in the world: turns at
    -spin in the disc), the wobble line at +(I3/I1 - 1) spin (lift and the
    rigid-body terms of a sensor off the disc plane turn with the wobble
    vector) and its harmonic. The spin is the signed rate at which the whole
    model (:class:`host.flight.spin_fit.LineModel`) fits best, I3/I1 profiled
    over its prior; the sign is decisive when the best fit of the opposite
    sign is worse by ``decisive_chi2`` (summed over the pieces), else the
    estimate is marked ``ambiguous`` (diagnostics hold the other reading)
    for :func:`host.flight.spin.estimate_spin` to settle.

    The frequency is searched in [omega_min, Nyquist). A flight longer than
    1.5 ``piece_s`` is fitted in pieces of ``piece_s`` overlapping by half
    (the spin decays; a piece spoilt by a transient is outvoted).
    """
    m = "accel_fit"
    t = rec.t_s
    if rec.n < 12:
        return _invalid(m, f"too few samples ({rec.n})")
    nyq = nyquist_rad_s(t)
    top = min(0.98 * nyq, MAX_SPIN_RAD_S) if omega_max is None else min(omega_max, 0.98 * nyq)
    span = float(t[-1] - t[0])
    low = max(omega_min, 3.0 * np.pi / min(span, piece_s * 1.5))  # >= 1.5 turns per piece
    if not top > low:
        return _invalid(m, "window too short for a line fit")
    z_all = rec.acc_mps2[:, 0] + 1j * rec.acc_mps2[:, 1]
    ok_all = np.isfinite(z_all)
    ks = _ratio_grid(inertia_ratio, inertia_ratio_sigma) - 1.0
    bounds = _piece_bounds(t, piece_s)
    pieces, reasons = [], []
    for i, j in bounds:
        ok = ok_all[i:j]
        if np.count_nonzero(ok) < 16:
            reasons.append("too few samples in a piece")
            continue
        out = _accel_piece(t[i:j][ok], z_all[i:j][ok], low, top, ks, inertia_ratio - 1.0,
                           decisive_chi2)
        if isinstance(out, str):
            reasons.append(out)
        else:
            out["tz"] = (t[i:j][ok], z_all[i:j][ok])
            pieces.append(out)
    diag: dict = dict(n_pieces=len(bounds), rejected=reasons,
                      pieces=[(LinePart(p["model"], 0), LinePart(p["model"], 1), p["t0"], p["t1"])
                              for p in pieces])
    if not pieces or (len(bounds) >= 3 and len(pieces) < 2):
        why = _most_common(reasons) if reasons else "no fit"
        if pieces:
            why = f"only {len(pieces)} of {len(bounds)} pieces fitted ({why})"
        return _invalid(m, why, **diag)
    diag.update(fit_x=diag["pieces"][0][0], fit_y=diag["pieces"][0][1])
    score = float(sum(math.copysign(min(p["dchi2"], 1e6), p["spin"]) for p in pieces))
    sign = 1.0 if score > 0 else -1.0
    agree = np.array([p["spin"] * sign > 0 for p in pieces])
    w_all = np.array([abs(p["spin"]) for p in pieces])
    s_all = np.array([p["sigma"] for p in pieces])
    # the rate most pieces support (within 3 %), ties to the most precise
    support = [(int(np.count_nonzero(agree & (np.abs(w_all - w) <= 0.03 * w))), -s_all[i])
               if agree[i] else (-1, 0.0) for i, w in enumerate(w_all)]
    med = float(w_all[max(range(len(pieces)), key=lambda i: support[i])])
    use = agree & (np.abs(w_all - med) <= 0.03 * med)
    w, sigma, _ = _weighted_mean(w_all[use], np.maximum(s_all[use], 1e-9))
    if not (np.isfinite(w) and np.isfinite(sigma)):
        return _invalid(m, "no usable piece fit", **diag)
    n_use = int(np.count_nonzero(use))
    if n_use >= 3:
        sigma = max(sigma, float(np.std(w_all[use], ddof=1)) / math.sqrt(n_use))
    notes = []
    if len(bounds) > 1 and n_use < 0.5 * len(bounds):
        notes.append(f"only {n_use} of {len(bounds)} pieces fitted")
    alts = [abs(p["alt"]) for p in pieces if np.isfinite(p["alt"])]
    diag.update(omega_pieces=[p["spin"] for p in pieces], used=use.tolist(), sign_chi2=score,
                ratio_pieces=[p["ratio"] for p in pieces])
    if w > MAX_NYQUIST_FRACTION * nyq:
        return _invalid(m, f"at the Nyquist rate ({w:.1f} of {nyq:.1f} rad/s)", **diag)
    spin, f = _nutation_corrected(rec, sign * w, inertia_ratio)
    diag["nutation_factor"] = f
    diag.update(_wobble_line([p for p, u in zip(pieces, use, strict=True) if u]))
    sigma = math.hypot(sigma / f, SYSTEMATIC_REL["accel_fit"] * spin, FRAME_TURN_RAD_S)
    diag["reading"] = "decisive"
    if abs(score) < decisive_chi2:
        diag["reading"] = "ambiguous"
        alt = -sign * (float(np.median(alts)) if alts else w) / f
        diag["alternative_spin_rad_s"] = alt
        notes.append("sign not decisive (the air and wobble lines mirror each other)")
    return SpinEstimate(m, spin, sigma, True, "; ".join(notes), diag)


def spin_from_gyro_phase(rec: Recording, inertia_ratio: float = DEFAULT_INERTIA_RATIO,
                         inertia_ratio_sigma: float = DEFAULT_INERTIA_RATIO_SIGMA,
                         min_wxy_rad_s: float = 0.3, rel_threshold: float = 0.25,
                         max_gap: int = 3, decisive_chi2: float = 25.0,
                         offset: np.ndarray | None = None) -> SpinEstimate:
    """Estimator 2: the wobble vector's phase rate, read as nutation or as precession.

    The seed's method: the unwrapped phase of (wx, wy) over the samples where
    |wxy| exceeds both ``min_wxy_rad_s`` and ``rel_threshold`` times its 90th
    percentile (the stretch, gaps of up to ``max_gap`` samples bridged, with
    the most wobble energy), slope p by a robust fit, spin = p / (I3/I1 - 1).

    That holds when free nutation dominates |wxy|. In flight the aerodynamic
    pitching moment also makes the axis precess: a transverse rate fixed in
    the world, which turns at -spin in the disc, so then spin = -p (and the
    seed's reading has the wrong sign). Both readings are refined with the
    two-line model (:func:`two_line_rss`) over the whole window; the one with
    the clearly smaller residual (chi2 difference above ``decisive_chi2``)
    wins. Otherwise the estimate keeps the nutation reading and is marked
    ``ambiguous`` (diagnostics hold both), for :func:`estimate_spin` to settle
    by the other estimators.

    The slowly changing transverse offset (a tilted gyro z axis reads
    ``w3 sin(tilt)`` there; :func:`transverse_offset`, or ``offset`` per
    sample when given) is taken off first; the phase rate is the median over
    pieces of ``PHASE_PIECE_S`` (:func:`_phase_pieces`), its sigma from their
    scatter, so a stretch where the phase follows another line is outvoted.
    """
    m = "gyro_phase"
    if not inertia_ratio > 1.0:
        raise ValueError(f"inertia ratio I3/I1 must be > 1 for a disc, got {inertia_ratio}")
    if rec.n < 8:
        return _invalid(m, f"too few samples ({rec.n})")
    clipped = rec.gyro_clip[:, 0] | rec.gyro_clip[:, 1]
    z_raw = rec.gyro_rad_s[:, 0] + 1j * rec.gyro_rad_s[:, 1]
    if offset is None:
        offset = transverse_offset(rec.t_s, z_raw, ~clipped & np.isfinite(z_raw))
    wx, wy = (z_raw - offset).real, (z_raw - offset).imag
    amp = np.hypot(wx, wy)
    thr = max(min_wxy_rad_s, rel_threshold * float(np.percentile(amp, 90)))
    above = (amp > thr) & ~clipped
    runs = _runs(above, max_gap)
    if not runs:
        return _invalid(m, f"wobble too small (|wxy| never above {thr:.2f} rad/s)", threshold=thr)
    energy = [float(np.sum(np.where(above[a:b], amp[a:b] ** 2, 0.0))) for a, b in runs]
    a, b = runs[int(np.argmax(energy))]
    mask = np.zeros(rec.n, dtype=bool)
    mask[a:b] = above[a:b]
    fit = phase_slope(rec.t_s, wx, wy, mask)
    if fit is None:
        return _invalid(m, f"wobble too small (|wxy| > {thr:.2f} rad/s in only "
                           f"{int(np.count_nonzero(mask))} consecutive samples)", threshold=thr)
    k = inertia_ratio - 1.0
    nyq = nyquist_rad_s(rec.t_s)
    notes = []
    diag = dict(fit, threshold=thr, inertia_ratio=inertia_ratio, mask=mask,
                span_s=(float(rec.t_s[a]), float(rec.t_s[b - 1])),
                offset_rad_s=complex(np.mean(offset)))
    pieces = _phase_pieces(rec.t_s, wx, wy, above)
    diag["piece_slopes"] = [q[0] for q in pieces]
    if len(pieces) >= 2:
        pos = sum(1 for q in pieces if q[0] > 0)
        if min(pos, len(pieces) - pos) > 0.25 * len(pieces):
            return _invalid(m, f"phase turns both ways ({pos} of {len(pieces)} pieces "
                               "counter-clockwise): no one line", **diag)
        sense = 1.0 if 2 * pos > len(pieces) else -1.0
        pieces = [q for q in pieces if q[0] * sense > 0]
        # the phase rate over the whole window, piece by piece: a stretch where the phase
        # follows another line (a transient after the release, two lines beating) is
        # outvoted, and the pieces' scatter enters the sigma
        p, p_sigma = _robust_rate(pieces)
        diag.update(slope=p, sigma=p_sigma, whole_stretch_slope=fit["slope"])
        fit = dict(fit, slope=p, sigma=p_sigma)
    p = fit["slope"]
    if abs(p) > MAX_NYQUIST_FRACTION_GYRO * nyq:
        return SpinEstimate(m, float("nan"), float("nan"), False,
                            f"phase at the Nyquist rate ({abs(p):.1f} of {nyq:.1f} rad/s)", diag)
    # which line is the phase following? refine both readings with the two-line model
    use = ~clipped
    tw = rec.t_s[use]
    z = (wx + 1j * wy)[use]
    span = float(tw[-1] - tw[0]) if tw.size > 1 else 0.0
    reading = "ambiguous"
    spin, sigma_stat = p / k, fit["sigma"] / k
    diag.update(nutation_spin_rad_s=p / k, precession_spin_rad_s=-p,
                precession_sigma_rad_s=fit["sigma"])
    if tw.size < 32 or span <= 0 or p == 0:     # 12 parameters: too few samples to decide
        notes.append("nutation or precession? (flight too short to tell)")
    else:
        nut = _refine_line(tw, z, p / k, inertia_ratio, span)
        pre = _refine_line(tw, z, -p, inertia_ratio, span)
        s2 = min(nut[1], pre[1]) / max(2 * tw.size - 12, 1)
        dchi2 = (nut[1] - pre[1]) / max(s2, 1e-30)
        diag.update(nutation_spin_rad_s=nut[0], precession_spin_rad_s=pre[0], dchi2=dchi2,
                    precession_sigma_rad_s=pre[2] if np.isfinite(pre[2]) else 0.0,
                    free_amp_rad_s=nut[3], forced_amp_rad_s=nut[4])
        if dchi2 > decisive_chi2:
            reading = "precession"
            spin, sigma_stat = pre[0], pre[2] * _ar1_inflation(np.diff(np.unwrap(np.angle(z))))
            if not np.isfinite(sigma_stat):
                sigma_stat = fit["sigma"]
        elif dchi2 < -decisive_chi2:
            reading = "nutation"
        else:
            reading = "ambiguous"
            notes.append("nutation or precession? (one line only)")
    diag["reading"] = reading
    diag["raw_spin_rad_s"] = spin
    if reading == "precession":
        # the world-fixed line does not involve I3/I1
        sigma = math.hypot(sigma_stat, SYSTEMATIC_REL["gyro_phase_precession"] * spin,
                           FRAME_TURN_RAD_S)
        bad = ""
        notes.append("phase follows the precession line")
    else:
        sigma = math.hypot(sigma_stat, spin * inertia_ratio_sigma / k)
        # every piece passed the quality test on its own
        bad = "" if len(pieces) >= 2 else _phase_quality(fit)
    if bad:
        return SpinEstimate(m, float("nan"), float("nan"), False, "; ".join([bad, *notes]), diag)
    if len(pieces) < 2 and b - a < 0.5 * rec.n and reading != "precession":
        notes.append(f"wobble phase over {rec.t_s[b - 1] - rec.t_s[a]:.2f} s of the flight")
    return SpinEstimate(m, spin, sigma, True, "; ".join(notes), diag)


#: length (s) of the pieces the wobble phase rate is measured over (overlapping by half)
PHASE_PIECE_S = 0.5


def transverse_offset(t_s: np.ndarray, z: np.ndarray, use: np.ndarray) -> np.ndarray:
    """The slowly changing part ``c0 + c1 u`` of the body-frame transverse rate wx + i wy.

    A gyro z axis tilted by delta from the disc's axis (the mount, the chip's
    cross-axis sensitivity) reads ``w3 sin(delta)`` as a constant transverse
    rate: 0.2-0.45 rad/s on the flatball throws (0.2-0.45 degrees), as large as
    their wobble, which then winds unevenly round the offset (phase "not smooth",
    or biased by up to 25 %). Fitted jointly with the two strongest lines of z
    (each with a linearly changing amplitude), so the wobble's own incomplete
    turns do not leak into it. Zero when there are too few samples.
    """
    t = np.asarray(t_s, dtype=float)
    zero = np.zeros(t.size, dtype=complex)
    if np.count_nonzero(use) < 24:
        return zero
    tu, zu = t[use], z[use]
    tm = 0.5 * (tu[0] + tu[-1])
    half = max(0.5 * float(tu[-1] - tu[0]), 1e-9)
    nyq = nyquist_rad_s(tu)
    if not np.isfinite(nyq):
        return zero
    lo = min(3.0 * np.pi / (2.0 * half), 0.5 * nyq)
    # the lines' frequencies roughly (their amplitudes may drift): a coarse search
    lines = complex_peaks(tu - tm, zu, half, lo, min(0.98 * nyq, MAX_SPIN_RAD_S), oversample=3)
    u = (tu - tm) / half
    cols = [np.ones_like(u), u]
    for w in lines:
        e = np.exp(1j * w * (tu - tm))
        cols += [e, u * e]
    coef, *_ = np.linalg.lstsq(np.column_stack(cols).astype(complex), zu, rcond=None)
    return coef[0] + coef[1] * (t - tm) / half


def _phase_pieces(t: np.ndarray, wx: np.ndarray, wy: np.ndarray,
                  above: np.ndarray) -> list[tuple[float, float, float]]:
    """(slope, sigma, t_mid) of the phase over pieces of PHASE_PIECE_S that fit cleanly."""
    piece_s = max(PHASE_PIECE_S, 16.0 * float(np.median(np.diff(t))) if t.size > 1 else 0.0)
    bounds = _piece_bounds(t, piece_s)
    if len(bounds) < 2:
        return []
    out = []
    for i, j in bounds:
        mk = above[i:j]
        if np.count_nonzero(mk) < max(12, 0.6 * (j - i)):
            continue
        f = phase_slope(t[i:j], wx[i:j], wy[i:j], mk, quadratic=False)
        if f is None or _phase_quality(f) or not np.isfinite(f["sigma"]):
            continue
        if abs(f["slope"]) * float(t[j - 1] - t[i]) < np.pi:
            continue            # less than half a turn: the vector does not turn here
        out.append((float(f["slope"]), float(f["sigma"]), 0.5 * float(t[i] + t[j - 1])))
    return out


def _robust_rate(pieces: list[tuple[float, float, float]]) -> tuple[float, float]:
    """Median of the pieces' rates; sigma from their scatter (pieces overlap by half)."""
    v = np.array([q[0] for q in pieces])
    sig = np.array([q[1] for q in pieces])
    med = float(np.median(v))
    stat = float(np.median(sig)) / math.sqrt(max(0.5 * v.size, 1.0))
    spread = 1.4826 * float(np.median(np.abs(v - med)))
    # the median's sigma: 1.25 x the mean's for a normal scatter
    return med, 1.25 * max(stat, spread / math.sqrt(max(0.5 * v.size, 1.0)))


def spin_from_mag_phase(rec: Recording, min_ratio: float = 0.2,
                        inertia_ratio: float = DEFAULT_INERTIA_RATIO,
                        inertia_ratio_sigma: float = DEFAULT_INERTIA_RATIO_SIGMA,
                        decisive_chi2: float = 25.0) -> SpinEstimate:
    """Estimator 3: the magnetometer's x/y phase, read as the field line or its nutation line.

    The hard-iron offset (fixed in the disc) is removed with a circle fit of
    (mx, my); samples closer to the centre than ``min_ratio`` times the radius
    are not used. The field's part across the angular momentum turns at -spin
    in the disc (the ``field`` reading, spin = -phase rate); its part along
    the angular momentum, tilted by the nutation, turns with the wobble at
    (I3/I1 - 1) spin (the ``nutation`` reading, spin = phase rate / (I3/I1 - 1),
    the opposite sign). The nutation line can be the larger only where the
    field lies near the disc's axis: when the circle is more than
    ``MAG_FIELD_LINE_RATIO`` times the largest nutation line the field and the
    wobble allow, the reading is ``field`` by amplitude; else both are refined
    with the two-line model and the one with the clearly smaller residual
    (chi2 difference above ``decisive_chi2``) wins; else the estimate is
    ``ambiguous`` (diagnostics hold both readings) for the flight's signal
    model to settle jointly with gz and the other estimators.
    """
    m = "mag_phase"
    if rec.mag_T is None:
        return _invalid(m, "no magnetometer")
    mx, my = rec.mag_T[:, 0], rec.mag_T[:, 1]
    ok = np.isfinite(mx) & np.isfinite(my)
    if np.count_nonzero(ok) < 8:
        return _invalid(m, "too few magnetometer samples")
    cx, cy, radius = _circle_centre(mx[ok], my[ok])
    dx, dy = mx - cx, my - cy
    rr = np.hypot(dx, dy)
    noise = float(np.std(rr[ok] - radius))
    if not radius > 0 or radius < 2.0 * noise:
        return _invalid(m, "magnetometer x/y does not turn (no circle)")
    mask = ok & (rr > min_ratio * radius)
    fit = phase_slope(rec.t_s, dx, dy, mask)
    if fit is None:
        return _invalid(m, "too few magnetometer samples on the circle")
    raw = fit
    nyq = nyquist_rad_s(rec.t_s)
    if abs(fit["slope"]) > MAX_NYQUIST_FRACTION * nyq:
        return _invalid(m, f"phase at the Nyquist rate ({abs(fit['slope']):.1f} of "
                           f"{nyq:.1f} rad/s)", **fit)
    reason = ""
    spin = -fit["slope"]
    # The field is fixed in the world; seen in the disc, exactly
    #   d/dt atan2(vy, vx) = -wz + C,  C = vz (wx vx + wy vy) / (vx^2 + vy^2).
    # C has two parts. The axis precessing (a transverse rate fixed in the world)
    # gives a slow C: it is integrated per sample from the forced line of the
    # gyro's two-line fit and taken off the phase. Free nutation gives a C that
    # swings at (I3/I1) wz (often above the Nyquist rate) with a small mean,
    # taken out as the nutation factor. vz is taken as measured (a hard-iron z
    # offset cannot be told from the field).
    g = rec.gyro_rad_s
    good = ok & np.isfinite(rec.mag_T[:, 2])
    z = g[:, 0] + 1j * g[:, 1]
    corr, f_nut = 0.0, 1.0
    span = float(rec.t_s[-1] - rec.t_s[0])
    if np.all(np.isfinite(z)) and span > 0 and rec.n >= 12:
        rho2 = np.where(rr > 0, rr**2, np.inf)
        for _ in range(2):
            free, forced, _res = two_line_components(rec.t_s, z, spin, inertia_ratio)
            c_term = np.where(good, np.nan_to_num(rec.mag_T[:, 2])
                              * (forced.real * dx + forced.imag * dy) / rho2, 0.0)
            offset = np.concatenate([[0.0], np.cumsum(0.5 * (c_term[1:] + c_term[:-1])
                                                      * np.diff(rec.t_s))])
            cfit = phase_slope(rec.t_s, dx, dy, mask, phase_offset=offset)
            if cfit is None:
                break
            theta = np.arctan(np.abs(free) / (inertia_ratio * max(abs(spin), 1e-9)))
            f_nut = float(1.0 + inertia_ratio * np.mean(1.0 / np.cos(theta) - 1.0))
            fit = cfit
            corr = float(offset[-1] / span)
            spin = -fit["slope"] / f_nut
    bad = _phase_quality(fit)
    valid = not bad
    if bad:
        reason = (reason + "; " if reason else "") + bad
    diag = dict(fit, centre_T=(cx, cy), radius_T=radius, tilt_correction_rad_s=corr,
                nutation_factor=f_nut)
    if not valid:
        return SpinEstimate(m, float("nan"), float("nan"), False, reason, diag)
    sigma = math.hypot(fit["sigma"] / f_nut, SYSTEMATIC_REL["mag_phase"] * spin,
                       TILT_CORRECTION_REL * corr)
    # which of the field's lines is the phase following?
    k = inertia_ratio - 1.0
    p = float(raw["slope"])
    nut_spin = p / k
    nut_sigma = math.hypot(raw["sigma"] / k, nut_spin * inertia_ratio_sigma / k,
                           SYSTEMATIC_REL["mag_phase"] * nut_spin)
    diag.update(field_spin_rad_s=spin, field_sigma_rad_s=sigma, nutation_spin_rad_s=nut_spin,
                nutation_sigma_rad_s=nut_sigma, phase_rate_rad_s=p)
    reading, note = _mag_line(rec, dx, dy, radius, spin, nut_spin, inertia_ratio,
                              decisive_chi2, diag)
    diag["reading"] = reading
    if reading == "nutation":
        return SpinEstimate(m, nut_spin, nut_sigma, True, note, diag)
    return SpinEstimate(m, spin, sigma, True, note, diag)


#: the magnetometer's field line is taken by amplitude when the circle's radius is
#: this many times the largest nutation line the field and the wobble allow
MAG_FIELD_LINE_RATIO = 3.0


def _mag_line(rec: Recording, dx: np.ndarray, dy: np.ndarray, radius: float,
              field_spin: float, nut_spin: float, inertia_ratio: float,
              decisive_chi2: float, diag: dict) -> tuple[str, str]:
    """``field``, ``nutation`` or ``ambiguous``, and a note; diagnostics updated in place.

    Amplitude: the field's part along the angular momentum L, seen in the disc,
    is ``|B| sin(theta)`` with ``tan(theta) = |wxy| / (I3/I1 |w3|)`` (the disc's
    axis against L); the circle traced by the field line has the radius of
    the field across L. A radius above ``MAG_FIELD_LINE_RATIO`` times the
    largest such line (|B| from the magnetometer, |wxy|'s 95th percentile, the
    smaller |spin| of the two readings) cannot be the nutation line.
    Frequencies: both readings refined with the two-line model of ``dx + i dy``
    (the nutation line at (I3/I1 - 1) s and the field line at -s, each with a
    linearly changing amplitude, and a slowly changing offset).
    """
    if rec.mag_T is None:
        return "field", ""
    mz = rec.mag_T[:, 2]
    ok = np.isfinite(dx) & np.isfinite(dy) & np.isfinite(mz)
    g = rec.gyro_rad_s
    use_g = ~(rec.gyro_clip[:, 0] | rec.gyro_clip[:, 1]) & np.isfinite(g[:, 0] + g[:, 1])
    b_abs = float(np.median(np.sqrt(dx[ok] ** 2 + dy[ok] ** 2 + mz[ok] ** 2))) if ok.any() else 0.0
    wxy = float(np.percentile(np.hypot(g[use_g, 0], g[use_g, 1]), 95)) if use_g.any() else np.inf
    w3 = max(min(abs(field_spin), abs(nut_spin)), 1e-9)
    nut_max = b_abs * math.sin(math.atan(wxy / (inertia_ratio * w3)))
    diag["nutation_line_max_T"] = nut_max
    if radius >= MAG_FIELD_LINE_RATIO * nut_max:
        return "field", ""
    t = rec.t_s[ok]
    z = (dx + 1j * dy)[ok] / max(radius, 1e-30)
    span = float(t[-1] - t[0]) if t.size > 1 else 0.0
    if t.size < 32 or span <= 0:
        return "ambiguous", "field or nutation line? (the field lies near the disc axis)"
    fld = _refine_line(t, z, field_spin, inertia_ratio, span)
    nut = _refine_line(t, z, nut_spin, inertia_ratio, span)
    s2 = min(fld[1], nut[1]) / max(2 * t.size - 12, 1)
    dchi2 = (nut[1] - fld[1]) / max(s2, 1e-30)
    diag["dchi2"] = dchi2
    if dchi2 > decisive_chi2:
        return "field", ""
    if dchi2 < -decisive_chi2:
        return "nutation", ("phase follows the field's nutation line (the field lies near "
                            "the disc axis)")
    return "ambiguous", "field or nutation line? (the field lies near the disc axis)"


#: residual gyro bias (rad/s, 1 sigma) after the quiet-stretch bias was taken off: an
#: allowance for the zero-rate level drifting between the quiet stretches and the
#: flight (temperature, time); an assumption, not a measured figure
GYRO_BIAS_RESIDUAL_RAD_S = 0.3 * math.pi / 180.0
#: the bias when none was taken off: the synthetic sensor's zero-rate offset sigma
#: (docs/synthetic.md), 3 dps
GYRO_BIAS_UNCORRECTED_RAD_S = 3.0 * math.pi / 180.0


def spin_from_gyro_z(rec: Recording) -> SpinEstimate:
    """Estimator 4: the mean gyro z rate, when no sample of the window is clipped.

    Sigma: the scatter about a straight line (lag-1 inflated), the residual
    bias (``GYRO_BIAS_RESIDUAL_RAD_S`` when the recording's bias was taken
    off, else ``GYRO_BIAS_UNCORRECTED_RAD_S``) and the LSB's rounding. A
    clipped gz is invalid as a value but its diagnostics keep what it says:
    ``clip_sign`` (the sign of the clipped samples' majority) and
    ``mean_bound_rad_s`` (the mean of sign x gz over the window, clipped samples at
    their reading: the window's mean |spin| is at least that) and
    ``clip_level_rad_s`` (the smallest |gz| of a clipped sample: |spin| is at
    least that).
    """
    m = "gyro_z"
    if rec.n < 2:
        return _invalid(m, "too few samples")
    gz = rec.gyro_rad_s[:, 2]
    clip = rec.gyro_clip[:, 2]
    if np.any(clip):
        lim = rec.gyro_limit_rad_s
        lim_txt = f" at {lim:.1f} rad/s" if lim else ""
        pos = int(np.count_nonzero(clip & (gz > 0)))
        neg = int(np.count_nonzero(clip & (gz < 0)))
        sign = 0.0 if pos == neg else (1.0 if pos > neg else -1.0)
        level = float(np.min(np.abs(gz[clip]))) if sign else 0.0
        # a bound on the window's MEAN |spin|: every clipped sample reads at most the true
        # rate, every other one reads it; the spin may decay through the clip level within
        # the window, so the mean can be below the clip level itself
        # (less 3 sigma of the residual bias, which could raise every reading)
        bias = (GYRO_BIAS_RESIDUAL_RAD_S if "gyro_bias_rad_s" in rec.meta
                else GYRO_BIAS_UNCORRECTED_RAD_S)
        mean_bound = max(float(np.mean(sign * gz)) - 3.0 * bias, 0.0) if sign else 0.0
        return _invalid(m, f"gz saturated{lim_txt}", saturated=True, clip_sign=sign,
                        clip_level_rad_s=level, mean_bound_rad_s=mean_bound,
                        clipped_samples=(pos, neg))
    mean = float(np.mean(gz))
    # spread about a straight line (spin decays slowly), so the decay is not noise
    tau = rec.t_s - rec.t_s[0]
    line = np.polyfit(tau, gz, 1)
    res = gz - np.polyval(line, tau)
    stat = float(np.std(res, ddof=1) / math.sqrt(gz.size)) * _ar1_inflation(res)
    bias = (GYRO_BIAS_RESIDUAL_RAD_S if "gyro_bias_rad_s" in rec.meta
            else GYRO_BIAS_UNCORRECTED_RAD_S)
    sigma = math.hypot(stat, bias)
    return SpinEstimate(m, mean, max(sigma, 1e-6), True, "",
                        dict(slope_rad_s2=float(line[0]), saturated=False,
                             t_mid_s=float(0.5 * (rec.t_s[0] + rec.t_s[-1])),
                             bias_sigma_rad_s=bias))
