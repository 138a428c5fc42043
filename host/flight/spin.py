"""Spin rate of a disc in flight from a 9-DOF recording, by several estimators.

Every estimator works on one flight (a ``host.recording.Recording`` already in
the disc frame) and returns a :class:`SpinEstimate`: a value in rad/s
(positive counter-clockwise seen from the disc's top face), a 1-sigma
uncertainty, whether it is valid, and diagnostics for plots.

1. ``accel_fit``: the seed's sinusoid ``k1 sin(k2 (t-a) + k3) + k4 + k5 (t-a)``
   fitted to the accelerometer's x and y separately, started from a
   Lomb-Scargle periodogram (uneven sampling is fine). In free flight the
   accelerometer senses the aerodynamic force, which is nearly fixed in the
   world, so in the disc frame it turns at minus the spin: for a positive spin
   ``ay`` leads ``ax`` by a quarter turn. That quadrature gives the sign.
2. ``gyro_phase``: the body-frame wobble vector (wx, wy) of a torque-free
   axisymmetric body turns at ``(I3/I1 - 1) * w3`` (Euler's equations), so
   ``spin = d/dt atan2(wy, wx) / (I3/I1 - 1)``.
3. ``mag_phase``: the (hard-iron corrected) magnetometer x/y turns at minus
   the spin, because the field is fixed in the world.
4. ``gyro_z``: the gyro's own z rate, a direct measurement, valid only when no
   sample of the window is clipped.

``estimate_spin`` runs all of them and combines the valid ones.
docs/ingest.md explains the methods, their failure modes and the signs.

This module is the public face (the combination, and every public name of the
estimators and fits, re-exported); the estimators are in
``host.flight.spin_methods``, the curves they fit in ``host.flight.spin_fit``.
"""

from __future__ import annotations

import itertools
import logging
import math
from dataclasses import dataclass, field, replace

import numpy as np

from host.flight.signal_model import FRAME_TURN_RAD_S, Reading, SignalModel, from_gyro_z
from host.flight.spin_fit import (
    MAX_PHASE_RMS_RAD,
    MIN_INLIERS,
    SinusoidFit,
    _weighted_mean,
    fit_sinusoid,
    nyquist_rad_s,
    phase_curve,
    phase_slope,
    two_line_components,
    two_line_rss,
)
from host.flight.spin_methods import (
    DEFAULT_INERTIA_RATIO,
    DEFAULT_INERTIA_RATIO_SIGMA,
    DEFAULT_MIN_SPIN_RAD_S,
    MAX_NYQUIST_FRACTION,
    MAX_NYQUIST_FRACTION_GYRO,
    METHODS,
    SYSTEMATIC_REL,
    TILT_CORRECTION_REL,
    ULTRASTAR_INERTIA_RATIO,
    SpinEstimate,
    _invalid,
    nutation_factor,
    spin_from_accel,
    spin_from_gyro_phase,
    spin_from_gyro_z,
    spin_from_mag_phase,
    transverse_offset,
)
from host.recording import Recording

__all__ = [
    "DEFAULT_INERTIA_RATIO",
    "DEFAULT_INERTIA_RATIO_SIGMA",
    "DEFAULT_MIN_SPIN_RAD_S",
    "MAX_NYQUIST_FRACTION",
    "MAX_NYQUIST_FRACTION_GYRO",
    "MAX_PHASE_RMS_RAD",
    "METHODS",
    "MIN_INLIERS",
    "SYSTEMATIC_REL",
    "TILT_CORRECTION_REL",
    "ULTRASTAR_INERTIA_RATIO",
    "SinusoidFit",
    "SpinEstimate",
    "SpinResult",
    "combine",
    "estimate_spin",
    "failed",
    "fit_sinusoid",
    "nutation_factor",
    "nutation_reading",
    "nyquist_rad_s",
    "phase_curve",
    "phase_slope",
    "spin_at_release",
    "spin_at_release_from",
    "spin_from_accel",
    "spin_from_gyro_phase",
    "spin_from_gyro_z",
    "spin_from_mag_phase",
    "two_line_components",
    "two_line_rss",
    "with_time_uncertainty",
]

