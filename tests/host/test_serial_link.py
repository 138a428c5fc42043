"""host.serial (SerialLink) against a scripted device: replies, errors, CRC checks,
resume after damaged, lost or misplaced chunks, trimming of the blank tail.

The real protocol code is exercised end to end in test_native_recorder_e2e.py;
here a small fake in Python lets each fault be injected exactly once."""

from __future__ import annotations

import io
import random
import re
import struct
import time
import zlib
from typing import ClassVar

import pytest
import serial
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from host.serial import DeviceError, LinkError, SerialLink, parse_kv

CHUNK = 64


class FakeDevice:
    """Byte-stream double of the recorder: answers lines written to it.

    Faults (each fires once, keyed by chunk offset): ``corrupt`` flips a hex
    digit of that chunk, ``drop`` leaves the chunk out, ``stall`` ends the
    transfer's output there (nothing more until the next command), ``shift``
    announces the wrong offset."""

    def __init__(self, files: dict[str, bytes]):
        self.files = files
        self.out = bytearray()
        self.inbuf = bytearray()
        self.commands: list[str] = []
        self.corrupt: set[int] = set()
        self.drop: set[int] = set()
        self.stall: set[int] = set()
        self.shift: set[int] = set()
        self.stream_lines: list[str] = []
        self.recording = True
        self.bad_total_crc = False
        self.ident = "ok id device=dfr fw=0.1.0 protocol=1 card_format=1 build=fake"
        self.binary = False   # with_binary(): answers bget and says so in id
        self.frame_max: int | None = None
        self.frames_asked: list[int | None] = []  # the FRAME of each bget (None: none)

    # pyserial-like surface
    timeout = 0.01

    def write(self, data: bytes) -> int:
        self.inbuf += data
        while b"\n" in self.inbuf:
            line, _, rest = self.inbuf.partition(b"\n")
            self.inbuf = bytearray(rest)
            self._handle(line.decode("ascii").replace("\x03", "").strip())
        return len(data)

    def read(self, n: int) -> bytes:
        if not self.out:
            time.sleep(0.001)
            return b""
        chunk = bytes(self.out[:n])
        del self.out[:n]
        return chunk

    def reset_input_buffer(self) -> None:
        self.out.clear()

    def _say(self, line: str) -> None:
        # stream lines may come between any two reply lines
        for s in self.stream_lines:
            self.out += (s + "\n").encode()
        self.out += (line + "\n").encode()

    def _handle(self, line: str) -> None:
        if not line:
            return
        self.commands.append(line)
        w = line.split()
        if w[0] == "id":
            self._say(self.ident)
        elif w[0] == "status":
            self._say(f"ok status rec={int(self.recording)} seq=42 card=ok file=LOG00001.TXT")
        elif w[0] == "list":
            for name, data in sorted(self.files.items()):
                self._say(f"file {name} {len(data)}")
            self._say(f"ok list files={len(self.files)}")
        elif w[0] == "stop":
            if not self.recording:
                self._say("err state not recording")
            else:
                self.recording = False
                self._say("ok stop session=1 samples=42")
        elif w[0] == "get":
            self._get(w[1:])
        elif w[0] == "bget" and self.binary:
            self._get(w[1:], binary=True)
        else:
            self._say(f'err unknown_command "{w[0]}" (type help)')

    def with_binary(self, frame_max: int | None = None) -> FakeDevice:
        """Answers bget (256-byte frames) and says so in id; with
        ``frame_max`` it also takes FRAME up to that (``bget_max``)."""
        self.binary = True
        self.ident += " bget=256"
        self.frame_max = frame_max
        if frame_max is not None:
            self.ident += f" bget_max={frame_max}"
        return self

    def _get(self, args: list[str], binary: bool = False) -> None:
        name = args[0].upper()
        if name not in self.files:
            self._say(f'err not_found no such file: "{name}"')
            return
        data = self.files[name]
        if len(args) > (4 if binary and self.frame_max else 3):
            self._say("err bad_argument too many arguments")
            return
        frame = int(args[3]) if len(args) > 3 else None
        if binary:
            self.frames_asked.append(frame)
        off = int(args[1]) if len(args) > 1 else 0
        bounded = len(args) > 2 and args[2] != "-"
        end = min(len(data), off + int(args[2])) if bounded else len(data)
        if off > len(data):
            self._say(f"err bad_argument offset {off} is past the end of {name}")
            return
        frames = f" frames={frame or 256}" if binary else ""
        flip = 0x80 if frame else 0
        if flip:
            frames += " flip=128"
        self._say(f"begin name={name} offset={off} length={end - off} size={len(data)}{frames}")
        crc = 0
        pos = off
        step = (frame or 256) if binary else CHUNK
        while pos < end:
            chunk = data[pos:min(end, pos + step)]
            if binary:
                pos = self._frame(pos, chunk, flip)
                crc = zlib.crc32(chunk, crc)
                if pos < 0:
                    return
                continue
            hexd = chunk.hex().upper()
            at = pos
            if pos in self.stall:
                self.stall.discard(pos)
                return
            if pos in self.drop:
                self.drop.discard(pos)
                pos += len(chunk)
                continue
            if pos in self.corrupt:
                self.corrupt.discard(pos)
                hexd = ("0" if hexd[0] != "0" else "1") + hexd[1:]
            if pos in self.shift:
                self.shift.discard(pos)
                at = pos + 1
            self._say(f"data {at} {zlib.crc32(chunk):08X} {hexd}")
            crc = zlib.crc32(chunk, crc)
            pos += len(chunk)
        if self.bad_total_crc:
            crc ^= 1
        self._say(f"ok get name={name} offset={off} length={end - off} crc={crc:08X}")

    def _frame(self, pos: int, chunk: bytes, flip: int = 0) -> int:
        """Say one bget frame (docs/serial-protocol.md), with the faults keyed
        at ``pos``; the next offset, or -1 when the output stalls here."""
        at = pos
        if pos in self.stall:
            self.stall.discard(pos)
            return -1
        if pos in self.drop:
            self.drop.discard(pos)
            return pos + len(chunk)
        if pos in self.shift:
            self.shift.discard(pos)
            at = pos + 1
        body = struct.pack("<IH", at, len(chunk)) + chunk
        body += struct.pack("<I", zlib.crc32(body))
        if pos in self.corrupt:
            self.corrupt.discard(pos)
            body = body[:8] + bytes([body[8] ^ 0x10]) + body[9:]
        stuffed = bytearray([0x02])
        for b in body:
            b ^= flip
            if b in (0x0A, 0x0D, 0x03, 0x15, 0x18, 0x1B):
                stuffed += bytes([0x1B, b ^ 0x40])
            else:
                stuffed.append(b)
        for s in self.stream_lines:
            self.out += (s + "\n").encode()
        self.out += stuffed + b"\n"
        return pos + len(chunk)


