#!/usr/bin/env python3
"""Benchmark of `host pull` over a pty, hex lines against binary frames,
against the raw byte rate of a pty.

A 10 MB card file, recorded by the native recorder itself (a CSV of random
samples replayed into a card directory), is served by the native recorder
on a pty (stopped, ``--no-start``). Side by side, in each round:

(a) raw: a separate process creates a pty (os.openpty, raw mode, as the
    recorder does) and writes as many bytes into its master as a hex pull
    puts on the wire, as fast as it can; this process reads the slave with
    pyserial (the same read loop as host.serial.link: ``in_waiting`` bytes,
    at least one);
(b) pull hex, pull bin512 and pull bin: ``host.cli.main(["pull", ...])``
    run in this process (in-process, so its CPU time is this process's),
    over the recorder's pty, no proxy; hex with ``--hex`` (`get`, `data`
    lines); bin512 as a host that asks without FRAME (`bget NAME OFFSET`:
    512-byte frames, what firmware without `bget_max` gives); bin as the
    host does by default with this recorder (`bget NAME OFFSET - 16384`:
    16 KB flipped frames);
(c) the recorder alone: `get`, `bget` and `bget ... 16384` of the same
    bytes, its pty read with pyserial and the bytes only counted (what the
    device side delivers without the host's work); the `bget` replies' sizes
    give payload/wire.

Printed per round: MB/s of each; the ratios pull/raw in payload bytes (the
file) and in wire bytes; the CPU seconds of the host and of the recorder
during each pull; the load average; and the same ratios over CPU time (bytes
per CPU second of the busier side of each pair), which a loaded machine
disturbs far less than wall time. Then one binary pull under cProfile: the
top functions by own time.

Usage: python3 tools/bench/bench_pull.py [--mb 10] [--rounds 3]
"""

from __future__ import annotations

import argparse
import contextlib
import cProfile
import io
import os
import pstats
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
import serial

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "tests" / "host"))

from native_recorder import Served, build_recorder  # noqa: E402

import host.serial.link  # noqa: E402
from host.cli import main as host_main  # noqa: E402

NAME = "LOG00001.TXT"
CHUNK = 64
FRAME = 16384  # what the host asks for from this recorder (host.serial.link.PREFERRED_FRAME)
HEADER = ("t_us,acc_x_mps2,acc_y_mps2,acc_z_mps2,gyro_x_rad_s,gyro_y_rad_s,gyro_z_rad_s,"
          "mag_x_T,mag_y_T,mag_z_T")

# The writer of the raw measurement: a pty in raw mode, bytes as fast as the
# kernel takes them. argv: number of bytes. Prints the slave's path, then
# waits for a line on stdin before writing, and exits when done.
RAW_WRITER = r"""
import os, sys, tty
n = int(sys.argv[1])
master, slave = os.openpty()
tty.setraw(slave)
print(os.ttyname(slave), flush=True)
sys.stdin.readline()
block = (b"data 123456 0123ABCD " + b"3" * 128 + b"\n") * 400
while n > 0:
    k = os.write(master, block[:n])
    n -= k
sys.stdin.readline()
"""


