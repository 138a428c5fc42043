#!/usr/bin/env python3
"""Release time and wobble against the synthesiser's truth, per sample rate.

Synthetic sessions (``host.synth``: the thrower's swing, whose force tapers to
zero at the release, then the rigid simulator's flight) through the sensor
model and the card writer, read back and split (``split_flights``, after the
gyro bias, as ``host ingest`` does). Widened draws per card: the swing (the
force taper) 0.6-1.6 x its kind's length, the sensor 0-30 mm off the axis and
-10..+10 mm along it, the gyro clipped at full scale or at 0.95-0.999 of it at
one or both signs.

Printed per rate: the release error in samples (estimate - truth) as median
|error|, 95th percentile and worst, with the worst cases' draws; with
``--wobble`` also ``measure_flight``'s wobble estimates against the true
motion (slower: the spin estimators run too).

    python tools/bench/bench_release.py                # 5 rates x 10 cards x 4 throws
    python tools/bench/bench_release.py --cards 3      # quicker
    python tools/bench/bench_release.py --wobble       # and the wobble table
    python tools/bench/bench_release.py --disc ultrastar-hummel   # another simulated disc
    python tools/bench/bench_release.py --seed 50000 --show 6     # fresh seeds, 6 worst per rate
"""

from __future__ import annotations

import argparse
import math
import os
import sys
import tempfile
import time
from dataclasses import asdict, replace

import numpy as np

sys.path.insert(0, os.path.join(os.path.dirname(__file__), "..", ".."))

from host.card import read_card
from host.flight.clip import with_plateau_clips
from host.flight.release import gyro_bias, measure_flight, without_gyro_bias
from host.flight.split import split_flights
from host.flight.wobble import EARLY_SPAN_S, estimate_wobble
from host.recording import Recording
from host.sim.discs import DEFAULT_DISC, list_discs
from host.synth import SensorModel, SynthConfig
from host.synth.output import write_card
from host.synth.sensor import make_schedule, measure
from host.synth.session import build_session, plan_session

KINDS = ("backhand_long", "forehand", "backhand_short", "slow", "hammer")
RATES = (25.0, 40.0, 100.0, 200.0, 400.0)


def _draw(seed: int) -> dict:
    """One card's widened draw: swing scale, sensor offset, gyro clip."""
    from tools.bench.bench_accuracy import wide_sensor_draw
    rng = np.random.default_rng(seed + 4242)
    sensor = wide_sensor_draw(rng)
    return dict(swing_scale=float(rng.uniform(0.6, 1.6)), **sensor)


def _true_wxy(motion, t0: float, t1: float) -> tuple[np.ndarray, np.ndarray]:
    sel = (motion.t_s >= t0) & (motion.t_s <= t1)
    w = motion.omega_body_rad_s[sel]
    return motion.t_s[sel], np.hypot(w[:, 0], w[:, 1])


def make_card(rate: float, seed: int, n_throws: int, disc: str = DEFAULT_DISC):
    """(recording, truth dict, session, draw) of one synthetic card; the recording as
    ingest has it (gyro bias off, plateau clips marked)."""
    d = _draw(seed)
    sensor = replace(SensorModel(), offset_m=d["offset_m"], gyro_clip_dps=d["clip"])
    kinds = tuple(KINDS[(seed + i) % len(KINDS)] for i in range(n_throws))
    cfg = SynthConfig(seed=seed, kinds=kinds, rate_hz=rate)
    cfg = replace(cfg, sensor=sensor.for_rate(rate))
    plan = plan_session(cfg.seed, kinds=cfg.kinds)
    plan = replace(plan, throws=tuple(replace(th, swing_s=th.swing_s * d["swing_scale"])
                                      for th in plan.throws))
    sess = build_session(plan, dt_s=cfg.dt_s, gyro_limit_rad_s=cfg.sensor.gyro_clip_rad_s[1],
                         t0_s=cfg.power_up_s, disc=disc)
    rng = np.random.default_rng(cfg.seed * 1000003 + 17)
    sched = make_schedule(cfg.power_up_s, sess.t_end_s, rate, rng, jitter_ms=cfg.jitter_ms,
                          drop_per_min=cfg.drop_per_min)
    samples = measure(sess.motion, sched, cfg.sensor, rng)
    # the session's own flight truth (what the truth file records, before its clip count)
    truth = {"flights": [asdict(f) for f in sess.flights]}
    with tempfile.TemporaryDirectory() as tmp:
        path = os.path.join(tmp, "card.txt")
        write_card(path, samples, cfg.sensor, rate, writer="python")
        card = read_card(path)
    rec = card.sessions[0].to_recording()
    b = gyro_bias(rec)
    if b is not None:
        rec = without_gyro_bias(rec, b)
    return with_plateau_clips(rec), truth, sess, d


