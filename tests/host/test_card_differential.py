"""Differential test of the card reader's bulk sample parsers: the compiled parser
(``host.card._fast.parse_c``, with the compiled line scan), the numpy fast path
(``host.card._fast.parse_samples``) and the careful reference
(``host.card._fast.parse_bulk``), read_card's ``parser=`` argument, on the example
card, synthetic LF and CRLF cards, mutated cards of tools/bench/fuzz_cards.py and a
mapped file read in blocks: the same Card, field by field (sessions, every array,
issues, stats), and the same line table from both line scans.

The compiled parser's tests fail (never skip) when ``CI`` is set and
``host.card._cparse`` is not importable: CI installs with a C compiler."""

from __future__ import annotations

import dataclasses
import io
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from host.card import CardError, _fast, _lines, read_card
from host.card._fast import parse_bulk, parse_c, parse_samples

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT / "tools" / "bench"))

import fuzz_cards  # noqa: E402


def need_cparse() -> None:
    """Fail under CI, skip (with the reason shown) elsewhere, when the extension is absent."""
    if _fast._cparse is not None:
        return
    why = ("host.card._cparse is not built (no C compiler when `pip install -e .` ran; "
           "rebuild: `python setup.py build_ext --inplace`)")
    if os.environ.get("CI"):
        pytest.fail(why + ": CI installs with a compiler, so this is a failure")
    pytest.skip(why)


@pytest.fixture
def c_parser():
    need_cparse()
    return parse_c


def assert_same_scan(data: bytes) -> None:
    """The compiled line scan gives the numpy scan's table, line by line."""
    d = np.frombuffer(data, dtype=np.uint8)
    a, b = _lines.scan(d, compiled=True), _lines.scan(d)
    assert a.nlines == b.nlines and a.last_has_nl == b.last_has_nl
    for f in ("starts", "body_end", "kind"):
        x, y = getattr(a, f), getattr(b, f)
        assert x.dtype == y.dtype and np.array_equal(x, y), f


def _read(data: bytes, parser, name: str = "diff.txt"):
    buf = io.BytesIO(data)
    buf.name = name
    try:
        return read_card(buf, parser=parser)
    except CardError as exc:
        return str(exc)


def _same_value(a, b) -> bool:
    if isinstance(a, np.ndarray):
        return isinstance(b, np.ndarray) and a.dtype == b.dtype and np.array_equal(a, b)
    if isinstance(a, dict):
        return a.keys() == b.keys() and all(_same_value(a[k], b[k]) for k in a)
    return bool(a == b)


def assert_same_card(a, b) -> None:
    if isinstance(a, str) or isinstance(b, str):
        assert a == b
        return
    assert a.issues == b.issues
    assert a.stats == b.stats
    assert len(a.sessions) == len(b.sessions)
    for sa, sb in zip(a.sessions, b.sessions, strict=True):
        for f in dataclasses.fields(sa):
            assert _same_value(getattr(sa, f.name), getattr(sb, f.name)), f.name


def _example_and_synthetic() -> list[bytes]:
    from host.card import writer as cw
    data = (ROOT / "examples" / "card.txt").read_bytes()
    rng = np.random.default_rng(5)
    raw = rng.integers(-32768, 32767, size=(3000, 9))
    raw[:, :3] = rng.integers(-2048, 2047, size=(3000, 3))
    s = cw.CardSession(t_us=10**6 + 2500 * np.arange(3000), raw=raw)
    text = cw.card_text([s, s]).encode()
    return [data, text, text.replace(b"\n", b"\r\n")]


def test_example_and_synthetic_cards_read_the_same_with_both_parsers():
    for d in _example_and_synthetic():
        assert_same_card(_read(d, parse_samples), _read(d, parse_bulk))


