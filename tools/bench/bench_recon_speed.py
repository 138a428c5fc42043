#!/usr/bin/env python3
"""Speed of the flight reconstruction: the compiled fixed-grid RK4 against numpy, and ingest.

Three parts, each printing CPU time (time.process_time, or the children's
rusage) next to wall time, and the load average before and after:

1. ``rk4``: host.sim.fixed_rk4.rk4_grid alone, for batches of 12, 42 and 90
   release columns (the sizes of a fit's batches: the pair's 2 x 6 columns, the
   warm start's 48 and more) on the wind-tunnel disc, 300 grid points of 8 ms:
   CPU per RK4 step and column (4 derivative evaluations) for both engines,
   measured alternately in this process, best of --repeats.
2. ``flights``: the reconstruction of synthetic flights (the draw of
   tools/bench/bench_reconstruct.py: releases 12-25 m/s, launch 0-10 deg,
   angle of attack 0-15 deg, roll +-20 deg, |spin| 30-80 rad/s, 40-200 Hz,
   through host.flight.reconstruct_synth and measure_flight) with
   ``RK4_ENGINE = "numpy"`` and ``"c"`` on the same flight one after the other:
   CPU per flight and per 2 s of flight (median, 95th percentile, worst), and
   the largest difference between the two fits' values.
3. ``card`` (only with --card): ``host synth -o card100.txt --throws 100 --seed 7
   --rate 100`` (unless --card-file is given), then ``host ingest CARD -o DIR``
   in a child process with --no-plots, with plots, and --jobs 2 with and without
   plots: wall and CPU (the child's and its workers'); --card-numpy adds the
   --no-plots run with the numpy engine (about 150 s of CPU). With plots, the CPU
   per figure of the two kinds (the signal figure host.report.plots.plot_flight,
   the trajectory Reconstructions.write_plots) measured in this process on the
   card's first 20 flights.

    python tools/bench/bench_recon_speed.py                 # parts 1 and 2 (12 flights)
    python tools/bench/bench_recon_speed.py --flights 30 --card [--card-numpy]
    python tools/bench/bench_recon_speed.py --only card --card
"""

from __future__ import annotations

import argparse
import dataclasses
import math
import os
import resource
import subprocess
import sys
import tempfile
import time
from types import SimpleNamespace

import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.join(HERE, "..", "..")
sys.path.insert(0, ROOT)
sys.path.insert(0, HERE)

from bench_reconstruct import draw  # noqa: E402  (the bench's own flight draw)

from host.flight import reconstruct as R  # noqa: E402
from host.flight.reconstruct_synth import synthetic_flight  # noqa: E402
from host.flight.release import measure_flight  # noqa: E402
from host.sim import fixed_rk4  # noqa: E402
from host.sim.batch import initial_states  # noqa: E402
from host.sim.types import make_params  # noqa: E402

DISC = "ultrastar-potts-crowther"


def load() -> str:
    a, b, c = os.getloadavg()
    return f"load {a:.2f} {b:.2f} {c:.2f}"


def pct(x, q) -> float:
    return float(np.percentile(np.asarray(x), q))


def part_rk4(repeats: int) -> None:
    print(f"rk4_grid alone, {DISC}, 300 grid points of 8 ms ({load()})")
    p = make_params(DISC)
    rng = np.random.default_rng(5)
    engines = ["numpy"] + (["c"] if fixed_rk4._crigid is not None else [])
    print(f"  {'columns':>7} " + " ".join(f"{e + ' us/step-col':>18}" for e in engines)
          + f" {'numpy/c':>8}")
    n_t = 300
    for n in (12, 42, 90):
        x = np.stack([rng.uniform(12, 25, n), np.radians(rng.uniform(0, 10, n)),
                      np.radians(rng.uniform(0, 25, n)), np.radians(rng.uniform(-20, 20, n)),
                      rng.uniform(-80, 80, n)])
        Y = initial_states(R._columns(x), p)
        best = dict.fromkeys(engines, math.inf)
        for _ in range(repeats):
            for e in engines:
                t0 = time.process_time()
                fixed_rk4.rk4_grid(Y, 0.008, n_t, p, e)
                best[e] = min(best[e], time.process_time() - t0)
        per = {e: 1e6 * best[e] / ((n_t - 1) * n) for e in engines}
        ratio = per["numpy"] / per["c"] if "c" in per else math.nan
        print(f"  {n:7d} " + " ".join(f"{per[e]:18.3f}" for e in engines) + f" {ratio:8.1f}")
    print(f"  ({load()})")