log = logging.getLogger(__name__)


@dataclass(frozen=True)
class SpinResult:
    """All estimators side by side and their combination.

    The combination is the inverse-variance mean of the largest subset of
    valid estimators that agree within ``k_sigma`` and respect the clipped
    gz's constraints; the others are ``rejected`` (named, with ``disagree``
    set). ``spin_sign`` is "positive", "negative" or "unknown" (then
    ``spin_rad_s`` is NaN and ``magnitude_rad_s`` holds |spin| when known).
    """

    estimates: dict                  # method -> SpinEstimate
    spin_rad_s: float                # inverse-variance mean of the consistent estimates
    sigma_rad_s: float
    disagree: bool                   # some valid estimate was left out, or some pair differs
    chi2_dof: float                  # scatter of the used estimates about the mean
    indirect_rad_s: float            # combination of the estimators that do not use gz
    indirect_sigma_rad_s: float
    gz_pull: float                   # (indirect - gyro_z) / combined sigma, NaN if no gz
    rejected: tuple = ()             # methods left out of the combination
    spin_sign: str = "unknown"       # positive | negative | unknown
    magnitude_rad_s: float = float("nan")
    constraint: str = ""             # what the clipped gz said ("" when not clipped)
    spin_release_rad_s: float = float("nan")       # the spin extrapolated to the release
    spin_release_sigma_rad_s: float = float("nan")
    decay_1_s: float = float("nan")  # relative spin decay used for the extrapolation
    inertia_ratio_measured: float = float("nan")   # 1 + nutation slope / spin (see below)
    inertia_ratio_sigma: float = float("nan")
    # 1 + (the accelerometer's wobble-line rate) / spin, where that line is seen: the
    # I3/I1 the gyro phase is then read with (the prior's otherwise)
    inertia_ratio_accel: float = float("nan")
    inertia_ratio_accel_sigma: float = float("nan")
    signal_model: SignalModel | None = field(default=None, compare=False, repr=False)

    def value(self, method: str) -> float:
        e = self.estimates.get(method)
        return float("nan") if e is None else e.spin_rad_s


def _consistent(a: SpinEstimate, b: SpinEstimate, k_sigma: float) -> bool:
    return abs(a.spin_rad_s - b.spin_rad_s) <= k_sigma * math.hypot(a.sigma_rad_s, b.sigma_rad_s)


def _subsets(valid: list, k_sigma: float) -> list[tuple]:
    """Every largest subset of ``valid`` whose members agree pairwise within k_sigma."""
    n = len(valid)
    for size in range(n, 0, -1):
        found = [c for c in itertools.combinations(range(n), size)
                 if all(_consistent(valid[i], valid[j], k_sigma)
                        for i, j in itertools.combinations(c, 2))]
        if found:
            return found
    return []


def _subset_score(pool: list, c: tuple) -> tuple[float, float]:
    _, sigma, chi2 = _weighted_mean([pool[i].spin_rad_s for i in c],
                                       [pool[i].sigma_rad_s for i in c])
    return (chi2 if len(c) > 1 else 0.0), sigma


