"""Reader of recorder cards (docs/card-format.md, format 1).

``read_card(path)`` returns a :class:`Card`: every session of the file with its
header metadata, raw integer columns, sequence numbers, timestamps and events,
and a list of :class:`host.recording.Issue` (each with a line number) for
everything that was wrong with the file. ``Session.to_recording()`` turns a
session into a :class:`host.recording.Recording` in SI units and the disc frame.

Damaged input is read as far as it is sound: a line whose checksum fails is
skipped and reported, the reader resynchronises at the next valid line, and no
sample is dropped without an Issue saying so. Only a file without a single valid
line (or one that cannot be opened) raises :class:`CardError`.

The parse is vectorised with numpy: lines are split, checksummed and
classified in bulk, and sample lines are turned into integers without a Python
loop per line. Only structural lines (headers, events) and damaged or odd lines
go through a per-line path.
"""

from __future__ import annotations

import logging
import mmap
import os
import re
import stat
from collections import defaultdict
from dataclasses import dataclass, field, replace

import numpy as np

from host import cardwrite as cw
from host.recording import Issue, Recording

log = logging.getLogger(__name__)

__all__ = ["CardError", "Event", "Session", "CardStats", "Card", "read_card", "mount_matrix"]

#: at most this many individual issues of one kind per session; the rest are summarised
MAX_ISSUES_PER_KIND = 20
_CHUNK_BYTES = 256 << 10          # small enough for the temporaries to stay in cache
#: files at least this large are mapped (where the platform can populate a shared map)
_MAP_BYTES = 1 << 20
_MAP_FLAGS = (mmap.MAP_SHARED | mmap.MAP_POPULATE) if hasattr(mmap, "MAP_POPULATE") else 0


class CardError(ValueError):
    """The file is not a card at all (or cannot be read)."""


@dataclass(frozen=True)
class Event:
    """An event line ``!name,key=value,...`` of a session."""

    line: int
    name: str
    fields: dict

    def int_field(self, key: str, default: int | None = None) -> int | None:
        try:
            return int(self.fields[key])
        except (KeyError, ValueError):
            return default


@dataclass(frozen=True)
class CardStats:
    lines: int = 0
    samples: int = 0
    damaged_lines: int = 0
    blank_lines: int = 0
    unwritten_bytes: int = 0
    events: int = 0
    sessions: int = 0


@dataclass(frozen=True)
class Session:
    """One session of a card: header metadata, raw counts and events.

    ``raw[col]`` holds the counts of each data column exactly as read (values
    outside ``range`` are kept and reported). ``lines`` gives each sample's
    1-based line number. ``number`` is the header's ``session=`` (0 for samples
    found before any header).
    """

    source: str
    index: int
    number: int
    header_line: int | None
    header_ok: bool
    format: int | None
    fw: str | None
    sensors: dict
    nominal_rate_hz: float | None
    mount: dict
    offset_m: tuple
    columns: tuple
    units: dict
    scale: dict
    range: dict
    seq: np.ndarray
    t_us: np.ndarray
    raw: dict
    lines: np.ndarray
    events: tuple
    keep: np.ndarray            # bool: False for samples whose time is not after the previous
    issues: tuple = ()
    header: dict = field(default_factory=dict)

    @property
    def n(self) -> int:
        return int(self.seq.shape[0])

    def to_recording(self, *, mount=None) -> Recording:
        """SI units (the header's scales), disc frame (``#mount`` or ``mount``).

        Samples whose time is not after the previous one (reported when the
        card was read) are left out so that ``t_s`` is strictly increasing.
        Raw values outside ``#range`` are clamped to it and marked clipped.
        """
        m = mount_matrix(mount) if mount is not None else mount_matrix(self.mount)
        keep = self.keep
        n = int(np.count_nonzero(keep))

        perm = [int(np.flatnonzero(m[i])[0]) for i in range(3)]
        sign = [float(m[i, perm[i]]) for i in range(3)]
        all_kept = bool(keep.all())

        def block(cols):
            if not all(c in self.raw for c in cols):
                return None, None
            vals = np.empty((n, 3), dtype=np.float64)
            clip = np.zeros((n, 3), dtype=bool)
            for i in range(3):              # disc axis i = sign * sensor axis perm[i]
                c = cols[perm[i]]
                r = self.raw[c] if all_kept else self.raw[c][keep]
                lo, hi = self.range.get(c, (None, None))
                if lo is not None:
                    out_lo, out_hi = r <= lo, r >= hi
                    clip[:, i] = out_lo | out_hi
                    if r.size and (r.min() < lo or r.max() > hi):
                        r = np.clip(r, lo, hi)
                np.multiply(r, sign[i] * self.scale[c], out=vals[:, i])
            return vals, clip

        acc, acc_clip = block(cw.ACC_COLS)
        gyro, gyro_clip = block(cw.GYRO_COLS)
        mag, _ = block(cw.MAG_COLS)
        if acc is None:
            acc, acc_clip = np.full((n, 3), np.nan), np.zeros((n, 3), bool)
        if gyro is None:
            gyro, gyro_clip = np.full((n, 3), np.nan), np.zeros((n, 3), bool)
        limit = None
        lims = []
        for c in cw.GYRO_COLS:
            if c in self.range and c in self.scale:
                lo, hi = self.range[c]
                lims.append(min(abs(lo), abs(hi)) * self.scale[c])
        if lims:
            limit = float(min(lims))
        meta = {"format": self.format, "fw": self.fw, "sensors": self.sensors,
                "mount": self.mount, "offset_m": self.offset_m, "columns": self.columns,
                "scale": self.scale, "range": self.range, "header_ok": self.header_ok,
                "header_line": self.header_line, "lines": self.lines[keep]}
        return Recording(
            source=self.source, session=self.number,
            t_s=self.t_us[keep].astype(np.float64) / 1e6, seq=self.seq[keep].astype(np.int64),
            acc_mps2=acc, gyro_rad_s=gyro, mag_T=mag, acc_clip=acc_clip, gyro_clip=gyro_clip,
            nominal_rate_hz=self.nominal_rate_hz, gyro_limit_rad_s=limit, meta=meta,
            events=self.events)


