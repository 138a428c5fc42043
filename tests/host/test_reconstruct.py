"""Flight reconstruction (host.flight.reconstruct) against synthetic flights with known truth.

The flights are the rigid model's (Hummel's disc: its law is the one every
checkout has), sampled by the synthesiser's sensor model with its noise,
biases, LSB, clipping and mount offset (host.flight.reconstruct_synth).
"""

from __future__ import annotations

import math
from dataclasses import replace
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest

from host.flight.reconstruct import predict, reconstruct, reconstruct_flight
from host.flight.reconstruct_synth import synthetic_flight, with_sensor
from host.flight.release import measure_flight
from host.sim.types import ReleaseState

DISC = "ultrastar-hummel"


def _release(spin=-55.0, roll_deg=8.0, launch_deg=6.0, aoa_deg=8.0, speed=15.0):
    launch = math.radians(launch_deg)
    roll = math.radians(roll_deg)
    pitch = launch + math.asin(math.sin(math.radians(aoa_deg)) / math.cos(roll))
    return ReleaseState(speed_mps=speed, launch_angle_rad=launch, pitch_rad=pitch,
                        roll_rad=roll, spin_rad_s=spin, position_m=(0.0, 0.0, 1.2))


def _measured(sf, catch_s=None):
    rec = sf.recording
    seg = SimpleNamespace(index=1, start=0, stop=rec.n, saturated=bool(rec.gyro_clip[:, 2].any()),
                          release_s=0.0, catch_s=sf.landing_s if catch_s is None else catch_s)
    return measure_flight(rec, seg)


def _check(rc, rel, k_sigma=3.0):
    assert rc.status == "ok", rc.reason
    v, s = rc.values, rc.sigmas
    for name, truth, tol in (("speed_mps", rel.speed_mps, 0.03 * rel.speed_mps),
                             ("launch_angle_rad", rel.launch_angle_rad, math.radians(2.0)),
                             ("pitch_rad", rel.pitch_rad, math.radians(2.0)),
                             ("roll_rad", rel.roll_rad, math.radians(2.0))):
        err = v[name] - truth
        assert abs(err) < tol, (name, v[name], truth)
        assert abs(err) < k_sigma * s[name] + 1e-9 or abs(err) < 0.2 * tol, (name, err, s[name])


@pytest.fixture(scope="module")
def backhand():
    rel = _release()
    return rel, synthetic_flight(rel, 100.0, disc=DISC, seed=3)


def test_a_backhand_is_reconstructed_within_tolerance_and_sigma(backhand):
    rel, sf = backhand
    rc = reconstruct_flight(sf.recording, _measured(sf), disc=DISC)
    _check(rc, rel)
    # the spin is fitted too, and what the data cannot see is said
    assert rc.values["spin_rad_s"] == pytest.approx(rel.spin_rad_s, rel=0.01)
    # with the magnetometer the throw's azimuth from magnetic north is measured (the
    # synthesiser's field: 20 deg from the throw's direction, dip 60 deg)
    assert "magnetic north" in rc.observable["heading_rad"]
    assert abs(math.degrees(rc.values["mag_heading_rad"]) - 20.0) < 3 * math.degrees(
        rc.sigmas["mag_heading_rad"]) + 0.5
    assert abs(math.degrees(rc.values["field_inclination_rad"]) - 60.0) < 3 * math.degrees(
        rc.sigmas["field_inclination_rad"]) + 0.5
    assert rc.residual_rms["f_normal_mps2"] < 0.3
    assert rc.chi2_dof < 3.0
    # the prediction from the fitted state lands when the recording says it did
    fl = predict(rc, disc=DISC)
    assert fl is not None and fl.landed
    assert fl.t_s[-1] == pytest.approx(sf.landing_s, rel=0.05)


