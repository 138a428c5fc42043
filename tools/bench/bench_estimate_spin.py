#!/usr/bin/env python3
"""Time of ``estimate_spin`` per flight, and its cProfile table (issue 13/18).

Each card is ingested once with ``estimate_spin`` wrapped so that every
flight window it is called with is kept; then every kept call is repeated
``--repeat`` times and timed alone (CPU time, ``time.process_time``, and
wall time; the minimum of the repeats per flight). Printed per card: flights,
median and worst ms per flight, and a digest of the results (the combined
spin of every flight) so that two trees can be compared side by side. Cards:

- ``example``: examples/card.txt (12 throws, 40 Hz),
- ``ingest``: one block of tools/bench/bench_ingest.py's card (the synthetic
  session it repeats to fill 24 h, six throws at 40 Hz, plus its quiet hold),
- ``flatball``: the six real throws of ../shared/data/flatball (81.5 Hz), if present.

    python tools/bench/bench_estimate_spin.py                 # all cards
    python tools/bench/bench_estimate_spin.py --profile example   # + cProfile table
"""

from __future__ import annotations

import argparse
import cProfile
import io
import math
import pstats
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "tools" / "bench"))

FLATBALL = ROOT.parent / "shared" / "data" / "flatball"
if not FLATBALL.is_dir():
    FLATBALL = Path("/work/shared/data/flatball")


def _capture(path: str, opts) -> list:
    """(args, kwargs) of every estimate_spin call one ingest of ``path`` makes."""
    import host.flight.release as rel
    from host.ingest import ingest
    calls: list = []
    real = rel.estimate_spin

    def keep(*args, **kwargs):
        calls.append((args, kwargs))
        return real(*args, **kwargs)

    rel.estimate_spin = keep
    try:
        ingest(path, opts)
    finally:
        rel.estimate_spin = real
    return calls


def _cards(names: list[str], tmp: Path) -> list[tuple[str, list]]:
    from host.ingest import IngestOptions
    out = []
    for name in names:
        if name == "example":
            out.append((name, _capture(str(ROOT / "examples" / "card.txt"), IngestOptions())))
        elif name == "ingest":
            from bench_ingest import make_card
            card = tmp / "ingest-block.txt"
            make_card(card, 800.0 / 3600.0, 40.0)       # one block: the session + 600 s hold
            out.append((name, _capture(str(card), IngestOptions())))
        elif name == "flatball":
            files = sorted(FLATBALL.glob("2025-08-31-*.csv"))
            if not files:
                print("flatball: data not found, skipped")
                continue
            calls: list = []
            for f in files:
                calls += _capture(str(f), IngestOptions(csv=True, csv_format="flatball",
                                                        mount="+x,-y,-z"))
            out.append((name, calls))
    return out


def _time(calls: list, repeat: int) -> tuple[list[float], list[float], list]:
    from host.flight.spin import estimate_spin
    cpu, wall, results = [], [], []
    import numpy as np
    for args, kwargs in calls:
        best_c = best_w = math.inf
        res = None
        for _ in range(repeat):
            w0, c0 = time.perf_counter(), time.process_time()
            with np.errstate(invalid="ignore", divide="ignore", over="ignore", under="ignore"):
                res = estimate_spin(*args, **kwargs)
            best_c = min(best_c, time.process_time() - c0)
            best_w = min(best_w, time.perf_counter() - w0)
        cpu.append(best_c)
        wall.append(best_w)
        results.append(res)
    return cpu, wall, results


def _digest(results: list) -> str:
    parts = []
    for r in results:
        v = r.spin_rad_s
        parts.append("nan" if not math.isfinite(v) else f"{v:.3f}")
    return " ".join(parts)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("cards", nargs="*", default=["example", "ingest", "flatball"])
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--profile", action="store_true", help="print a cProfile table per card")
    ap.add_argument("--top", type=int, default=18)
    ap.add_argument("--values", metavar="FILE",
                    help="write every estimate (value, sigma, valid) as JSON, to compare trees")
    a = ap.parse_args()
    import numpy as np
    dump: dict = {}
    with tempfile.TemporaryDirectory() as tmp:
        for name, calls in _cards(a.cards, Path(tmp)):
            cpu, wall, results = _time(calls, a.repeat)
            c, w = np.array(cpu) * 1e3, np.array(wall) * 1e3
            print(f"{name}: {len(calls)} flights; estimate_spin per flight: CPU median "
                  f"{np.median(c):.1f} ms, worst {np.max(c):.1f} ms; wall median "
                  f"{np.median(w):.1f} ms, worst {np.max(w):.1f} ms")
            print(f"  combined spin_rad_s: {_digest(results)}")
            dump[name] = [{m: [e.spin_rad_s, e.sigma_rad_s, e.valid]
                           for m, e in r.estimates.items()}
                          | {"combined": [r.spin_rad_s, r.sigma_rad_s, r.spin_sign]}
                          for r in results]
            if a.profile:
                from host.flight.spin import estimate_spin
                prof = cProfile.Profile()
                prof.enable()
                with np.errstate(invalid="ignore", divide="ignore", over="ignore",
                                 under="ignore"):
                    for args, kwargs in calls:
                        estimate_spin(*args, **kwargs)
                prof.disable()
                s = io.StringIO()
                pstats.Stats(prof, stream=s).sort_stats("cumulative").print_stats(a.top)
                print(s.getvalue())
    if a.values:
        import json
        with open(a.values, "w") as fh:
            json.dump(dump, fh)
    return 0


if __name__ == "__main__":
    sys.exit(main())
