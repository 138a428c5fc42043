#!/usr/bin/env python3
"""Accuracy and speed of the flight reconstruction on synthetic flights with known truth.

Each flight: a release drawn uniformly from speed 12-25 m/s, launch angle
0-10 deg, angle of attack 0-15 deg, roll +-20 deg, |spin| 30-80 rad/s of
either sign, release height 0.9-1.5 m, sample rate 40-200 Hz; simulated by
the rigid model with the chosen disc (default the wind-tunnel disc
ultrastar-potts-crowther) from release to the ground and sampled by the
synthesiser's sensor model (host.synth.sensor: ODR hold, biases, noise,
LSB, clipping at 2000 dps, jitter, the mount offset; the gyro bias taken off
as ingest does from quiet stretches) through host.flight.reconstruct_synth.
The pipeline is ingest's: measure_flight (spin estimators) on release..landing,
then reconstruct_flight; the measured flight time is the landing time.

Printed: classification counts (flights that roll over or invert are not
fitted), per parameter the median, 95th percentile and worst |error| and the
fraction with |error|/sigma <= 3, the predicted flight time against the
measured, the fit time per 2 s of flight (one core) and the load average,
and each target of issue 15 with met / not met.

    python tools/bench/bench_reconstruct.py            # 80 flights
    python tools/bench/bench_reconstruct.py --quick    # 20 flights
    python tools/bench/bench_reconstruct.py --ingest examples/card.txt --disc ultrastar-hummel
    python tools/bench/bench_reconstruct.py --ingest ../shared/data/flatball/2025-08-31-001-rb.csv \
        --csv-format flatball --mount +x,-y,-z --rate 81.5

``--ingest FILE`` instead reconstructs every flight of a card or CSV as
``host ingest`` measures them and prints one line per flight (against the
truth file's release where ``FILE.truth.json`` or ``--truth`` exists).
"""

from __future__ import annotations

import argparse
import math
import os
import sys
import time
from types import SimpleNamespace

import numpy as np

sys.path.insert(0, os.path.join(os.path.dirname(__file__), "..", ".."))

from host.flight.reconstruct import predict, reconstruct_flight
from host.flight.reconstruct_synth import synthetic_flight
from host.flight.release import measure_flight
from host.sim.types import ReleaseState

RATES = (40.0, 60.0, 100.0, 150.0, 200.0)
ANGLES = ("launch_angle_rad", "pitch_rad", "roll_rad")


def draw(rng) -> tuple[ReleaseState, float]:
    launch = math.radians(rng.uniform(0.0, 10.0))
    aoa = math.radians(rng.uniform(0.0, 15.0))
    roll = math.radians(rng.uniform(-20.0, 20.0))
    # pitch so that the angle between the velocity and the disc plane is aoa
    pitch = launch + math.asin(min(1.0, math.sin(aoa) / math.cos(roll)))
    spin = rng.uniform(30.0, 80.0) * rng.choice([-1.0, 1.0])
    rel = ReleaseState(speed_mps=rng.uniform(12.0, 25.0), launch_angle_rad=launch,
                       pitch_rad=pitch, roll_rad=roll, spin_rad_s=spin,
                       position_m=(0.0, 0.0, rng.uniform(0.9, 1.5)))
    return rel, float(rng.choice(RATES))


def one(k: int, disc: str) -> dict:
    rng = np.random.default_rng(1000 + k)
    rel, rate = draw(rng)
    sf = synthetic_flight(rel, rate, disc=disc, seed=k)
    rec = sf.recording
    seg = SimpleNamespace(index=k, start=0, stop=rec.n, saturated=bool(rec.gyro_clip[:, 2].any()),
                          release_s=sf.release_s, catch_s=sf.landing_s)
    fr = measure_flight(rec, seg)
    t0 = time.process_time()
    rc = reconstruct_flight(rec, fr, disc=disc)
    cpu = time.process_time() - t0
    row = dict(k=k, rate=rate, truth=rel, status=rc.status, attitude=rc.attitude,
               reason=rc.reason, T=sf.landing_s, cpu=cpu, nfev=rc.nfev,
               true_min_fn=float(np.min(sf.flight.aoa_rad)))
    if rc.ok:
        row["values"], row["sigmas"], row["chi2"] = rc.values, rc.sigmas, rc.chi2_dof
        fl = predict(rc, disc=disc)
        row["pred_T"] = float(fl.t_s[-1]) if fl is not None else math.nan
    return row


def pct(x, q) -> float:
    return float(np.percentile(np.asarray(x), q)) if len(x) else math.nan


