"""Client of the recorder's serial protocol (docs/serial-protocol.md).

``SerialLink`` wraps any byte stream with pyserial's ``read``/``write``/
``timeout`` (a real ``serial.Serial``, or a test double) and turns the
line protocol into calls: ``identify``, ``status``, ``list_files``, ``get``
(chunked, every chunk's CRC-32 checked, resumed from the last good offset
after a damaged or lost chunk), ``delete``, ``start``, ``stop``, ``rate``,
``stream``.

Errors: the recorder's ``err`` lines become ``DeviceError`` (with the code
and message the recorder sent); a silent, garbled or inconsistent link
becomes ``LinkError``. Nothing is ever retried silently: ``get`` logs each
resume and counts them in its result.
"""

from __future__ import annotations

import logging
import re
import time
import zlib
from collections import deque
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import BinaryIO

from host.linesum import line_checksum

log = logging.getLogger(__name__)

PROTOCOL_VERSION = 1
SECTOR_BYTES = 512
_MAX_LINE = 2048  # far longer than any line the recorder sends
_REPLY_WORDS = frozenset({"ok", "err", "file", "begin", "data", "h"})
# err codes that mean the command line itself arrived damaged (line noise)
_DAMAGED_COMMAND = frozenset({"garbage", "too_long", "unknown_command", "checksum"})
# commands that change nothing on the recorder: safe to send again
_QUERIES = frozenset({"id", "status", "list", "header", "help"})
_NAME_83 = re.compile(r"[A-Z0-9_-]{1,8}(\.[A-Z0-9_-]{1,3})?")  # the recorder's file names
_MAX_RESUMES_IN_ALL = 10000  # a bound even for a link that always gets a little further


class LinkError(RuntimeError):
    """The link misbehaved: timeout, a malformed line, a CRC that never matches."""


class DeviceError(RuntimeError):
    """The recorder answered ``err CODE message``."""

    def __init__(self, code: str, message: str, command: str = "") -> None:
        self.code = code
        self.message = message
        self.command = command
        where = f"{command!r}: " if command else ""
        super().__init__(f"recorder refused {where}{code}: {message}")


@dataclass(frozen=True)
class FileEntry:
    name: str
    size_bytes: int


@dataclass(frozen=True)
class StreamSample:
    """One live sample: raw counts in the sensor frame, as on the card."""

    seq: int
    t_us: int
    acc: tuple[int, int, int]
    gyro: tuple[int, int, int]
    mag: tuple[int, int, int] | None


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


def parse_kv(words: list[str]) -> dict[str, int | str]:
    """``key=value`` words into a dict; decimal values become ints."""
    out: dict[str, int | str] = {}
    for w in words:
        if "=" not in w:
            continue
        k, v = w.split("=", 1)
        out[k] = int(v) if v.isdigit() else v
    return out


def ok_fields(ok_line: str) -> dict[str, int | str]:
    """The ``key=value`` words of a reply ``ok WORD key=value ...``."""
    return parse_kv(ok_line.split()[2:])


def _is_blank(block: bytes) -> bool:
    return block.count(0) == len(block) or block.count(0xFF) == len(block)


