"""The magnetometer in the flight reconstruction (host.flight.reconstruct).

Along the disc axis the field is ``b_z = n(t) . B + b`` (``n`` the axis in
the simulation's world frame, heading 0 = the throw's direction; ``B`` the
Earth's field in that frame; ``b`` the sensor's offset along the axis): it
does not turn with the spin, so a window's mean keeps it. For a simulated axis
history it is linear in ``(B, b)``, solved in closed form at every evaluation
with the offset's prior; the residuals enter the fit. At the fitted release
``B`` gives the throw's azimuth from magnetic north and the field's dip.
docs/ingest.md ("Reconstruction") describes it.
"""

from __future__ import annotations

import math

import numpy as np

#: floor of the magnetometer's window sigma (T) and the prior of its axial offset (T)
MAG_FLOOR_T = 0.2e-6
MAG_BIAS_SIGMA_T = 5e-6
#: the throw's azimuth from magnetic north is reported when its sigma is below this (deg)
MAG_HEADING_RESOLVED_DEG = 30.0
#: fewest windows with a magnetometer reading for it to enter the fit
MIN_MAG_WINDOWS = 5


#: at rest: gyro below this (rad/s), |acc| within REST_ACC_TOL_MPS2 of g, lying flat when
#: the axis is within acos(FLAT_COS) of the vertical; fewest samples per face
REST_GYRO_RAD_S = 0.05
REST_ACC_TOL_MPS2 = 0.5
FLAT_COS = 0.9
MIN_REST_SAMPLES = 20
#: floor of the offset's sigma from the rest stretches (T)
REST_OFFSET_FLOOR_T = 1e-6
PRIOR_T = (0.0, MAG_BIAS_SIGMA_T)


def axial_offset_at_rest(rec) -> tuple[float, float] | None:
    """The magnetometer's offset along the disc axis from the recording's stretches at
    rest lying flat, with each face up: there ``b_z = B_up u_z + b`` (``u`` the
    accelerometer's up, +-1 along the axis; the horizontal field's part is small and
    goes into the sigma), so the two faces give ``B_up`` and ``b``. ``(b, sigma)`` or
    None when the recording lacks either face. Sigma: the residuals' rms (they are
    systematic: the horizontal field's share changes with the tilt and heading), at
    least REST_OFFSET_FLOOR_T."""
    if rec.mag_T is None or rec.n < 2 * MIN_REST_SAMPLES:
        return None
    a = np.asarray(rec.acc_mps2, dtype=float)
    w = np.asarray(rec.gyro_rad_s, dtype=float)
    mz = np.asarray(rec.mag_T, dtype=float)[:, 2]
    g = np.linalg.norm(a, axis=1)
    with np.errstate(invalid="ignore", divide="ignore"):
        uz = a[:, 2] / g
        rest = ((np.linalg.norm(w, axis=1) < REST_GYRO_RAD_S)
                & (np.abs(g - 9.80665) < REST_ACC_TOL_MPS2) & np.isfinite(mz))
    up, down = rest & (uz > FLAT_COS), rest & (uz < -FLAT_COS)
    if np.count_nonzero(up) < MIN_REST_SAMPLES or np.count_nonzero(down) < MIN_REST_SAMPLES:
        return None
    use = up | down
    X = np.stack([uz[use], np.ones(int(use.sum()))], axis=1)
    beta, *_ = np.linalg.lstsq(X, mz[use], rcond=None)
    res = mz[use] - X @ beta
    return float(beta[1]), max(float(np.sqrt(np.mean(res**2))), REST_OFFSET_FLOOR_T)


