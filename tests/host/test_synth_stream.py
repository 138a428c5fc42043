"""The synthesiser streams a session (throw by throw, chunks of ticks) and gives
the bytes the whole-session arrays give: the joiner, the sensor read in chunks,
the streaming card writers and their failure paths."""

from __future__ import annotations

import itertools
import json
import os
from dataclasses import replace

import numpy as np
import pytest

from host.card import read_card
from host.synth import SensorModel, SynthConfig, quat, synthesize, synthesize_card, write
from host.synth.motion import Joiner, Motion, concat, node_derivative
from host.synth.output import WriterError
from host.synth.sensor import SensorStream, make_schedule, measure
from host.synth.session import build_session, plan_session


def _motion(t0: float, n: int, rng) -> Motion:
    t = t0 + np.arange(n) * 1e-3
    q = quat.normalize(rng.normal(size=(n, 4)))     # signs all over the place
    return Motion(t, q, rng.normal(size=(n, 3)), rng.normal(size=(n, 3)))


def test_joiner_drops_repeated_nodes_and_continues_signs():
    rng = np.random.default_rng(1)
    a = _motion(0.0, 50, rng)
    b = _motion(0.049, 30, rng)         # starts at a's last instant: that node is dropped
    c = _motion(0.2, 20, rng)
    j = Joiner()
    parts = [j.add(p) for p in (a, b, c)]
    assert [len(p.t_s) for p in parts] == [50, 29, 20]
    raw = np.concatenate([a.quat_wxyz, b.quat_wxyz[1:], c.quat_wxyz])
    joined = np.concatenate([p.quat_wxyz for p in parts])
    assert np.array_equal(joined, quat.continuous(raw))      # one sign chain over all parts
    assert np.all(np.sum(joined[1:] * joined[:-1], axis=-1) >= 0)
    assert np.array_equal(concat([a, b, c]).quat_wxyz, joined)


@pytest.mark.parametrize("mag", [True, False])
def test_sensor_read_in_chunks_equals_one_read(mag):
    sess = build_session(plan_session(5, kinds=("forehand",)), t0_s=1.2)
    # at 400 Hz the magnetometer (220 Hz) is read twice per output, and so is the gyro
    # at 200 Hz: chunk boundaries fall between two reads of one output
    model = replace(SensorModel(mag_present=mag), gyro_clip_dps=(-1990.0, 2300.0),
                    gyro_odr_hz=None if mag else 200.0).for_rate(400)
    m = sess.motion
    sched = make_schedule(1.2, sess.t_end_s, 400, np.random.default_rng(3), jitter_ms=0.3,
                          drop_per_min=30)
    rng_whole, rng_chunks = np.random.default_rng(9), np.random.default_rng(9)
    whole = measure(m, sched, model, rng_whole)
    stream = SensorStream(sched, model, rng_chunks)
    # after the set-up both generators stand where one read leaves them
    assert rng_whole.bit_generator.state == rng_chunks.bit_generator.state
    cuts = sorted({0, 1, 2, 7, *range(100, len(sched.t_us), 37), len(sched.t_us)})
    span = (float(m.t_s[0]), float(m.t_s[-1]))
    steps = np.diff(m.t_s)
    assert np.any(steps != steps[0])        # a session's grid is not uniform
    for a, b in itertools.pairwise(cuts):
        # only the nodes around these ticks' reads (and 3 more each side)
        t = sched.t_s[a:b]
        lo = max(0, int(np.searchsorted(m.t_s, t[0] - stream.read_lag_s)) - 3)
        hi = min(len(m.t_s), int(np.searchsorted(m.t_s, t[-1])) + 3)
        window = Motion(m.t_s[lo:hi], m.quat_wxyz[lo:hi], m.omega_body_rad_s[lo:hi],
                        m.acc_world_mps2[lo:hi])
        part = stream.read(window, a, b, span, uniform=False)
        for name in ("acc_counts", "gyro_counts", "mag_counts", "true_gyro_rad_s",
                     "true_acc_mps2", "t_us", "lost"):
            w, p = getattr(whole, name), getattr(part, name)
            assert (w is None) == (p is None) == (name == "mag_counts" and not mag)
            if w is not None:
                assert np.array_equal(w[a:b], p), (name, a, b)


def _cards_equal(tmp_path, cfg, writer):
    streamed = synthesize_card(cfg, tmp_path / "s.txt", writer=writer)
    write(synthesize(cfg), tmp_path / "w.txt", writer=writer)
    assert (tmp_path / "s.txt").read_bytes() == (tmp_path / "w.txt").read_bytes()
    ts = json.loads((tmp_path / "s.truth.json").read_text())
    tw = json.loads((tmp_path / "w.truth.json").read_text())
    assert ts.pop("card") == "s.txt" and tw.pop("card") == "w.txt"
    assert ts == tw
    assert json.loads(json.dumps(streamed.truth)) == {**ts, "card": "s.txt"}
    assert streamed.writer == writer
    return tmp_path / "s.txt"


@pytest.mark.parametrize("cfg", [
    SynthConfig(seed=31, kinds=("slow", "forehand", "backhand_short"), drop_per_min=20.0),
    SynthConfig(seed=32, kinds=("hammer",), power_cut=False, rate_hz=25, drop_per_min=60.0),
    SynthConfig(seed=33, n_throws=2, rate_hz=100, hand="left",
                sensor=SensorModel(mag_present=False, mount_axes=("-x", "-y", "+z"))),
    SynthConfig(seed=34, n_throws=0),
])
def test_streamed_python_card_equals_whole_session_card(tmp_path, cfg):
    card = _cards_equal(tmp_path, cfg, "python")
    c = read_card(card)
    assert len(c.sessions) == 1 and c.sessions[0].seq.size > 100


def test_failed_native_recorder_leaves_no_card_and_auto_falls_back(tmp_path, monkeypatch):
    fake = tmp_path / "fake_recorder"
    fake.write_text("#!/bin/sh\necho 'fake recorder: no card today' >&2\nexit 3\n")
    fake.chmod(0o755)
    monkeypatch.setenv("DFR_NATIVE_RECORDER", str(fake))
    cfg = SynthConfig(seed=35, kinds=("slow",))
    out = tmp_path / "out"
    out.mkdir()
    with pytest.raises(WriterError, match="no card today"):
        synthesize_card(cfg, out / "card.txt", writer="native")
    assert os.listdir(out) == []            # nothing under the final name, no temporary left
    res = synthesize_card(cfg, out / "card.txt", writer="auto")
    assert res.writer == "python"
    write(synthesize(cfg), tmp_path / "python.txt", writer="python")
    assert (out / "card.txt").read_bytes() == (tmp_path / "python.txt").read_bytes()
    assert sorted(os.listdir(out)) == ["card.truth.json", "card.txt"]


@pytest.mark.parametrize("uniform", [True, False])
def test_node_derivative_is_np_gradient_and_a_stretch_gives_the_whole_inside(uniform):
    rng = np.random.default_rng(4)
    t = np.arange(300) * 2.0**-10 if uniform else np.cumsum(rng.uniform(0.5e-3, 1.5e-3, 300))
    y = rng.normal(size=(300, 3))
    whole = np.gradient(y, t, axis=0)
    assert np.array_equal(node_derivative(y, t, uniform), whole)
    part = node_derivative(y[40:90], t[40:90], uniform)
    assert np.array_equal(part[1:-1], whole[41:89])
