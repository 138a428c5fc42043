"""Synthetic sessions: truth consistency and sensor-model properties, read back
through the card reader."""

from __future__ import annotations

import json
import math
from dataclasses import replace

import numpy as np
import pytest

from host.card import read_card
from host.cli import main
from host.synth import SensorModel, SynthConfig, synthesize, truth_path, write
from host.synth.sensor import GYRO_RAW, MAG_LSB_T_13, make_schedule

KINDS = ("backhand_long", "slow", "forehand")


@pytest.fixture(scope="module")
def card(tmp_path_factory):
    d = tmp_path_factory.mktemp("synth")
    cfg = SynthConfig(seed=11, kinds=KINDS, drop_per_min=6.0, jitter_ms=0.5)
    res = synthesize(cfg)
    path = d / "card.txt"
    info = write(res, path, writer="python")
    with open(info["truth"]) as fh:
        truth = json.load(fh)
    return res, read_card(path), truth, path


def _in(t_s, a, b):
    return (t_s >= a) & (t_s < b)


def test_truth_file_beside_card(card):
    _, _, truth, path = card
    assert truth_path(path).name == "card.truth.json"
    assert truth["format"] == "dfr-synth-truth/1"
    assert [f["kind"] for f in truth["flights"]] == list(KINDS)
    for f in truth["flights"]:
        for key in ("release_t_s", "catch_t_s", "spin_release_rad_s", "spin_decay_per_s",
                    "wobble_release_rad_s", "wobble_decay_per_s", "release", "kind"):
            assert key in f
        assert f["release"]["spin_rad_s"] == pytest.approx(f["spin_release_rad_s"], rel=1e-6)


def test_flights_ordered_and_physical(card):
    _, _, truth, _ = card
    prev_end = 0.0
    for f in truth["flights"]:
        assert f["release_t_s"] > prev_end + 2.0          # held in between
        # wind-tunnel disc: the long backhands fly 4-5 s before they are caught
        assert 0.8 < f["duration_s"] < 6.0
        prev_end = f["catch_t_s"]
        # spin decays slowly, wobble decays (both positive rates, below 1/s for spin)
        assert 0.0 < f["spin_decay_per_s"] < 0.5
        assert abs(f["spin_mean_rad_s"]) <= abs(f["spin_release_rad_s"]) + 1e-9
    signs = [math.copysign(1, f["spin_release_rad_s"]) for f in truth["flights"]]
    assert signs == [-1, -1, 1]             # right-hand backhands negative, forehand positive


def test_gyro_z_saturates_in_fast_flights_only(card):
    _, c, truth, _ = card
    s = c.sessions[0]
    t = s.t_us * 1e-6
    gz = s.raw["gz"]
    lo, hi = GYRO_RAW
    for f in truth["flights"]:
        m = _in(t, f["release_t_s"] + 0.05, f["catch_t_s"] - 0.05)
        clipped = np.mean((gz[m] == lo) | (gz[m] == hi))
        assert clipped == pytest.approx(f["gz_clip_fraction"], abs=0.1)
        assert f["saturated"] == (f["gz_clip_fraction"] >= 0.5)
        # bias is a few dps (0.05-0.1 rad/s): away from the limit the outcome is certain
        if f["spin_min_abs_rad_s"] > truth["gyro_limit_rad_s"] + 0.5:
            assert clipped > 0.95
        if f["spin_max_abs_rad_s"] < truth["gyro_limit_rad_s"] - 0.5:
            assert clipped == 0.0
    kinds = {f["kind"]: f for f in truth["flights"]}
    assert kinds["backhand_long"]["saturated"] and not kinds["slow"]["saturated"]


def test_handling_never_clips_gyro(card):
    _, c, truth, _ = card
    s = c.sessions[0]
    t = s.t_us * 1e-6
    busy = np.zeros(t.shape, bool)
    for f in truth["flights"]:
        busy |= _in(t, f["release_t_s"] - 0.35, f["catch_t_s"] + 0.25)
    lo, hi = GYRO_RAW
    for ch in ("gx", "gy", "gz"):
        r = s.raw[ch][~busy]
        assert not np.any((r == lo) | (r == hi)), ch


