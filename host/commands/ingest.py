"""``host ingest CARD``: every flight of a card (or CSV log) with its spin, wobble and release."""

from __future__ import annotations

import argparse
import csv
import json
import math
import os
import sys

import numpy as np

from host.commands._common import finite, positive
from host.ingest import (
    IngestError,
    IngestOptions,
    csv_options_from_strings,
    document,
    flight_row,
    ingest,
    simulate_flight,
)
from host.spin import DEFAULT_INERTIA_RATIO, DEFAULT_INERTIA_RATIO_SIGMA

NAME = "ingest"
HELP = "read a card (or CSV log), split it into flights, estimate spin, wobble and release states"

#: inputs larger than this get progress messages on stderr
PROGRESS_BYTES = 5 << 20
MODELS = ("seed2d", "seed3d", "rigid")


def _ratio(s: str) -> float:
    v = finite(s)
    if not 1.0 < v <= 3.0:
        raise argparse.ArgumentTypeError(f"inertia ratio I3/I1 must be in (1, 3], got {s!r}")
    return v


def _keyval(s: str) -> tuple[str, str]:
    if "=" not in s:
        raise argparse.ArgumentTypeError(f"expected KEY=VALUE, got {s!r}")
    k, v = s.split("=", 1)
    return k.strip(), v.strip()


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("card", metavar="CARD", help="card file (LOGnnnnn.TXT) or CSV log")
    p.add_argument("-o", "--outdir", metavar="OUTDIR",
                   help="write flights.csv, flights.json, per-flight samples and plots here")
    p.add_argument("--json", action="store_true",
                   help="print one JSON document instead of the table")
    p.add_argument("--csv", dest="force_csv", action="store_true",
                   help="read CARD as a CSV log even if it looks like a card")
    p.add_argument("--csv-format", metavar="PRESET",
                   help="CSV preset (e.g. flatball); implies --csv")
    p.add_argument("--csv-option", metavar="KEY=VALUE", type=_keyval, action="append",
                   default=[], help="CSV import option (repeatable), passed to host.csvimport")
    p.add_argument("--rate", metavar="HZ", type=positive,
                   help="sample rate of a CSV without a time column")
    p.add_argument("--mount", metavar="X,Y,Z",
                   help="sensor axes along the disc's x, y, z, e.g. +x,-y,-z (overrides #mount)")
    p.add_argument("--hand", choices=("right", "left"), default="right",
                   help="throwing hand, for backhand/forehand (default right)")
    p.add_argument("--inertia-ratio", metavar="R", type=_ratio, default=DEFAULT_INERTIA_RATIO,
                   help=f"I3/I1 of the disc for the gyro-phase estimator (default "
                        f"{DEFAULT_INERTIA_RATIO}, Ultra-Star; 2.0 = uniform thin disc)")
    p.add_argument("--inertia-ratio-sigma", metavar="S", type=float,
                   default=DEFAULT_INERTIA_RATIO_SIGMA,
                   help=f"1-sigma uncertainty of R (default {DEFAULT_INERTIA_RATIO_SIGMA})")
    p.add_argument("--threshold-dps", metavar="X", type=positive,
                   help="|gz| threshold (deg/s) for flights that do not saturate the gyro")
    g = p.add_argument_group("simulation of each flight with its measured spin")
    g.add_argument("--speed", metavar="M_S", type=positive, help="release speed, m/s")
    g.add_argument("--launch-angle", metavar="DEG", type=finite,
                   help="velocity above horizontal, degrees")
    g.add_argument("--pitch", metavar="DEG", type=finite,
                   help="disc inclination above horizontal, degrees")
    g.add_argument("--roll", metavar="DEG", type=finite, help="right edge down +, degrees")
    g.add_argument("--model", choices=MODELS, help="simulation model (default rigid)")
    p.add_argument("--no-plots", action="store_true", help="do not write PNG plots")


def _usage(msg: str) -> int:
    print(f"host ingest: error: {msg}", file=sys.stderr)
    return 2