def test_example_and_synthetic_cards_read_the_same_with_the_c_parser(c_parser):
    for d in _example_and_synthetic():
        card = _read(d, c_parser)
        assert not isinstance(card, str) and card.stats.samples > 0
        assert_same_card(card, _read(d, parse_samples))
        assert_same_card(card, _read(d, parse_bulk))
        assert_same_scan(d)


def test_read_card_uses_the_c_parser_where_it_is_built():
    need_cparse()
    assert _fast.DEFAULT_PARSER is parse_c
    assert read_card.__kwdefaults__["parser"] is parse_c


@pytest.mark.parametrize("first", range(0, 400, 100))
def test_mutated_cards_read_the_same_with_both_parsers(first):
    for k in range(first, first + 100):
        data = fuzz_cards.make_card(424242, k)
        assert_same_card(_read(data, parse_samples), _read(data, parse_bulk))


@pytest.mark.parametrize("first", range(0, 600, 150))
def test_mutated_cards_read_the_same_with_the_c_parser(first, c_parser):
    """600 mutated cards (other seeds than the test above): C = numpy = careful, and
    both line scans give the same table."""
    for k in range(first, first + 150):
        data = fuzz_cards.make_card(777, k)
        card = _read(data, c_parser)
        assert_same_card(card, _read(data, parse_samples))
        assert_same_card(card, _read(data, parse_bulk))
        assert_same_scan(data)


def test_mapped_file_read_in_blocks_with_pages_dropped_reads_like_a_stream(tmp_path,
                                                                          monkeypatch):
    """A card of 1 MB or more is mapped, parsed a block of lines at a time and its pages
    dropped behind each pass: the same Card as the same bytes read from a stream."""
    from host.card import reader
    from host.card import writer as cw
    monkeypatch.setattr(reader, "_PARSE_BLOCK_LINES", 997)
    rng = np.random.default_rng(8)
    n = 24_000
    raw = rng.integers(-2048, 2047, size=(n, 9))
    seq = np.arange(n)
    seq[12_000:] += 4
    s = cw.CardSession(t_us=10**6 + 2500 * np.arange(n), raw=raw, seq=seq,
                       events=((12_000, "lost", {"count": 4, "from_seq": 12_000,
                                                 "reason": "card"}),))
    lines = cw.card_text([s]).encode().splitlines(keepends=True)
    for k in (40, 5000, 5001, 19_999):          # damage: the careful path inside blocks
        lines[k] = lines[k][:5] + b"x" + lines[k][6:]
    lines[7000] = lines[7000].replace(b",", b",+", 1)
    data = b"".join(lines)
    assert len(data) >= reader._MAP_BYTES
    path = tmp_path / "BIG.TXT"
    path.write_bytes(data)
    mapped = read_card(path)
    assert reader._releaser(reader._read_bytes(path)[0]) is not None   # it was mapped
    assert_same_card(mapped, _read(data, parse_samples, str(path)))
    assert_same_card(mapped, _read(data, parse_bulk, str(path)))
    assert mapped.stats.samples == n - 5
    if _fast._cparse is not None or os.environ.get("CI"):
        need_cparse()
        assert_same_card(read_card(path, parser=parse_c), mapped)
        assert_same_card(read_card(path, parser=parse_samples), mapped)
        assert_same_card(_read(data, parse_c, str(path)), mapped)


def test_without_the_extension_the_reader_falls_back_to_numpy():
    """With host.card._cparse not importable the reader's default is parse_samples and
    the card is the same."""
    code = (
        "import sys; sys.modules['host.card._cparse'] = None\n"
        "from host.card import _fast, read_card\n"
        "c = read_card('examples/card.txt')\n"
        "print(_fast.DEFAULT_PARSER.__name__, c.stats.samples, len(c.issues))\n")
    out = subprocess.run([sys.executable, "-c", code], cwd=ROOT, capture_output=True,
                         text=True, check=True).stdout.split()
    card = read_card(ROOT / "examples" / "card.txt")
    assert out == ["parse_samples", str(card.stats.samples), str(len(card.issues))]
