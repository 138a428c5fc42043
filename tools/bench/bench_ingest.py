#!/usr/bin/env python3
"""Full-ingest benchmark: a long card at 40 Hz, ingest time against parse time; --jobs.

Builds the card from one realistic synthetic session (host.synth: six throws
with holds and catches, about 70 s) followed by quiet holding (``--hold-s``,
ten minutes by default), repeated to fill ``--hours`` (or, with ``--flights
N``, as often as N flights need, with 10 s of holding: the 4500-flight card
of issue 18), written with host.card.writer (one session, continuous seq and
t_us). Then, each step in a fresh subprocess so that its peak resident memory
(VmHWM) is its own, prints wall and CPU time (the process and its workers,
``time.process_time`` plus the children's rusage) of:

  - parse:  read_card + to_recording (the reader alone),
  - ingest: host.ingest.ingest (parse, split, every estimator on every flight),
            and the same through the CLI (``host ingest -o DIR --no-plots
            --json``, files written), per flight,
  - the ratio ingest / parse measured in this run and peak memory against 1 GB.

Reconstruction stays off in every step: the library is called without it, the
CLI with ``--no-reconstruct`` when this version has that flag (before it,
reconstruction is opt-in).

``--jobs-files K --jobs N``: instead, K cards of ``--flights`` flights each
(different seeds), ``host ingest CARD1..CARDK -o DIR --no-plots --json`` with
--jobs 1 and --jobs N in interleaved fresh subprocesses (1, N, N, 1, ...,
``--rounds`` pairs), the speed-up of each pair (wall) and the load; the output
directories of the two are compared byte for byte. Both comparisons print a
machine check first (pure-Python work serial against one per process): on a
shared machine it says how much any pool could gain at that moment.

    python tools/bench/bench_ingest.py [--hours 24] [--rate 40] [--keep DIR]
    python tools/bench/bench_ingest.py --flights 4500 --keep /tmp/ingest4500
    python tools/bench/bench_ingest.py --jobs-files 4 --flights 120 --jobs 2 --rounds 2
    python tools/bench/bench_ingest.py --jobs-library CARD... --jobs 2 --rounds 4

``--jobs-library CARD...``: the same comparison through the library
(``host.ingest.ingest_files``), alternating in this one process, no files
written: what the pool gains on the measuring itself.
"""

from __future__ import annotations

import os

# every step with numpy's OpenBLAS on one thread, as `host ingest` runs (host.cli), unless set
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import argparse
import filecmp
import json
import resource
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


