#!/usr/bin/env python3
"""Accuracy of ingestion on synthetic cards with known truth.

Generates cards across spin (20-80 rad/s), sample rate (25-100 Hz), jitter
and noise with ``host.synth``, runs ``host.ingest.ingest`` on each, matches
detected flights to the truth and prints:

- spin error per estimator (relative to the true mean spin over the flight):
  median, 95th percentile and worst, over all flights and per rate x spin;
- flight detection: missed, false, boundary error in samples (release, catch);
- the targets: every flight found, no false flights, median spin error within
  0.5 % for flights of 1 s or more at 40 Hz.

    python tools/bench/bench_accuracy.py            # full grid (a few minutes)
    python tools/bench/bench_accuracy.py --quick    # a small grid (well under a minute)
"""

from __future__ import annotations

import argparse
import itertools
import math
import os
import sys
import tempfile
import time
from concurrent.futures import ProcessPoolExecutor
from dataclasses import replace

import numpy as np

sys.path.insert(0, os.path.join(os.path.dirname(__file__), "..", ".."))

from host.flight.spin import DEFAULT_INERTIA_RATIO, METHODS
from host.ingest import IngestOptions, ingest
from host.synth import SensorModel, SynthConfig, synthesize, write

KINDS = ("backhand_long", "forehand", "backhand_short", "backhand_long")


def wide_sensor_draw(rng) -> dict:
    """The widened grid's sensor draw from ``rng``: offset up to 30 mm radial and
    +-10 mm in z, and a gyro clip kind and level (shared with bench_release.py)."""
    rr, ph = float(rng.uniform(0, 0.03)), float(rng.uniform(0, 2 * math.pi))
    off = (rr * math.cos(ph), rr * math.sin(ph), float(rng.uniform(-0.01, 0.01)))
    kind = str(rng.choice(["full", "below-both", "below-one-neg", "below-one-pos"]))
    level = float(rng.uniform(0.95, 0.999)) * 2000.0
    clip = {"full": None, "below-both": (-level, level), "below-one-neg": (-level, 2300.0),
            "below-one-pos": (-2300.0, level)}[kind]
    return dict(offset_m=off, clip=clip, clip_kind=kind)


def _wide(seed: int) -> dict:
    """The widened grid's draw for one card: I3/I1, sensor offset, gyro clip levels."""
    rng = np.random.default_rng(seed + 555)
    sensor = wide_sensor_draw(rng)
    return dict(inertia_ratio=float(rng.uniform(1.85, 2.05)), **sensor)


def _wobble_rms(res, t_rel: float, a: float, b: float) -> float:
    """rms |w_xy| of the true motion from t_rel + a to t_rel + b (body frame)."""
    m = res.session.motion
    sel = (m.t_s >= t_rel + a) & (m.t_s <= t_rel + b)
    w = m.omega_body_rad_s[sel, :2]
    return float(np.sqrt(np.mean(np.sum(w * w, axis=1)))) if sel.any() else math.nan


