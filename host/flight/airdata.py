"""Air data from the accelerometer: airspeed and angle of attack along a flight.

In free flight the accelerometer does not feel gravity: at the centre of mass
it measures the aerodynamic force per unit mass, in the disc frame. At the
sensor's offset ``r`` from the centre it adds the rigid-body terms
``dw/dt x r + w x (w x r)``; with the gyro's rates (the flight's spin estimate
where gz is clipped) and the card's ``#mount`` offsets they are taken off
first. What is left is, in the flight frame (x along the air velocity's
projection on the disc plane, z the disc axis),

    f = (q / m) (CX, 0, CN),   q = 0.5 rho A V^2,
    CN = CL cos(a) + CD sin(a)      (along the axis),
    CX = CL sin(a) - CD cos(a)      (in the plane, along the in-plane air velocity).

The in-plane part is fixed in the (non-spinning) flight frame, so in the disc
frame it turns at minus the spin; a constant in-plane part (sensor bias, a
centripetal term of an offset the card does not give) does not. Each window
of the flight is fitted, linearly, with ``a_x + i a_y = c + A exp(-i phi(t))``
(``phi`` the integrated spin): ``|A|`` is the in-plane aerodynamic force
``-f_x``, ``arg(A) - phi(t)`` the direction of ``-x`` in the disc frame. The
window mean of ``a_z`` is ``f_n``. The ratio ``f_x / f_n = CX(a) / CN(a)``
rises monotonically with the angle of attack over the disc's range (from
-inf where CN = 0), which fixes ``a``; the magnitude then fixes the airspeed,
``V^2 = 2 m f_n / (rho A CN(a))``.

The same windows give the gyro's transverse rate turned into the flight frame
(roll rate p about x, pitch rate q about y = z x x, the precession the
aerodynamic moments drive; the free nutation averages out over a window) and
the mean spin: the features host.flight.reconstruct fits the rigid model to.

Uncertainties: the window fits' residuals (white noise, quantisation) and the
accelerometer's unknown zero-g offset along the disc axis (``acc_bias_sigma``,
30 mg by default, the synthesiser's figure and the LSM303's typical offset),
propagated through the inversion. The coefficient tables' own uncertainty is
not included (the disc file gives none). docs/ingest.md, "Air data and flight
reconstruction", has the equations.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from host.recording import Recording
from host.sim.aero import ARRAY, coefficients
from host.sim.discs import DiscParams, resolve_disc

#: zero-g offset (1 sigma) of the accelerometer along the disc axis, m/s^2 (30 mg)
ACC_BIAS_SIGMA_MPS2 = 0.30
#: shortest window (s) and least number of spin turns and samples in one window
MIN_WINDOW_S = 0.15
MIN_TURNS = 1.0
MIN_WINDOW_SAMPLES = 6
#: angle-of-attack grid of the inversion (degrees)
ALPHA_GRID_DEG = (-15.0, 40.0, 0.05)


@dataclass(frozen=True)
class Features:
    """Per window of one flight: force and rates in the flight frame, with 1-sigma.

    Times are seconds since the flight's release. ``f_inplane_mps2`` is
    ``-f_x`` (positive when the in-plane force opposes the in-plane air
    velocity, as it does below about 25 deg angle of attack). The sigmas are
    statistical (window residuals); the axis bias is separate.
    """

    t_s: np.ndarray                  # window centres
    t_lo_s: np.ndarray
    t_hi_s: np.ndarray
    n_samples: np.ndarray
    f_normal_mps2: np.ndarray
    f_normal_sigma_mps2: np.ndarray
    f_inplane_mps2: np.ndarray
    f_inplane_sigma_mps2: np.ndarray
    p_rad_s: np.ndarray              # roll rate about the flight frame's x
    q_rad_s: np.ndarray              # rate about y = z x x (nose down +)
    pq_sigma_rad_s: np.ndarray
    spin_rad_s: np.ndarray           # window mean of gz, NaN where gz clipped
    spin_sigma_rad_s: np.ndarray
    phase_rad: np.ndarray            # arg(A) minus the integrated spin at the centre, wrapped
    phase_sigma_rad: np.ndarray
    mag_axial_T: np.ndarray          # window mean of the field along the axis, NaN: no mag
    mag_axial_sigma_T: np.ndarray
    offset_m: tuple[float, float, float]
    offset_known: bool

    def __len__(self) -> int:
        return int(self.t_s.shape[0])


@dataclass(frozen=True)
class AirData:
    """Airspeed and angle of attack per window, with 1-sigma; NaN where not invertible."""

    features: Features
    airspeed_mps: np.ndarray
    airspeed_sigma_mps: np.ndarray
    aoa_rad: np.ndarray
    aoa_sigma_rad: np.ndarray
    valid: np.ndarray                # bool per window
    attitude: str                    # "upright" | "inverted" | "rolling" | "unknown"
    reason: str = ""

    @property
    def t_s(self) -> np.ndarray:
        return self.features.t_s

    def at_release(self) -> tuple[float, float, float, float]:
        """(speed, sigma, alpha, sigma) extrapolated to t = 0 by a weighted line
        through the first half of the valid windows (NaN if fewer than two)."""
        ok = np.flatnonzero(self.valid)
        if ok.size < 2:
            nan = math.nan
            if ok.size == 1:
                i = int(ok[0])
                return (float(self.airspeed_mps[i]), float(self.airspeed_sigma_mps[i]),
                        float(self.aoa_rad[i]), float(self.aoa_sigma_rad[i]))
            return nan, nan, nan, nan
        use = ok[: max(2, (ok.size + 1) // 2)]
        t = self.t_s[use]
        v0, sv = _line_at_zero(t, self.airspeed_mps[use], self.airspeed_sigma_mps[use])
        a0, sa = _line_at_zero(t, self.aoa_rad[use], self.aoa_sigma_rad[use])
        return v0, sv, a0, sa


def _line_at_zero(t: np.ndarray, y: np.ndarray, s: np.ndarray) -> tuple[float, float]:
    w = 1.0 / np.maximum(s, 1e-9) ** 2
    X = np.stack([np.ones_like(t), t], axis=1)
    cov = np.linalg.pinv(X.T @ (X * w[:, None]))
    beta = cov @ (X.T @ (w * y))
    return float(beta[0]), float(math.sqrt(max(cov[0, 0], 0.0)))


# --- the features -------------------------------------------------------------------------


def _offset(rec: Recording, offset_m) -> tuple[tuple[float, float, float], bool]:
    if offset_m is None:
        offset_m = rec.meta.get("offset_m") if isinstance(rec.meta, dict) else None
    try:
        r = tuple(float(v) for v in offset_m)
    except (TypeError, ValueError):
        return (0.0, 0.0, 0.0), False
    if len(r) != 3 or not all(math.isfinite(v) for v in r):
        return (0.0, 0.0, 0.0), False
    return (r[0], r[1], r[2]), True


def body_rates(rec: Recording, spin_rad_s: float) -> tuple[np.ndarray, np.ndarray]:
    """Disc-frame rates with clipped gz replaced by ``spin_rad_s``, and gz's validity."""
    w = np.array(rec.gyro_rad_s, dtype=float, copy=True)
    gz_ok = ~rec.gyro_clip[:, 2] & np.isfinite(w[:, 2])
    if math.isfinite(spin_rad_s):
        w[~gz_ok, 2] = spin_rad_s
    return w, gz_ok


