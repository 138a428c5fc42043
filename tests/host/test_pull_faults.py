"""`host pull` over a faulty link: the native recorder (the real firmware
protocol) on a pty, the host on the far side of pty_proxy, which drops,
corrupts and delays bytes, stalls and cuts the link.

The contract checked for every fault mix: a pull either returns 0 and the
copy is byte-identical to the card, or returns 1, leaves no DIR/NAME, keeps
a DIR/NAME.part that is a prefix of the card's bytes and names the file on
stderr; and the next pull over a working link completes it, fetching only
the bytes the .part lacks.

Every pull test runs in each transfer mode (``mode``): binary frames as the
host asks for them from this recorder (``bin``: ``bget ... FRAME``, 16 KB
flipped frames), binary frames as a host asks without FRAME (``bin512``:
512-byte frames, what a host gets from firmware without ``bget_max``, and
what an older host asks for) and hex ``data`` lines (``--hex``, what old
firmware gets).

The card holds a file the native recorder itself recorded (replayed from a
CSV) before it was powered up for serving, stopped (``--no-start``), so its
content is fixed and known."""

from __future__ import annotations

import os
import re
import subprocess
import threading
import time
import tty
from pathlib import Path

import numpy as np
import pytest
import serial
from native_recorder import Served
from pty_proxy import Faults, Plan, PtyProxy

import host.serial.link
from host.card import read_card
from host.cli import main
from host.serial import SerialLink

pytestmark = pytest.mark.e2e

NAME = "LOG00001.TXT"
ROWS = 3500               # about 215 kB of card
FILE_BYTES = 1 << 20      # the pre-allocation: the rest of the file is NUL
TIMEOUT = ["--timeout", "0.5"]
HEADER = ("t_us,acc_x_mps2,acc_y_mps2,acc_z_mps2,gyro_x_rad_s,gyro_y_rad_s,gyro_z_rad_s,"
          "mag_x_T,mag_y_T,mag_z_T,fault")
SUMMARY = re.compile(r": (\d+) bytes \(crc32 [0-9A-F]{8} of (\d+) fetched")


# ---- the card and the recorder --------------------------------------------------

@pytest.fixture(scope="module")
def card(recorder, tmp_path_factory) -> tuple[Path, bytes]:
    """(card directory, the bytes of NAME without its NUL tail)."""
    root = tmp_path_factory.mktemp("faults")
    rng = np.random.default_rng(8)
    t = 3000 + 25000 * np.arange(ROWS) + rng.integers(0, 900, ROWS)
    vals = np.hstack([rng.uniform(-150, 150, (ROWS, 3)), rng.uniform(-40, 40, (ROWS, 3)),
                      rng.uniform(-2e-4, 2e-4, (ROWS, 3))])
    csv = root / "rows.csv"
    with open(csv, "w") as fh:
        fh.write(HEADER + "\n")
        for ti, row in zip(t, vals, strict=True):
            fh.write(f"{ti}," + ",".join(f"{v:.7g}" for v in row) + ",\n")
    card_dir = root / "card"
    res = subprocess.run([str(recorder), "--csv", str(csv), "--out-dir", str(card_dir),
                          "--file-bytes", str(FILE_BYTES), "--quiet"],
                         capture_output=True, text=True)
    assert res.returncode == 0, res.stderr
    raw = (card_dir / NAME).read_bytes()
    assert len(raw) == FILE_BYTES
    truth = raw.rstrip(b"\0")
    assert 150_000 < len(truth) < 400_000 and truth.endswith(b"\n")
    return card_dir, truth


@pytest.fixture(scope="module")
def served(recorder, card):
    with Served(recorder, card[0], start=False) as s:
        yield s


@pytest.fixture
def truth(card) -> bytes:
    return card[1]


def quiesce(port_path: str, quiet_s: float = 0.2, timeout_s: float = 5.0) -> None:
    """Bring the recorder to rest, as a person would before trying again: Ctrl-C
    (it ends any transfer a failed pull left running) until nothing has arrived
    for ``quiet_s``; late replies to the failed pull's requests are read and
    dropped here."""
    end = time.monotonic() + timeout_s
    with serial.Serial(port_path, timeout=0.02) as port:
        last = time.monotonic()
        while time.monotonic() - last < quiet_s:
            assert time.monotonic() < end, "the recorder does not come to rest"
            port.write(b"\x03")
            t = time.monotonic()
            while time.monotonic() - t < 0.05:
                if port.read(65536):
                    last = time.monotonic()


MODES = {"bin": [], "bin512": [], "hex": ["--hex"]}
WIRE_PER_BYTE = {"bin": 1.00, "bin512": 1.07, "hex": 2.36}  # wire bytes per card byte


