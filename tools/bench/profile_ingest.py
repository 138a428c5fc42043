#!/usr/bin/env python3
"""cProfile of ``host ingest CARD --json --no-plots [-o DIR]``, per flight.

The command's modules (and pandas, which ``-o`` uses) are imported first, so
the table is the run, not the start-up; start-up is timed separately, in a
fresh interpreter (``host ingest --bogus``: the usage error, which loads the
command but no card). Prints the top ``--top`` functions by cumulative time
with their time per flight (ms), and the wall and CPU time of the run
without the profiler.

    python tools/bench/profile_ingest.py CARD [--outdir DIR] [--top 15] [--jobs N]

Reconstruction stays off (``bench_ingest.ingest_argv``).
"""

from __future__ import annotations

import os

# as the `host ingest` command does before numpy is loaded (host.cli), unless set
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import argparse
import contextlib
import cProfile
import io
import pstats
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(Path(__file__).resolve().parent))

from bench_ingest import ingest_argv  # noqa: E402


def startup_seconds(repeat: int = 3) -> list[tuple[float, float]]:
    """(wall, CPU) seconds of ``host ingest --bogus`` (a usage error) in fresh interpreters."""
    import resource
    out = []
    for _ in range(repeat):
        before = resource.getrusage(resource.RUSAGE_CHILDREN)
        t0 = time.perf_counter()
        subprocess.run([sys.executable, "-m", "host", "ingest", "--bogus"], cwd=ROOT,
                       capture_output=True, check=False)
        wall = time.perf_counter() - t0
        after = resource.getrusage(resource.RUSAGE_CHILDREN)
        cpu = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
        out.append((wall, cpu))
    return out


def _run(argv: list[str]) -> tuple[int, str]:
    from host.cli import main
    buf = io.StringIO()
    with contextlib.redirect_stdout(buf):
        code = main(argv)
    return code, buf.getvalue()


def _fresh(outdir: str | None) -> None:
    if outdir and os.path.exists(outdir):
        shutil.rmtree(outdir)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("card")
    ap.add_argument("--outdir", help="also write the files (-o); default: a temporary directory")
    ap.add_argument("--no-files", action="store_true", help="no -o at all")
    ap.add_argument("--top", type=int, default=15)
    ap.add_argument("--jobs", type=int, default=None)
    ap.add_argument("--no-profile", action="store_true", help="time the run only")
    a = ap.parse_args()

    start = startup_seconds()
    print(f"start-up (host ingest --bogus, fresh interpreter, 3 runs): wall "
          f"{', '.join(f'{w:.2f}' for w, _ in start)} s, CPU "
          f"{', '.join(f'{c:.2f}' for _, c in start)} s; load {os.getloadavg()[0]:.2f}")
    tmp = None
    outdir = None
    if not a.no_files:
        tmp = tempfile.TemporaryDirectory()
        outdir = a.outdir or os.path.join(tmp.name, "out")
    argv = ingest_argv([a.card], outdir, a.jobs)
    print("argv:", " ".join(argv))
    import json

    import pandas  # noqa: F401  (-o imports it; not the run's cost)

    import host.commands.ingest
    import host.ingest  # noqa: F401

    _fresh(outdir)
    w0, c0 = time.perf_counter(), time.process_time()
    code, out = _run(argv)
    wall, cpu = time.perf_counter() - w0, time.process_time() - c0
    n = len(json.loads(out)["flights"]) if code == 0 else 0
    print(f"run without profiler: exit {code}, {n} flights, wall {wall:.2f} s, "
          f"CPU (this process) {cpu:.2f} s, {1000 * wall / max(n, 1):.1f} ms wall per flight, "
          f"{1000 * cpu / max(n, 1):.1f} ms CPU per flight; load {os.getloadavg()[0]:.2f}")
    if code != 0:
        print("the run failed; nothing to profile")
        return 1
    if a.no_profile:
        return 0
    _fresh(outdir)
    prof = cProfile.Profile(time.process_time)     # CPU time: the machine is shared
    prof.enable()
    code, out = _run(argv)
    prof.disable()
    st = pstats.Stats(prof)
    total = st.total_tt               # type: ignore[attr-defined]
    rows = sorted(st.stats.items(), key=lambda kv: -kv[1][3])  # type: ignore[attr-defined]
    print(f"\nprofiled: {total:.2f} s, {1000 * total / max(n, 1):.1f} ms per flight "
          f"(CPU, profiler overhead included)")
    print("| function | calls per flight | cumulative CPU ms per flight | share |")
    print("|---|---|---|---|")
    shown = 0
    for (fn, line, name), (_cc, nc, _tt, ct, _callers) in rows:
        if name.startswith("<") or "importlib" in fn or fn == "~":
            continue
        short = fn.replace(str(ROOT) + "/", "")
        short = short.split("site-packages/")[-1]
        print(f"| {short}:{line}({name}) | {nc / max(n, 1):.1f} | {1000 * ct / max(n, 1):.2f} | "
              f"{100 * ct / total:.0f} % |")
        shown += 1
        if shown >= a.top:
            break
    if tmp is not None:
        tmp.cleanup()
    return 0


if __name__ == "__main__":
    sys.exit(main())
