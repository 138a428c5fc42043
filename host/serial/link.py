"""Client of the recorder's serial protocol (docs/serial-protocol.md).

``SerialLink`` wraps any byte stream with pyserial's ``read``/``write``/
``timeout`` (a real ``serial.Serial``, or a test double) and turns the
line protocol into calls: ``identify``, ``status``, ``list_files``, ``get``
(chunked, every chunk's CRC-32 checked, resumed from the last good offset
after a damaged or lost chunk; binary frames with ``bget`` when the
recorder's ``id`` announces them, hex ``data`` lines otherwise; the
transfer's state is ``host.serial.transfer.ChunkedGet``), ``delete``, ``start``, ``stop``,
``rate``, ``stream``.

Errors: the recorder's ``err`` lines become ``DeviceError`` (with the code
and message the recorder sent); a silent, garbled or inconsistent link
becomes ``LinkError``. Nothing is ever retried silently: ``get`` logs each
resume and counts them in its result.
"""

from __future__ import annotations

import logging
import os
import select
import time
from collections import deque
from collections.abc import Callable
from typing import BinaryIO, NoReturn

from host.linesum import line_checksum
from host.serial.protocol import (
    DAMAGED_COMMAND,
    MAX_LINE,
    NAME_83,
    PROTOCOL_VERSION,
    QUERIES,
    REPLY_WORDS,
    DeviceError,
    FileEntry,
    LinkError,
    StreamSample,
    err_parts,
    is_stray,
    ok_fields,
)
from host.serial.transfer import FRAME_SYNC, ChunkedGet, Step, Transfer, Verdict

log = logging.getLogger(__name__)

# The frame this host asks for when the recorder takes FRAME (``bget_max`` in
# its ``id``): 16 KB frames cost the host 1/32 of the per-frame work of
# 512-byte ones (docs/benchmarks.md, "bench_pull"); the recorder's limit wins.
PREFERRED_FRAME = 16384


