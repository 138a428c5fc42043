"""Reader of recorder cards (docs/card-format.md, format 1).

``read_card(path)`` returns a :class:`~host.card.model.Card`: every session of
the file with its header metadata, raw integer columns, sequence numbers,
timestamps and events, and a list of :class:`~host.card.model.Issue` (each with
a kind and a line number) for everything that was wrong with the file.
``Session.to_recording()`` turns a session into a
:class:`~host.card.model.Recording` in SI units and the disc frame.

Damaged input is read as far as it is sound: a line whose checksum fails is
skipped and reported, the reader resynchronises at the next valid line, and no
sample is dropped without an Issue saying so. Only a file without a single valid
line (or one that cannot be opened) raises :class:`~host.card.model.CardError`.

The parse is done in bulk: lines are split, checksummed and classified
(``host.card._lines``), and sample lines are turned into integers without a
Python loop per line (``host.card._fast``), by the C extension
``host.card._cparse`` where it is built, else by numpy. Only structural
lines (headers, events) and damaged or odd lines go through a per-line path
(here). The session header's configuration is ``host.card._header``, the checks
of the samples once read ``host.card._checks``.
"""

from __future__ import annotations

import logging
import mmap
import os
import re
import stat
from dataclasses import dataclass, field, replace

import numpy as np

from host.card import _fast
from host.card._checks import check_samples
from host.card._header import _HeaderConfig, header_config
from host.card._issues import MAX_ISSUES_PER_KIND, IssueLog
from host.card._lines import (
    K_BLANK,
    K_DAMAGED,
    K_EVENT,
    K_HEADER,
    K_OTHER,
    K_SAMPLE,
    K_UNWRITTEN,
    line_bytes,
    line_ok,
    scan,
)
from host.card.format import FORMAT_VERSION
from host.card.model import Card, CardError, CardStats, Event, IssueKind, Session
from host.frames import mount_matrix, mount_spec

log = logging.getLogger(__name__)

__all__ = ["read_card"]

#: files at least this large are mapped (where the platform can drop the pages of a
#: shared map again: Linux); each pass hands back the pages it is done with, so the
#: file never stays resident in this process as a whole
_MAP_BYTES = 1 << 20
_MAP_FLAGS = mmap.MAP_SHARED if hasattr(mmap, "MADV_DONTNEED") else 0
#: sample lines handed to the bulk parser at a time (then their pages are dropped)
_PARSE_BLOCK_LINES = 1 << 17
_NUM_RE = re.compile(rb"^-?[0-9]{1,18}$")


def read_card(path_or_file, *, scales: dict | None = None, mount=None,
              parser: _fast.SampleParser = _fast.DEFAULT_PARSER) -> Card:
    """Read every session of a card file. See the module docstring.

    ``scales`` (column -> SI units per count) is used for samples without a
    usable header (missing or truncated); without it the defaults of the
    standard configuration (gyro 2000 dps, accel 16 g HR, mag 1.3 gauss) are
    used. ``mount`` (see :func:`host.frames.mount_matrix`) overrides the header's
    ``#mount`` for every session. ``parser`` reads the sample lines in bulk: the
    compiled :func:`host.card._fast.parse_c` (the default where the C extension is
    built; it brings the compiled line scan with it), the numpy
    :func:`host.card._fast.parse_samples` (the default without it) or the careful
    :func:`host.card._fast.parse_bulk` alone; all give the same card. Raises
    :class:`CardError` if the file is not a card at all.
    """
    blob, source = _read_bytes(path_or_file)
    if mount is not None:
        mount_matrix(mount)          # validate early: a usage error, not a card problem
    return _Reader(blob, source, scales, mount, parser).run()


