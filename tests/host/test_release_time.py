"""The release time at 25-400 Hz: the throw impulse's end within two samples.

Synthetic sessions whose swing (the hand's force taper) is half as long again as
its kind's: at 200 and 400 Hz the taper spans tens of samples, where following
the impulse's falling edge alone stopped up to 28 samples early
(tools/bench/bench_release.py).
"""

from __future__ import annotations

import io
from dataclasses import replace

import numpy as np
import pytest

from host import cardwrite as cw
from host.card import read_card
from host.flight.clip import with_plateau_clips
from host.flight.release import gyro_bias, without_gyro_bias
from host.flight.split import split_flights
from host.synth import SensorModel
from host.synth.generate import SynthConfig
from host.synth.output import card_session
from host.synth.sensor import make_schedule, measure
from host.synth.session import build_session, plan_session


def _card(rate: float, seed: int, kinds: tuple[str, ...], swing_scale: float, sensor,
          disc: str, rng_seed: int | None = None):
    """(recording as ingest has it, truth flights) of a session with stretched swings;
    ``rng_seed`` seeds the sample schedule and the sensor noise (default ``seed``;
    tools/bench/bench_release.py uses seed * 1000003 + 17)."""
    cfg = SynthConfig(seed=seed, kinds=kinds, rate_hz=rate, sensor=sensor.for_rate(rate))
    plan = plan_session(seed, kinds=kinds)
    plan = replace(plan, throws=tuple(replace(th, swing_s=th.swing_s * swing_scale)
                                      for th in plan.throws))
    sess = build_session(plan, gyro_limit_rad_s=cfg.sensor.gyro_clip_rad_s[1],
                         t0_s=cfg.power_up_s, disc=disc)
    rng = np.random.default_rng(seed if rng_seed is None else rng_seed)
    sched = make_schedule(cfg.power_up_s, sess.t_end_s, rate, rng, jitter_ms=cfg.jitter_ms,
                          drop_per_min=cfg.drop_per_min)
    samples = measure(sess.motion, sched, cfg.sensor, rng)
    text = cw.card_text([card_session(samples, cfg.sensor, rate)])
    rec = read_card(io.BytesIO(text.encode())).sessions[0].to_recording()
    b = gyro_bias(rec)
    if b is not None:
        rec = without_gyro_bias(rec, b)
    return with_plateau_clips(rec), sess.flights


def _assert_releases_within_two_samples(rec, truth, rate: float) -> None:
    """Every flight split, each release within 2 samples of the truth, median within 1."""
    segs = split_flights(rec)
    assert len(segs) == len(truth)
    err = np.array([(s.release_s - tf.release_t_s) * rate
                    for s, tf in zip(segs, truth, strict=True)])
    assert np.all(np.abs(err) <= 2.0), err
    assert float(np.median(np.abs(err))) <= 1.0, err


# the wind-tunnel disc (the synthesiser's default) has the larger and faster-changing
# air force just after the release; the walk was first measured on Hummel's
@pytest.mark.parametrize("disc", ["ultrastar-potts-crowther", "ultrastar-hummel"])
@pytest.mark.parametrize(("rate", "seed", "clip"), [
    (400.0, 11, None),
    (400.0, 12, (-1907.0, 2300.0)),      # clips below full scale at one sign, unflagged
    (200.0, 13, None),
    (100.0, 14, (-1960.0, 1960.0)),
])
def test_release_within_two_samples_when_the_taper_spans_many(rate, seed, clip, disc):
    sensor = replace(SensorModel(), offset_m=(0.012, -0.02, 0.006), gyro_clip_dps=clip)
    rec, truth = _card(rate, seed, ("slow", "backhand_long", "forehand"), 1.5, sensor, disc)
    _assert_releases_within_two_samples(rec, truth, rate)


_KINDS = ("backhand_long", "forehand", "backhand_short", "slow", "hammer")


# two draws of tools/bench/bench_release.py whose releases the edge rule and the walk
# missed by more than two samples: at 25 Hz the edge rule followed the lift's relaxation
# after the release (3.95 samples late; the walk was not used below 35 Hz); at 40 Hz the
# edge rule was 1.5 samples early and the walk took its reference from the hand (2.08 early)
@pytest.mark.parametrize(("rate", "seed", "disc", "swing", "offset", "clip"), [
    (25.0, 10029, "ultrastar-potts-crowther", 1.48, (-0.0115, 0.0114, 0.003), (-1908.0, 2300.0)),
    (40.0, 3635, "ultrastar-potts-crowther", 1.46, (-0.0186, -0.0169, -0.0026), None),
])
def test_release_within_two_samples_at_low_rates(rate, seed, disc, swing, offset, clip):
    sensor = replace(SensorModel(), offset_m=offset, gyro_clip_dps=clip)
    kinds = tuple(_KINDS[(seed + i) % len(_KINDS)] for i in range(4))
    rec, truth = _card(rate, seed, kinds, swing, sensor, disc)
    _assert_releases_within_two_samples(rec, truth, rate)


# four throws of tools/bench/bench_release.py (the same cards: its noise seed) that the walk
# missed by more than two samples: with a wobble of 3.9 rad/s at release (wind-tunnel
# disc) the model missed the first flight samples by 0.7-2.7 m/s^2, above 8 x its scales
# (25 Hz: hammer +2.38, 40 Hz: forehand +3.72); three samples dropped 2.4 samples after
# the release (Hummel, 40 Hz: hammer +4.42); misses of 6.2 m/s^2 13 samples into the
# flight at 100 Hz (Hummel: backhand_long +12.94)
@pytest.mark.parametrize(("rate", "seed", "disc", "swing", "offset", "clip"), [
    (25.0, 10318, "ultrastar-potts-crowther", 1.55005826020456,
     (0.002389417508510115, -0.0029269445398603143, 0.00952422785858756), None),
    (40.0, 6610, "ultrastar-potts-crowther", 1.3046613131127032,
     (0.011575290030620626, 0.006554805394577281, -0.004190672059365752), None),
    (40.0, 5063, "ultrastar-hummel", 0.7162587054703254,
     (-0.014660242342055806, 0.02481133579478709, 0.0017715358810127483),
     (-1964.583102197929, 2300.0)),
    (100.0, 50610, "ultrastar-hummel", 0.773198159606565,
     (0.014352535313042472, -0.015936309300089282, -0.0011331404429422414),
     (-1955.6253817627662, 2300.0)),
])
def test_release_within_two_samples_after_a_wobbling_release_or_a_gap(rate, seed, disc, swing,
                                                                     offset, clip):
    sensor = replace(SensorModel(), offset_m=offset, gyro_clip_dps=clip)
    kinds = tuple(_KINDS[(seed + i) % len(_KINDS)] for i in range(4))
    rec, truth = _card(rate, seed, kinds, swing, sensor, disc, rng_seed=seed * 1000003 + 17)
    _assert_releases_within_two_samples(rec, truth, rate)