def _one(job) -> dict:
    spin, rate, jitter, noise, seed, writer, wide = job
    sensor = replace(SensorModel(), noise_scale=noise)
    ratio = None
    extra: dict = {}
    if wide:
        extra = _wide(seed)
        ratio = extra["inertia_ratio"]
        sensor = replace(sensor, offset_m=extra["offset_m"], gyro_clip_dps=extra["clip"])
    cfg = SynthConfig(seed=seed, kinds=KINDS, rate_hz=rate, jitter_ms=jitter,
                      spin_range=(spin * 0.95, spin * 1.05), sensor=sensor,
                      inertia_ratio=ratio)
    res = synthesize(cfg)
    with tempfile.TemporaryDirectory() as tmp:
        path = os.path.join(tmp, "card.txt")
        write(res, path, writer=writer)
        t0 = time.perf_counter()
        out = ingest(path, IngestOptions())
        t_ingest = time.perf_counter() - t0
    truth = res.truth["flights"]
    det = [mf.release for mf in out.flights]
    used: set[int] = set()
    rows = []
    for tf in truth:
        best, best_ov = None, 0.0
        for j, fr in enumerate(det):
            ov = min(fr.catch_s, tf["catch_t_s"]) - max(fr.release_s, tf["release_t_s"])
            if ov > best_ov and j not in used:
                best, best_ov = j, ov
        row = {"spin": spin, "rate": rate, "jitter": jitter, "noise": noise,
               "true_spin": tf["spin_mean_rad_s"], "duration": tf["duration_s"],
               "ref_accel_fit": tf["spin_air_rad_s"], "ref_mag_phase": tf["spin_field_rad_s"],
               "ref_gyro_phase": tf["wobble_phase_rate_rad_s"] / (DEFAULT_INERTIA_RATIO - 1),
               "ref_gyro_z": tf["spin_mean_rad_s"], "ref_combined": tf["spin_mean_rad_s"],
               "saturated": tf["saturated"], "found": best is not None,
               "true_release": tf["spin_release_rad_s"], "true_wobble": tf["wobble_release_rad_s"],
               "true_wobble_rms": _wobble_rms(res, tf["release_t_s"], 0.1, 0.3),
               "clip_kind": extra.get("clip_kind", "full"), "ratio": ratio}
        if best is not None:
            w0 = det[best].window[0] - tf["release_t_s"]
            row["true_wobble_start"] = _wobble_rms(res, tf["release_t_s"], w0, w0 + 0.2)
        if best is not None:
            used.add(best)
            fr = det[best]
            row["release_err"] = (fr.release_s - tf["release_t_s"]) * rate
            row["catch_err"] = (fr.catch_s - tf["catch_t_s"]) * rate
            row["combined"] = fr.spin.spin_rad_s
            row["sign"] = fr.spin.spin_sign
            row["release"] = fr.spin.spin_release_rad_s
            row["wobble"] = fr.wobble.release_rad_s
            row["wobble_start"] = fr.wobble.start_rad_s
            row["combined_sigma"] = fr.spin.sigma_rad_s
            # the true mean w3 over the estimators' own window (the flight's mean differs by
            # the spin decay over the trimmed ends: more than gz's sigma)
            mo = res.session.motion
            sel = (mo.t_s >= fr.window[0]) & (mo.t_s <= fr.window[1])
            row["true_window"] = (float(np.mean(mo.omega_body_rad_s[sel, 2])) if sel.any()
                                  else math.nan)
            row["seed"] = seed
            for m in METHODS:
                row[m] = fr.spin.estimates[m].spin_rad_s
                row[f"{m}_sigma"] = fr.spin.estimates[m].sigma_rad_s
        rows.append(row)
    return {"rows": rows, "false": len(det) - len(used), "t_ingest": t_ingest}


def _pct(x, q):
    return float(np.percentile(x, q)) if len(x) else math.nan


def _err(rows, key, ref="true_spin"):
    """|estimate - reference| in % of |true spin| (reference: the true mean spin,
    or ``"own"``: what that estimator physically observes, from the truth file)."""
    e = []
    for r in rows:
        if not (r.get("found") and r.get(key) is not None and np.isfinite(r[key])):
            continue
        want = r[f"ref_{key}"] if ref == "own" else r[ref]
        e.append(abs(r[key] - want) / abs(r["true_spin"]) * 100)
    return np.asarray(e)


def _fmt(e, n_all):
    if len(e) == 0:
        return f"{'-':>7} {'-':>7} {'-':>8} {0:>4}/{n_all:<4}"
    return f"{np.median(e):7.3f} {_pct(e, 95):7.3f} {e.max():8.2f} {len(e):>4}/{n_all:<4}"


def _sigma_honesty(found: list) -> None:
    """Per estimator: |error|/sigma <= 3 share of its valid estimates, and wrong signs."""
    print("sigma honesty (error against the true mean w3 over the estimation window; valid "
          "estimates only)")
    print(f"  {'estimator':<11} {'valid':>6} {'pull<=3':>8} {'pull p95':>9} {'wrong sign':>10}")
    for key in ("combined", *METHODS):
        v = [(r[key], r.get(f"{key}_sigma", math.nan), r["true_window"]) for r in found
             if np.isfinite(r.get(key, math.nan)) and np.isfinite(r.get(f"{key}_sigma", math.nan))
             and np.isfinite(r.get("true_window", math.nan))]
        if not v:
            continue
        pull = np.array([abs(a - t) / s for a, s, t in v])
        wrong = sum(1 for a, _, t in v if a * t < 0)
        print(f"  {key:<11} {len(v):>6} {np.mean(pull <= 3) * 100:7.1f}% {_pct(pull, 95):9.2f} "
              f"{wrong:>10}")
    print()


