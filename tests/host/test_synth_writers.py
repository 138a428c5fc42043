"""The native recorder and the Python card writer give identical cards from the
same synthetic samples. The test builds the native recorder with g++ when it
is not built (never skipped)."""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import pytest

from host.card import read_card
from host.synth import SensorModel, SynthConfig, synthesize, synthesize_card, write
from host.synth.output import native_recorder, write_native, write_python

# every test here uses the `recorder` fixture: conftest.py marks them e2e


@pytest.fixture(scope="module")
def recorder():
    return native_recorder(build=True)


def _both(tmp_path, res, recorder, cut=True):
    n, p = tmp_path / "native.txt", tmp_path / "python.txt"
    cut_us = res.power_cut_at_us if cut else None
    write_native(n, res.samples, res.config.sensor, res.config.rate_hz, cut_us, binary=recorder)
    write_python(p, res.samples, res.config.sensor, res.config.rate_hz, cut_us)
    return n.read_bytes(), p.read_bytes()


@pytest.mark.parametrize("rate", [25, 40, 100])
def test_identical_cards_clean_end(tmp_path, recorder, rate):
    res = synthesize(SynthConfig(seed=30 + rate, kinds=("backhand_long", "slow"), rate_hz=rate,
                                 drop_per_min=0, power_cut=False))
    a, b = _both(tmp_path, res, recorder, cut=False)
    assert len(a) > 10_000
    assert a == b
    s = read_card(tmp_path / "native.txt").sessions[0]
    assert [e.name for e in s.events] == ["stop"]


def test_identical_cards_after_power_cut(tmp_path, recorder):
    res = synthesize(SynthConfig(seed=41, kinds=("forehand",), drop_per_min=0))
    a, b = _both(tmp_path, res, recorder)
    assert a == b
    c = read_card(tmp_path / "native.txt")
    assert any("truncated" in i.message for i in c.issues)


def test_identical_without_magnetometer_and_flipped_mount(tmp_path, recorder):
    sensor = replace(SensorModel(), mag_present=False, mount_axes=("-x", "-y", "+z"),
                     offset_m=(0.01, -0.02, 0.0))
    res = synthesize(SynthConfig(seed=42, kinds=("slow",), sensor=sensor, drop_per_min=0,
                                 power_cut=False))
    a, b = _both(tmp_path, res, recorder, cut=False)
    assert a == b
    s = read_card(tmp_path / "native.txt").sessions[0]
    assert "mx" not in s.columns
    assert s.mount == {"x": "-x", "y": "-y", "z": "+z"}


@pytest.mark.usefixtures("recorder")     # built before write() looks for it
def test_synth_write_uses_native_recorder(tmp_path):
    res = synthesize(SynthConfig(seed=43, kinds=("slow",), drop_per_min=0))
    info = write(res, tmp_path / "card.txt", writer="native")
    assert info["writer"] == "native"
    assert read_card(tmp_path / "card.txt").sessions[0].seq.size > 100


def test_identical_cards_with_dropped_samples(tmp_path, recorder):
    res = synthesize(SynthConfig(seed=44, kinds=("slow", "forehand"), drop_per_min=12.0,
                                 power_cut=False))
    assert res.samples.lost.sum() >= 5
    a, b = _both(tmp_path, res, recorder, cut=False)
    assert a == b
    s = read_card(tmp_path / "native.txt").sessions[0]
    lost = [e for e in s.events if e.name == "lost"]
    assert sum(int(e.fields["count"]) for e in lost) == int(res.samples.lost.sum())


@pytest.mark.usefixtures("recorder")
@pytest.mark.parametrize("cfg", [
    SynthConfig(seed=45, kinds=("forehand", "slow"), drop_per_min=20.0),    # power cut
    SynthConfig(seed=46, kinds=("backhand_short",), rate_hz=100, power_cut=False,
                sensor=SensorModel(mag_present=False)),
])
def test_streamed_native_card_equals_whole_session_card(tmp_path, cfg):
    res = synthesize_card(cfg, tmp_path / "streamed.txt", writer="native")
    assert res.writer == "native"
    write(synthesize(cfg), tmp_path / "whole.txt", writer="native")
    assert (tmp_path / "streamed.txt").read_bytes() == (tmp_path / "whole.txt").read_bytes()


@pytest.mark.usefixtures("recorder")
def test_example_card_regenerates_byte_for_byte(tmp_path):
    """tools/make_example_card.sh's command (seed 2015, native writer) gives the
    bundled card and truth file exactly."""
    root = Path(__file__).resolve().parents[2]
    synthesize_card(SynthConfig(seed=2015), tmp_path / "card.txt", writer="native")
    assert (tmp_path / "card.txt").read_bytes() == (root / "examples" / "card.txt").read_bytes()
    assert (tmp_path / "card.truth.json").read_bytes() == \
        (root / "examples" / "card.truth.json").read_bytes()
