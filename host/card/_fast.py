"""Bulk parsers of a session's sample lines (the card reader's second pass).

A parser reads the sample lines ``idx`` (valid checksums) of the line table
(``data`` the card's bytes, ``starts`` / ``body_end`` per line) with ``ncol``
integer columns: it writes column j of line k into ``outs[j][k]`` (int32
outputs are clamped to the int32 range) and returns ``bad`` (n,) bool. Bad lines
(wrong column count, characters other than digits, commas and a leading minus,
empty or overlong numbers) have undefined values and go to the per-line path
of the reader, which says what is wrong with them.

Three parsers with the same contract and the same results; the reader takes one
as its ``parser`` argument (``host.card.read_card(..., parser=...)``):

- :func:`parse_c` (the default when ``host.card._cparse`` is built): the C
  extension checks every line's ``*HH`` tail and XOR checksum and reads its
  numbers in one pass; every other line through the careful parser. With it the
  reader also uses the compiled line scan (``host.card._lines.scan``);
- :func:`parse_samples` (the default without the extension): plain lines by
  digit arithmetic on 8-byte words, every other line through the careful parser;
- :func:`parse_bulk`: the careful parser alone (numpy's C number parser on
  whole chunks, with checks that find the culprits when it refuses one).

:data:`DEFAULT_PARSER` is the first of the first two that is available.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from host.card import _lines

try:                                  # setup.py builds it where there is a C compiler
    from host.card import _cparse
except ImportError:
    _cparse = None  # type: ignore[assignment]

#: (data, starts, body_end, idx, ncol, outs) -> bad
SampleParser = Callable[[np.ndarray, np.ndarray, np.ndarray, np.ndarray, int, list],
                        np.ndarray]


def parse_bulk(data, starts, body_end, idx, ncol, outs):
    """Parse the sample lines ``idx`` (valid checksums) with ``ncol`` integer columns.

    Writes column j of line k into ``outs[j][k]`` (int32 outputs are clamped to
    the int32 range) and returns ``bad`` (n,) bool. Bad lines (wrong column
    count, characters other than digits, commas and a leading minus, empty or
    overlong numbers) have undefined values and go to the per-line path, which
    says what is wrong with them.

    Each chunk of the file is copied once; everything that is not a sample body
    is blanked with spaces, each body's ``*`` becomes a separator, the column
    count of every line is checked from the separator positions, and numpy's C
    parser (``np.fromstring`` with ``sep=","``, which skips whitespace and
    rejects anything that is not a number) reads all numbers at once. Only when
    it rejects a chunk are the lines checked one test at a time to find the
    culprits.
    """
    n = idx.size
    bad = np.zeros(n, dtype=bool)
    if n == 0:
        return bad
    s_all = starts[idx]
    e_all = body_end[idx]
    a = 0
    while a < n:
        b = int(np.searchsorted(s_all, int(s_all[a]) + _lines._CHUNK_BYTES, side="right"))
        b = min(max(b, a + 1), n)
        r0 = int(s_all[a])
        s = s_all[a:b] - r0
        e = e_all[a:b] - r0
        size = int(e_all[b - 1]) + 1 - r0
        buf = np.empty(size + 2, dtype=np.uint8)
        buf[:size] = data[r0:r0 + size]
        buf[size:] = (48, 44)                # the last line's gap: one dummy "0,"
        # each gap between two bodies becomes one dummy number: the usual "*HH\n" turns
        # into ",00,", longer gaps (CRLF, header or event lines) into ",000...0,"; so
        # every line but the chunk's last gives ncol + 1 numbers and no blanks slow the
        # parser down
        g_len = s[1:] - e[:-1]
        e_usual = e[:-1][g_len == 4]
        odd = np.flatnonzero(g_len != 4)
        buf[e_usual + 1] = 48
        buf[e_usual + 2] = 48
        buf[e_usual + 3] = 44
        if odd.size:
            buf[_ranges(e[odd] + 1, g_len[odd] - 2)] = 48
            buf[s[1:][odd] - 1] = 44
        buf[e] = 44
        del e_usual
        line_bad = _column_count_bad(buf, s, e, ncol)
        # the parser would accept "+5" and blanks around numbers: refuse them here, so a
        # line is read the same whichever path it takes
        low = np.flatnonzero(buf < 44)
        if low.size:
            line_bad[np.searchsorted(s, low, side="right") - 1] = True
        # a lone "-" parses as 0 ("-," here, blanks are refused above; anything else
        # after a minus makes the parser fail and the strict checks find it)
        lone = np.flatnonzero((buf[:-1] == 45) & (buf[1:] == 44))
        if lone.size:
            line_bad[np.searchsorted(s, lone, side="right") - 1] = True
        v = _fromstring_lines(buf, s, line_bad, ncol)
        if v is None:
            line_bad |= _strict_bad(buf, s, e)
            v = _fromstring_lines(buf, s, line_bad, ncol)
        if v is None:
            bad[a:b] = True                   # every line of the chunk to the per-line path
        else:
            good_rows = np.flatnonzero(~line_bad) + a
            if v.size and (v.min() <= -(10**18) or v.max() >= 10**18):
                # more than 18 digits (the parser saturates at the int64 limits): such
                # lines go to the per-line path like any malformed number
                big = ((v >= 10**18) | (v <= -(10**18))).any(axis=1)
                line_bad[good_rows[big] - a] = True
                v, good_rows = v[~big], good_rows[~big]
            full = good_rows.size == b - a
            rawv = v[:, 2:]
            clamp = rawv.size and (rawv.min() < -(2**31) or rawv.max() > 2**31 - 1)
            for j, out in enumerate(outs):
                col = v[:, j]
                if clamp and out.dtype == np.int32:
                    col = np.clip(col, -(2**31), 2**31 - 1)
                if full:
                    out[a:b] = col
                else:
                    out[good_rows] = col
            bad[a:b] = line_bad
        del v, buf
        a = b
    return bad


def _column_count_bad(buf, s, e, ncol) -> np.ndarray:
    """Lines whose number of separators (the terminator included) is not ncol."""
    sep = np.flatnonzero(buf == 44)
    first_sep = np.searchsorted(sep, s, side="left")
    last_sep = np.searchsorted(sep, e, side="left")
    return (last_sep - first_sep + 1) != ncol


def _fromstring_lines(buf, s, line_bad, ncol):
    """All numbers of the good lines as (k, ncol), or None if the parser rejects them.

    A bad line is blanked together with the dummy number of the gap after it.
    """
    if line_bad.any():
        nxt = np.append(s[1:], buf.size)     # a bad line takes its dummy number with it
        blank = _ranges(s[line_bad], nxt[line_bad] - s[line_bad])
        buf[blank] = 32
    try:
        v = np.fromstring(buf.tobytes(), dtype=np.int64, sep=",")
    except ValueError:
        return None
    k = int(np.count_nonzero(~line_bad))
    if v.size != k * (ncol + 1):
        return None
    return v.reshape(k, ncol + 1)[:, :ncol]


def _strict_bad(buf, s, e) -> np.ndarray:
    """Lines with a character other than digits, ',' and '-' (blanks excepted), an
    empty number, a misplaced minus, or more than 18 digits."""
    m = s.size
    bad = np.zeros(m, dtype=bool)

    def mark(pos):
        if pos.size:
            bad[np.searchsorted(s, pos, side="right") - 1] = True

    mark(np.flatnonzero(((buf < 44) & (buf != 32)) | (buf > 57) | (buf == 46) | (buf == 47)))
    inside = np.zeros(buf.size + 1, dtype=np.int8)
    np.add.at(inside, s, 1)
    np.add.at(inside, e + 1, -1)
    body = np.cumsum(inside[:-1]) > 0
    mark(np.flatnonzero((buf == 32) & body))       # blanks inside a body
    sep = np.flatnonzero(buf == 44)
    mark(sep[1:][np.diff(sep) == 1])               # ",," empty number
    bad |= buf[s] == 44                            # body starting with ","
    minus = np.flatnonzero(buf == 45)
    if minus.size:
        prev = np.where(minus > 0, buf[np.maximum(minus - 1, 0)], 32)
        mark(minus[(prev != 44) & (prev != 32)])
    # more than 18 digits (and a sign) between separators
    tl = np.empty(sep.size, dtype=np.int64)
    if sep.size:
        tl[0] = sep[0]
        tl[1:] = np.diff(sep) - 1
        first_sep = np.searchsorted(sep, s, side="left")
        ok = first_sep < sep.size
        tl[first_sep[ok]] = sep[first_sep[ok]] - s[ok]
        mark(sep[tl > 19])
    return bad


def _ranges(start: np.ndarray, length: np.ndarray) -> np.ndarray:
    """Concatenated index ranges [start, start + length) (lengths >= 0)."""
    length = np.maximum(length, 0)
    total = int(length.sum())
    if total == 0:
        return np.zeros(0, dtype=np.int64)
    offs = np.cumsum(length) - length
    return np.repeat(start - offs, length) + np.arange(total, dtype=np.int64)


# --------------------------------------------------------------------------- fast path
# Sample lines made only of digits, commas and leading minus signs, with the right number
# of columns and numbers of at most 16 digits, are read by digit arithmetic on 8-byte
# words (no Python per line). Every other line goes to parse_bulk, which decides what
# it is; so each line is read the same whichever path takes it.

_LITTLE = np.little_endian
_ONES = (1 << 64) - 1
#: keep the top k bytes of a little-endian word (the last k characters of a window)
_TOP_BYTES = np.array([0] + [_ONES ^ ((1 << (8 * (8 - k))) - 1) for k in range(1, 9)],
                      dtype=np.uint64)
#: keep the low r bytes of a word (the first r characters of a window)
#: masks for a token of n digits (0..16): its last min(n, 8) and its first max(n - 8, 0)
_LO_MASK = _TOP_BYTES[np.minimum(np.arange(17), 8)]
_HI_MASK = _TOP_BYTES[np.maximum(np.arange(17) - 8, 0)]
_U = np.uint64
_X30 = _U(0x3030303030303030)
_PAIR = _U(0x000000FF000000FF)
_MUL_A = _U(100 + (1000000 << 32))
_MUL_B = _U(1 + (10000 << 32))
_PAD = 16
_STEP = 0.25
_STAGE_LINES = 1 << 15


def _digits(flat: np.ndarray, at: np.ndarray, masks: np.ndarray, ndig) -> np.ndarray:
    """Values (uint64) of the digits masks[ndig] keeps of the 8-byte windows flat[at]
    (little-endian: the first character in the lowest byte)."""
    t = flat[at]
    t ^= _X30
    t &= masks[ndig]
    # each byte now a digit 0..9 (0 in front): pairs of digits, then groups of four
    t2 = t >> _U(8)
    t *= _U(10)
    t += t2
    t2 = t >> _U(16)
    t2 &= _PAIR
    t2 *= _MUL_B
    t &= _PAIR
    t *= _MUL_A
    t += t2
    t >>= _U(32)
    return t


def _fast_chunk(data, s, e, ncol):
    """Read lines [s, e) (bodies, sorted) of one chunk by digit arithmetic.

    Returns (values (ncol, m) int64, ok (m,) bool, most digits per column), or (None,
    wrong, None) when some lines do not have ncol - 1 commas (wrong marks them). Values
    of lines not ok are undefined; a line is ok when it consists of numbers
    ``-?[0-9]{1,16}`` separated by commas.
    """
    m = s.size
    r0 = int(s[0])
    size = int(e[-1]) - r0
    end = _PAD + size + 1                     # the text, then the last line's comma
    nw = end // 8 + 2
    buf = np.empty(nw * 8 + 8, dtype=np.uint8)
    buf[:_PAD - 1] = 48
    buf[_PAD - 1] = 44
    buf[_PAD:_PAD + size] = data[r0:r0 + size]
    buf[_PAD + size:] = 48
    ls = s - (r0 - _PAD)
    le = e - (r0 - _PAD)
    # every line is preceded by a dummy number ending in a comma: the gap "*HH\n" between
    # two bodies (at least 4 bytes) becomes ",00,", a longer one ",0...0,"
    buf[le] = 44
    buf[le + 1] = 48
    buf[le + 2] = 48
    buf[ls - 1] = 44
    if m > 1:
        g = ls[1:] - le[:-1]
        odd = np.flatnonzero(g != 4)
        if odd.size:
            buf[_ranges(le[odd] + 3, g[odd] - 4)] = 48
    text = buf[:end]
    comma = np.flatnonzero(text == 44)
    if comma.size != m * (ncol + 1) or not np.array_equal(comma[ncol::ncol + 1], le):
        wrong = (np.searchsorted(comma, le) - np.searchsorted(comma, ls)) != ncol - 1
        return None, wrong, None
    ok = np.ones(m, dtype=bool)
    cut = np.ascontiguousarray(comma.reshape(m, ncol + 1).T)   # (ncol + 1, m)
    del comma
    te = cut[1:]                              # token j of line k: [cut[j, k] + 1, te[j, k])
    first = cut[:-1] + 1
    neg = buf[first] == 45
    ndig = te - first
    del first
    ndig -= neg
    lo_n, hi_n = ndig.min(axis=1), ndig.max(axis=1)
    if lo_n.min() < 1 or hi_n.max() > 16:
        ok &= ((ndig >= 1) & (ndig <= 16)).all(axis=0)
        np.minimum(ndig, 16, out=ndig)      # mask indices of lines not ok stay in range
    # bytes other than digits, ',' and '-', or a '-' that does not start a number
    t = text - np.uint8(44)
    strange = int(t.max()) > 13
    if not strange:
        t -= np.uint8(1)
        strange = int(np.count_nonzero(t < 3)) != int(np.count_nonzero(neg))   # - . /
    del t
    if strange:
        odd_byte = (text > 57) | (text < 44) | (text == 46) | (text == 47)
        odd_byte[1:] |= (text[1:] == 45) & (text[:-1] != 44)
        ok[np.searchsorted(ls, np.flatnonzero(odd_byte), side="right") - 1] = False
        del odd_byte
    # wins[r, j]: the 8 bytes ending at byte 8 j + r
    wins = np.empty((8, nw), dtype=np.uint64)
    wins.view(np.uint8).reshape(8, nw * 8)[:, 8:] = np.lib.stride_tricks.as_strided(
        buf, shape=(8, (nw - 1) * 8), strides=(1, 1), writeable=False)
    flat = wins.ravel()
    at = te & 7
    at *= nw
    at += te >> 3
    vals = _digits(flat, at, _LO_MASK, ndig).view(np.int64)
    for j in np.flatnonzero(hi_n > 8).tolist():
        hi = _digits(flat, at[j] - 1, _HI_MASK, ndig[j]).view(np.int64)
        hi *= 100_000_000
        vals[j] += hi
    if neg.any():
        sign = neg.view(np.int8) * np.int8(-2)
        sign += np.int8(1)
        vals *= sign
    return vals, ok, hi_n


def _write_columns(outs, parts, where) -> None:
    """outs[j][where] = row j of the (values, most digits) parts side by side; raw counts
    that may not fit are clamped to the int32 range."""
    vals = parts[0][0] if len(parts) == 1 else np.concatenate([p[0] for p in parts], axis=1)
    if vals.shape[1] == 0:
        return
    most = np.max([p[1] for p in parts], axis=0)
    for j, out in enumerate(outs):
        col = vals[j]
        if out.dtype == np.int32 and most[j] >= 10:
            col = np.clip(col, -(2**31), 2**31 - 1)
        out[where] = col


def parse_samples(data, starts, body_end, idx, ncol, outs, *,
                  careful: SampleParser = parse_bulk):
    """Like parse_bulk (same contract and results): plain lines by digit arithmetic,
    the rest through ``careful`` (parse_bulk)."""
    n = idx.size
    to_careful = np.zeros(n, dtype=bool)
    if n == 0:
        return to_careful
    if not _LITTLE:
        return careful(data, starts, body_end, idx, ncol, outs)
    step = max(int(_lines._CHUNK_BYTES * _STEP), 1)
    pend: list = []
    pend_a, pend_n = 0, 0
    a = 0
    while a < n:
        first = int(idx[a])
        near = starts[first:first + step + 1]            # lines are at least a byte long
        last = first + int(np.searchsorted(near, near.dtype.type(near[0] + step),
                                           side="right"))
        b = min(max(int(np.searchsorted(idx, last)), a + 1), n)
        if int(idx[b - 1]) - first == b - 1 - a:           # consecutive lines
            s, e = starts[first:first + b - a], body_end[first:first + b - a]
        else:
            s, e = starts[idx[a:b]], body_end[idx[a:b]]
        rows = None
        vals, ok, most = _fast_chunk(data, s, e, ncol)
        while vals is None:                     # `ok` marks the lines with a wrong count
            rows = np.arange(a, b) if rows is None else rows
            to_careful[rows[ok]] = True
            rows = rows[~ok]
            if rows.size == 0:
                vals, ok, most = np.zeros((ncol, 0), np.int64), np.zeros(0, bool), None
            else:                               # their bytes now lie in the gaps
                vals, ok, most = _fast_chunk(data, s[rows - a], e[rows - a], ncol)
        if not ok.all():
            rows = np.arange(a, b) if rows is None else rows
            to_careful[rows[~ok]] = True
            rows, vals = rows[ok], vals[:, ok]
        if rows is None:                        # whole chunks are written a few at a time
            if not pend:
                pend_a = a
            pend.append((vals, most))
            pend_n += b - a
            if pend_n >= _STAGE_LINES:
                _write_columns(outs, pend, slice(pend_a, pend_a + pend_n))
                pend, pend_n = [], 0
        else:
            if pend:
                _write_columns(outs, pend, slice(pend_a, pend_a + pend_n))
                pend, pend_n = [], 0
            _write_columns(outs, [(vals, most)], rows)
        a = b
    if pend:
        _write_columns(outs, pend, slice(pend_a, pend_a + pend_n))
    bad = np.zeros(n, dtype=bool)
    if to_careful.any():
        sub = np.flatnonzero(to_careful)
        part = [np.zeros(sub.size, dtype=o.dtype) for o in outs]
        bad[sub] = careful(data, starts, body_end, idx[sub], ncol, part)
        for o, p in zip(outs, part, strict=True):
            o[sub] = p
    return bad


# --------------------------------------------------------------------------- C parser


def parse_c(data, starts, body_end, idx, ncol, outs, *, careful: SampleParser = parse_bulk):
    """Like parse_bulk (same contract and results): every line's tail and checksum checked
    and its numbers ``-?[0-9]{1,18}`` read in one compiled pass (``host.card._cparse``,
    the GIL released), every other line through ``careful`` (parse_bulk)."""
    if _cparse is None:
        raise RuntimeError("host.card._cparse is not built (see CONTRIBUTING.md)")
    n = idx.size
    to_careful = np.zeros(n, dtype=bool)
    if n == 0:
        return to_careful
    if _cparse.parse(data, starts, body_end, idx, ncol, outs, to_careful) == 0:
        return to_careful
    sub = np.flatnonzero(to_careful)
    part = [np.zeros(sub.size, dtype=o.dtype) for o in outs]
    bad = np.zeros(n, dtype=bool)
    bad[sub] = careful(data, starts, body_end, idx[sub], ncol, part)
    for o, p in zip(outs, part, strict=True):
        o[sub] = p
    return bad


#: the reader's parser: the compiled one where it is built
DEFAULT_PARSER: SampleParser = parse_samples if _cparse is None else parse_c