@dataclass(frozen=True)
class Card:
    source: str
    sessions: list
    issues: list
    stats: CardStats

    def recordings(self) -> list[Recording]:
        return [s.to_recording() for s in self.sessions]


# --------------------------------------------------------------------------- mounting

_AXES = {"x": 0, "y": 1, "z": 2}
_MOUNT_RE = re.compile(r"^([+-]?)([xyz])$")


def mount_matrix(mount) -> np.ndarray:
    """3x3 matrix M with disc = M @ sensor from a mount description.

    ``mount`` is a dict ``{"x": "+x", "y": "-y", "z": "-z"}`` (which signed
    sensor axis points along each disc axis), a string ``"+x,-y,-z"`` or
    ``"x=+x,y=-y,z=-z"``, or None (identity). Raises ValueError when it is not
    a proper rotation.
    """
    if mount is None:
        return np.eye(3)
    if isinstance(mount, str):
        parts = [p.strip() for p in mount.split(",") if p.strip()]
        if all("=" in p for p in parts):
            mount = dict(p.split("=", 1) for p in parts)
        elif len(parts) == 3:
            mount = dict(zip("xyz", parts, strict=True))
        else:
            raise ValueError(f"mount {mount!r}: expected '+x,+y,+z' or 'x=+x,y=+y,z=+z'")
    m = np.zeros((3, 3))
    for i, axis in enumerate("xyz"):
        spec = str(mount.get(axis, "")).strip().lower()
        mm = _MOUNT_RE.match(spec)
        if not mm:
            raise ValueError(f"mount: disc axis {axis} = {spec!r}: expected one of +x -x +y -y "
                             "+z -z")
        m[i, _AXES[mm.group(2)]] = -1.0 if mm.group(1) == "-" else 1.0
    if not np.allclose(np.abs(m).sum(axis=0), 1) or not np.isclose(np.linalg.det(m), 1.0):
        raise ValueError(f"mount {dict(mount)}: not a rotation (each sensor axis once, "
                         "right-handed)")
    return m


# --------------------------------------------------------------------------- byte tables

_HEXVAL = np.full(256, -1, dtype=np.int16)
for _i, _c in enumerate(b"0123456789ABCDEF"):
    _HEXVAL[_c] = _i
#: sample lines longer than this go to the per-line path (the packed counts stay exact)
_MAX_FAST_LINE = 1 << 16
_UNWRITTEN = np.zeros(256, dtype=bool)
_UNWRITTEN[0] = _UNWRITTEN[255] = True

K_BLANK, K_DAMAGED, K_HEADER, K_EVENT, K_SAMPLE, K_OTHER, K_UNWRITTEN = range(7)
_NUM_RE = re.compile(rb"^-?[0-9]{1,18}$")


def _line_ok(body_and_tail: bytes) -> tuple[bool, str]:
    """(valid, reason) for one line without its newline (slow path)."""
    if len(body_and_tail) < 4 or body_and_tail[-3:-2] != b"*":
        return False, "no checksum (line does not end in *HH)"
    hh = body_and_tail[-2:]
    if not all(c in b"0123456789ABCDEF" for c in hh):
        return False, f"bad checksum digits {hh!r}"
    x = cw.checksum(body_and_tail[:-3])
    if x != int(hh, 16):
        return False, f"checksum mismatch (line says {hh.decode()}, computed {x:02X})"
    return True, ""