def make_link(files, timeout_s=0.3):
    dev = FakeDevice(files)
    return dev, SerialLink(dev, timeout_s=timeout_s)


def random_bytes(n, seed=0):
    rng = random.Random(seed)
    return bytes(rng.randrange(256) for _ in range(n))


def test_identify_status_list_and_kv_parsing():
    _dev, link = make_link({"LOG00001.TXT": b"abc", "LOG00002.TXT": b"x" * 1000})
    link.sync()
    assert link.identify()["protocol"] == 1
    st = link.status()
    assert st["seq"] == 42 and st["card"] == "ok" and st["file"] == "LOG00001.TXT"
    files = link.list_files()
    assert [(f.name, f.size_bytes) for f in files] == [("LOG00001.TXT", 3), ("LOG00002.TXT", 1000)]
    assert parse_kv(["a=1", "b=x", "c=-3", "noeq"]) == {"a": 1, "b": "x", "c": "-3"}


def test_err_lines_become_device_errors_with_code_and_message():
    _, link = make_link({})
    with pytest.raises(DeviceError) as e:
        link.get("NOPE.TXT")
    assert e.value.code == "not_found"
    assert "NOPE.TXT" in e.value.message
    link.stop()
    with pytest.raises(DeviceError) as e:
        link.stop()
    assert e.value.code == "state"


def test_stream_lines_between_replies_are_set_aside():
    dev, link = make_link({"A.TXT": b"hello"})
    dev.stream_lines = ["s 7 1000 1 2 3 4 5 6 7 8 9", "s 8 2000 1 2 3 4 5 6"]
    assert link.status()["seq"] == 42
    t = link.get("A.TXT")
    assert t.data == b"hello"
    got = list(link.stream_samples)
    assert got[0].seq == 7 and got[0].mag == (7, 8, 9)
    assert got[1].seq == 8 and got[1].mag is None


def test_get_whole_file_checks_every_crc():
    data = random_bytes(5000, 1)
    _, link = make_link({"LOG00001.TXT": data})
    t = link.get("LOG00001.TXT")
    assert t.data == data
    assert t.resumes == 0
    assert t.crc32 == zlib.crc32(data)
    assert t.file_size == 5000


@pytest.mark.parametrize("binary", [False, True])
@pytest.mark.parametrize("fault", ["corrupt", "drop", "stall", "shift"])
def test_get_resumes_from_the_last_good_offset(fault, binary):
    data = random_bytes(3000, 2) + b"\n\r\x03\x15\x18\x1b" * 50   # escaped bytes in frames
    dev, link = make_link({"LOG00001.TXT": data}, timeout_s=0.2)
    if binary:
        dev.with_binary()
    link.sync()
    getattr(dev, fault).add(1280)
    t = link.get("LOG00001.TXT")
    assert t.data == data and t.binary == binary
    assert t.resumes == 1
    word = "bget " if binary else "get "
    resumed = [c for c in dev.commands if c.startswith(word)][1]
    # The restart asks for the first byte not yet delivered (a sector boundary
    # is not needed without trimming): 1280 here (a chunk boundary of both modes).
    assert resumed.split()[2] == "1280"


@pytest.mark.parametrize("fault", ["corrupt", "drop", "stall", "shift"])
def test_big_frames_resume_from_the_last_good_offset(fault):
    # bytes that are escaped in plain frames and bytes that are escaped in flipped ones
    data = random_bytes(30000, 2) + b"\n\r\x03\x15\x18\x1b\x8a\x8d\x83\x95\x98\x9b" * 500
    dev, link = make_link({"LOG00001.TXT": data}, timeout_s=0.2)
    dev.with_binary(frame_max=4096)
    link.sync()
    getattr(dev, fault).add(8192)
    t = link.get("LOG00001.TXT")
    assert t.data == data and t.binary
    assert t.resumes == 1
    bgets = [c for c in dev.commands if c.startswith("bget ")]
    # (the resume knows the end from the first begin line)
    # (a resume halves the frame: a noisy link hits big frames more often)
    assert bgets[:2] == ["bget LOG00001.TXT 0 - 4096",
                         f"bget LOG00001.TXT 8192 {len(data) - 8192} 2048"]


@pytest.mark.parametrize("frame_max, host_wish, asked", [
    (None, 16384, None),       # firmware without bget_max: bget without FRAME
    (4096, 16384, 4096),       # the recorder's limit
    (70000, 16384, 16384),     # the host's wish
    (16384, None, None),       # a host told not to send FRAME
    (16384, 700, 700),
])
def test_the_frame_asked_for_is_the_smaller_of_both_and_old_firmware_gets_none(
        frame_max, host_wish, asked):
    data = random_bytes(20000, 6)
    dev, link = make_link({"A.TXT": data})
    dev.with_binary(frame_max=frame_max)
    link.frame_bytes = host_wish
    link.sync()
    t = link.get("A.TXT")
    assert t.data == data and t.binary
    assert t.crc32 == zlib.crc32(data)
    assert dev.frames_asked == [asked]
    assert link.get("A.TXT", offset=100, length=9000).data == data[100:9100]
    want = "bget A.TXT 100 9000" + ("" if asked is None else f" {asked}")
    assert dev.commands[-1] == want
    assert link.get("A.TXT", offset=19999).data == data[19999:]


