#!/usr/bin/env python3
"""Spin estimators and their combination over a wide grid of free rigid-body throws.

The throws come from ``tests/host/freebody_model.py``: Euler's equations and
the attitude integrated numerically (DOP853), not the project's synthesiser
nor its rigid flight simulator, so the estimators are checked against a model
their authors did not also use to build them. Drawn per throw (seeded):

- I3/I1 uniform 1.85-2.05 (the estimators assume the prior 1.93 +- 0.05),
- sensor offset up to 30 mm from the axis and -10..+10 mm along it,
- sample rate 25, 40, 50, 100, 200 or 400 Hz, timing jitter up to 30 % of a period,
- |spin| 20-100 rad/s, below 0.8 x the Nyquist rate (above it no estimator
  can know the spin: the answers are aliases), either sign; spin decay
  0-3 %/s; wobble 0.5-5 rad/s decaying at 0-1 /s; 0.6-4 s flights,
- gyro clipping: none, at the full scale (both signs, flagged as a card
  flags it), or unflagged at 0.95-1.0 of full scale at one sign or both
  (a gyro that clips below its range: only the plateau test finds it),
- magnetometer present on 80 % of the throws.

Each throw goes through what ``host ingest`` does to a flight: plateau clip
marking, then ``measure_flight`` (0.1 s trimmed at both ends). Printed: wrong
combined signs, undecided signs, the combined error (all flights, flights
>= 1 s), each estimator's valid count, its |error|/sigma <= 3 share and error
percentiles, the spin at release against the true w3(0), the wobble at
release against the true |wxy|(0), and the estimation time per flight.

    python tools/bench/bench_spin_grid.py            # 600 throws (a few minutes on 2 cores)
    python tools/bench/bench_spin_grid.py --n 100    # quick
"""

from __future__ import annotations

import argparse
import json
import math
import os
import sys
import time
from concurrent.futures import ProcessPoolExecutor

import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, os.path.join(HERE, "..", ".."))
sys.path.insert(0, os.path.join(HERE, "..", "..", "tests", "host"))

from freebody_model import BodyThrow, integrate, recording  # noqa: E402

from host.flight.clip import with_plateau_clips  # noqa: E402
from host.flight.release import measure_flight  # noqa: E402
from host.flight.spin import METHODS  # noqa: E402

FULL_SCALE = 2000.0 * math.pi / 180.0
RATES = (25.0, 40.0, 50.0, 100.0, 200.0, 400.0)


class _Seg:
    def __init__(self, n, t0, t1, sat):
        self.index, self.start, self.stop = 0, 0, n
        self.release_s, self.catch_s, self.saturated = t0, t1, sat


def draw(seed: int) -> tuple[BodyThrow, str]:
    rng = np.random.default_rng(seed)
    rate = float(rng.choice(RATES))
    nyq = math.pi * rate
    spin = float(rng.uniform(20.0, min(100.0, 0.8 * nyq))) * float(rng.choice([-1.0, 1.0]))
    rr, ph = float(rng.uniform(0.0, 0.03)), float(rng.uniform(0, 2 * math.pi))
    clip_kind = str(rng.choice(["none", "full", "below-both", "below-one"]))
    limit = clip = None
    if clip_kind == "full":
        limit = FULL_SCALE
    elif clip_kind != "none":
        level = float(rng.uniform(0.95, 1.0)) * FULL_SCALE
        if clip_kind == "below-both":
            clip = (-level, level)
        else:
            clip = (-level, 10.0 * FULL_SCALE) if rng.random() < 0.5 else (-10 * FULL_SCALE, level)
        limit = FULL_SCALE
    p = BodyThrow(
        spin_rad_s=spin, wobble_rad_s=float(rng.uniform(0.5, 5.0)),
        wobble_phase_rad=float(rng.uniform(0, 2 * math.pi)),
        inertia_ratio=float(rng.uniform(1.85, 2.05)), damping_1_s=float(rng.uniform(0, 1)),
        spin_damping_1_s=float(rng.uniform(0, 0.03)), duration_s=float(rng.uniform(0.6, 4.0)),
        rate_hz=rate, jitter_s=float(rng.uniform(0, 0.3)) / rate,
        r_acc_m=(rr * math.cos(ph), rr * math.sin(ph), float(rng.uniform(-0.01, 0.01))),
        hard_iron_T=tuple(float(v) for v in rng.normal(0, 1e-5, 3)),
        gyro_limit_rad_s=limit, gyro_clip_rad_s=clip, with_mag=bool(rng.random() < 0.8),
        seed=seed)
    return p, clip_kind