@pytest.fixture(params=sorted(MODES))
def mode(request, monkeypatch) -> str:
    """The transfer mode of a pull test: "bin" (bget with FRAME), "bin512"
    (bget without FRAME: the host asks for no frame size) or "hex" (data lines)."""
    if request.param == "bin512":
        monkeypatch.setattr(host.serial.link, "PREFERRED_FRAME", None)
    return request.param


def pull(port: str, out: Path, *more: str, mode: str = "bin") -> int:
    return main(["pull", "--port", port, "-o", str(out), *TIMEOUT, *MODES[mode], *more, NAME])


def fetched(stdout: str) -> tuple[int, int]:
    """(bytes in the copy, bytes fetched) from pull's summary line."""
    m = SUMMARY.search(stdout)
    assert m, stdout
    return int(m.group(1)), int(m.group(2))


# ---- the proxy itself, on a bare pty pair ---------------------------------------

@pytest.fixture
def bare_pty():
    """(our end, the path a proxy connects to) of a pty pair standing in for a device."""
    master, slave = os.openpty()
    tty.setraw(master)
    tty.setraw(slave)
    os.set_blocking(master, False)
    yield master, os.ttyname(slave)
    os.close(master)
    os.close(slave)


def _send(fd: int, data: bytes) -> threading.Thread:
    def run():
        view = memoryview(data)
        while view:
            try:
                n = os.write(fd, view[:4096])
            except BlockingIOError:
                time.sleep(0.001)
                continue
            view = view[n:]
    th = threading.Thread(target=run)
    th.start()
    return th


def _receive(port, quiet_s: float = 0.15) -> bytes:
    got = bytearray()
    last = time.monotonic()
    while time.monotonic() - last < quiet_s:
        c = port.read(65536)
        if c:
            got += c
            last = time.monotonic()
    return bytes(got)


def _through(bare_pty, plan: Plan, data: bytes, seed: int = 1, quiet_s: float = 0.15):
    """Send ``data`` device->host through a proxy with ``plan``; (bytes received,
    counters, seconds from the first write to the last byte)."""
    master, path = bare_pty
    with PtyProxy(path, plan, seed=seed) as px, serial.Serial(px.path, timeout=0.05) as port:
        t0 = time.monotonic()
        th = _send(master, data)
        got = _receive(port, quiet_s)
        th.join()
        return got, px.counters, time.monotonic() - t0


def test_proxy_clean_link_passes_every_byte_both_ways(bare_pty):
    master, path = bare_pty
    data = bytes(range(256)) * 400
    with PtyProxy(path) as px, serial.Serial(px.path, timeout=0.05) as port:
        th = _send(master, data)
        assert _receive(port) == data
        th.join()
        port.write(data[:5000])          # host -> device, raw: \r, \n, 0x03 unchanged
        back = bytearray()
        end = time.monotonic() + 3
        while len(back) < 5000 and time.monotonic() < end:
            try:
                back += os.read(master, 8192)
            except BlockingIOError:
                time.sleep(0.01)
        assert bytes(back) == data[:5000]
        assert px.counters.delivered == {"to_host": len(data), "to_device": 5000}


def test_proxy_drops_and_corrupts_as_counted(bare_pty):
    data = bytes(range(1, 256)) * 400
    got, c, _ = _through(bare_pty, Plan(to_host=Faults(corrupt_p=0.01)), data)
    assert len(got) == len(data)
    diff = sum(a != b for a, b in zip(got, data, strict=True))
    assert diff == c.corrupted["to_host"] and 500 < diff < 1500
    got, c, _ = _through(bare_pty, Plan(to_host=Faults(drop_p=0.01)), data)
    assert len(got) == len(data) - c.dropped["to_host"] and 500 < c.dropped["to_host"] < 1500
    it = iter(data)
    assert all(b in it for b in got)     # what arrives is a subsequence, in order


def test_proxy_delays_stalls_and_cuts(bare_pty):
    data = b"x" * 20000
    got, _, dt = _through(bare_pty, Plan(to_host=Faults(latency_s=0.2)), data, quiet_s=0.3)
    assert got == data and dt >= 0.2 + 0.3   # latency, then the receiver's quiet time
    got, c, dt = _through(bare_pty, Plan(to_host=Faults(stall_p=1e-4, stall_s=0.2)), data,
                          seed=3, quiet_s=0.35)
    assert got == data and c.stalls["to_host"] >= 1 and dt >= 0.2 * c.stalls["to_host"]
    got, c, _ = _through(bare_pty, Plan(cut_after_bytes=12345), data)
    assert got == data[:12345] and c.cuts == 1 and c.heals == 0
    assert c.lost_in_cut["to_host"] == len(data) - 12345


