"""Split a recording into flights.

A flight is a run of samples where the disc spins fast about its own axis:
|gz| at the gyro's saturation (the usual case for a 2000 dps gyro: spins of
40 rad/s and more clip), or, for throws that do not saturate, |gz| above a
threshold with a spin-like steadiness (nearly constant, one sign). Runs are
found with hysteresis (a run holds while |gz| stays above the threshold and is
a flight only if it saturates or is steady), short dips are merged, and runs
shorter than a minimum duration are dropped, so handling (arm swings,
carrying, brief rotations in the hand) does not become a flight.

Release and catch are then refined with the accelerometer: the throw ends
with a large |a| (the arm's pull, peaking while the wrist spins the disc up)
that falls steeply to the free-flight level at release; the catch is an
impulse when the hand stops the disc. The release is found by following the
impulse's falling edge from its top until |a| stops falling steeply, and put
half-way between the last edge sample and the first free-flight sample (at
25 Hz and faster then refined by walking back from free flight to the first
sample the hand still moved: ``_release_walk``); the catch where |a| leaves
its in-flight level (or |gz| drops), then traced back to the first of the
run of large steps of the acceleration vector that leads there (the hand
turns the vector before |a| changes).
"""

from __future__ import annotations

import bisect
import logging
from dataclasses import dataclass

import numpy as np
from scipy.ndimage import maximum_filter1d, rank_filter

from host.recording import Recording

log = logging.getLogger(__name__)

G0_MPS2 = 9.80665
#: threshold for non-saturating throws when none is given and the gyro limit is unknown
DEFAULT_THRESHOLD_RAD_S = 12.0
#: a catch (or landing) drops |gz| below this fraction of its maximum of the last 0.25 s
_DROP_FRAC = 0.8
#: the release comes at most this long after |gz| reaches its plateau (or the clip, which a
#: fast throw reaches while the wrist is still spinning the disc up)
_SPINUP_LAG_S = 0.04
#: the throw impulse's top: samples within this fraction of its peak |a|
_TOP_FRAC = 0.9
#: the impulse's falling edge ends where |a| falls by less than this fraction of the
#: edge's steepest step (free flight changes |a| slowly; 0.25-0.4 give the same result)
_EDGE_FRAC = 1.0 / 3.0
#: sampling intervals up to this (25 Hz and faster; 24 Hz leaves room for a slow
#: clock) give the free-flight model its 8 samples within 0.33 s: the release is then
#: refined by walking back from free flight (``_release_walk``). Slower rates keep the
#: edge rule
_WALK_MAX_DT_S = 1.0 / 24.0
#: the walk searches this long either side of the edge rule's release (at least
#: _WALK_REF samples; its reference lies further on: see _WALK_REF) ...
_WALK_SEARCH_S = 0.15
#: ... and fits the free-flight model to this much flight (at least _WALK_MIN_N samples)
_WALK_FIT_S = 0.04
_WALK_MIN_N = 8
#: a sample leaves free flight when its in-plane deviation from the model exceeds this
#: many times the median deviation of the walk's steps so far (its reference at least),
#: or of its recent steps where that is larger: the last _WALK_REF, or those of the last
#: _WALK_RECENT_S where fewer (at least 3). Right after a release the air force relaxes
#: within about 0.1 s and the model's misses rise towards the release over that time; at
#: 25 Hz 6 steps span 0.24 s and their median lagged the rise (0.18 m/s^2 against misses
#: of 0.7, 1.2, 1.6 m/s^2 in the three flight samples next to the release): the walk
#: stopped 2.2 samples late
_WALK_K = 8.0
#: ... and gives up when its reference has a median miss above this many times the
#: floor (0.1 g): the model does not describe the flight (measured when the misses were
#: of x, y and z: in the synthetic flights the median was 0.1-4 m/s^2, in a hand-made
#: test recording whose in-plane force turns the unphysical way about 16)
_WALK_BAD = 10.0
#: the walk's reference: its first steps, _WALK_REF_S of flight and at least _WALK_REF
#: of them, beyond the span it searches. The misses are not Gaussian: at 100 Hz the
#: accelerometer's 400 Hz output is up to 2.5 ms old, and where the read jitter moves a
#: read across an output its age jumps by 2.5 ms and the in-plane force, turning at the
#: spin (13 m/s^2 at 49 rad/s), by up to 1.6 m/s^2: a quarter of the misses were
#: 3-4 m/s^2 (0.02-0.04 with the true read instants), ten times the median of a quiet
#: 6-step reference, and that walk stopped 11 samples late
_WALK_REF = 6
_WALK_REF_S = 0.1
_WALK_RECENT_S = 0.1
#: the walk's floor is at least this fraction of the hand's force: the steepest fall of
#: |a| between two samples within the searched span. Right after a release with a large
#: wobble (3.9 rad/s, wind-tunnel disc) the model missed the first flight samples by
#: 0.7-2.7 m/s^2 against 0.1 deep in flight, above 8 x its scales, where the hand's
#: first sample missed by 25-100 m/s^2 (steepest falls 106-135 m/s^2): the walk stopped
#: 2-4 samples late at 25 and 40 Hz. At 100 Hz (Hummel, seed 50610) misses of 6.2 m/s^2
#: 13 samples into the flight (the held accelerometer output's age jumping by 2.5 ms)
#: stopped it 12.9 samples late; the fall there was 112 m/s^2 (floor 11)
_WALK_HAND_FRAC = 0.1