@pytest.mark.parametrize("wrong", [
    r"frames=\g<1>0 flip=128",   # bigger frames than asked for
    r"frames=\g<1>",             # not flipped
    r"frames=0 flip=128",
])
def test_a_begin_line_that_does_not_fit_the_frame_asked_for_is_a_retry(wrong):
    dev, link = make_link({"A.TXT": random_bytes(5000, 7)}, timeout_s=0.2)
    dev.with_binary(frame_max=4096)
    link.sync()
    say = dev._say
    dev._say = lambda line: say(re.sub(r"frames=(\d+) flip=128", wrong, line))
    with pytest.raises(LinkError, match="bad begin line"):
        link.get("A.TXT", max_resumes=1)


def test_big_frames_trim_at_the_first_blank_sector_and_resume_at_a_sector_start():
    lines = b"".join(b"%d,1000,2,3*00\n" % i for i in range(700))
    padded = lines + b"\0" * (-len(lines) % 512)
    card = padded + b"\0" * (512 * 40)
    for frame_max in (4096, 700):
        dev, link = make_link({"LOG00001.TXT": card}, timeout_s=0.2)
        dev.with_binary(frame_max=frame_max)
        link.sync()
        t = link.get("LOG00001.TXT", trim_blank=True)
        assert t.trimmed and t.data == lines
        assert t.blank_at == len(padded)
        odd = b"ab" + b"\0" * 600 + b"cd" + b"\0" * 9000
        dev.files["B.TXT"] = odd
        assert link.get("B.TXT", trim_blank=True).data == b"ab" + b"\0" * 600 + b"cd"
    # frames of 700 bytes: a damaged frame at 1400 resumes at the start of its
    # sector (1024), so the sector is checked whole
    dev.corrupt.add(1400)
    t = link.get("LOG00001.TXT", trim_blank=True)
    assert t.data == lines and t.resumes == 1
    assert [c for c in dev.commands if c.startswith("bget LOG")][-1] == \
        f"bget LOG00001.TXT 1024 {len(card) - 1024} 512"


def test_a_frame_the_checksum_digits_joined_is_asked_for_again():
    # a lost '*' makes 'bget A.TXT 0 - 4096*HH' a FRAME of 4096HH: refused as a
    # bad argument, which for numbers the host wrote itself means damage
    data = random_bytes(9000, 9)
    dev, link = make_link({"A.TXT": data}, timeout_s=0.2)
    dev.with_binary(frame_max=4096)
    link.sync()
    handle = dev._handle
    refused = []

    def once(line):
        if line.startswith("bget") and not refused:
            refused.append(line)
            dev._say('err bad_argument FRAME must be a frame size from 1 to 16384 bytes, '
                     'got "409645"')
            return
        handle(line)

    dev._handle = once
    t = link.get("A.TXT")
    assert t.data == data and t.resumes == 1 and refused
    # a real refusal is still one
    dev.files["B.TXT"] = b"x"
    with pytest.raises(DeviceError) as e:
        link.get("B.TXT", offset=5)
    assert e.value.code == "bad_argument"


def test_each_resume_halves_the_frame_down_to_512():
    data = random_bytes(60000, 8)
    dev, link = make_link({"A.TXT": data}, timeout_s=0.2)
    dev.with_binary(frame_max=16384)
    link.sync()
    # the first frame of each request after the first is whole, its next one damaged
    dev.corrupt |= {16384, 24576, 28672, 30720, 31744, 32256}
    t = link.get("A.TXT", max_resumes=10)
    assert t.data == data and t.resumes == 6
    frames = [int(c.split()[-1]) for c in dev.commands if c.startswith("bget ")]
    assert frames == [16384, 8192, 4096, 2048, 1024, 512, 512]


def test_a_recorder_that_does_not_announce_binary_frames_gets_hex():
    data = random_bytes(2000, 5)
    old, link = make_link({"A.TXT": data})       # an `id` without bget=: older firmware
    link.sync()
    assert link.get("A.TXT").data == data
    assert [c.split()[0] for c in old.commands if "A.TXT" in c] == ["get"]
    new, link = make_link({"A.TXT": data})
    new.with_binary()
    link.sync()
    t = link.get("A.TXT")
    assert t.data == data and t.binary
    assert [c.split()[0] for c in new.commands if "A.TXT" in c] == ["bget"]
    link.binary = False                           # host pull --hex
    assert not link.get("A.TXT").binary
    assert new.commands[-1].startswith("get A.TXT")


@pytest.mark.parametrize("frame_max", [None, 16384])
def test_pull_uses_binary_frames_when_offered_and_hex_when_asked(monkeypatch, tmp_path, capsys,
                                                                 frame_max):
    card = _card(2000, 14)
    dev = FakeDevice({"LOG00001.TXT": card}).with_binary(frame_max=frame_max)
    dev.stream_lines = ["s 1 2 3 4 5 6 7 8"]   # stream lines between frames too
    assert _pull(monkeypatch, dev, "-o", str(tmp_path / "b")) == 0
    assert (tmp_path / "b" / "LOG00001.TXT").read_bytes() == card.rstrip(b"\0")
    assert "as hex lines" not in capsys.readouterr().out
    assert _pull(monkeypatch, dev, "-o", str(tmp_path / "h"), "--hex") == 0
    assert (tmp_path / "h" / "LOG00001.TXT").read_bytes() == card.rstrip(b"\0")
    assert "as hex lines" in capsys.readouterr().out
    gets = [c.split()[0] for c in dev.commands if "LOG00001" in c]
    assert gets == ["bget", "get"]


