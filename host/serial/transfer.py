"""The chunked ``get`` of a file (docs/serial-protocol.md), as a state object.

``ChunkedGet`` holds everything a transfer knows: where the verified bytes
end, the part-sector not yet delivered, the restart counts. It does no I/O;
``SerialLink.get`` sends the lines ``request()`` gives and feeds each reply
line to ``on_line`` (which hands it to ``on_begin``, ``on_data``, ``on_ok`` or
``on_err``) and, in the binary mode (``bget``, when the recorder's ``id``
announces it), each frame line to ``on_frame``. Every handler returns a
``Verdict`` saying what comes next: read on, the request is done, stop at a
blank sector, resume at the last good offset (``resume`` counts it, or says
why it is time to give up), give up, or the recorder refused. Nothing is
raised for the protocol's own turns.

Bytes go through ``_Sink``: to a file or into memory, a run of NULs held back
while trimming (so a trimmed transfer ends at its last data byte), and a
mark to take back the bytes of a request whose total CRC-32 does not match.
"""

from __future__ import annotations

import enum
import logging
import struct
import zlib
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import BinaryIO

from host.serial.protocol import DAMAGED_COMMAND, SECTOR_BYTES, is_stray, parse_kv

log = logging.getLogger(__name__)

MAX_RESUMES_IN_ALL = 10000  # a bound even for a link that always gets a little further


@dataclass(frozen=True)
class Transfer:
    """What ``get`` fetched."""

    name: str
    offset: int
    length: int          # bytes delivered
    file_size: int       # the size the recorder reported
    crc32: int           # of the bytes delivered
    resumes: int         # times the transfer was restarted from the last good offset
    trimmed: bool        # stopped at a blank (never written) sector
    data: bytes = field(repr=False, default=b"")
    blank_at: int | None = None  # where that blank sector starts (a file offset)
    binary: bool = False         # came as bget frames (else hex data lines)


class Step(enum.Enum):
    """What the reader of a transfer does next."""

    MORE = "more"          # read the next line of this request
    DONE = "done"          # the request ended, every byte verified
    TRIMMED = "trimmed"    # a blank sector came: stop the recorder, the transfer is over
    RETRY = "retry"        # resume at the last good offset (call ``resume`` first)
    FAIL = "fail"          # the transfer cannot be made good: give up
    REFUSED = "refused"    # the recorder answered ``err``: the reason is its line


@dataclass(frozen=True)
class Verdict:
    step: Step
    reason: str = ""       # for RETRY and FAIL what went wrong, for REFUSED the err line


_MORE = Verdict(Step.MORE)


def _retry(reason: str) -> Verdict:
    return Verdict(Step.RETRY, reason)


def _is_blank(block: bytes | bytearray) -> bool:
    return block.count(0) == len(block) or block.count(0xFF) == len(block)


def _first_blank_sector(data: bytes) -> int | None:
    """Where the first blank sector of ``data`` (whole sectors) starts, or
    None. Card text holds no NUL and no 0xFF byte: two scans say so."""
    if 0 not in data and 0xFF not in data:
        return None
    for i in range(0, len(data), SECTOR_BYTES):
        if _is_blank(data[i:i + SECTOR_BYTES]):
            return i
    return None


FRAME_SYNC = 0x02        # the first byte of a ``bget`` frame line (STX)
_ESC = 0x1B
# stuffed bytes (ESC, b ^ 0x40) back to what they were; ESC itself last, so a
# decoded ESC never pairs with the byte after it
_UNSTUFF = [(bytes([_ESC, b ^ 0x40]), bytes([b])) for b in (0x0A, 0x0D, 0x03, 0x15, 0x18)]
_UNSTUFF.append((bytes([_ESC, _ESC ^ 0x40]), bytes([_ESC])))
_LF_STUFFED = bytes([_ESC, 0x0A ^ 0x40])
_FRAME = struct.Struct("<IH")
_CRC = struct.Struct("<I")
FRAME_DEFAULT = 512      # the payload of a frame when ``bget`` is asked without FRAME
FLIP = 0x80              # frames asked for with FRAME: every byte XOR this before stuffing
_UNFLIP = bytes(b ^ FLIP for b in range(256))