@dataclass(frozen=True)
class FlightSegment:
    """One flight: free-flight samples [start, stop) of the recording.

    ``release_s`` / ``catch_s`` are the refined event times (card clock,
    seconds); ``start`` is the first sample after release and ``stop`` the
    first sample at or after the catch. ``start_s`` / ``end_s`` are the times
    of the first and last free-flight samples; ``duration_s`` is the flight
    time ``catch_s - release_s``. ``saturated``: gz clipped in the flight.
    ``spin_sign``: +1 counter-clockwise seen from above (disc frame), -1 clockwise.
    ``clip_fraction``: share of the flight's samples where gz is clipped.
    """

    index: int
    start: int
    stop: int
    start_s: float
    end_s: float
    duration_s: float
    saturated: bool
    release_s: float
    catch_s: float
    peak_abs_gz_rad_s: float
    spin_sign: int = 0
    clip_fraction: float = 0.0       # fraction of the flight's samples with gz clipped
    release_refined: bool = False    # True when an accelerometer impulse fixed the release
    catch_refined: bool = False      # True when an impulse or a drop of |gz| fixed the catch

    @property
    def n(self) -> int:
        return self.stop - self.start


def _runs(mask: np.ndarray) -> np.ndarray:
    """(k, 2) array of [start, stop) of the True runs of a boolean mask."""
    if mask.size == 0:
        return np.zeros((0, 2), dtype=np.int64)
    m = np.concatenate(([False], mask, [False])).astype(np.int8)
    d = np.diff(m)
    return np.column_stack((np.flatnonzero(d == 1), np.flatnonzero(d == -1)))


