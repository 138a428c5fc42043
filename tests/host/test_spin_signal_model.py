"""The flight's signal model: joint line assignment, re-reading, the gyro's tilt offset."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest
from freebody_model import BodyThrow, integrate, recording

from host.flight.signal_model import Reading, SignalModel, from_gyro_z
from host.flight.spin import combine, estimate_spin
from host.flight.spin_methods import (
    SpinEstimate,
    spin_from_gyro_phase,
    spin_from_mag_phase,
    transverse_offset,
)


def _prior() -> SignalModel:
    return SignalModel(1.93, 0.05)


def test_lines_of_the_model_follow_the_spin_and_the_inertia_ratio():
    lines = _prior().lines(-50.0)
    assert lines["accel air"] == 50.0 and lines["gyro precession"] == 50.0
    assert lines["accel wobble"] == pytest.approx(-46.5)
    assert lines["gyro nutation"] == pytest.approx(-46.5)
    assert lines["accel harmonic"] == pytest.approx(-93.0)
    assert _prior().spin_of("accel harmonic", -93.0) == pytest.approx(-50.0)


def test_joint_assignment_takes_the_reading_the_other_estimators_support():
    acc = [Reading("accel_fit", "air", 50.2, 0.6), Reading("accel_fit", "other", -49.8, 0.8, 4.0)]
    gp = [Reading("gyro_phase", "nutation", -51.0, 2.8, 1.0),
          Reading("gyro_phase", "precession", 47.4, 0.6)]
    mag = [Reading("mag_phase", "field", -50.05, 0.1)]
    model, chosen = _prior().assign({"accel_fit": acc, "gyro_phase": gp, "mag_phase": mag})
    assert chosen["accel_fit"].label == "other"      # its own preference outvoted
    assert chosen["gyro_phase"].label == "nutation"
    assert model.decisive and model.spin_rad_s == pytest.approx(-50.0, abs=0.1)


def test_joint_assignment_without_a_sign_reference_is_not_decisive():
    # two mirror readings each, nothing else: both signs fit as well
    acc = [Reading("accel_fit", "air", 50.0, 0.6), Reading("accel_fit", "other", -50.0, 0.6, 1.0)]
    gp = [Reading("gyro_phase", "nutation", 50.3, 2.8),
          Reading("gyro_phase", "precession", -50.1, 0.6, 0.5)]
    model, _ = _prior().assign({"accel_fit": acc, "gyro_phase": gp})
    assert not model.decisive


def test_a_clipped_gz_removes_readings_of_the_other_sign():
    gz = SpinEstimate("gyro_z", math.nan, math.nan, False, "gz saturated",
                      dict(saturated=True, clip_sign=-1.0, clip_level_rad_s=34.9))
    model = from_gyro_z(gz, 1.93, 0.05)
    assert model.sign == -1.0 and model.min_abs_spin_rad_s == 34.9
    acc = [Reading("accel_fit", "air", 50.0, 0.6), Reading("accel_fit", "other", -50.0, 0.6, 20.0)]
    model, chosen = model.assign({"accel_fit": acc})
    assert chosen["accel_fit"].spin_rad_s == -50.0 and model.decisive
    assert not model.allows(-30.0, 0.5, 3.0)          # below the clip level


def test_reread_finds_the_wobble_harmonic():
    model = _prior()
    # an accelerometer that took the harmonic 2 (r - 1) s for the air line -s'
    s_true = -24.5
    freq = 2.0 * 0.93 * s_true
    out = model.reread("accel_fit", freq, 0.3, s_true, 0.05)
    assert out is not None and out[0] == "accel harmonic"
    assert out[1] == pytest.approx(s_true)
    assert model.reread("accel_fit", 19.3, 0.3, s_true, 0.05) is None   # no line there
    assert model.reread("mag_phase", 24.5, 0.3, s_true, 0.05) is None


@pytest.mark.parametrize("w3", [-55.0, 60.0])
def test_gyro_phase_with_a_tilted_gyro(w3):
    # a gyro z axis tilted by 0.4 degrees reads w3 sin(0.4 deg) as a constant transverse
    # rate, as large as the wobble once it has decayed (the flatball throws): the phase
    # of (wx, wy) stops winding round the origin (before the offset was taken off, this
    # estimate was "phase not smooth" here)
    p = BodyThrow(spin_rad_s=w3, wobble_rad_s=1.5, damping_1_s=1.2, duration_s=2.5,
                  rate_hz=81.5, seed=3)
    rec = recording(p)
    tilt = w3 * math.sin(math.radians(0.4)) * np.exp(1j * 0.7)
    g = rec.gyro_rad_s.copy()
    g[:, 0] += tilt.real
    g[:, 1] += tilt.imag
    tilted = replace(rec, gyro_rad_s=g)
    off = transverse_offset(tilted.t_s, g[:, 0] + 1j * g[:, 1], np.ones(rec.n, dtype=bool))
    assert abs(np.mean(off) - tilt) < 0.05
    e = spin_from_gyro_phase(tilted)
    assert e.valid
    assert abs(e.spin_rad_s - np.mean(rec.gyro_rad_s[:, 2])) <= 3.0 * e.sigma_rad_s
    assert e.spin_rad_s == pytest.approx(np.mean(rec.gyro_rad_s[:, 2]), rel=0.02)


def test_estimate_spin_carries_its_signal_model():
    p = BodyThrow(spin_rad_s=-50.0, duration_s=2.0)
    res = estimate_spin(recording(p))
    model = res.signal_model
    assert model is not None
    assert np.isfinite(model.gz_rad_s) and model.gz_rad_s == res.estimates["gyro_z"].spin_rad_s
    assert model.spin_rad_s == pytest.approx(-50.0, rel=0.01)


def test_a_spin_decaying_through_the_clip_level_is_not_rejected_by_the_bound():
    # gz clips at 34.9 rad/s for the first part of the window only: the window's mean
    # spin is below the clip level, and the bound is on the mean (not the level)
    p = BodyThrow(spin_rad_s=-38.0, spin_damping_1_s=0.12, duration_s=3.0,
                  gyro_limit_rad_s=34.9, seed=5)
    rec = recording(p)
    assert rec.gyro_clip[:, 2].any() and not rec.gyro_clip[:, 2].all()
    res = estimate_spin(rec)
    gz = res.estimates["gyro_z"]
    assert not gz.valid and gz.diagnostics["clip_level_rad_s"] == pytest.approx(34.9)
    assert gz.diagnostics["mean_bound_rad_s"] < 34.9
    w, _, _ = integrate(p, rec.t_s - rec.t_s[0])
    true_mean = float(np.mean(w[:, 2]))
    assert abs(true_mean) < 34.9
    assert "mag_phase" not in res.rejected
    assert res.spin_rad_s == pytest.approx(true_mean, rel=0.01)


def _field_near_axis(p: BodyThrow, across_T: float) -> tuple:
    """A world field of 50 uT along the throw's angular momentum plus ``across_T`` across it.

    The attitude starts at the identity, so L points along (w1, w2, r w3) of the
    initial rates. The part along L, seen in the disc, turns with the wobble at
    (r - 1) w3 (the magnetometer's nutation line); the part across L turns at -w3.
    """
    w1 = p.wobble_rad_s * math.cos(p.wobble_phase_rad)
    w2 = p.wobble_rad_s * math.sin(p.wobble_phase_rad)
    ang = np.array([w1, w2, p.inertia_ratio * p.spin_rad_s])
    ang /= np.linalg.norm(ang)
    across = np.cross(ang, [1.0, 0.0, 0.0])
    across /= np.linalg.norm(across)
    return tuple(5e-5 * ang + across_T * across)


@pytest.mark.parametrize("w3", [-40.0, 45.0])
def test_mag_phase_reads_the_nutation_line_where_the_field_lies_near_the_axis(w3):
    # |B| sin(theta) = 50 uT x 6 / (1.93 x 40) = 3.9 uT turns at (r - 1) w3, the field
    # across L (1.5 uT) at -w3: the phase follows the nutation line. Before, the
    # magnetometer read minus the phase rate, -(r - 1) w3: +36.96 +- 0.09 for w3 = -40,
    # the wrong sign with a tiny sigma. Both lines are visible: its own fit decides.
    p = BodyThrow(spin_rad_s=w3, wobble_rad_s=6.0, duration_s=2.0, seed=4)
    rec = recording(replace(p, field_T=_field_near_axis(p, 1.5e-6)))
    e = spin_from_mag_phase(rec)
    assert e.valid and e.diagnostics["reading"] == "nutation"
    assert e.diagnostics["dchi2"] < -25.0
    true_w3 = float(np.mean(rec.gyro_rad_s[:, 2]))
    assert e.spin_rad_s * true_w3 > 0
    assert abs(e.spin_rad_s - true_w3) <= 3.0 * e.sigma_rad_s
    assert e.spin_rad_s == pytest.approx(true_w3, rel=0.02)
    # the other reading is kept: the field line's, of the other sign
    assert e.diagnostics["field_spin_rad_s"] * true_w3 < 0


def test_mag_phase_with_only_the_nutation_line_is_assigned_jointly():
    # no field across L at all: one line, which the frequencies cannot place. The
    # magnetometer alone is ambiguous; the clipped gz's sign and the accelerometer and
    # gyro phase choose its nutation reading (before: +37.05 +- 0.08, rejected for its sign)
    p = BodyThrow(spin_rad_s=-40.0, wobble_rad_s=6.0, duration_s=2.0, gyro_limit_rad_s=34.9,
                  seed=4)
    rec = recording(replace(p, field_T=_field_near_axis(p, 0.0)))
    alone = spin_from_mag_phase(rec)
    assert alone.valid and alone.diagnostics["reading"] == "ambiguous"
    assert alone.diagnostics["nutation_spin_rad_s"] == pytest.approx(-40.0, rel=0.02)
    res = estimate_spin(rec)
    mag = res.estimates["mag_phase"]
    assert not res.estimates["gyro_z"].valid
    assert mag.diagnostics["reading"] == "nutation (by agreement)"
    assert mag.spin_rad_s == pytest.approx(-40.0, rel=0.02)
    assert "mag_phase" not in res.rejected
    assert res.spin_sign == "negative"
    assert res.spin_rad_s == pytest.approx(-40.0, rel=0.01)
    assert res.signal_model.readings["mag_phase"] == "nutation"


def test_mag_phase_takes_the_field_line_by_amplitude_on_an_ordinary_throw():
    # 20 uT across the axis, 2 rad/s of wobble at 50 rad/s: the nutation line is at most
    # |B| x 2 / (1.93 x 50), about 1 uT, far below the circle; no two-line test is needed
    rec = recording(BodyThrow(spin_rad_s=-50.0, duration_s=2.0))
    e = spin_from_mag_phase(rec)
    assert e.valid and e.diagnostics["reading"] == "field"
    assert "dchi2" not in e.diagnostics
    assert e.diagnostics["radius_T"] > 3.0 * e.diagnostics["nutation_line_max_T"]
    assert e.spin_rad_s == pytest.approx(float(np.mean(rec.gyro_rad_s[:, 2])), rel=0.01)


def test_reread_finds_the_magnetometers_nutation_line():
    model = _prior()
    s_true = 50.0
    out = model.reread("mag_phase", 0.93 * s_true, 0.1, s_true, 0.05)
    assert out is not None and out[0] == "mag nutation"
    assert out[1] == pytest.approx(s_true)
    assert model.reread("mag_phase", -s_true, 0.1, s_true, 0.05) is None
    assert model.lines(s_true)["mag nutation"] == pytest.approx(0.93 * s_true)


@pytest.mark.parametrize(("ratio", "r_z"), [(2.04, 0.01), (1.86, 0.0)])
def test_the_accelerometers_wobble_line_measures_the_inertia_ratio(ratio, r_z):
    # gz clipped; the accelerometer sees its wobble line at (r - 1) w3 (strongly with the
    # sensor 10 mm off the disc plane). Its rate over the spin the magnetometer and the
    # accelerometer measure gives r; the gyro phase read with it instead of the prior
    # 1.93 +- 0.05 (before: -55.92 for ratio 2.04, -46.24 for 1.86, true -50)
    p = BodyThrow(spin_rad_s=-50.0, inertia_ratio=ratio, wobble_rad_s=2.5, duration_s=2.0,
                  gyro_limit_rad_s=34.9, r_acc_m=(0.02, -0.01, r_z))
    rec = recording(p)
    w, _, _ = integrate(p, rec.t_s - rec.t_s[0])
    true_w3 = float(np.mean(w[:, 2]))
    res = estimate_spin(rec)
    acc = res.estimates["accel_fit"].diagnostics
    assert acc["wobble_line_chi2"] >= 25.0
    assert abs(res.inertia_ratio_accel - ratio) <= 3.0 * res.inertia_ratio_accel_sigma
    assert res.inertia_ratio_accel_sigma < 0.03
    gp = res.estimates["gyro_phase"]
    assert gp.diagnostics["depends_on"] == ("accel_fit", "mag_phase")
    assert abs(gp.diagnostics["prior_spin_rad_s"] / true_w3 - 1.0) > 0.05
    assert abs(gp.spin_rad_s - true_w3) <= 3.0 * gp.sigma_rad_s
    assert gp.spin_rad_s == pytest.approx(true_w3, rel=0.01)
    # it follows the others' spin: the combination does not count it again
    others = {m: e for m, e in res.estimates.items() if m != "gyro_phase"}
    again = combine(others, model=res.signal_model)
    assert res.spin_rad_s == pytest.approx(again.spin_rad_s, rel=1e-12)
    assert "gyro_phase" not in res.rejected


def test_a_known_inertia_ratio_is_not_replaced_by_the_wobble_line():
    p = BodyThrow(spin_rad_s=-50.0, inertia_ratio=1.93, wobble_rad_s=2.5, duration_s=2.0,
                  gyro_limit_rad_s=34.9, r_acc_m=(0.02, -0.01, 0.01))
    res = estimate_spin(recording(p), inertia_ratio_sigma=0.0)
    assert np.isfinite(res.inertia_ratio_accel)
    assert "depends_on" not in res.estimates["gyro_phase"].diagnostics