def test_proxy_cut_heals_and_leaves_no_threads_or_fds(bare_pty):
    master, path = bare_pty
    fds = len(os.listdir("/proc/self/fd"))
    threads = threading.active_count()
    with PtyProxy(path, Plan(cut_at_s=0.0, heal_after_s=0.3)) as px, \
            serial.Serial(px.path, timeout=0.05) as port:
        time.sleep(0.05)
        assert px.is_cut
        _send(master, b"lost").join()
        assert _receive(port, 0.1) == b""
        time.sleep(0.3)
        assert not px.is_cut
        _send(master, b"heard").join()
        assert _receive(port, 0.1) == b"heard"
        assert px.counters.heals == 1
    assert len(os.listdir("/proc/self/fd")) == fds
    assert threading.active_count() == threads


# ---- host pull through the proxy --------------------------------------------------

def test_the_card_lists_a_file_that_was_there_at_power_up(served):
    with SerialLink.open(served.pty, timeout_s=2.0) as link:
        files = {f.name: f.size_bytes for f in link.list_files()}
        assert link.status()["rec"] == 0
    assert files[NAME] == FILE_BYTES
    c = read_card(served.card / NAME)
    assert [s.n for s in c.sessions] == [ROWS]
    assert not [i for i in c.issues if i.severity == "error"]


def test_clean_link_gives_identical_bytes(served, truth, tmp_path, capsys, mode):
    with PtyProxy(served.pty) as px:
        assert pull(px.path, tmp_path, mode=mode) == 0
    assert (tmp_path / NAME).read_bytes() == truth
    assert not (tmp_path / f"{NAME}.part").exists()
    out = capsys.readouterr().out
    assert fetched(out) == (len(truth), len(truth))
    assert ("as hex lines" in out) == (mode == "hex")