# --------------------------------------------------------------------------- issue log


class _IssueLog:
    def __init__(self, source: str):
        self.source = source
        self.items: list[tuple[int, Issue]] = []
        self._counts: dict = defaultdict(int)
        self._first: dict = {}

    def add(self, severity: str, line: int | None, message: str, kind: str | None = None,
            scope: int = -2) -> None:
        if kind is not None:
            key = (scope, kind)
            self._counts[key] += 1
            if self._counts[key] > MAX_ISSUES_PER_KIND:
                self._first.setdefault(key, (line, severity, message))
                return
        self.items.append((line if line is not None else 0,
                           Issue(self.source, line, severity, message)))

    def add_bulk(self, severity: str, kind: str, scope: int, items, line_of, msg_of) -> None:
        """One issue per item, at most MAX_ISSUES_PER_KIND listed; the rest only counted
        (items is a sequence; line_of / msg_of are called for the listed ones only)."""
        total = len(items)
        head = items[:MAX_ISSUES_PER_KIND + 1]
        for it in head:
            self.add(severity, line_of(it), msg_of(it), kind=kind, scope=scope)
        if total > len(head):
            self._counts[(scope, kind)] += total - len(head)

    def finish(self) -> list[Issue]:
        for key, (line, sev, _msg) in self._first.items():
            more = self._counts[key] - MAX_ISSUES_PER_KIND
            scope, kind = key
            where = f"session {scope}: " if scope >= 0 else ""
            self.items.append((line or 0, Issue(
                self.source, line, sev,
                f"{where}{more} more '{kind}' problems like the above, the next at this line "
                "(not listed one by one)")))
        self.items.sort(key=lambda p: p[0])
        return [i for _, i in self.items]


# --------------------------------------------------------------------------- reading


def _read_bytes(path_or_file) -> tuple[bytes, str]:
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
    data_key: int | None = None
    events: list = field(default_factory=list)
    slow: list = field(default_factory=list)     # (key, line, body)
    header_keys: list = field(default_factory=list)


def read_card(path_or_file, *, scales: dict | None = None, mount=None) -> Card:
    """Read every session of a card file. See the module docstring.

    ``scales`` (column -> SI units per count) is used for samples without a
    usable header (missing or truncated); without it the defaults of the
    standard configuration (gyro 2000 dps, accel 16 g HR, mag 1.3 gauss) are
    used. ``mount`` (see :func:`mount_matrix`) overrides the header's
    ``#mount`` for every session. Raises :class:`CardError` if the file is
    not a card at all.
    """
    blob, source = _read_bytes(path_or_file)
    if mount is not None:
        mount_matrix(mount)          # validate early: a usage error, not a card problem
    return _Reader(blob, source, scales, mount).run()