def part_flights(n: int) -> None:
    if fixed_rk4._crigid is None:
        print("flights: host.sim._crigid is not built, nothing to compare")
        return
    print(f"reconstruction of {n} synthetic flights, {DISC}, numpy then C on each ({load()})")
    cpu: dict[str, list[float]] = {"numpy": [], "c": []}
    per2: dict[str, list[float]] = {"numpy": [], "c": []}
    worst_diff = worst_sigma = 0.0
    same_status = 0
    w0, n_fit = time.perf_counter(), 0
    for k in range(n):
        rel, rate = draw(np.random.default_rng(1000 + k))
        sf = synthetic_flight(rel, rate, disc=DISC, seed=k)
        rec = sf.recording
        seg = SimpleNamespace(index=k, start=0, stop=rec.n,
                              saturated=bool(rec.gyro_clip[:, 2].any()),
                              release_s=sf.release_s, catch_s=sf.landing_s)
        fr = measure_flight(rec, seg)
        out = {}
        for e in ("numpy", "c"):
            R.RK4_ENGINE = e
            t0 = time.process_time()
            out[e] = R.reconstruct_flight(rec, fr, disc=DISC)
            dt = time.process_time() - t0
            if out[e].ok:
                cpu[e].append(dt)
                per2[e].append(dt * 2.0 / sf.landing_s)
        R.RK4_ENGINE = "auto"
        a, b = out["numpy"], out["c"]
        same_status += a.status == b.status
        if a.ok and b.ok:
            n_fit += 1
            for key, v in a.values.items():
                scale = max(abs(v), a.sigmas.get(key, 0.0), 1e-300)
                worst_diff = max(worst_diff, abs(v - b.values[key]) / scale)
            for key, s in a.sigmas.items():
                worst_sigma = max(worst_sigma, abs(s - b.sigmas[key]) / max(abs(s), 1e-300))
    print(f"  {n_fit} fitted of {n}; same status with both engines on {same_status}; "
          f"largest value difference {worst_diff:.1e} (relative to max(|value|, sigma)), "
          f"sigma difference {worst_sigma:.1e} (relative)")
    print(f"  {'engine':<6} {'CPU/flight med':>15} {'p95':>6} {'worst':>6} "
          f"{'CPU per 2 s of flight med':>26} {'p95':>6} {'worst':>6}")
    for e in ("numpy", "c"):
        c, q = cpu[e], per2[e]
        if not c:
            continue
        print(f"  {e:<6} {np.median(c):15.3f} {pct(c, 95):6.3f} {max(c):6.3f} "
              f"{np.median(q):26.3f} {pct(q, 95):6.3f} {max(q):6.3f}")
    if cpu["c"]:
        r = np.asarray(cpu["numpy"]) / np.asarray(cpu["c"])
        print(f"  numpy/c per flight: median {np.median(r):.1f}, range {r.min():.1f}-{r.max():.1f}")
    print(f"  wall {time.perf_counter() - w0:.1f} s ({load()})")


def _child(cmd: list[str], label: str) -> None:
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    l0 = load()
    t0 = time.perf_counter()
    done = subprocess.run(cmd, capture_output=True, text=True)
    wall = time.perf_counter() - t0
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    user = after.ru_utime - before.ru_utime
    system = after.ru_stime - before.ru_stime
    if done.returncode != 0:
        print(f"  {label}: FAILED (exit {done.returncode}): {done.stderr.strip()[-300:]}")
        return
    table = done.stdout
    last = [line.split()[-1] for line in table.splitlines()
            if line.split() and line.split()[0].isdigit()]
    fits = {s: last.count(s) for s in ("ok", "POOR", "skip")}
    print(f"  {label:<34} wall {wall:6.1f} s  CPU {user + system:6.1f} s "
          f"(user {user:.1f})  fits ok {fits['ok']} POOR {fits['POOR']} skip {fits['skip']}"
          f"  [{l0} -> {load()}]")