def combine(estimates: dict, k_sigma: float = 3.0,
            model: SignalModel | None = None) -> SpinResult:
    """The largest consistent subset of the valid estimates, inverse-variance weighted.

    A clipped gz gives the sign and a lower bound of |spin| (its clip level):
    estimates that break them are rejected first. Among the largest subsets
    of estimates that agree pairwise within ``k_sigma``, the one whose sign
    the clipped gz (or a valid gz) supports is taken; if subsets of both signs
    remain and nothing decides between them, the sign is "unknown". Only
    "ambiguous"-signed estimates (their own reading undecided) cannot decide
    a sign alone either. The sign and the bound are the flight's
    :class:`SignalModel`'s (built from gz when not given).
    """
    nan = float("nan")
    if model is None:
        model = from_gyro_z(estimates.get("gyro_z"), DEFAULT_INERTIA_RATIO,
                            DEFAULT_INERTIA_RATIO_SIGMA)
    # an estimate read with a quantity measured from the others (the gyro phase with the
    # I3/I1 of the accelerometer's wobble line against their spin) is not independent of
    # them: shown, not counted
    valid = [e for e in estimates.values() if e.valid and np.isfinite(e.sigma_rad_s)
             and not e.diagnostics.get("depends_on")]
    constraint = model.constraint
    rejected = [e.method for e in valid
                if not model.allows(e.spin_rad_s, e.sigma_rad_s, k_sigma)]
    pool = [e for e in valid if e.method not in rejected]
    subsets = _subsets(pool, k_sigma)
    gz = estimates.get("gyro_z")
    gz_ok = gz is not None and gz.valid and any(e is gz for e in pool)
    if gz_ok:
        with_gz = [c for c in subsets if any(pool[i] is gz for i in c)]
        subsets = with_gz or subsets
    signs = {math.copysign(1.0, pool[i].spin_rad_s) for c in subsets for i in c}
    used: tuple = ()
    if len(signs) == 1:
        # among equal-size subsets of one sign, the one with the smallest scatter
        # (a tie of single estimates: the most precise)
        used = min(subsets, key=lambda c: _subset_score(pool, c))
    chosen = [pool[i] for i in used]
    decided = bool(chosen) and (bool(model.sign) or gz_ok or any(
        e.diagnostics.get("reading") != "ambiguous" for e in chosen))
    rejected += [e.method for e in pool if all(e is not c for c in chosen)]
    mag = nan
    if chosen:
        mean, sigma, chi2 = _weighted_mean([e.spin_rad_s for e in chosen],
                                           [e.sigma_rad_s for e in chosen])
        mag = abs(mean)
    else:
        mags = [abs(e.spin_rad_s) for e in pool]
        if pool and max(mags) - min(mags) <= 0.03 * max(mags):
            mag = float(np.mean(mags))
        mean = sigma = chi2 = nan
    if not decided:
        mean = sigma = nan
    spin_sign = "unknown" if not np.isfinite(mean) else ("positive" if mean > 0 else "negative")
    disagree = bool(rejected)
    indirect = [e for e in chosen if e.method != "gyro_z"]
    if indirect:
        imean, isig, _ = _weighted_mean([e.spin_rad_s for e in indirect],
                                        [e.sigma_rad_s for e in indirect])
    else:
        imean = isig = nan
    pull = nan
    if gz is not None and gz_ok and indirect:
        pull = (imean - gz.spin_rad_s) / math.hypot(isig, gz.sigma_rad_s)
    return SpinResult(estimates, mean, sigma, disagree, chi2, imean, isig, pull,
                      rejected=tuple(sorted(set(rejected), key=list(estimates).index)),
                      spin_sign=spin_sign, magnitude_rad_s=mag, constraint=constraint,
                      signal_model=model)


def with_time_uncertainty(e: SpinEstimate, rel: float) -> SpinEstimate:
    """Add a relative time-base uncertainty to a rate-from-timing estimate."""
    if not e.valid or rel <= 0:
        return e
    sigma = math.hypot(e.sigma_rad_s, rel * e.spin_rad_s)
    return SpinEstimate(e.method, e.spin_rad_s, sigma, True, e.reason, e.diagnostics)


