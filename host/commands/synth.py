"""`host synth`: write a synthetic recorder card and its truth file.

Argument parsing, one call of ``host.synth`` and the truth's summary. Every
number is checked against the range the recorder and a thrown disc can have
(the sampler's 10-400 Hz, |spin| <= 150 rad/s, ...) before anything is
generated. Throws are numbered from 1, as ``host ingest`` numbers flights.
Longer than the ~150-line guide for command modules: 22 options, each with
its range check and help text.
"""

from __future__ import annotations

import argparse
import json
from dataclasses import replace

from host.atomic import OutputError, check_file_target
from host.commands._common import bounded, error, finite, int_range, vector

NAME = "synth"
HELP = "write a synthetic session card (catch-throw-hold) and CARD's .truth.json"


#: the recorder's sampler rates (the firmware's ``rate`` command: 10-400 Hz)
RATE_HZ = (10.0, 400.0)
#: |spin| a disc thrown by hand can have, rad/s (~1400 rpm; records are near 1300)
MAX_SPIN_RAD_S = 150.0
#: throws in one session: 10 000 is about 36 hours of throwing (the generator streams
#: the session, so its memory does not grow with it; the card is ~30 kB a throw at 40 Hz)
MAX_THROWS = 10_000
#: the sensor lies on the disc (radius ~0.14 m): offsets within +-0.2 m
MAX_OFFSET_M = 0.2


def _pair(text: str) -> tuple[float, float]:
    try:
        a, b = (finite(v) for v in text.split(","))
    except (ValueError, argparse.ArgumentTypeError):
        raise argparse.ArgumentTypeError(f"expected A,B (two numbers), got {text!r}") from None
    if not 0 <= a <= b <= MAX_SPIN_RAD_S:
        raise argparse.ArgumentTypeError(
            f"expected 0 <= A <= B <= {MAX_SPIN_RAD_S:g} rad/s, got {text!r}")
    return a, b


EXAMPLES = ("host synth -o session.txt                   # the 12-throw mix, 40 Hz",
            "host synth -o fast.txt --rate 400 --kinds backhand_long,forehand --seed 7",
            "host ingest session.txt                     # and compare with session.truth.json")


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("-o", "--output", required=True, metavar="CARD",
                   help="card file to write; the truth goes to CARD without .txt + .truth.json")
    p.add_argument("--seed", type=int_range(0, 2**32 - 1), default=1,
                   help="random seed, 0 to 2^32-1 (default 1)")
    p.add_argument("--throws", type=int_range(0, MAX_THROWS), default=None, metavar="N",
                   help=f"number of throws, 0-{MAX_THROWS} (default: the 12-throw example mix)")
    p.add_argument("--kinds", default=None, metavar="K,K,...",
                   help="throw kinds in order: backhand_long, backhand_short, forehand, hammer, "
                        "slow (overrides --throws)")
    p.add_argument("--rate", type=bounded(*RATE_HZ, "Hz"), default=40.0, metavar="HZ",
                   help="sampler rate, 10-400 Hz as the recorder (default 40)")
    p.add_argument("--jitter-ms", type=bounded(0, 2, "ms"), default=0.3, metavar="X",
                   help="timestamp jitter, standard deviation in ms, 0-2 (default 0.3)")
    p.add_argument("--rate-error", type=bounded(-0.2, 0.2), default=0.0, metavar="F",
                   help="fractional sampler rate error, -0.2 to 0.2, e.g. 0.06 for the seed's "
                        "23.5 ms")
    p.add_argument("--drop-per-min", type=bounded(0, 600), default=0.5, metavar="X",
                   help="dropped-sample events per minute, 0-600 (default 0.5)")
    p.add_argument("--noise-scale", type=bounded(0, 100), default=1.0, metavar="K",
                   help="multiply every sensor noise and bias by K, 0-100 (default 1)")
    p.add_argument("--spin-range", type=_pair, default=None, metavar="A,B",
                   help="|spin| in rad/s drawn uniformly from [A, B] for every throw "
                        f"(0 <= A <= B <= {MAX_SPIN_RAD_S:g})")
    p.add_argument("--speed-scale", type=bounded(0, 2.5, lo_open=True), default=1.0, metavar="K",
                   help="multiply every release speed by K, 0 < K <= 2.5 (the mix's fastest "
                        "throw is 23 m/s)")
    p.add_argument("--hand", choices=("right", "left"), default="right",
                   help="the thrower's hand (left mirrors spin and roll)")
    p.add_argument("--disc", default=None, metavar="NAME|FILE.json",
                   help="the flights' disc: from the library (default ultrastar-potts-crowther, "
                        "the wind-tunnel tables, as host simulate; ultrastar-hummel: Hummel's "
                        "flight-estimated laws) or a disc file")
    p.add_argument("--writer", choices=("auto", "native", "python"), default="auto",
                   help="card writer: the native recorder (auto falls back to Python)")
    p.add_argument("--no-mag", action="store_true", help="record without the magnetometer")
    p.add_argument("--no-power-cut", action="store_true",
                   help="end the card cleanly instead of with a power cut")
    p.add_argument("--mount", default="+x,+y,+z", metavar="X,Y,Z",
                   help="sensor axes along disc x, y, z (default +x,+y,+z), e.g. -x,-y,+z")
    p.add_argument("--offset", type=vector(3, "X,Y,Z", "three", limit=MAX_OFFSET_M, unit="m"),
                   default=None, metavar="X,Y,Z",
                   help="sensor position from the disc centre, m, each within +-0.2 "
                        "(default 0.015,0.006,-0.018)")
    p.add_argument("--field-ut", type=bounded(0, 100, "uT"), default=50.0, metavar="UT",
                   help="Earth's field strength in microtesla, 0-100 (default 50)")
    p.add_argument("--inclination", type=bounded(-90, 90, "deg"), default=60.0, metavar="DEG",
                   help="field inclination below horizontal in degrees, -90 to 90 (default 60)")
    p.add_argument("--json", action="store_true", help="print a JSON summary")


