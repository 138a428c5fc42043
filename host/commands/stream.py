"""``host stream``: the recorder's live samples, to check the sensors before a session.

Switches the recorder's live stream on (``stream N``: every Nth sample),
prints samples until Ctrl-C, ``--duration`` or ``--count``, and always
switches the stream off again (Ctrl-C included). Values are printed in SI
units in the sensor frame (acceleration m/s^2, angular rate rad/s, magnetic
field uT), converted with the scales of the card header the recorder itself
writes (the ``header`` command); a value at the end of its ``#range`` (the
sensor saturated) is marked with ``*``. ``--raw`` prints the raw counts and
needs no header.

Printing is throttled (``--print-every-s``, default 0.1 s: the newest sample
is printed, at most about ten lines a second) so the terminal never falls
behind; every sample still goes to the ``-o`` file. That file is in the card
format: the recorder's header lines exactly as it sent them (their checksums
verified), one card sample line per sample, and ``!lost,count=K,from_seq=S,
reason=link`` where the stream skipped samples (the link was slower than the
sampler; the recorder's own card does not lose them). It is written as
FILE.part and renamed to FILE at the end, so ``host ingest`` and
``host.card.read_card`` read it like a card.

The reader only listens (``SerialLink.read_stream``): nothing is sent to the
recorder while the stream runs, so its protocol counters stay as they were.
"""

from __future__ import annotations

import argparse
import io
import math
import os
import re
import sys
import time
from collections.abc import Iterator
from dataclasses import dataclass

from host import cardwrite
from host.card import CardError, read_card
from host.commands import _device
from host.commands._common import int_range
from host.serial_link import DeviceError, LinkError, SerialLink, StreamSample

NAME = "stream"
HELP = "print the recorder's live samples (SI or raw counts), optionally into a card file"

PROG = "host stream"
_POLL_S = 0.02          # longest wait for samples before the loop looks at the clock
_ACC, _GYRO, _MAG = cardwrite.ACC_COLS, cardwrite.GYRO_COLS, cardwrite.MAG_COLS
_LINE_RE = re.compile(r"^(.*)\*([0-9A-F]{2})$")


class StreamError(RuntimeError):
    """Something the user must be told, in one line."""


# ---------------------------------------------------------------------------- arguments


def _seconds(allow_zero: bool):
    def parse(text: str) -> float:
        try:
            v = float(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"not a number: {text!r}") from None
        if not math.isfinite(v) or v < 0 or (v == 0 and not allow_zero):
            raise argparse.ArgumentTypeError(
                f"must be {'>= 0' if allow_zero else '> 0'} seconds, got {text!r}")
        return v
    return parse


def add_arguments(parser: argparse.ArgumentParser) -> None:
    _device.add_port_arguments(parser)
    parser.add_argument("--every", type=int_range(1, 1000), default=1, metavar="N",
                        help="stream every Nth sample of the sampler (1-1000, default 1)")
    until = parser.add_mutually_exclusive_group()
    until.add_argument("--duration", type=_seconds(False), default=None, metavar="S",
                       help="stop after S seconds (default: until Ctrl-C)")
    until.add_argument("--count", type=int_range(1, 10**9), default=None, metavar="N",
                       help="stop after N samples")
    parser.add_argument("-o", "--output", default=None, metavar="FILE",
                        help="also write every sample to FILE in the card format (the "
                             "recorder's header, sample lines, !lost,reason=link for samples "
                             "the link skipped); written as FILE.part, renamed at the end. "
                             "Needs --every 1: a card file holds every sample, so a gap is "
                             "only allowed where the link really dropped some")
    parser.add_argument("--raw", action="store_true",
                        help="print raw counts instead of SI units (works with firmware "
                             "that has no 'header' command)")
    parser.add_argument("--print-every-s", type=_seconds(True), default=0.1, metavar="S",
                        help="print the newest sample at most every S seconds (default 0.1; "
                             "0 prints every sample); the file gets every sample regardless")


# ---------------------------------------------------------------------------- header


@dataclass(frozen=True)
class Scales:
    """What a card header says about the sample columns."""

    columns: tuple[str, ...]                    # the data columns, after seq,t_us
    scale: dict[str, float]                     # SI units per count
    range: dict[str, tuple[int, int]]           # raw limits (saturation)
    nominal_hz: float | None