def _true_estimate(motion, t0: float, t1: float):
    sel = (motion.t_s >= t0) & (motion.t_s <= t1)
    n = int(np.count_nonzero(sel))
    no = np.zeros((n, 3), dtype=bool)
    rec = Recording(source="truth", session=1, t_s=motion.t_s[sel], seq=np.arange(n),
                    acc_mps2=np.zeros((n, 3)), gyro_rad_s=motion.omega_body_rad_s[sel],
                    mag_T=None, acc_clip=no, gyro_clip=no, nominal_rate_hz=1000.0,
                    gyro_limit_rad_s=None)
    return estimate_wobble(rec)


def _card(job) -> list[dict]:
    rate, seed, n_throws, do_wobble, disc = job
    rec, truth, sess, d = make_card(rate, seed, n_throws, disc)
    t0 = time.process_time()
    segs = split_flights(rec)
    t_split = time.process_time() - t0
    rows = []
    for tf in truth["flights"]:
        row = dict(rate=rate, seed=seed, kind=tf["kind"], found=False, t_split=t_split,
                   **{k: d[k] for k in ("swing_scale", "clip_kind")},
                   offset_mm=tuple(round(1000 * v, 1) for v in d["offset_m"]),
                   saturated=tf["saturated"], wobble_true=tf["wobble_release_rad_s"])
        best, best_ov = None, 0.0
        for s in segs:
            ov = min(s.catch_s, tf["catch_t_s"]) - max(s.release_s, tf["release_t_s"])
            if ov > best_ov:
                best, best_ov = s, ov
        if best is not None:
            row.update(found=True, release_err=(best.release_s - tf["release_t_s"]) * rate,
                       refined=best.release_refined)
            if do_wobble:
                row.update(_wobble_row(rec, best, tf, sess.motion))
        rows.append(row)
    return rows


def _wobble_row(rec, seg, tf, motion) -> dict:
    """measure_flight's wobble (its window, the spin at release it estimated) against the
    true motion."""
    t0 = time.process_time()
    fr = measure_flight(rec, seg)
    cpu = time.process_time() - t0
    w = fr.wobble
    win0, win1 = fr.window
    _, true = _true_wxy(motion, win0, win0 + 0.2)
    # the true decay over the same window: the same model fitted to the true body rates
    # (1 ms grid, no noise, no bias, no clipping)
    k_true = _true_estimate(motion, win0, win1).decay_1_s
    # what limits the wobble at release: the same fit from the true release time, and the
    # true |wxy| at the estimated release (a perfect fit there is still off by the change
    # in between; 0 when the estimate is early, so a lower bound)
    tr = tf["release_t_s"]
    early = rec.slice(int(np.searchsorted(rec.t_s, tr, side="right")),
                      int(np.searchsorted(rec.t_s, tr + EARLY_SPAN_S, side="right")))
    win = rec.slice(int(np.searchsorted(rec.t_s, win0)),
                    int(np.searchsorted(rec.t_s, win1, side="right")))
    at_true = estimate_wobble(win, release_s=tr, early=early,
                              spin_rad_s=fr.spin.spin_release_rad_s).two_line_rad_s
    tm, wm = _true_wxy(motion, tr + 1e-4, tr + 0.5)
    floor = (float(np.interp(fr.release_s, tm, wm)) if fr.release_s > tr + 1e-4
             else tf["wobble_release_rad_s"])
    return dict(start=w.start_rad_s, start_sigma=w.start_sigma_rad_s,
                start_true=float(np.sqrt(np.mean(true ** 2))),
                release=w.release_rad_s, release_sigma=w.release_sigma_rad_s,
                release_method=w.release_method, extrap=w.extrap_release_rad_s,
                two_line=w.two_line_rad_s, two_line_sigma=w.two_line_sigma_rad_s,
                at_true_release=at_true, true_at_est_release=floor,
                decay=w.decay_1_s, decay_sigma=w.decay_sigma_1_s, decay_true=k_true,
                decay_true_file=tf["wobble_decay_per_s"], measure_cpu=cpu)


