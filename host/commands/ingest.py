"""``host ingest CARD...``: every flight of a card (or CSV log) with its spin, wobble and release.

Argument parsing and one call of ``host.ingest.ingest`` (``ingest_files`` for
several files; ``--jobs``: ``host.ingest_jobs``); what is printed and
written is ``host.report`` (terminal, output, plots).

Over the ~150-line guide for command modules (214 lines) because ingest has the
most options of any command (card, CSV import, spin, release, simulation and
reconstruction groups) and checks their ranges and combinations before the card
is read; the parsing is all that is here.
"""

from __future__ import annotations

import argparse
import math
import sys

from host.atomic import OutputError, check_dir_target
from host.card.csvoptions import csv_help_text
from host.commands._common import bounded, error, finite, int_range, key_value
from host.flight.spin import DEFAULT_INERTIA_RATIO, DEFAULT_INERTIA_RATIO_SIGMA
from host.ingest import (
    IngestError,
    IngestOptions,
    csv_options_from_strings,
    document,
    ingest,
    ingest_files,
    simulate_flight,
)
from host.jsonout import json_stdout_guard
from host.report.output import write_outputs
from host.report.terminal import (
    print_issues,
    print_json,
    print_table,
    progress_printer,
    recon_progress,
)

NAME = "ingest"
HELP = "read a card (or CSV log), split it into flights, estimate spin, wobble and release states"

MODELS = ("seed2d", "seed3d", "rigid")
#: the fastest release --speed taken, m/s (the distance records are thrown at ~40)
MAX_SPEED_MPS = 60.0

EXAMPLES = ("host ingest examples/card.txt                 # the table of flights",
            "host ingest examples/card.txt -o out          # and flights.csv/json, samples, plots",
            "host ingest examples/card.txt --json          # one JSON document on stdout",
            "host ingest examples/flatball-001-rb-excerpt.csv --csv-format flatball --rate 81.5",
            "host ingest examples/card.txt --speed 20 --launch-angle 6 --pitch 15"
            "   # + simulated time")


def _ratio(s: str) -> float:
    v = finite(s)
    if not 1.0 < v <= 3.0:
        raise argparse.ArgumentTypeError(f"inertia ratio I3/I1 must be in (1, 3], got {s!r}")
    return v


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("card", metavar="CARD", nargs="+",
                   help="card file (LOGnnnnn.TXT) or CSV log; several: one table, flights "
                        "numbered over all")
    p.add_argument("--jobs", metavar="N", type=int_range(0, 512), default=1,
                   help="read files and measure flights in N processes (0: one per CPU; "
                        "default 1); the results are the same")
    p.add_argument("-o", "--outdir", metavar="OUTDIR",
                   help="write flights.csv, flights.json, per-flight samples and plots here")
    p.add_argument("--json", action="store_true",
                   help="print one JSON document instead of the table")
    p.add_argument("--csv", dest="force_csv", action="store_true",
                   help="read CARD as a CSV log even if it looks like a card")
    p.add_argument("--csv-format", metavar="PRESET",
                   help="CSV preset (e.g. flatball); implies --csv")
    p.add_argument("--csv-option", metavar="KEY=VALUE", type=key_value, action="append",
                   default=[], help="CSV import option (repeatable), passed to host.csvimport")
    p.epilog = f"{csv_help_text()}\n\n{p.epilog or ''}"   # presets, keys, defaults
    p.add_argument("--rate", metavar="HZ", type=bounded(0, 10000, "Hz", lo_open=True),
                   help="sample rate of a CSV without a time column (Hz, up to 10000)")
    p.add_argument("--mount", metavar="X,Y,Z",
                   help="sensor axes along the disc's x, y, z, e.g. +x,-y,-z (overrides #mount)")
    p.add_argument("--hand", choices=("right", "left"), default="right",
                   help="throwing hand, for backhand/forehand (default right)")
    p.add_argument("--inertia-ratio", metavar="R", type=_ratio, default=DEFAULT_INERTIA_RATIO,
                   help=f"I3/I1 of the disc for the gyro-phase estimator (default "
                        f"{DEFAULT_INERTIA_RATIO}, Ultra-Star; 2.0 = uniform thin disc)")
    p.add_argument("--inertia-ratio-sigma", metavar="S", type=bounded(0, 1),
                   default=DEFAULT_INERTIA_RATIO_SIGMA,
                   help=f"1-sigma uncertainty of R, 0-1 (default {DEFAULT_INERTIA_RATIO_SIGMA})")
    p.add_argument("--threshold-dps", metavar="X", type=bounded(0, 4000, "deg/s", lo_open=True),
                   help="|gz| threshold (deg/s, up to 4000) for flights that do not saturate "
                        "the gyro")
    g = p.add_argument_group("simulation of each flight with its measured spin")
    g.add_argument("--speed", metavar="M_S", type=bounded(0, MAX_SPEED_MPS, "m/s", lo_open=True),
                   help=f"release speed, m/s (up to {MAX_SPEED_MPS:g})")
    g.add_argument("--launch-angle", metavar="DEG", type=bounded(-90, 90, "deg"),
                   help="velocity above horizontal, degrees (-90 to 90)")
    g.add_argument("--pitch", metavar="DEG", type=bounded(-90, 90, "deg"),
                   help="disc inclination above horizontal, degrees (-90 to 90)")
    g.add_argument("--roll", metavar="DEG", type=bounded(-180, 180, "deg"),
                   help="right edge down +, degrees (-180 to 180)")
    g.add_argument("--model", choices=MODELS, help="simulation model (default rigid)")
    g.add_argument("--no-reconstruct", dest="reconstruct", action="store_false",
                   help="do not fit each upright flight's release state (speed, launch, "
                        "pitch, roll, spin) to its IMU data (by default it is fitted and, "
                        "without --speed, simulated; docs/ingest.md)")
    g.add_argument("--reconstruct", dest="reconstruct", action="store_true",
                   help="the default; accepted for one release")
    p.set_defaults(reconstruct=True, _preload=preload)
    g.add_argument("--disc", metavar="NAME", default=None,
                   help="disc of the reconstruction (a host/sim/discs name or a JSON file; "
                        "default: the simulator's default disc)")
    p.add_argument("--no-plots", action="store_true", help="do not write PNG plots")
    p.add_argument("--trust-gyro-rate", action="store_true",
                   help="where an unclipped gz shows the sample rate differs from the time "
                        "stamps' by more than 1 %%, rescale the time-based spins to it")


