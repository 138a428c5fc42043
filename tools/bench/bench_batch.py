"""Batch throughput (trajectories per second) and its agreement with single runs.

A fixed random set of releases (speed 8-25 m/s, launch -5..30 deg, pitch
-10..40 deg, roll +-40 deg, spin +-100 rad/s, wobble +-5 rad/s, heading
+-90 deg) goes through host.sim.batch.simulate_batch (default step control,
tol 1e-6) for each disc, each N, each number of worker processes and each
engine (--engine: the compiled "c" and "numpy", side by side), every
case in a fresh child process (warm-up, then best of --repeats); wall time and
CPU time (the child's own plus its workers') are printed side by side, and the
load average before and after. Issue 18 row 5: >= 10 000 traj/s for N = 2000
on 2 cores.

  --baseline REV   the same cases with the host package of git revision REV
                   (extracted to a temporary directory), interleaved with the
                   current code case by case, and the speed-up per case;
  --agree N        N releases (another seed) through the batch and through
                   single-trajectory runs (host.sim.simulate_rigid, defaults):
                   the largest differences in distance, flight time and
                   maximum height, and how many throws differ by more than
                   1 cm in distance (with --baseline also against the old batch);
  --floor          the batch's slowest throw alone: its sweeps and CPU time per
                   sweep, the cost no split over processes removes (a bound);
  --settings       the older table: tol 1e-5 / 1e-6 and fixed steps against
                   rtol 1e-10 single references (--refs of them).

    python tools/bench/bench_batch.py [--n 2000,5000] [--workers 1,2] [--engine c,numpy]
        [--disc ultrastar-potts-crowther,ultrastar-hummel] [--repeats 3]
        [--baseline REV] [--agree 2000] [--settings --refs 200]
"""

from __future__ import annotations

import argparse
import io
import json
import math
import os
import subprocess
import sys
import tarfile
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[2]
DISCS = "ultrastar-potts-crowther,ultrastar-hummel"

# the releases, shared by this script and its children (keep in step with _releases)
_RELEASES = '''
import math
import numpy as np
def releases(n, seed=2026):
    D = math.radians
    rng = np.random.default_rng(seed)
    return [ReleaseState(speed_mps=rng.uniform(8, 25), launch_angle_rad=D(rng.uniform(-5, 30)),
                         pitch_rad=D(rng.uniform(-10, 40)), roll_rad=D(rng.uniform(-40, 40)),
                         spin_rad_s=rng.uniform(-100, 100), heading_rad=D(rng.uniform(-90, 90)),
                         wobble_rad_s=tuple(rng.uniform(-5, 5, 2)))
            for _ in range(n)]
'''

_CHILD = '''
import json, resource, sys, time
sys.path.insert(0, {root!r})
from host.sim.types import ReleaseState
from host.sim.batch import release_arrays, simulate_batch
''' + _RELEASES + '''
disc, n, workers, repeats = {disc!r}, {n}, {workers}, {repeats}
seed, dump, tol, engine = {seed}, {dump!r}, {tol!r}, {engine!r}
kw = {{}} if engine is None else dict(engine=engine)     # a baseline may have no engines
cols = release_arrays(releases(n, seed))
simulate_batch({{k: v[:20] for k, v in cols.items()}}, disc=disc, tol=tol, **kw)  # warm up
def cpu():
    s, c = resource.getrusage(resource.RUSAGE_SELF), resource.getrusage(resource.RUSAGE_CHILDREN)
    return s.ru_utime + s.ru_stime + c.ru_utime + c.ru_stime
wall = cpu_s = float("inf")
for _ in range(repeats):
    c0, t0 = cpu(), time.perf_counter()
    r = simulate_batch(cols, disc=disc, workers=workers, tol=tol, **kw)
    wall = min(wall, time.perf_counter() - t0)
    cpu_s = min(cpu_s, cpu() - c0)
if dump:
    import numpy as np
    np.savez(dump, **{{k: getattr(r, k) for k in ("distance_m", "flight_time_s", "max_height_m",
                                                 "landing_x_m", "landing_y_m", "landed")}})
print(json.dumps(dict(wall=wall, cpu=cpu_s, sweeps=r.n_steps,
                      mean_flight_s=float(r.flight_time_s.mean()))))
'''


def _load() -> str:
    return "/".join(f"{x:.1f}" for x in os.getloadavg())


def releases(n: int, seed: int = 2026):
    """The benchmark's releases (the same code the children run)."""
    from host.sim.types import ReleaseState
    ns: dict = {"ReleaseState": ReleaseState}
    exec(_RELEASES, ns)
    return ns["releases"](n, seed)


def run_child(root: str, disc: str, n: int, workers: int, repeats: int, seed: int = 2026,
              dump: str = "", tol: float = 1e-6, engine: str | None = None) -> dict:
    code = _CHILD.format(root=root, disc=disc, n=n, workers=workers, repeats=repeats,
                         seed=seed, dump=dump, tol=tol, engine=engine)
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         check=False, cwd=root)
    if out.returncode != 0:
        raise SystemExit(f"child failed ({root}, {disc}, N={n}, workers={workers}, "
                         f"engine={engine}):\n"
                         f"{out.stderr.strip()}")
    return json.loads(out.stdout.strip().splitlines()[-1])


