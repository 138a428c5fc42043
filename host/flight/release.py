"""Release state of each flight: timing, spin, wobble, throw type, and the simulator's input.

A flight segment (from ``host.flight.split.split_flights``) gives the release and
catch times; the estimators run on the samples between them, trimmed by
``trim_s`` at both ends so the hand's impulses do not enter the fits. Spin is
in the disc frame (z out of the top face), positive counter-clockwise seen
from the top face.

Throw type, for a stated throwing hand: a right-handed backhand spins
negative (clockwise seen from above), a right-handed forehand positive; a
left hand mirrors both. A disc flying upside down (the aerodynamic force,
mostly lift, points along -z of the disc) is a hammer when it spins the
forehand way, a thumber when it spins the backhand way.
"""

from __future__ import annotations

import logging
import math
from dataclasses import dataclass, replace

import numpy as np
from scipy.ndimage import uniform_filter1d

from host.flight.spin import (
    DEFAULT_INERTIA_RATIO,
    DEFAULT_INERTIA_RATIO_SIGMA,
    DEFAULT_MIN_SPIN_RAD_S,
    SpinResult,
    estimate_spin,
)
from host.flight.spin import failed as spin_failed
from host.flight.wobble import EARLY_SPAN_S, WobbleEstimate, estimate_wobble
from host.recording import Recording
from host.sim.types import ReleaseState

log = logging.getLogger(__name__)

HANDS = ("right", "left")

#: |median disc-frame acc z| below this (m/s^2) leaves upright/inverted undecided
#: (a low-lift flight); such a flight is classified as upright with a "?".
UPRIGHT_MIN_MPS2 = 3.0


@dataclass(frozen=True)
class FlightRelease:
    """Everything measured about one flight."""

    index: int
    session: int
    start: int                   # first sample index of the flight in its recording
    stop: int                    # one past the last
    release_s: float
    catch_s: float
    duration_s: float
    saturated: bool              # gz clipped during the flight
    window: tuple                # (t_first_s, t_last_s) of the samples the estimators used
    n_samples: int
    spin: SpinResult
    wobble: WobbleEstimate
    attitude: str                # "upright" | "inverted" | "unknown"
    throw_type: str              # backhand | forehand | hammer | thumber | unknown
    hand: str

    @property
    def spin_rad_s(self) -> float:
        return self.spin.spin_rad_s

    @property
    def spin_sigma_rad_s(self) -> float:
        return self.spin.sigma_rad_s

    @property
    def spin_release_rad_s(self) -> float:
        """The spin at release (the window mean extrapolated with the fitted decay)."""
        return self.spin.spin_release_rad_s

    @property
    def spin_release_sigma_rad_s(self) -> float:
        return self.spin.spin_release_sigma_rad_s


def classify_throw(spin_rad_s: float, attitude: str, hand: str = "right") -> str:
    """backhand / forehand (upright) or thumber / hammer (inverted) from the spin sign.

    An ``unknown`` attitude is taken as upright (the common case) and marked
    with a trailing "?".
    """
    if hand not in HANDS:
        raise ValueError(f"hand must be one of {HANDS}, got {hand!r}")
    if not np.isfinite(spin_rad_s) or spin_rad_s == 0:
        return "unknown"
    forehand_sign = 1.0 if hand == "right" else -1.0
    forehand_way = math.copysign(1.0, spin_rad_s) == forehand_sign
    if attitude == "inverted":
        return "hammer" if forehand_way else "thumber"
    kind = "forehand" if forehand_way else "backhand"
    return kind if attitude == "upright" else kind + "?"


