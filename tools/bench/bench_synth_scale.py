#!/usr/bin/env python3
"""Benchmark: does `host synth` scale linearly in the number of throws?

Runs `host synth --throws N` (default writer: the native recorder) for the
small and the large session side by side in one run, small - large - small,
each in a child process limited to 4 000 000 kB of address space (as
``ulimit -v 4000000``: a regression that eats memory fails instead of taking
the machine). Per run it prints the wall time, the CPU time of the child and
its descendants (the native recorder included), the child's peak resident
set (VmHWM, read from /proc by the child itself as it ends), the native
recorder's peak resident set, the card's size and the load average; then the
ratios large/small of CPU and wall time against the mean of the two small
runs. Target (issue 18): large/small <= 12 x for 4500/450 throws, peak RSS
<= 1.5 GB.

Usage: python3 tools/bench/bench_synth_scale.py [--small 450] [--large 4500]
       [--seed 1] [--writer auto|native|python] [--limit-kb 4000000]
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]

# the child: host synth in-process, then its own peak RSS and its children's
CHILD = r"""
import json, resource, sys
from host.cli import main
rc = main(sys.argv[1:])
hwm = 0
with open("/proc/self/status") as fh:
    for line in fh:
        if line.startswith("VmHWM:"):
            hwm = int(line.split()[1])
print(json.dumps({"rc": rc, "vmhwm_kb": hwm,
                  "children_maxrss_kb": resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss}),
      file=sys.stderr)
"""


def _limit(kb: int):
    def set_limit() -> None:
        resource.setrlimit(resource.RLIMIT_AS, (kb * 1024, kb * 1024))
    return set_limit


def run(throws: int, seed: int, writer: str, limit_kb: int, out_dir: Path) -> dict:
    card = out_dir / f"synth-{throws}.txt"
    cmd = [sys.executable, "-c", CHILD, "synth", "-o", str(card), "--throws", str(throws),
           "--seed", str(seed), "--writer", writer, "--json"]
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    load = os.getloadavg()[0]
    t0 = time.perf_counter()
    res = subprocess.run(cmd, capture_output=True, text=True, preexec_fn=_limit(limit_kb),
                         cwd=ROOT, env={**os.environ, "PYTHONPATH": str(ROOT)})
    wall = time.perf_counter() - t0
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    cpu = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
    stats = {}
    for line in res.stderr.splitlines():
        if line.startswith('{"rc"'):
            stats = json.loads(line)
    if res.returncode != 0 or not stats:
        tail = res.stderr.strip().splitlines()[-3:]
        raise SystemExit(f"host synth --throws {throws} failed (rc {res.returncode}): {tail}")
    summary = json.loads(res.stdout)
    size = card.stat().st_size
    for p in (card, card.with_name(card.stem + ".truth.json")):
        p.unlink()
    return {"throws": throws, "wall_s": wall, "cpu_s": cpu, "rss_mb": stats["vmhwm_kb"] / 1024,
            "recorder_rss_mb": stats["children_maxrss_kb"] / 1024, "card_mb": size / 1e6,
            "flights": summary["flights"], "ticks": summary["ticks"],
            "writer": summary["writer"], "load": (load + os.getloadavg()[0]) / 2}


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--small", type=int, default=450)
    ap.add_argument("--large", type=int, default=4500)
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--writer", choices=("auto", "native", "python"), default="auto")
    ap.add_argument("--limit-kb", type=int, default=4_000_000,
                    help="address-space limit of each run, kB (ulimit -v)")
    args = ap.parse_args()
    print(f"host synth --throws N --seed {args.seed} --writer {args.writer}, "
          f"each run under ulimit -v {args.limit_kb}; {os.cpu_count()} cores")
    print(f"{'throws':>7} {'ticks':>9} {'wall s':>8} {'cpu s':>8} {'rss MB':>7} "
          f"{'rec MB':>7} {'card MB':>8} {'load':>5}  writer")
    runs = []
    with tempfile.TemporaryDirectory(prefix="bench_synth_") as tmp:
        for n in (args.small, args.large, args.small):
            r = run(n, args.seed, args.writer, args.limit_kb, Path(tmp))
            runs.append(r)
            print(f"{r['throws']:>7} {r['ticks']:>9} {r['wall_s']:>8.1f} {r['cpu_s']:>8.1f} "
                  f"{r['rss_mb']:>7.0f} {r['recorder_rss_mb']:>7.0f} {r['card_mb']:>8.1f} "
                  f"{r['load']:>5.1f}  {r['writer']}", flush=True)
            if r["flights"] != n:
                raise SystemExit(f"expected {n} flights in the truth, got {r['flights']}")
            if len(runs) == 2:      # a first ratio, in case the last run is cut short
                print(f"  so far {args.large}/{args.small}: CPU "
                      f"{runs[1]['cpu_s'] / runs[0]['cpu_s']:.2f}x, wall "
                      f"{runs[1]['wall_s'] / runs[0]['wall_s']:.2f}x", flush=True)
    small = [r for r in runs if r["throws"] == args.small]
    large = next(r for r in runs if r["throws"] == args.large)
    k = args.large / args.small
    cpu_ratio = large["cpu_s"] / (sum(r["cpu_s"] for r in small) / len(small))
    wall_ratio = large["wall_s"] / (sum(r["wall_s"] for r in small) / len(small))
    peak = max(r["rss_mb"] for r in runs)
    print(f"ratio {args.large}/{args.small} throws ({k:g}x the work): CPU {cpu_ratio:.2f}x, "
          f"wall {wall_ratio:.2f}x (target <= {1.2 * k:g}x); peak RSS {peak:.0f} MB "
          f"(target <= 1536 MB), native recorder {max(r['recorder_rss_mb'] for r in runs):.0f} MB")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