class _Reader:
    def __init__(self, blob: bytes, source: str, scales, mount):
        self.blob = blob
        self.data = np.frombuffer(blob, dtype=np.uint8)
        self.source = source
        self.user_scales = dict(scales) if scales else None
        self.user_mount = mount
        self.log = _IssueLog(source)

    # ---------------------------------------------------------------- pass 1: lines
    def _scan(self) -> None:
        """Split lines and classify them, one chunk of whole lines at a time.

        Sets starts / ends (line without its newline and a trailing CR), body_end
        (where ``*HH`` begins, or the line end when there is none) and kind.
        """
        d = self.data
        size = d.size
        nl_total = sum(int(np.count_nonzero(d[i:i + _CHUNK_BYTES] == 10))
                       for i in range(0, size, _CHUNK_BYTES))
        nlines = nl_total + (1 if size and d[-1] != 10 else 0)
        pos = np.int32 if size < 2**31 - 2**26 else np.int64    # byte offsets
        self.starts = np.empty(nlines, dtype=pos)
        self.body_end = np.empty(nlines, dtype=pos)
        self.kind = np.empty(nlines, dtype=np.uint8)
        self.nlines = nlines
        self.last_has_nl = True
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
                self.last_has_nl = False
            del nlr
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
            kind = self.kind[line:line + st.size]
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
            np.add(st, k, out=self.starts[line:line + st.size])
            np.add(body_end, k, out=self.body_end[line:line + st.size])
            line += st.size
            k = k2

    # ---------------------------------------------------------------- structural walk
    def _line_bytes(self, i: int) -> bytes:
        """Line i without its newline and a CR before it."""
        a = int(self.starts[i])
        if i + 1 < self.nlines:
            b = int(self.starts[i + 1]) - 1
        else:
            b = len(self.blob) - (1 if self.last_has_nl else 0)
        if b > a and self.blob[b - 1] == 13:
            b -= 1
        return self.blob[a:b]

    def run(self) -> Card:
        self._scan()
        kind = self.kind
        n = self.nlines
        recs: list[_Rec] = []
        self.unwritten_bytes = 0
        self.extra_damaged = 0
        damaged_flag = kind == K_DAMAGED
        # lines holding NUL/0xFF bytes: split into written pieces
        for i in np.flatnonzero(kind == K_UNWRITTEN).tolist():
            self._unwritten_line(i, recs, damaged_flag)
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
        out = [self._finish_session(sb) for sb in sessions]
        out = [replace(s, index=k) for k, s in enumerate(x for x in out if x is not None)]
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

    def _unwritten_line(self, i: int, recs: list, damaged_flag: np.ndarray) -> None:
        line = self._line_bytes(i)
        pieces = re.split(rb"[\x00\xff]+", line)
        self.unwritten_bytes += len(line) - sum(len(p) for p in pieces)
        self.log.add("info", i + 1, f"{len(line) - sum(len(p) for p in pieces)} unwritten "
                     "bytes (NUL/0xFF: space the recorder never reached) skipped",
                     kind="unwritten")
        for sub, p in enumerate(pieces):
            if not p.strip():
                continue
            ok, why = _line_ok(p)
            if not ok:
                self.extra_damaged += 1
                self.log.add("warning", i + 1, f"truncated or damaged text next to unwritten "
                             f"space (power cut?), skipped: {why}", kind="damaged")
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
        if run_b[-1] == last and run_a[-1] == last and not self.last_has_nl:
            _ok, why = _line_ok(self._line_bytes(last))
            self.log.add("warning", last + 1, "truncated last line (power cut?), skipped: "
                         + why)
            run_a, run_b = run_a[:-1], run_b[:-1]

        def msg(k):
            a, b = int(run_a[k]), int(run_b[k])
            _ok, why = _line_ok(self._line_bytes(a))
            if a == b:
                return f"damaged line skipped: {why}"
            return f"{b - a + 1} damaged lines skipped (lines {a + 1}-{b + 1}; the first: {why})"

        self.log.add_bulk("warning", "damaged", -2, np.arange(run_a.size),
                          lambda k: int(run_a[k]) + 1, msg)

    def _report_blank(self) -> None:
        blank = self.kind == K_BLANK
        if not blank.any():
            return
        idx = np.flatnonzero(blank)
        brk = np.flatnonzero(np.diff(idx) > 1)
        run_a = idx[np.concatenate(([0], brk + 1))]
        run_b = idx[np.concatenate((brk, [idx.size - 1]))]
        self.log.add_bulk("info", "blank", -2, np.arange(run_a.size),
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
                parts = text.split(",")
                tag = parts[0]
                if tag == "#DFR":
                    cur = _SessionBuild(index=len(sessions), dfr_key=r.key, header_line=r.line)
                    sessions.append(cur)
                    cur.hdr["#DFR"] = (r.line, _fields(parts[1:])[0])
                    continue
                if cur is pre:
                    self.log.add("warning", r.line, f"header line {tag} before any #DFR line "
                                 "(damaged or missing): used for the samples before the first "
                                 "#DFR", kind="orphan-header")
                cur.header_keys.append(r.key)
                if cur.data_key is not None and r.key > cur.data_key:
                    self.log.add("warning", r.line, f"header line {tag} after #data "
                                 "(header interleaved with data): used only for keys the "
                                 "header did not give", kind="interleaved")
                if tag == "#data":
                    if cur.data_key is None:
                        cur.data_key = r.key
                    continue
                if tag == "#sensor":
                    f, _ = _fields(parts[1:])
                    name = f.get("name", f"sensor{len(cur.sensors)}")
                    cur.sensors.setdefault(name, f)
                    continue
                if tag == "#columns":
                    val = [p.strip() for p in parts[1:]]
                else:
                    val = _fields(parts[1:])[0]
                if tag in cur.hdr:
                    if cur.hdr[tag][1] != val:
                        self.log.add("warning", r.line, f"second {tag} line in the session "
                                     f"header differs from line {cur.hdr[tag][0]}: ignored")
                    continue
                cur.hdr[tag] = (r.line, val)
            elif r.kind == K_EVENT:
                parts = text[1:].split(",")
                f, bad = _fields(parts[1:])
                if bad:
                    self.log.add("warning", r.line, f"event !{parts[0]}: fields without '=' "
                                 f"{bad} ignored")
                cur.events.append(Event(r.line, parts[0], f))
                if cur is pre:
                    self.log.add("warning", r.line, f"event !{parts[0]} before any session "
                                 "header", kind="orphan-event")
            elif r.kind == K_SAMPLE:
                cur.slow.append((r.key, r.line, r.body))
            else:
                self.log.add("warning", r.line, f"line of unknown type (starts with "
                             f"{text[:1]!r}) ignored", kind="unknown-line")
        # bulk sample lines -> sessions by position
        sample_idx = np.flatnonzero(self.kind == K_SAMPLE)
        dfr_keys = np.array([s.dfr_key for s in sessions], dtype=np.int64)
        # a sample line belongs to the last session whose #DFR key is <= its key (i * 4)
        cut = np.searchsorted(sample_idx, (dfr_keys + 3) // 4).tolist()
        self.bulk_by_session = {}
        for sid, (a, b) in enumerate(zip([0] + cut, cut + [sample_idx.size], strict=True)):
            if b > a:
                self.bulk_by_session[sid - 1] = sample_idx[a:b]
        # slow samples recorded in the walk belong to the session current at that time
        out = [pre] + sessions
        return out

    # ---------------------------------------------------------------- per session
    def _header_config(self, sb: _SessionBuild):
        """columns, scale, range, units, mount, rate from the header (with defaults)."""
        sid = sb.index
        hdr = sb.hdr
        missing = []
        cols = None
        if "#columns" in hdr:
            cols = tuple(hdr["#columns"][1])
            if len(cols) < 2 or cols[0] != "seq" or cols[1] != "t_us":
                self.log.add("warning", hdr["#columns"][0], "#columns does not start with "
                             "seq,t_us: the first two columns are read as seq and t_us")
            if len(set(cols)) != len(cols):
                self.log.add("warning", hdr["#columns"][0], "#columns repeats a name")
        else:
            missing.append("#columns")
        has_mag = sb.sensors.get("mag", {}).get("status") != "absent"
        defaults_cfg = cw.DEFAULT_CONFIG if has_mag else cw.SensorConfig(mag_gain_gauss=None)
        scale = {}
        rng = {}
        if cols is None:
            cols = defaults_cfg.columns
            nc = self._common_commas(sid)
            if nc is not None and nc + 1 == len(cw.COLUMNS_6DOF):
                cols = cw.COLUMNS_6DOF
        data_cols = cols[2:]
        for group, what in ((cw.ACC_COLS, "accelerometer"), (cw.GYRO_COLS, "gyro")):
            lacking = [c for c in group if c not in data_cols]
            if lacking:
                self.log.add("warning", hdr["#columns"][0] if "#columns" in hdr else None,
                             f"no column {','.join(lacking)}: the {what} of this session is "
                             "unknown (NaN in the recording)")
        fallback = self._fallback_scales(sb)
        if "#scale" in hdr:
            line, f = hdr["#scale"]
            for c in data_cols:
                try:
                    v = float(f[c])
                    if not np.isfinite(v) or v <= 0:
                        raise ValueError
                    scale[c] = v
                except (KeyError, ValueError):
                    if c in fallback:
                        scale[c] = fallback[c]
                    self.log.add("warning", line, f"#scale has no usable value for column {c}"
                                 + (f": using {fallback[c]:.7g}" if c in fallback else ""))
        else:
            missing.append("#scale")
            scale = {c: fallback[c] for c in data_cols if c in fallback}
        dflt_rng = defaults_cfg.ranges()
        if "#range" in hdr:
            line, f = hdr["#range"]
            for c in data_cols:
                try:
                    lo, hi = (int(x) for x in f[c].split(":"))
                    if lo >= hi:
                        raise ValueError
                    rng[c] = (lo, hi)
                except (KeyError, ValueError):
                    if c in dflt_rng:
                        rng[c] = dflt_rng[c]
                    self.log.add("warning", line, f"#range has no usable value for column {c}")
        else:
            missing.append("#range")
            rng = {c: dflt_rng[c] for c in data_cols if c in dflt_rng}
        mount = dict(cw.DEFAULT_MOUNT)
        offset = (0.0, 0.0, 0.0)
        if "#mount" in hdr:
            line, f = hdr["#mount"]
            try:
                mount_matrix(f)
                mount = {a: f[a] for a in "xyz"}
            except ValueError as exc:
                self.log.add("warning", line, f"#mount unusable ({exc}): sensor frame taken "
                             "as the disc frame")
            try:
                offset = tuple(float(f.get(f"offset_{a}_m", 0)) for a in "xyz")
            except ValueError:
                self.log.add("warning", line, "#mount offsets are not numbers: taken as 0")
        elif sb.index >= 0:
            missing.append("#mount")
        rate = None
        if "#rate" in hdr:
            try:
                rate = float(hdr["#rate"][1]["nominal_hz"])
                if not (np.isfinite(rate) and rate > 0):
                    raise ValueError
            except (KeyError, ValueError):
                rate = None
                self.log.add("warning", hdr["#rate"][0], "#rate has no usable nominal_hz")
        units = hdr.get("#units", (None, {}))[1]
        return cols, scale, rng, units, mount, offset, rate, missing

    def _fallback_scales(self, sb) -> dict:
        cfg = cw.DEFAULT_CONFIG
        fs = sb.sensors
        try:
            g = int(float(fs.get("gyro", {}).get("fs_dps", 2000)))
            a = int(float(fs.get("accel", {}).get("fs_g", 16)))
            mg = fs.get("mag", {}).get("gain_gauss")
            cfg = cw.SensorConfig(gyro_fs_dps=g, accel_fs_g=a,
                                  mag_gain_gauss=1.3 if mg is None else float(mg))
        except (ValueError, TypeError):
            cfg = cw.DEFAULT_CONFIG
        out = cfg.scales()
        if self.user_scales:
            out.update(self.user_scales)
        return out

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
        cols, scale, rng, units, mount, offset, rate, missing = self._header_config(sb)
        number = 0
        fmt = None
        fw = None
        if sb.index < 0:
            first = int(bulk[0]) + 1 if bulk.size else (sb.slow[0][1] if sb.slow else None)
            using = "the scales given by the caller" if self.user_scales else (
                "default scales (gyro 2000 dps, accel 16 g HR, mag 1.3 gauss)")
            if "#scale" in sb.hdr:
                using = f"the #scale line at line {sb.hdr['#scale'][0]}"
            elif missing and sb.hdr:
                using += f" for {', '.join(missing)}"
            missing = []
            if bulk.size or sb.slow:
                self.log.add("warning", first, "sample lines before any session header "
                             f"(missing header): read with columns {','.join(cols)} and {using}")
        else:
            f = sb.hdr["#DFR"][1]
            try:
                number = int(f.get("session", sb.index + 1))
            except ValueError:
                number = sb.index + 1
                self.log.add("warning", sb.header_line, "#DFR session= is not a number")
            try:
                fmt = int(f.get("format", ""))
            except ValueError:
                fmt = None
            if fmt != cw.FORMAT_VERSION:
                self.log.add("warning", sb.header_line, f"card format {f.get('format')!r} is "
                             f"not {cw.FORMAT_VERSION}: read as format {cw.FORMAT_VERSION}")
            fw = f.get("fw")
            if sb.data_key is None:
                self.log.add("warning", sb.header_line, f"header of session {number} is "
                             "truncated (no #data line)")
            if missing:
                using = "the caller's scales" if self.user_scales else "default values"
                self.log.add("warning", sb.header_line, f"session {number} header lacks "
                             f"{', '.join(missing)}: using {using}")
        if self.user_mount is not None:
            mount = self.user_mount if isinstance(self.user_mount, dict) else {
                a: v for a, v in zip("xyz", _mount_spec(self.user_mount), strict=True)}
        ncol = len(cols)
        # samples before #data of their session: interleaved header
        if sb.data_key is not None and bulk.size:
            early = bulk[:int(np.searchsorted(bulk, (sb.data_key + 3) // 4))]
            for i in early[:MAX_ISSUES_PER_KIND].tolist():
                self.log.add("warning", i + 1, "sample line inside the session header (header "
                             "interleaved with data): kept", kind="sample-in-header", scope=sid)
        # bulk lines straight into per-column arrays (no (n, ncol) table in memory)
        outs = [np.zeros(bulk.size, dtype=np.int64), np.zeros(bulk.size, dtype=np.int64)]
        outs += [np.zeros(bulk.size, dtype=np.int32) for _ in cols[2:]]
        bad_fast = _parse_samples(self.data, self.starts, self.body_end, bulk, ncol, outs)
        slow_items = [(int(i) * 4, int(i) + 1, self.blob[int(self.starts[i]):
                                                         int(self.body_end[i])])
                      for i in bulk[bad_fast].tolist()]
        slow_items += sb.slow
        any_bad = bool(bad_fast.any())
        good_fast = bulk[~bad_fast] if any_bad else bulk
        if any_bad:
            outs = [o[~bad_fast] for o in outs]
        sk, sr, sl = [], [], []
        for key, line, body in slow_items:
            parts = body.split(b",")
            if len(parts) != ncol:
                self.log.add("warning", line, f"wrong number of columns: expected {ncol}, got "
                             f"{len(parts)}: line skipped", kind="columns", scope=sid)
                continue
            badtok = next((j for j, p in enumerate(parts) if not _NUM_RE.match(p)), None)
            if badtok is not None:
                self.log.add("warning", line, f"column {cols[badtok]}: {parts[badtok][:20]!r} "
                             "is not an integer: line skipped", kind="bad-number", scope=sid)
                continue
            sk.append(key)
            sr.append([int(p) for p in parts])
            sl.append(line)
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
        seq, t_us = outs[0], outs[1]
        raw = dict(zip(cols[2:], outs[2:], strict=True))
        del outs
        keep = self._check_samples(sid, number, seq, t_us, raw, rng, line_no, sb.events)
        return Session(
            source=self.source, index=sid, number=number, header_line=sb.header_line,
            header_ok=(sb.index >= 0 and not missing and sb.data_key is not None),
            format=fmt, fw=fw, sensors=sb.sensors, nominal_rate_hz=rate, mount=mount,
            offset_m=offset, columns=tuple(cols), units=dict(units), scale=scale, range=rng,
            seq=seq, t_us=t_us, raw=raw, lines=line_no.astype(np.int64, copy=False),
            events=tuple(sb.events), keep=keep,
            header={k: v[1] for k, v in sb.hdr.items()})

    def _check_samples(self, sid, number, seq, t_us, raw, rng, line_no, events) -> np.ndarray:
        n = seq.size
        keep = np.ones(n, dtype=bool)
        if n == 0:
            return keep
        lg = self.log
        # time order: drop samples not after the running maximum
        if bool(np.all(t_us[1:] > t_us[:-1])):     # the usual case: nothing to drop
            runmax = t_us
            back = np.zeros(0, dtype=np.int64)
        else:
            runmax = np.maximum.accumulate(t_us)
            back = np.zeros(n, dtype=bool)
            back[1:] = t_us[1:] <= runmax[:-1]
            keep &= ~back
            back = np.flatnonzero(back)

        def time_msg(i):
            what = "duplicated" if t_us[i] == runmax[i - 1] else "going backwards"
            return (f"t_us {t_us[i]} {what} (previous {runmax[i - 1]}): sample left out of "
                    "the recording")

        lg.add_bulk("warning", "time", sid, back, lambda i: int(line_no[i]), time_msg)
        # sequence numbers
        steps = _odd_steps(seq)                 # i where seq[i + 1] - seq[i] != 1
        d_odd = seq[steps + 1] - seq[steps]

        def seq_msg(i):
            what = "duplicated" if seq[i + 1] == seq[i] else "going backwards"
            return f"seq {seq[i + 1]} {what} (previous {seq[i]})"

        lg.add_bulk("warning", "seq", sid, steps[d_odd <= 0],
                    lambda i: int(line_no[i + 1]), seq_msg)
        # gaps, and the !lost events that account for them (count summed over the events
        # whose from_seq lies in the gap)
        lost = [e for e in events if e.name == "lost"
                and e.int_field("from_seq") is not None and e.int_field("count") is not None]
        lost.sort(key=lambda e: e.int_field("from_seq"))
        fs = np.array([e.int_field("from_seq") for e in lost], dtype=np.int64)
        cum = np.concatenate(([0], np.cumsum([e.int_field("count") for e in lost],
                                             dtype=np.int64)))
        gi = steps[d_odd > 1]
        ga, gb = seq[gi] + 1, seq[gi + 1]
        lo = np.searchsorted(fs, ga, side="left")
        hi = np.searchsorted(fs, gb, side="left")
        recorded = cum[hi] - cum[lo]
        used = np.zeros(len(lost) + 1, dtype=np.int64)
        np.add.at(used, lo, 1)
        np.add.at(used, hi, -1)
        used = np.cumsum(used)[:len(lost)] > 0
        match = recorded == (gb - ga)

        def gap_line(k):
            return int(line_no[gi[k] + 1])

        def lost_msg(k):
            reasons = sorted({e.fields.get("reason", "?") for e in lost[lo[k]:hi[k]]})
            return (f"{gb[k] - ga[k]} samples lost (seq {ga[k]}..{gb[k] - 1}), recorded by "
                    f"!lost ({', '.join(reasons)})")

        def gap_msg(k):
            la, lb = int(line_no[gi[k]]), int(line_no[gi[k] + 1])
            dmg = int(np.count_nonzero(self.damaged_flag[la:lb - 1]))
            extra = f"; {dmg} damaged line(s) in between" if dmg else ""
            rec = int(recorded[k])
            note = f", !lost accounts for {rec}" if rec else " without a matching !lost"
            return (f"seq gap: {gb[k] - ga[k]} samples missing (seq {ga[k]}..{gb[k] - 1})"
                    f"{note}{extra}")

        lg.add_bulk("info", "lost", sid, np.flatnonzero(match), gap_line, lost_msg)
        lg.add_bulk("warning", "gap", sid, np.flatnonzero(~match), gap_line, gap_msg)
        lg.add_bulk("warning", "lost-unmatched", sid, [e for e, u in zip(lost, used,
                                                                        strict=True) if not u],
                    lambda e: e.line,
                    lambda e: (f"!lost event (from_seq={e.fields.get('from_seq')}, count="
                               f"{e.fields.get('count')}) matches no gap in seq"))
        # ranges
        for c, col in raw.items():
            if c not in rng:
                continue
            lo_c, hi_c = rng[c]
            if col.size and (col.min() < lo_c or col.max() > hi_c):
                out = np.flatnonzero((col < lo_c) | (col > hi_c))
            else:
                out = np.zeros(0, dtype=np.int64)
            lg.add_bulk("warning", "range", sid, out, lambda i: int(line_no[i]),
                        lambda i, c=c, col=col, lo_c=lo_c, hi_c=hi_c: (
                            f"column {c}: {col[i]} outside #range {lo_c}:{hi_c} (clamped and "
                            "marked clipped)"))
        return keep


def _odd_steps(x: np.ndarray) -> np.ndarray:
    """Indices i where x[i + 1] - x[i] != 1 (in pieces: no whole-array difference)."""
    step = 1 << 16
    out = []
    for a in range(0, x.size - 1, step):
        b = min(a + step, x.size - 1)
        nz = np.flatnonzero((x[a + 1:b + 1] - x[a:b]) != 1)
        if nz.size:
            out.append(nz + a)
    return np.concatenate(out) if out else np.zeros(0, dtype=np.int64)


def _mount_spec(s) -> list[str]:
    m = mount_matrix(s)
    out = []
    for i in range(3):
        j = int(np.flatnonzero(m[i])[0])
        out.append(("-" if m[i, j] < 0 else "+") + "xyz"[j])
    return out


def _parse_bulk(data, starts, body_end, idx, ncol, outs):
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
        b = int(np.searchsorted(s_all, int(s_all[a]) + _CHUNK_BYTES, side="right"))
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
        v = _fromstring_lines(buf, s, e, line_bad, ncol)
        if v is None:
            line_bad |= _strict_bad(buf, s, e)
            v = _fromstring_lines(buf, s, e, line_bad, ncol)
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


def _fromstring_lines(buf, s, e, line_bad, ncol):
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
# words (no Python per line). Every other line goes to _parse_bulk, which decides what
# it is; so each line is read the same whichever path takes it.

_LITTLE = np.little_endian
_ONES = (1 << 64) - 1
#: keep the top k bytes of a little-endian word (the last k characters of a window)
_TOP_BYTES = np.array([0] + [_ONES ^ ((1 << (8 * (8 - k))) - 1) for k in range(1, 9)],
                      dtype=np.uint64)
#: keep the low r bytes of a word (the first r characters of a window)
_LOW_BYTES = np.array([(1 << (8 * r)) - 1 for r in range(8)], dtype=np.uint64)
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


def _parse_samples(data, starts, body_end, idx, ncol, outs):
    """Like _parse_bulk (same contract and results): plain lines by digit arithmetic,
    the rest through _parse_bulk."""
    n = idx.size
    careful = np.zeros(n, dtype=bool)
    if n == 0:
        return careful
    if not _LITTLE:
        return _parse_bulk(data, starts, body_end, idx, ncol, outs)
    step = max(int(_CHUNK_BYTES * _STEP), 1)
    pend, pend_a, pend_n = [], 0, 0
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
            careful[rows[ok]] = True
            rows = rows[~ok]
            if rows.size == 0:
                vals, ok, most = np.zeros((ncol, 0), np.int64), np.zeros(0, bool), None
            else:                               # their bytes now lie in the gaps
                vals, ok, most = _fast_chunk(data, s[rows - a], e[rows - a], ncol)
        if not ok.all():
            rows = np.arange(a, b) if rows is None else rows
            careful[rows[~ok]] = True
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
    if careful.any():
        sub = np.flatnonzero(careful)
        part = [np.zeros(sub.size, dtype=o.dtype) for o in outs]
        bad[sub] = _parse_bulk(data, starts, body_end, idx[sub], ncol, part)
        for o, p in zip(outs, part, strict=True):
            o[sub] = p
    return bad