def run(args: argparse.Namespace) -> int:
    sim_given = [o for o, v in (("--launch-angle", args.launch_angle), ("--pitch", args.pitch),
                                ("--roll", args.roll), ("--model", args.model)) if v is not None]
    if args.speed is None and sim_given:
        return _usage(f"{', '.join(sim_given)} need --speed")
    if args.speed is not None and (args.launch_angle is None or args.pitch is None):
        return _usage("--speed needs --launch-angle and --pitch")
    if not (math.isfinite(args.inertia_ratio_sigma) and args.inertia_ratio_sigma >= 0):
        return _usage("--inertia-ratio-sigma must be >= 0")
    try:
        csv_opts = csv_options_from_strings(dict(args.csv_option))
    except ValueError as exc:
        return _usage(str(exc))
    if args.csv_format is not None:
        from host.csvimport import PRESETS
        if args.csv_format not in PRESETS:
            return _usage(f"unknown --csv-format {args.csv_format!r}; known: "
                          f"{', '.join(sorted(PRESETS))}")
    if args.mount is not None:
        from host.card import mount_matrix
        try:
            mount_matrix(args.mount)
        except ValueError as exc:
            return _usage(f"--mount: {exc}")
    opts = IngestOptions(
        hand=args.hand, inertia_ratio=args.inertia_ratio,
        inertia_ratio_sigma=args.inertia_ratio_sigma,
        threshold_rad_s=None if args.threshold_dps is None else math.radians(args.threshold_dps),
        mount=args.mount, csv=True if (args.force_csv or args.csv_format) else None,
        csv_format=args.csv_format, csv_options=csv_opts, rate_hz=args.rate,
    )
    try:
        big = os.path.getsize(args.card) > PROGRESS_BYTES
    except OSError:
        big = False
    quiet = bool(getattr(args, "quiet", False))
    progress = ((lambda msg: print(f"ingest: {msg}", file=sys.stderr, flush=True))
                if big and not quiet else None)
    try:
        res = ingest(args.card, opts, progress=progress)
    except IngestError as exc:
        print(f"host ingest: error: {exc}", file=sys.stderr)
        return 1
    for issue in res.issues:
        if issue.severity != "info":
            print(str(issue), file=sys.stderr)
    sims = None
    if args.speed is not None:
        sims = [simulate_flight(mf, args.speed, math.radians(args.launch_angle),
                                math.radians(args.pitch), math.radians(args.roll or 0.0),
                                args.model or "rigid") for mf in res.flights]
    doc = document(res, sims)
    if args.outdir:
        try:
            written = write_outputs(res, doc, args.outdir, plots=not args.no_plots,
                                    progress=progress)
        except OSError as exc:
            print(f"host ingest: error: {args.outdir}: cannot write: {exc.strerror or exc}",
                  file=sys.stderr)
            return 1
        if progress:
            progress(f"wrote {len(written)} files to {args.outdir}")
    if args.json:
        json.dump(doc, sys.stdout, indent=1, allow_nan=False)
        sys.stdout.write("\n")
    else:
        print_table(res, sims)
    return 0


def _num(x, fmt="{:.2f}") -> str:
    return "-" if x is None or (isinstance(x, float) and not math.isfinite(x)) else fmt.format(x)