def _mix(seed: int, wire_bytes: int) -> tuple[Plan, list[str]]:
    """A fault mix drawn from ``seed`` (and the pull options it needs);
    ``wire_bytes``: what the transfer puts on the wire (a cut for good falls
    before its end)."""
    import random

    r = random.Random(seed)
    kind = seed % 5
    wire = lambda: Faults(drop_p=r.choice([0, 3e-6, 1e-5]),  # noqa: E731
                          corrupt_p=r.choice([0, 3e-6, 1e-5]),
                          latency_s=r.choice([0, 0.001]), jitter_s=r.choice([0, 0.003]))
    if kind == 0:        # line noise, host-bound bytes
        return Plan(to_host=wire()), []
    if kind == 1:        # line noise both ways (damaged commands too), stalls over the timeout
        return Plan(to_host=Faults(drop_p=5e-6, corrupt_p=5e-6, stall_p=2e-6, stall_s=0.7),
                    to_device=Faults(corrupt_p=2e-3, drop_p=1e-3)), []
    if kind == 2:        # a cut mid-transfer that heals
        return Plan(to_host=wire(), cut_after_bytes=r.randrange(40_000, 400_000),
                    heal_after_s=r.uniform(0.3, 1.2)), []
    quiet = Faults(drop_p=r.choice([0, 3e-6]), corrupt_p=r.choice([0, 3e-6]))
    if kind == 3:        # a cut mid-transfer that never heals
        return Plan(to_host=quiet,
                    cut_after_bytes=r.randrange(20_000, min(400_000, wire_bytes * 9 // 10))), \
            ["--retries", "1"]
    # a cut at a time that never heals (the transfer starts about 15 ms in
    # and takes about 50 ms on a clean link)
    return Plan(to_host=quiet, cut_at_s=r.uniform(0.03, 0.06)), ["--retries", "1"]


@pytest.mark.parametrize("seed", range(15))
def test_every_faulty_pull_completes_or_fails_cleanly_and_resumes(
        served, truth, tmp_path, capsys, seed, mode):
    plan, opts = _mix(seed, int(len(truth) * WIRE_PER_BYTE[mode]))
    dest, part = tmp_path / NAME, tmp_path / f"{NAME}.part"
    with PtyProxy(served.pty, plan, seed=seed) as px:
        rc = pull(px.path, tmp_path, *opts, mode=mode)
        out, err = capsys.readouterr()
        if plan.cut_after_bytes is not None and plan.heal_after_s is None:
            assert rc == 1   # cut for good before the last byte: this pull cannot complete
        if rc == 0:
            assert dest.read_bytes() == truth
            assert not part.exists()
            return
        assert rc == 1, err
        assert not dest.exists()
        if not part.exists():
            # the cut came before the transfer began (the error names the
            # port) or before its first verified byte (it names the file; an
            # empty .part is not kept)
            assert (px.path in err or f"{NAME}: " in err) and NAME not in out
        else:
            assert NAME in err
        have = part.read_bytes() if part.exists() else b""
        assert truth.startswith(have), f"{part} is not a prefix of the card's bytes"
        # The next pull, over a good link (a new cable: nothing of the old
        # traffic still on its way) and with the recorder at rest, completes
        # the copy and fetches only what is missing.
        px.set_plan(Plan(), drop_in_flight=True)
        quiesce(px.path)
        assert pull(px.path, tmp_path, mode=mode) == 0, capsys.readouterr().err
    assert dest.read_bytes() == truth
    assert not part.exists()
    assert fetched(capsys.readouterr().out) == (len(truth), len(truth) - len(have))


def test_a_part_that_does_not_match_the_card_is_fetched_anew(served, truth, tmp_path, capsys,
                                                             mode):
    bad = bytearray(truth[:100_000])
    bad[-10:] = bytes(x ^ 0x20 for x in bad[-10:])
    (tmp_path / f"{NAME}.part").write_bytes(bad)
    with PtyProxy(served.pty) as px:
        assert pull(px.path, tmp_path, mode=mode) == 0
    assert (tmp_path / NAME).read_bytes() == truth
    assert not (tmp_path / f"{NAME}.part").exists()
    out = capsys.readouterr().out
    assert fetched(out) == (len(truth), len(truth))
    assert ("as hex lines" in out) == (mode == "hex")


def test_a_transfer_an_earlier_client_left_running_does_not_stop_the_next_pull(
        served, truth, tmp_path, mode):
    # an earlier host asked for the whole file (1 MiB: 2.4 MB of hex lines,
    # 1.1 MB of frames) and vanished
    with serial.Serial(served.pty, timeout=0.05) as port:
        port.write(f"{'get' if mode == 'hex' else 'bget'} {NAME}\n".encode())
        assert port.read(4096).startswith(b"begin ")
    assert pull(served.pty, tmp_path, mode=mode) == 0
    assert (tmp_path / NAME).read_bytes() == truth


def test_a_late_reply_to_an_earlier_client_does_not_break_the_next_pull(
        served, truth, tmp_path, mode):
    # 50 ms of latency: the answer to the `id` an earlier client sent just
    # before it closed arrives after the next pull's sync has sent its own
    with PtyProxy(served.pty, Plan(to_host=Faults(latency_s=0.05))) as px:
        with serial.Serial(px.path, timeout=0.05) as port:
            port.write(b"id\n")
        assert pull(px.path, tmp_path, mode=mode) == 0
    assert (tmp_path / NAME).read_bytes() == truth


def test_a_noisy_link_that_gets_further_each_time_completes_in_one_pull(served, truth,
                                                                        tmp_path, capsys, mode):
    # ~25 damaged chunks over the ~530 kB of hex lines (~11 over the 230 kB
    # of frames): every restart gets further, so --retries (restarts in a row
    # without progress) is never used up
    with PtyProxy(served.pty, Plan(to_host=Faults(corrupt_p=5e-5)), seed=4) as px:
        rc = pull(px.path, tmp_path, mode=mode)
    out = capsys.readouterr()
    assert rc == 0, out.err
    assert (tmp_path / NAME).read_bytes() == truth
    assert re.search(r"\d+ chunk retries", out.out)


@pytest.mark.parametrize("seed", range(8))
def test_damaged_and_lost_commands_never_cost_verified_bytes(served, truth, tmp_path, capsys,
                                                             seed, mode):
    # host->device noise: Ctrl-C, `id` and `get` lines damaged or lost; the
    # recorder answers err checksum/garbage (it did nothing) or nothing at all
    plan = Plan(to_device=Faults(corrupt_p=2e-3, drop_p=1e-3), to_host=Faults(corrupt_p=5e-6))
    with PtyProxy(served.pty, plan, seed=seed) as px:
        rc = pull(px.path, tmp_path, mode=mode)
        err1 = capsys.readouterr().err
        part = tmp_path / (NAME + ".part")
        if rc != 0:
            assert not (tmp_path / NAME).exists(), err1
            if part.exists():
                assert truth.startswith(part.read_bytes()), err1
        px.set_plan(Plan(), drop_in_flight=True)
        quiesce(px.path)
        assert pull(px.path, tmp_path, mode=mode) == 0, err1 + capsys.readouterr().err
    assert (tmp_path / NAME).read_bytes() == truth