def make_card(path: Path, hours: float | None, rate_hz: float, hold_s: float = 600.0,
              flights: int | None = None, seed: int = 7) -> dict:
    """The card (``hours`` long, or with ``flights`` flights) and what it holds."""
    from host import cardwrite as cw
    from host.synth.generate import SynthConfig, synthesize
    res = synthesize(SynthConfig(seed=seed, n_throws=6, rate_hz=rate_hz, power_cut=False,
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
    if flights is not None:
        n_total = round(flights / len(res.truth["flights"]) * block.shape[0])
    else:
        assert hours is not None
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


def _cpu_s() -> float:
    """CPU seconds of this process and its finished children (the --jobs workers)."""
    ch = resource.getrusage(resource.RUSAGE_CHILDREN)
    return time.process_time() + ch.ru_utime + ch.ru_stime


def ingest_argv(cards: list[str], outdir: str | None, jobs: int | None = None) -> list[str]:
    """``host ingest CARDS --json --no-plots [-o OUTDIR] [--jobs N]`` with reconstruction
    off, whichever way this version of the command spells it (``--no-reconstruct``, or
    nothing while reconstruction is opt-in)."""
    from host.cli import build_parser
    parser = build_parser("ingest")
    sub = next(a for a in parser._actions if a.dest == "command")
    opts = sub.choices["ingest"]._option_string_actions     # type: ignore[attr-defined]
    argv = ["-q", "ingest", *cards, "--json", "--no-plots"]
    if "--no-reconstruct" in opts:
        argv.append("--no-reconstruct")
    if outdir:
        argv += ["-o", outdir]
    if jobs is not None:
        argv += ["--jobs", str(jobs)]
    return argv


def step_parse(card: str) -> dict:
    from host.card import read_card
    t0, c0 = time.perf_counter(), _cpu_s()
    c = read_card(card)
    recs = [s.to_recording() for s in c.sessions]
    return {"seconds": time.perf_counter() - t0, "cpu_s": _cpu_s() - c0,
            "samples": sum(r.n for r in recs), "peak_mb": _peak_mb()}


def step_ingest(card: str) -> dict:
    from host.ingest import IngestOptions, ingest
    # reconstruction off, should the library ever do it by default
    off = {"reconstruct": False} if "reconstruct" in IngestOptions.__dataclass_fields__ else {}
    t0, c0 = time.perf_counter(), _cpu_s()
    res = ingest(card, IngestOptions(**off))
    valid = sum(1 for f in res.flights if np.isfinite(f.release.spin_rad_s))
    return {"seconds": time.perf_counter() - t0, "cpu_s": _cpu_s() - c0,
            "flights": len(res.flights), "with_spin": valid, "peak_mb": _peak_mb()}


def step_cli(outdir: str, jobs: str, *cards: str) -> dict:
    import contextlib
    import io

    from host.cli import main
    argv = ingest_argv(list(cards), outdir, int(jobs) if jobs != "-" else None)
    t0, c0 = time.perf_counter(), _cpu_s()
    with contextlib.redirect_stdout(io.StringIO()) as buf:
        code = main(argv)
    flights = len(json.loads(buf.getvalue())["flights"]) if code == 0 else 0
    return {"seconds": time.perf_counter() - t0, "cpu_s": _cpu_s() - c0, "exit": code,
            "flights": flights, "peak_mb": _peak_mb(), "argv": " ".join(argv)}


def _child(step: str, *args: str) -> dict:
    cmd = [sys.executable, __file__, "--step", step, *args]
    env = dict(os.environ)
    if step == "cli":       # as the `host ingest` command sets it (host.cli), numpy not loaded
        env.setdefault("OPENBLAS_NUM_THREADS", "1")
    out = subprocess.run(cmd, capture_output=True, text=True, check=True, env=env)
    return json.loads(out.stdout.strip().splitlines()[-1])


def _load() -> str:
    return " ".join(f"{x:.2f}" for x in os.getloadavg())


def _same_tree(a: Path, b: Path) -> bool:
    cmp = filecmp.dircmp(a, b)
    if cmp.left_only or cmp.right_only:
        return False
    _match, mismatch, errors = filecmp.cmpfiles(a, b, cmp.common_files, shallow=False)
    return not mismatch and not errors


def _burn(n: int) -> int:
    s = 0
    for i in range(n):
        s += i
    return s


def machine_parallelism(jobs: int, n: int = 10_000_000) -> float:
    """What ``jobs`` processes can gain here at all: ``jobs`` units of pure-Python work one
    after the other against one per process of a forked pool (wall ratio; ~jobs on an idle
    machine with that many cores, ~1 when the scheduler gives this session one core's share)."""
    import multiprocessing
    t0 = time.perf_counter()
    for _ in range(jobs):
        _burn(n)
    t1 = time.perf_counter()
    with multiprocessing.get_context("fork").Pool(jobs) as pool:
        pool.map(_burn, [n] * jobs)
    ratio = (t1 - t0) / (time.perf_counter() - t1)
    print(f"machine check: {jobs} units of pure-Python work, serial / {jobs} processes = "
          f"{ratio:.2f} (load {_load()})")
    return ratio


def jobs_compare(d: Path, a: argparse.Namespace) -> int:
    """--jobs 1 against --jobs N on several cards, interleaved pairs."""
    flights = a.flights or 120
    cards = []
    t0 = time.perf_counter()
    for k in range(a.jobs_files):
        card = d / f"card{k + 1}.txt"
        if not card.exists():
            make_card(card, None, a.rate, hold_s=10.0, flights=flights, seed=7 + k)
        cards.append(str(card))
    print(f"{a.jobs_files} cards of about {flights} flights ({time.perf_counter() - t0:.1f} s "
          f"to write or find); load {_load()}; {os.cpu_count()} CPUs")
    machine_parallelism(a.jobs)
    ratios, cpu = [], []
    for r in range(a.rounds):
        order = (1, a.jobs) if r % 2 == 0 else (a.jobs, 1)
        got = {}
        for j in order:
            out = d / f"out_j{j}"
            if out.exists():
                import shutil
                shutil.rmtree(out)
            got[j] = _child("cli", str(out), str(j), *cards)
            assert got[j]["exit"] == 0, got[j]
            print(f"  round {r + 1} --jobs {j}: wall {got[j]['seconds']:.1f} s, CPU "
                  f"{got[j]['cpu_s']:.1f} s, {got[j]['flights']} flights, load {_load()}")
        same = _same_tree(d / "out_j1", d / f"out_j{a.jobs}")
        ratios.append(got[1]["seconds"] / got[a.jobs]["seconds"])
        cpu.append(got[a.jobs]["cpu_s"] / got[1]["cpu_s"])
        print(f"  round {r + 1}: speed-up (wall, --jobs 1 / --jobs {a.jobs}) {ratios[-1]:.2f}, "
              f"CPU --jobs {a.jobs} / --jobs 1 {cpu[-1]:.2f}; output directories "
              f"{'identical' if same else 'DIFFER'}")
        if not same:
            return 1
    print(f"speed-up median {float(np.median(ratios)):.2f} (rounds: "
          f"{', '.join(f'{x:.2f}' for x in ratios)}); target >= 1.7 on 2 cores: "
          f"{'met' if float(np.median(ratios)) >= 1.7 else 'NOT met'}")
    return 0


def jobs_library(cards: list[str], jobs: int, rounds: int) -> int:
    """host.ingest.ingest_files(CARDS) with jobs=1 and jobs=N alternately in this process
    (no files written, no interpreter start-up): wall and CPU (this process and its
    workers) of each, the ratio of each pair, the documents compared."""
    from host.ingest import document, ingest_files
    ingest_files(cards[:1])                                 # imports, caches
    machine_parallelism(jobs)
    ratios = []
    print(f"{len(cards)} file(s): {' '.join(cards)}; load {_load()}; {os.cpu_count()} CPUs")
    for r in range(rounds):
        got = {}
        for j in ((1, jobs) if r % 2 == 0 else (jobs, 1)):
            w0, c0 = time.perf_counter(), _cpu_s()
            res = ingest_files(cards, jobs=j)
            got[j] = (time.perf_counter() - w0, _cpu_s() - c0, document(res))
            print(f"  round {r + 1} jobs={j}: wall {got[j][0]:.2f} s, CPU {got[j][1]:.2f} s, "
                  f"{len(res.flights)} flights, load {_load()}")
        same = got[1][2] == got[jobs][2]
        ratios.append(got[1][0] / got[jobs][0])
        print(f"  round {r + 1}: speed-up (wall) {ratios[-1]:.2f}, CPU jobs={jobs} / jobs=1 "
              f"{got[jobs][1] / got[1][1]:.2f}; documents {'identical' if same else 'DIFFER'}")
        if not same:
            return 1
    print(f"speed-up median {float(np.median(ratios)):.2f} (rounds: "
          f"{', '.join(f'{x:.2f}' for x in ratios)})")
    machine_parallelism(jobs)
    return 0


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--hours", type=float, default=24.0)
    ap.add_argument("--rate", type=float, default=40.0)
    ap.add_argument("--hold-s", type=float, default=600.0,
                    help="quiet holding after each 70 s block of six throws (s)")
    ap.add_argument("--flights", type=int, help="a card of this many flights (10 s holds)")
    ap.add_argument("--keep", metavar="DIR", help="write the card(s) here and keep them "
                    "(an existing card of the same name is reused)")
    ap.add_argument("--jobs-files", type=int, metavar="K",
                    help="compare --jobs 1 and --jobs N on K cards instead")
    ap.add_argument("--jobs", type=int, default=2)
    ap.add_argument("--rounds", type=int, default=2)
    ap.add_argument("--jobs-library", nargs="+", metavar="CARD",
                    help="compare jobs=1 and jobs=N of host.ingest.ingest_files on these "
                         "cards in this process instead")
    ap.add_argument("--step", help=argparse.SUPPRESS)
    ap.add_argument("rest", nargs="*", help=argparse.SUPPRESS)
    a = ap.parse_args()
    if a.step:
        if a.step == "parse":
            r = step_parse(a.rest[0])
        elif a.step == "ingest":
            r = step_ingest(a.rest[0])
        else:
            r = step_cli(*a.rest)
        print(json.dumps(r))
        return 0

    if a.jobs_library:
        return jobs_library(a.jobs_library, a.jobs, a.rounds)
    tmp = tempfile.TemporaryDirectory() if not a.keep else None
    d = Path(a.keep or tmp.name)           # type: ignore[union-attr]
    d.mkdir(parents=True, exist_ok=True)
    if a.jobs_files:
        rc = jobs_compare(d, a)
        if tmp is not None:
            tmp.cleanup()
        return rc
    if a.flights:
        card = d / f"card{a.flights}f.txt"
        what = f"{a.flights} flights, 10 s holds"
        hold = 10.0
    else:
        card = d / "card24h.txt"
        what = f"{a.hours:g} h at {a.rate:g} Hz"
        hold = a.hold_s
    t0 = time.perf_counter()
    if a.keep and card.exists():
        print(f"card: {card} reused ({card.stat().st_size / 1e6:.0f} MB)")
    else:
        info = make_card(card, a.hours, a.rate, hold_s=hold, flights=a.flights)
        print(f"card: {info['samples']} samples ({what}), {info['bytes'] / 1e6:.0f} MB, "
              f"about {info['expected_flights']} flights; written in "
              f"{time.perf_counter() - t0:.1f} s")
    print(f"load before: {_load()}")
    parse = _child("parse", str(card))
    ing = _child("ingest", str(card))
    cli = _child("cli", str(d / "out"), "-", str(card))
    n = max(ing["flights"], 1)
    print(f"parse  (read_card + to_recording): {parse['seconds']:8.1f} s wall "
          f"{parse['cpu_s']:6.1f} s CPU   peak {parse['peak_mb']:7.0f} MB")
    print(f"ingest (parse + split + estimators): {ing['seconds']:6.1f} s wall "
          f"{ing['cpu_s']:6.1f} s CPU   peak {ing['peak_mb']:7.0f} MB   {ing['flights']} "
          f"flights, {ing['with_spin']} with a spin")
    print(f"CLI    ({cli['argv']}): {cli['seconds']:.1f} s wall {cli['cpu_s']:.1f} s CPU   "
          f"peak {cli['peak_mb']:.0f} MB   exit {cli['exit']}")
    ratio = ing["seconds"] / parse["seconds"]
    per = (ing["cpu_s"] - parse["cpu_s"]) / n
    print(f"ratio ingest / parse (same run, wall): {ratio:.2f}; "
          f"{per * 1000:.1f} ms CPU of estimation per flight; CLI {1000 * cli['cpu_s'] / n:.1f} "
          f"ms CPU and {1000 * cli['seconds'] / n:.1f} ms wall per flight (target <= 30)")
    worst = max(parse["peak_mb"], ing["peak_mb"], cli["peak_mb"])
    print(f"peak memory {worst:.0f} MB: {'within' if worst < 1024 else 'ABOVE'} the 1 GB target")
    print(f"load after: {_load()}")
    if tmp is not None:
        tmp.cleanup()
    return 0


if __name__ == "__main__":
    sys.exit(main())