def one(seed: int) -> dict:
    p, clip_kind = draw(seed)
    rec = with_plateau_clips(recording(p))
    t0 = time.perf_counter()
    fr = measure_flight(rec, _Seg(rec.n, float(rec.t_s[0]), float(rec.t_s[-1]),
                                  bool(rec.gyro_clip[:, 2].any())))
    dt = time.perf_counter() - t0
    t = np.linspace(0.0, p.duration_s, 401)
    w, _, _ = integrate(p, t)
    lo, hi = fr.window
    m = (t >= lo) & (t <= hi)
    true_mean = float(np.mean(w[m, 2]))
    s = fr.spin
    row = dict(seed=seed, true=true_mean, release_true=float(w[0, 2]), dur=p.duration_s,
               rate=p.rate_hz, ratio=p.inertia_ratio, clip=clip_kind, mag=p.with_mag,
               comb=s.spin_rad_s, comb_sigma=s.sigma_rad_s, sign=s.spin_sign,
               rejected=s.rejected, release=s.spin_release_rad_s,
               release_sigma=s.spin_release_sigma_rad_s, t=dt,
               wob_true=float(np.hypot(w[0, 0], w[0, 1])), wob=fr.wobble.release_rad_s,
               wob_sigma=fr.wobble.release_sigma_rad_s)
    for k in METHODS:
        e = s.estimates[k]
        row[k] = (e.spin_rad_s, e.sigma_rad_s) if e.valid else None
    return row


def _pct(x, q):
    return float(np.percentile(x, q)) if len(x) else math.nan


