"""Rate check: the sample clock measured against an unclipped gyro z.

Every estimator except gz counts radians per second of the time stamps; gz
measures the rate itself. Where gz is unclipped over a flight, the ratio of
the time-based estimates (accelerometer, magnetometer: decisive, valid) to gz
is the ratio of the clock the time stamps assume to the clock the samples
were really taken with. For a log whose times come from a nominal rate (a CSV
without a time column) this measures the logger's effective rate: the
flatball logger's 003 ran at about 75 Hz where 81.5 Hz was assumed.

``check_rate`` pools the ratio over a session's flights; ``apply_rate``
rescales the time-based estimates (``--trust-gyro-rate``) and combines again.
Flight times (release, catch, duration) are not rescaled.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np

from host.flight.spin import (
    SpinEstimate,
    SpinResult,
    combine,
    nutation_reading,
    spin_at_release_from,
)
from host.flight.spin_fit import _weighted_mean

#: estimators whose rate comes from the time stamps and that can measure the clock
TIMED = ("accel_fit", "mag_phase")
#: a rate mismatch larger than this (relative) is reported, when significant
RATE_TOLERANCE = 0.01
#: shortest unclipped flight window (s) that enters the check
MIN_WINDOW_S = 1.0


@dataclass(frozen=True)
class RateCheck:
    """The sample clock of one session measured against gz."""

    session: int
    assumed_rate_hz: float            # the rate the time stamps imply (median)
    ratio: float                      # time-based spin / gz (NaN: nothing to compare)
    ratio_sigma: float
    measured_rate_hz: float           # assumed_rate_hz / ratio
    flights: tuple = ()               # flight numbers that entered
    mismatch: bool = False            # |ratio - 1| > RATE_TOLERANCE and > 3 sigma
    applied: bool = False

    def as_dict(self) -> dict:
        def f(x):
            return x if isinstance(x, float) and math.isfinite(x) else None
        return dict(session=self.session, assumed_rate_hz=f(self.assumed_rate_hz),
                    ratio=f(self.ratio), ratio_sigma=f(self.ratio_sigma),
                    measured_rate_hz=f(self.measured_rate_hz), flights=list(self.flights),
                    mismatch=self.mismatch, applied=self.applied)

    @property
    def message(self) -> str:
        if not math.isfinite(self.ratio):
            return f"session {self.session}: rate not checked (no unclipped gz long enough)"
        word = "MISMATCH" if self.mismatch else "ok"
        return (f"session {self.session}: rate check {word}: the time stamps assume "
                f"{self.assumed_rate_hz:.2f} Hz, gz says {self.measured_rate_hz:.2f} Hz "
                f"(time-based spin / gz = {self.ratio:.4f} +- {self.ratio_sigma:.4f}, "
                f"flights {','.join(str(n) for n in self.flights)})"
                + ("; applied" if self.applied else ""))


def _flight_ratio(res: SpinResult) -> tuple[float, float] | None:
    gz = res.estimates.get("gyro_z")
    if gz is None or not gz.valid or gz.spin_rad_s == 0:
        return None
    timed = [e for m, e in res.estimates.items() if m in TIMED and e.valid
             and e.diagnostics.get("reading") != "ambiguous" and e.spin_rad_s * gz.spin_rad_s > 0]
    if not timed:
        return None
    mean, sigma, _ = _weighted_mean([e.spin_rad_s for e in timed], [e.sigma_rad_s for e in timed])
    r = mean / gz.spin_rad_s
    return r, abs(r) * math.hypot(sigma / abs(mean), gz.sigma_rad_s / abs(gz.spin_rad_s))


def check_rate(session: int, assumed_rate_hz: float, flights: list,
               time_sigma_rel: float = 0.0) -> RateCheck:
    """Pool time-based spin / gz over ``flights`` (number, FlightRelease) of one session.

    ``time_sigma_rel`` (the time base's own uncertainty, already inside the
    estimators' sigmas) is taken back out: it is what is being measured.
    """
    ratios, sigmas, used = [], [], []
    for number, fr in flights:
        w = fr.window
        if not (np.isfinite(w[0]) and w[1] - w[0] >= MIN_WINDOW_S):
            continue
        out = _flight_ratio(fr.spin)
        if out is None:
            continue
        r, s = out
        s = math.sqrt(max(s * s - (time_sigma_rel * r) ** 2, (0.002 * r) ** 2))
        ratios.append(r)
        sigmas.append(s)
        used.append(number)
    nan = float("nan")
    if not ratios:
        return RateCheck(session, assumed_rate_hz, nan, nan, nan)
    ratio, sigma, _ = _weighted_mean(ratios, sigmas)
    mismatch = abs(ratio - 1.0) > RATE_TOLERANCE and abs(ratio - 1.0) > 3.0 * sigma
    return RateCheck(session, assumed_rate_hz, ratio, sigma, assumed_rate_hz / ratio,
                     tuple(used), mismatch)


def _scaled(e: SpinEstimate, ratio: float, ratio_sigma: float) -> SpinEstimate:
    if not e.valid or e.method == "gyro_z":
        return e
    d = e.diagnostics
    if "ratio_accel" in d and "slope" in d:
        # a gyro phase read with the accelerometer's I3/I1: read again with the phase rate
        # rescaled and, where that I3/I1 was 1 + wobble rate / gz, the wobble rate too
        r_acc, r_sig = d["ratio_accel"]
        if "gyro_z" in d.get("depends_on", ()):
            r_acc, r_sig = 1.0 + (r_acc - 1.0) / ratio, r_sig / ratio
        slope, slope_sigma = float(d["slope"]) / ratio, float(d["sigma"]) / ratio
        v, s, used, used_sigma = nutation_reading(slope, slope_sigma, d["ratio_prior"],
                                                  (r_acc, r_sig))
        note = f"read again with the gz-measured rate (x{1 / ratio:.4f})"
        return SpinEstimate(e.method, v, s, True, f"{e.reason}; {note}" if e.reason else note,
                            dict(d, rate_ratio=ratio, ratio_accel=(r_acc, r_sig),
                                 inertia_ratio_used=used, inertia_ratio_used_sigma=used_sigma,
                                 prior_spin_rad_s=float(d["prior_spin_rad_s"]) / ratio))
    v = e.spin_rad_s / ratio
    s = math.hypot(e.sigma_rad_s / ratio, abs(v) * ratio_sigma / ratio)
    note = f"rescaled by the gz-measured rate (x{1 / ratio:.4f})"
    return SpinEstimate(e.method, v, s, True, f"{e.reason}; {note}" if e.reason else note,
                        dict(e.diagnostics, rate_ratio=ratio))


def apply_rate(fr, check: RateCheck, k_sigma: float = 3.0):
    """The FlightRelease with its time-based estimates divided by the measured ratio."""
    if not math.isfinite(check.ratio):
        return fr
    est = {m: _scaled(e, check.ratio, check.ratio_sigma) for m, e in fr.spin.estimates.items()}
    res = combine(est, k_sigma, fr.spin.signal_model)
    old = fr.spin
    gz = old.estimates.get("gyro_z")
    if math.isfinite(old.inertia_ratio_accel) and gz is not None and gz.valid:
        # 1 + wobble rate / gz: the wobble rate is time-based, gz is not
        res = replace(res, inertia_ratio_accel=1.0 + (old.inertia_ratio_accel - 1.0) / check.ratio,
                      inertia_ratio_accel_sigma=old.inertia_ratio_accel_sigma / check.ratio)
    t_mid = 0.5 * (fr.window[0] + fr.window[1])
    if np.isfinite(t_mid):
        res = spin_at_release_from(res, t_mid, fr.release_s)
    return replace(fr, spin=res)