def split_flights(rec: Recording, *, threshold_rad_s: float | None = None,
                  min_duration_s: float = 0.3, merge_gap_s: float = 0.15,
                  steady_tol: float = 0.03, acc_impulse_mps2: float = G0_MPS2,
                  search_s: float = 0.3, require_saturation: bool = False) -> list[FlightSegment]:
    """Find the flights of a recording.

    threshold_rad_s: |gz| above which a run may be a non-saturating flight
        (default: half the gyro limit, at most 12 rad/s).
    min_duration_s: shortest flight (catch - release) kept.
    merge_gap_s: dips of |gz| below the threshold shorter than this are merged.
    steady_tol: for non-saturated runs, the largest relative rms deviation of
        |gz| from a straight line over the flight's middle half.
    acc_impulse_mps2: how far above the in-flight |a| an impulse must rise.
    search_s: how far before the spin-up / after the spin-down to look for
        the throw and catch impulses.
    require_saturation: only saturated runs are flights (the seed's rule).
    """
    n = rec.n
    if n < 2:
        return []
    gz = np.asarray(rec.gyro_rad_s[:, 2], dtype=np.float64)
    if not np.isfinite(gz).any():
        log.warning("%s: no gyro z data: no flights", rec.source)
        return []
    gz = np.where(np.isfinite(gz), gz, 0.0)
    agz = np.abs(gz)
    t = np.asarray(rec.t_s, dtype=np.float64)
    limit = rec.gyro_limit_rad_s
    sat = np.asarray(rec.gyro_clip[:, 2], dtype=bool)
    if threshold_rad_s is None:
        thr = DEFAULT_THRESHOLD_RAD_S
        if limit is not None and np.isfinite(limit) and limit > 0:
            thr = min(thr, 0.5 * limit)
    else:
        thr = float(threshold_rad_s)
        if not thr > 0:
            raise ValueError(f"threshold_rad_s must be > 0, got {threshold_rad_s}")
    hi = (agz >= thr) | sat
    runs = _runs(hi)
    if runs.shape[0] == 0:
        return []
    # merge short dips between runs of the same spin direction
    merged: list[list[int]] = []
    for a, b in runs.tolist():
        if merged:
            pa, pb = merged[-1]
            same = np.sign(np.median(gz[pa:pb])) == np.sign(np.median(gz[a:b]))
            if same and t[a] - t[pb - 1] <= merge_gap_s + 1e-9:
                merged[-1][1] = b
                continue
        merged.append([a, b])

    acc = np.asarray(rec.acc_mps2, dtype=np.float64)
    amag = np.sqrt(np.sum(acc * acc, axis=1)) if acc.ndim == 2 else np.full(n, np.nan)
    dt = float(np.median(np.diff(t))) if n > 1 else 0.0
    out: list[FlightSegment] = []
    for r0, r1 in merged:
        seg = _segment(r0, r1, t, agz, gz, sat, acc, amag, dt, acc_impulse_mps2, search_s)
        if seg is None:
            continue
        start, stop, rel, cat, rel_ok, cat_ok = seg
        if stop - start < 2:
            continue
        saturated = bool(sat[start:stop].any() or sat[r0:r1].any())
        if require_saturation and not saturated:
            continue
        if cat - rel < min_duration_s:
            continue
        sign = int(np.sign(np.median(gz[r0:r1])))
        if not saturated and not _steady(gz[max(start, r0):min(stop, r1)], sign, steady_tol):
            continue
        out.append(FlightSegment(
            index=len(out), start=int(start), stop=int(stop), start_s=float(t[start]),
            end_s=float(t[stop - 1]), duration_s=float(cat - rel), saturated=saturated,
            release_s=float(rel), catch_s=float(cat),
            peak_abs_gz_rad_s=float(agz[start:stop].max()), spin_sign=sign,
            clip_fraction=float(np.mean(sat[start:stop])),
            release_refined=rel_ok, catch_refined=cat_ok))
    return out


