#!/usr/bin/env python3
"""Card parse benchmark: a 24-hour card at 40 Hz (about 3.5 M samples).

Writes the card with host.card.writer in a temp dir (a session of holds and
throws: a 2 s saturated flight every minute), then prints, each measured in
a fresh subprocess so peak memory is that of the step alone:
  - read_card time and peak resident memory (VmHWM of the child),
  - pandas.read_csv time of the same rows (a plain CSV of the same integers),
    and the ratio read_card / read_csv from this run,
  - to_recording and split_flights time and the flights found,
  - with --baseline REV: read_card of host.card as it was at git revision REV (the
    host package of that revision, extracted beside the card), timed in the same run
    (before/after figures side by side).

  - with --rounds N (default 3): read_card and read_csv N times each, interleaved
    (card, csv, csv, card, ...: each in a fresh subprocess), the ratio of each
    pair and the median, the load before and after every pair (issue 18 row 1:
    target read_card <= 1.0x read_csv with every checksum verified, peak RSS
    <= 0.6x read_csv's);
    read_card uses its default parser (host.card._fast.DEFAULT_PARSER: parse_c,
    the C extension, where it is built; its name is printed);
  - with --numpy: read_card(parser=parse_samples) too (the numpy parser and scan,
    what the reader does without the extension), in the same rounds;
  - with --reference: read_card(parser=parse_bulk) (the careful parser alone) too.

    python tools/bench/bench_parse.py [--hours 24 | --samples N] [--rate 40]
                                      [--keep DIR [--reuse]] [--baseline REV]
                                      [--rounds 3] [--numpy] [--reference]
"""

from __future__ import annotations

import argparse
import io
import json
import os
import subprocess
import sys
import tarfile
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT))

from host.card import format as fmt  # noqa: E402
from host.card import writer as cw  # noqa: E402


def make_session(hours: float, rate: float, seed: int = 1):
    """Raw counts of a long session: hold noise, and a flight every 60 s."""
    n = int(hours * 3600 * rate)
    rng = np.random.default_rng(seed)
    t_us = (np.arange(n, dtype=np.int64) * round(1e6 / rate) + 1_500_000
            + rng.integers(-300, 300, n))
    raw = np.empty((n, 9), dtype=np.int64)
    raw[:, 0:3] = rng.integers(-20, 20, (n, 3))
    raw[:, 2] += 83                                   # 1 g on z
    raw[:, 3:6] = rng.integers(-200, 200, (n, 3))
    raw[:, 6:9] = rng.integers(-300, 300, (n, 3))
    period = int(60 * rate)
    fl = int(2 * rate)
    starts = np.arange(int(10 * rate), n - period, period)
    for s in starts:
        raw[s - 4:s, 0] = 1500                         # throw impulse
        raw[s:s + fl, 5] = -32768                      # gz clipped
        ph = np.arange(fl) * 2 * np.pi * 7 / rate
        raw[s:s + fl, 0] = (40 * np.cos(ph)).astype(np.int64) + 150
        raw[s:s + fl, 1] = (40 * np.sin(ph)).astype(np.int64)
        raw[s + fl:s + fl + 3, 0] = -1800              # catch impulse
    return cw.CardSession(t_us=t_us, raw=raw, nominal_hz=rate), starts.size


def run_child(code: str) -> dict:
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         cwd=str(ROOT), check=False)
    if out.returncode != 0:
        raise SystemExit(f"child failed:\n{out.stderr}")
    return json.loads(out.stdout.strip().splitlines()[-1])


CHILD_HEAD = """
import json, sys, time
sys.path.insert(0, {root!r})
import numpy as np


def hwm_mb():
    # peak resident set of this process (VmHWM starts afresh at exec, unlike ru_maxrss)
    with open("/proc/self/status") as fh:
        for line in fh:
            if line.startswith("VmHWM:"):
                return int(line.split()[1]) / 1024
    return float("nan")


import pandas, host.card  # noqa: E401  (imports counted in the baseline)
try:
    import host.flight.split
except ImportError:                     # a baseline revision before host.flight
    import host.flights
base = hwm_mb()
"""