def test_get_gives_up_after_max_resumes():
    data = random_bytes(2000, 3)
    dev, link = make_link({"A.TXT": data}, timeout_s=0.2)

    class Always(set):
        def __contains__(self, x):
            return x == 640

        def discard(self, x):
            pass

    dev.corrupt = Always()
    with pytest.raises(LinkError, match="after 2 retries at byte 640"):
        link.get("A.TXT", max_resumes=2)
    assert sum(c.startswith("get") for c in dev.commands) == 3


def test_retries_are_counted_without_progress_only():
    """A link that stalls now and then, but every time further on, gets
    through however many stalls there are."""
    data = random_bytes(64 * 40, 4)
    dev, link = make_link({"A.TXT": data}, timeout_s=0.1)
    dev.stall = set(range(64 * 2, len(data), 64 * 4))   # 10 stalls, each once
    t = link.get("A.TXT", max_resumes=1)
    assert t.data == data and t.resumes == 10


def test_get_from_offset_and_length_and_into_a_file():
    data = random_bytes(1000, 4)
    _, link = make_link({"A.TXT": data})
    assert link.get("A.TXT", offset=100, length=50).data == data[100:150]
    assert link.get("A.TXT", offset=999).data == data[999:]
    assert link.get("A.TXT", offset=1000).data == b""
    # LENGTH past the end: the recorder clips, the client follows it.
    assert link.get("A.TXT", offset=990, length=500).data == data[990:]
    buf = io.BytesIO()
    t = link.get("A.TXT", out=buf)
    assert buf.getvalue() == data and t.data == b"" and t.length == 1000
    with pytest.raises(DeviceError) as e:
        link.get("A.TXT", offset=1001)
    assert e.value.code == "bad_argument"


def test_trim_blank_stops_at_the_first_blank_sector_and_drops_the_padding():
    lines = b"".join(b"%d,1000,2,3*00\n" % i for i in range(300))
    # data, then the flush padding of its last sector, then never-written sectors
    padded = lines + b"\0" * (-len(lines) % 512)
    card = padded + b"\0" * (512 * 40)
    dev, link = make_link({"LOG00001.TXT": card})
    t = link.get("LOG00001.TXT", trim_blank=True)
    assert t.trimmed
    assert t.data == lines
    assert t.crc32 == zlib.crc32(lines)
    # It did not fetch the whole blank tail: the abort came within a sector.
    assert "id" in dev.commands
    # NULs inside a sector that is not blank are data, kept.
    odd = b"ab" + b"\0" * 600 + b"cd" + b"\0" * 2000
    dev.files["B.TXT"] = odd
    assert link.get("B.TXT", trim_blank=True).data == b"ab" + b"\0" * 600 + b"cd"
    # Without trimming everything comes, NULs included.
    assert link.get("LOG00001.TXT").data == card


def test_trim_blank_with_a_resume_inside_a_sector():
    lines = b"x" * 1500 + b"\n"
    card = lines + b"\0" * (4096 - len(lines))
    dev, link = make_link({"C.TXT": card}, timeout_s=0.2)
    dev.corrupt.add(1088)  # within the third sector
    t = link.get("C.TXT", trim_blank=True)
    assert t.data == lines
    assert t.resumes == 1
    # restarted at the sector start so the sector is checked whole
    assert [c for c in dev.commands if c.startswith("get ")][1].split()[2] == "1024"


def test_a_silent_link_is_a_link_error():
    class Silent:
        timeout = 0.01

        def write(self, data):
            return len(data)

        def read(self, _n):
            time.sleep(0.001)
            return b""

    link = SerialLink(Silent(), timeout_s=0.1)
    with pytest.raises(LinkError, match="no reply"):
        link.status()


def test_non_ascii_reply_is_a_link_error():
    class Noisy(FakeDevice):
        def _say(self, _line):
            self.out += b"\xff\xfe garbage\n"

    link = SerialLink(Noisy({}), timeout_s=0.2)
    with pytest.raises(LinkError, match="non-ASCII"):
        link.status()


def test_pull_cli_usage_and_device_errors(capsys, monkeypatch):
    from serial.tools import list_ports

    from host.cli import main

    assert main(["pull", "--port", "/nonexistent/tty", "--retries", "-1"]) == 2
    assert "--retries" in capsys.readouterr().err
    assert main(["pull", "--port", "/nonexistent/tty", "--timeout", "0"]) == 2
    assert "--timeout" in capsys.readouterr().err
    assert main(["pull", "--port", "/nonexistent/tty", "--list"]) == 1
    err = capsys.readouterr().err
    assert "/nonexistent/tty: no such serial device" in err and "Traceback" not in err
    # /dev/null opens but is no serial port
    assert main(["pull", "--port", "/dev/null"]) == 1
    assert "/dev/null" in capsys.readouterr().err
    # no --port: the recorder is looked for among the ports, and not found
    monkeypatch.delenv("DFR_PORT", raising=False)
    monkeypatch.setattr(list_ports, "comports", lambda *_a, **_k: [])
    assert main(["pull"]) == 1
    assert "no recorder" in capsys.readouterr().err


class GarbageDevice:
    """Answers every line with the given bytes: a device gone mad."""

    timeout = 0.01

    def __init__(self, reply: bytes):
        self.reply = reply
        self.out = bytearray()

    def write(self, data: bytes) -> int:
        if b"\n" in data:
            self.out += self.reply
        return len(data)

    def read(self, n: int) -> bytes:
        chunk = bytes(self.out[:n])
        del self.out[:n]
        return chunk


line_kinds = st.sampled_from([
    b"ok get", b"ok status", b"begin name=A.TXT offset=0 length=10 size=10",
    b"data 0 00000000 00", b"data x y z", b"err", b"err io", b"s 1 2 3", b"file A.TXT x",
    b"ok list files=3", b"\x00\xff", b"#", b"ok id protocol=1", b"   ", b"data", b"begin",
    b"ok", b"begin name=A.TXT offset=0 length=x size=10", b"data 0 ZZZZZZZZ 0",
])


@settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(st.lists(st.one_of(line_kinds, st.binary(max_size=40)), max_size=12),
       st.sampled_from(["status", "list", "get", "identify"]))