def test_without_a_magnetometer_the_release_is_reconstructed_and_heading_left_open():
    rel = _release(roll_deg=-6.0)
    sf = synthetic_flight(rel, 100.0, disc=DISC, seed=5, sensor=with_sensor(mag_present=False))
    assert sf.recording.mag_T is None
    rc = reconstruct_flight(sf.recording, _measured(sf), disc=DISC)
    _check(rc, rel)
    assert "not observable" in rc.observable["heading_rad"]
    assert "mag_heading_rad" not in rc.values and "mag_axial_T" not in rc.residual_rms


def test_the_magnetometer_enters_the_fit_where_present(backhand):
    """The field along the axis is fitted (its residual is at the sensor's noise level) and
    it adds information: the angles' sigmas do not grow and the fit with it is no worse
    against the truth than the fit without (use_mag=False on the same recording)."""
    rel, sf = backhand
    fr = _measured(sf)
    with_mag = reconstruct_flight(sf.recording, fr, disc=DISC)
    without = reconstruct_flight(sf.recording, fr, disc=DISC, use_mag=False)
    assert with_mag.residual_rms["mag_axial_T"] < 0.5e-6
    assert "mag_axial_T" not in without.residual_rms
    for name in ("pitch_rad", "roll_rad"):
        assert with_mag.sigmas[name] <= without.sigmas[name] * 1.05
    _check(with_mag, rel)
    _check(without, rel)


def test_mirror_throw_gives_the_mirrored_release():
    """Spin and roll negated (a left-handed backhand of the same throw): the fit's roll and
    spin change sign, speed and angles stay."""
    rel = _release(spin=55.0, roll_deg=-8.0)
    sf = synthetic_flight(rel, 100.0, disc=DISC, seed=3)
    rc = reconstruct_flight(sf.recording, _measured(sf), disc=DISC)
    _check(rc, rel)
    assert rc.values["roll_rad"] < 0 < rc.values["spin_rad_s"]


def test_a_catch_before_landing_leaves_the_height_a_prior():
    rel = _release(speed=16.0, roll_deg=-5.0)
    sf = synthetic_flight(rel, 60.0, disc=DISC, seed=4)
    catch = 0.6 * sf.landing_s
    rec = sf.recording.slice(0, int(np.searchsorted(sf.recording.t_s, catch + 0.2)))
    rc = reconstruct(rec, 0.0, catch, rel.spin_rad_s * 0.99, 0.3, disc=DISC)
    _check(rc, rel)
    assert rc.observable["height_m"] == "prior"
    assert rc.values["height_m"] == pytest.approx(1.0, abs=0.05)
    assert rc.sigmas["height_m"] == pytest.approx(0.3)
    assert rc.measured_time_s == pytest.approx(catch)


def test_an_inverted_flight_is_classified_and_not_fitted(backhand):
    _, sf = backhand
    rec = sf.recording
    flip = np.array([1.0, -1.0, -1.0])
    upside = replace(rec, acc_mps2=rec.acc_mps2 * flip, gyro_rad_s=rec.gyro_rad_s * flip)
    rc = reconstruct(upside, 0.0, sf.landing_s, 55.0, 0.3, disc=DISC)
    assert rc.status == "skipped" and rc.attitude == "inverted"
    assert not rc.ok and math.isnan(rc.aoa_rad)
    with pytest.raises(ValueError, match="no reconstruction"):
        rc.release_state()


def test_data_the_model_cannot_explain_is_flagged_poor(backhand):
    """A 2 Hz wobble of 2 m/s^2 along the axis (a hand still on the disc, a loose IMU) is
    nothing the rigid model can make: the fit says so."""
    rel, sf = backhand
    rec = sf.recording
    acc = rec.acc_mps2.copy()
    acc[:, 2] += 2.0 * np.sin(2 * math.pi * 2.0 * rec.t_s)
    rc = reconstruct(replace(rec, acc_mps2=acc), 0.0, sf.landing_s, rel.spin_rad_s, 0.3,
                     disc=DISC)
    assert rc.status == "poor"
    assert "chi-square" in rc.reason
    assert rc.chi2_dof > 4.0