def extract(rev: str, where: Path) -> str:
    """The host package of git revision rev, extracted under where; its root."""
    old = subprocess.run(["git", "archive", "--format=tar", rev, "host"], cwd=ROOT,
                         capture_output=True, check=False)
    if old.returncode != 0:
        raise SystemExit(f"--baseline {rev}: {old.stderr.decode().strip()}")
    with tarfile.open(fileobj=io.BytesIO(old.stdout)) as tar:
        if hasattr(tarfile, "data_filter"):
            tar.extractall(where, filter="data")
        else:
            tar.extractall(where)             # our own repository's files
    return str(where)


def throughput(args, base_root: str | None) -> None:
    print(f"throughput (tol {args.tol:g}): best of {args.repeats} per case, each case a fresh "
          f"process; CPU = the process and its workers")
    head = f"{'disc':25s} {'N':>5s} {'proc':>4s} {'code':8s} {'traj/s wall':>11s} " \
           f"{'traj/s CPU':>10s} {'wall s':>7s} {'CPU s':>6s} {'sweeps':>6s}"
    print(head)
    engines = args.engine.split(",")
    for disc in args.disc.split(","):
        for n in (int(v) for v in args.n.split(",")):
            for workers in (int(v) for v in args.workers.split(",")):
                sides: list[tuple[str, str, str | None]] = [
                    (e, str(ROOT), e) for e in engines]
                if base_root:
                    sides.append(("baseline", base_root, None))
                res = {}
                for label, root, engine in sides:
                    r = run_child(root, disc, n, workers, args.repeats, tol=args.tol,
                                  engine=engine)
                    res[label] = r
                    print(f"{disc:25s} {n:5d} {workers:4d} {label:8s} {n / r['wall']:11.0f} "
                          f"{n / r['cpu']:10.0f} {r['wall']:7.3f} {r['cpu']:6.3f} "
                          f"{r['sweeps']:6d}", flush=True)
                pairs = [("numpy", "c")] if {"c", "numpy"} <= set(res) else []
                if base_root:
                    pairs += [("baseline", e) for e in engines]
                for slow, fast in pairs:
                    b, c = res[slow], res[fast]
                    print(f"{'':25s} {'':5s} {'':4s} {fast} over {slow}: wall "
                          f"{b['wall'] / c['wall']:.2f}x, CPU {b['cpu'] / c['cpu']:.2f}x   "
                          f"(load {_load()})", flush=True)


def agreement(args, base_root: str | None, tmp: Path) -> None:
    from host.sim.rigid import simulate_rigid

    n = args.agree
    rels = releases(n, seed=7)
    print(f"agreement: {n} releases (seed 7) through the batch (tol {args.tol:g}) and single runs "
          f"(simulate_rigid defaults: dopri5, rtol 1e-6)")
    keys = ("distance_m", "flight_time_s", "max_height_m")
    for disc in args.disc.split(","):
        t0 = time.process_time()
        single = np.array([[s[k] for k in keys] for s in
                           (simulate_rigid(r, disc=disc).summary() for r in rels)])
        t_single = time.process_time() - t0
        out = {}
        engines = args.engine.split(",")
        sides: list[tuple[str, str, str | None]] = [(e, str(ROOT), e) for e in engines]
        if base_root:
            sides.append(("baseline", base_root, None))
        for label, root, engine in sides:
            dump = str(tmp / f"{label}-{disc}.npz")
            run_child(root, disc, n, 1, 1, seed=7, dump=dump, tol=args.tol, engine=engine)
            z = np.load(dump)
            out[label] = np.stack([z[k] for k in keys], axis=1)
            if not z["landed"].all():
                print(f"  {disc} {label}: {int((~z['landed']).sum())} throws did not land")
        for e in engines:
            d = np.abs(out[e] - single)
            print(f"{disc}: batch ({e}) - single: distance max {d[:, 0].max() * 100:.4f} cm "
                  f"(p99 {np.percentile(d[:, 0], 99) * 100:.4f}), flight time max "
                  f"{d[:, 1].max() * 1e3:.4f} ms, max height max {d[:, 2].max() * 100:.4f} cm; "
                  f"{int((d[:, 0] > 0.01).sum())} of {n} beyond 1 cm in distance "
                  f"(single runs {t_single:.1f} s CPU)")
        pairs = [("c", "numpy")] if {"c", "numpy"} <= set(out) else []
        pairs += [(e, "baseline") for e in engines if base_root]
        for a, b in pairs:
            e = np.abs(out[a] - out[b])
            print(f"{disc}: batch {a} - batch {b}: distance max {e[:, 0].max():.3g} m, "
                  f"flight time max {e[:, 1].max():.3g} s, max height max {e[:, 2].max():.3g} m; "
                  f"bit-identical throws {int(np.all(e == 0, axis=1).sum())} of {n}")