def test_any_reply_gives_a_result_or_a_clean_error(lines, call):
    """Whatever the device sends back, the client returns or raises LinkError /
    DeviceError: never another exception, never a hang."""
    reply = b"\n".join(lines) + b"\n"
    link = SerialLink(GarbageDevice(reply), timeout_s=0.05)
    try:
        if call == "get":
            link.get("A.TXT", max_resumes=1)
        elif call == "list":
            link.list_files()
        elif call == "identify":
            link.identify()
        else:
            link.status()
    except (LinkError, DeviceError):
        pass


def test_a_whole_transfer_crc_that_disagrees_is_asked_for_again(tmp_path):
    data = random_bytes(3000, seed=5)
    dev, link = make_link({"A.TXT": data})
    dev.bad_total_crc = True   # every reply's final CRC is wrong ...
    with pytest.raises(LinkError, match="CRC-32"):
        link.get("A.TXT", max_resumes=2)
    assert sum(c.startswith("get") for c in dev.commands) == 3

    class OnceBad(FakeDevice):   # ... or only the first one (a damaged ok line)
        def _say(self, line):
            if line.startswith("ok get") and not getattr(self, "spoilt", False):
                self.spoilt = True
                line = line[:-1] + ("0" if line[-1] != "0" else "1")
            super()._say(line)

    dev = OnceBad({"A.TXT": data})
    link = SerialLink(dev, timeout_s=0.3)
    out = tmp_path / "a.bin"
    with open(out, "ab") as fh:   # as host pull writes its .part
        fh.write(b"prefix")
        t = link.get("A.TXT", out=fh)
    assert out.read_bytes() == b"prefix" + data
    assert t.resumes == 1 and t.length == len(data) and t.crc32 == zlib.crc32(data)
    assert [c for c in dev.commands if c.startswith("get")] == ["get A.TXT 0", "get A.TXT 0 3000"]


class Talker:
    """A port with something else on the other end: it sends ``lines`` over
    and over whatever it is told (a GPS, another board's debug output)."""

    timeout = 0.01

    def __init__(self, lines: list[bytes]):
        self.lines = lines
        self.k = 0

    def write(self, data: bytes) -> int:
        return len(data)

    def read(self, _n: int) -> bytes:
        time.sleep(0.001)
        if not self.lines:
            return b""
        self.k += 1
        return self.lines[self.k % len(self.lines)]


@pytest.mark.parametrize("lines, words", [
    ([], "silent"),
    ([b"$GPGGA,123519,4807.038,N,01131.000,E,1,08,0.9,545.4,M,46.9,M,,*47\r\n"],
     "not in the recorder's protocol"),
    ([b"\xf0\x9f\x00\xff binary junk \x80\n"], "not in the recorder's protocol"),
])
def test_sync_says_whether_the_other_end_is_silent_or_someone_else(lines, words):
    link = SerialLink(Talker(lines), timeout_s=0.3)
    with pytest.raises(LinkError, match=words):
        link.sync()


@pytest.mark.parametrize("ident, words", [
    ("ok id device=gps fw=1 protocol=1", "not a disc flight recorder"),
    ("ok id device=dfr fw=9.0.0 protocol=2 card_format=2", "protocol 2"),
])
def test_sync_refuses_another_device_or_protocol_version(ident, words):
    dev, link = make_link({})
    dev.ident = ident
    with pytest.raises(LinkError, match=words):
        link.sync()


# ---- host pull's file contract, over the scripted device ------------------

def _pull(monkeypatch, dev, *argv):
    from host.cli import main
    from host.commands import _device

    def fake_open(_device, timeout_s=3.0, **_):
        link = SerialLink(dev, timeout_s=timeout_s)
        link.sync()
        return link

    monkeypatch.setattr(_device.SerialLink, "open", staticmethod(fake_open))
    return main(["pull", "--port", "fake", "--timeout", "0.3", *argv])


def _card(n_lines: int, seed: int = 0) -> bytes:
    rng = random.Random(seed)
    body = "".join(f"{i},{rng.randrange(10**6)},{rng.randrange(4096)}\n" for i in range(n_lines))
    data = body.encode()
    return data + b"\0" * (-len(data) % 512) + b"\0" * 2048   # sector padding, blank tail


def test_pull_copies_every_file_and_updates_a_grown_copy_incrementally(monkeypatch, tmp_path,
                                                                        capsys):
    a, b = _card(300, 1), _card(50, 2)
    dev = FakeDevice({"LOG00001.TXT": a, "LOG00002.TXT": b})
    assert _pull(monkeypatch, dev, "-o", str(tmp_path)) == 0
    assert (tmp_path / "LOG00001.TXT").read_bytes() == a.rstrip(b"\0")
    assert (tmp_path / "LOG00002.TXT").read_bytes() == b.rstrip(b"\0")
    assert not list(tmp_path.glob("*.part"))
    capsys.readouterr()
    # nothing new: up to date, the file is left as it is
    assert _pull(monkeypatch, dev, "-o", str(tmp_path), "LOG00002.TXT") == 0
    assert "up to date" in capsys.readouterr().out
    # the file being recorded grew: only the new bytes come (plus the 512 compared)
    grown = a.rstrip(b"\0") + _card(200, 3)
    dev.files["LOG00001.TXT"] = grown
    dev.commands.clear()
    assert _pull(monkeypatch, dev, "-o", str(tmp_path), "log00001.txt") == 0
    assert (tmp_path / "LOG00001.TXT").read_bytes() == grown.rstrip(b"\0")
    have = len(a.rstrip(b"\0"))
    gets = [c for c in dev.commands if c.startswith("get")]
    assert gets == [f"get LOG00001.TXT {have - 512} 512", f"get LOG00001.TXT {have}"]
    assert f"continued from byte {have}" in capsys.readouterr().out