def parse_frame(raw: bytes | bytearray, pos: int,
                flip: bool = False) -> tuple[int, bytes] | str:
    """(offset, bytes) of a ``bget`` frame line (without its line end) that
    belongs at ``pos`` and whose CRC-32 (over header and payload) matches,
    else what is wrong with it (docs/serial-protocol.md, "bget"). ``flip``:
    a frame of a ``bget`` with FRAME (its bytes XOR 0x80 under the stuffing).

    The frame is worked on in place after its sync byte (offsets + 1): at
    most the unstuffing, the unflipping and the payload are copies."""
    body = raw
    if _ESC in body:
        body = body.replace(_LF_STUFFED, b"\n")  # card text: most often the only one
        if _ESC in body:
            for stuffed, plain in _UNSTUFF:
                body = body.replace(stuffed, plain)
    if flip:
        body = body.translate(_UNFLIP)  # (the sync byte too: it is not looked at)
    size = len(body) - 1
    if size < _FRAME.size + 4:
        return f"short frame ({size} bytes)"
    off, n = _FRAME.unpack_from(body, 1)
    end = 1 + _FRAME.size + n
    if len(body) != end + 4:
        return f"frame of {size} bytes, its header says {_FRAME.size + n + 4}"
    view = memoryview(body)
    if zlib.crc32(view[1:end]) != _CRC.unpack_from(body, end)[0]:
        return f"CRC mismatch in the frame near offset {pos}"
    if off != pos:
        return f"chunk at offset {off}, expected {pos}"
    return off, bytes(view[1 + _FRAME.size:end])


def parse_data(words: list[str], pos: int) -> tuple[int, bytes] | str:
    """(offset, bytes) of a ``data OFFSET CRC HEX`` line that belongs at ``pos``
    with a matching CRC-32, else what is wrong with it."""
    if len(words) != 4 or not words[1].isdigit():
        return f"malformed data line: {' '.join(words)[:80]!r}"
    off = int(words[1])
    if off != pos:
        return f"chunk at offset {off}, expected {pos}"
    try:
        chunk = bytes.fromhex(words[3])
        want = int(words[2], 16)
    except ValueError:
        return f"malformed data line at offset {off}"
    if zlib.crc32(chunk) != want:
        return f"CRC mismatch in the chunk at offset {off}"
    return off, chunk


