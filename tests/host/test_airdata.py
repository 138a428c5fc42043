"""Air data from the accelerometer (host.flight.airdata) against flights with known truth."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest

from host.flight.airdata import AeroInverse, air_data, invert
from host.flight.reconstruct_synth import synthetic_flight
from host.sim.types import ReleaseState

DISC = "ultrastar-hummel"


@pytest.fixture(scope="module")
def flight():
    rel = ReleaseState(speed_mps=15.0, launch_angle_rad=math.radians(5.0),
                       pitch_rad=math.radians(12.0), roll_rad=math.radians(5.0),
                       spin_rad_s=-50.0, position_m=(0.0, 0.0, 1.2))
    return synthetic_flight(rel, 100.0, disc=DISC, seed=1)


def _window(sf):
    rec = sf.recording
    i = int(np.searchsorted(rec.t_s, 0.1))
    j = int(np.searchsorted(rec.t_s, sf.landing_s - 0.1))
    return rec.slice(i, j)


def _truth(sf, t):
    fl = sf.flight
    v = np.interp(t, fl.t_s, np.linalg.norm(fl.vel_mps, axis=1))
    a = np.interp(t, fl.t_s, fl.aoa_rad)
    return v, a


def test_inversion_recovers_speed_and_alpha_from_the_disc_force_law():
    inv = AeroInverse.for_disc(DISC)
    k = 0.5 * inv.rho_kg_m3 * inv.area_m2 / inv.mass_kg
    for alpha_deg in (-2.0, 0.0, 5.0, 10.0, 15.0, 20.0):
        for v in (8.0, 15.0, 25.0):
            a = math.radians(alpha_deg)
            f_n = k * v * v * float(inv.cn_of(np.array(a)))
            f_p = -k * v * v * float(inv.cx_of(np.array(a)))
            vv, _, aa, _ = invert(inv, np.array([f_n]), np.array([f_p]), np.array([0.01]),
                                  np.array([0.01]))
            assert vv[0] == pytest.approx(v, rel=1e-3)
            assert math.degrees(aa[0]) == pytest.approx(alpha_deg, abs=0.02)


def test_airspeed_and_alpha_match_the_true_flight_within_their_sigmas(flight):
    ad = air_data(_window(flight), 0.0, -50.0, disc=DISC)
    assert ad.attitude == "upright"
    assert ad.valid.all() and len(ad.features) >= 5
    v, a = _truth(flight, ad.t_s)
    pull_v = (ad.airspeed_mps - v) / ad.airspeed_sigma_mps
    pull_a = (ad.aoa_rad - a) / ad.aoa_sigma_rad
    assert np.all(np.abs(pull_v) < 3.0)
    assert np.all(np.abs(pull_a) < 3.0)
    # and the sigmas are informative: a few per cent of speed, below a degree
    assert np.all(ad.airspeed_sigma_mps < 0.05 * v)
    assert np.all(np.degrees(ad.aoa_sigma_rad) < 1.0)


def test_a_recording_without_mount_offsets_still_inverts_within_sigma(flight):
    """The card's #mount offsets are used when present; without them (another recorder's
    CSV) only the constant in-plane part of the centripetal term is removed, by the
    demodulation's constant, and the result stays within its sigma."""
    win = _window(flight)
    known = air_data(win, 0.0, -50.0, disc=DISC)
    bare = replace(win, meta={})
    unknown = air_data(bare, 0.0, -50.0, disc=DISC)
    assert known.features.offset_known and not unknown.features.offset_known
    assert known.features.offset_m == pytest.approx((0.015, 0.006, -0.018))
    v, a = _truth(flight, unknown.t_s)
    assert np.all(np.abs(unknown.airspeed_mps - v) < 3.0 * unknown.airspeed_sigma_mps)
    assert np.all(np.abs(unknown.aoa_rad - a) < 3.0 * unknown.aoa_sigma_rad)


def test_an_upside_down_recording_is_classified_inverted(flight):
    win = _window(flight)
    flip = np.array([1.0, -1.0, -1.0])            # the same disc turned over (180 deg about x)
    upside = replace(win, acc_mps2=win.acc_mps2 * flip, gyro_rad_s=win.gyro_rad_s * flip)
    ad = air_data(upside, 0.0, 50.0, disc=DISC)
    assert ad.attitude == "inverted"
    assert not ad.valid.any()
    v0, _, a0, _ = ad.at_release()
    assert math.isnan(v0) and math.isnan(a0)


def test_the_in_plane_force_turns_at_minus_the_spin(flight):
    """The demodulation's flight-frame axis is right: the roll and pitch rates it gives
    match the true transverse rate in the flight frame."""
    ad = air_data(_window(flight), 0.0, -50.0, disc=DISC)
    fl = flight.flight
    n = fl.normal
    u = fl.vel_mps
    up = u - np.sum(u * n, axis=1)[:, None] * n
    xf = up / np.linalg.norm(up, axis=1)[:, None]
    wt = fl.omega_rad_s - np.sum(fl.omega_rad_s * n, axis=1)[:, None] * n
    p_true = np.interp(ad.t_s, fl.t_s, np.sum(wt * xf, axis=1))
    assert np.max(np.abs(ad.features.p_rad_s - p_true)) < 0.1
    assert np.max(np.abs(p_true)) > 0.2          # there is something to see


def test_a_flight_with_only_downward_normal_force_is_inverted_not_unknown():
    from host.flight.airdata import classify
    s = np.full(4, 0.3)
    # near edge-on at first (not significant), then along -z: a hammer past vertical
    kind, why = classify(np.array([-0.6, -2.5, -3.5, -5.0]), s)
    assert kind == "inverted" and "3 of 4 windows" in why
    assert classify(np.array([-0.6, 0.5, -0.2, 0.1]), s)[0] == "unknown"
    assert classify(np.array([-0.6, 2.5, 3.5, 5.0]), s)[0] == "upright"
    assert classify(np.array([-2.6, 2.5, 3.5, 5.0]), s)[0] == "rolling"