def _options(est: dict, ratio: float, ratio_sigma: float) -> dict:
    """Every valid estimator's possible readings (:class:`Reading`) for the joint assignment."""
    out: dict = {}
    acc = est.get("accel_fit")
    if acc is not None and acc.valid:
        d = acc.diagnostics
        main = Reading(acc.method, "air", acc.spin_rad_s, acc.sigma_rad_s)
        out[acc.method] = [main]
        if d.get("reading") == "ambiguous" and "alternative_spin_rad_s" in d:
            alt = float(d["alternative_spin_rad_s"])
            sigma = math.hypot(acc.sigma_rad_s, abs(abs(alt) - abs(acc.spin_rad_s)))
            # the fit's own preference: its sign chi2 summed over the pieces
            out[acc.method].append(Reading(acc.method, "air, other reading", alt, sigma,
                                           abs(float(d.get("sign_chi2", 0.0)))))
    gp = est.get("gyro_phase")
    if gp is not None and gp.valid:
        d = gp.diagnostics
        label = str(d.get("reading", ""))
        if label == "ambiguous" and "precession_spin_rad_s" in d:
            dchi2 = float(d.get("dchi2", 0.0))
            out[gp.method] = [
                Reading(gp.method, "nutation", gp.spin_rad_s, gp.sigma_rad_s, max(dchi2, 0.0)),
                Reading(gp.method, "precession", float(d["precession_spin_rad_s"]),
                        _precession_sigma(gp, ratio_sigma, ratio), max(-dchi2, 0.0))]
        else:
            out[gp.method] = [Reading(gp.method, label, gp.spin_rad_s, gp.sigma_rad_s)]
    mp = est.get("mag_phase")
    if mp is not None and mp.valid:
        d = mp.diagnostics
        label = str(d.get("reading", "field"))
        if label == "ambiguous" and "nutation_spin_rad_s" in d:
            # the field line at -s or, where the field lies near the disc's axis, its
            # nutation line at (I3/I1 - 1) s: the fit's own chi2 difference as the cost
            dchi2 = float(d.get("dchi2", 0.0))
            out[mp.method] = [
                Reading(mp.method, "field", float(d["field_spin_rad_s"]),
                        float(d["field_sigma_rad_s"]), max(-dchi2, 0.0)),
                Reading(mp.method, "nutation", float(d["nutation_spin_rad_s"]),
                        float(d["nutation_sigma_rad_s"]), max(dchi2, 0.0))]
        else:
            out[mp.method] = [Reading(mp.method, label, mp.spin_rad_s, mp.sigma_rad_s)]
    return out


def _precession_sigma(gp: SpinEstimate, ratio_sigma: float, ratio: float) -> float:
    """Sigma of an ambiguous gyro phase read as the precession line (no I3/I1 in it)."""
    d = gp.diagnostics
    pre = float(d["precession_spin_rad_s"])
    # the precession line does not involve I3/I1; its phase sigma is the statistical
    # part of the nutation reading's, scaled by (I3/I1 - 1)
    k = ratio - 1.0
    stat = math.sqrt(max(gp.sigma_rad_s**2 - (gp.spin_rad_s * ratio_sigma / k) ** 2, 0.0))
    sigma = max(stat * k, float(d.get("precession_sigma_rad_s", 0.0)), 1e-6)
    return math.hypot(sigma, SYSTEMATIC_REL["gyro_phase_precession"] * pre, FRAME_TURN_RAD_S)


def _joint_readings(model: SignalModel, est: dict, ratio: float, ratio_sigma: float,
                    k_sigma: float) -> tuple[SignalModel, dict]:
    """Every ambiguous estimator's reading chosen jointly by the flight's signal model.

    The accelerometer's (air line at -spin, or its other reading) and the gyro
    phase's (nutation or precession line) are assigned together with the
    magnetometer and gz (:meth:`SignalModel.assign`). An estimator whose
    reading the joint choice settles says with which estimators; when the
    choice is not decisive it stays "ambiguous" (alone it cannot give the
    combination a sign). A gyro phase whose chosen reading is still far from
    the others is invalid ("neither").
    """
    options = _options(est, ratio, ratio_sigma)
    model, chosen = model.assign(options, k_sigma)
    out = dict(est)
    for m, r in chosen.items():
        e = est[m]
        if len(options.get(m, ())) < 2:
            continue
        others = [o for o in chosen if o != m]
        names = "/".join(others + (["gyro_z"] if np.isfinite(model.gz_rad_s) else []))
        if not names:
            continue          # nothing else measured the spin: the estimator's own reading
        d = dict(e.diagnostics)
        if m == "gyro_phase":
            out[m] = _gyro_reading(e, d, r, model, chosen, names)
        elif m == "mag_phase":
            d["reading"] = f"{r.label} (by agreement)" if model.decisive else "ambiguous"
            out[m] = SpinEstimate(m, r.spin_rad_s, r.sigma_rad_s, True,
                                  f"{r.label} line, chosen jointly with {names}", d)
        else:
            d["reading"] = "by agreement" if model.decisive else "ambiguous"
            out[m] = SpinEstimate(m, r.spin_rad_s, r.sigma_rad_s, True,
                                  f"sign chosen jointly with {names}", d)
    return model, out