def _read_bytes(path_or_file) -> tuple[bytes | mmap.mmap, str]:
    """The file's bytes (a read-only map of a large regular file, else bytes)."""
    if isinstance(path_or_file, (str, os.PathLike)):
        source = os.fspath(path_or_file)
        try:
            with open(source, "rb") as fh:
                st = os.fstat(fh.fileno())
                if stat.S_ISREG(st.st_mode) and st.st_size >= _MAP_BYTES and _MAP_FLAGS:
                    try:                 # the page cache itself: no copy, no fresh memory
                        return mmap.mmap(fh.fileno(), 0, flags=_MAP_FLAGS,
                                         prot=mmap.PROT_READ), source
                    except (OSError, ValueError):
                        pass
                return fh.read(), source
        except OSError as exc:
            raise CardError(f"{source}: cannot read card: {exc.strerror or exc}") from None
    source = str(getattr(path_or_file, "name", "<stream>"))
    try:
        raw = path_or_file.read()
    except (OSError, ValueError) as exc:
        raise CardError(f"{source}: cannot read card: {exc}") from None
    if isinstance(raw, str):
        raw = raw.encode("utf-8", errors="replace")
    return bytes(raw), source


def _releaser(blob: bytes | mmap.mmap):
    """``release(a, b)``: drop the whole pages of bytes [a, b) of a mapped file from
    this process's memory (they stay in the page cache and come back on the next
    touch: a shared read-only file map may always be dropped); None for bytes."""
    if not isinstance(blob, mmap.mmap) or not hasattr(mmap, "MADV_DONTNEED"):
        return None
    page = mmap.PAGESIZE
    size = len(blob)

    def release(a: int, b: int) -> None:
        a0 = (max(a, 0) // page) * page
        b0 = (min(b, size) // page) * page
        if b0 > a0:
            blob.madvise(mmap.MADV_DONTNEED, a0, b0 - a0)

    return release


def _fields(parts: list[str]) -> tuple[dict, list[str]]:
    out, bad = {}, []
    for p in parts:
        if "=" in p:
            k, v = p.split("=", 1)
            out[k.strip()] = v.strip()
        elif p:
            bad.append(p)
    return out, bad


@dataclass
class _Rec:
    """A structural line (header, event, odd sample) in file order."""

    key: int        # order key: line index * 4 + sub-piece
    line: int       # 1-based
    kind: int
    body: bytes


@dataclass
class _SessionBuild:
    index: int
    dfr_key: int | None
    header_line: int | None
    hdr: dict = field(default_factory=dict)       # tag -> (line, fields or list)
    sensors: dict = field(default_factory=dict)
    sensor_lines: dict = field(default_factory=dict)   # name -> line of its #sensor
    data_key: int | None = None
    events: list = field(default_factory=list)
    slow: list = field(default_factory=list)     # (key, line, body)
    header_keys: list = field(default_factory=list)


class _Reader:
    def __init__(self, blob: bytes | mmap.mmap, source: str, scales, mount,
                 parser: _fast.SampleParser):
        self.blob = blob
        self.data = np.frombuffer(blob, dtype=np.uint8)
        self.release = _releaser(blob)
        self.source = source
        self.user_scales = dict(scales) if scales else None
        self.user_mount = mount
        self.parser = parser
        self.log = IssueLog(source)

    # ---------------------------------------------------------------- structural walk
    def _line_bytes(self, i: int) -> bytes:
        """Line i without its newline and a CR before it."""
        return line_bytes(self.blob, self.lines, i)

    def run(self) -> Card:
        self.lines = scan(self.data, self.release, compiled=self.parser is _fast.parse_c)
        self.starts, self.body_end = self.lines.starts, self.lines.body_end
        self.kind = kind = self.lines.kind
        self.nlines = n = self.lines.nlines
        recs: list[_Rec] = []
        self.unwritten_bytes = 0
        self.extra_damaged = 0
        damaged_flag = kind == K_DAMAGED
        # lines holding NUL/0xFF bytes: split into written pieces
        for i in np.flatnonzero(kind == K_UNWRITTEN).tolist():
            self._unwritten_line(i, recs)
        for i in np.flatnonzero((kind == K_HEADER) | (kind == K_EVENT) | (kind == K_OTHER)
                                ).tolist():
            body = self._line_bytes(i)[:-3]
            k = int(kind[i])
            if k == K_OTHER and body[:1].isdigit():
                k = K_SAMPLE                 # an overlong sample line: per-line path
            recs.append(_Rec(i * 4, i + 1, k, body))
        n_valid = int(np.count_nonzero((kind == K_HEADER) | (kind == K_EVENT)
                                       | (kind == K_SAMPLE) | (kind == K_OTHER)))
        n_valid += sum(1 for r in recs if r.key % 4)
        if n_valid == 0:
            raise CardError(f"{self.source}: not a card: none of its {n} lines is a valid "
                            "card line (BODY*HH with a matching checksum)")
        self._report_damaged(damaged_flag)
        self._report_blank()
        recs.sort(key=lambda r: r.key)
        self.damaged_flag = damaged_flag
        sessions = self._walk(recs)
        done = [self._finish_session(sb) for sb in sessions]
        out = [replace(s, index=k) for k, s in enumerate(x for x in done if x is not None)]
        stats = CardStats(
            lines=n, samples=int(sum(s.n for s in out)),
            damaged_lines=int(np.count_nonzero(damaged_flag)) + self.extra_damaged,
            blank_lines=int(np.count_nonzero(kind == K_BLANK)),
            unwritten_bytes=self.unwritten_bytes,
            events=int(sum(len(s.events) for s in out)), sessions=len(out))
        issues = self.log.finish()
        for iss in issues:
            if iss.severity != "info":
                log.debug("%s", iss)
        return Card(source=self.source, sessions=out, issues=issues, stats=stats)

    def _unwritten_line(self, i: int, recs: list) -> None:
        line = self._line_bytes(i)
        pieces = re.split(rb"[\x00\xff]+", line)
        self.unwritten_bytes += len(line) - sum(len(p) for p in pieces)
        self.log.add(IssueKind.UNWRITTEN, "info", i + 1,
                     f"{len(line) - sum(len(p) for p in pieces)} unwritten "
                     "bytes (NUL/0xFF: space the recorder never reached) skipped")
        for sub, p in enumerate(pieces):
            if not p.strip():
                continue
            ok, why = line_ok(p)
            if not ok:
                self.extra_damaged += 1
                self.log.add(IssueKind.DAMAGED, "warning", i + 1, "truncated or damaged text "
                             f"next to unwritten space (power cut?), skipped: {why}")
                continue
            c = p[:1]
            k = (K_HEADER if c == b"#" else K_EVENT if c == b"!" else
                 K_SAMPLE if c.isdigit() else K_OTHER)
            # keys i*4+1 .. i*4+3 keep the pieces after line i's bulk key, in order (the
            # sort is stable)
            recs.append(_Rec(i * 4 + 1 + min(sub, 2), i + 1, k, p[:-3]))

    def _report_damaged(self, damaged: np.ndarray) -> None:
        if not damaged.any():
            return
        idx = np.flatnonzero(damaged)
        brk = np.flatnonzero(np.diff(idx) > 1)
        run_a = idx[np.concatenate(([0], brk + 1))]
        run_b = idx[np.concatenate((brk, [idx.size - 1]))]
        last = self.nlines - 1
        if run_b[-1] == last and run_a[-1] == last and not self.lines.last_has_nl:
            _ok, why = line_ok(self._line_bytes(last))
            self.log.add(IssueKind.TRUNCATED_LINE, "warning", last + 1,
                         "truncated last line (power cut?), skipped: " + why)
            run_a, run_b = run_a[:-1], run_b[:-1]

        def msg(k):
            a, b = int(run_a[k]), int(run_b[k])
            _ok, why = line_ok(self._line_bytes(a))
            if a == b:
                return f"damaged line skipped: {why}"
            return f"{b - a + 1} damaged lines skipped (lines {a + 1}-{b + 1}; the first: {why})"

        self.log.add_bulk(IssueKind.DAMAGED, "warning", -2, np.arange(run_a.size),
                          lambda k: int(run_a[k]) + 1, msg)

    def _report_blank(self) -> None:
        blank = self.kind == K_BLANK
        if not blank.any():
            return
        idx = np.flatnonzero(blank)
        brk = np.flatnonzero(np.diff(idx) > 1)
        run_a = idx[np.concatenate(([0], brk + 1))]
        run_b = idx[np.concatenate((brk, [idx.size - 1]))]
        self.log.add_bulk(IssueKind.BLANK, "info", -2, np.arange(run_a.size),
                          lambda k: int(run_a[k]) + 1,
                          lambda k: f"{run_b[k] - run_a[k] + 1} blank line(s) skipped "
                                    "(unwritten space)")

    def _walk(self, recs: list[_Rec]) -> list[_SessionBuild]:
        """Assign headers, events and odd samples to sessions, in file order."""
        pre = _SessionBuild(index=-1, dfr_key=None, header_line=None)
        sessions: list[_SessionBuild] = []
        cur = pre
        for r in recs:
            text = r.body.decode("ascii", errors="replace")
            if r.kind == K_HEADER:
                cur = self._header_line(r, text, cur, pre, sessions)
            elif r.kind == K_EVENT:
                parts = text[1:].split(",")
                f, bad = _fields(parts[1:])
                if bad:
                    self.log.add(IssueKind.EVENT_FIELDS, "warning", r.line,
                                 f"event !{parts[0]}: fields without '=' {bad} ignored")
                cur.events.append(Event(r.line, parts[0], f))
                if cur is pre:
                    self.log.add(IssueKind.ORPHAN_EVENT, "warning", r.line,
                                 f"event !{parts[0]} before any session header")
            elif r.kind == K_SAMPLE:
                cur.slow.append((r.key, r.line, r.body))
            else:
                self.log.add(IssueKind.UNKNOWN_LINE, "warning", r.line, "line of unknown type "
                             f"(starts with {text[:1]!r}) ignored")
        # bulk sample lines -> sessions by position
        sample_idx = np.flatnonzero(self.kind == K_SAMPLE)
        dfr_keys = np.array([s.dfr_key for s in sessions], dtype=np.int64)
        # a sample line belongs to the last session whose #DFR key is <= its key (i * 4)
        cut = np.searchsorted(sample_idx, (dfr_keys + 3) // 4).tolist()
        self.bulk_by_session = {}
        for sid, (a, b) in enumerate(zip([0, *cut], [*cut, sample_idx.size], strict=True)):
            if b > a:
                self.bulk_by_session[sid - 1] = sample_idx[a:b]
        # slow samples recorded in the walk belong to the session current at that time
        return [pre, *sessions]

    def _header_line(self, r: _Rec, text: str, cur: _SessionBuild, pre: _SessionBuild,
                     sessions: list[_SessionBuild]) -> _SessionBuild:
        """Take in a header line; returns the session current after it."""
        parts = text.split(",")
        tag = parts[0]
        if tag == "#DFR":
            cur = _SessionBuild(index=len(sessions), dfr_key=r.key, header_line=r.line)
            sessions.append(cur)
            cur.hdr["#DFR"] = (r.line, _fields(parts[1:])[0])
            return cur
        if cur is pre:
            self.log.add(IssueKind.ORPHAN_HEADER, "warning", r.line, f"header line {tag} "
                         "before any #DFR line (damaged or missing): used for the samples "
                         "before the first #DFR")
        cur.header_keys.append(r.key)
        if cur.data_key is not None and r.key > cur.data_key:
            self.log.add(IssueKind.INTERLEAVED, "warning", r.line, f"header line {tag} after "
                         "#data (header interleaved with data): used only for keys the "
                         "header did not give")
        if tag == "#data":
            if cur.data_key is None:
                cur.data_key = r.key
            return cur
        if tag == "#sensor":
            f, _ = _fields(parts[1:])
            name = f.get("name", f"sensor{len(cur.sensors)}")
            cur.sensors.setdefault(name, f)
            cur.sensor_lines.setdefault(name, r.line)
            return cur
        val: list[str] | dict
        if tag == "#columns":
            val = [p.strip() for p in parts[1:]]
        else:
            val = _fields(parts[1:])[0]
        if tag in cur.hdr:
            if cur.hdr[tag][1] != val:
                self.log.add(IssueKind.HEADER_REPEATED, "warning", r.line, f"second {tag} "
                             "line in the session header differs from line "
                             f"{cur.hdr[tag][0]}: ignored")
            return cur
        cur.hdr[tag] = (r.line, val)
        return cur

    # ---------------------------------------------------------------- per session
    def _common_commas(self, sid: int):
        idx = self.bulk_by_session.get(sid)
        if idx is None or idx.size == 0:
            return None
        counts = [self._line_bytes(int(i)).count(b",") for i in idx[:1000].tolist()]
        vals, freq = np.unique(np.array(counts), return_counts=True)
        return int(vals[np.argmax(freq)])

    def _finish_session(self, sb: _SessionBuild) -> Session | None:
        sid = sb.index
        bulk = self.bulk_by_session.get(sid, np.zeros(0, dtype=np.int64))
        if sb.index < 0 and bulk.size == 0 and not sb.slow and not sb.events:
            return None
        cfg = header_config(sb.hdr, sb.sensors, sb.index, self.log, self.user_scales,
                            lambda: self._common_commas(sid), sb.sensor_lines)
        number, fmt, fw, missing = self._identity(sb, cfg, bulk)
        mount = cfg.mount
        if self.user_mount is not None:
            mount = self.user_mount if isinstance(self.user_mount, dict) else {
                a: v for a, v in zip("xyz", mount_spec(self.user_mount), strict=True)}
        cols = cfg.columns
        # samples before #data of their session: interleaved header
        if sb.data_key is not None and bulk.size:
            early = bulk[:int(np.searchsorted(bulk, (sb.data_key + 3) // 4))]
            for i in early[:MAX_ISSUES_PER_KIND].tolist():
                self.log.add(IssueKind.SAMPLE_IN_HEADER, "warning", i + 1, "sample line "
                             "inside the session header (header interleaved with data): kept",
                             scope=sid)
        outs, line_no = self._samples(sb, cols, bulk)
        seq, t_us = outs[0], outs[1]
        raw = dict(zip(cols[2:], outs[2:], strict=True))
        del outs
        keep = check_samples(self.log, self.damaged_flag, sid, seq, t_us, raw, cfg.range,
                             line_no, sb.events)
        return Session(
            source=self.source, index=sid, number=number, header_line=sb.header_line,
            header_ok=(sb.index >= 0 and not missing and sb.data_key is not None),
            format=fmt, fw=fw, sensors=sb.sensors, nominal_rate_hz=cfg.rate_hz, mount=mount,
            offset_m=cfg.offset_m, columns=tuple(cols), units=dict(cfg.units),
            scale=cfg.scale, range=cfg.range, seq=seq, t_us=t_us, raw=raw,
            lines=line_no.astype(np.int64, copy=False), events=tuple(sb.events), keep=keep,
            header={k: v[1] for k, v in sb.hdr.items()})

    def _identity(self, sb: _SessionBuild, cfg: _HeaderConfig, bulk: np.ndarray
                  ) -> tuple[int, int | None, str | None, tuple[str, ...]]:
        """(number, format, fw, header lines missing) of a session, with the issues of
        its #DFR line, of a truncated or incomplete header, or of having none."""
        missing = cfg.missing
        if sb.index < 0:
            first = int(bulk[0]) + 1 if bulk.size else (sb.slow[0][1] if sb.slow else None)
            using = "the scales given by the caller" if self.user_scales else (
                "default scales (gyro 2000 dps, accel 16 g HR, mag 1.3 gauss)")
            if "#scale" in sb.hdr:
                using = f"the #scale line at line {sb.hdr['#scale'][0]}"
            elif missing and sb.hdr:
                using += f" for {', '.join(missing)}"
            if bulk.size or sb.slow:
                self.log.add(IssueKind.MISSING_HEADER, "warning", first, "sample lines before "
                             "any session header (missing header): read with columns "
                             f"{','.join(cfg.columns)} and {using}")
            return 0, None, None, ()
        f = sb.hdr["#DFR"][1]
        try:
            number = int(f.get("session", sb.index + 1))
        except ValueError:
            number = sb.index + 1
            self.log.add(IssueKind.HEADER_SESSION, "warning", sb.header_line,
                         "#DFR session= is not a number")
        fmt: int | None
        try:
            fmt = int(f.get("format", ""))
        except ValueError:
            fmt = None
        if fmt != FORMAT_VERSION:
            self.log.add(IssueKind.FORMAT_VERSION, "warning", sb.header_line, "card format "
                         f"{f.get('format')!r} is not {FORMAT_VERSION}: read as format "
                         f"{FORMAT_VERSION}")
        if sb.data_key is None:
            self.log.add(IssueKind.HEADER_TRUNCATED, "warning", sb.header_line,
                         f"header of session {number} is truncated (no #data line)")
        if missing:
            using = "the caller's scales" if self.user_scales else "default values"
            self.log.add(IssueKind.HEADER_INCOMPLETE, "warning", sb.header_line,
                         f"session {number} header lacks {', '.join(missing)}: using {using}")
        return number, fmt, f.get("fw"), missing

    def _samples(self, sb: _SessionBuild, cols: tuple[str, ...], bulk: np.ndarray
                 ) -> tuple[list[np.ndarray], np.ndarray]:
        """The columns of a session's samples in file order, and their line numbers: the
        bulk lines through the parser, the rest (and the lines it refused) one by one."""
        ncol = len(cols)
        # bulk lines straight into per-column arrays (no (n, ncol) table in memory)
        outs = [np.zeros(bulk.size, dtype=np.int64), np.zeros(bulk.size, dtype=np.int64)]
        outs += [np.zeros(bulk.size, dtype=np.int32) for _ in cols[2:]]
        bad_fast = self._parse_blocks(bulk, ncol, outs)
        slow_items = [(int(i) * 4, int(i) + 1, self.blob[int(self.starts[i]):
                                                         int(self.body_end[i])])
                      for i in bulk[bad_fast].tolist()]
        slow_items += sb.slow
        any_bad = bool(bad_fast.any())
        good_fast = bulk[~bad_fast] if any_bad else bulk
        if any_bad:
            outs = [o[~bad_fast] for o in outs]
        sk, sr, sl = self._slow_rows(slow_items, cols, sb.index)
        if sk:
            line_no = good_fast + 1
        else:                                   # bulk is used no more: number in place
            line_no = good_fast
            line_no += 1
        if sk:
            slow = np.array(sr, dtype=np.int64).reshape(len(sk), ncol)
            order = np.argsort(np.concatenate([good_fast * 4, np.array(sk, dtype=np.int64)]),
                               kind="stable")
            for j in range(ncol):
                col = slow[:, j]
                if j >= 2:
                    col = np.clip(col, -(2**31), 2**31 - 1)
                outs[j] = np.concatenate([outs[j], col.astype(outs[j].dtype)])[order]
            line_no = np.concatenate([line_no, np.array(sl, dtype=np.int64)])[order]
        return outs, line_no

    def _parse_blocks(self, bulk: np.ndarray, ncol: int, outs: list[np.ndarray]) -> np.ndarray:
        """The bulk parser over ``bulk`` a block of lines at a time (each line is read on
        its own, so the blocks do not change the result); the pages of a mapped file
        are dropped behind each block."""
        if self.release is None or bulk.size <= _PARSE_BLOCK_LINES:
            return self.parser(self.data, self.starts, self.body_end, bulk, ncol, outs)
        bad = np.zeros(bulk.size, dtype=bool)
        for a in range(0, bulk.size, _PARSE_BLOCK_LINES):
            b = min(a + _PARSE_BLOCK_LINES, bulk.size)
            bad[a:b] = self.parser(self.data, self.starts, self.body_end, bulk[a:b], ncol,
                                   [o[a:b] for o in outs])
            self.release(int(self.starts[bulk[a]]), int(self.body_end[bulk[b - 1]]))
        return bad

    def _slow_rows(self, slow_items: list, cols: tuple[str, ...], sid: int
                   ) -> tuple[list[int], list[list[int]], list[int]]:
        """(keys, values, lines) of the sample lines read one by one; the others are
        reported and skipped."""
        ncol = len(cols)
        sk, sr, sl = [], [], []
        for key, line, body in slow_items:
            parts = body.split(b",")
            if len(parts) != ncol:
                self.log.add(IssueKind.COLUMNS, "warning", line, "wrong number of columns: "
                             f"expected {ncol}, got {len(parts)}: line skipped", scope=sid)
                continue
            badtok = next((j for j, p in enumerate(parts) if not _NUM_RE.match(p)), None)
            if badtok is not None:
                self.log.add(IssueKind.BAD_NUMBER, "warning", line, f"column {cols[badtok]}: "
                             f"{parts[badtok][:20]!r} is not an integer: line skipped",
                             scope=sid)
                continue
            sk.append(key)
            sr.append([int(p) for p in parts])
            sl.append(line)
        return sk, sr, sl