def make_card(exe: Path, card: Path, mb: float) -> bytes:
    """The native recorder replays random samples (about ``mb`` MB of card)
    into ``card``; returns its file's bytes without the NUL tail."""
    rows = int(mb * 1e6 / 61.5)  # a sample line of these values is about 61.5 bytes
    rng = np.random.default_rng(1)
    t = 1000 + 25000 * np.arange(rows, dtype=np.int64)
    vals = np.hstack([rng.uniform(-150, 150, (rows, 3)), rng.uniform(-40, 40, (rows, 3)),
                      rng.uniform(-2e-4, 2e-4, (rows, 3))])
    csv = card.parent / "rows.csv"
    np.savetxt(csv, np.column_stack([t.astype(float), vals]), fmt=["%d"] + ["%.7g"] * 9,
               delimiter=",", header=HEADER, comments="")
    alloc = (int(mb * 1.5e6) // (1 << 20) + 2) << 20
    res = subprocess.run([str(exe), "--csv", str(csv), "--out-dir", str(card),
                          "--file-bytes", str(alloc), "--quiet"],
                         capture_output=True, text=True)
    if res.returncode != 0:
        raise SystemExit(f"replay failed: {res.stderr.strip()}")
    csv.unlink()
    return (card / NAME).read_bytes().rstrip(b"\0")


def wire_bytes(payload: int, offset: int = 0) -> int:
    """Bytes of the `data` lines that carry ``payload`` bytes from ``offset``
    (`data OFFSET CRC HEX\\n`)."""
    total = 0
    for off in range(offset, offset + payload, CHUNK):
        n = min(CHUNK, offset + payload - off)
        total += 5 + len(str(off)) + 1 + 8 + 1 + 2 * n + 1
    return total


def raw_rate(nbytes: int) -> tuple[int, float, float, float]:
    """(bytes, seconds, reader CPU s, writer CPU s) of one process writing
    ``nbytes`` into a pty and this one reading them with pyserial."""
    w = subprocess.Popen([sys.executable, "-c", RAW_WRITER, str(nbytes)],
                         stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True)
    path = w.stdout.readline().strip()
    got = 0
    with serial.Serial(path, timeout=0.05) as port:
        c_w, c_r = cpu_s(w.pid), time.process_time()
        w.stdin.write("go\n")
        w.stdin.flush()
        t0 = time.perf_counter()
        while got < nbytes:
            got += len(port.read(min(max(port.in_waiting, 1), 65536)))
        dt = time.perf_counter() - t0
        c_w, c_r = cpu_s(w.pid) - c_w, time.process_time() - c_r
    w.stdin.write("done\n")
    w.stdin.close()
    w.wait(timeout=10)
    return got, dt, c_r, c_w


def recorder_rate(port_path: str, payload: int, command: str = "get",
                  frame: int | None = None) -> tuple[int, float]:
    """(wire bytes, seconds) of `COMMAND NAME 0 PAYLOAD [FRAME]` (get or bget) read from
    the recorder's pty with pyserial and only counted (no parsing, no checks):
    what the recorder and the pty deliver, without the host's per-line work.
    The reply's end is its `ok get` line (frames hold no raw line end)."""
    got = 0
    tail = b""
    with serial.Serial(port_path, timeout=0.05) as port:
        port.write(b"\x03\nid\n")
        buf = b""
        while b"ok id" not in buf:
            buf += port.read(4096)
        time.sleep(0.05)
        port.reset_input_buffer()
        t0 = time.perf_counter()
        port.write(f"{command} {NAME} 0 {payload}{'' if frame is None else f' {frame}'}\n"
                   .encode())
        while True:
            chunk = port.read(min(max(port.in_waiting, 1), 65536))
            got += len(chunk)
            tail = (tail + chunk)[-200:]
            i = tail.find(b"\nok get")
            if i >= 0 and tail.endswith(b"\n") and tail.rfind(b"\n", 0, len(tail) - 1) <= i:
                break
        dt = time.perf_counter() - t0
    return got, dt


def cpu_s(pid: int) -> float:
    """User + system CPU seconds of process ``pid`` so far."""
    fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")


def pull_once(port: str, out: Path, *more: str) -> float:
    """Seconds of one pull; ``more``: pull options, and "bin512" for a host
    that asks for no frame size (512-byte frames)."""
    shutil.rmtree(out, ignore_errors=True)
    sink = io.StringIO()
    small = "bin512" in more
    more = tuple(m for m in more if m != "bin512")
    t0 = time.perf_counter()
    with contextlib.redirect_stdout(sink):
        host.serial.link.PREFERRED_FRAME = None if small else FRAME
        try:
            rc = host_main(["pull", "--port", port, "-o", str(out), "--no-progress", *more,
                            NAME])
        finally:
            host.serial.link.PREFERRED_FRAME = FRAME
    dt = time.perf_counter() - t0
    if rc != 0:
        raise SystemExit(f"host pull failed (rc {rc}): {sink.getvalue()}")
    return dt


def timed_pull(rec: Served, out: Path, data: bytes, *more: str) -> tuple[float, float, float]:
    """(seconds, host CPU s, recorder CPU s) of one checked pull."""
    c_host, c_rec = time.process_time(), cpu_s(rec.proc.pid)
    dt = pull_once(rec.pty, out, *more)
    c_host, c_rec = time.process_time() - c_host, cpu_s(rec.proc.pid) - c_rec
    if (out / NAME).read_bytes() != data:
        raise SystemExit("the pulled file differs from the card")
    return dt, c_host, c_rec


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--mb", type=float, default=10.0, help="card file size, MB (default 10)")
    ap.add_argument("--rounds", type=int, default=3)
    args = ap.parse_args()

    exe = build_recorder()
    with tempfile.TemporaryDirectory(prefix="bench_pull_") as tmp:
        tmp = Path(tmp)
        t = time.perf_counter()
        data = make_card(exe, tmp / "card", args.mb)
        payload = len(data)
        wire = wire_bytes(payload)
        print(f"card file {NAME}: {payload} bytes of data (+ NUL tail to "
              f"{(tmp / 'card' / NAME).stat().st_size} bytes), recorded by the native "
              f"recorder in {time.perf_counter() - t:.1f} s; {wire} bytes of hex `data` lines "
              f"({wire / payload:.3f}x)")
        print("host pull: in-process host.cli.main, no proxy; raw: pyserial reading a pty "
              "written by another process as fast as it can, as many bytes as the hex pull's")
        print()
        print(f"{'round':>5} {'raw MB/s':>9} {'hex MB/s':>9} {'b512 MB/s':>9} {'bin MB/s':>9} "
              f"{'hex/raw':>8} {'b512/raw':>8} {'bin/raw':>8} {'bin/hex':>8} {'bin/b512':>8} "
              f"{'cpu host hex/b512/bin':>22} {'cpu rec hex/b512/bin':>21} {'load1':>6}")
        with Served(exe, tmp / "card", start=False) as rec:
            out = tmp / "out"
            timed_pull(rec, out, data)              # warm-up: imports, caches
            timed_pull(rec, out, data, "--hex")
            rows = []
            cpu_rows = []
            for r in range(1, args.rounds + 1):
                nraw, traw, craw_r, craw_w = raw_rate(wire)
                nhex, thex_rec = recorder_rate(rec.pty, payload, "get")
                n512, t512_rec = recorder_rate(rec.pty, payload, "bget")
                nbin, tbin_rec = recorder_rate(rec.pty, payload, "bget", FRAME)
                thex, hhex, rhex = timed_pull(rec, out, data, "--hex")
                t512, h512, r512 = timed_pull(rec, out, data, "bin512")
                tbin, hbin, rbin = timed_pull(rec, out, data)
                raw_bps = nraw / traw
                hex_bps, b512_bps, bin_bps = payload / thex, payload / t512, payload / tbin
                print(f"{r:>5} {raw_bps / 1e6:9.2f} {hex_bps / 1e6:9.2f} {b512_bps / 1e6:9.2f} "
                      f"{bin_bps / 1e6:9.2f} {hex_bps / raw_bps:8.3f} {b512_bps / raw_bps:8.3f} "
                      f"{bin_bps / raw_bps:8.3f} {bin_bps / hex_bps:8.2f} "
                      f"{bin_bps / b512_bps:8.2f} "
                      f"{hhex:8.2f}/{h512:.2f}/{hbin:<8.2f} {rhex:7.2f}/{r512:.2f}/{rbin:<7.2f} "
                      f"{os.getloadavg()[0]:6.2f}")
                rows.append((r, (nhex, thex_rec), (n512, t512_rec), (nbin, tbin_rec), raw_bps,
                             (thex, t512, tbin)))
                cpu_rows.append((r, nraw / max(craw_r, craw_w), payload / max(hhex, rhex),
                                 payload / max(h512, r512), payload / max(hbin, rbin),
                                 craw_r, craw_w))
            print()
            print("the recorder alone (its pty read with pyserial, bytes only counted, no "
                  "parsing), same rounds: payload MB/s (payload/wire, payload/raw) and the pull "
                  "of the same mode over it")
            print(f"{'round':>5} {'get':>26} {'bget':>26} {'bget FRAME':>26} "
                  f"{'pull b512/bget':>14} {'pull bin/bget FRAME':>19}")
            for r, rec_hex, rec_512, rec_bin, raw_bps, (_thex, t512, tbin) in rows:
                cells = []
                for n, t in (rec_hex, rec_512, rec_bin):
                    cells.append(f"{payload / t / 1e6:8.2f} ({payload / n:.3f}, "
                                 f"{payload / t / raw_bps:.3f})")
                print(f"{r:>5} {cells[0]:>26} {cells[1]:>26} {cells[2]:>26} "
                      f"{(payload / t512) / (payload / rec_512[1]):14.3f} "
                      f"{(payload / tbin) / (payload / rec_bin[1]):19.3f}")
            print()
            print("CPU-bound rates (bytes over the CPU seconds of the busier side: what each "
                  "would reach with a core to itself; a loaded machine stretches wall times):")
            print(f"{'round':>5} {'raw MB/cpu-s':>12} {'hex':>8} {'b512':>8} {'bin':>8} "
                  f"{'hex/raw':>8} {'b512/raw':>8} {'bin/raw':>8} {'raw cpu read/write':>18}")
            for r, raw_c, hex_c, b512_c, bin_c, cr, cw in cpu_rows:
                print(f"{r:>5} {raw_c / 1e6:12.1f} {hex_c / 1e6:8.1f} {b512_c / 1e6:8.1f} "
                      f"{bin_c / 1e6:8.1f} {hex_c / raw_c:8.3f} {b512_c / raw_c:8.3f} "
                      f"{bin_c / raw_c:8.3f} {cr:8.2f}/{cw:<8.2f}")
            print()
            prof = cProfile.Profile()
            prof.enable()
            tprof = pull_once(rec.pty, out)
            prof.disable()
        print(f"one binary pull under cProfile: {tprof:.2f} s; top 10 functions by own time:")
        buf = io.StringIO()
        pstats.Stats(prof, stream=buf).sort_stats("tottime").print_stats(10)
        lines = buf.getvalue().splitlines()
        start = next(i for i, x in enumerate(lines) if x.strip().startswith("ncalls"))
        print("\n".join(x.replace(str(ROOT) + "/", "") for x in lines[start:start + 11]))
    return 0


if __name__ == "__main__":
    sys.exit(main())
