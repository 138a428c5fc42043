#!/usr/bin/env python3
"""Full-ingest benchmark: a 24-hour card at 40 Hz, ingest time against parse time.

Builds the card from one realistic synthetic session (host.synth: six throws
with holds and catches, about 70 s) followed by ten minutes of quiet holding,
repeated to fill ``--hours``, written with host.cardwrite (one session,
continuous seq and t_us). Then, each step in a fresh subprocess so that its
peak resident memory (VmHWM) is its own, prints:

  - parse:  read_card + to_recording (the reader alone),
  - ingest: host.ingest.ingest (parse, split, every estimator on every flight),
            and the same through the CLI with --no-plots -o DIR (files written),
  - the ratio ingest / parse measured in this run, flights per second, and
    peak memory against the 1 GB target.

    python tools/bench/bench_ingest.py [--hours 24] [--rate 40] [--keep DIR]
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT))


def _peak_mb() -> float:
    try:
        with open("/proc/self/status") as fh:
            for line in fh:
                if line.startswith("VmHWM:"):
                    return int(line.split()[1]) / 1024.0
    except OSError:
        pass
    import resource
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0


def make_card(path: Path, hours: float, rate_hz: float, hold_s: float = 600.0) -> dict:
    from host import cardwrite as cw
    from host.synth.generate import SynthConfig, synthesize
    res = synthesize(SynthConfig(seed=7, n_throws=6, rate_hz=rate_hz, power_cut=False,
                                 drop_per_min=0.0))
    s = res.samples
    keep = ~s.lost
    raw = np.column_stack([s.acc_counts, s.gyro_counts, s.mag_counts])[keep].astype(np.int64)
    dt_us = round(1e6 / rate_hz)
    n_active = raw.shape[0]
    quiet = raw[: int(5 * rate_hz)]                       # the session's first hold
    n_quiet = int(hold_s * rate_hz)
    quiet = np.tile(quiet, (n_quiet // quiet.shape[0] + 1, 1))[:n_quiet]
    block = np.vstack([raw, quiet])
    n_total = int(hours * 3600 * rate_hz)
    reps = n_total // block.shape[0] + 1
    big = np.tile(block, (reps, 1))[:n_total]
    t_us = 1_000_000 + np.arange(n_total, dtype=np.int64) * dt_us
    sess = cw.CardSession(t_us=t_us, raw=big, nominal_hz=rate_hz)
    cw.write_card(str(path), [sess])
    flights_per_block = len(res.truth["flights"])
    blocks = n_total / block.shape[0]
    return {"samples": n_total, "bytes": path.stat().st_size,
            "expected_flights": round(flights_per_block * blocks),
            "active_samples_per_block": n_active}


def step_parse(card: str) -> dict:
    from host.card import read_card
    t0 = time.perf_counter()
    c = read_card(card)
    recs = [s.to_recording() for s in c.sessions]
    dt = time.perf_counter() - t0
    return {"seconds": dt, "samples": sum(r.n for r in recs), "peak_mb": _peak_mb()}


def step_ingest(card: str) -> dict:
    from host.ingest import ingest
    t0 = time.perf_counter()
    res = ingest(card)
    dt = time.perf_counter() - t0
    valid = sum(1 for f in res.flights if np.isfinite(f.release.spin_rad_s))
    return {"seconds": dt, "flights": len(res.flights), "with_spin": valid,
            "peak_mb": _peak_mb()}


def step_cli(card: str, outdir: str) -> dict:
    from host.cli import main
    t0 = time.perf_counter()
    code = main(["-q", "ingest", card, "-o", outdir, "--no-plots", "--json"])
    dt = time.perf_counter() - t0
    return {"seconds": dt, "exit": code, "peak_mb": _peak_mb()}


def _child(step: str, *args: str) -> dict:
    cmd = [sys.executable, __file__, "--step", step, *args]
    out = subprocess.run(cmd, capture_output=True, text=True, check=True)
    return json.loads(out.stdout.strip().splitlines()[-1])


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--hours", type=float, default=24.0)
    ap.add_argument("--rate", type=float, default=40.0)
    ap.add_argument("--keep", metavar="DIR", help="write the card here and keep it")
    ap.add_argument("--step", help=argparse.SUPPRESS)
    ap.add_argument("rest", nargs="*", help=argparse.SUPPRESS)
    a = ap.parse_args()
    if a.step:
        if a.step == "parse":
            r = step_parse(a.rest[0])
        elif a.step == "ingest":
            r = step_ingest(a.rest[0])
        else:
            import contextlib
            import io
            with contextlib.redirect_stdout(io.StringIO()):
                r = step_cli(a.rest[0], a.rest[1])
        print(json.dumps(r))
        return 0

    tmp = tempfile.TemporaryDirectory() if not a.keep else None
    d = Path(a.keep or tmp.name)
    d.mkdir(parents=True, exist_ok=True)
    card = d / "card24h.txt"
    t0 = time.perf_counter()
    info = make_card(card, a.hours, a.rate)
    t_write = time.perf_counter() - t0
    print(f"card: {info['samples']} samples ({a.hours:g} h at {a.rate:g} Hz), "
          f"{info['bytes'] / 1e6:.0f} MB, about {info['expected_flights']} flights; "
          f"written in {t_write:.1f} s")
    parse = _child("parse", str(card))
    ing = _child("ingest", str(card))
    cli = _child("cli", str(card), str(d / "out"))
    print(f"parse  (read_card + to_recording): {parse['seconds']:8.1f} s   "
          f"peak {parse['peak_mb']:7.0f} MB")
    print(f"ingest (parse + split + estimators): {ing['seconds']:6.1f} s   "
          f"peak {ing['peak_mb']:7.0f} MB   {ing['flights']} flights, "
          f"{ing['with_spin']} with a spin")
    print(f"CLI    (ingest -o DIR --no-plots --json): {cli['seconds']:.1f} s   "
          f"peak {cli['peak_mb']:.0f} MB   exit {cli['exit']}")
    ratio = ing["seconds"] / parse["seconds"]
    per = (ing["seconds"] - parse["seconds"]) / max(ing["flights"], 1)
    print(f"ratio ingest / parse (same run): {ratio:.2f}; "
          f"{per * 1000:.0f} ms of estimation per flight")
    worst = max(parse["peak_mb"], ing["peak_mb"], cli["peak_mb"])
    print(f"peak memory {worst:.0f} MB: {'within' if worst < 1024 else 'ABOVE'} the 1 GB target")
    if tmp is not None:
        tmp.cleanup()
    return 0


if __name__ == "__main__":
    sys.exit(main())
