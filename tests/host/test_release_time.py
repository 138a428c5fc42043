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
          disc: str):
    """(recording as ingest has it, truth flights) of a session with stretched swings."""
    cfg = SynthConfig(seed=seed, kinds=kinds, rate_hz=rate, sensor=sensor.for_rate(rate))
    plan = plan_session(seed, kinds=kinds)
    plan = replace(plan, throws=tuple(replace(th, swing_s=th.swing_s * swing_scale)
                                      for th in plan.throws))
    sess = build_session(plan, gyro_limit_rad_s=cfg.sensor.gyro_clip_rad_s[1],
                         t0_s=cfg.power_up_s, disc=disc)
    rng = np.random.default_rng(seed)
    sched = make_schedule(cfg.power_up_s, sess.t_end_s, rate, rng, jitter_ms=cfg.jitter_ms,
                          drop_per_min=cfg.drop_per_min)
    samples = measure(sess.motion, sched, cfg.sensor, rng)
    text = cw.card_text([card_session(samples, cfg.sensor, rate)])
    rec = read_card(io.BytesIO(text.encode())).sessions[0].to_recording()
    b = gyro_bias(rec)
    if b is not None:
        rec = without_gyro_bias(rec, b)
    return with_plateau_clips(rec), sess.flights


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
    segs = split_flights(rec)
    assert len(segs) == len(truth)
    err = np.array([(s.release_s - tf.release_t_s) * rate
                    for s, tf in zip(segs, truth, strict=True)])
    assert np.all(np.abs(err) <= 2.0), err
    assert float(np.median(np.abs(err))) <= 1.0, err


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
    segs = split_flights(rec)
    assert len(segs) == len(truth)
    err = np.array([(s.release_s - tf.release_t_s) * rate
                    for s, tf in zip(segs, truth, strict=True)])
    assert np.all(np.abs(err) <= 2.0), err
    assert float(np.median(np.abs(err))) <= 1.0, err