def run(args: argparse.Namespace) -> int:
    from host.sim.discs import DEFAULT_DISC, DiscFileError, load_disc
    from host.synth import SensorModel, SynthConfig, synthesize_card
    from host.synth.output import WriterError
    from host.synth.sensor import mount_matrix
    from host.synth.session import KINDS

    try:    # before anything is generated: a device or a directory is never written
        check_file_target(args.output)
    except OutputError as exc:
        return error(NAME, str(exc), 1)
    mount = tuple(s.strip() for s in args.mount.split(","))
    try:
        if len(mount) != 3:
            raise ValueError(f"--mount needs three axes, got {args.mount!r}")
        mount_matrix(mount)
    except ValueError as exc:
        return error(NAME, str(exc))
    kinds = None
    if args.kinds:
        kinds = tuple(k.strip() for k in args.kinds.split(",") if k.strip())
        bad = [k for k in kinds if k not in KINDS]
        if bad or not kinds:
            return error(NAME, f"unknown throw kind(s) {', '.join(bad) or '(none)'}; "
                               f"choose from {', '.join(KINDS)}")
    disc = DEFAULT_DISC if args.disc is None else args.disc
    try:
        load_disc(disc)
    except DiscFileError as exc:
        return error(NAME, str(exc), 1)
    sensor = SensorModel(mag_present=not args.no_mag, noise_scale=args.noise_scale,
                         mount_axes=mount, field_uT=args.field_ut,
                         field_inclination_deg=args.inclination)
    if args.offset is not None:
        sensor = replace(sensor, offset_m=args.offset)
    cfg = SynthConfig(seed=args.seed, n_throws=args.throws, kinds=kinds, rate_hz=args.rate,
                      jitter_ms=args.jitter_ms, rate_error=args.rate_error,
                      drop_per_min=args.drop_per_min, spin_range=args.spin_range,
                      speed_scale=args.speed_scale, hand=args.hand,
                      power_cut=not args.no_power_cut, sensor=sensor, disc=disc)
    try:
        result = synthesize_card(cfg, args.output, writer=args.writer)
    except WriterError as exc:
        return error(NAME, str(exc), 1)
    except OSError as exc:
        return error(NAME, f"cannot write {args.output}: {exc.strerror or exc}", 1)
    flights = result.truth["flights"]
    info = {"card": result.card, "truth": result.truth_path, "writer": result.writer}
    if args.json:
        print(json.dumps({**info, "disc": result.truth["disc"], "flights": len(flights),
                          "ticks": result.truth["session"]["ticks"],
                          "lost": len(result.truth["session"]["lost_seq"]),
                          "power_cut_at_us": result.power_cut_at_us}))
        return 0
    print(f"wrote {info['card']} ({info['writer']} writer, disc {result.truth['disc']}) and "
          f"{info['truth']}")
    print(f"{'#':>2} {'kind':<15} {'release':>9} {'dur':>6} {'spin':>10} {'wobble':>7} sat")
    print(f"{'':>2} {'':<15} {'s':>9} {'s':>6} {'rad/s':>10} {'rad/s':>7}")
    for f in flights:
        print(f"{f['index']:>2} {f['kind']:<15} {f['release_t_s']:>9.3f} {f['duration_s']:>6.2f} "
              f"{f['spin_release_rad_s']:>10.2f} {f['wobble_release_rad_s']:>7.2f} "
              f"{'yes' if f['saturated'] else 'no'}")
    print("release: s since power-up (the card's clock); spin: disc frame at release, + = "
          "counter-clockwise\nseen from above; wobble: |wxy| at release; sat: gz beyond the "
          "gyro's range; truth in the .truth.json")
    return 0