def _gyro_reading(e: SpinEstimate, d: dict, r: Reading, model: SignalModel, chosen: dict,
                  names: str) -> SpinEstimate:
    v = [x.spin_rad_s for k, x in chosen.items() if k != e.method]
    s = [x.sigma_rad_s for k, x in chosen.items() if k != e.method]
    if np.isfinite(model.gz_rad_s):
        v.append(model.gz_rad_s)
        s.append(model.gz_sigma_rad_s)
    ref, ref_sigma, _ = _weighted_mean(v, s)
    nut, pre = float(d["nutation_spin_rad_s"]), float(d["precession_spin_rad_s"])
    tol = max(4.0 * math.hypot(e.sigma_rad_s, ref_sigma), 0.03 * abs(ref))
    if min(abs(nut - ref), abs(pre - ref)) > tol:
        d["reading"] = "neither"
        return SpinEstimate(e.method, float("nan"), float("nan"), False,
                            f"one line only, and neither reading ({nut:.2f} or {pre:.2f} rad/s)"
                            f" agrees with {names}", d)
    d["reading"] = f"{r.label} (by agreement)"
    return SpinEstimate(e.method, r.spin_rad_s, r.sigma_rad_s, True,
                        f"{r.label} line, chosen jointly with {names}", d)


def failed(reason: str) -> SpinResult:
    """A SpinResult with every estimator invalid for the same reason."""
    return combine({m: _invalid(m, reason) for m in METHODS})


def estimate_spin(rec: Recording, inertia_ratio: float = DEFAULT_INERTIA_RATIO,
                  inertia_ratio_sigma: float = DEFAULT_INERTIA_RATIO_SIGMA,
                  k_sigma: float = 3.0,
                  min_spin_rad_s: float = DEFAULT_MIN_SPIN_RAD_S,
                  time_sigma_rel: float = 0.0,
                  release_s: float | None = None) -> SpinResult:
    """Run every estimator on one flight window and combine them.

    ``min_spin_rad_s`` bounds the accelerometer's frequency search from below
    (for a flight that saturates gz, the spin is at least the gyro's limit).
    ``time_sigma_rel`` is the relative uncertainty of the time base (0 for a
    card's microsecond stamps; a few per cent for a log whose times were
    made from a nominal rate): it enters every estimator that counts turns
    per second, not gz, which measures a rate directly. With ``release_s``
    the combined spin is also extrapolated to the release
    (:func:`spin_at_release`).
    """
    gz = spin_from_gyro_z(rec)
    use = ~(rec.gyro_clip[:, 0] | rec.gyro_clip[:, 1])
    z_xy = rec.gyro_rad_s[:, 0] + 1j * rec.gyro_rad_s[:, 1]
    offset = (transverse_offset(rec.t_s, z_xy, use & np.isfinite(z_xy)) if rec.n
              else np.zeros(0, dtype=complex))
    model = from_gyro_z(gz, inertia_ratio, inertia_ratio_sigma,
                        complex(np.mean(offset)) if offset.size else 0j)
    est = {
        "accel_fit": spin_from_accel(rec, omega_min=min_spin_rad_s,
                                     inertia_ratio=model.inertia_ratio,
                                     inertia_ratio_sigma=model.inertia_ratio_sigma),
        "gyro_phase": spin_from_gyro_phase(rec, model.inertia_ratio, model.inertia_ratio_sigma,
                                           offset=offset),
        "mag_phase": spin_from_mag_phase(rec, inertia_ratio=model.inertia_ratio,
                                         inertia_ratio_sigma=model.inertia_ratio_sigma),
        "gyro_z": gz,
    }
    for m in ("accel_fit", "gyro_phase", "mag_phase"):
        est[m] = with_time_uncertainty(est[m], time_sigma_rel)
    model, est = _joint_readings(model, est, inertia_ratio, inertia_ratio_sigma, k_sigma)
    for e in est.values():
        log.debug("%s: spin %s +- %s (%s)", e.method, e.spin_rad_s, e.sigma_rad_s, e.reason)
    res = combine(est, k_sigma, model)
    res = _reread_rejected(res, model, k_sigma)
    res = _with_measured_ratio(res)
    res = _gyro_phase_with_accel_ratio(res, inertia_ratio, inertia_ratio_sigma, k_sigma)
    if release_s is not None and rec.n:
        res = spin_at_release(res, rec, release_s)
    return res