def print_rows(rows: list[dict]) -> None:
    """One line per flight: truth, error over sigma of each parameter, chi2, status."""
    for r in rows:
        t = r["truth"]
        head = (f"  #{r['k']:<3d} {r['rate']:4.0f} Hz T {r['T']:4.2f} s v {t.speed_mps:5.2f}"
                f" L {math.degrees(t.launch_angle_rad):5.1f} P {math.degrees(t.pitch_rad):5.1f}"
                f" R {math.degrees(t.roll_rad):5.1f} w {t.spin_rad_s:6.1f}")
        if r["status"] not in ("ok", "poor"):
            print(f"{head}  {r['status']}: {r['reason']}")
            continue
        v, s = r["values"], r["sigmas"]
        ev = v["speed_mps"] - t.speed_mps
        cells = [f"v {100 * ev / t.speed_mps:+6.2f}%/{ev / s['speed_mps']:+5.1f}s"]
        for a, n in zip(ANGLES, "LPR", strict=True):
            e = v[a] - getattr(t, a)
            cells.append(f"{n} {math.degrees(e):+5.2f}/{e / s[a]:+5.1f}s")
        print(f"{head} | {' '.join(cells)} chi2 {r['chi2']:5.2f} nfev {r['nfev']:2d}"
              f" cpu {r['cpu']:4.2f} {r['status']} {r['reason']}")


def report(rows: list[dict], disc: str) -> None:
    print(f"disc {disc}: {len(rows)} flights")
    kinds: dict[str, int] = {}
    for r in rows:
        kinds[f"{r['status']}/{r['attitude']}"] = kinds.get(f"{r['status']}/{r['attitude']}", 0) + 1
    print("  status/attitude:", ", ".join(f"{k} {v}" for k, v in sorted(kinds.items())))
    fit = [r for r in rows if r["status"] in ("ok", "poor")]
    if not fit:
        return
    err = {"speed %": [100 * (r["values"]["speed_mps"] / r["truth"].speed_mps - 1) for r in fit]}
    for a in ANGLES:
        err[a] = [math.degrees(r["values"][a] - getattr(r["truth"], a)) for r in fit]
    err["spin %"] = [100 * (r["values"]["spin_rad_s"] / r["truth"].spin_rad_s - 1) for r in fit]
    sig = {
        "speed %": [100 * r["sigmas"]["speed_mps"] / r["truth"].speed_mps for r in fit],
        **{a: [math.degrees(r["sigmas"][a]) for r in fit] for a in ANGLES},
        "spin %": [100 * r["sigmas"]["spin_rad_s"] / abs(r["truth"].spin_rad_s) for r in fit],
    }
    print(f"  fitted {len(fit)} ({sum(r['status'] == 'poor' for r in fit)} flagged poor)")
    print(f"  {'parameter':<18} {'median|e|':>9} {'p95|e|':>8} {'worst':>8} {'med sigma':>9}"
          f" {'|e|/s<=3':>8}  (angles in deg)")
    pulls = {}
    for name, e in err.items():
        a = np.abs(np.asarray(e))
        s = np.asarray(sig[name])
        pulls[name] = float(np.mean(a / s <= 3.0))
        print(f"  {name:<18} {np.median(a):9.2f} {pct(a, 95):8.2f} {a.max():8.2f} "
              f"{np.median(s):9.2f} {pulls[name]:8.0%}")
    t_rel = np.array([r["pred_T"] / r["T"] - 1 for r in fit])
    within = float(np.mean(np.abs(t_rel) <= 0.05))
    print(f"  flight time predicted/measured - 1: median {100 * np.median(t_rel):+.1f} %, "
          f"p95 |.| {100 * pct(np.abs(t_rel), 95):.1f} %, within 5 %: {within:.0%}")
    per2 = np.array([r["cpu"] / r["T"] * 2.0 for r in fit])
    nfev = np.median([r["nfev"] for r in fit])
    print(f"  CPU per 2 s of flight: median {np.median(per2):.2f} s, p95 {pct(per2, 95):.2f} s, "
          f"worst {per2.max():.2f} s; batches per fit median {nfev:.0f}"
          f"; load average {os.getloadavg()[0]:.2f} (2 cores)")
    med = {k: float(np.median(np.abs(v))) for k, v in err.items()}
    p95 = {k: pct(np.abs(v), 95) for k, v in err.items()}
    targets = [
        ("median |e| speed <= 3 %", med["speed %"] <= 3.0),
        ("median |e| launch, pitch, roll <= 1.5 deg", all(med[a] <= 1.5 for a in ANGLES)),
        ("p95 |e| speed <= 8 %", p95["speed %"] <= 8.0),
        ("p95 |e| launch, pitch, roll <= 4 deg", all(p95[a] <= 4.0 for a in ANGLES)),
        ("|e|/sigma <= 3 on 95 % (every parameter)", all(v >= 0.95 for v in pulls.values())),
        ("flight time within 5 % on 90 %", within >= 0.90),
        ("<= 1 s CPU per 2 s flight (median)", float(np.median(per2)) <= 1.0),
    ]
    for name, ok in targets:
        print(f"  target {name}: {'met' if ok else 'NOT met'}")
    def launch_err(r):
        return abs(r["values"]["launch_angle_rad"] - r["truth"].launch_angle_rad)

    for r in sorted(fit, key=launch_err, reverse=True)[:3]:
        t = r["truth"]
        got = math.degrees(r["values"]["launch_angle_rad"])
        sig_l = math.degrees(r["sigmas"]["launch_angle_rad"])
        print(f"  worst launch: #{r['k']} {r['rate']:.0f} Hz T {r['T']:.2f} s v {t.speed_mps:.1f}"
              f" launch {math.degrees(t.launch_angle_rad):.1f} -> {got:.1f} +- {sig_l:.1f},"
              f" chi2 {r['chi2']:.2f} {r['status']} {r['reason']}")


