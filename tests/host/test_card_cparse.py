"""The compiled card parser (host.card._cparse) on its own: which sample lines it reads
and what it refuses (those go to the careful path), the values it writes, its line scan
against the numpy one on random bytes.

Without the extension these tests fail under CI (``CI`` set: CI installs with a C
compiler) and are skipped, with the reason shown, elsewhere.
"""

from __future__ import annotations

import re

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from test_card_differential import _read, assert_same_card, assert_same_scan, need_cparse

from host.card import _fast, _lines
from host.card.format import line_checksum


@pytest.fixture(autouse=True)
def _built():
    need_cparse()


def frame(body: bytes, *, lower: bool = False) -> bytes:
    hh = f"{line_checksum(body):02X}".encode()
    return body + b"*" + (hh.lower() if lower else hh)


def parse(lines: list[bytes], ncol: int = 3, eol: bytes = b"\n"):
    """(values per column, bad) of the C parser over these sample lines (framed or not),
    located by the compiled scan; the first two columns int64, the rest int32."""
    data = np.frombuffer(eol.join(lines) + eol, dtype=np.uint8)
    table = _lines.scan(data, compiled=True)
    idx = np.arange(table.nlines)
    outs = [np.zeros(idx.size, np.int64), np.zeros(idx.size, np.int64)]
    outs += [np.zeros(idx.size, np.int32) for _ in range(ncol - 2)]
    bad = np.zeros(idx.size, dtype=bool)
    nbad = _fast._cparse.parse(data, table.starts, table.body_end, idx, ncol, outs, bad)
    assert nbad == int(bad.sum())
    return [o.tolist() for o in outs], bad.tolist()


def test_plain_lines_are_read_exactly():
    cols, bad = parse(
        [frame(b"0,1500000,-7"), frame(b"123456789012345678,-5,0"), frame(b"-0,007,-2147483648")]
    )
    assert bad == [False, False, False]
    assert cols == [[0, 123456789012345678, 0], [1500000, -5, 7], [-7, 0, -2147483648]]


def test_int32_columns_are_clamped_int64_columns_are_not():
    cols, bad = parse(
        [
            frame(b"1,2,2147483648"),
            frame(b"1,2,-2147483649"),
            frame(b"-999999999999999999,999999999999999999,999999999999999999"),
        ]
    )
    assert bad == [False, False, False]
    assert cols[2] == [2**31 - 1, -(2**31), 2**31 - 1]
    assert cols[0][2] == -999999999999999999 and cols[1][2] == 999999999999999999


@pytest.mark.parametrize(
    "body",
    [
        b"1,2,1234567890123456789",  # 19 digits: overlong
        b"1,2,-1234567890123456789",
        b"1,2,-",  # '-' alone
        b"1,-,3",
        b"1,2,+3",  # '+' is not part of the format
        b"1,2, 3",  # blanks
        b"1,2,3 ",
        b"1,,3",  # empty number
        b"1,2,",
        b",1,2",
        b"1,2",  # wrong column count
        b"1,2,3,4",
        b"1,2,3-",  # a minus that does not start a number
        b"1,2,--3",
        b"1,2,3.0",  # any other character
        b"1,2,0x10",
        b"1,2\x00,3",  # NUL byte
    ],
)
def test_unusual_lines_are_left_to_the_careful_path(body):
    cols, bad = parse([frame(b"4,5,6"), frame(body), frame(b"7,8,9")])
    assert bad == [False, True, False]
    assert [c[0] for c in cols] == [4, 5, 6] and [c[2] for c in cols] == [7, 8, 9]


def test_a_line_whose_tail_or_checksum_is_wrong_is_refused():
    good = frame(b"1,2,3")
    wrong_sum = good[:-2] + (b"00" if good[-2:] != b"00" else b"01")
    # the format's checksum is two upper-case hex digits (docs/card-format.md)
    lower = frame(b"1,2,58", lower=True)
    assert lower != frame(b"1,2,58")  # the checksum has a letter in it
    data = np.frombuffer(b"\n".join([good, wrong_sum, lower, b"1,2,3"]) + b"\n", dtype=np.uint8)
    table = _lines.scan(data, compiled=True)
    assert table.kind.tolist() == [_lines.K_SAMPLE] + [_lines.K_DAMAGED] * 3
    # the parser checks the tail itself too, whatever the caller's line table says
    idx = np.arange(4)
    outs = [np.zeros(4, np.int64), np.zeros(4, np.int64), np.zeros(4, np.int32)]
    bad = np.zeros(4, dtype=bool)
    body_end = table.body_end.copy()
    body_end[3] = 5  # "1,2,3" has no "*HH" at all
    assert _fast._cparse.parse(data, table.starts, body_end, idx, 3, outs, bad) == 3
    assert bad.tolist() == [False, True, True, True]


def test_crlf_lines_read_like_lf_lines():
    lines = [frame(b"1,2,3"), frame(b"-4,5,-6"), frame(b"1,2,+3")]
    assert parse(lines, eol=b"\r\n") == parse(lines, eol=b"\n")
    assert parse(lines, eol=b"\r\n")[1] == [False, False, True]