def test_too_short_a_flight_is_skipped_with_a_reason(backhand):
    _, sf = backhand
    rc = reconstruct(sf.recording, 0.0, 0.15, -55.0, 0.3, disc=DISC)
    assert rc.status == "skipped" and "too few samples" in rc.reason
    assert rc.attitude == "upright"


def test_the_angle_of_attack_sigma_uses_the_correlation(backhand):
    rel, sf = backhand
    rc = reconstruct_flight(sf.recording, _measured(sf), disc=DISC)
    true_aoa = math.asin(math.cos(rel.roll_rad) * math.sin(rel.pitch_rad - rel.launch_angle_rad))
    assert abs(rc.aoa_rad - true_aoa) < 3.0 * rc.aoa_sigma_rad
    # launch and pitch move together: the angle between them is known better than either
    assert rc.aoa_sigma_rad < min(rc.sigmas["launch_angle_rad"], rc.sigmas["pitch_rad"]) * 1.01


def test_ingest_reconstructs_by_default_with_fields_plots_and_predictions(tmp_path, capsys):
    """host ingest on the example card (reconstruction on by default): the release fields
    with sigma in flights.csv and the JSON, the fit's status in the table, a trajectory
    plot per fitted flight, predicted against measured time; --no-reconstruct: none of it.
    """
    import csv
    import json

    from host.cli import main
    out = tmp_path / "out"
    card = str(Path(__file__).parents[2] / "examples" / "card.txt")
    # the disc the example's flights were made with (the wind-tunnel disc since issue 15)
    truth = json.loads(Path(card).with_suffix(".truth.json").read_text())
    assert main(["ingest", card, "--disc", truth["disc"], "-o", str(out)]) == 0
    table = capsys.readouterr().out.splitlines()
    doc = json.loads((out / "flights.json").read_text())
    rows = doc["flights"]
    fitted = [r for r in rows if r["recon_status"] in ("ok", "poor")]
    assert len(fitted) >= 6
    for r in fitted:
        assert 5.0 < r["release_speed_m_s"] < 30.0 and r["release_speed_sigma_m_s"] > 0
        assert r["launch_angle_sigma_deg"] > 0 and r["roll_sigma_deg"] > 0
        assert r["release_height_note"] in ("prior", "bounded by the flight time")
        assert r["heading_note"]
        assert (out / f"flight_{r['index']:03d}_trajectory.png").stat().st_size > 1000
    # the card has a magnetometer: its field enters the fits
    assert any(r["field_inclination_deg"] is not None for r in fitted)
    skipped = [r for r in rows if r["recon_status"] == "skipped"]
    assert all(r["release_speed_m_s"] is None and r["recon_note"] for r in skipped)
    # the hammer: not upright (with the wind-tunnel disc it flies near edge-on, then past
    # vertical: the normal force is along -z where it is significant), and the table says
    # why it has no release
    i_hammer = next(f["index"] for f in truth["flights"] if f["kind"] == "hammer")
    hammer = next(r for r in rows if r["index"] == i_hammer)
    assert hammer in skipped and hammer["recon_note"].startswith("inverted")
    assert f"flight {i_hammer}: not reconstructed: {hammer['recon_note']}" in table
    # the 1.1 s slow throw is fitted (three windows shorter than a spin turn), with sigma
    i_slow = next(f["index"] for f in truth["flights"] if f["kind"] == "slow")
    slow = next(r for r in rows if r["index"] == i_slow)
    t_slow = truth["flights"][i_slow - 1]["release"]
    assert slow in fitted
    err = slow["release_speed_m_s"] - t_slow["speed_mps"]
    assert abs(err) < 3 * slow["release_speed_sigma_m_s"]
    assert skipped == [hammer]
    sims = {d["index"]: d for d in doc["simulations"]}
    for r in fitted:
        d = sims[r["index"]]
        assert d["predicted_time_s"] == pytest.approx(r["predicted_time_s"])
        assert d["measured_time_s"] == pytest.approx(r["duration_s"], abs=1e-6)
    # the table's last column is the fit's status, a poor one in capitals
    head = table[1].split()
    assert head[-1] == "fit"
    label = {"ok": "ok", "poor": "POOR", "skipped": "skip"}
    body = {int(line.split()[0]): line.split()[-1] for line in table[3:3 + len(rows)]}
    assert body == {r["index"]: label[r["recon_status"]] for r in rows}
    with open(out / "flights.csv", newline="") as f:
        head = next(csv.reader(f))
    assert {"release_speed_m_s", "launch_angle_deg", "pitch_deg", "aoa_deg", "roll_deg",
            "roll_sigma_deg", "recon_status", "mag_heading_deg"} <= set(head)
    plain = tmp_path / "plain"
    assert main(["ingest", card, "-o", str(plain), "--no-plots", "--no-reconstruct"]) == 0
    doc2 = json.loads((plain / "flights.json").read_text())
    assert "release_speed_m_s" not in doc2["flights"][0] and "simulations" not in doc2
    assert not list(plain.glob("*trajectory*"))