def _reread_rejected(res: SpinResult, model: SignalModel, k_sigma: float) -> SpinResult:
    """Rejected accel / gyro-phase / magnetometer estimates whose line is another of the model's.

    With the combination's spin (which a rejected estimate did not enter) as the
    reference, the frequency a rejected estimator followed is matched against
    the other lines of its signal (:meth:`SignalModel.reread`): an accelerometer
    that locked onto the wobble line's harmonic, a gyro phase that followed the
    precession line where it took the nutation line, a magnetometer whose phase
    followed the field's nutation line where it took the field line. A match is re-read as that
    line (its value from its own frequency, the note says which line and by
    which reference) and the flight combined again; no match stays rejected.
    """
    if not np.isfinite(res.spin_rad_s) or not res.rejected:
        return res
    est = dict(res.estimates)
    changed = False
    for m in res.rejected:
        e = est[m]
        if not e.valid or m not in ("accel_fit", "gyro_phase", "mag_phase"):
            continue
        if m == "accel_fit":
            f = float(e.diagnostics.get("nutation_factor", 1.0))
            freq, freq_sigma = -e.spin_rad_s * f, e.sigma_rad_s * f
        elif m == "mag_phase":
            if not str(e.diagnostics.get("reading", "field")).startswith(("field", "ambiguous")) \
                    or "phase_rate_rad_s" not in e.diagnostics:
                continue
            freq = float(e.diagnostics["phase_rate_rad_s"])
            freq_sigma = float(e.diagnostics.get("sigma", math.nan))
        else:
            if "slope" not in e.diagnostics:
                continue
            freq = float(e.diagnostics["slope"])
            freq_sigma = float(e.diagnostics.get("sigma", math.nan))
        if not np.isfinite(freq_sigma):
            continue
        out = model.reread(m, freq, freq_sigma, res.spin_rad_s, res.sigma_rad_s, k_sigma)
        if out is None:
            continue
        line, spin, sigma = out
        if m == "accel_fit":
            spin /= float(e.diagnostics.get("nutation_factor", 1.0))
        if not model.allows(spin, sigma, k_sigma):
            continue
        d = dict(e.diagnostics, reading=f"{line.split()[-1]} (re-read)",
                 first_reading_rad_s=e.spin_rad_s)
        est[m] = SpinEstimate(m, spin, sigma, True,
                              f"re-read as the {line} line (its first reading {e.spin_rad_s:.2f}"
                              f" rad/s disagreed with the combination, {res.spin_rad_s:.2f})", d)
        changed = True
    if not changed:
        return res
    again = combine(est, k_sigma, model)
    return again if np.isfinite(again.spin_rad_s) else res


def _with_measured_ratio(res: SpinResult) -> SpinResult:
    """I3/I1 = 1 + (wobble phase slope) / spin, where the phase follows the nutation line.

    The spin is the combination of the chosen estimators other than the gyro
    phase (gz when valid, else the magnetometer and accelerometer): the
    flight measures its own inertia ratio instead of assuming the prior. NaN
    when the phase does not follow the nutation line or nothing else measured
    the spin.
    """
    gp = res.estimates.get("gyro_phase")
    if gp is None or not gp.valid or not str(gp.diagnostics.get("reading", "")).startswith(
            "nutation") or "slope" not in gp.diagnostics:
        return res
    others = [e for m, e in res.estimates.items() if m != "gyro_phase" and e.valid
              and m not in res.rejected]
    if not others:
        return res
    ref, ref_sigma, _ = _weighted_mean([e.spin_rad_s for e in others],
                                       [e.sigma_rad_s for e in others])
    if not (np.isfinite(ref) and ref != 0):
        return res
    slope = float(gp.diagnostics["slope"])
    slope_sigma = float(gp.diagnostics.get("sigma", math.nan))
    ratio = 1.0 + slope / ref
    sigma = abs(slope / ref) * math.hypot(slope_sigma / slope if slope else math.inf,
                                          ref_sigma / ref)
    model = res.signal_model.with_measured_ratio(ratio, sigma) if res.signal_model else None
    return replace(res, inertia_ratio_measured=ratio, inertia_ratio_sigma=sigma,
                   signal_model=model)