def corrected_acc(rec: Recording, w: np.ndarray, r: tuple[float, float, float]) -> np.ndarray:
    """Specific force at the centre: the sensor's minus dw/dt x r and w x (w x r)."""
    acc = np.asarray(rec.acc_mps2, dtype=float)
    if not any(r) or rec.n < 3:
        return acc.copy()
    rv = np.asarray(r, dtype=float)
    dw = np.gradient(w, rec.t_s, axis=0)
    corr = np.cross(dw, rv) + np.cross(w, np.cross(w, rv))
    # along the axis the terms turn with the wobble and average out over a window, while
    # the sampling (gyro and accelerometer read at different chip outputs) makes the
    # correction itself noisy there: only the part that does not turn is taken off
    corr[:, 2] = -rv[2] * (w[:, 0] ** 2 + w[:, 1] ** 2)
    return acc - corr


def window_edges(t0_s: float, t1_s: float, spin_rad_s: float, rate_hz: float,
                 window_s: float | None = None) -> np.ndarray:
    """Edges of equal windows covering [t0, t1]: at least MIN_WINDOW_S, MIN_TURNS spin
    turns and MIN_WINDOW_SAMPLES samples long (or ``window_s``)."""
    span = t1_s - t0_s
    if window_s is None:
        turns = MIN_TURNS * 2.0 * math.pi / max(abs(spin_rad_s), 1e-3)
        window_s = max(MIN_WINDOW_S, turns, MIN_WINDOW_SAMPLES / max(rate_hz, 1e-3))
    n = max(1, int(span // window_s))
    return np.linspace(t0_s, t1_s, n + 1)


def _demodulate(z: np.ndarray, phi: np.ndarray) -> tuple[complex, float, float]:
    """Fit z = c + A exp(-i phi); A, sigma of |A|, rms residual per component."""
    X = np.stack([np.ones_like(phi), np.exp(-1j * phi)], axis=1).astype(complex)
    beta, *_ = np.linalg.lstsq(X, z, rcond=None)
    res = z - X @ beta
    dof = max(2 * (z.size - 2), 1)
    s2 = float(np.sum(np.abs(res) ** 2)) / dof
    cov = np.linalg.pinv(X.conj().T @ X)
    sig_a = math.sqrt(max(s2 * float(np.real(cov[1, 1])), 0.0))
    return complex(beta[1]), sig_a, math.sqrt(s2)


def flight_features(rec: Recording, release_s: float, spin_rad_s: float,
                    offset_m=None, window_s: float | None = None) -> Features:
    """The windows' features of one flight window ``rec`` (disc frame, SI).

    ``spin_rad_s``: the flight's spin estimate (used where gz is clipped and for
    the window length); ``offset_m``: the sensor's position in the disc frame
    (default: the card's ``#mount`` offsets; unknown -> 0, and only the constant
    in-plane part of the centripetal term is removed, by the fit's ``c``).
    """
    r, known = _offset(rec, offset_m)
    t = np.asarray(rec.t_s, dtype=float)
    w, gz_ok = body_rates(rec, spin_rad_s)
    acc = corrected_acc(rec, w, r)
    dt = np.diff(t)
    phi = np.concatenate([[0.0], np.cumsum(0.5 * (w[1:, 2] + w[:-1, 2]) * dt)])
    rate = 1.0 / float(np.median(dt)) if dt.size else 1.0
    edges = window_edges(float(t[0]), float(t[-1]), spin_rad_s, rate, window_s)
    good = np.all(np.isfinite(acc), axis=1) & ~rec.acc_clip.any(axis=1)
    gxy_ok = ~(rec.gyro_clip[:, 0] | rec.gyro_clip[:, 1]) & np.all(np.isfinite(w[:, :2]), axis=1)
    mz = (np.full(t.size, np.nan) if rec.mag_T is None
          else np.asarray(rec.mag_T, dtype=float)[:, 2])
    rows = []
    for k in range(edges.size - 1):
        last = k == edges.size - 2
        sel = (t >= edges[k]) & ((t <= edges[k + 1]) if last else (t < edges[k + 1]))
        rows.append((*_window(t, acc, w, phi, sel & good, sel & gxy_ok, sel & gz_ok, sel,
                              edges[k], edges[k + 1], release_s), *_mag_window(mz[sel])))
    cols = list(zip(*rows, strict=True)) if rows else [()] * 17
    arr = [np.asarray(c, dtype=float) for c in cols]
    return Features(t_s=arr[0], t_lo_s=arr[1], t_hi_s=arr[2], n_samples=arr[3].astype(int),
                    f_normal_mps2=arr[4], f_normal_sigma_mps2=arr[5], f_inplane_mps2=arr[6],
                    f_inplane_sigma_mps2=arr[7], p_rad_s=arr[8], q_rad_s=arr[9],
                    pq_sigma_rad_s=arr[10], spin_rad_s=arr[11], spin_sigma_rad_s=arr[12],
                    phase_rad=arr[13], phase_sigma_rad=arr[14], mag_axial_T=arr[15],
                    mag_axial_sigma_T=arr[16], offset_m=r, offset_known=known)


def _mag_window(bz: np.ndarray) -> tuple[float, float]:
    """The window's mean field along the disc axis and its sigma (NaN without a
    magnetometer or with fewer than 3 finite samples). Along the axis the field is
    n . B: it does not turn with the spin, so the mean keeps it and averages the
    wobble's ripple and the noise."""
    b = bz[np.isfinite(bz)]
    if b.size < 3:
        return math.nan, math.nan
    return float(np.mean(b)), float(np.std(b, ddof=1) / math.sqrt(b.size))


def _window(t, acc, w, phi, sa, sg, sz, sel_all, lo, hi, release_s) -> tuple:
    """One window's features; the spin only when no sample of the window is clipped
    (the unclipped samples of a partly clipped window are the slower ones)."""
    nan = math.nan
    centre = 0.5 * (lo + hi) - release_s
    base = (centre, lo - release_s, hi - release_s, int(np.count_nonzero(sa)))
    if np.count_nonzero(sa) < 4:
        return (*base, nan, nan, nan, nan, nan, nan, nan, nan, nan, nan, nan)
    fz = acc[sa, 2]
    fn = float(np.mean(fz))
    sfn = float(np.std(fz, ddof=1) / math.sqrt(fz.size)) if fz.size > 1 else nan
    z = acc[sa, 0] + 1j * acc[sa, 1]
    A, sig_a, _ = _demodulate(z, phi[sa])
    p = q = spq = nan
    if np.count_nonzero(sg) >= 3:
        theta = np.angle(A) - phi[sg] + math.pi          # flight-frame x in the disc frame
        pq = (w[sg, 0] + 1j * w[sg, 1]) * np.exp(-1j * theta)
        p, q = float(np.mean(pq.real)), float(np.mean(pq.imag))
        spq = float(np.sqrt(0.5 * (np.var(pq.real, ddof=1) + np.var(pq.imag, ddof=1))
                            / pq.size)) if pq.size > 1 else nan
    r = sr = nan
    if np.count_nonzero(sz) >= 3 and np.count_nonzero(sz) == np.count_nonzero(sel_all):
        gz = w[sz, 2]
        r = float(np.mean(gz))
        sr = float(np.std(gz, ddof=1) / math.sqrt(gz.size))
    # referred to the window's centre: the integrated spin changes fast within a window
    tc = 0.5 * (lo + hi)
    phase = float(np.angle(A * np.exp(-1j * np.interp(tc, t, phi))))
    sphase = min(sig_a / abs(A), math.pi) if abs(A) > 0 else math.pi
    if math.isfinite(spq):
        # the flight frame's direction is known to sphase: so are p and q
        spq = math.hypot(spq, math.hypot(p, q) * sphase)
    return (*base, fn, sfn, abs(A), sig_a, p, q, spq, r, sr, phase, sphase)


# --- the inversion ------------------------------------------------------------------------


@dataclass(frozen=True)
class AeroInverse:
    """CN(a) and CX(a) of a disc on a grid, and the monotonic branch of CX/CN."""

    alpha_rad: np.ndarray
    cn: np.ndarray
    cx: np.ndarray
    ratio: np.ndarray            # CX/CN on the branch (increasing)
    branch_alpha_rad: np.ndarray
    mass_kg: float
    area_m2: float
    rho_kg_m3: float

    @classmethod
    def for_disc(cls, disc: DiscParams | str | None = None,
                 rho_kg_m3: float | None = None) -> AeroInverse:
        d = resolve_disc(disc)
        lo, hi, step = ALPHA_GRID_DEG
        a = np.radians(np.arange(lo, hi + 0.5 * step, step))
        cl, cd = coefficients(a, d.aero, ops=ARRAY)[:2]
        cl = np.broadcast_to(np.asarray(cl, dtype=float), a.shape)
        cd = np.broadcast_to(np.asarray(cd, dtype=float), a.shape)
        cn = cl * np.cos(a) + cd * np.sin(a)
        cx = cl * np.sin(a) - cd * np.cos(a)
        pos = cn > 1e-4
        # the branch: from the last sign change of CN up, while CX/CN keeps rising
        start = int(np.flatnonzero(~pos)[-1]) + 1 if np.any(~pos) else 0
        ratio = cx[start:] / cn[start:]
        rising = np.diff(ratio) > 0
        stop = start + 1 + (int(np.argmin(rising)) if not rising.all() else rising.size)
        rho = d.rho_kg_m3 if rho_kg_m3 is None else float(rho_kg_m3)
        return cls(alpha_rad=a, cn=cn, cx=cx, ratio=cx[start:stop] / cn[start:stop],
                   branch_alpha_rad=a[start:stop], mass_kg=d.mass_kg, area_m2=d.area_m2,
                   rho_kg_m3=rho)

    def alpha_of_ratio(self, ratio: np.ndarray) -> np.ndarray:
        """Angle of attack for CX/CN (NaN outside the branch)."""
        x = np.asarray(ratio, dtype=float)
        out = np.interp(x, self.ratio, self.branch_alpha_rad)
        return np.where((x >= self.ratio[0]) & (x <= self.ratio[-1]), out, np.nan)

    def cn_of(self, alpha: np.ndarray) -> np.ndarray:
        return np.interp(alpha, self.alpha_rad, self.cn)

    def cx_of(self, alpha: np.ndarray) -> np.ndarray:
        return np.interp(alpha, self.alpha_rad, self.cx)


def invert(inv: AeroInverse, f_n: np.ndarray, f_p: np.ndarray, s_n: np.ndarray,
           s_p: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """(V, sigma V, alpha, sigma alpha) from the normal force f_n and the in-plane
    force f_p = -f_x (per unit mass) and their sigmas, first-order propagation."""
    f_n = np.asarray(f_n, dtype=float)
    f_p = np.asarray(f_p, dtype=float)
    with np.errstate(divide="ignore", invalid="ignore"):
        ratio = -f_p / f_n
        alpha = inv.alpha_of_ratio(ratio)
        h = 1e-4
        dratio = (np.interp(alpha + h, inv.alpha_rad, inv.cx / np.where(inv.cn > 1e-4, inv.cn,
                                                                         np.nan))
                  - np.interp(alpha - h, inv.alpha_rad,
                              inv.cx / np.where(inv.cn > 1e-4, inv.cn, np.nan))) / (2 * h)
        s_ratio = np.hypot(s_p / f_n, f_p * s_n / f_n**2)
        s_alpha = s_ratio / np.abs(dratio)
        cn = inv.cn_of(alpha)
        k = 0.5 * inv.rho_kg_m3 * inv.area_m2 / inv.mass_kg
        v2 = f_n / (k * cn)
        v = np.sqrt(np.where(v2 > 0, v2, np.nan))
        dcn = (inv.cn_of(alpha + h) - inv.cn_of(alpha - h)) / (2 * h)
        # V^2 = f_n / (k CN(alpha)): d ln V = 0.5 (d ln f_n - dCN/CN d alpha), with the
        # correlation of alpha and f_n left out (both sigmas small against the values)
        s_v = 0.5 * v * np.hypot(s_n / f_n, dcn / cn * s_alpha)
    return v, s_v, alpha, s_alpha


def air_data(rec: Recording, release_s: float, spin_rad_s: float,
             disc: DiscParams | str | None = None, rho_kg_m3: float | None = None,
             offset_m=None, acc_bias_sigma_mps2: float = ACC_BIAS_SIGMA_MPS2,
             window_s: float | None = None) -> AirData:
    """Airspeed and angle of attack per window of one flight window ``rec``."""
    feats = flight_features(rec, release_s, spin_rad_s, offset_m, window_s)
    n = len(feats)
    nan = np.full(n, np.nan)
    if n == 0 or not np.any(np.isfinite(feats.f_normal_mps2)):
        return AirData(feats, nan, nan, nan, nan, np.zeros(n, bool), "unknown",
                       "no usable accelerometer window")
    inv = AeroInverse.for_disc(disc, rho_kg_m3)
    fn = feats.f_normal_mps2
    s_n = np.hypot(feats.f_normal_sigma_mps2, acc_bias_sigma_mps2)
    v, sv, a, sa = invert(inv, fn, feats.f_inplane_mps2, s_n, feats.f_inplane_sigma_mps2)
    valid = np.isfinite(v) & np.isfinite(a) & np.isfinite(sv) & np.isfinite(sa)
    attitude, reason = classify(fn, s_n)
    if attitude != "upright":
        valid[:] = False
    return AirData(feats, v, sv, a, sa, valid, attitude, reason)


def classify(f_n: np.ndarray, s_n: np.ndarray) -> tuple[str, str]:
    """upright / inverted / rolling from the sign of the normal force over the windows."""
    ok = np.isfinite(f_n)
    if not np.any(ok):
        return "unknown", "no usable accelerometer window"
    up = f_n[ok] > 3.0 * s_n[ok]
    down = f_n[ok] < -3.0 * s_n[ok]
    if up.all():
        return "upright", ""
    if down.all():
        return "inverted", "normal force along -z in every window: flying upside down"
    if up.any() and down.any():
        return "rolling", "the normal force changes sign during the flight: the disc rolls over"
    if up.any():
        return "upright", "some windows with no significant normal force"
    if down.any():
        # e.g. a hammer: near edge-on at release, then past vertical
        return "inverted", (f"normal force along -z in {int(down.sum())} of {int(ok.sum())} "
                            "windows and along +z in none: flying upside down")
    return "unknown", "no significant normal force"
