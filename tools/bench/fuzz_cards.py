#!/usr/bin/env python3
"""Fuzz run of the card reader and the ingest pipeline (issue 13, "done when").

A seeded mutator makes cards from pieces of ``examples/card.txt`` (a session's
header and a window of its samples and events, often around a flight) and from
small hand-made cards (two sessions, 6-DOF, odd rates and mounts, events), then
mutates them: number edits (huge, negative, inf, nan, 1e300, 1e-30, empty),
header field edits (values, deleted and duplicated keys), duplicated, removed,
swapped and inserted lines (events of every kind, header lines inside the data),
byte flips, CRLF, NUL runs and truncations. Most mutated lines are
re-checksummed, so they are VALID card lines: the interesting bugs hide behind a
valid checksum.

Each card is read with ``host.card.read_card`` (anything but ``CardError`` is a
failure) and run through ``host ingest CARD --json --no-plots --no-reconstruct``
in-process (the
command's own ``run``: ``host.ingest.ingest``, ``document`` and the JSON
printing under ``host.jsonout``'s guard; anything but ``IngestError``, which the
command turns into exit code 1, is a failure). Under ``--json`` the standard
output must be one JSON document and nothing else: descriptor 1 of the workers is
a file that must stay empty (C code printing there is caught), and what the
command writes to ``sys.stdout`` must parse as JSON.

    python tools/bench/fuzz_cards.py [--cards 100000] [--seed 1] [--jobs 2]
                                     [--save DIR]

Prints the counts, the rate and the machine load; with ``--save`` the first
card of every distinct failure is written there. Exit status 1 if anything
failed.
"""

from __future__ import annotations

import argparse
import contextlib
import io
import json
import os
import random
import sys
import tempfile
import time
import traceback
import warnings
from dataclasses import dataclass, field
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))

from host.card.format import line_checksum  # noqa: E402

EXAMPLE = ROOT / "examples" / "card.txt"

HOSTILE_NUMBERS = ("99999999999999999999", "-99999999999999999999", "9223372036854775808",
                   "-9223372036854775809", "2147483648", "-2147483649", "inf", "-inf", "nan",
                   "1e300", "-1e300", "1e-30", "0", "-0", "-1", "", "1.5", "0x10", "+3",
                   "1e400", "4294967296", "32767", "-32768", "2047", "-2048")
EVENTS = ("!lost,count={n},from_seq={s},reason=overflow", "!lost,count={n},from_seq={s}",
          "!stop,reason=command,samples={n}", "!fault,sensor=gyro,status=nack",
          "!recovered,sensor=gyro", "!reset,reason=watchdog", "!unknown,x={n}", "!lost",
          "!lost,count={n}", "!mag_overflow,count={n}", "!,=", "!stop")
HEADER_EXTRA = ("#DFR,format=1,session={n}", "#DFR,format={n}", "#data", "#rate,nominal_hz={v}",
                "#mount,x=+x,y=-y,z=-z,offset_z_m={v}", "#columns,seq,t_us,ax,ay,az,gx,gy,gz",
                "#columns,seq,t_us", "#scale,gz={v}", "#range,gz={v}:{n}",
                "#sensor,name=gyro,chip=L3GD20H,fs_dps={v}", "#sensor,name=mag,status=absent",
                "#sensor,name=accel,chip=LSM303DLHC,fs_g={v}", "#units,gz=rad/s", "#", "#x=1")


def _body(line: str) -> str:
    return line[:-3] if len(line) >= 3 and line[-3:-2] == "*" else line


def frame(body: str) -> str:
    return f"{body}*{line_checksum(body.encode('latin-1')):02X}"


def _example_sessions() -> tuple[list[str], list[str]]:
    """(header bodies, data bodies: samples and events) of examples/card.txt."""
    bodies = [_body(x) for x in EXAMPLE.read_text().splitlines()]
    i = bodies.index("#data")
    return bodies[:i + 1], [b for b in bodies[i + 1:] if b[:1].isdigit() or b[:1] == "!"]


EX_HEADER, EX_DATA = _example_sessions()