def _pct(x, q):
    return float(np.percentile(x, q)) if len(x) else math.nan


def _print_release(rows: list[dict], show: int = 1) -> None:
    print("release error, samples (estimate - truth): median |e|, p95 |e|, worst |e|, "
          "mean e; worst case's draw")
    for rate in RATES:
        rr = [r for r in rows if r["rate"] == rate and r["found"]]
        n_all = len([r for r in rows if r["rate"] == rate])
        if not rr:
            continue
        e = np.array([r["release_err"] for r in rr])
        a = np.abs(e)
        w = rr[int(np.argmax(a))]
        print(f"  {rate:5.0f} Hz  {np.median(a):5.2f} {_pct(a, 95):5.2f} {a.max():6.2f} "
              f"{e.mean():+6.2f}  found {len(rr)}/{n_all}  worst: {w['kind']} seed {w['seed']} "
              f"swing x{w['swing_scale']:.2f} clip {w['clip_kind']} offset {w['offset_mm']} mm "
              f"refined {w['refined']}")
        for r in sorted(rr, key=lambda r: -abs(r["release_err"]))[1:show]:
            print(f"{'':16}{r['release_err']:+6.2f}  {r['kind']} seed {r['seed']} swing "
                  f"x{r['swing_scale']:.2f} clip {r['clip_kind']} offset {r['offset_mm']} mm "
                  f"refined {r['refined']}")
    allf = [r for r in rows if r["found"]]
    a = np.abs([r["release_err"] for r in allf])
    print(f"  all       {np.median(a):5.2f} {_pct(a, 95):5.2f} {a.max():6.2f}  "
          f"({len(allf)} throws; target median <= 1, worst <= 2)")
    big = [r for r in allf if abs(r["release_err"]) > 1.0]
    if big:
        by_kind = {k: sum(r["kind"] == k for r in big) for k in KINDS}
        by_clip = {c: sum(r["clip_kind"] == c for r in big) for c in {r["clip_kind"] for r in big}}
        by_rate = {f"{q:.0f}": sum(r["rate"] == q for r in big) for q in RATES}
        print(f"  |e| > 1 sample: {len(big)} throws; by kind {by_kind}; by clip {by_clip}; "
              f"by rate {by_rate}")