def attitude_of(rec: Recording) -> str:
    """upright / inverted at release: sign of the median disc-frame acc z early in flight.

    The first third of the window (at least 5 samples) is used: a long throw
    may roll over or fly into negative lift later, but the throw type is
    decided at release.
    """
    if rec.n == 0:
        return "unknown"
    k = min(rec.n, max(5, rec.n // 3))
    az = float(np.median(rec.acc_mps2[:k, 2]))
    if az > UPRIGHT_MIN_MPS2:
        return "upright"
    if az < -UPRIGHT_MIN_MPS2:
        return "inverted"
    return "unknown"


def gyro_bias(rec: Recording, window_s: float = 0.5, max_rate_rad_s: float = 0.3,
              max_std_rad_s: float = 0.1, min_quiet_s: float = 2.0) -> np.ndarray | None:
    """The gyro's bias (rad/s, disc frame) from the recording's quiet stretches.

    A sample is quiet when, over ``window_s`` around it, the mean |w| is below
    ``max_rate_rad_s`` and its spread below ``max_std_rad_s`` (the disc lying
    still or held); the bias is the mean gyro over the quiet samples. None
    when there is less than ``min_quiet_s`` of quiet, or no finite gyro.
    """
    if rec.n < 10:
        return None
    g = rec.gyro_rad_s
    if not np.all(np.isfinite(g)):
        return None
    dt = float(np.median(np.diff(rec.t_s)))
    if not dt > 0:
        return None
    k = max(3, round(window_s / dt))
    amp = np.linalg.norm(g, axis=1)
    mean = uniform_filter1d(amp, k, mode="nearest")
    var = uniform_filter1d(amp * amp, k, mode="nearest") - mean * mean
    quiet = (mean < max_rate_rad_s) & (var < max_std_rad_s**2) & ~rec.gyro_clip.any(axis=1)
    if np.count_nonzero(quiet) * dt < min_quiet_s:
        return None
    return g[quiet].mean(axis=0)


def without_gyro_bias(rec: Recording, bias: np.ndarray) -> Recording:
    """The recording with ``bias`` taken off the gyro (clip flags kept)."""
    return replace(rec, gyro_rad_s=rec.gyro_rad_s - np.asarray(bias, dtype=float),
                   meta=dict(rec.meta, gyro_bias_rad_s=[float(b) for b in bias]))


def estimation_window(rec: Recording, release_s: float, catch_s: float,
                      trim_s: float = 0.1) -> tuple[int, int]:
    """Sample index range [i, j) strictly inside release..catch, trimmed at both ends.

    The trim shrinks to a quarter of the flight for short flights.
    """
    dur = catch_s - release_s
    trim = min(trim_s, 0.25 * max(dur, 0.0))
    i = int(np.searchsorted(rec.t_s, release_s + trim, side="left"))
    j = int(np.searchsorted(rec.t_s, catch_s - trim, side="right"))
    return i, max(i, j)


def _impulses(sig: np.ndarray, floor: float) -> np.ndarray:
    """Samples at a jump of ``sig``: a step between neighbours above 6 MAD of all steps (or floor).

    Both samples of a jumping pair are marked. Steps, not deviations from a
    running median: a median filter keeps edges, so it would miss a step.
    """
    d = np.abs(np.diff(sig))
    mad = 1.4826 * float(np.median(np.abs(d - np.median(d))))
    jump = d > max(floor, 6.0 * mad + float(np.median(d)))
    out = np.zeros(sig.size, dtype=bool)
    out[:-1] |= jump
    out[1:] |= jump
    return out


def free_flight_core(rec: Recording, i: int, j: int, guard_s: float = 0.05,
                     min_keep: float = 0.4) -> tuple[int, int]:
    """The longest stretch of [i, j) free of impulses, as sample indices [i2, j2).

    An impulse is a sudden jump between neighbouring samples of |a|, of |wxy|
    or (when not clipped) of gz: the tail of the throw, a touch of the
    ground, a catch that the splitter placed late. Samples within ``guard_s``
    of an impulse are left out too. If the stretch would keep less than
    ``min_keep`` of the window, the whole window is returned.
    """
    n = j - i
    if n < 16:
        return i, j
    t = rec.t_s[i:j]
    dt = float(np.median(np.diff(t)))
    acc = rec.acc_mps2[i:j]
    gyro = rec.gyro_rad_s[i:j]
    bad = _impulses(np.linalg.norm(acc, axis=1), 3.0)
    bad |= _impulses(np.hypot(gyro[:, 0], gyro[:, 1]), 1.0)
    if not np.any(rec.gyro_clip[i:j, 2]):
        bad |= _impulses(gyro[:, 2], 1.0)
    if not bad.any():
        return i, j
    guard = max(1, round(guard_s / dt))
    spread = np.convolve(bad.astype(np.int8), np.ones(2 * guard + 1, dtype=np.int8), "same") > 0
    good = ~spread
    edges = np.diff(np.concatenate([[0], good.astype(np.int8), [0]]))
    starts, stops = np.flatnonzero(edges == 1), np.flatnonzero(edges == -1)
    if starts.size == 0:
        return i, j
    longest = int(np.argmax(stops - starts))
    a, b = int(starts[longest]), int(stops[longest])
    if b - a < min_keep * n:
        return i, j
    return i + a, i + b


def measure_flight(rec: Recording, segment, hand: str = "right",
                   inertia_ratio: float = DEFAULT_INERTIA_RATIO,
                   inertia_ratio_sigma: float = DEFAULT_INERTIA_RATIO_SIGMA,
                   trim_s: float = 0.1, core: bool = True,
                   time_sigma_rel: float = 0.0) -> FlightRelease:
    """Run the estimators on one flight segment of ``rec``.

    ``segment`` needs ``index``, ``start``, ``stop`` (sample indices),
    ``saturated`` and ``release_s``/``catch_s`` (``start_s``/``end_s`` are used
    when those are missing or NaN). The estimators see the samples between
    release and catch, trimmed by ``trim_s``, and with ``core`` only the
    longest impulse-free stretch of those (:func:`free_flight_core`).
    """
    release_s = _time_attr(segment, "release_s", "start_s")
    catch_s = _time_attr(segment, "catch_s", "end_s")
    i, j = estimation_window(rec, release_s, catch_s, trim_s)
    if core:
        i, j = free_flight_core(rec, i, j)
    win = rec.slice(i, j)
    # a flight that saturates gz spins at least at the gyro's limit
    lim = rec.gyro_limit_rad_s
    sat_win = bool(win.n and np.any(win.gyro_clip[:, 2]))
    min_spin = 0.9 * lim if (sat_win and lim) else DEFAULT_MIN_SPIN_RAD_S
    # NaN and inf are handled by the estimators' own validity checks; a numerical
    # failure of one flight must not stop the others
    with np.errstate(invalid="ignore", divide="ignore", over="ignore", under="ignore"):
        try:
            spin = estimate_spin(win, inertia_ratio, inertia_ratio_sigma, min_spin_rad_s=min_spin,
                                 time_sigma_rel=time_sigma_rel, release_s=release_s)
        except (ValueError, np.linalg.LinAlgError, FloatingPointError) as exc:
            if "inertia ratio" in str(exc):
                raise
            log.warning("flight %s: spin estimation failed: %s", segment.index, exc)
            spin = spin_failed(f"estimation failed: {exc}")
        try:
            # the samples right after the release give the wobble there directly
            early = rec.slice(int(np.searchsorted(rec.t_s, release_s, side="right")),
                              int(np.searchsorted(rec.t_s, release_s + EARLY_SPAN_S, side="right")))
            wobble = estimate_wobble(win, release_s=release_s, early=early,
                                     spin_rad_s=spin.spin_release_rad_s)
        except (ValueError, np.linalg.LinAlgError, FloatingPointError) as exc:
            log.warning("flight %s: wobble estimation failed: %s", segment.index, exc)
            wobble = estimate_wobble(win.slice(0, 0))
    att = attitude_of(win)
    window = (float(win.t_s[0]), float(win.t_s[-1])) if win.n else (math.nan, math.nan)
    return FlightRelease(
        index=int(segment.index), session=int(rec.session), start=int(segment.start),
        stop=int(segment.stop), release_s=release_s, catch_s=catch_s,
        duration_s=catch_s - release_s, saturated=bool(segment.saturated), window=window,
        n_samples=win.n, spin=spin, wobble=wobble, attitude=att,
        throw_type=classify_throw(spin.spin_rad_s, att, hand), hand=hand,
    )


def _time_attr(segment, name: str, fallback: str) -> float:
    v = getattr(segment, name, None)
    if v is None or not np.isfinite(v):
        v = getattr(segment, fallback)
    return float(v)


def to_release_state(flight: FlightRelease, speed_mps: float, launch_angle_rad: float,
                     pitch_rad: float, roll_rad: float = 0.0,
                     position_m: tuple = (0.0, 0.0, 1.0)) -> ReleaseState:
    """The simulator's release state: the user's speed and angles, the measured spin.

    The spin is the disc-frame spin at release (``spin_release_rad_s``, the
    window mean when no extrapolation was possible); for an inverted disc the
    simulator's upright convention does not apply and the caller should not
    simulate it.
    """
    spin = flight.spin_release_rad_s
    if not np.isfinite(spin):
        spin = flight.spin_rad_s
    if not np.isfinite(spin):
        raise ValueError(f"flight {flight.index} has no spin estimate "
                         f"(sign {flight.spin.spin_sign})")
    if not speed_mps > 0:
        raise ValueError(f"speed must be positive, got {speed_mps}")
    return ReleaseState(speed_mps=float(speed_mps), launch_angle_rad=float(launch_angle_rad),
                        pitch_rad=float(pitch_rad), roll_rad=float(roll_rad),
                        spin_rad_s=float(spin), position_m=tuple(position_m))