def check_header(lines: list[str]) -> str:
    """The header as card text (each line + LF) after checking every line's checksum
    and that it runs from ``#DFR`` to ``#data``; StreamError says what is wrong."""
    if not lines:
        raise StreamError("the recorder sent an empty header")
    for k, line in enumerate(lines, 1):
        m = _LINE_RE.match(line)
        if not m:
            raise StreamError(f"header line {k} from the recorder has no checksum: "
                              f"{line[:60]!r}")
        want = cardwrite.checksum(m.group(1))
        if int(m.group(2), 16) != want:
            raise StreamError(f"header line {k} from the recorder fails its checksum "
                              f"(says {m.group(2)}, computed {want:02X}): {line[:60]!r}")
    if not lines[0].startswith("#DFR,"):
        raise StreamError(f"the recorder's header does not start with #DFR: {lines[0][:60]!r}")
    if not lines[-1].startswith("#data*"):
        raise StreamError(f"the recorder's header does not end with #data: {lines[-1][:60]!r}")
    return "".join(line + "\n" for line in lines)


def parse_header(text: str) -> Scales:
    """Columns, scales and ranges of a checked header, read by the card reader itself
    (so the stream converts exactly as ``host ingest`` will)."""
    try:
        card = read_card(io.BytesIO(text.encode("ascii")))
    except CardError as exc:
        raise StreamError(f"the recorder's header is not readable: {exc}") from exc
    bad = [i for i in card.issues if i.severity in ("warning", "error")]
    if bad or len(card.sessions) != 1:
        why = bad[0].message if bad else f"{len(card.sessions)} sessions"
        raise StreamError(f"the recorder's header is not usable: {why}")
    s = card.sessions[0]
    cols = tuple(s.columns[2:])
    if tuple(s.columns[:2]) != ("seq", "t_us") or not set(_ACC + _GYRO) <= set(cols):
        raise StreamError(f"the recorder's header has unexpected columns {s.columns}")
    return Scales(columns=cols, scale=dict(s.scale), range=dict(s.range),
                  nominal_hz=s.nominal_rate_hz)


# ---------------------------------------------------------------------------- reading


def poll_samples(link: SerialLink, wait_s: float) -> list[StreamSample]:
    """The samples that arrive within ``wait_s`` (nothing is sent to the recorder)."""
    return link.read_stream(wait_s)


def stream_off(link: SerialLink) -> None:
    """Switch the stream off and see the recorder confirm ``every=0`` (a reply of an
    interrupted earlier poll may still come first)."""
    for _ in range(3):
        if link.command_fields("stream 0").get("every") == 0:
            link.stream_samples.clear()
            return
    raise StreamError("the recorder did not confirm 'stream 0'")


def samples(link: SerialLink, every: int, *, duration_s: float | None = None,
            count: int | None = None, poll_s: float = _POLL_S,
            silence_s: float | None = None) -> Iterator[StreamSample]:
    """Live samples in arrival order, until ``duration_s`` or ``count`` (or forever).
    The caller switches the stream on first and off after. After ``silence_s``
    without a sample a note goes to stderr (once per silence)."""
    end = None if duration_s is None else time.monotonic() + duration_s
    got = 0
    heard = time.monotonic()
    told = False
    while True:
        wait = poll_s if end is None else min(poll_s, max(0.0, end - time.monotonic()))
        batch = poll_samples(link, wait)
        now = time.monotonic()
        if batch:
            heard, told = now, False
        elif silence_s is not None and not told and now - heard > silence_s:
            print(f"{PROG}: no sample for {now - heard:.1f} s (the stream is on; is the "
                  f"sampler running?)", file=sys.stderr, flush=True)
            told = True
        for s in batch:
            yield s
            got += 1
            if count is not None and got >= count:
                return
        if end is not None and time.monotonic() >= end:
            return


# ---------------------------------------------------------------------------- output


def _si_columns(cols: tuple[str, ...]) -> list[tuple[str, float, str]]:
    """(column, factor to the printed unit, printf format) per data column."""
    out = []
    for c in cols:
        if c in _MAG:
            out.append((c, 1e6, "%8.2f"))        # T -> uT
        elif c in _GYRO:
            out.append((c, 1.0, "%8.3f"))
        else:
            out.append((c, 1.0, "%8.2f"))
    return out