def _hand_made(rnd: random.Random) -> list[str]:
    """A small card of one or two sessions from host.card.writer."""
    import numpy as np

    from host.card import writer as cw
    from host.card.format import SensorConfig
    sessions = []
    rate = rnd.choice((25, 40, 100, 200, 400))
    for k in range(rnd.choice((1, 1, 2))):
        n = rnd.randint(0, 240)
        cfg = SensorConfig(mag_gain_gauss=rnd.choice((1.3, 4.0, None)),
                           gyro_fs_dps=rnd.choice((245, 500, 2000)),
                           accel_fs_g=rnd.choice((2, 4, 8, 16)))
        ncol = 9 if cfg.has_mag else 6
        nr = np.random.default_rng(rnd.getrandbits(32))
        raw = nr.integers(-300, 300, size=(n, ncol))
        if n > 60 and rnd.random() < 0.6:        # a spinning stretch, gz clipped or not
            a = rnd.randint(5, n - 50)
            raw[a:a + 45, 5] = rnd.choice((-32768, 32767, -20000, 9000))
            ph = np.arange(45) * 0.9
            raw[a:a + 45, 0] = (300 * np.cos(ph)).astype(np.int64)
            raw[a:a + 45, 1] = (300 * np.sin(ph)).astype(np.int64)
            raw[a - 3:a, 0] = 1500
        seq = np.arange(n)
        events = ()
        if n > 20 and rnd.random() < 0.4:
            seq[n // 2:] += 3
            events = ((n // 2, "lost", {"count": 3, "from_seq": n // 2, "reason": "card"}),)
        t_us = 1_000_000 * (k + 1) + (10**6 // rate) * np.arange(n)
        sessions.append(cw.CardSession(t_us=t_us, raw=raw, seq=seq, number=k + 1, config=cfg,
                                       nominal_hz=rate, events=events,
                                       mount=rnd.choice((None, {"x": "+x", "y": "-y",
                                                                "z": "-z"}))))
    return [_body(x) for x in cw.card_text(sessions).splitlines()]


def _from_example(rnd: random.Random) -> list[str]:
    """The example session's header and a window of its data (often a flight)."""
    n = rnd.choice((0, 5, 40, 120, 200, 400))
    a = rnd.randint(0, max(len(EX_DATA) - n, 0))
    return [*EX_HEADER, *EX_DATA[a:a + n]]


def _number_edit(rnd: random.Random, body: str) -> str:
    import re
    spans = [m.span() for m in re.finditer(r"-?[0-9][0-9.e+-]*", body)]
    if not spans:
        return body
    a, b = rnd.choice(spans)
    new = rnd.choice(HOSTILE_NUMBERS) if rnd.random() < 0.8 else str(rnd.randint(-10**6,
                                                                                10**6))
    return body[:a] + new + body[b:]


def _field_edit(rnd: random.Random, body: str) -> str:
    parts = body.split(",")
    if len(parts) < 2:
        return body + "," + rnd.choice(("x=1", "=", "fs_dps=inf"))
    k = rnd.randrange(1, len(parts))
    op = rnd.random()
    if op < 0.5 and "=" in parts[k]:
        key = parts[k].split("=", 1)[0]
        parts[k] = f"{key}={rnd.choice((*HOSTILE_NUMBERS, 'absent', '+q', 'x', ''))}"
    elif op < 0.7:
        del parts[k]
    elif op < 0.85:
        parts.insert(k, parts[k])
    else:
        parts[k] = parts[k].replace("=", "", 1)
    return ",".join(parts)


def _extra_line(rnd: random.Random) -> str:
    fmt = rnd.choice(EVENTS + HEADER_EXTRA)
    return fmt.format(n=rnd.choice((1, 2, 3, 0, -1, 10**20, 7)),
                      s=rnd.choice((0, 5, 50, 99999999999999999999, -4, 2**63)),
                      v=rnd.choice(HOSTILE_NUMBERS))


def _line_mutation(rnd: random.Random, bodies: list[str]) -> None:
    """One mutation of the line bodies, in place (the lines get valid checksums)."""
    if not bodies:
        bodies.append(_extra_line(rnd))
        return
    i = rnd.randrange(len(bodies))
    op = rnd.random()
    if op < 0.30:
        bodies[i] = _number_edit(rnd, bodies[i])
    elif op < 0.50:
        hdr = [k for k, b in enumerate(bodies) if b.startswith("#")]
        j = rnd.choice(hdr) if hdr and rnd.random() < 0.8 else i
        bodies[j] = _field_edit(rnd, bodies[j])
    elif op < 0.60:
        bodies[i:i] = [bodies[i]] * rnd.randint(1, 3)
    elif op < 0.70:
        del bodies[i:i + rnd.randint(1, 20)]
    elif op < 0.77:
        j = rnd.randrange(len(bodies))
        bodies[i], bodies[j] = bodies[j], bodies[i]
    elif op < 0.92:
        bodies.insert(i, _extra_line(rnd))
    else:                                  # a header line in the middle of the data
        hdr = [b for b in bodies if b.startswith("#")]
        if hdr:
            bodies.insert(i, rnd.choice(hdr))


def _byte_mutation(rnd: random.Random, data: bytearray) -> None:
    """Damage that the checksums see (or that breaks the lines up)."""
    if not data:
        return
    p = rnd.randrange(len(data))
    op = rnd.random()
    if op < 0.4:
        data[p] = rnd.randrange(256)
    elif op < 0.6:
        del data[p:]
    elif op < 0.75:
        data[p:p] = b"\0" * rnd.randint(1, 600)
    elif op < 0.9:
        data[p:p] = bytes(rnd.randrange(256) for _ in range(rnd.randint(1, 30)))
    else:
        data[:] = data.replace(b"\n", b"\r\n")


def make_card(seed: int, k: int) -> bytes:
    """Mutated card number ``k`` of the run ``seed`` (deterministic)."""
    rnd = random.Random(seed * 1_000_003 + k)
    bodies = _from_example(rnd) if rnd.random() < 0.6 else _hand_made(rnd)
    for _ in range(rnd.choice((1, 1, 2, 3, 5))):
        _line_mutation(rnd, bodies)
    lines = [frame(b) if rnd.random() < 0.97 else b for b in bodies]
    data = bytearray(("\n".join(lines) + ("\n" if rnd.random() < 0.9 else "")).encode(
        "latin-1", errors="replace"))
    if rnd.random() < 0.25:
        for _ in range(rnd.randint(1, 3)):
            _byte_mutation(rnd, data)
    return bytes(data)


FLATBALL = ROOT.parent / "shared" / "data" / "flatball"
CSV_HEADS = ("t,ax,ay,az,gx,gy,gz", "t_ms,ax,ay,az,gx,gy,gz,mx,my,mz",
             "idx,acc-x,acc-y,acc-z,gx,gy,gz,mag-x,mag-y,mag-z", "# time,ax,ay,az,gx,gy,gz",
             "ax,ay,az,gx,gy,gz", "index,ax,ay,az,gyro_x,gyro_y,gyro_z,ax")
#: (arguments of the ingest command) for a CSV log
CSV_ARGS = (("--csv",), ("--csv", "--rate", "50"), ("--csv-format", "flatball"),
            ("--csv", "--csv-option", "gyro_unit=rad/s", "--rate", "100"),
            ("--csv", "--csv-option", "acc_unit=m/s^2", "--csv-option", "time_unit=ms"))


def _csv_base(rnd: random.Random) -> list[str]:
    """Lines of a flatball log window, or of a small hand-made IMU log."""
    logs = sorted(FLATBALL.glob("*.csv")) if FLATBALL.is_dir() else []
    if logs and rnd.random() < 0.5:
        lines = rnd.choice(logs).read_text(errors="replace").splitlines()
        n = rnd.choice((0, 10, 100, 400))
        a = rnd.randint(1, max(len(lines) - n, 1))
        return [lines[0], *lines[a:a + n]]
    head = rnd.choice(CSV_HEADS)
    ncol = head.count(",") + 1
    rows = []
    for k in range(rnd.choice((0, 3, 50, 300))):
        spin = 30.0 if 100 < k < 250 else 0.0
        vals = [k * rnd.choice((0.01, 10, 1)), 0.02, -0.01, 1.0, 0.5, -0.3, spin * 57.3]
        vals += [20.0, -5.0, 40.0, 0.0][:max(ncol - len(vals), 0)]
        rows.append(",".join(f"{v:.6g}" for v in vals[:ncol]))
    return [head, *rows]


def make_csv(seed: int, k: int) -> tuple[bytes, tuple[str, ...]]:
    """Mutated CSV log number ``k`` of the run ``seed`` and the ingest arguments for it."""
    rnd = random.Random(seed * 2_000_003 + k)
    lines = _csv_base(rnd)
    for _ in range(rnd.choice((1, 2, 3, 6))):
        if not lines:
            lines.append(rnd.choice(CSV_HEADS))
        i = rnd.randrange(len(lines))
        op = rnd.random()
        if op < 0.45:
            lines[i] = _number_edit(rnd, lines[i])
        elif op < 0.55:
            parts = lines[i].split(",")
            j = rnd.randrange(len(parts))
            if rnd.random() < 0.5:
                del parts[j]
            else:
                parts.insert(j, rnd.choice(HOSTILE_NUMBERS))
            lines[i] = ",".join(parts)
        elif op < 0.65:
            lines[i:i] = [lines[i]] * rnd.randint(1, 3)
        elif op < 0.75:
            del lines[i:i + rnd.randint(1, 30)]
        elif op < 0.82:
            j = rnd.randrange(len(lines))
            lines[i], lines[j] = lines[j], lines[i]
        elif op < 0.9:                     # a header edit: renamed, duplicated, glued
            parts = lines[0].split(",")
            j = rnd.randrange(len(parts))
            parts[j] = rnd.choice(("gz", "t", "", "idx", "x y", parts[j] + "1.5"))
            lines[0] = ",".join(parts)
        else:
            lines.insert(i, lines[0] + rnd.choice(("", ",5", "1,2,3")))
    data = bytearray(("\n".join(lines) + "\n").encode("utf-8", errors="replace"))
    if rnd.random() < 0.2:
        _byte_mutation(rnd, data)
    return bytes(data), rnd.choice(CSV_ARGS)


@dataclass
class Tally:
    cards: int = 0
    card_errors: int = 0          # read_card: CardError (not a card)
    read_ok: int = 0
    ingest_errors: int = 0        # the command: IngestError (exit 1, one line)
    ingest_ok: int = 0
    flights: int = 0
    failures: int = 0             # any other exception
    stdout_leaks: int = 0         # bytes on descriptor 1, or sys.stdout not JSON
    seconds: float = 0.0
    examples: dict = field(default_factory=dict)   # signature -> (k, traceback tail)

    def add(self, other: Tally) -> None:
        for f in ("cards", "card_errors", "read_ok", "ingest_errors", "ingest_ok", "flights",
                  "failures", "stdout_leaks"):
            setattr(self, f, getattr(self, f) + getattr(other, f))
        for key, v in other.examples.items():
            self.examples.setdefault(key, v)


def _signature(exc: BaseException) -> str:
    tb = traceback.extract_tb(exc.__traceback__)
    where = next((f"{Path(f.filename).name}:{f.lineno}" for f in reversed(tb)
                  if "/host/" in f.filename), "?")
    return f"{type(exc).__name__} at {where}"


_ARGS: dict = {}


def _ingest_args(path: str, extra: tuple[str, ...] = ()):
    """The parsed ``host -q ingest PATH --json --no-plots --no-reconstruct EXTRA`` (parsed
    once). The release reconstruction (on by default since issue 15, about 1 s of CPU
    per flight) is left out: this run covers the reader and the estimators, and at its
    cost 100 000 cards would take days."""
    key = (path, extra)
    if key not in _ARGS:
        from host.cli import build_parser
        _ARGS[key] = build_parser("ingest").parse_args(["-q", "ingest", path, "--json",
                                                         "--no-plots", "--no-reconstruct",
                                                         *extra])
    return _ARGS[key]


def check_card(data: bytes, path: str, fd1_file, csv_args: tuple[str, ...] | None = None
               ) -> tuple[str, str | None, int]:
    """Run one card (or, with ``csv_args``, one CSV log through ``host.card.csvimport``
    with those ingest arguments): (outcome, failure signature or None, flights)."""
    from host.card import CardError, read_card
    from host.card.csvimport import read_csv
    buf = io.BytesIO(data)
    buf.name = path
    try:
        if csv_args is None:
            read_card(buf)
        else:
            read_csv(buf, rate_hz=50, preset="flatball" if "flatball" in csv_args else None)
        outcome = "read_ok"
    except (CardError, ValueError, TypeError):    # CardError, CsvError: not readable
        outcome = "card_error"
    with open(path, "wb") as fh:
        fh.write(data)
    args = _ingest_args(path, csv_args or ())
    out, err = io.StringIO(), io.StringIO()
    before = os.fstat(fd1_file.fileno()).st_size
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err), \
            warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        code = args._run(args)
    leaked = os.fstat(fd1_file.fileno()).st_size - before
    text = out.getvalue()
    flights = 0
    if code == 0:
        try:
            flights = len(json.loads(text)["flights"])
        except (ValueError, KeyError, TypeError):
            leaked = leaked or -1
    elif text:
        leaked = leaked or -1
    if leaked:
        return outcome, f"stdout not JSON only ({leaked} stray bytes on fd 1)", flights
    return outcome + ("+ingest_ok" if code == 0 else "+ingest_error"), None, flights


@contextlib.contextmanager
def fd1_to_file(d: str):
    """Descriptor 1 -> a file in ``d`` (yielded) that must stay empty: what reaches it
    is not JSON."""
    fd1 = open(os.path.join(d, "fd1"), "wb")
    sys.stdout.flush()
    saved = os.dup(1)
    os.dup2(fd1.fileno(), 1)
    try:
        yield fd1
    finally:
        os.dup2(saved, 1)
        os.close(saved)
        fd1.close()


def check_one(data: bytes, csv_args: tuple[str, ...] | None = None
              ) -> tuple[str, str | None, int]:
    """check_card of one card (CSV log) in a temporary directory, descriptor 1 watched."""
    with tempfile.TemporaryDirectory() as d, fd1_to_file(d) as fd1:
        name = "FUZZ.TXT" if csv_args is None else "FUZZ.csv"
        return check_card(data, os.path.join(d, name), fd1, csv_args)


def run_range(seed: int, start: int, stop: int, kind: str = "card") -> Tally:
    """Cards (``kind`` "csv": CSV logs) [start, stop) of run ``seed`` in this process."""
    t = Tally()
    t0 = time.perf_counter()
    with tempfile.TemporaryDirectory() as d, fd1_to_file(d) as fd1:
        path = os.path.join(d, "FUZZ.TXT" if kind == "card" else "FUZZ.csv")
        for k in range(start, stop):
            csv_args = None
            if kind == "card":
                data = make_card(seed, k)
            else:
                data, csv_args = make_csv(seed, k)
            t.cards += 1
            try:
                outcome, bad, nfl = check_card(data, path, fd1, csv_args)
            except Exception as exc:      # the failures this run looks for
                sig = _signature(exc)
                t.failures += 1
                tail = "".join(traceback.format_exception(exc)[-4:])
                t.examples.setdefault(sig, (k, tail))
                continue
            t.flights += nfl
            if bad:
                t.stdout_leaks += 1
                t.examples.setdefault(bad, (k, bad))
                continue
            t.card_errors += outcome.startswith("card_error")
            t.read_ok += outcome.startswith("read_ok")
            t.ingest_ok += outcome.endswith("ingest_ok")
            t.ingest_errors += outcome.endswith("ingest_error")
    t.seconds = time.perf_counter() - t0
    return t


def _run_range_args(r: tuple) -> Tally:
    return run_range(*r)


def _load() -> str:
    try:
        return " ".join(f"{x:.2f}" for x in os.getloadavg())
    except OSError:
        return "?"


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--cards", type=int, default=100_000)
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--first", type=int, default=0, help="first card number")
    ap.add_argument("--jobs", type=int, default=2)
    ap.add_argument("--save", metavar="DIR", help="write one card of each failure here")
    ap.add_argument("--kind", choices=("card", "csv"), default="card",
                    help="mutate cards (default) or CSV logs (flatball windows, hand-made)")
    args = ap.parse_args()
    print(f"fuzz_cards: {args.cards} cards, seed {args.seed}, from {args.first}, "
          f"{args.jobs} process(es); load before {_load()}", flush=True)
    t0 = time.perf_counter()
    total = Tally()
    step = 500
    ranges = [(args.seed, a, min(a + step, args.first + args.cards), args.kind)
              for a in range(args.first, args.first + args.cards, step)]
    def progress(done: int) -> None:
        if done % 4 == 0:
            print(f"  {total.cards} cards, {total.failures} failures, {total.stdout_leaks} "
                  f"stdout leaks, {time.perf_counter() - t0:.0f} s, load {_load()}", flush=True)

    if args.jobs > 1:
        from multiprocessing import get_context
        with get_context("fork").Pool(args.jobs) as pool:
            for done, t in enumerate(pool.imap_unordered(_run_range_args, ranges), 1):
                total.add(t)
                progress(done)
    else:
        for done, r in enumerate(ranges, 1):
            total.add(run_range(*r))
            progress(done)
    wall = time.perf_counter() - t0
    print(f"cards: {total.cards} in {wall:.0f} s ({total.cards / wall:.0f} cards/s, "
          f"{args.jobs} processes); load after {_load()}")
    print(f"read_card: {total.read_ok} read, {total.card_errors} CardError (not a card)")
    print(f"ingest --json: {total.ingest_ok} exit 0 ({total.flights} flights), "
          f"{total.ingest_errors} IngestError (exit 1, one line)")
    print(f"failures (other exceptions): {total.failures}; stdout not JSON only: "
          f"{total.stdout_leaks}")
    for sig, (k, tail) in sorted(total.examples.items()):
        print(f"--- {sig}: card {k} (seed {args.seed})\n{tail.rstrip()}")
        if args.save:
            os.makedirs(args.save, exist_ok=True)
            if args.kind == "card":
                name, data = f"seed{args.seed}_card{k}.txt", make_card(args.seed, k)
            else:
                name, data = f"seed{args.seed}_csv{k}.csv", make_csv(args.seed, k)[0]
            Path(args.save, name).write_bytes(data)
            print(f"    saved {os.path.join(args.save, name)}")
    return 1 if total.failures or total.stdout_leaks else 0


if __name__ == "__main__":
    raise SystemExit(main())