def print_table(res, sims=None, out=None) -> None:
    out = out or sys.stdout
    s = res.summary
    print(f"{s['source']}: {s['kind']}, {s['sessions']} session(s), {s['samples']} samples, "
          f"median rate {_num(s['median_rate_hz'], '{:.1f}')} Hz, {s['gaps']} gap(s), "
          f"{s['warnings']} warning(s), {s['flights']} flight(s)", file=out)
    if not res.flights:
        print("no flights found", file=out)
        return
    cols = ["#", "sess", "release_s", "dur_s", "sat", "spin_rad_s", "+-", "accel", "gyro_ph",
            "mag_ph", "gz", "wobble", "decay/s", "type", "flag"]
    rows = []
    simd = {d["index"]: d for d in sims or []}
    if sims:
        cols += ["pred_s", "meas_s"]
    for mf in res.flights:
        r = flight_row(mf)
        row = [str(r["index"]), str(r["session"]), _num(r["release_s"], "{:.2f}"),
               _num(r["duration_s"]), "yes" if r["saturated"] else "no",
               _num(r["spin_rad_s"]), _num(r["spin_sigma_rad_s"]),
               _num(r["accel_fit_rad_s"]), _num(r["gyro_phase_rad_s"]),
               _num(r["mag_phase_rad_s"]), _num(r["gyro_z_rad_s"]),
               _num(r["wobble_mean_rad_s"]), _num(r["wobble_decay_1_s"]), r["throw_type"],
               "DISAGREE" if r["disagree"] else ""]
        if sims:
            d = simd.get(r["index"], {})
            row += [_num(d.get("predicted_time_s")), _num(d.get("measured_time_s"))]
        rows.append(row)
    width = [max(len(c), *(len(r[i]) for r in rows)) for i, c in enumerate(cols)]
    print("  ".join(c.rjust(w) for c, w in zip(cols, width, strict=True)), file=out)
    for r in rows:
        print("  ".join(v.rjust(w) for v, w in zip(r, width, strict=True)), file=out)
    print("spin in rad/s, disc frame, + counter-clockwise seen from above; "
          "accel/gyro_ph/mag_ph/gz: the estimators", file=out)


def _sample_table(rec, mf) -> dict:
    fr = mf.release
    s = slice(fr.start, fr.stop)
    t = rec.t_s[s]
    cols = {"t_s": t, "seq": rec.seq[s]}
    for j, a in enumerate("xyz"):
        cols[f"acc_{a}_mps2"] = rec.acc_mps2[s, j]
    for j, a in enumerate("xyz"):
        cols[f"gyro_{a}_rad_s"] = rec.gyro_rad_s[s, j]
    if rec.mag_T is not None:
        for j, a in enumerate("xyz"):
            cols[f"mag_{a}_T"] = rec.mag_T[s, j]
    for j, a in enumerate("xyz"):
        cols[f"acc_{a}_clip"] = rec.acc_clip[s, j].astype(np.int8)
    for j, a in enumerate("xyz"):
        cols[f"gyro_{a}_clip"] = rec.gyro_clip[s, j].astype(np.int8)
    cols["in_fit_window"] = ((t >= fr.window[0]) & (t <= fr.window[1])).astype(np.int8)
    return cols


def write_outputs(res, doc: dict, outdir: str, plots: bool = True, progress=None) -> list[str]:
    """flights.csv, flights.json, flight_NNN.csv|parquet and flight_NNN.png in ``outdir``."""
    import pandas as pd
    os.makedirs(outdir, exist_ok=True)
    written = []
    rows = doc["flights"]
    path = os.path.join(outdir, "flights.csv")
    fields = list(rows[0].keys()) if rows else ["index"]
    with open(path, "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=fields)
        w.writeheader()
        for r in rows:
            w.writerow({k: ("" if v is None else v) for k, v in r.items()})
    written.append(path)
    path = os.path.join(outdir, "flights.json")
    with open(path, "w") as f:
        json.dump(doc, f, indent=1, allow_nan=False)
    written.append(path)
    try:
        import pyarrow  # noqa: F401
        parquet = True
    except ImportError:
        parquet = False
    if plots:
        from host.plots import plot_flight
    for k, mf in enumerate(res.flights):
        rec = res.recordings[mf.recording]
        df = pd.DataFrame(_sample_table(rec, mf))
        stem = os.path.join(outdir, f"flight_{mf.number:03d}")
        if parquet:
            df.to_parquet(stem + ".parquet", index=False)
            written.append(stem + ".parquet")
        else:
            df.to_csv(stem + ".csv", index=False, float_format="%.9g")
            written.append(stem + ".csv")
        if plots:
            written.append(plot_flight(rec, mf.release, stem + ".png",
                                       title=f"flight {mf.number} (session {rec.session})"))
        if progress and (k + 1) % 25 == 0:
            progress(f"wrote {k + 1}/{len(res.flights)} flights")
    return written