def _release_and_wobble(found: list, rows: list) -> None:
    """Signs, the spin at release and the wobble at release against the truth file."""
    wrong = [r for r in found if r.get("sign") not in (None, "unknown")
             and r["combined"] * r["true_spin"] < 0]
    unknown = [r for r in found if r.get("sign") == "unknown"]
    print(f"signs: {len(wrong)} wrong, {len(unknown)} undecided of {len(found)} found")
    long_ = [r for r in rows if r["duration"] >= 1.0]     # a missed flight is a miss
    ok = [r for r in long_ if r["found"] and r.get("sign") != "unknown"
          and np.isfinite(r["combined"])
          and abs(r["combined"] / r["true_spin"] - 1) <= 0.01]
    print(f"combined within 1 % of the true mean: {len(ok)}/{len(long_)} flights >= 1 s "
          f"({100 * len(ok) / max(len(long_), 1):.1f} %)")
    # the flights the combination decided (sign known, a value): an undecided flight says
    # so instead of giving a number
    decided = [r for r in long_ if r["found"] and r.get("sign") != "unknown"
               and np.isfinite(r["combined"])]
    print(f"  on the flights it decided: {len(ok)}/{len(decided)} "
          f"({100 * len(ok) / max(len(decided), 1):.1f} %); undecided "
          f"{len(long_) - len(decided)}")
    for r in long_:
        if r in ok:
            continue
        nyq = math.pi * r["rate"]
        valid = [m for m in METHODS if np.isfinite(r.get(m, math.nan))]
        print(f"  miss: {r['rate']:.0f} Hz, spin {r['true_spin']:+.2f} rad/s "
              f"({abs(r['true_spin']) / nyq:.3f} x Nyquist), {r['duration']:.2f} s, "
              f"combined {r.get('combined', math.nan):+.2f} ({r.get('sign')}), valid: "
              f"{','.join(valid) or 'none'}, gyro clip {r['clip_kind']}, I3/I1 {r['ratio']}")
    rel = np.array([abs(r["release"] / r["true_release"] - 1) * 100 for r in found
                    if np.isfinite(r.get("release", math.nan))])
    mean_as = np.array([abs(r["combined"] / r["true_release"] - 1) * 100 for r in found
                        if np.isfinite(r.get("combined", math.nan))])
    if rel.size:
        print(f"spin at release vs truth: median {np.median(rel):.3f} %, p95 {_pct(rel, 95):.3f} %,"
              f" worst {rel.max():.2f} % ({rel.size} flights; the window mean instead: median "
              f"{np.median(mean_as):.3f} %, worst {mean_as.max():.2f} %)")
    for est, key, what in (
            ("wobble", "true_wobble", "at release vs the truth file's |wxy| at release"),
            ("wobble", "true_wobble_rms", "at release vs the true rms |wxy| 0.1-0.3 s after"),
            ("wobble_start", "true_wobble_start", "at the window start (rms of its first 0.2 s) "
             "vs the true rms there")):
        wob = np.array([abs(r[est] / r[key] - 1) * 100 for r in found
                        if np.isfinite(r.get(est, math.nan)) and r.get(key, 0) > 0.3])
        if wob.size:
            print(f"wobble {what} (> 0.3 rad/s): median {np.median(wob):.1f} %, "
                  f"p95 {_pct(wob, 95):.1f} %, worst {wob.max():.0f} % ({wob.size} flights)")
    print()


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="small grid")
    ap.add_argument("--workers", type=int, default=min(2, os.cpu_count() or 1))
    ap.add_argument("--writer", choices=("python", "native", "auto"), default="python",
                    help="card writer (python: byte-identical to native, see tests)")
    ap.add_argument("--seeds", type=int, default=None, help="cards per grid point")
    ap.add_argument("--wide", action="store_true",
                    help="widened grid: I3/I1 1.85-2.05, sensor offsets up to 30 mm radial and "
                         "+-10 mm in z, rates 25-400 Hz, gyro clipping at full scale or "
                         "0.95-0.999 of it at one or both signs")
    ap.add_argument("--dump", metavar="FILE", help="also write the flight rows as JSON")
    args = ap.parse_args(argv)
    if args.quick:
        spins, rates, jitters, noises = (25.0, 50.0, 75.0), (25.0, 40.0, 100.0), (0.3,), (1.0,)
        seeds = args.seeds or 1
    else:
        spins = (20.0, 30.0, 40.0, 50.0, 60.0, 70.0, 80.0)
        rates, jitters, noises = (25.0, 40.0, 50.0, 100.0), (0.3, 2.0), (1.0, 3.0)
        seeds = args.seeds or 1
    if args.wide:
        rates = (25.0, 40.0, 100.0, 200.0, 400.0) if args.quick else \
            (25.0, 40.0, 50.0, 100.0, 200.0, 400.0)
    jobs = [(s, r, j, n, 1000 + k * 7 + int(s) * 13 + int(r), args.writer, args.wide)
            for (s, r, j, n), k in itertools.product(
                itertools.product(spins, rates, jitters, noises), range(seeds))]
    t0 = time.perf_counter()
    if args.workers > 1:
        with ProcessPoolExecutor(args.workers) as ex:
            results = list(ex.map(_one, jobs))
    else:
        results = [_one(j) for j in jobs]
    wall = time.perf_counter() - t0
    rows = [r for res in results for r in res["rows"]]
    if args.dump:
        import json
        with open(args.dump, "w") as fh:
            json.dump(rows, fh, default=str)
    n_false = sum(res["false"] for res in results)
    found = [r for r in rows if r["found"]]
    print(f"accuracy benchmark: {len(jobs)} cards, {len(rows)} true flights, "
          f"{wall:.1f} s wall ({args.workers} workers), ingest "
          f"{sum(r['t_ingest'] for r in results):.1f} s total")
    print(f"grid: spin {spins} rad/s (+-5 %), rate {rates} Hz, jitter {jitters} ms, "
          f"noise x{noises}; throws per card {KINDS}")
    print()
    print("flight detection")
    rel = np.abs([r["release_err"] for r in found])
    cat = np.abs([r["catch_err"] for r in found])
    print(f"  missed {len(rows) - len(found)} of {len(rows)}, false {n_false}")
    print(f"  boundary error, samples: release median {np.median(rel):.2f} p95 "
          f"{_pct(rel, 95):.2f} worst {rel.max():.2f}; catch median {np.median(cat):.2f} "
          f"p95 {_pct(cat, 95):.2f} worst {cat.max():.2f}")
    print()
    print("spin error, % of the true mean spin (all flights found)")
    print(f"  {'estimator':<12} {'median':>7} {'p95':>7} {'worst':>8} {'n/flights':>9}")
    for key in ("combined", *METHODS):
        print(f"  {key:<12} {_fmt(_err(found, key), len(rows))}")
    print()
    print("estimator error against what it observes, % of the true spin: accel_fit vs the")
    print("spin relative to the air, mag_phase vs the turning of the Earth's field in the body")
    print("frame (both from the truth file)")
    print(f"  {'estimator':<12} {'median':>7} {'p95':>7} {'worst':>8} {'n/flights':>9}")
    for key in ("accel_fit", "mag_phase"):
        print(f"  {key:<12} {_fmt(_err(found, key, 'own'), len(rows))}")
    fr = [r["ref_gyro_phase"] * (DEFAULT_INERTIA_RATIO - 1) / r["true_spin"] for r in rows]
    print(f"  wobble vector turning rate / spin: median {np.median(fr):+.3f} "
          f"(free nutation: {DEFAULT_INERTIA_RATIO - 1:+.3f}, forced precession: -1)")
    print()
    print("median spin error (%) by rate and spin, per estimator (n/a: no estimate)")
    for key in ("combined", *METHODS):
        print(f"  {key}")
        print("    rate\\spin " + " ".join(f"{s:>7.0f}" for s in spins))
        for rate in rates:
            cells = []
            for s in spins:
                e = _err([r for r in found if r["rate"] == rate and r["spin"] == s], key)
                cells.append(f"{np.median(e):7.2f}" if len(e) else f"{'n/a':>7}")
            print(f"    {rate:>9.0f} " + " ".join(cells))
    print()
    _release_and_wobble(found, rows)
    _sigma_honesty(found)
    target = [r for r in found if r["rate"] == 40.0 and r["duration"] >= 1.0]
    e = _err(target, "combined")
    med = float(np.median(e)) if len(e) else math.nan
    print("targets")
    print(f"  every flight found: {'yes' if len(found) == len(rows) else 'NO'} "
          f"({len(found)}/{len(rows)})")
    print(f"  no false flights:   {'yes' if n_false == 0 else 'NO'} ({n_false})")
    print(f"  median spin error, flights >= 1 s at 40 Hz: {med:.3f} % "
          f"({'met' if med <= 0.5 else 'NOT met'}, target 0.5 %, {len(e)} flights)")
    for key in METHODS:
        ek = _err(target, key)
        if len(ek):
            print(f"    {key:<11} median {np.median(ek):.3f} %  ({len(ek)} flights)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