def _print_wobble(rows: list[dict]) -> None:
    print()
    print("wobble (rad/s, 1/s) against the true motion; pull = |error| / sigma")
    print("  start: rms |wxy| over the window's first 0.2 s vs the true rms there")
    print("  decay: vs the same fit on the true body rates over the same window")
    print("  release: wobble_release_rad_s vs the truth file's |wxy| at release (> 0.3 rad/s);")
    print("           from the two-line fit to the samples after the release; 'decided': not")
    print("           NaN (undecided when sigma > the value or the fit is impossible)")
    print("           all: the two-line value on every flight, undecided ones too")
    print(f"  {'rate':>5} {'n':>3}  {'start: med %':>12} {'p95 %':>6} {'pull<=3':>7} | "
          f"{'decay: med':>10} {'p95|e|':>6} {'pull<=3':>7} {'hi/lo':>5} | "
          f"{'release: med %':>14} {'p95 %':>6} {'pull<=3':>7} {'decided':>8} "
          f"| {'all: med %':>10} {'p95 %':>6} {'pull<=3':>7} | {'extrap. med %':>13}")
    lim = []
    for rate in (*RATES, None):
        rr = [r for r in rows
              if r["found"] and "start" in r and (rate is None or r["rate"] == rate)]
        if not rr:
            continue
        es = np.array([abs(r["start"] / r["start_true"] - 1) * 100 for r in rr])
        ps = np.array([abs(r["start"] - r["start_true"]) / r["start_sigma"] for r in rr])
        dk = np.array([r["decay"] - r["decay_true"] for r in rr])
        pk = np.abs(dk) / np.array([r["decay_sigma"] for r in rr])
        big = [r for r in rr if r["wobble_true"] > 0.3]
        # an undecided wobble at release (NaN) has no error; counted apart
        dec = [r for r in big if math.isfinite(r["release"])]
        er = np.array([abs(r["release"] / r["wobble_true"] - 1) * 100 for r in dec])
        pr = np.array([abs(r["release"] - r["wobble_true"]) / r["release_sigma"] for r in dec])
        ex = np.array([abs(r["extrap"] / r["wobble_true"] - 1) * 100 for r in big])
        # the two-line fit's value on every flight, undecided ones included
        tl = np.array([abs(r["two_line"] / r["wobble_true"] - 1) * 100 for r in big])
        tl_p = np.array([abs(r["two_line"] - r["wobble_true"]) / r["two_line_sigma"]
                         for r in big])
        lim.append(("all" if rate is None else f"{rate:.0f}", len(big),
                    np.nanmedian([abs(r["at_true_release"] / r["wobble_true"] - 1) * 100
                                  for r in big]),
                    np.median([abs(r["true_at_est_release"] / r["wobble_true"] - 1) * 100
                               for r in big])))
        two = len(dec)
        lab = "all" if rate is None else f"{rate:.0f}"
        print(f"  {lab:>5} {len(rr):3d}  {np.median(es):12.2f} {_pct(es, 95):6.2f} "
              f"{100 * np.mean(ps <= 3):6.1f}% | {np.median(dk):+10.3f} "
              f"{_pct(np.abs(dk), 95):6.3f} {100 * np.mean(pk <= 3):6.1f}% "
              f"{int(np.sum(dk > 0)):>2}/{int(np.sum(dk < 0)):<2} | "
              f"{np.median(er) if er.size else math.nan:14.1f} "
              f"{_pct(er, 95):6.1f} {100 * np.mean(pr <= 3) if pr.size else math.nan:6.1f}% "
              f"{two:>3}/{len(big):<3}  | {np.nanmedian(tl):10.1f} {np.nanpercentile(tl, 95):6.1f} "
              f"{100 * np.mean(tl_p <= 3):6.1f}% | {np.median(ex):13.1f}")
    print("  what limits the wobble at release: median |error| of the same fit from the true")
    print("  release time; of the true |wxy| at the estimated release (a lower bound)")
    for lab, n, at_true, floor in lim:
        print(f"  {lab:>5} {n:3d}  {at_true:6.1f} %  {floor:6.1f} %")
    cpu = [r["measure_cpu"] for r in rows if "measure_cpu" in r]
    if cpu:
        print(f"  measure_flight CPU per flight: median {1000 * np.median(cpu):.0f} ms")


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--cards", type=int, default=10, help="cards per rate")
    ap.add_argument("--throws", type=int, default=4, help="throws per card")
    ap.add_argument("--wobble", action="store_true", help="also the wobble table")
    ap.add_argument("--rates", type=float, nargs="*", default=list(RATES))
    ap.add_argument("--seed", type=int, default=3000,
                    help="first card's seed (cards: seed + 17 k + rate; default 3000)")
    ap.add_argument("--show", type=int, default=1, help="print this many worst throws per rate")
    ap.add_argument("--disc", default=DEFAULT_DISC, choices=list_discs(),
                    help=f"the simulator's disc (default {DEFAULT_DISC})")
    args = ap.parse_args(argv)
    jobs = [(float(rate), args.seed + 17 * k + int(rate), args.throws, args.wobble, args.disc)
            for rate in args.rates for k in range(args.cards)]
    w0, c0 = time.perf_counter(), time.process_time()
    rows = [r for job in jobs for r in _card(job)]
    wall, cpu = time.perf_counter() - w0, time.process_time() - c0
    print(f"release benchmark: disc {args.disc}, {len(jobs)} cards, {len(rows)} throws, "
          f"{wall:.0f} s wall, {cpu:.0f} s CPU; split_flights CPU per card median "
          f"{1000 * np.median([r['t_split'] for r in rows]):.1f} ms; load {os.getloadavg()[0]:.1f}")
    _print_release(rows, args.show)
    if args.wobble:
        _print_wobble(rows)
    return 0


if __name__ == "__main__":
    sys.exit(main())