def mag_fit(mag: np.ndarray, axis: np.ndarray,
            prior: tuple[float, float] = PRIOR_T) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The field along the disc axis is n(t) . B + b (b: the magnetometer's offset along
    the axis): linear in the field B (world frame, heading 0 = the throw's direction)
    and b for a simulated axis history n (n_windows, 3). Solved in closed form with the
    offset's prior MAG_BIAS_SIGMA_T (without it, n_z ~ 1 makes B_z and b one number).
    Returns the whitened residuals (one per window and the prior's), the estimate
    (B_x, B_y, B_z, b) and its covariance given this axis history."""
    ok = np.isfinite(mag[:, 0])
    w = 1.0 / mag[ok, 1]
    D = np.concatenate([axis[ok], np.ones((int(ok.sum()), 1))], axis=1) * w[:, None]
    D = np.vstack([D, [0.0, 0.0, 0.0, 1.0 / prior[1]]])
    y = np.concatenate([mag[ok, 0] * w, [prior[0] / prior[1]]])
    A = D.T @ D
    cov = np.linalg.pinv(A)
    beta = cov @ (D.T @ y)
    return y - D @ beta, beta, cov


def mag_measured(f) -> np.ndarray | None:
    """(n_windows, 2) field along the axis and its sigma (floored), or None when fewer
    than MIN_MAG_WINDOWS windows have a reading."""
    m = np.stack([f.mag_axial_T, np.hypot(f.mag_axial_sigma_T, MAG_FLOOR_T)], axis=1)
    ok = np.isfinite(m).all(axis=1)
    if np.count_nonzero(ok) < MIN_MAG_WINDOWS:
        return None
    m[~ok] = np.nan
    return m


def mag_rms(mag: np.ndarray, axis: np.ndarray, prior: tuple[float, float] = PRIOR_T) -> float:
    """rms of the field along the axis, measured minus n . B + b at the fit (T)."""
    _, beta, _ = mag_fit(mag, axis, prior)
    ok = np.isfinite(mag[:, 0])
    d = mag[ok, 0] - axis[ok] @ beta[:3] - beta[3]
    return float(np.sqrt(np.mean(d**2)))


def field_values(mag: np.ndarray, axis: np.ndarray, scale: float, values: dict,
                 sigmas: dict, observable: dict, prior: tuple[float, float] = PRIOR_T) -> None:
    """The field the magnetometer's axis history gives (host.flight.reconstruct.mag_fit at
    the fitted release): the throw's azimuth from magnetic north (clockwise, the
    horizontal field's direction seen from the throw's +x), the field's inclination (dip,
    + down) and the offset along the axis, with sigmas given the fitted axis history
    (scaled like the release's by the reduced chi-square when above 1)."""
    _, beta, cov = mag_fit(mag, axis, prior)
    cov = cov * scale
    bx, by, bz, b0 = (float(v) for v in beta)
    bh2 = bx * bx + by * by
    bh = math.sqrt(bh2)
    if bh2 > 0:
        g_h = np.array([-by / bh2, bx / bh2, 0.0, 0.0])           # d atan2(by, bx)
        B2 = bh2 + bz * bz
        g_i = np.array([bx * bz / (bh * B2), by * bz / (bh * B2), -bh / B2, 0.0])
    else:
        g_h = g_i = np.full(4, np.nan)
    values["mag_heading_rad"] = math.atan2(by, bx)
    sigmas["mag_heading_rad"] = float(math.sqrt(max(float(g_h @ cov @ g_h), 0.0)))
    values["field_inclination_rad"] = math.atan2(-bz, bh)
    sigmas["field_inclination_rad"] = float(math.sqrt(max(float(g_i @ cov @ g_i), 0.0)))
    values["field_T"] = math.sqrt(bh2 + bz * bz)
    values["mag_bias_z_T"] = b0
    sigmas["mag_bias_z_T"] = float(math.sqrt(max(cov[3, 3], 0.0)))
    sh = sigmas["mag_heading_rad"]
    if math.isfinite(sh) and sh < math.radians(MAG_HEADING_RESOLVED_DEG):
        observable["heading_rad"] = (
            f"from the magnetometer: the throw's azimuth from magnetic north "
            f"{math.degrees(values['mag_heading_rad']) % 360:.0f} +- {math.degrees(sh):.0f} deg "
            f"(the simulation's heading is still 0: without wind it does not matter)")
    else:
        observable["heading_rad"] = (
            "not resolved by the magnetometer (the axis did not tilt enough against the "
            "field): taken as 0")