def test_pull_refuses_to_overwrite_a_copy_of_another_recording(monkeypatch, tmp_path, capsys):
    old = _card(300, 1).rstrip(b"\0")
    (tmp_path / "LOG00001.TXT").write_bytes(old)
    new = _card(400, 9)
    dev = FakeDevice({"LOG00001.TXT": new})
    assert _pull(monkeypatch, dev, "-o", str(tmp_path)) == 1
    err = capsys.readouterr().err
    assert "differs" in err and "--force" in err
    assert (tmp_path / "LOG00001.TXT").read_bytes() == old
    assert not (tmp_path / "LOG00001.TXT.part").exists()
    assert _pull(monkeypatch, dev, "-o", str(tmp_path), "--force") == 0
    assert (tmp_path / "LOG00001.TXT").read_bytes() == new.rstrip(b"\0")


def test_pull_resumes_a_part_and_restarts_a_part_that_does_not_match(monkeypatch, tmp_path,
                                                                     caplog):
    data = _card(400, 4)
    true = data.rstrip(b"\0")
    dev = FakeDevice({"LOG00001.TXT": data})
    part = tmp_path / "LOG00001.TXT.part"
    part.write_bytes(true[:5000])
    assert _pull(monkeypatch, dev, "-o", str(tmp_path)) == 0
    assert (tmp_path / "LOG00001.TXT").read_bytes() == true
    assert [c for c in dev.commands if c.startswith("get")][-1] == "get LOG00001.TXT 5000"
    # a .part whose bytes are not the card's is thrown away, not continued
    (tmp_path / "LOG00001.TXT").unlink()
    part.write_bytes(true[:4000] + b"X" * 1000)
    assert _pull(monkeypatch, dev, "-o", str(tmp_path)) == 0
    assert (tmp_path / "LOG00001.TXT").read_bytes() == true
    assert "not on the card any more" in caplog.text


def test_pull_that_fails_leaves_only_a_part_and_names_it(monkeypatch, tmp_path, capsys):
    data = _card(400, 4)
    dev = FakeDevice({"LOG00001.TXT": data})
    dev.stall = set(range(0, 64 * 1000, 64))   # the link dies at every chunk
    assert _pull(monkeypatch, dev, "-o", str(tmp_path), "--retries", "2") == 1
    err = capsys.readouterr().err
    assert "LOG00001.TXT.part" in err and "run again" in err
    assert not (tmp_path / "LOG00001.TXT").exists()
    # (the stall fires once per offset: every retry got one more chunk)
    part = (tmp_path / "LOG00001.TXT.part").read_bytes()
    assert data.startswith(part) and len(part) == 2 * 64
    dev.stall.clear()
    assert _pull(monkeypatch, dev, "-o", str(tmp_path)) == 0
    assert (tmp_path / "LOG00001.TXT").read_bytes() == data.rstrip(b"\0")


def test_pull_names_a_file_the_card_does_not_have(monkeypatch, tmp_path, capsys):
    dev = FakeDevice({"LOG00001.TXT": _card(10)})
    assert _pull(monkeypatch, dev, "-o", str(tmp_path), "LOG00007.TXT") == 1
    assert "LOG00007.TXT: no such file on the card" in capsys.readouterr().err


def test_ctrl_c_during_a_pull_keeps_the_verified_part_and_the_next_pull_resumes(
        monkeypatch, tmp_path, capsys):
    data = _card(2000, 6)
    dev = FakeDevice({"LOG00001.TXT": data})
    reads = [0]
    real_read = dev.read

    def read(n):
        reads[0] += 1
        if reads[0] == 40:   # the user presses Ctrl-C while chunks arrive
            raise KeyboardInterrupt
        return real_read(min(n, 700))

    monkeypatch.setattr(dev, "read", read)
    assert _pull(monkeypatch, dev, "-o", str(tmp_path)) == 130
    assert "run again to resume" in capsys.readouterr().err
    part = (tmp_path / "LOG00001.TXT.part").read_bytes()
    assert not (tmp_path / "LOG00001.TXT").exists()
    assert 0 < len(part) < len(data) and data.startswith(part)
    monkeypatch.setattr(dev, "read", real_read)
    assert _pull(monkeypatch, dev, "-o", str(tmp_path)) == 0
    assert (tmp_path / "LOG00001.TXT").read_bytes() == data.rstrip(b"\0")
    assert f"continued from byte {len(part)}" in capsys.readouterr().out


@pytest.mark.parametrize("method, error, words", [
    ("write", serial.SerialTimeoutException("Write timeout"), "cannot send"),
    ("read", serial.SerialException("device reports readiness to read but returned no data"),
     "link failed"),
])
def test_a_port_that_fails_or_times_out_is_a_link_error(method, error, words):
    dev, link = make_link({})

    def fail(*_):
        raise error

    setattr(dev, method, fail)
    with pytest.raises(LinkError, match=words):
        link.status()


class CheckingDevice(FakeDevice):
    """A recorder that checks command-line checksums (``*HH``) and, on demand,
    receives the next ``damage`` lines with one bit flipped (as line noise
    would), answering ``err checksum`` without acting on them."""

    def __init__(self, files):
        super().__init__(files)
        self.ident += " cmd_checksum=1"
        self.damage = 0
        self.raw_lines: list[str] = []
        self.deleted: list[str] = []

    def _handle(self, line: str) -> None:
        if not line:
            return
        self.raw_lines.append(line)
        if self.damage and line != "id":
            self.damage -= 1
            line = chr(ord(line[0]) ^ 0x04) + line[1:]
        if len(line) > 3 and line[-3] == "*":
            body, want = line[:-3], int(line[-2:], 16)
            got = 0
            for ch in body.encode():
                got ^= ch
            if got != want:
                self._say(f"err checksum line 1: the line says {want:02X}, its bytes give "
                          f"{got:02X}; line ignored")
                return
            line = body
        w = line.split()
        if w[0] == "delete":
            name = w[1].upper()
            if name not in self.files:
                self._say(f'err not_found no such file: "{name}"')
            else:
                del self.files[name]
                self.deleted.append(name)
                self._say(f"ok delete name={name}")
            return
        super()._handle(line)