def test_bad_arguments_raise_instead_of_reading_out_of_bounds():
    data = np.frombuffer(frame(b"1,2,3") + b"\n", dtype=np.uint8)
    table = _lines.scan(data, compiled=True)
    outs = [np.zeros(1, np.int64), np.zeros(1, np.int64), np.zeros(1, np.int32)]
    bad = np.zeros(1, dtype=bool)
    c = _fast._cparse
    with pytest.raises(IndexError):
        c.parse(data, table.starts, table.body_end, np.array([1]), 3, outs, bad)
    with pytest.raises(ValueError):
        c.parse(data, table.starts, table.body_end, np.array([0]), 2, outs, bad)
    with pytest.raises(TypeError):
        c.parse(
            data,
            table.starts,
            table.body_end,
            np.array([0]),
            3,
            [outs[0], outs[1], np.zeros(1, np.float64)],
            bad,
        )
    with pytest.raises(ValueError):
        c.parse(data, table.starts, table.body_end, np.array([0, 0]), 3, outs, bad)
    with pytest.raises(ValueError):
        c.scan(
            data,
            0,
            data.size,
            np.zeros(1, np.int32),
            np.zeros(2, np.int32),
            np.zeros(1, np.uint8),
            0,
            1 << 16,
        )
    # a line table too small for the lines: the scan stops and says so
    assert c.scan(
        data,
        0,
        data.size,
        np.zeros(0, np.int32),
        np.zeros(0, np.int32),
        np.zeros(0, np.uint8),
        0,
        1 << 16,
    ) == (0, 0, True, True)


def test_the_compiled_scan_grows_its_table():
    """A card of blank lines (one line per byte, far more than the first guess of a line
    per 32 bytes) and one of long lines: the numpy scan's table."""
    assert_same_scan(b"\n" * 10_000 + frame(b"1,2,3") + b"\n" + b"\r\n" * 5000)
    assert_same_scan((frame(b"1," * 5000 + b"1") + b"\n") * 20)


def test_the_parse_releases_the_gil_and_threads_agree():
    """Two threads parse at once (the GIL is released inside): the same values."""
    import threading

    rng = np.random.default_rng(3)
    rows = rng.integers(-(10**6), 10**6, size=(20_000, 3))
    lines = [frame(",".join(map(str, r)).encode()) for r in rows.tolist()]
    results = []
    threads = [threading.Thread(target=lambda: results.append(parse(lines))) for _ in range(2)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    assert len(results) == 2 and results[0] == results[1]
    assert results[0][0] == [rows[:, j].tolist() for j in range(3)]


_CARD_BYTES = st.lists(
    st.sampled_from(
        [
            b"0",
            b"1",
            b"9",
            b"-",
            b",",
            b"*",
            b"A",
            b"f",
            b"#",
            b"!",
            b"\r",
            b"\n",
            b"\n",
            b"\x00",
            b"\xff",
            b" ",
            b"+",
            b"12345678901234567890",
        ]
    ),
    max_size=200,
).map(b"".join)


@settings(max_examples=300, deadline=None)
@given(_CARD_BYTES)
def test_compiled_scan_equals_numpy_scan_on_random_bytes(data):
    assert_same_scan(data)


@settings(max_examples=200, deadline=None)
@given(
    st.lists(
        st.lists(
            st.one_of(
                st.integers(-(10**19), 10**19).map(lambda v: str(v).encode()),
                st.sampled_from([b"", b"-", b"+1", b" 2", b"0x1", b"--1", b"1-", b"\x00"]),
            ),
            min_size=1,
            max_size=5,
        ).map(b",".join),
        min_size=1,
        max_size=30,
    )
)
def test_c_parser_reads_exactly_the_plain_lines_on_random_sample_lines(bodies):
    """Framed random lines: the C parser reads a line if and only if it is three numbers
    -?[0-9]{1,18} (the per-line path's own rule), with their values (the third clamped
    to int32); the reader gives the same card with it as with the careful parser."""
    cols, bad = parse([frame(b) for b in bodies])
    for k, body in enumerate(bodies):
        parts = body.split(b",")
        plain = len(parts) == 3 and all(re.fullmatch(rb"-?[0-9]{1,18}", p) for p in parts)
        assert bad[k] == (not plain), body
        if plain:
            want = [int(p) for p in parts]
            want[2] = min(max(want[2], -(2**31)), 2**31 - 1)
            assert [c[k] for c in cols] == want
    head = frame(b"#DFR,format=1,session=1") + b"\n" + frame(b"#columns,seq,t_us,ax") + b"\n"
    text = head + b"".join(frame(b) + b"\n" for b in bodies)
    card = _read(text, _fast.parse_c)
    assert_same_card(card, _read(text, _fast.parse_bulk))
    assert_same_card(card, _read(text, _fast.parse_samples))