def _figures(card: str) -> None:
    """CPU per figure of each kind on the card's first 20 flights."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from host.flight.reconstruct_ingest import reconstruct_flights
    from host.ingest import IngestOptions, ingest
    from host.report import plots
    from host.report.output import _title

    res = ingest(card, IngestOptions())
    res = dataclasses.replace(res, flights=res.flights[:20])
    rc = reconstruct_flights(res)
    with tempfile.TemporaryDirectory() as d:
        t0 = time.process_time()
        for mf in res.flights:
            rec = res.recordings[mf.recording]
            plots.plot_flight(rec, mf.release, os.path.join(d, "f.png"),
                              title=_title(res, mf, rec))
        sig = (time.process_time() - t0) / len(res.flights)
        t0 = time.process_time()
        written = rc.write_plots(d)
        traj = (time.process_time() - t0) / max(len(written), 1)
    plt.close("all")
    print(f"  figures: signal (plot_flight) {sig:.3f} s CPU each, trajectory "
          f"{traj:.3f} s CPU each ({len(written)} of 20 flights predicted) ({load()})")


def part_card(card: str | None, numpy_too: bool) -> None:
    host = [sys.executable, "-c", "import sys; from host.cli import main; "
            "sys.exit(main(sys.argv[1:]))"]
    with tempfile.TemporaryDirectory() as tmp:
        if card is None:
            card = os.path.join(tmp, "card100.txt")
            subprocess.run([*host, "synth", "-o", card, "--throws", "100", "--seed", "7",
                            "--rate", "100"], check=True, stdout=subprocess.DEVNULL)
        print(f"host ingest {os.path.basename(card)} (engine auto = "
              f"{'c' if fixed_rk4._crigid is not None else 'numpy'}) ({load()})")
        runs = [("--no-plots", ["--no-plots"]), ("plots", []),
                ("--jobs 2 --no-plots", ["--jobs", "2", "--no-plots"]),
                ("--jobs 2, plots", ["--jobs", "2"])]
        for k, (label, extra) in enumerate(runs):
            _child([*host, "ingest", card, "-o", os.path.join(tmp, f"out{k}"), *extra], label)
        if numpy_too:
            numpy_host = [sys.executable, "-c",
                          "import sys; import host.flight.reconstruct as R; "
                          "R.RK4_ENGINE = 'numpy'; from host.cli import main; "
                          "sys.exit(main(sys.argv[1:]))"]
            _child([*numpy_host, "ingest", card, "-o", os.path.join(tmp, "outn"), "--no-plots"],
                   "--no-plots, RK4_ENGINE numpy")
        _figures(card)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--flights", type=int, default=12, help="synthetic flights (default 12)")
    ap.add_argument("--repeats", type=int, default=3, help="rk4 timing repeats (best of)")
    ap.add_argument("--only", choices=("rk4", "flights", "card"), help="one part only")
    ap.add_argument("--card", action="store_true", help="also the 100-flight card's ingest")
    ap.add_argument("--card-file", help="ingest this card instead of synthesising one")
    ap.add_argument("--card-numpy", action="store_true",
                    help="with --card: also the --no-plots ingest with the numpy engine")
    a = ap.parse_args()
    print(f"host.sim._crigid built: {fixed_rk4._crigid is not None}; {os.cpu_count()} CPUs")
    if a.only in (None, "rk4"):
        part_rk4(a.repeats)
    if a.only in (None, "flights"):
        part_flights(a.flights)
    if a.card or a.only == "card":
        part_card(a.card_file, a.card_numpy)
    return 0


if __name__ == "__main__":
    sys.exit(main())
