"""First pass of the card reader: split a card into lines and classify them in bulk.

Every line is checksummed and given a kind (``K_*``) without a Python loop per
line: the file is read one chunk of whole lines at a time, and the checksum of
a line is the XOR of a running XOR at its two ends (numpy), or the same pass in
C (``host.card._cparse``, ``scan(..., compiled=True)``, the same table).
"""

from __future__ import annotations

import mmap
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from host.card.format import line_checksum

try:                                  # the compiled scan (setup.py builds it when it can)
    from host.card import _cparse
except ImportError:                   # no C compiler at install time: the numpy scan
    _cparse = None  # type: ignore[assignment]

#: bytes per chunk of every bulk pass (this line scan and the sample parsers of
#: host.card._fast): small enough for the temporaries to stay in cache
_CHUNK_BYTES = 256 << 10
#: sample lines longer than this go to the per-line path (the packed counts stay exact)
_MAX_FAST_LINE = 1 << 16

#: line kinds
K_BLANK, K_DAMAGED, K_HEADER, K_EVENT, K_SAMPLE, K_OTHER, K_UNWRITTEN = range(7)

_HEXVAL = np.full(256, -1, dtype=np.int16)
for _i, _c in enumerate(b"0123456789ABCDEF"):
    _HEXVAL[_c] = _i
_U = np.uint64
#: keep the low r bytes of a word (the first r characters of a window)
_LOW_BYTES = np.array([(1 << (8 * r)) - 1 for r in range(8)], dtype=np.uint64)


@dataclass
class LineTable:
    """Where each line of a card is and what it is.

    ``starts[i]``: the first byte of line i; ``body_end[i]``: where its ``*HH``
    begins (the line end, without newline and a CR before it, when there is no
    ``*HH``); ``kind[i]``: one of the ``K_*`` kinds.
    """

    starts: np.ndarray
    body_end: np.ndarray
    kind: np.ndarray
    nlines: int
    last_has_nl: bool = True


def line_ok(body_and_tail: bytes) -> tuple[bool, str]:
    """(valid, reason) for one line without its newline (slow path)."""
    if len(body_and_tail) < 4 or body_and_tail[-3:-2] != b"*":
        return False, "no checksum (line does not end in *HH)"
    hh = body_and_tail[-2:]
    if not all(c in b"0123456789ABCDEF" for c in hh):
        return False, f"bad checksum digits {hh!r}"
    x = line_checksum(body_and_tail[:-3])
    if x != int(hh, 16):
        return False, f"checksum mismatch (line says {hh.decode()}, computed {x:02X})"
    return True, ""


def line_bytes(blob: bytes | mmap.mmap, lines: LineTable, i: int) -> bytes:
    """Line i without its newline and a CR before it."""
    a = int(lines.starts[i])
    if i + 1 < lines.nlines:
        b = int(lines.starts[i + 1]) - 1
    else:
        b = len(blob) - (1 if lines.last_has_nl else 0)
    if b > a and blob[b - 1] == 13:
        b -= 1
    return blob[a:b]


def scan(d: np.ndarray, release: Callable[[int, int], None] | None = None, *,
         compiled: bool = False) -> LineTable:
    """Split the bytes ``d`` into lines and classify them, one chunk of whole lines at a
    time. ``release(a, b)``, when given, is called for every byte range [a, b) the scan
    is done with (the reader drops those pages of a mapped file from its memory).
    ``compiled``: the C scan of ``host.card._cparse`` (one pass per line: find its end,
    check its tail and XOR checksum, classify it) instead of the numpy one; the same
    table either way."""
    if compiled:
        return _scan_compiled(d, release)
    size = d.size
    nl_total = 0
    for i in range(0, size, _CHUNK_BYTES):
        nl_total += int(np.count_nonzero(d[i:i + _CHUNK_BYTES] == 10))
        if release is not None:
            release(i, i + _CHUNK_BYTES)
    nlines = nl_total + (1 if size and d[-1] != 10 else 0)
    out = _new_table(size, nlines)
    k = 0
    line = 0
    while k < size:
        k2 = min(k + _CHUNK_BYTES, size)
        if k2 < size:                      # extend to the end of the line in progress
            k2 = _next_newline(d, k2 - 1) + 1
        region = d[k:k2]
        nlr = np.flatnonzero(region == 10)
        st = np.empty(nlr.size + 1, dtype=np.int64)
        st[0] = 0
        st[1:] = nlr + 1
        en = np.empty(nlr.size + 1, dtype=np.int64)
        en[:-1] = nlr
        en[-1] = region.size
        if st[-1] >= region.size:          # the chunk ends with a newline
            st, en = st[:-1], en[:-1]
        elif k2 >= size:
            out.last_has_nl = False
        del nlr
        body_end = _classify(region, st, en, out.kind[line:line + st.size])
        np.add(st, k, out=out.starts[line:line + st.size])
        np.add(body_end, k, out=out.body_end[line:line + st.size])
        line += st.size
        if release is not None:
            release(k, k2)
        k = k2
    return out