class SerialLink:
    """The recorder on the other end of ``port``."""

    def __init__(self, port, timeout_s: float = 3.0) -> None:
        self.port = port
        self.timeout_s = float(timeout_s)
        self.stream_samples: deque[StreamSample] = deque(maxlen=100000)
        self.notes: list[str] = []        # '#' lines (banner, comments)
        self._buf = bytearray()           # bytes after the last line end
        self._lines: deque[bytearray] = deque()  # complete lines not yet read
        self.name = str(getattr(port, "port", "") or "recorder")
        self.identity: dict[str, int | str] = {}
        # '*HH' after every command line, once the recorder says it checks them
        self.checksums = False
        # binary chunks (``bget``) when the recorder announces them; False: hex always
        self.binary = True
        self.supports_binary = False
        # the largest frame the recorder takes for ``bget ... FRAME`` (its
        # ``bget_max``; 0: it takes no FRAME, frames are 512 bytes)
        self.frame_max = 0
        # the frame this host asks for when the recorder takes FRAME (the
        # smaller of the two); None: never send FRAME
        self.frame_bytes: int | None = PREFERRED_FRAME
        self.max_line = MAX_LINE  # longer lines are dropped (see _read_raw)
        self._fd = _nonblocking_fd(port)  # read directly when the port is one

    # ---- opening -------------------------------------------------------
    @classmethod
    def open(cls, device: str, baudrate: int = 115200, timeout_s: float = 3.0) -> SerialLink:
        """Open a serial device (USB CDC ignores the baud rate) and sync.

        LinkError with a message saying what is wrong: no such device, in
        use by another program, no answer, or an answer in another protocol."""
        # pyserial (an absolute import: the top-level ``serial``, not this package
        # ``host.serial``); imported here so the module loads without it
        import serial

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
        raw = self._read_raw(deadline)
        try:
            return raw.decode("ascii").rstrip("\r")
        except UnicodeDecodeError as exc:
            raise _NonAscii(f"non-ASCII bytes from the recorder: {raw[:60]!r}") from exc

    def _read_raw(self, deadline: float) -> bytearray:
        """The next complete line's bytes (without the '\n'). LinkError at the deadline."""
        while True:
            if self._lines:
                return self._lines.popleft()
            if len(self._buf) > self.max_line:
                self._buf.clear()  # dropped, so the next line can be read
                raise _LongLine(f"line longer than {self.max_line} bytes from the recorder")
            if time.monotonic() > deadline:
                raise _Timeout(f"no reply from the recorder within {self.timeout_s:g} s")
            try:
                chunk = self._read_some()
            except OSError as exc:  # e.g. the USB cable pulled out
                raise LinkError(f"the link failed: {exc}") from exc
            if chunk:
                self._buf += chunk
                if b"\n" in chunk:
                    parts = self._buf.split(b"\n")
                    self._buf = bytearray(parts.pop())
                    self._lines.extend(parts)

    def _read_some(self) -> bytes:
        """The bytes waiting, or those that come within the port's timeout.

        A pyserial port on a non-blocking file descriptor (every real
        serial port and pty) is read with one ``os.read`` while bytes are
        waiting: pyserial's ``read`` costs a ``select``, an ``in_waiting``
        ioctl and two copies per call, and a binary pull makes thousands
        (a pty hands out at most 4 KB per read). Anything else: ``read``."""
        fd = self._fd
        if fd is None:
            return self.port.read(self._read_size())
        try:
            data = os.read(fd, 65536)  # (pyserial sets VMIN 0: b"" when nothing waits)
        except BlockingIOError:
            data = b""
        if data:
            return data
        timeout = getattr(self.port, "timeout", None)
        ready, _, _ = select.select([fd], [], [], 0.05 if timeout is None else timeout)
        if not ready:
            return b""
        try:
            data = os.read(fd, 65536)
        except BlockingIOError:
            return b""
        if not data:
            raise OSError("the device reports data but returns none (disconnected?)")
        return data

    def _read_size(self) -> int:
        """Bytes to ask for: what is waiting (so read() returns at once), at
        least one (then read() waits for the next byte, up to the port's
        timeout). Ports without ``in_waiting`` are read in 4 KB blocks."""
        waiting = self._waiting()
        return 4096 if waiting is None else min(max(waiting, 1), 65536)

    def _next_reply_line(self, deadline: float) -> str:
        """The next line that belongs to a reply (stream and note lines set aside)."""
        while True:
            line = self._as_reply_line(self._read_raw(deadline))
            if line is not None:
                return line

    def _as_reply_line(self, raw: bytearray) -> str | None:
        """A text line read raw, as ``_next_reply_line`` gives it (None: set aside)."""
        if raw[:1] == _FRAME_START:
            raise _StaleFrame(f"a binary frame outside a transfer ({len(raw)} bytes)")
        try:
            line = raw.decode("ascii").rstrip("\r")
        except UnicodeDecodeError as exc:
            raise _NonAscii(f"non-ASCII bytes from the recorder: {raw[:60]!r}") from exc
        if line.startswith("s "):
            self._take_stream(line)
        elif line.startswith("#"):
            self.notes.append(line)
        elif line.strip():
            return line.strip()
        return None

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
            seq=v[0], t_us=v[1], acc=(v[2], v[3], v[4]), gyro=(v[5], v[6], v[7]),
            mag=(v[8], v[9], v[10]) if len(v) == 11 else None))

    @staticmethod
    def _raise_err(line: str, command: str) -> NoReturn:
        code, message = err_parts(line)
        raise DeviceError(code, message, command)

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
                if exc.code not in DAMAGED_COMMAND or attempt == retries:
                    raise
                log.warning("%s: the recorder got %r damaged (%s); sending it again",
                            self.name, text, exc.code)
            except LinkError as exc:
                words = text.split()
                query = words[0] in QUERIES or words == ["rate"]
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
            if line.startswith("err aborted") or is_stray(line):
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
                # (a frame of a transfer an earlier client left running is
                # the recorder's own output, however many come)
                heard += not isinstance(exc, _StaleFrame)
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
            if line.split(" ", 1)[0] not in REPLY_WORDS:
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
        bget = ident.get("bget")
        self.supports_binary = isinstance(bget, int) and bget > 0
        most = ident.get("bget_max")
        self.frame_max = most if self.supports_binary and isinstance(most, int) else 0
        # a frame line: sync, every byte of header, payload and CRC stuffed, LF
        self.max_line = max(MAX_LINE, 2 + 2 * (10 + min(self.frame_max, 0xFFFF)))
        return skipped

    def _frame(self, binary: bool) -> int | None:
        """The FRAME to ask for: the smaller of the host's wish and the
        recorder's ``bget_max``; None when either has none (older firmware:
        ``bget`` without FRAME, 512-byte frames)."""
        if not binary or not self.frame_max or not self.frame_bytes:
            return None
        return min(self.frame_bytes, self.frame_max)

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
                        or not NAME_83.fullmatch(w[1])):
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
            progress: Callable[[int, int], None] | None = None,
            sector_prefix: bytes = b"", binary: bool | None = None) -> Transfer:
        """Fetch ``name`` from ``offset`` (``length`` bytes, default: to the end).

        Every ``data`` line's CRC-32 is checked; a damaged, missing or
        misplaced chunk, a stalled link, or a request the recorder reports
        damaged restarts the transfer at the last good offset (each restart
        logged); it gives up after ``max_resumes`` restarts in a row that
        got no further. With
        ``trim_blank`` the transfer stops at the first sector-aligned 512-byte
        block that is entirely blank (NUL or 0xFF: pre-allocated space the
        recorder never reached) and trailing NUL bytes are not delivered.
        Bytes go to ``out`` if given, else into ``Transfer.data``.
        ``sector_prefix``: see ``ChunkedGet`` (a trimmed copy resumed inside a sector).
        ``binary``: binary frames (``bget``) or hex lines (``get``); None: binary
        when the recorder's ``id`` announces it (``bget=N``) and
        ``self.binary`` allows it."""
        if binary is None:
            binary = self.binary and self.supports_binary
        fetch = ChunkedGet(name, offset, length, out=out, trim_blank=trim_blank,
                           max_resumes=max_resumes, progress=progress,
                           sector_prefix=sector_prefix, binary=binary,
                           frame=self._frame(binary))
        while (request := fetch.request()) is not None:
            verdict = self._serve(fetch, request)
            if verdict.step is Step.RETRY:
                failure = fetch.resume(verdict.reason)
                if failure is not None:
                    raise LinkError(failure)
                self._abort_transfer()
            elif verdict.step is Step.TRIMMED:
                self._abort_transfer()
            elif verdict.step is Step.FAIL:
                raise LinkError(verdict.reason)
            elif verdict.step is Step.REFUSED:
                self._raise_err(verdict.reason, f"get {name} {fetch.pos}")
        return fetch.finish()

    def _serve(self, fetch: ChunkedGet, request: str) -> Verdict:
        """Send one ``get`` request and read its reply lines into ``fetch``
        until it says what comes next; a link fault (timeout, a garbled or
        over-long line, a port gone) asks for a resume."""
        try:
            self._write_line(request)
            deadline = time.monotonic() + self.timeout_s
            while True:
                raw = self._read_raw(deadline)
                deadline = time.monotonic() + self.timeout_s
                if raw and raw[0] == FRAME_SYNC:
                    verdict = fetch.on_frame(raw)
                else:
                    line = self._as_reply_line(raw)
                    if line is None:
                        continue
                    verdict = fetch.on_line(line)
                if verdict.step is not Step.MORE:
                    return verdict
        except LinkError as exc:
            return Verdict(Step.RETRY, str(exc))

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