def test_throw_and_catch_impulses(card):
    _, c, truth, _ = card
    s = c.sessions[0]
    t = s.t_us * 1e-6
    acc = np.stack([s.raw[k] * s.scale[k] for k in ("ax", "ay", "az")], axis=1)
    a = np.linalg.norm(acc, axis=1)
    g = 9.80665
    for f in truth["flights"]:
        before = _in(t, f["release_t_s"] - 0.4, f["release_t_s"])
        after = _in(t, f["catch_t_s"], f["catch_t_s"] + 0.2)
        assert a[before].max() > 3 * g
        assert a[after].max() > 3 * g
    # held still before the first throw: the accelerometer reads 1 g
    still = t < truth["flights"][0]["release_t_s"] - 12.0
    if still.sum() < 20:
        still = t < t[0] + 3.0
    assert np.median(a[still]) == pytest.approx(g, rel=0.06)


def test_samples_are_whole_lsbs_and_read_back_exactly(card):
    res, c, _, _ = card
    sm = res.samples
    m = SensorModel()
    x = sm.gyro_rad_s / m.gyro_lsb
    assert np.allclose(x, np.round(x), rtol=0, atol=1e-9)
    y = sm.acc_mps2 / m.accel_lsb
    assert np.allclose(y, np.round(y), rtol=0, atol=1e-9)
    s = c.sessions[0]
    keep = ~sm.lost
    # power cut: the card holds a prefix of the recorded samples
    n = len(s.seq)
    assert np.array_equal(s.seq, np.nonzero(keep)[0][:n])
    assert np.array_equal(s.raw["gz"], sm.gyro_counts[keep][:n, 2])
    assert np.array_equal(s.raw["my"], sm.mag_counts[keep][:n, 1])


def test_quantisation_error_is_half_an_lsb_without_noise():
    res = synthesize(SynthConfig(seed=3, kinds=("slow",), sensor=SensorModel(noise_scale=0.0),
                                 power_cut=False))
    sm = res.samples
    lsb = SensorModel().gyro_lsb
    ok = np.abs(sm.true_gyro_rad_s) < GYRO_RAW[1] * lsb - lsb
    err = np.abs(sm.gyro_rad_s - sm.true_gyro_rad_s)[ok]
    assert err.max() <= 0.5 * lsb * (1 + 1e-9)
    assert err.max() > 0.3 * lsb                # really quantised, not passed through
    clipped = ~ok & (np.abs(sm.true_gyro_rad_s) > GYRO_RAW[1] * lsb)
    assert np.all(np.abs(sm.gyro_counts[clipped]) >= GYRO_RAW[1])


def test_dropped_samples_are_seq_gaps_with_lost_events(card):
    _, c, truth, _ = card
    s = c.sessions[0]
    lost = truth["session"]["lost_seq"]
    assert len(lost) >= 3
    gaps = np.nonzero(np.diff(s.seq) > 1)[0]
    in_card = [x for x in lost if x < s.seq[-1]]
    assert sum(int(s.seq[i + 1] - s.seq[i] - 1) for i in gaps) == len(in_card)
    lost_events = [e for e in s.events if e.name == "lost"]
    assert sum(int(e.fields["count"]) for e in lost_events) == len(in_card)
    assert not any("gap" in i.message and "lost" not in i.message for i in c.issues)


def test_power_cut_reads_back_as_truncation_warning(card):
    _, c, truth, _ = card
    cut_us = truth["session"]["power_cut_at_us"]
    assert cut_us is not None
    s = c.sessions[0]
    assert any(i.severity == "warning" and "truncated" in i.message for i in c.issues)
    assert s.t_us[-1] <= cut_us
    assert s.t_us[-1] > cut_us - 2_000_000           # at most a second (+ a block) lost
    assert s.t_us[-1] * 1e-6 > truth["flights"][-1]["catch_t_s"]   # no flight lost