def _segment(r0, r1, t, agz, gz_signed, sat, acc, amag, dt, impulse, search_s):
    """Refine a spin run [r0, r1) into (start, stop, release_s, catch_s, refined flags)."""
    n = t.size
    gz = gz_signed
    length = r1 - r0
    mid = r0 + length // 2
    c0 = r0 + length // 4
    c1 = max(r1 - length // 4, c0 + 1)
    core = amag[c0:c1]
    core = core[np.isfinite(core)]
    rel_ok = cat_ok = False
    start, stop = r0, r1
    # end of the spin-up: first sample at 95 % of the early plateau, or saturated
    k = max(round(0.3 / dt), 2) if dt > 0 else 2
    early = agz[r0:min(r1, r0 + k)]
    early_sat = bool(sat[r0:r0 + early.size].any())
    up = np.flatnonzero((early >= 0.95 * float(early.max())) | sat[r0:r0 + early.size])
    s_up = r0 + int(up[0])
    rel = t[r0] - 0.5 * dt if r0 > 0 else t[r0]
    cat = 0.5 * (t[r1 - 1] + t[r1]) if r1 < n else t[r1 - 1]
    if core.size >= 1:
        base = float(np.median(core))
        mad = float(np.median(np.abs(core - base)))
        thr_a = base + max(impulse, 6.0 * 1.4826 * mad)
        w = max(round(search_s / dt), 1) if dt > 0 else 1
        lo = max(0, r0 - w)
        # the throw impulse peaks while the wrist spins the disc up: look for it up to
        # shortly after the spin-up ends, then follow its falling edge to the release
        lag = max(2, round(_SPINUP_LAG_S / dt)) if dt > 0 else 2
        hp = max(min(mid, s_up + lag + 1), lo + 1)
        if np.any(amag[lo:hp] > thr_a):
            i = lo + int(np.argmax(np.where(np.isfinite(amag[lo:hp]), amag[lo:hp], -np.inf)))
            # a flat (or clipped) top: the edge starts at the top's last sample
            i += int(np.flatnonzero(amag[i:hp] >= _TOP_FRAC * amag[i])[-1])
            if i + 1 < n:
                start, rel = _release_edge(amag, t, i, min(n, r1), 0.1 * impulse)
                rel_ok = True
        hi_end = min(n, r1 + w)
        # catch: |a| leaves its recent level (median of the last 0.25 s) in either
        # direction (the hand's force can first cancel part of the in-flight force)
        kw = max(round(0.25 / dt), 3) if dt > 0 else 3
        lo_c = max(mid - kw, 0)
        if hi_end - lo_c > kw:
            ref = _sliding_median(amag[lo_c:hi_end - 1], kw)   # level before lo_c + kw + i
            dev = np.abs(amag[lo_c + kw:hi_end] - ref)
            thr_dev = max(impulse, 6.0 * 1.4826 * mad)
            first = np.flatnonzero(dev > thr_dev)
            first = first[lo_c + kw + first >= mid]
            if first.size:
                i = int(first[0])
                j = lo_c + kw + i
                # follow the edge back while it stays clearly off the level
                quiet = max(3.0 * 1.4826 * mad, 0.1 * impulse)
                level = ref[i]
                while (j - 1 > mid and abs(amag[j - 1] - level) > quiet
                       and abs(amag[j - 1] - level) < abs(amag[j] - level)):
                    j -= 1
                # the hand's force turns the acceleration vector before |a| shows it
                j_vec = _catch_onset_vector(acc, j, kw, max(mid, start + 1), 0.1 * impulse)
                if j_vec < j and j_vec > start:
                    # the first sample the hand moved: the catch began since the one before
                    stop = j_vec
                    cat = 0.5 * (t[j_vec - 1] + t[j_vec])
                    cat_ok = True
                elif j > start:
                    stop = j
                    # onset: where the edge, extended linearly, meets the level
                    d1, d0 = abs(amag[j] - level), abs(amag[j - 1] - level)
                    frac = d1 / (d1 - d0) if d1 > d0 else 1.0
                    cat = t[j] - min(max(frac, 0.0), 1.0) * (t[j] - t[j - 1])
                    cat_ok = True
    # the catch stops the spin: a drop of |gz| below drop_frac of its recent maximum
    k = max(round(0.25 / dt), 2) if dt > 0 else 2
    lo = max(mid - k, r0)
    hi = min(n, r1 + 1)
    if hi - lo > k:
        seg_gz = agz[lo:hi - 1]
        recent = maximum_filter1d(seg_gz, k, mode="nearest")[k // 2:k // 2 + seg_gz.size - k + 1]
        # recent[i]: max of agz[j-k:j] for j = lo+k+i
        cur = agz[lo + k:hi]
        drop = np.flatnonzero(cur < _DROP_FRAC * recent)
        if drop.size:
            j = lo + k + int(drop[0])
            if j > start and j < stop:
                stop = j
                cat = 0.5 * (t[j - 1] + t[j])
                cat_ok = True
    # the spin is complete at release: without saturation the release is at most one
    # sample after the end of the spin-up (a clipped gyro only says the spin passed
    # the limit, which a fast throw does while the wrist is still spinning it up)
    late = t[s_up] + max(dt, _SPINUP_LAG_S)
    if rel > late and not early_sat:
        rel = late
        start = int(np.searchsorted(t, late - 1e-9))
    if not rel_ok and s_up > start:
        # no throw impulse: the release is at the end of the spin-up
        start = s_up
        rel = 0.5 * (t[s_up - 1] + t[s_up]) if s_up > 0 else t[s_up]
    if rel_ok and 0 < dt <= _WALK_MAX_DT_S:
        walked = _release_walk(t, acc, gz, sat, start, min(stop, r1), dt, 0.1 * impulse)
        if walked is not None:
            start, rel = walked
    if stop <= start:
        return None
    return start, stop, rel, cat, rel_ok, cat_ok


def _sliding_median(x: np.ndarray, k: int) -> np.ndarray:
    """Median of every window x[i:i+k] (i = 0 .. len - k), as np.median of a sliding
    window view gives it (the mean of the two middle values for even k), by two rank
    filters; with non-finite values np.median itself."""
    if not np.all(np.isfinite(x)):
        return np.median(np.lib.stride_tricks.sliding_window_view(x, k), axis=1)
    h, m = k // 2, x.size - k + 1
    lo = rank_filter(x, (k - 1) // 2, size=k, mode="nearest")[h:h + m]
    hi = rank_filter(x, k // 2, size=k, mode="nearest")[h:h + m]
    return 0.5 * (lo + hi)


def _release_edge(amag, t, i, lim, quiet):
    """(start, release_s): follow the throw impulse's falling edge from its top ``i``.

    The arm's pull ends at release, so |a| falls steeply from the impulse down
    to the free-flight level and then changes only slowly. The edge goes on
    while each step falls by more than ``quiet`` and by more than a third of
    the edge's steepest step so far; the release is half-way between the last
    edge sample and the first free-flight sample (the edge's bottom sample is
    in flight when it is within ``quiet`` of the next samples' level).
    """
    j, steep = i, 0.0
    while j + 2 < lim and np.isfinite(amag[j + 1]):
        fall = amag[j] - amag[j + 1]
        if not fall > max(quiet, _EDGE_FRAC * steep):
            break
        steep = max(steep, fall)
        j += 1
    level = float(np.nanmedian(amag[j + 1:min(lim, j + 4)]))
    if j > i and abs(amag[j] - level) <= quiet:
        # the edge's last step already reached the free-flight level: j is in flight
        return j, 0.5 * (t[j - 1] + t[j])
    return j + 1, 0.5 * (t[j] + t[j + 1])


def _catch_onset_vector(acc, j, kw, lo, floor) -> int:
    """First sample of the run of large acceleration-vector steps that ends at ``j``.

    In free flight the accelerometer's vector changes from sample to sample
    only by the slow wobble and the turning of the in-plane air force; the
    catch moves it by far more, often before |a| changes (the hand's force
    first turns the vector). A step is large when it exceeds the median step
    of the ``kw`` steps before ``j`` by more than three robust standard
    deviations (and by ``floor``). Walks back from ``j`` no further than ``lo``.
    """
    if acc.ndim != 2 or j < 2:
        return j
    a0 = max(j - kw - 1, 0)
    step = np.linalg.norm(np.diff(acc[a0:j + 1], axis=0), axis=1)   # step[q]: into a0 + q + 1
    ref = step[np.isfinite(step)]
    if ref.size < 3:
        return j
    med = float(np.median(ref))
    big = med + max(floor, 3.0 * 1.4826 * float(np.median(np.abs(ref - med))))
    while j - 1 > lo and step[j - 2 - a0] > big:
        j -= 1
    return j


def _steady(gz: np.ndarray, sign: int, tol: float) -> bool:
    """Spin-like: one sign and |gz| close to a straight line over the run's core."""
    if gz.size < 3 or sign == 0:
        return False
    k = gz.size // 4
    core = gz[k:gz.size - k] if gz.size - 2 * k >= 3 else gz
    if np.any(np.sign(core) != sign):
        return False
    y = np.abs(core)
    x = np.arange(y.size, dtype=np.float64)
    coef = np.polyfit(x, y, 1)
    resid = y - np.polyval(coef, x)
    return float(np.sqrt(np.mean(resid * resid))) <= tol * float(np.mean(y))


def _turn_rate(t, acc, gz, clip, flight_from=0):
    """The disc's rotation rate about its axis per sample: gz, and where gz is clipped
    the turning rate of the accelerometer's x/y vector between samples (the in-flight
    force is nearly fixed in the non-spinning frame, so in the disc frame it turns at
    minus the spin; differences remove what is fixed in the disc frame, such as the
    centripetal term of an off-axis sensor), at least the clip level with gz's sign.
    The turning is measured on samples ``flight_from`` on only: the hand's steps before
    the release are tens of m/s^2 and would set it (a 40 rad/s spin came out 58.6)."""
    if not clip.any():
        return gz
    z = acc[flight_from:, 0] + 1j * acc[flight_from:, 1]
    d = np.diff(z)
    step = float(np.median(np.diff(t)))
    w_hat = -float(np.angle(np.sum(d[1:] * np.conj(d[:-1])))) / step
    sign = float(np.sign(np.median(gz)))
    level = float(np.max(np.abs(gz)))
    if not (np.sign(w_hat) == sign and abs(w_hat) >= level):
        w_hat = sign * level
    return np.where(clip, w_hat, gz)


def _release_walk(t, acc, gz, clip, i0, lim, dt, floor):
    """(start, release_s) by walking back from free flight to the first sample the hand
    still moved, or None.

    The hand pushes the disc along its velocity, which lies in the disc plane
    to within the angle of attack, so the hand shows in the accelerometer's x/y.
    In free flight x/y see the in-plane air force, nearly fixed in the
    non-spinning frame and slowly changing, plus terms fixed in the disc frame
    (the centripetal term of an off-axis sensor): over a few tens of ms, in the
    disc frame, ``E0 + E1 x + exp(-i phi) (C0 + C1 x + C2 x^2)`` (phi the spin
    angle from gz). The walk leaves z out: z sees the lift, which right after a
    fast release relaxes within about 0.1 s (the angle of attack falls as the
    path turns up; 57 to 25 m/s^2 in 0.075 s in the example card's twelfth
    throw), faster than a quadratic over the 8 samples of a 25-40 Hz fit
    follows: in its second flight sample z missed by 6.5 m/s^2, x/y by 1.7.
    The first free-flight sample is searched for within ``_WALK_SEARCH_S``
    either side of the edge rule's release ``i0``; starting beyond that with
    its reference (``_WALK_REF_S``), the model is fitted to the next
    ``_WALK_FIT_S`` of samples (at least ``_WALK_MIN_N``) and the two samples
    before them predicted; the walk steps back one sample at a time until
    both predictions miss by more than ``_WALK_K`` times the median miss of
    the walk so far, or of its recent steps where larger (the air force
    changes fastest just after the release, and the model misses more
    there), and ``floor`` or ``_WALK_HAND_FRAC`` of the hand's steepest fall of
    |a| where larger (each threshold grown with its prediction's span across
    dropped samples): the sample just before the fit felt the hand. The release is half-way
    between it and the first free-flight sample. Whether the hand's force
    tapers to zero (a kink) or stops at once (a step), the first sample it
    moved leaves the model.
    """
    na = max(_WALK_MIN_N, round(_WALK_FIT_S / dt))
    nref = max(_WALK_REF, round(_WALK_REF_S / dt))
    nrec = max(3, min(_WALK_REF, round(_WALK_RECENT_S / dt)))
    # the first free-flight sample is searched for within _WALK_SEARCH_S (at least
    # _WALK_REF samples) either side of the edge rule's: at 25 Hz the edge rule followed
    # the lift's relaxation after the release for 4.5 samples, where the walk reached
    # back 2 (fits start at lo + 2)
    nsearch = max(_WALK_REF, round(_WALK_SEARCH_S / dt))
    lo = max(i0 - nsearch - 2, 2)
    # the walk's first nref steps are its reference, so they lie beyond the span it
    # searches: a reference taken within 6 samples of the edge rule's release (at 40 Hz
    # 0.15 s is 6 samples) held the hand's samples where that release was early, and
    # the walk stopped in the hand (2.0 samples early at 40 Hz)
    i_far = min(i0 + nsearch + nref, lim - na)
    if i_far - lo <= nref or not np.all(np.isfinite(acc[lo - 2:i_far + na])):
        return None
    a = acc[lo - 2:i_far + na]
    tt = t[lo - 2:i_far + na]
    # the hand's force: the steepest fall of |a| within the searched span
    fall = -np.diff(np.linalg.norm(acc[lo - 2:min(i0 + nsearch, i_far) + 1], axis=1))
    # (the stop's floor only: whether the model describes the flight is judged against
    # ``floor`` itself, as before; a hand-made 40 Hz recording whose clipped model misses
    # by 22 m/s^2 in flight passed with the hand's floor of 14 and stopped in the hand)
    stop_floor = max(floor, _WALK_HAND_FRAC * float(np.max(fall, initial=0.0)))
    # the turning rate where gz clips: from the flight well after the edge rule's release
    w = _turn_rate(tt, a, gz[lo - 2:i_far + na], clip[lo - 2:i_far + na],
                   flight_from=(i0 + i_far) // 2 - (lo - 2))
    phi = np.concatenate([[0.0], np.cumsum(0.5 * (w[1:] + w[:-1]) * np.diff(tt))])
    try:
        misses = _walk_misses(tt - tt[(tt.size - 1) // 2], a, np.exp(-1j * phi), na)
    except np.linalg.LinAlgError:       # degenerate data (a constant signal): no walk
        return None
    # misses[m] for the fit starting at local sample m (m >= 4): predictions of m - 1, m - 2
    done: list[float] = []          # the walk's misses so far, sorted
    last: list[float] = []          # ... and in walk order
    for m in range(i_far - (lo - 2), 3, -1):
        d1, d2 = float(misses[m, 0]), float(misses[m, 1])
        q = len(done)
        if q >= nref:
            med = done[q // 2] if q % 2 else 0.5 * (done[q // 2 - 1] + done[q // 2])
            if q == nref and med > _WALK_BAD * floor:
                return None         # the free-flight model does not describe this flight
            # the air force changes fastest just after the release: near it the model
            # misses by more than deep in flight, so the scale is the larger of the
            # walk's median miss and the median of its recent misses
            thr = max(_WALK_K * max(med, float(np.median(last[-nrec:]))), stop_floor)
            # across a gap (dropped samples) the prediction reaches further and misses
            # more: each threshold grows with its prediction's span in intervals (Hummel,
            # 40 Hz, seed 5063: 4.3 and 5.4 m/s^2 across a 100 ms gap against 3.6)
            j = lo - 2 + m
            g1 = max((t[j] - t[j - 1]) / dt, 1.0)
            g2 = max((t[j] - t[j - 2]) / (2.0 * dt), 1.0)
            if d1 > thr * g1 and d2 > thr * g2:
                # j: the first free-flight sample
                return j, 0.5 * (t[j - 1] + t[j])
        bisect.insort(done, d1)
        last.append(d1)
    return None


def _walk_misses(x, a, rot, na):
    """For every fit start m (4 <= m <= len - na): the in-plane free-flight model of
    ``_release_walk`` fitted to samples [m, m + na) of the accelerometer's x/y and its
    misses at m - 1 and m - 2, as an (len, 2) array (rows below 4 unused). All windows
    at once: the normal equations are sliding sums of the samples' outer products,
    solved in one batch (with a relative ridge of 1e-12 against the near-collinear
    columns of a slowly turning disc)."""
    n = x.size
    zxy = a[:, 0] + 1j * a[:, 1]
    ac = np.column_stack([np.ones(n), x, rot, rot * x, rot * x * x])      # (n, 5) complex
    out = np.zeros((n, 2))
    starts = np.arange(4, n - na + 1)
    if starts.size == 0:
        return out

    def window_sums(v):
        c = np.concatenate([np.zeros((1, *v.shape[1:]), dtype=v.dtype), np.cumsum(v, axis=0)])
        return c[starts + na] - c[starts]

    def solve(g, h):
        lam = 1e-12 * np.trace(g, axis1=1, axis2=2).real[:, None, None]
        eye = np.eye(g.shape[1])[None, :, :]
        return np.linalg.solve(g + lam * eye, h[..., None])[..., 0]

    cxy = solve(window_sums(np.conj(ac)[:, :, None] * ac[:, None, :]),
                window_sums(np.conj(ac) * zxy[:, None]))
    for col, back in ((0, 1), (1, 2)):
        k = starts - back
        out[starts, col] = np.abs(np.einsum("ij,ij->i", ac[k], cxy) - zxy[k])
    return out