def _nonblocking_fd(port) -> int | None:
    """The file descriptor of a pyserial port opened non-blocking (as
    pyserial opens every POSIX port), else None (test doubles, other
    streams, a descriptor that would block)."""
    if not type(port).__module__.startswith("serial."):
        return None
    try:
        import fcntl  # POSIX only (on Windows pyserial's read is used)

        fd = int(port.fileno())
        nonblocking = bool(fcntl.fcntl(fd, fcntl.F_GETFL) & os.O_NONBLOCK)
    except (ImportError, AttributeError, OSError, TypeError, ValueError):
        return None
    return fd if nonblocking else None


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
            or ("access is denied" in low and "com" in device.lower()):
        return (f"{device}: in use by another program (a serial monitor? close it "
                f"and try again)")
    if no == errno.EACCES or "permission denied" in low:
        return (f"{device}: permission denied (on Linux add yourself to the 'dialout' "
                f"group, or install the Teensy udev rules)")
    if no == errno.ENOTTY or "inappropriate ioctl" in low:
        return f"{device}: not a serial port (`host devices` lists the ports)"
    return f"{device}: cannot open: {text}"


class _NonAscii(LinkError):
    pass


class _StaleFrame(_NonAscii):  # a bget frame where a text line was due
    pass


_FRAME_START = bytes([FRAME_SYNC])


class _LongLine(LinkError):  # a line past MAX_LINE: dropped, like a non-ASCII one
    pass


class _Timeout(LinkError):
    pass