def test_jitter_statistics():
    rng = np.random.default_rng(0)
    sch = make_schedule(0.0, 120.0, 40.0, rng, jitter_ms=1.0, drop_per_min=0)
    d = np.diff(sch.t_us)
    assert np.all(d > 0)
    assert np.mean(d) == pytest.approx(25_000, abs=20)
    assert np.std(d) == pytest.approx(math.sqrt(2) * 1000, rel=0.08)
    seed_like = make_schedule(0.0, 60.0, 40.0, rng, jitter_ms=0.0, rate_error=0.0638,
                              drop_per_min=0)
    d = np.diff(seed_like.t_us)
    assert 23_000 <= d.min() and d.max() <= 24_000    # the seed's 23-24 ms intervals


def test_magnetometer_rate_is_sample_and_hold():
    slow_mag = SensorModel(mag_odr_hz=10.0)
    res = synthesize(SynthConfig(seed=4, kinds=("slow",), sensor=slow_mag, rate_hz=100.0,
                                 power_cut=False, drop_per_min=0))
    sm = res.samples
    changes = np.any(np.diff(sm.mag_counts, axis=0) != 0, axis=1)
    dur = (sm.t_us[-1] - sm.t_us[0]) * 1e-6
    assert changes.sum() <= 10.0 * dur + 2               # at most one new value per output
    assert changes.sum() >= 0.8 * 10.0 * dur             # noise makes each output differ
    gyro_changes = np.any(np.diff(sm.gyro_counts, axis=0) != 0, axis=1)
    assert gyro_changes.mean() > 0.9


def test_magnetometer_sees_earth_field():
    res = synthesize(SynthConfig(seed=5, kinds=("backhand_short",), power_cut=False,
                                 sensor=SensorModel(field_uT=48.0, mag_hard_iron_sigma_uT=0)))
    sm = res.samples
    b = np.linalg.norm(sm.mag_T, axis=1) * 1e6
    assert np.median(b) == pytest.approx(48.0, rel=0.03)
    # inclination: vertical component while held level (first second)
    first = sm.t_us < sm.t_us[0] + 1_000_000
    bz = sm.mag_T[first, 2] * 1e6
    assert np.median(bz) == pytest.approx(-48.0 * math.sin(math.radians(60)), rel=0.1)
    assert MAG_LSB_T_13[2] > MAG_LSB_T_13[0]


def test_mounting_offset_gives_centripetal_acceleration():
    r = 0.03
    sensor = SensorModel(offset_m=(r, 0.0, 0.0), noise_scale=0.0)
    res = synthesize(SynthConfig(seed=6, kinds=("backhand_short",), sensor=sensor,
                                 power_cut=False, drop_per_min=0))
    f = res.truth["flights"][0]
    sm = res.samples
    t = sm.t_us * 1e-6
    m = _in(t, f["release_t_s"] + 0.1, f["catch_t_s"] - 0.1)
    expected = -(f["spin_mean_rad_s"] ** 2) * r
    assert np.mean(sm.true_acc_mps2[m, 0]) == pytest.approx(expected, rel=0.15)
    centred = synthesize(SynthConfig(seed=6, kinds=("backhand_short",), power_cut=False,
                                     sensor=replace(sensor, offset_m=(0.0, 0.0, 0.0)),
                                     drop_per_min=0))
    assert abs(np.mean(centred.samples.true_acc_mps2[m, 0])) < 0.3 * abs(expected)


def test_mount_flips_sensor_axes(tmp_path):
    base = SynthConfig(seed=8, kinds=("forehand",), power_cut=False, drop_per_min=0,
                       sensor=SensorModel(noise_scale=0.0, offset_m=(0.0, 0.0, 0.0)))
    a = synthesize(base).samples
    flipped = replace(base, sensor=replace(base.sensor, mount_axes=("+x", "-y", "-z")))
    b = synthesize(flipped).samples
    assert np.array_equal(a.gyro_counts[:, 0], b.gyro_counts[:, 0])
    unclipped = np.abs(a.gyro_counts[:, 2]) < GYRO_RAW[1] - 1
    assert np.array_equal(a.gyro_counts[unclipped, 2], -b.gyro_counts[unclipped, 2])
    path = tmp_path / "flip.txt"
    write(replace(synthesize(flipped)), path, writer="python")
    s = read_card(path).sessions[0]
    assert s.mount == {"x": "+x", "y": "-y", "z": "-z"}