class Printer:
    """Formats samples for the terminal (raw counts, or SI with saturation marks)."""

    def __init__(self, scales: Scales | None, has_mag: bool) -> None:
        self.scales = scales
        if scales is not None:
            self.cols = list(scales.columns)
        else:
            self.cols = list(_ACC + _GYRO + (_MAG if has_mag else ()))

    def title(self) -> str:
        names = " ".join(f"{c:>8}" for c in self.cols)
        if self.scales is None:
            return f"{'seq':>8} {'t_us':>12} {names}   (raw counts, sensor frame)"
        units = "acc m/s^2, gyro rad/s" + (", mag uT" if any(c in _MAG for c in self.cols)
                                            else "")
        return (f"{'seq':>8} {'t_s':>12} {names}   ({units}, sensor frame; * = at the "
                f"end of the range: saturated)")

    def line(self, s: StreamSample) -> str:
        raw = list(s.acc) + list(s.gyro) + (list(s.mag) if s.mag else [])
        if self.scales is None:
            return f"{s.seq:8d} {s.t_us:12d} " + " ".join(f"{v:8d}" for v in raw)
        parts = []
        for (c, k, fmt), v in zip(_si_columns(tuple(self.cols)), raw, strict=False):
            lo, hi = self.scales.range.get(c, (None, None))
            sat = lo is not None and (v <= lo or v >= hi)
            parts.append(fmt % (v * self.scales.scale[c] * k) + ("*" if sat else " "))
        return f"{s.seq:8d} {s.t_us / 1e6:12.6f} " + "".join(parts).rstrip()


class CardOut:
    """The -o file: header, sample lines, link-loss events; FILE.part until done."""

    def __init__(self, path: str, header_text: str) -> None:
        self.path = path
        self.part = path + ".part"
        self.fh = open(self.part, "w", encoding="ascii", newline="\n")  # noqa: SIM115
        self.fh.write(header_text)
        self.samples = 0

    def header(self, header_text: str) -> None:
        self.fh.write(header_text)

    def lost(self, from_seq: int, count: int) -> None:
        self.fh.write(cardwrite.format_event(
            "lost", {"count": count, "from_seq": from_seq, "reason": "link"}))

    def sample(self, s: StreamSample) -> None:
        raw = list(s.acc) + list(s.gyro) + (list(s.mag) if s.mag else [])
        self.fh.write(cardwrite.format_sample(s.seq, s.t_us, raw))
        self.samples += 1

    def finish(self) -> None:
        self.fh.close()
        os.replace(self.part, self.path)

    def abandon(self) -> None:
        self.fh.close()


@dataclass
class Tally:
    received: int = 0
    gaps: int = 0                 # places where the stream skipped samples
    skipped: int = 0              # sampler samples the stream skipped there
    sessions: int = 1
    last: StreamSample | None = None
    first_in_session_t_us: int | None = None
    device_span_us: int = 0       # sum over sessions of (last - first t_us)


# ---------------------------------------------------------------------------- the command


def run(args: argparse.Namespace) -> int:
    if args.output is not None and args.every != 1:
        print(f"{PROG}: -o needs --every 1 (a card file holds every sample; got --every "
              f"{args.every})", file=sys.stderr)
        return 2
    link = _device.connect(args, PROG)
    if isinstance(link, int):
        return link
    with link:
        return _run(link, args)


def _fetch_header(link: SerialLink, why: str) -> tuple[str, Scales]:
    try:
        lines = link.header()
    except DeviceError as exc:
        if exc.code == "unknown_command":
            fw = link.identity.get("fw", "?")
            raise StreamError(
                f"the recorder's firmware (fw {fw}) has no 'header' command, so {why} is not "
                f"possible; update the firmware, or use --raw (raw counts, no -o)") from exc
        raise
    text = check_header(lines)
    return text, parse_header(text)