def test_commands_carry_a_checksum_and_a_damaged_one_is_sent_again(caplog):
    dev = CheckingDevice({"A.TXT": b"x" * 100, "B.TXT": b"y" * 10})
    link = SerialLink(dev, timeout_s=0.3)
    link.sync()
    assert link.checksums
    link.status()
    assert dev.raw_lines[-1] == "status*" + f"{0x73 ^ 0x74 ^ 0x61 ^ 0x74 ^ 0x75 ^ 0x73:02X}"
    dev.damage = 1
    link.delete("a.txt")
    assert dev.deleted == ["A.TXT"] and "B.TXT" in dev.files
    assert "damaged" in caplog.text
    dev.damage = 1
    t = link.get("B.TXT")
    assert t.data == b"y" * 10
    dev.damage = 5   # more damage than retries: a clear refusal, nothing done
    with pytest.raises(DeviceError, match="checksum"):
        link.delete("B.TXT")
    assert "B.TXT" in dev.files


def test_a_recorder_that_does_not_check_gets_plain_lines():
    dev, link = make_link({})
    link.sync()
    link.status()
    assert not link.checksums and dev.commands[-1] == "status"


def test_pull_progress_bar_shows_bytes_rate_and_with_whole_the_share(monkeypatch, tmp_path,
                                                                     capsys):
    data = _card(500, 8)
    dev = FakeDevice({"LOG00001.TXT": data})
    assert _pull(monkeypatch, dev, "-o", str(tmp_path / "a"), "--progress") == 0
    err = capsys.readouterr().err
    final = err.split("\r")[-1]
    assert f"LOG00001.TXT: {len(data.rstrip(bytes(1))) / 1e3:.1f} kB" in final
    assert "/s" in final and "%" not in final   # the data's end is not known in advance
    assert _pull(monkeypatch, dev, "-o", str(tmp_path / "b"), "--progress", "--whole") == 0
    final = capsys.readouterr().err.split("\r")[-1]
    assert "100.0%" in final and "#" * 24 in final
    assert _pull(monkeypatch, dev, "-o", str(tmp_path / "c"), "--no-progress") == 0
    assert "\r" not in capsys.readouterr().err


def test_pull_ingest_runs_ingest_on_what_arrived(monkeypatch, tmp_path):
    from pathlib import Path

    card = (Path(__file__).resolve().parents[2] / "examples" / "card.txt").read_bytes()
    dev = FakeDevice({"LOG00001.TXT": card + bytes(-len(card) % 512 + 1024)})
    assert _pull(monkeypatch, dev, "-o", str(tmp_path), "--ingest",
                 "--ingest-option=--no-plots") == 0
    assert (tmp_path / "LOG00001.TXT").read_bytes() == card
    out = tmp_path / "LOG00001.TXT.ingest"
    rows = (out / "flights.csv").read_text().splitlines()
    assert len(rows) == 1 + 12   # the example card's twelve throws
    assert not list(out.glob("*.png"))


def test_stray_and_stale_replies_are_not_taken_for_the_answer():
    """A '*HH' whose '*' became a line end: the command ran, then its two
    digits come back as an unknown command; a command answered twice."""
    dev, link = make_link({"A.TXT": b"abc" * 50})
    dev.out += b'err unknown_command "4F" (type help)\nok rate hz=40 rec=1\n'
    assert link.status()["seq"] == 42
    dev.out += b'err unknown_command "0d" (type help)\n'
    assert link.get("A.TXT").data == b"abc" * 50
    dev.out += b"ok stop session=1 samples=3\n"
    assert [f.name for f in link.list_files()] == ["A.TXT"]
    dev.out += b'err unknown_command "frob" (type help)\n'
    with pytest.raises(DeviceError, match="unknown_command"):
        link.command("stop", retries=0)


def test_a_damaged_file_list_or_header_is_asked_for_again(caplog):
    header = ["#DFR,format=1,session=1,fw=0.1.0*3F", "#data*33"]

    class Flaky(FakeDevice):
        spoil: ClassVar[dict[str, int]] = {"list": 1, "header": 1}

        def _handle(self, line):
            word = line.split()[0] if line.strip() else ""
            if word == "header":
                self.commands.append(line)
                for h in header:
                    bad = self.spoil["header"] > 0
                    self._say("h " + (h.replace("DFR", "DFQ") if bad else h))
                self.spoil["header"] -= 1
                self._say(f"ok header lines={len(header)} rec=0 session=1")
                return
            if word == "list" and self.spoil["list"] > 0:
                self.spoil["list"] -= 1
                self.commands.append(line)
                self._say("file LOG0\x7f001.TXT 512")   # a bit flipped on the way
                self._say("ok list files=1")
                return
            super()._handle(line)

    dev = Flaky({"LOG00001.TXT": b"x" * 512})
    link = SerialLink(dev, timeout_s=0.3)
    assert [f.name for f in link.list_files()] == ["LOG00001.TXT"]
    assert link.header() == header
    assert dev.commands.count("list") == 2 and dev.commands.count("header") == 2
    assert "damaged" in caplog.text


# ---- one .part rule for --whole and plain pulls; outputs that are refused ------

def _trimmed_rule(card: bytes) -> bytes:
    """What a plain pull keeps: the bytes before the first sector-aligned blank
    512-byte block (NUL or 0xFF), without trailing NULs."""
    for at in range(0, len(card) - 511, 512):
        s = card[at:at + 512]
        if s.count(0) == 512 or s.count(0xFF) == 512:
            return card[:at].rstrip(b"\0")
    return card.rstrip(b"\0")


def _interrupt_at(monkeypatch, dev, nth: int) -> None:
    reads = [0]
    real = FakeDevice.read.__get__(dev)

    def read(n):
        reads[0] += 1
        if reads[0] == nth:
            raise KeyboardInterrupt
        return real(min(n, 700))

    monkeypatch.setattr(dev, "read", read)