def test_same_seed_same_card(tmp_path):
    cfg = SynthConfig(seed=21, kinds=("slow", "hammer"))
    write(synthesize(cfg), tmp_path / "a.txt", writer="python")
    write(synthesize(cfg), tmp_path / "b.txt", writer="python")
    assert (tmp_path / "a.txt").read_bytes() == (tmp_path / "b.txt").read_bytes()
    write(synthesize(replace(cfg, seed=22)), tmp_path / "c.txt", writer="python")
    assert (tmp_path / "a.txt").read_bytes() != (tmp_path / "c.txt").read_bytes()


def test_spin_range_is_honoured():
    res = synthesize(SynthConfig(seed=9, n_throws=4, spin_range=(60.0, 70.0), power_cut=False))
    for f in res.truth["flights"]:
        assert 60.0 <= abs(f["release"]["spin_rad_s"]) <= 70.0


def test_cli_writes_card_and_truth(tmp_path, capsys):
    out = tmp_path / "s.txt"
    rc = main(["synth", "-o", str(out), "--kinds", "slow,backhand_long", "--seed", "2",
               "--writer", "python", "--rate", "50", "--json"])
    assert rc == 0
    doc = json.loads(capsys.readouterr().out)
    assert doc["flights"] == 2 and doc["writer"] == "python"
    truth = json.loads((tmp_path / "s.truth.json").read_text())
    assert len(truth["flights"]) == 2
    s = read_card(out).sessions[0]
    assert s.nominal_rate_hz == 50.0
    assert np.median(np.diff(s.t_us)) == pytest.approx(20_000, abs=200)


@pytest.mark.parametrize("argv", [
    ["--spin-range", "50"], ["--spin-range", "9,3"], ["--rate", "0"], ["--kinds", "frisbee"],
    ["--mount", "+x,+x,+z"], ["--mount", "+x,+y,-z"], ["--offset", "1,2"],
])
def test_cli_usage_errors(tmp_path, argv, capsys):
    rc = main(["synth", "-o", str(tmp_path / "x.txt"), *argv])
    assert rc == 2
    assert "error" in capsys.readouterr().err
    assert not (tmp_path / "x.txt").exists()


def test_cli_unwritable_output(tmp_path, capsys):
    rc = main(["synth", "-o", str(tmp_path / "no" / "dir" / "x.txt"), "--kinds", "slow",
               "--writer", "python"])
    assert rc == 1
    assert "cannot write" in capsys.readouterr().err


def test_bundled_example_card_matches_its_truth():
    from pathlib import Path
    root = Path(__file__).resolve().parents[2]
    card_path = root / "examples" / "card.txt"
    truth = json.loads((root / "examples" / "card.truth.json").read_text())
    assert card_path.stat().st_size < 2_000_000
    c = read_card(card_path)
    assert len(c.sessions) == 1
    warnings = [i for i in c.issues if i.severity != "info"]      # info: recorded drops
    assert [i.severity for i in warnings] == ["warning"]          # the power cut only
    assert "truncated" in warnings[0].message
    lost = sum(int(e.fields["count"]) for e in c.sessions[0].events
               if e.name == "lost")
    assert lost == len([x for x in truth["session"]["lost_seq"] if x < c.sessions[0].seq[-1]])
    kinds = [f["kind"] for f in truth["flights"]]
    assert len(kinds) == 12
    assert set(kinds) == {"backhand_long", "backhand_short", "forehand", "hammer", "slow"}
    assert truth["writer"] == "native"
    s = c.sessions[0]
    t = s.t_us * 1e-6
    gz = s.raw["gz"] * s.scale["gz"]
    for f in truth["flights"]:
        m = _in(t, f["release_t_s"] + 0.1, f["catch_t_s"] - 0.1)
        assert np.median(np.abs(gz[m])) > 0.8 * min(abs(f["spin_release_rad_s"]), 40.0)
        held = _in(t, f["catch_t_s"] + 1.5, f["catch_t_s"] + 2.0)
        assert np.max(np.abs(gz[held])) < 5.0
    slow = [f for f in truth["flights"] if f["kind"] == "slow"]
    assert not slow[0]["saturated"]