class SerialLink:
    """The recorder on the other end of ``port``."""

    def __init__(self, port, timeout_s: float = 3.0) -> None:
        self.port = port
        self.timeout_s = float(timeout_s)
        self.stream_samples: deque[StreamSample] = deque(maxlen=100000)
        self.notes: list[str] = []        # '#' lines (banner, comments)
        self._buf = bytearray()           # bytes after the last line end
        self._lines: deque[bytes] = deque()  # complete lines not yet read
        self.name = str(getattr(port, "port", "") or "recorder")
        self.identity: dict[str, int | str] = {}
        # '*HH' after every command line, once the recorder says it checks them
        self.checksums = False

    # ---- opening -------------------------------------------------------
    @classmethod
    def open(cls, device: str, baudrate: int = 115200, timeout_s: float = 3.0) -> SerialLink:
        """Open a serial device (USB CDC ignores the baud rate) and sync.

        LinkError with a message saying what is wrong: no such device, in
        use by another program, no answer, or an answer in another protocol."""
        import serial  # pyserial; imported here so the module loads without it

        try:
            port = serial.Serial(device, baudrate=baudrate, timeout=0.05,
                                 write_timeout=timeout_s, exclusive=True)
        except (serial.SerialException, OSError, ValueError) as exc:
            raise LinkError(_open_failure(device, exc)) from exc
        link = cls(port, timeout_s=timeout_s)
        link.name = device
        try:
            link.sync()
        except LinkError as exc:
            port.close()
            raise LinkError(f"{device}: {exc}") from exc
        except serial.SerialException as exc:
            port.close()
            raise LinkError(f"{device}: the link failed while connecting: {exc}") from exc
        return link

    def close(self) -> None:
        close = getattr(self.port, "close", None)
        if close is not None:
            close()

    def __enter__(self) -> SerialLink:
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    # ---- lines -----------------------------------------------------------
    def _write(self, data: bytes) -> None:
        """Write to the port; a write that cannot finish within the port's
        write timeout, or a port that went away, is a LinkError."""
        try:
            self.port.write(data)
            flush = getattr(self.port, "flush", None)
            if flush is not None:
                flush()
        except OSError as exc:  # pyserial's SerialException and its timeout are OSErrors
            raise LinkError(f"cannot send to the recorder: {exc}") from exc

    def _write_line(self, text: str) -> None:
        if self.checksums and text:
            text = f"{text}*{line_checksum(text):02X}"
        self._write((text + "\n").encode("ascii"))

    def _read_line(self, deadline: float) -> str:
        """The next complete line (without the line end). LinkError at the deadline."""
        while True:
            if self._lines:
                raw = self._lines.popleft()
                try:
                    return raw.decode("ascii").rstrip("\r")
                except UnicodeDecodeError as exc:
                    raise _NonAscii(f"non-ASCII bytes from the recorder: {raw[:60]!r}") from exc
            if len(self._buf) > _MAX_LINE:
                self._buf.clear()  # dropped, so the next line can be read
                raise _LongLine(f"line longer than {_MAX_LINE} bytes from the recorder")
            if time.monotonic() > deadline:
                raise _Timeout(f"no reply from the recorder within {self.timeout_s:g} s")
            try:
                chunk = self.port.read(self._read_size())
            except OSError as exc:  # e.g. the USB cable pulled out
                raise LinkError(f"the link failed: {exc}") from exc
            if chunk:
                self._buf += chunk
                if b"\n" in chunk:
                    parts = self._buf.split(b"\n")
                    self._buf = bytearray(parts.pop())
                    self._lines.extend(parts)

    def _read_size(self) -> int:
        """Bytes to ask for: what is waiting (so read() returns at once), at
        least one (then read() waits for the next byte, up to the port's
        timeout). Ports without ``in_waiting`` are read in 4 KB blocks."""
        waiting = self._waiting()
        return 4096 if waiting is None else min(max(waiting, 1), 65536)

    def _next_reply_line(self, deadline: float) -> str:
        """The next line that belongs to a reply (stream and note lines set aside)."""
        while True:
            line = self._read_line(deadline)
            if line.startswith("s "):
                self._take_stream(line)
            elif line.startswith("#"):
                self.notes.append(line)
            elif line.strip():
                return line.strip()

    def _take_stream(self, line: str) -> None:
        try:
            v = [int(x) for x in line.split()[1:]]
        except ValueError:
            log.warning("malformed stream line ignored: %r", line[:80])
            return
        if len(v) not in (8, 11):
            log.warning("stream line with %d fields ignored", len(v))
            return
        self.stream_samples.append(StreamSample(
            seq=v[0], t_us=v[1], acc=tuple(v[2:5]), gyro=tuple(v[5:8]),
            mag=tuple(v[8:11]) if len(v) == 11 else None))

    @staticmethod
    def _raise_err(line: str, command: str) -> None:
        parts = line.split(" ", 2)
        code = parts[1] if len(parts) > 1 else "unknown"
        raise DeviceError(code, parts[2] if len(parts) > 2 else "", command)

    def command(self, text: str, expect: str | None = None,
                retries: int = 2) -> tuple[list[str], str]:
        """Send one command line; return (intermediate lines, final ok line).

        ``expect`` is the word after ``ok`` (default: the command's first word).
        A stray ``err aborted`` from an earlier transfer is skipped. A line the
        recorder says arrived damaged (``err checksum``, ``garbage``, ...: it
        did not act on it) is sent again, up to ``retries`` times; so is a
        query that does not change anything (id, status, list, header, help,
        rate without a value) whose reply was lost or garbled."""
        for attempt in range(retries + 1):
            try:
                return self._command_once(text, expect)
            except DeviceError as exc:
                if exc.code not in _DAMAGED_COMMAND or attempt == retries:
                    raise
                log.warning("%s: the recorder got %r damaged (%s); sending it again",
                            self.name, text, exc.code)
            except LinkError as exc:
                words = text.split()
                query = words[0] in _QUERIES or words == ["rate"]
                if not query or attempt == retries:
                    raise
                log.warning("%s: reply to %r lost (%s); asking again", self.name, text, exc)
                try:
                    self.sync()
                except LinkError:
                    raise exc from None
        raise AssertionError("unreachable")

    def _command_once(self, text: str, expect: str | None) -> tuple[list[str], str]:
        word = expect or text.split()[0].lower()
        self._write_line(text)
        deadline = time.monotonic() + self.timeout_s
        lines: list[str] = []
        while True:
            line = self._next_reply_line(deadline)
            if line.startswith("err aborted") or _is_stray(line):
                continue
            if line.startswith("err "):
                self._raise_err(line, text)
            if line == f"ok {word}" or line.startswith(f"ok {word} "):
                return lines, line
            if line.startswith("ok "):
                # the reply to a command sent earlier and answered twice
                log.debug("%s: stale reply skipped: %r", self.name, line[:80])
                continue
            lines.append(line)
            deadline = time.monotonic() + self.timeout_s

    def command_fields(self, text: str) -> dict[str, int | str]:
        """Send one command line; return the ``key=value`` fields of its ok line."""
        _, ok = self.command(text)
        return ok_fields(ok)

    def sync(self) -> list[str]:
        """Get in step with the recorder: end any partial line, send ``id`` and
        skip every line up to its reply (stale replies, ``err`` lines for
        noise sent before). Returns the skipped lines. Checks that the other
        end is a recorder (``device=dfr``) speaking our protocol version.

        LinkError when nothing answers, or when the answers are not ours
        (another program or device on the port)."""
        # Ctrl-C stops a transfer an earlier client left running (and, with no
        # transfer, discards any partial line typed before us), then ``id``.
        self._write(b"\x03")
        self._write_line("")
        self._write_line("id")
        deadline = time.monotonic() + self.timeout_s
        skipped: list[str] = []
        heard = 0
        while True:
            try:
                line = self._next_reply_line(deadline)
            except _NonAscii as exc:  # noise from before, or another protocol
                skipped.append(str(exc))
                heard += 1
                continue
            except LinkError as exc:
                if heard or self._buf or self._lines or skipped or self.notes:
                    last = skipped[-1] if skipped else bytes(self._buf[:60]).decode(
                        "ascii", "replace")
                    raise LinkError(
                        f"the device answers, but not in the recorder's protocol "
                        f"(no 'ok id' within {self.timeout_s:g} s; last thing heard: "
                        f"{last[:60]!r}); is this the recorder?") from exc
                raise LinkError(f"no answer within {self.timeout_s:g} s: the device is "
                                f"silent (not a recorder, or its firmware is not "
                                f"running)") from exc
            if line.startswith("ok id"):
                break
            skipped.append(line)
            if line.split(" ", 1)[0] not in _REPLY_WORDS:
                heard += 1
            if heard > 50:
                raise LinkError("the device answers, but not in the recorder's protocol "
                                f"(last line: {line[:60]!r}); is this the recorder?")
        ident = ok_fields(line)
        if ident.get("device") != "dfr":
            raise LinkError(f"the device says it is {ident.get('device')!r}, not a disc "
                            f"flight recorder ('dfr')")
        if ident.get("protocol") != PROTOCOL_VERSION:
            raise LinkError(f"recorder speaks protocol {ident.get('protocol')}, "
                            f"this host speaks {PROTOCOL_VERSION}; update the host or the "
                            f"firmware")
        self.identity = ident
        self.checksums = ident.get("cmd_checksum") == 1
        return skipped

    def send_raw(self, data: bytes) -> None:
        """Write bytes as they are (for tests and terminals); call sync() after."""
        self._write(data)

    # ---- commands ----------------------------------------------------------
    def identify(self) -> dict[str, int | str]:
        return self.command_fields("id")

    def status(self) -> dict[str, int | str]:
        return self.command_fields("status")

    def _query(self, text: str, parse: Callable[[list[str], str], object],
               retries: int = 2):
        """Send a query and ``parse`` its reply (lines, ok line); a reply that
        does not parse (damaged on the way) is asked for again after a re-sync."""
        for attempt in range(retries + 1):
            lines, ok = self.command(text)
            try:
                return parse(lines, ok)
            except LinkError as exc:
                if attempt == retries:
                    raise
                log.warning("%s: reply to %r damaged (%s); asking again", self.name, text, exc)
                self.sync()
        raise AssertionError("unreachable")

    def list_files(self) -> list[FileEntry]:
        def parse(lines: list[str], ok: str) -> list[FileEntry]:
            files = []
            for line in lines:
                w = line.split()
                if (len(w) != 3 or w[0] != "file" or not w[2].isdigit()
                        or not _NAME_83.fullmatch(w[1])):
                    raise LinkError(f"unexpected line in a file list: {line!r}")
                files.append(FileEntry(w[1], int(w[2])))
            n = ok_fields(ok).get("files")
            if n != len(files):
                raise LinkError(f"file list incomplete: {len(files)} entries, recorder "
                                f"said {n}")
            return files

        return self._query("list", parse)

    def header(self) -> list[str]:
        """The card session header the recorder writes (for the session now
        recording, or the one the next ``start`` begins): the lines without
        their newline, each ending ``*HH``, exactly as on the card (every
        line's checksum is checked)."""
        def parse(lines: list[str], ok: str) -> list[str]:
            out = []
            for line in lines:
                body, star, hh = line[2:].rpartition("*")
                if (not line.startswith("h #") or not star
                        or hh != f"{line_checksum(body):02X}"):
                    raise LinkError(f"damaged line in a header reply: {line[:80]!r}")
                out.append(line[2:])
            n = ok_fields(ok).get("lines")
            if n is not None and n != len(out):
                raise LinkError(f"header incomplete: {len(out)} lines, recorder said {n}")
            return out

        return self._query("header", parse)

    def delete(self, name: str) -> None:
        self.command(f"delete {name}")

    def start(self) -> dict[str, int | str]:
        return self.command_fields("start")

    def stop(self) -> dict[str, int | str]:
        return self.command_fields("stop")

    def rate(self, hz: int | None = None) -> int:
        """Set the sampler rate (10-400 Hz) or, with None, read it."""
        got = int(self.command_fields("rate" if hz is None else f"rate {int(hz)}")["hz"])
        if hz is not None and got != int(hz):
            raise LinkError(f"asked for {int(hz)} Hz, the recorder says {got} Hz")
        return got

    def set_stream(self, every: int) -> None:
        """Stream every Nth sample (0 = off)."""
        got = self.command_fields(f"stream {int(every)}").get("every")
        if got != int(every):
            # a damaged line can still be a valid one ('stream 5*09' without its '*')
            got = self.command_fields(f"stream {int(every)}").get("every")
            if got != int(every):
                raise LinkError(f"asked for stream every={int(every)}, the recorder "
                                f"set {got}")

    def stream(self, duration_s: float, every: int = 1) -> list[StreamSample]:
        """Collect live samples for ``duration_s`` seconds, then switch the stream off."""
        self.stream_samples.clear()
        self.set_stream(every)
        end = time.monotonic() + duration_s
        got: list[StreamSample] = []
        while (left := end - time.monotonic()) > 0:
            got += self.read_stream(min(left, 0.2))
        self.set_stream(0)
        got += self.stream_samples  # those that came before the 'ok stream' reply
        self.stream_samples.clear()
        return got

    def read_stream(self, wait_s: float) -> list[StreamSample]:
        """The live samples that arrive within ``wait_s`` seconds, sending
        nothing (switch the stream on first). Returns early once samples have
        come and nothing more is waiting. Other lines (stale replies) are
        logged and dropped."""
        end = time.monotonic() + max(wait_s, 0.0)
        while True:
            try:
                line = self._read_line(end)
            except _NonAscii as exc:
                log.warning("%s: %s (ignored)", self.name, exc)
                continue
            except _Timeout:
                break
            if line.startswith("s "):
                self._take_stream(line)
            elif line.startswith("#"):
                self.notes.append(line)
            elif line.strip():
                log.debug("%s: line while streaming dropped: %r", self.name, line[:80])
            if self.stream_samples and not self._lines and not self._waiting():
                break
        out = list(self.stream_samples)
        self.stream_samples.clear()
        return out

    def _waiting(self) -> int | None:
        """Bytes waiting in the port, or None for a port that cannot say."""
        try:
            return int(self.port.in_waiting)
        except (AttributeError, OSError):
            return None

    # ---- file transfer -------------------------------------------------------
    def get(self, name: str, offset: int = 0, length: int | None = None, *,
            out: BinaryIO | None = None, trim_blank: bool = False, max_resumes: int = 5,
            progress: Callable[[int, int], None] | None = None) -> Transfer:
        """Fetch ``name`` from ``offset`` (``length`` bytes, default: to the end).

        Every ``data`` line's CRC-32 is checked; a damaged, missing or
        misplaced chunk, a stalled link, or a request the recorder reports
        damaged restarts the transfer at the last good offset (each restart
        logged); it gives up after ``max_resumes`` restarts in a row that
        got no further. With
        ``trim_blank`` the transfer stops at the first sector-aligned 512-byte
        block that is entirely blank (NUL or 0xFF: pre-allocated space the
        recorder never reached) and trailing NUL bytes are not delivered.
        Bytes go to ``out`` if given, else into ``Transfer.data``."""
        if offset < 0 or (length is not None and length <= 0):
            raise ValueError("offset must be >= 0 and length > 0")
        sink = _Sink(out, hold_zeros=trim_blank)
        sector = bytearray()  # bytes since the last sector boundary, not yet delivered
        pos = offset
        end: int | None = None if length is None else offset + length
        size = -1
        resumes = 0          # restarts in all
        failures = 0         # restarts since the last new verified byte
        failed_at = -1       # where the last restart resumed
        trimmed = False

        def take(off: int, chunk: bytes) -> None:
            nonlocal pos
            if not trim_blank:
                sink.write(chunk)
                pos = off + len(chunk)
                return
            i = 0
            while i < len(chunk):
                boundary = ((off + i) // SECTOR_BYTES + 1) * SECTOR_BYTES
                n = min(len(chunk) - i, boundary - (off + i))
                sector.extend(chunk[i:i + n])
                i += n
                if (off + i) % SECTOR_BYTES == 0:
                    if trim_blank and len(sector) == SECTOR_BYTES and _is_blank(sector):
                        raise _Trimmed()
                    sink.write(bytes(sector))
                    sector.clear()
            pos = off + len(chunk)

        while end is None or pos < end:
            ask = pos - len(sector)  # the start of the bytes not yet delivered
            sector.clear()
            pos = ask
            sink.mark()
            try:
                more = "" if end is None else f" {end - pos}"
                self._write_line(f"get {name} {pos}{more}")
                req_crc = 0
                deadline = time.monotonic() + self.timeout_s
                while True:
                    line = self._next_reply_line(deadline)
                    deadline = time.monotonic() + self.timeout_s
                    w = line.split()
                    if w[0] == "ok" and w[1:2] != ["get"]:
                        continue  # a stale reply (an extra ``ok id`` of an abort)
                    if w[0] == "err":
                        if line.startswith("err aborted") or _is_stray(line):
                            continue
                        code = w[1] if len(w) > 1 else ""
                        if code in _DAMAGED_COMMAND:
                            # our command line arrived damaged: say it again
                            raise _Damaged(f"the recorder did not understand the request "
                                           f"({line[:80]!r})")
                        self._raise_err(line, f"get {name} {pos}")
                    if w[0] == "begin":
                        kv = parse_kv(w[1:])
                        if (kv.get("offset") != pos or not isinstance(kv.get("size"), int)
                                or not isinstance(kv.get("length"), int)
                                or str(kv.get("name", "")).upper() != name.upper()):
                            raise _Damaged(f"bad begin line: {line[:80]!r}")
                        size = int(kv["size"])
                        # The recorder's length is authoritative (it clips to the
                        # file) but must be what we asked for where the file allows.
                        got_end = pos + int(kv["length"])
                        if end is not None and got_end != min(end, size):
                            raise _Damaged(f"begin announces {kv['length']} bytes, "
                                           f"asked for {min(end, size) - pos}")
                        end = got_end
                    elif w[0] == "data":
                        off, chunk = self._parse_data(w, pos)
                        req_crc = zlib.crc32(chunk, req_crc)
                        take(off, chunk)
                        if progress is not None and end is not None:
                            progress(pos - offset, end - offset)
                    elif w[:2] == ["ok", "get"]:
                        if end is not None and pos != end:
                            raise _Damaged(f"transfer ended at {pos}, expected {end}")
                        said = next((x[4:] for x in w[2:] if x.startswith("crc=")), None)
                        if said is not None and said.upper() != f"{req_crc:08X}":
                            # Every chunk passed its own CRC but the whole does not
                            # (most likely this line was damaged): the bytes of this
                            # request are taken back and asked for again.
                            if not sink.rewind():
                                raise _BadTotal(f"{name}: the transfer's CRC-32 {said} does "
                                                f"not match the bytes received "
                                                f"({req_crc:08X})")
                            sector.clear()
                            pos = ask
                            raise _Damaged(f"the transfer's CRC-32 {said} does not match "
                                           f"the bytes received ({req_crc:08X})")
                        break
                    else:
                        raise _Damaged(f"unexpected line during a transfer: {line[:80]!r}")
                break
            except _Trimmed:
                trimmed = True
                sector.clear()
                self._abort_transfer()
                break
            except _BadTotal as exc:
                raise LinkError(str(exc)) from None
            except (_Damaged, LinkError) as exc:
                at = pos - len(sector)
                if at > failed_at:
                    failures = 0  # it got further than last time: a fresh count
                failed_at = max(failed_at, at)
                if failures >= max_resumes or resumes >= _MAX_RESUMES_IN_ALL:
                    # the verified bytes of a part-sector still go out: a caller
                    # keeping them can resume from the first byte it lacks
                    if sector:
                        sink.write(bytes(sector))
                    raise LinkError(f"{name}: transfer failed after {failures} retries "
                                    f"at byte {at} ({resumes} in all): {exc}") from exc
                resumes += 1
                failures += 1
                log.warning("%s: %s; resuming at offset %d", name, exc, pos - len(sector))
                self._abort_transfer()
        if sector:
            sink.write(bytes(sector))
        sink.finish()
        return Transfer(name=name, offset=offset, length=sink.count, file_size=size,
                        crc32=sink.crc, resumes=resumes, trimmed=trimmed,
                        data=bytes(sink.buf))

    def _parse_data(self, w: list[str], pos: int) -> tuple[int, bytes]:
        if len(w) != 4 or not w[1].isdigit():
            raise _Damaged(f"malformed data line: {' '.join(w)[:80]!r}")
        off = int(w[1])
        if off != pos:
            raise _Damaged(f"chunk at offset {off}, expected {pos}")
        try:
            chunk = bytes.fromhex(w[3])
            want = int(w[2], 16)
        except ValueError as exc:
            raise _Damaged(f"malformed data line at offset {off}") from exc
        if zlib.crc32(chunk) != want:
            raise _Damaged(f"CRC mismatch in the chunk at offset {off}")
        return off, chunk

    def abort(self) -> None:
        """Stop whatever multi-line reply is running (after an interrupted
        ``get``) and get back in step."""
        self._abort_transfer()

    def _abort_transfer(self) -> None:
        """Stop a running transfer (Ctrl-C does) and drain its remains: every
        line up to the ``ok id`` that follows, damaged ones included. While
        nothing answers, Ctrl-C and ``id`` are sent again (a Ctrl-C can be
        lost on a noisy link too); later, extra ``ok id`` lines are skipped by
        whoever reads next."""
        deadline = time.monotonic() + self.timeout_s
        again = min(0.5, self.timeout_s / 3)
        while True:
            self._write(b"\x03")
            self._write_line("id")
            ask_at = min(deadline, time.monotonic() + again)
            while True:
                try:
                    line = self._next_reply_line(ask_at)
                except (_NonAscii, _LongLine):
                    continue
                except _Timeout:
                    break
                if line.startswith("ok id"):
                    return
                # data still flowing: the Ctrl-C may have been lost; ask again
                # if this goes on
                if time.monotonic() >= ask_at:
                    break
            if time.monotonic() >= deadline:
                return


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


def _is_stray(line: str) -> bool:
    """The recorder's answer to the two hex digits of a ``*HH`` suffix whose
    ``*`` became a line end: the command ran, its digits come back as an
    unknown command. It answers nothing we asked."""
    w = line.split()
    if len(w) < 3 or w[:2] != ["err", "unknown_command"]:
        return False
    q = w[2]
    return len(q) == 4 and q[0] == q[3] == '"' and all(c in "0123456789abcdefABCDEF"
                                                         for c in q[1:3])


def _open_failure(device: str, exc: BaseException) -> str:
    """What went wrong opening ``device``, in words a user can act on."""
    import errno

    text = str(exc)
    no = getattr(exc, "errno", None)
    low = text.lower()
    if no == errno.ENOENT or "no such file" in low or "could not find" in low \
            or "filenotfound" in low:
        return (f"{device}: no such serial device; is the recorder plugged in? "
                f"(`host devices` lists the ports)")
    if no in (errno.EBUSY, errno.EAGAIN) or "exclusively lock" in low or "busy" in low \
            or "access is denied" in low and "com" in device.lower():
        return (f"{device}: in use by another program (a serial monitor? close it "
                f"and try again)")
    if no == errno.EACCES or "permission denied" in low:
        return (f"{device}: permission denied (on Linux add yourself to the 'dialout' "
                f"group, or install the Teensy udev rules)")
    return f"{device}: cannot open: {text}"


class _NonAscii(LinkError):
    pass


class _LongLine(LinkError):  # a line past _MAX_LINE: dropped, like a non-ASCII one
    pass


class _Timeout(LinkError):
    pass


class _Trimmed(Exception):
    pass


class _Damaged(Exception):
    pass


class _BadTotal(Exception):
    pass