def floor(args) -> None:
    """The per-sweep cost that no split removes: the batch's slowest throws alone."""
    sys.path.insert(0, str(ROOT))
    from host.sim.batch import release_arrays, simulate_batch

    n = int(args.n.split(",")[0])
    cols = release_arrays(releases(n))
    for disc, engine in ((d, e) for d in args.disc.split(",") for e in args.engine.split(",")):
        full = simulate_batch(cols, disc=disc, engine=engine)
        slow = np.argsort(full.flight_time_s)[-8:]
        best = None
        for i in slow:
            one = {k: v[i:i + 1] for k, v in cols.items()}
            simulate_batch(one, disc=disc, engine=engine)
            cpu = math.inf
            for _ in range(args.repeats):
                c0 = time.process_time()
                r = simulate_batch(one, disc=disc, engine=engine)
                cpu = min(cpu, time.process_time() - c0)
            if best is None or r.n_steps > best[0]:
                best = (r.n_steps, cpu)
        sweeps, cpu = best
        print(f"{disc} ({engine}): N = {n} takes {full.n_steps} sweeps; its slowest throw alone "
              f"{sweeps} sweeps in {cpu:.4g} s CPU = {cpu / sweeps * 1e6:.3g} us per sweep at "
              f"width 1, so N = {n} on any number of processes needs >= {cpu:.4g} s: "
              f"<= {n / cpu:.0f} traj/s (load {_load()})")


def settings(args) -> None:
    """The older table: settings of the step control against tight single references."""
    sys.path.insert(0, str(ROOT))
    from host.sim.batch import release_arrays, simulate_batch
    from host.sim.rigid import simulate_rigid

    n = int(args.n.split(",")[0])
    disc = args.disc.split(",")[0]
    rels = releases(n)
    cols = release_arrays(rels)
    pick = np.random.default_rng(1).choice(n, size=min(args.refs, n), replace=False)
    ref = np.array([simulate_rigid(rels[i], disc=disc, rtol=1e-10,
                                   atol=1e-12).summary()["distance_m"] for i in pick])
    simulate_batch({k: v[:10] for k, v in cols.items()}, disc=disc)
    for label, kw in [("step control tol 1e-5", dict(tol=1e-5)),
                      ("step control tol 1e-6 (default)", dict(tol=1e-6)),
                      ("fixed dt 0.01 s", dict(tol=None, dt_s=0.01)),
                      ("fixed dt 0.005 s", dict(tol=None, dt_s=0.005))]:
        best = cbest = math.inf
        for _ in range(args.repeats):
            c0, t0 = time.process_time(), time.perf_counter()
            res = simulate_batch(cols, disc=disc, **kw)
            best = min(best, time.perf_counter() - t0)
            cbest = min(cbest, time.process_time() - c0)
        err = np.abs(res.distance_m[pick] - ref)
        print(f"{disc} {label:33s} {n / best:7.0f} traj/s wall {n / cbest:7.0f} CPU "
              f"({res.n_steps} sweeps)  distance error max {err.max() * 100:.3f} cm, p99 "
              f"{np.percentile(err, 99) * 100:.3f} cm against {len(pick)} rtol 1e-10 runs")


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n", default="2000,5000", help="batch sizes (comma separated)")
    ap.add_argument("--workers", default="1,2", help="processes (comma separated)")
    ap.add_argument("--disc", default=DISCS, help=f"discs (comma separated; default {DISCS})")
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--tol", type=float, default=1e-6,
                    help="the batch's step-control tolerance (default 1e-6, simulate_batch's)")
    ap.add_argument("--engine", default="c,numpy",
                    help="simulate_batch engines (comma separated; default c,numpy)")
    ap.add_argument("--baseline", metavar="REV", help="also run the host package of git REV")
    ap.add_argument("--agree", type=int, default=0, metavar="N",
                    help="compare N releases with single runs (and the baseline)")
    ap.add_argument("--no-throughput", action="store_true", help="skip the throughput table")
    ap.add_argument("--settings", action="store_true",
                    help="step-control settings against rtol 1e-10 references")
    ap.add_argument("--refs", type=int, default=200)
    ap.add_argument("--floor", action="store_true",
                    help="the per-sweep cost of the slowest throw alone (a bound on traj/s)")
    args = ap.parse_args(argv)
    print(f"load average {_load()} (2 cores); {time.strftime('%H:%M:%S UTC', time.gmtime())}")
    with tempfile.TemporaryDirectory() as td:
        tmp = Path(td)
        base_root = extract(args.baseline, tmp / "baseline") if args.baseline else None
        if args.baseline:
            print(f"baseline: host package of {args.baseline}")
        if not args.no_throughput:
            throughput(args, base_root)
        if args.agree:
            agreement(args, base_root, tmp)
        if args.floor:
            floor(args)
        if args.settings:
            settings(args)
    print(f"load average {_load()} at the end")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