def test_ingest_recovers_the_example_truth():
    """End to end: ingestion finds every flight of the bundled card at the true
    times and measures the spin the truth file gives (issue 5 and 7 targets)."""
    from pathlib import Path

    from host.ingest import ingest
    root = Path(__file__).resolve().parents[2]
    truth = json.loads((root / "examples" / "card.truth.json").read_text())
    with np.errstate(all="ignore"):
        res = ingest(str(root / "examples" / "card.txt"))
    assert len(res.flights) == len(truth["flights"])
    rate = truth["generator"]["rate_hz"]
    errs = []
    for mf, tf in zip(res.flights, truth["flights"], strict=True):
        fr = mf.release
        assert abs(fr.release_s - tf["release_t_s"]) * rate <= 2.0
        assert abs(fr.catch_s - tf["catch_t_s"]) * rate <= 2.0
        errs.append(abs(fr.spin.spin_rad_s - tf["spin_mean_rad_s"]) / abs(tf["spin_mean_rad_s"]))
    assert max(errs) < 0.02
    assert np.median(errs) < 0.005


def test_left_hand_mirrors_spin_and_roll():
    right = synthesize(SynthConfig(seed=12, kinds=("backhand_short", "forehand"), power_cut=False))
    left = synthesize(SynthConfig(seed=12, kinds=("backhand_short", "forehand"), hand="left",
                                  power_cut=False))
    for r, lf in zip(right.truth["flights"], left.truth["flights"], strict=True):
        assert lf["release"]["spin_rad_s"] == pytest.approx(-r["release"]["spin_rad_s"])
        assert lf["release"]["roll_rad"] == pytest.approx(-r["release"]["roll_rad"])
    assert left.truth["session"]["hand"] == "left"
    assert left.truth["flights"][0]["spin_release_rad_s"] > 0     # left backhand: + spin


def test_gyro_clipping_below_full_scale_and_a_wider_inertia_ratio():
    # a gyro that stops at 1990 dps (positive) while the raw limit is 2000 dps: the card
    # holds counts below 32767, unflagged, and the truth counts the samples at 1990
    from host.synth import SensorModel, SynthConfig, synthesize
    sensor = SensorModel(gyro_clip_dps=(-2300.0, 1990.0))
    res = synthesize(SynthConfig(seed=5, kinds=("forehand",), sensor=sensor, inertia_ratio=2.02,
                                 power_cut=False))
    gz = res.samples.gyro_counts[:, 2]
    top = round(1990.0 / 0.07)
    assert gz.max() <= top and gz.max() >= top - 1
    assert gz.max() < 32767
    f = res.truth["flights"][0]
    assert f["saturated"] and f["gz_clip_fraction"] > 0.5
    assert res.truth["generator"]["inertia_ratio"] == 2.02


def test_flights_use_the_simulators_default_disc_and_disc_selects_another():
    from host.sim.discs import DEFAULT_DISC
    cfg = SynthConfig(seed=12, kinds=("backhand_long",), power_cut=False)
    tunnel = synthesize(cfg)
    hummel = synthesize(replace(cfg, disc="ultrastar-hummel"))
    assert tunnel.truth["disc"] == DEFAULT_DISC == "ultrastar-potts-crowther"
    assert tunnel.truth["generator"]["disc"] == DEFAULT_DISC
    assert hummel.truth["disc"] == "ultrastar-hummel"
    ft, fh = tunnel.truth["flights"][0], hummel.truth["flights"][0]
    assert ft["release"] == fh["release"]            # the same throw, another disc
    # the wind-tunnel tables carry a long backhand further and longer than Hummel's laws
    assert ft["extra"]["distance_m"] > fh["extra"]["distance_m"] + 5.0
    assert ft["duration_s"] > fh["duration_s"] + 0.5


def test_cli_unknown_disc_is_bad_input(tmp_path, capsys):
    rc = main(["synth", "-o", str(tmp_path / "x.txt"), "--disc", "no-such-disc"])
    assert rc == 1
    err = capsys.readouterr().err
    assert "no-such-disc.json" in err and "no such disc file" in err
    assert not (tmp_path / "x.txt").exists()