@pytest.mark.parametrize("argv, message", [
    (["--disc", "no-such-disc", "--reconstruct"], "--disc: "),     # --reconstruct: a no-op
    (["--disc", "no-such-disc"], "--disc: "),
    (["--disc", DISC, "--no-reconstruct"], "--disc has no effect with --no-reconstruct"),
])
def test_ingest_disc_mistakes_are_one_usage_line(argv, message, capsys):
    from host.cli import main
    card = str(Path(__file__).parents[2] / "examples" / "card.txt")
    assert main(["ingest", card, *argv]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and message in err[0] and "Traceback" not in err[0]


def test_long_flights_are_fitted_over_growing_spans():
    from host.flight.reconstruct import FIRST_SPAN_S, MIN_WINDOWS, SPAN_GROWTH, spans
    t_hi = 0.1 + 0.15 * np.arange(1, 35)          # 34 windows, a 5.3 s flight
    k = spans(t_hi)
    assert k[-1] == t_hi.size and k == sorted(set(k))
    assert t_hi[k[0] - 1] <= FIRST_SPAN_S < t_hi[k[0]]
    assert t_hi[k[1] - 1] <= FIRST_SPAN_S * SPAN_GROWTH < t_hi[k[1]]
    assert len(k) == 3
    # a flight not much longer than the first span is fitted in one go
    assert spans(0.1 + 0.15 * np.arange(1, 14)) == [13]
    assert all(n >= MIN_WINDOWS for n in spans(0.1 + 0.5 * np.arange(1, 12)))


def test_the_step_left_to_the_minimum_is_measured_in_sigmas():
    from host.flight.reconstruct import remaining_step
    rng = np.random.default_rng(1)
    J = rng.normal(size=(40, 3))
    y = rng.normal(size=40)
    x_min = np.linalg.lstsq(J, y, rcond=None)[0]
    assert remaining_step(J @ x_min - y, J) < 1e-9
    # a point d away: the step back has the Mahalanobis length of d under (J^T J)^-1
    d = np.array([0.3, -0.2, 0.1])
    expect = math.sqrt(d @ (J.T @ J) @ d)
    assert remaining_step(J @ (x_min + d) - y, J) == pytest.approx(expect, rel=1e-9)


def test_the_magnetometer_axial_offset_comes_from_rest_on_both_faces():
    from host.flight.reconstruct_mag import axial_offset_at_rest
    rng = np.random.default_rng(4)
    n = 200
    up = np.where(np.arange(n) < 120, 1.0, -1.0)          # top face up, then down
    acc = np.zeros((n, 3))
    acc[:, 2] = 9.80665 * up
    b_up, offset = -51e-6, 23e-6                     # field's upward part; hard iron
    mag = np.zeros((n, 3))
    mag[:, 2] = b_up * up + offset + rng.normal(0.0, 0.2e-6, n)
    rec = SimpleNamespace(n=n, acc_mps2=acc, gyro_rad_s=np.zeros((n, 3)), mag_T=mag)
    b, s = axial_offset_at_rest(rec)
    assert abs(b - offset) < 0.1e-6 and s >= 1e-6
    # one face only: the offset and the field's vertical part are one number
    one = SimpleNamespace(n=120, acc_mps2=acc[:120], gyro_rad_s=np.zeros((120, 3)),
                          mag_T=mag[:120])
    assert axial_offset_at_rest(one) is None
    # spinning: not at rest
    spin = SimpleNamespace(n=n, acc_mps2=acc, gyro_rad_s=np.full((n, 3), 1.0), mag_T=mag)
    assert axial_offset_at_rest(spin) is None


def test_a_spin_down_beyond_the_model_is_a_solved_nuisance_not_a_misfit():
    from host.flight.reconstruct import _Problem, make_grid
    from host.sim.discs import resolve_disc
    from host.sim.types import make_params
    p = make_params(resolve_disc(DISC), None)
    t_lo = 0.1 + 0.2 * np.arange(10)
    grid = make_grid(t_lo, t_lo + 0.2, 2.2, -50.0, p)
    tc = t_lo + 0.1
    sim_gz = -50.0 + 0.8 * tc                       # the model's spin-down
    meas = np.full((10, 6), np.nan)
    meas[:, 4] = -50.3 + 1.7 * tc                   # the recording's: faster, and a level
    prob = _Problem(grid, p, meas, np.full((10, 6), 0.01), None, 0.3, (1.0, 0.3))
    slope, tau = prob.spin_slope(sim_gz)
    assert slope == pytest.approx(0.9, rel=1e-6)
    # what is left is the level, for the spin to fit: constant over the windows
    left = meas[:, 4] - sim_gz - slope * tau
    assert np.ptp(left) < 1e-9


@pytest.mark.parametrize("wobble", [(2.0, 0.0), (-1.5, 1.0), (3.0, -2.0)])
def test_a_release_with_wobble_is_fitted_with_the_measured_wobble(wobble):
    # the synthesiser's throws leave the hand wobbling; at 100 Hz the gyro's first
    # samples give the wobble at release in the flight frame, and the fit that is given
    # it recovers pitch and roll within 3 sigma
    from host.flight.reconstruct import release_wobble
    rel = replace(_release(), wobble_rad_s=wobble)
    sf = synthetic_flight(rel, 100.0, disc=DISC, seed=3)
    fr = _measured(sf)
    rc = reconstruct_flight(sf.recording, fr, disc=DISC)
    assert rc.air is not None
    got = release_wobble(sf.recording, fr.release_s, fr.spin_rad_s, rc.air.features)
    assert got is not None
    (wp, wq), sigma = got
    assert abs(wp - wobble[0]) < max(3.0 * sigma, 0.3) and abs(wq - wobble[1]) < max(
        3.0 * sigma, 0.3), (got, wobble)
    for name in ("pitch_rad", "roll_rad"):
        err = rc.values[name] - getattr(rel, name)
        assert abs(err) < 3.0 * rc.sigmas[name], (name, math.degrees(err),
                                                  math.degrees(rc.sigmas[name]))
    # without it the largest of the two errors is larger (the wobble shifts the axis)
    rc0 = reconstruct_flight(sf.recording, fr, disc=DISC, use_wobble=False)
    worst = max(abs(rc.values[k] - getattr(rel, k)) for k in ("pitch_rad", "roll_rad"))
    worst0 = max(abs(rc0.values[k] - getattr(rel, k)) for k in ("pitch_rad", "roll_rad"))
    assert worst < worst0