class ChunkedGet:
    """One file transfer from ``offset`` (``length`` bytes, default: to the end).

    With ``trim_blank`` bytes are delivered a sector at a time, the transfer
    stops at the first sector-aligned 512-byte block that is entirely blank
    (NUL or 0xFF) and trailing NUL bytes are not delivered. ``max_resumes``
    restarts in a row that get no further end it.

    ``sector_prefix``: with ``trim_blank`` and an ``offset`` inside a sector,
    the bytes of that sector before ``offset`` the caller already has (a
    resumed copy); they count for the blank test of that sector but are not
    delivered again."""

    def __init__(self, name: str, offset: int = 0, length: int | None = None, *,
                 out: BinaryIO | None = None, trim_blank: bool = False, max_resumes: int = 5,
                 progress: Callable[[int, int], None] | None = None,
                 sector_prefix: bytes = b"", binary: bool = False,
                 frame: int | None = None) -> None:
        if offset < 0 or (length is not None and length <= 0):
            raise ValueError("offset must be >= 0 and length > 0")
        if sector_prefix and (not trim_blank or len(sector_prefix) != offset % SECTOR_BYTES):
            raise ValueError("sector_prefix must be the bytes from the sector start to offset")
        if frame is not None and (not binary or not 1 <= frame <= 0xFFFF):
            raise ValueError("frame is for binary transfers, 1 to 65535 bytes")
        self.name = name
        self.offset = offset
        self.binary = binary       # bget (binary frames) instead of get (hex lines)
        # bget with FRAME (frames of up to ``frame`` bytes, flipped); None: bget
        # as the first binary firmware knows it (512-byte frames, not flipped)
        self.frame = frame
        self.trim_blank = trim_blank
        self.max_resumes = max_resumes
        self.progress = progress
        self.sink = _Sink(out, hold_zeros=trim_blank)
        self.sector = bytearray(sector_prefix)  # bytes since the last sector boundary
        self.local = len(sector_prefix)  # of them, already the caller's (not delivered again)
        self.pos = offset          # the end of the verified bytes
        self.end: int | None = None if length is None else offset + length
        self.size = -1             # the file's size, as the recorder says
        self.ask = offset          # where the running request started
        self.req_crc = 0           # CRC-32 of the running request's bytes
        self.resumes = 0           # restarts in all
        self.failures = 0          # restarts since the last new verified byte
        self.failed_at = -1        # where the last restart resumed
        self.trimmed = False
        self.blank_at: int | None = None
        self.finished = False

    # ---- requests ------------------------------------------------------------
    def request(self) -> str | None:
        """The ``get`` line to send next (from the first byte not yet
        delivered), or None when the transfer is over."""
        if self.finished or self.trimmed or (self.end is not None and self.pos >= self.end):
            return None
        self.ask = self.pos - len(self.sector) + self.local
        del self.sector[self.local:]
        self.pos = self.ask
        self.sink.mark()
        self.req_crc = 0
        more = "" if self.end is None else f" {self.end - self.pos}"
        if self.frame is not None:
            return f"bget {self.name} {self.pos} {more.strip() or '-'} {self.frame}"
        return f"{'bget' if self.binary else 'get'} {self.name} {self.pos}{more}"

    def resume(self, reason: str) -> str | None:
        """Count a restart after ``reason``; None to go on (logged), else the
        message to give up with (the verified bytes of a part-sector still go
        out first: a caller keeping them can resume from the first byte it lacks)."""
        at = self.pos - len(self.sector) + self.local
        if at > self.failed_at:
            self.failures = 0  # it got further than last time: a fresh count
        self.failed_at = max(self.failed_at, at)
        if self.failures >= self.max_resumes or self.resumes >= MAX_RESUMES_IN_ALL:
            self._deliver_sector()
            return (f"{self.name}: transfer failed after {self.failures} retries at byte {at} "
                    f"({self.resumes} in all): {reason}")
        self.resumes += 1
        self.failures += 1
        if self.frame is not None and self.frame > FRAME_DEFAULT:
            # a noisy link: a damaged byte costs a whole frame, and a big frame
            # is more often hit (16 KB at one error in 20 kB: one in two), so
            # the rest of this transfer asks for frames half as big, down to 512
            self.frame = max(FRAME_DEFAULT, self.frame // 2)
        log.warning("%s: %s; resuming at offset %d", self.name, reason, at)
        return None

    def _deliver_sector(self) -> None:
        """Deliver the verified bytes of the part-sector held (not the caller's own)."""
        if len(self.sector) > self.local:
            self.sink.write(bytes(self.sector[self.local:]))
        self.sector.clear()
        self.local = 0

    def finish(self) -> Transfer:
        """Deliver what is held and say what was fetched."""
        self._deliver_sector()
        self.sink.finish()
        return Transfer(name=self.name, offset=self.offset, length=self.sink.count,
                        file_size=self.size, crc32=self.sink.crc, resumes=self.resumes,
                        trimmed=self.trimmed, data=bytes(self.sink.buf),
                        blank_at=self.blank_at, binary=self.binary)

    # ---- reply lines -----------------------------------------------------------
    def on_line(self, line: str) -> Verdict:
        """One reply line (not empty; stream and note lines already set aside)."""
        w = line.split()
        if w[0] == "ok" and w[1:2] != ["get"]:
            return _MORE  # a stale reply (an extra ``ok id`` of an abort)
        if w[0] == "err":
            return self.on_err(line)
        if w[0] == "begin":
            return self.on_begin(line)
        if w[0] == "data":
            return self.on_data(w)
        if w[:2] == ["ok", "get"]:
            return self.on_ok(w)
        return _retry(f"unexpected line during a transfer: {line[:80]!r}")

    def on_err(self, line: str) -> Verdict:
        if line.startswith("err aborted") or is_stray(line):
            return _MORE
        w = line.split()
        code = w[1] if len(w) > 1 else ""
        if code in DAMAGED_COMMAND or (code == "bad_argument" and " must be " in line):
            # our command line arrived damaged: say it again (the numbers of a
            # request are ours, so a refusal of their form is damage: a lost
            # '*' joins the checksum's digits to the last one, the FRAME)
            return _retry(f"the recorder did not understand the request ({line[:80]!r})")
        return Verdict(Step.REFUSED, line)

    def on_begin(self, line: str) -> Verdict:
        kv = parse_kv(line.split()[1:])
        size, length = kv.get("size"), kv.get("length")
        if (kv.get("offset") != self.pos or not isinstance(size, int)
                or not isinstance(length, int)
                or str(kv.get("name", "")).upper() != self.name.upper()
                or ("frames" in kv) != self.binary
                or not self._frames_ok(kv)):
            return _retry(f"bad begin line: {line[:80]!r}")
        self.size = size
        # The recorder's length is authoritative (it clips to the file) but
        # must be what we asked for where the file allows.
        got_end = self.pos + length
        if self.end is not None and got_end != min(self.end, size):
            return _retry(f"begin announces {length} bytes, asked for "
                          f"{min(self.end, size) - self.pos}")
        self.end = got_end
        return _MORE

    def _frames_ok(self, kv: dict[str, int | str]) -> bool:
        """A binary begin line's ``frames`` (and ``flip``) fit the request:
        at most the FRAME asked for, flipped, or any size for a ``bget``
        without FRAME (not flipped)."""
        if not self.binary:
            return True
        frames = kv.get("frames")
        if not isinstance(frames, int) or frames <= 0:
            return False
        if self.frame is None:
            return "flip" not in kv
        return frames <= self.frame and kv.get("flip") == FLIP

    def on_frame(self, raw: bytes | bytearray) -> Verdict:
        """One ``bget`` frame line (its first byte FRAME_SYNC)."""
        if not self.binary:
            return _retry("a binary frame during a hex transfer")
        parsed = parse_frame(raw, self.pos, self.frame is not None)
        if isinstance(parsed, str):
            return _retry(parsed)
        return self._on_chunk(*parsed)

    def on_data(self, words: list[str]) -> Verdict:
        if self.binary:
            return _retry("a data line during a binary transfer")
        parsed = parse_data(words, self.pos)
        if isinstance(parsed, str):
            return _retry(parsed)
        return self._on_chunk(*parsed)

    def _on_chunk(self, off: int, chunk: bytes) -> Verdict:
        self.req_crc = zlib.crc32(chunk, self.req_crc)
        if not self._take(off, chunk):
            self.trimmed = True
            self.sector.clear()
            self.local = 0
            return Verdict(Step.TRIMMED)
        if self.progress is not None and self.end is not None:
            self.progress(self.pos - self.offset, self.end - self.offset)
        return _MORE

    def on_ok(self, words: list[str]) -> Verdict:
        if self.end is not None and self.pos != self.end:
            return _retry(f"transfer ended at {self.pos}, expected {self.end}")
        said = next((x[4:] for x in words[2:] if x.startswith("crc=")), None)
        if said is not None and said.upper() != f"{self.req_crc:08X}":
            # Every chunk passed its own CRC but the whole does not (most
            # likely this line was damaged): the bytes of this request are
            # taken back and asked for again.
            why = (f"the transfer's CRC-32 {said} does not match the bytes received "
                   f"({self.req_crc:08X})")
            if not self.sink.rewind():
                return Verdict(Step.FAIL, f"{self.name}: {why}")
            del self.sector[self.local:]
            self.pos = self.ask
            return _retry(why)
        self.finished = True
        return Verdict(Step.DONE)

    def _take(self, off: int, chunk: bytes) -> bool:
        """Deliver a verified chunk (whole sectors only, when trimming);
        False at a blank sector (nothing of it, or after it, delivered)."""
        if not self.trim_blank:
            self.sink.write(chunk)
            self.pos = off + len(chunk)
            return True
        whole = len(chunk) - len(chunk) % SECTOR_BYTES
        if not self.sector and whole and off % SECTOR_BYTES == 0:
            # whole sectors in one chunk (a bget frame): no assembly needed
            # for them; any part-sector after them is held as below
            head = chunk if whole == len(chunk) else chunk[:whole]
            blank = _first_blank_sector(head)
            if blank is not None:
                if blank:
                    self.sink.write(head[:blank])
                self.blank_at = off + blank
                return False
            self.sink.write(head)
            self.pos = off + whole
            if whole == len(chunk):
                return True
            off, chunk = off + whole, chunk[whole:]
        i = 0
        while i < len(chunk):
            boundary = ((off + i) // SECTOR_BYTES + 1) * SECTOR_BYTES
            n = min(len(chunk) - i, boundary - (off + i))
            self.sector.extend(chunk[i:i + n])
            i += n
            if (off + i) % SECTOR_BYTES == 0:
                if len(self.sector) == SECTOR_BYTES and _is_blank(self.sector):
                    self.blank_at = off + i - SECTOR_BYTES
                    return False
                self._deliver_sector()
        self.pos = off + len(chunk)
        return True


class _Sink:
    """Where transferred bytes go; optionally holds back a run of NULs until
    more data follows (so a trimmed transfer ends at the last data byte)."""

    def __init__(self, out: BinaryIO | None, hold_zeros: bool) -> None:
        self.out = out
        self.hold = hold_zeros
        self.buf = bytearray()
        self.zeros = 0
        self.count = 0
        self.crc = 0
        self._mark: tuple[int, int, int, int, int | None] | None = None

    def mark(self) -> None:
        """Remember the state, so rewind() can take back what follows."""
        try:
            at = None if self.out is None else self.out.tell()
        except (OSError, ValueError):
            at = -1  # not seekable: no rewind
        self._mark = (self.count, self.crc, self.zeros, len(self.buf), at)

    def rewind(self) -> bool:
        """Back to the last mark(); False if the output cannot be cut back."""
        if self._mark is None:
            return False
        count, crc, zeros, nbuf, at = self._mark
        if self.out is not None:
            if at is None or at < 0:
                return False
            self.out.flush()
            self.out.truncate(at)
            self.out.seek(at)
        del self.buf[nbuf:]
        self.count, self.crc, self.zeros = count, crc, zeros
        return True

    def _emit(self, data: bytes) -> None:
        self.crc = zlib.crc32(data, self.crc) & 0xFFFFFFFF
        self.count += len(data)
        if self.out is not None:
            self.out.write(data)
        else:
            self.buf.extend(data)

    def write(self, data: bytes) -> None:
        if not self.hold:
            self._emit(data)
            return
        body = data.rstrip(b"\x00")
        if body:
            self._emit(b"\x00" * self.zeros + body)
            self.zeros = 0
        self.zeros += len(data) - len(body)

    def finish(self) -> None:
        self.zeros = 0  # a held NUL tail is blank space: dropped