def _run(link: SerialLink, args: argparse.Namespace) -> int:
    out: CardOut | None = None
    tally = Tally()
    t0 = time.monotonic()
    interrupted = False
    pipe_closed = False
    off_failed = ""
    state = "ok"
    elapsed = 0.0
    try:
        need_header = args.output is not None or not args.raw
        header_text, scales = None, None
        if need_header:
            why = ("writing a card file" if args.output is not None
                   else "converting to SI units")
            header_text, scales = _fetch_header(link, why)
        if args.output is not None:
            try:
                out = CardOut(args.output, header_text)
            except OSError as exc:
                raise StreamError(f"cannot write {args.output}.part: "
                                  f"{exc.strerror or exc}") from exc
        if link.status().get("rec") == 0:
            print(f"{PROG}: the recorder is not recording; the live stream has samples only "
                  f"while it records (`host start`)", file=sys.stderr)
        printer = None
        next_print = 0.0
        link.stream_samples.clear()
        t0 = time.monotonic()
        try:
            link.set_stream(args.every)
            for s in samples(link, args.every, duration_s=args.duration, count=args.count,
                             silence_s=max(args.timeout, 1.0)):
                prev = tally.last
                if prev is not None and s.seq <= prev.seq:
                    # a new session on the recorder (start, stop/start, rate change)
                    tally.sessions += 1
                    _close_span(tally)
                    if out is not None or scales is not None:
                        header_text, new_scales = _fetch_header(link, "following the new "
                                                                      "session")
                        if out is not None:
                            out.header(header_text)
                        if scales is not None and new_scales != scales:
                            scales = new_scales
                            printer = None
                    print(f"# new session on the recorder at t_us={s.t_us}", flush=True)
                elif prev is not None and s.seq > prev.seq + args.every:
                    tally.gaps += 1
                    tally.skipped += s.seq - prev.seq - args.every
                    if out is not None:
                        out.lost(prev.seq + 1, s.seq - prev.seq - 1)
                if scales is not None and len(scales.columns) != 6 + (3 if s.mag else 0):
                    raise StreamError(f"stream sample seq {s.seq} has "
                                      f"{6 + (3 if s.mag else 0)} values, the header "
                                      f"{len(scales.columns)} columns")
                if out is not None:
                    out.sample(s)
                if tally.first_in_session_t_us is None:
                    tally.first_in_session_t_us = s.t_us
                tally.received += 1
                tally.last = s
                now = time.monotonic()
                if now >= next_print:
                    if printer is None:
                        printer = Printer(None if args.raw else scales, s.mag is not None)
                        print(printer.title())
                    print(printer.line(s), flush=True)
                    next_print = now + args.print_every_s
        except KeyboardInterrupt:
            interrupted = True
        except BrokenPipeError:
            pipe_closed = True      # the reader of our output went away (`| head`)
        finally:
            elapsed = time.monotonic() - t0
            try:
                stream_off(link)
            except (LinkError, DeviceError, StreamError) as exc:
                off_failed = f"{PROG}: could not switch the stream off: {exc}"
                state = "off-failed"
    except StreamError as exc:
        print(f"{PROG}: {link.name}: {exc}", file=sys.stderr)
        state = "error"
    except (LinkError, DeviceError) as exc:
        print(f"{PROG}: {link.name}: {exc}", file=sys.stderr)
        state = "error"
    except OSError as exc:
        print(f"{PROG}: {exc}", file=sys.stderr)
        state = "error"
    except KeyboardInterrupt:       # before the stream was on, or a second Ctrl-C
        interrupted = True
    if off_failed:
        print(off_failed, file=sys.stderr)
    _close_span(tally)
    if out is not None:
        if state == "error":
            out.abandon()
            print(f"{PROG}: the samples so far are in {out.part} (not renamed: the stream "
                  f"ended in an error)", file=sys.stderr)
        else:
            try:
                out.finish()
            except OSError as exc:
                print(f"{PROG}: cannot finish {args.output}: {exc}", file=sys.stderr)
                state = "error"
    _summary(tally, elapsed, args, out, interrupted)
    if pipe_closed:
        raise BrokenPipeError  # host.cli ends quietly (and keeps the interpreter from
        #                        complaining about stdout at exit)
    return 1 if state in ("error", "off-failed") else 0


def _close_span(t: Tally) -> None:
    if t.last is not None and t.first_in_session_t_us is not None:
        t.device_span_us += t.last.t_us - t.first_in_session_t_us
    t.first_in_session_t_us = None


def _summary(t: Tally, elapsed_s: float, args, out: CardOut | None, interrupted: bool) -> None:
    how = "interrupted: " if interrupted else ""
    rate = t.received / elapsed_s if elapsed_s > 0 else 0.0
    text = (f"{how}{t.received} samples received in {elapsed_s:.2f} s ({rate:.1f} samples/s); "
            f"seq gaps: {t.gaps} ({t.skipped} samples skipped by the link)")
    if t.received > t.sessions and t.device_span_us > 0:
        steps = t.received - t.sessions
        dt = t.device_span_us / steps / 1e6
        text += f"; on the recorder's clock every {dt * 1e3:.2f} ms ({1 / dt:.1f} Hz)"
    if t.sessions > 1:
        text += f"; {t.sessions} sessions"
    if out is not None and not os.path.exists(out.part):
        text += f"; {out.samples} samples written to {out.path}"
    print(text, file=sys.stderr)