def nutation_reading(slope: float, slope_sigma: float, prior: tuple[float, float],
                     measured: tuple[float, float]) -> tuple[float, float, float, float]:
    """A nutation-line phase rate read with I3/I1 = the prior and a measurement combined.

    (spin, sigma, I3/I1 used, its sigma): ``slope / (r - 1)`` with r the
    inverse-variance mean of ``prior`` and ``measured`` (each (value, sigma)).
    """
    wp, wm = prior[1] ** -2, measured[1] ** -2
    used = (prior[0] * wp + measured[0] * wm) / (wp + wm)
    used_sigma = (wp + wm) ** -0.5
    value = slope / (used - 1.0)
    sigma = abs(value) * math.hypot(slope_sigma / slope, used_sigma / (used - 1.0))
    return value, sigma, used, used_sigma


def _gyro_phase_with_accel_ratio(res: SpinResult, prior: float, prior_sigma: float,
                                 k_sigma: float) -> SpinResult:
    """The gyro phase read with the I3/I1 the accelerometer's wobble line measures.

    Where the accelerometer sees its wobble line (``wobble_rate_rad_s``, fitted
    freely) and is part of the combination, ``I3/I1 = 1 + wobble rate / spin``,
    the spin being the combination of the chosen estimators other than the gyro
    phase (gz when valid). A gyro phase on the nutation line is then read with
    the inverse-variance mean of that measurement and the prior (``prior`` +-
    ``prior_sigma``; a prior sigma of 0, a ratio given as known, leaves it
    alone): ``slope / (I3/I1 - 1)``, nearly ``slope x spin / wobble rate`` when
    the measurement is the sharper. That value follows the reference spin, so
    it is marked ``depends_on`` and the combination does not count it again
    (the value with the prior alone stays in the diagnostics).
    """
    acc, gp = res.estimates.get("accel_fit"), res.estimates.get("gyro_phase")
    if acc is None or gp is None or not acc.valid or "accel_fit" in res.rejected:
        return res
    w = float(acc.diagnostics.get("wobble_rate_rad_s", math.nan))
    w_sigma = float(acc.diagnostics.get("wobble_rate_sigma_rad_s", math.nan))
    others = [e for m, e in res.estimates.items() if m != "gyro_phase" and e.valid
              and m not in res.rejected and not e.diagnostics.get("depends_on")]
    if not (np.isfinite(w) and np.isfinite(w_sigma) and others):
        return res
    ref, ref_sigma, _ = _weighted_mean([e.spin_rad_s for e in others],
                                       [e.sigma_rad_s for e in others])
    if not (np.isfinite(ref) and ref * w > 0):
        return res
    ratio = 1.0 + w / ref
    ratio_sigma = abs(w / ref) * math.hypot(w_sigma / w, ref_sigma / ref)
    out = replace(res, inertia_ratio_accel=ratio, inertia_ratio_accel_sigma=ratio_sigma)
    d = gp.diagnostics
    if not (gp.valid and str(d.get("reading", "")).startswith("nutation") and "slope" in d
            and "gyro_phase" not in res.rejected and prior_sigma > 0 and ratio_sigma > 0):
        return out
    slope, slope_sigma = float(d["slope"]), float(d.get("sigma", math.nan))
    if not (np.isfinite(slope_sigma) and slope * w > 0):
        return out
    value, sigma, used, used_sigma = nutation_reading(slope, slope_sigma, (prior, prior_sigma),
                                                      (ratio, ratio_sigma))
    names = "/".join(e.method for e in others)
    nd = dict(d, depends_on=tuple(e.method for e in others), prior_spin_rad_s=gp.spin_rad_s,
              prior_sigma_rad_s=gp.sigma_rad_s, inertia_ratio_used=used,
              inertia_ratio_used_sigma=used_sigma, inertia_ratio_source="accel wobble line",
              ratio_prior=(prior, prior_sigma), ratio_accel=(ratio, ratio_sigma))
    note = (f"I3/I1 {used:.3f} +- {used_sigma:.3f}: the accelerometer's wobble line against "
            f"{names} ({ratio:.3f} +- {ratio_sigma:.3f}) with the prior (not counted again "
            "in the combination)")
    est = dict(res.estimates)
    est["gyro_phase"] = SpinEstimate("gyro_phase", value, sigma, True,
                                     "; ".join(x for x in (gp.reason, note) if x), nd)
    again = combine(est, k_sigma, res.signal_model)
    if np.isfinite(res.spin_rad_s) and not np.isfinite(again.spin_rad_s):
        return out      # the gyro phase was needed to decide: kept as an estimate of its own
    return replace(again, inertia_ratio_measured=res.inertia_ratio_measured,
                   inertia_ratio_sigma=res.inertia_ratio_sigma, inertia_ratio_accel=ratio,
                   inertia_ratio_accel_sigma=ratio_sigma)