def _deg(x: float) -> str:
    return f"{math.degrees(x):6.1f}"


def real(path: str, args) -> int:
    import json

    from host.ingest import IngestOptions, ingest
    opts = IngestOptions(csv_format=args.csv_format, mount=args.mount, rate_hz=args.rate)
    res = ingest(path, opts)
    truth = None
    tpath = args.truth or (path + ".truth.json" if os.path.exists(path + ".truth.json")
                           else os.path.splitext(path)[0] + ".truth.json")
    if os.path.exists(tpath):
        with open(tpath, encoding="utf-8") as fh:
            truth = json.load(fh)["flights"]
    print(f"{path}: {len(res.flights)} flights, disc {args.disc}")
    print("  #  type        T_s  status  V m/s        launch       pitch        roll"
          "         spin      chi2  bz    predT  (truth)")
    for mf in res.flights:
        fr = mf.release
        rec = res.recordings[mf.recording]
        t0 = time.process_time()
        rc = reconstruct_flight(rec, fr, disc=args.disc)
        cpu = time.process_time() - t0
        head = f"  {mf.number:<2d} {fr.throw_type:<10s} {fr.duration_s:5.2f} {rc.status:<7s}"
        if not rc.ok:
            print(f"{head} {rc.attitude}: {rc.reason}")
            continue
        v, s = rc.values, rc.sigmas
        fl = predict(rc, disc=args.disc)
        pt = float(fl.t_s[-1]) if fl is not None else math.nan
        line = (f"{head} {v['speed_mps']:5.2f}+-{s['speed_mps']:4.2f} "
                + " ".join(f"{_deg(v[a])}+-{math.degrees(s[a]):4.1f}" for a in ANGLES)
                + f" {v['spin_rad_s']:6.1f}+-{s['spin_rad_s']:4.2f} {rc.chi2_dof:5.2f}"
                f" {v['acc_bias_z_mps2']:+5.2f} {pt:5.2f}  cpu {cpu:.2f} s")
        if truth is not None and mf.number <= len(truth):
            t = truth[mf.number - 1]["release"]
            line += (f"  (truth {t['speed_mps']:.2f} {math.degrees(t['launch_angle_rad']):.1f}"
                     f" {math.degrees(t['pitch_rad']):.1f} {math.degrees(t['roll_rad']):.1f}"
                     f" {t['spin_rad_s']:.1f})")
        print(line)
        rms = ", ".join(f"{k[:-2]}_uT {1e6 * x:.2f}" if k.endswith("_T") else f"{k} {x:.3f}"
                        for k, x in rc.residual_rms.items())
        print(f"       residual rms: {rms}; {rc.reason or 'fit ok'}; "
              f"height {rc.observable['height_m']}; heading {rc.observable['heading_rad']}")
        if "field_inclination_rad" in v:
            print(f"       field: dip {math.degrees(v['field_inclination_rad']):.1f} +- "
                  f"{math.degrees(s['field_inclination_rad']):.1f} deg, "
                  f"{1e6 * v['field_T']:.1f} uT, axial offset {1e6 * v['mag_bias_z_T']:+.1f} uT")
    return 0


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--quick", action="store_true", help="20 flights")
    ap.add_argument("-n", type=int, default=None, help="number of flights (default 80)")
    ap.add_argument("--disc", default="ultrastar-potts-crowther")
    ap.add_argument("--ingest", metavar="FILE", help="reconstruct the flights of a card or CSV")
    ap.add_argument("--csv-format", default=None)
    ap.add_argument("--mount", default=None)
    ap.add_argument("--rate", type=float, default=None)
    ap.add_argument("--truth", default=None)
    ap.add_argument("--rows", action="store_true", help="print one line per flight")
    args = ap.parse_args(argv)
    if args.ingest:
        return real(args.ingest, args)
    n = args.n or (20 if args.quick else 80)
    t0 = time.perf_counter()
    rows = [one(k, args.disc) for k in range(n)]
    if args.rows:
        print_rows(rows)
    report(rows, args.disc)
    ok = [r for r in rows if r["status"] == "ok"]
    print(f"\nthe same, only the fits not flagged poor ({len(ok)} of {len(rows)}):")
    report(ok, args.disc)
    print(f"  wall time {time.perf_counter() - t0:.0f} s")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