def _new_table(size: int, nlines: int) -> LineTable:
    pos = np.int32 if size < 2**31 - 2**26 else np.int64    # byte offsets
    return LineTable(starts=np.empty(nlines, dtype=pos), body_end=np.empty(nlines, dtype=pos),
                     kind=np.empty(nlines, dtype=np.uint8), nlines=nlines)


def _scan_compiled(d: np.ndarray, release: Callable[[int, int], None] | None) -> LineTable:
    """scan() by host.card._cparse: the same table, in one pass over the bytes (the
    table starts at room for a line per 32 bytes and doubles when it is full)."""
    if _cparse is None:
        raise RuntimeError("host.card._cparse is not built (see CONTRIBUTING.md)")
    size = d.size
    out = _new_table(size, size // 32 + 64)
    k = line = 0
    while k < size:
        k2, m, has_nl, full = _cparse.scan(d, k, k + _CHUNK_BYTES, out.starts, out.body_end,
                                           out.kind, line, _MAX_FAST_LINE)
        line += m
        out.last_has_nl = out.last_has_nl and has_nl
        if full:
            room = _new_table(size, 2 * out.nlines)
            room.starts[:line] = out.starts[:line]
            room.body_end[:line] = out.body_end[:line]
            room.kind[:line] = out.kind[:line]
            out.starts, out.body_end, out.kind = room.starts, room.body_end, room.kind
            out.nlines = room.nlines
        if release is not None:
            release(k, k2)
        k = k2
    out.starts, out.body_end, out.kind = out.starts[:line], out.body_end[:line], out.kind[:line]
    out.nlines = line
    return out


def _classify(region: np.ndarray, st: np.ndarray, en: np.ndarray,
              kind: np.ndarray) -> np.ndarray:
    """Kinds of the lines [st, en) (with their newlines cut off) of one chunk, into
    ``kind``; returns where each line's ``*HH`` begins (its end when there is none)."""
    ne = en > st
    en -= ne & (region[np.maximum(en - 1, 0)] == 13)
    length = en - st
    ne = length > 0
    tail_ok = length >= 4
    star = region[np.where(tail_ok, en - 3, 0)] == 42
    h1 = _HEXVAL[region[np.where(tail_ok, en - 2, 0)]]
    h2 = _HEXVAL[region[np.where(tail_ok, en - 1, 0)]]
    tail_ok &= star & (h1 >= 0) & (h2 >= 0)
    body_end = np.where(tail_ok, en - 3, en)
    # the checksum of a line: the difference (XOR) of a running XOR at its ends
    ends_x = _prefix_xor(region, np.concatenate((body_end, st)))
    cks = ends_x[:st.size] ^ ends_x[st.size:]
    del ends_x
    valid = tail_ok & (cks == h1 * 16 + h2) & (body_end > st)
    first = region[np.where(ne, st, 0)]
    kind[:] = K_DAMAGED
    kind[~ne] = K_BLANK
    kind[valid & (first == 35)] = K_HEADER
    kind[valid & (first == 33)] = K_EVENT
    kind[valid & (first >= 48) & (first <= 57) & (length <= _MAX_FAST_LINE)] = K_SAMPLE
    kind[valid & (kind == K_DAMAGED)] = K_OTHER
    u = (region + np.uint8(1)) < 2             # NUL or 0xFF
    if u.any():
        pu = np.zeros(region.size + 1, dtype=np.int64)
        np.cumsum(u, out=pu[1:])
        kind[(pu[en] - pu[st]) > 0] = K_UNWRITTEN
        del pu
    del u
    return body_end


def _next_newline(d: np.ndarray, j: int) -> int:
    """Index of the first LF at or after j (d.size - 1 when there is none)."""
    w = 256
    while j < d.size:
        p = np.flatnonzero(d[j:j + w] == 10)
        if p.size:
            return j + int(p[0])
        j += w
        w = min(w * 2, _CHUNK_BYTES)
    return d.size - 1


def _fold_xor(w: np.ndarray) -> np.ndarray:
    """XOR of the 8 bytes of each uint64 (in place), as uint8."""
    w ^= w >> _U(32)
    w ^= w >> _U(16)
    w ^= w >> _U(8)
    return w.astype(np.uint8)


def _prefix_xor(region: np.ndarray, pos: np.ndarray) -> np.ndarray:
    """XOR of region[:p] for every p in pos (0 <= p <= region.size), word by word."""
    nw = region.size // 8 + 2
    buf = np.zeros(nw * 8, dtype=np.uint8)
    buf[:region.size] = region
    words = buf.view("<u8")                       # byte k of a word = the k-th byte
    run = np.empty(nw + 1, dtype=np.uint64)       # run[j] = XOR of words[:j]
    run[0] = 0
    np.bitwise_xor.accumulate(words, out=run[1:])
    j = pos >> 3
    x = words[j]
    x &= _LOW_BYTES[pos & 7]
    x ^= run[j]
    return _fold_xor(x)