def report(rows: list, wall: float, workers: int) -> None:
    n = len(rows)
    print(f"spin grid: {n} free rigid-body throws, {wall:.1f} s wall on {workers} workers, "
          f"load {os.getloadavg()[0]:.1f}")
    known = [r for r in rows if r["sign"] != "unknown"]
    wrong = [r for r in known if r["comb"] * r["true"] < 0]
    print(f"combined: sign decided on {len(known)}/{n}, wrong signs {len(wrong)}"
          + (f" (seeds {[r['seed'] for r in wrong][:10]})" if wrong else ""))
    for label, sel in (("all", rows), (">= 1 s", [r for r in rows if r["dur"] >= 1.0])):
        # an undecided or wrong sign counts as a miss
        e = np.array([abs(r["comb"] / r["true"] - 1) * 100 if r["sign"] != "unknown"
                      and r["comb"] * r["true"] > 0 else np.inf for r in sel])
        fin = e[np.isfinite(e)]
        if fin.size:
            print(f"  {label:>6}: within 1 % on {np.mean(e <= 1.0) * 100:.1f} % "
                  f"({np.count_nonzero(e <= 1.0)}/{len(sel)}); error median "
                  f"{np.median(fin):.3f} % p95 {_pct(fin, 95):.3f} % p99 {_pct(fin, 99):.3f} % "
                  f"worst {fin.max():.2f} %")
    pulls = [abs(r["comb"] - r["true"]) / r["comb_sigma"] for r in known]
    print(f"  |error|/sigma <= 3 on {np.mean(np.array(pulls) <= 3) * 100:.1f} %")
    print("estimators (error against the true mean w3 over the window):")
    print(f"  {'':<11} {'valid':>9} {'pull<=3':>8} {'median %':>9} {'p95 %':>7} {'wrong sign':>10}")
    for k in METHODS:
        v = [(r[k], r["true"]) for r in rows if r[k] is not None]
        if not v:
            continue
        pull = np.array([abs(a - tr) / s for (a, s), tr in v])
        err = np.array([abs(a / tr - 1) * 100 for (a, _), tr in v])
        ws = sum(1 for (a, _), tr in v if a * tr < 0)
        print(f"  {k:<11} {len(v):>4}/{n:<4} {np.mean(pull <= 3) * 100:7.1f}% "
              f"{np.median(err):9.3f} {_pct(err, 95):7.2f} {ws:>10}")
    rel = [r for r in known if np.isfinite(r["release"]) and r["comb"] * r["true"] > 0]
    e = np.array([abs(r["release"] / r["release_true"] - 1) * 100 for r in rel])
    em = np.array([abs(r["comb"] / r["release_true"] - 1) * 100 for r in rel])
    pr = np.array([abs(r["release"] - r["release_true"]) / r["release_sigma"] for r in rel])
    print(f"spin at release vs true w3(0): median {np.median(e):.3f} % p95 {_pct(e, 95):.3f} % "
          f"worst {e.max():.2f} % (window mean instead: median {np.median(em):.3f} %, worst "
          f"{em.max():.2f} %); |error|/sigma <= 3 on {np.mean(pr <= 3) * 100:.1f} %")
    wb = [r for r in rows if np.isfinite(r["wob"]) and r["wob_true"] > 0]
    e = np.array([abs(r["wob"] / r["wob_true"] - 1) * 100 for r in wb])
    pw = np.array([abs(r["wob"] - r["wob_true"]) / r["wob_sigma"] for r in wb
                   if r["wob_sigma"] > 0])
    print(f"wobble at release vs true |wxy|(0): median {np.median(e):.2f} % p95 {_pct(e, 95):.2f} %"
          f" worst {e.max():.1f} % ({len(wb)} flights); |error|/sigma <= 3 on "
          f"{np.mean(pw <= 3) * 100:.1f} %")
    print("by clip kind: " + ", ".join(
        f"{c} {sum(1 for r in rows if r['clip'] == c)} (unknown sign "
        f"{sum(1 for r in rows if r['clip'] == c and r['sign'] == 'unknown')})"
        for c in ("none", "full", "below-both", "below-one")))
    ts = np.array([r["t"] for r in rows]) * 1000
    print(f"estimation time per flight: median {np.median(ts):.0f} ms, p95 {_pct(ts, 95):.0f} ms "
          f"(measure_flight only, under the load above)")


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n", type=int, default=600, help="throws")
    ap.add_argument("--seed0", type=int, default=0)
    ap.add_argument("--workers", type=int, default=min(2, os.cpu_count() or 1))
    ap.add_argument("--dump", metavar="FILE", help="also write the rows as JSON (for --report)")
    ap.add_argument("--report", metavar="FILE", nargs="+",
                    help="report the rows of earlier --dump runs together, run nothing")
    args = ap.parse_args(argv)
    if args.report:
        rows = []
        for f in args.report:
            with open(f) as fh:
                rows += [dict(r, rejected=tuple(r["rejected"])) for r in json.load(fh)]
        report(rows, math.nan, 0)
        return 0
    seeds = range(args.seed0, args.seed0 + args.n)
    t0 = time.perf_counter()
    c0 = time.process_time()
    with np.errstate(all="ignore"):
        if args.workers > 1:
            with ProcessPoolExecutor(args.workers) as ex:
                rows = list(ex.map(one, seeds, chunksize=4))
        else:
            rows = [one(s) for s in seeds]
    report(rows, time.perf_counter() - t0, args.workers)
    if args.workers <= 1:
        print(f"CPU {time.process_time() - c0:.1f} s (this process)")
    if args.dump:
        with open(args.dump, "w") as fh:
            json.dump(rows, fh)
    return 0


if __name__ == "__main__":
    sys.exit(main())