@pytest.mark.parametrize("first, then", [("whole", "plain"), ("plain", "whole")])
@pytest.mark.parametrize("nth", [6, 14, 30])
def test_a_pull_interrupted_in_one_mode_and_resumed_in_the_other_follows_the_second_rule(
        monkeypatch, tmp_path, capsys, first, then, nth):
    body = _card(300, 11)                 # ~4.3 kB of lines, NUL to the sector end
    data = body.rstrip(b"\0") + b"\0" * 37 + b"x\n"   # NULs inside the data are data
    card = data + b"\0" * (-len(data) % 512) + b"\0" * 9000  # blank tail, not sector-aligned
    dev = FakeDevice({"LOG00001.TXT": card})
    mode = {"whole": ["--whole"], "plain": []}
    _interrupt_at(monkeypatch, dev, nth)
    rc = _pull(monkeypatch, dev, "-o", str(tmp_path), *mode[first])
    part = tmp_path / "LOG00001.TXT.part"
    if rc == 0:  # the first pull ended before the interrupt came: nothing to resume
        assert first == "plain" and nth > 14
        return
    assert rc == 130
    kept = part.read_bytes()
    assert card.startswith(kept) and 0 < len(kept) < len(card)
    if first == "whole" and nth == 30:
        assert len(kept) > len(data) + 512  # the interrupted copy holds blank sectors
    monkeypatch.setattr(dev, "read", FakeDevice.read.__get__(dev))
    capsys.readouterr()
    assert _pull(monkeypatch, dev, "-o", str(tmp_path), *mode[then]) == 0
    want = card if then == "whole" else _trimmed_rule(card)
    assert want == (card if then == "whole" else data)
    assert (tmp_path / "LOG00001.TXT").read_bytes() == want
    assert not part.exists()
    out = capsys.readouterr().out
    assert ("blank tail dropped" in out) == (then == "plain")
    cut = len(kept) - len(data)
    assert (f"{cut} blank bytes of the earlier copy dropped" in out) == (
        then == "plain" and cut > 0)


def test_a_plain_pull_of_a_whole_copy_keeps_the_data_only(monkeypatch, tmp_path, capsys):
    card = _card(200, 12) + b"\xff" * 1024   # an erased (0xFF) tail after the NULs
    dev = FakeDevice({"LOG00001.TXT": card})
    assert _pull(monkeypatch, dev, "-o", str(tmp_path), "--whole") == 0
    assert (tmp_path / "LOG00001.TXT").read_bytes() == card
    assert _pull(monkeypatch, dev, "-o", str(tmp_path)) == 0
    assert (tmp_path / "LOG00001.TXT").read_bytes() == _trimmed_rule(card)
    assert _pull(monkeypatch, dev, "-o", str(tmp_path)) == 0
    assert "up to date" in capsys.readouterr().out


def test_failed_pulls_leave_no_directories_and_no_empty_parts(monkeypatch, tmp_path, capsys):
    dev = FakeDevice({"LOG00001.TXT": _card(50)})
    out = tmp_path / "new" / "sub"
    assert _pull(monkeypatch, dev, "-o", str(out), "LOG00007.TXT") == 1
    assert not (tmp_path / "new").exists()
    dev.stall = {0}   # the link dies before the first chunk: nothing verified
    assert _pull(monkeypatch, dev, "-o", str(out), "--retries", "0") == 1
    assert not (tmp_path / "new").exists()
    assert _pull(monkeypatch, dev, "-o", str(out), "--list") == 0
    assert not (tmp_path / "new").exists()
    # one verified chunk: kept, and so is its directory
    dev.stall = {64}
    assert _pull(monkeypatch, dev, "-o", str(out), "--retries", "0") == 1
    assert (out / "LOG00001.TXT.part").stat().st_size == 64
    assert "run again to resume" in capsys.readouterr().err


@pytest.mark.parametrize("where", ["file", "parent_file"])
def test_an_output_directory_that_is_a_file_is_one_clear_line(monkeypatch, tmp_path, capsys,
                                                               where):
    f = tmp_path / "card.txt"
    f.write_text("mine\n")
    target = f if where == "file" else f / "sub"
    dev = FakeDevice({"LOG00001.TXT": _card(50)})
    assert _pull(monkeypatch, dev, "-o", str(target)) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and str(f) in err[0] and "not a directory" in err[0]
    assert "Errno" not in err[0]
    assert f.read_text() == "mine\n" and dev.commands == []


def test_bad_ingest_options_fail_before_anything_is_copied(monkeypatch, tmp_path, capsys):
    dev = FakeDevice({"LOG00001.TXT": _card(50)})
    assert _pull(monkeypatch, dev, "-o", str(tmp_path / "o"), "--ingest",
                 "--ingest-option=--bogus") == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "--bogus" in err[0]
    assert dev.commands == [] and not (tmp_path / "o").exists()


@pytest.mark.parametrize("what", ["dir", "fifo", "part_fifo"])
def test_a_target_that_is_not_a_regular_file_is_never_replaced(monkeypatch, tmp_path, capsys,
                                                                what):
    import os
    import stat

    dev = FakeDevice({"LOG00001.TXT": _card(50), "LOG00002.TXT": _card(20, 3)})
    dest = tmp_path / "LOG00001.TXT"
    if what == "dir":
        dest.mkdir()
    elif what == "fifo":
        os.mkfifo(dest)
    else:
        os.mkfifo(tmp_path / "LOG00001.TXT.part")
    assert _pull(monkeypatch, dev, "-o", str(tmp_path)) == 1
    err = capsys.readouterr().err
    assert "LOG00001.TXT" in err and "not copied" in err
    if what == "dir":
        assert dest.is_dir()
    elif what == "fifo":
        assert stat.S_ISFIFO(dest.lstat().st_mode)
    else:
        assert stat.S_ISFIFO((tmp_path / "LOG00001.TXT.part").lstat().st_mode)
    # the other file is copied all the same
    assert (tmp_path / "LOG00002.TXT").read_bytes() == _card(20, 3).rstrip(b"\0")