def _load() -> str:
    try:
        return "/".join(f"{x:.1f}" for x in os.getloadavg())
    except OSError:
        return "?"


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--hours", type=float, default=24.0)
    ap.add_argument("--rate", type=float, default=40.0)
    ap.add_argument("--keep", help="write the files here and keep them")
    ap.add_argument("--reuse", action="store_true",
                    help="with --keep: reuse the files written by an earlier run")
    ap.add_argument("--baseline", metavar="REV",
                    help="also time read_card of host.card at this git revision")
    ap.add_argument("--samples", type=int,
                    help="card length in samples (instead of --hours; issue 18: 1970000)")
    ap.add_argument("--rounds", type=int, default=3,
                    help="interleaved read_card / read_csv pairs (default 3)")
    ap.add_argument("--numpy", action="store_true",
                    help="also time read_card with the numpy parser (parse_samples)")
    ap.add_argument("--reference", action="store_true",
                    help="also time read_card with the careful parser alone (parse_bulk)")
    args = ap.parse_args()
    if args.samples:
        args.hours = args.samples / (3600 * args.rate)
    tmp = tempfile.TemporaryDirectory() if not args.keep else None
    d = Path(args.keep or tmp.name)
    d.mkdir(parents=True, exist_ok=True)
    card_path, csv_path = d / "LOG24H.TXT", d / "same_rows.csv"

    t0 = time.perf_counter()
    sess, n_flights = make_session(args.hours, args.rate)
    n = sess.raw.shape[0]
    reuse = args.reuse and card_path.exists() and csv_path.exists()
    if not reuse:
        cw.write_card(card_path, [sess])
    t_write = time.perf_counter() - t0
    with open(os.devnull if reuse else csv_path, "w") as fh:
        fh.write(",".join(fmt.COLUMNS_9DOF) + "\n")
        step = 200_000
        for a in range(0, n, step):
            block = np.column_stack([np.arange(a, min(a + step, n)), sess.t_us[a:a + step],
                                     sess.raw[a:a + step]])
            if not reuse:
                np.savetxt(fh, block, fmt="%d", delimiter=",")
    del sess
    how = "reused" if reuse else f"written by host.card.writer in {t_write:.1f} s"
    print(f"card: {n} samples ({args.hours:g} h at {args.rate:g} Hz), "
          f"{card_path.stat().st_size / 1e6:.1f} MB, {how}; plain CSV of the same rows "
          f"{csv_path.stat().st_size / 1e6:.1f} MB")

    head = CHILD_HEAD.format(root=str(ROOT))
    card_code = head + f"""
from host.card import read_card, _fast
parser = _fast.PARSER
t = time.perf_counter(); t_cpu = time.process_time()
c = read_card({str(card_path)!r}, parser=parser)
dt = time.perf_counter() - t; dt_cpu = time.process_time() - t_cpu
peak = hwm_mb()
print(json.dumps(dict(t=dt, cpu=dt_cpu, base_mb=base, peak_mb=peak, samples=c.stats.samples,
                      issues=len(c.issues), parser=parser.__name__)))
"""
    pd_code = head + f"""
import pandas as pd
t = time.perf_counter(); t_cpu = time.process_time()
df = pd.read_csv({str(csv_path)!r})
dt = time.perf_counter() - t; dt_cpu = time.process_time() - t_cpu
peak = hwm_mb()
print(json.dumps(dict(t=dt, cpu=dt_cpu, base_mb=base, peak_mb=peak, rows=len(df))))
"""
    pairs = []
    for k in range(max(args.rounds, 1)):
        load0 = _load()
        first, second = (card_code, pd_code) if k % 2 == 0 else (pd_code, card_code)
        a = run_child(first.replace("_fast.PARSER", "_fast.DEFAULT_PARSER"))
        b = run_child(second.replace("_fast.PARSER", "_fast.DEFAULT_PARSER"))
        rc, rp = (a, b) if k % 2 == 0 else (b, a)
        npy = (run_child(card_code.replace("_fast.PARSER", "_fast.parse_samples"))
               if args.numpy else None)
        ref = (run_child(card_code.replace("_fast.PARSER", "_fast.parse_bulk"))
               if args.reference else None)
        pairs.append((rc, rp, ref))
        print(f"round {k + 1}: read_card ({rc['parser']}) {rc['t']:.2f} s (CPU "
              f"{rc['cpu']:.2f} s, {rc['peak_mb']:.0f} MB), read_csv {rp['t']:.2f} s (CPU "
              f"{rp['cpu']:.2f} s, {rp['peak_mb']:.0f} MB): ratio {rc['t'] / rp['t']:.2f} "
              f"(CPU {rc['cpu'] / rp['cpu']:.2f}), RSS ratio "
              f"{rc['peak_mb'] / rp['peak_mb']:.2f}"
              + (f"; numpy parser {npy['t']:.2f} s (CPU {npy['cpu']:.2f} s, "
                 f"ratio {npy['t'] / rp['t']:.2f})" if npy else "")
              + (f"; reference parser {ref['t']:.2f} s" if ref else "")
              + f"; load {load0} -> {_load()}", flush=True)
    ratios = sorted(rc["t"] / rp["t"] for rc, rp, _ in pairs)
    r_card, r_pd = pairs[len(pairs) // 2][:2]
    r_base = None
    if args.baseline:
        old = subprocess.run(["git", "archive", "--format=tar", args.baseline, "host"],
                             cwd=ROOT, capture_output=True, check=False)
        if old.returncode != 0:
            raise SystemExit(f"--baseline {args.baseline}: {old.stderr.decode().strip()}")
        old_root = d / "baseline"
        with tarfile.open(fileobj=io.BytesIO(old.stdout)) as tar:
            if hasattr(tarfile, "data_filter"):
                tar.extractall(old_root, filter="data")
            else:
                tar.extractall(old_root)       # our own repository's files
        r_base = run_child(CHILD_HEAD.format(root=str(old_root)) + f"""
from host.card import read_card
t = time.perf_counter(); c = read_card({str(card_path)!r}); dt = time.perf_counter() - t
peak = hwm_mb()
print(json.dumps(dict(t=dt, base_mb=base, peak_mb=peak, samples=c.stats.samples,
                      issues=len(c.issues))))
""")
    r_fl = run_child(head + f"""
from host.card import read_card
from host.flight.split import split_flights
c = read_card({str(card_path)!r})
t = time.perf_counter(); rec = c.sessions[0].to_recording(); t_rec = time.perf_counter() - t
t = time.perf_counter(); fl = split_flights(rec); t_fl = time.perf_counter() - t
peak = hwm_mb()
print(json.dumps(dict(t_rec=t_rec, t_fl=t_fl, flights=len(fl), peak_mb=peak)))
""")
    cpu_ratios = sorted(rc["cpu"] / rp["cpu"] for rc, rp, _ in pairs)
    print(f"read_card:        {r_card['t']:7.2f} s  ({r_card['parser']}) peak RSS "
          f"{r_card['peak_mb']:7.0f} MB "
          f"(interpreter+imports {r_card['base_mb']:.0f} MB), {r_card['samples']} samples, "
          f"{r_card['issues']} issues")
    print(f"pandas.read_csv:  {r_pd['t']:7.2f} s  peak RSS {r_pd['peak_mb']:7.0f} MB, "
          f"{r_pd['rows']} rows (same rows, plain CSV, no checksums)")
    print(f"ratio read_card / read_csv: median {ratios[len(ratios) // 2]:.2f} over "
          f"{len(ratios)} interleaved pairs (range {ratios[0]:.2f}-{ratios[-1]:.2f}); peak RSS "
          f"ratio {r_card['peak_mb'] / r_pd['peak_mb']:.2f} (target: <= 1.0 and <= 0.6); CPU "
          f"time ratio median {cpu_ratios[len(cpu_ratios) // 2]:.2f} (range "
          f"{cpu_ratios[0]:.2f}-{cpu_ratios[-1]:.2f})")
    if r_base:
        print(f"read_card at {args.baseline}: {r_base['t']:7.2f} s  peak RSS "
              f"{r_base['peak_mb']:7.0f} MB, {r_base['samples']} samples, "
              f"{r_base['issues']} issues; ratio to read_csv {r_base['t'] / r_pd['t']:.2f}, "
              f"speed-up {r_base['t'] / r_card['t']:.2f}x")
    print(f"to_recording:     {r_fl['t_rec']:7.2f} s")
    print(f"split_flights:    {r_fl['t_fl']:7.2f} s  {r_fl['flights']} flights found "
          f"({n_flights} written); peak RSS read+recording+split {r_fl['peak_mb']:.0f} MB")
    ok = r_card["peak_mb"] < 1024 and r_fl["flights"] == n_flights
    print("target: peak < 1 GB:", "met" if r_card["peak_mb"] < 1024 else "NOT met")
    if tmp:
        tmp.cleanup()
    return 0 if ok else 1


if __name__ == "__main__":
    os.environ.setdefault("PYTHONHASHSEED", "0")
    raise SystemExit(main())