#: relative spin decay (1/s) assumed when the window cannot measure it, and its sigma:
#: the synthetic flights (rigid simulator, Hummel's coefficients) lose 0-2 % a second
DECAY_PRIOR_1_S = (0.01, 0.01)


def _decay_of(res: SpinResult) -> tuple[float, float, str]:
    """Relative decay rate k (spin ~ exp(-k t)) and its sigma, from the best source."""
    gz = res.estimates.get("gyro_z")
    mean = res.spin_rad_s
    if gz is not None and gz.valid and mean:
        slope = float(gz.diagnostics.get("slope_rad_s2", math.nan))
        if np.isfinite(slope):
            return -slope / mean, max(abs(0.1 * slope / mean), 1e-4), "gyro_z"
    mp = res.estimates.get("mag_phase")
    if mp is not None and mp.valid and mean and "rate_change_rad_s2" in mp.diagnostics:
        # the field's phase turns at minus the spin: its rate change is minus the spin's
        dk = float(mp.diagnostics["rate_change_rad_s2"])
        k = dk / mean
        if abs(k) < 0.2:
            return k, max(0.5 * abs(k), 0.005), "mag_phase"
    return DECAY_PRIOR_1_S[0], DECAY_PRIOR_1_S[1], "prior"


def spin_at_release(res: SpinResult, rec: Recording, release_s: float) -> SpinResult:
    """The combined spin extrapolated from the window's middle back to ``release_s``.

    The window mean is the spin at the window's middle (the spin decays
    nearly linearly over a flight); the decay comes from gz's slope when gz
    is valid, else from the magnetometer phase's curvature, else a prior
    (``DECAY_PRIOR_1_S``). Sigma: the mean's and the decay's (times the lever
    arm) in quadrature.
    """
    return spin_at_release_from(res, 0.5 * (float(rec.t_s[0]) + float(rec.t_s[-1])), release_s)


def spin_at_release_from(res: SpinResult, t_mid_s: float, release_s: float) -> SpinResult:
    """:func:`spin_at_release` with the window's middle time given."""
    if not np.isfinite(res.spin_rad_s):
        return res
    lever = float(t_mid_s) - float(release_s)
    k, k_sigma, _src = _decay_of(res)
    value = res.spin_rad_s * math.exp(k * lever)
    sigma = math.hypot(res.sigma_rad_s * math.exp(k * lever), abs(value) * k_sigma * lever)
    return replace(res, spin_release_rad_s=value, spin_release_sigma_rad_s=sigma, decay_1_s=k)