def _options(args: argparse.Namespace) -> IngestOptions:
    """IngestOptions from the arguments; ValueError (the usage message) for a combination
    argparse does not check."""
    sim_given = [o for o, v in (("--launch-angle", args.launch_angle), ("--pitch", args.pitch),
                                ("--roll", args.roll), ("--model", args.model)) if v is not None]
    if args.speed is None and sim_given:
        raise ValueError(f"{', '.join(sim_given)} need --speed")
    if args.speed is not None and (args.launch_angle is None or args.pitch is None):
        raise ValueError("--speed needs --launch-angle and --pitch")
    if args.disc is not None:
        from host.flight.reconstruct_ingest import check_disc
        check_disc(args.disc, args.reconstruct)
    csv_opts = csv_options_from_strings(dict(args.csv_option))
    if args.csv_format is not None:
        from host.csvimport import PRESETS
        if args.csv_format not in PRESETS:
            raise ValueError(f"unknown --csv-format {args.csv_format!r}; known: "
                             f"{', '.join(sorted(PRESETS))}")
    if args.mount is not None:
        from host.card import mount_matrix
        try:
            mount_matrix(args.mount)
        except ValueError as exc:
            raise ValueError(f"--mount: {exc}") from None
    return IngestOptions(
        hand=args.hand, inertia_ratio=args.inertia_ratio,
        inertia_ratio_sigma=args.inertia_ratio_sigma,
        threshold_rad_s=None if args.threshold_dps is None else math.radians(args.threshold_dps),
        mount=args.mount, csv=True if (args.force_csv or args.csv_format) else None,
        csv_format=args.csv_format, csv_options=csv_opts, rate_hz=args.rate,
        trust_gyro_rate=args.trust_gyro_rate,
    )


def preload(args: argparse.Namespace) -> None:
    """Import what :func:`run` would import on the way (the reconstruction, the
    plots): ``host.cli.main`` calls it while a Ctrl-C still ends the process at once
    with 130. A SIGINT inside those imports (scipy, matplotlib) had the command print
    "interrupted" and return 130, and then the interpreter ended by signal 2 (10 of
    12 interrupts 0.3 s after numpy's import, under load); most likely CPython's exit
    by SIGINT after a KeyboardInterrupt escaped code an extension ran at top level."""
    import importlib

    if args.reconstruct:
        importlib.import_module("host.flight.reconstruct_ingest")
    if args.outdir and not args.no_plots:
        importlib.import_module("host.report.plots")


@json_stdout_guard          # --json: stdout is the JSON document and nothing else
def run(args: argparse.Namespace) -> int:
    try:
        opts = _options(args)
    except ValueError as exc:
        return error(NAME, str(exc))
    if args.outdir:
        try:
            check_dir_target(args.outdir)
        except OutputError as exc:
            return error(NAME, str(exc), 1)
    progress = progress_printer(args.card, quiet=bool(getattr(args, "quiet", False)))
    jobs = args.jobs
    if jobs == 0:
        from host.ingest_jobs import cpu_jobs
        jobs = cpu_jobs()
    try:
        res = (ingest(args.card[0], opts, progress=progress, jobs=jobs) if len(args.card) == 1
               else ingest_files(args.card, opts, progress=progress, jobs=jobs))
    except IngestError as exc:
        return error(NAME, str(exc), 1)
    print_issues(res.issues)
    for summ in res.summary.get("files", [res.summary]):
        for rc in summ.get("rate_check", []):
            if rc["mismatch"]:
                print(f"{summ['source']}: warning: {rc['message']}", file=sys.stderr)
    sims = None
    if args.speed is not None:
        sims = [simulate_flight(mf, args.speed, math.radians(args.launch_angle),
                                math.radians(args.pitch), math.radians(args.roll or 0.0),
                                args.model or "rigid") for mf in res.flights]
    recon = None
    if args.reconstruct:
        from host.flight.reconstruct_ingest import reconstruct_flights
        recon = reconstruct_flights(res, disc=args.disc,
                                    progress=None if args.json else recon_progress(args.card))
        if sims is None:
            sims = recon.simulations
    doc = document(res, sims)
    if recon is not None:
        recon.merge(doc)
    if args.outdir:
        try:
            written = write_outputs(res, doc, args.outdir, plots=not args.no_plots,
                                    progress=progress,
                                    extra=recon.write_plots if recon and not args.no_plots
                                    else None)
        except OutputError as exc:
            return error(NAME, str(exc), 1)
        except OSError as exc:
            return error(NAME, f"{args.outdir}: cannot write: {exc.strerror or exc}", 1)
        if progress:
            progress(f"wrote {len(written)} files to {args.outdir}")
    if args.json:
        print_json(doc)
    else:
        print_table(res, sims)
    return 0
