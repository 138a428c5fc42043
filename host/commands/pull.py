"""``host pull``: copy the recorder's files over USB serial, verified and resumable.

Each file is fetched chunk by chunk (every 64-byte chunk carries a CRC-32;
a damaged, missing or late chunk is asked for again) into ``DIR/NAME.part``
and renamed to ``DIR/NAME`` only once every byte is verified and on disk, so
a file named ``NAME`` is always complete. An interrupted copy leaves its
``.part`` behind and the next ``host pull`` continues it, after checking that
the bytes it holds still match the card. A complete copy of a file that has
grown since (the file being recorded) is brought up to date by fetching only
the new bytes.
"""

from __future__ import annotations

import argparse
import logging
import os
import shutil
import sys
import time
from pathlib import Path

from host.commands._control import delete_files
from host.commands._device import add_port_arguments, connect
from host.serial_link import DeviceError, FileEntry, LinkError, SerialLink

NAME = "pull"
HELP = "copy log files from the recorder over USB serial (verified, resumable)"

log = logging.getLogger(__name__)

OVERLAP_BYTES = 512  # re-fetched and compared before continuing a local copy


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("files", nargs="*", metavar="FILE",
                        help="files to copy (8.3 names as --list shows them; "
                             "default: every file on the card)")
    add_port_arguments(parser)
    parser.add_argument("-o", "--out-dir", default=".", metavar="DIR",
                        help="where copies go (default: .)")
    parser.add_argument("--list", action="store_true",
                        help="only list the files on the card (name, allocated bytes)")
    parser.add_argument("--whole", action="store_true",
                        help="copy the whole pre-allocated file; default: stop at the first "
                             "blank 512-byte sector and drop the blank tail")
    parser.add_argument("--force", action="store_true",
                        help="fetch again from the start when a local copy no longer matches "
                             "the card (default: refuse and leave the local copy alone)")
    parser.add_argument("--retries", type=int, default=5, metavar="N",
                        help="restarts of a transfer (after a damaged or missing chunk, a "
                             "damaged request or a stalled link) in a row without getting "
                             "further before giving up (default 5)")
    parser.add_argument("--progress", action=argparse.BooleanOptionalAction, default=None,
                        help="progress bar on stderr (default: when stderr is a terminal)")
    parser.add_argument("--ingest", action="store_true",
                        help="run `host ingest` on every file copied (results in "
                             "DIR/NAME.ingest/)")
    parser.add_argument("--ingest-option", action="append", default=[], metavar="ARG",
                        help="pass ARG to `host ingest` (repeatable; write options as "
                             "--ingest-option=--no-plots)")
    parser.add_argument("--delete", action="append", default=[], metavar="NAME",
                        help=argparse.SUPPRESS)  # kept for old scripts: use `host rm`
    parser.add_argument("--all", action="store_true", help=argparse.SUPPRESS)  # the default now
    parser.add_argument("--resume", action="store_true", help=argparse.SUPPRESS)  # always on now


class Progress:
    """A one-line progress bar on a terminal: bytes, rate, and the share of
    the bytes known to come (for a trimmed copy the data's end is not known
    in advance; the bar then shows bytes and rate only)."""

    def __init__(self, name: str, stream=None, min_interval_s: float = 0.1) -> None:
        self.name = name
        self.stream = stream if stream is not None else sys.stderr
        self.min_interval_s = min_interval_s
        self.t0 = time.monotonic()
        self.last = 0.0
        self.shown = False

    def __call__(self, done: int, total: int | None, final: bool = False) -> None:
        now = time.monotonic()
        if not final and now - self.last < self.min_interval_s:
            return
        self.last = now
        dt = max(now - self.t0, 1e-9)
        rate = done / dt
        text = f"{self.name}: {_size(done)}"
        if total:
            frac = min(done / total, 1.0)
            bar = "#" * int(24 * frac)
            text = f"{self.name}: [{bar:<24}] {100 * frac:5.1f}% {_size(done)}/{_size(total)}"
            if rate > 0 and not final:
                text += f" ETA {max(total - done, 0) / rate:4.0f} s"
        text += f" {_size(rate)}/s"
        self.stream.write("\r" + text.ljust(78)[:100])
        if final:
            self.stream.write("\n")
        self.stream.flush()
        self.shown = True


def _size(n: float) -> str:
    for unit, k in (("GB", 1e9), ("MB", 1e6), ("kB", 1e3)):
        if n >= k:
            return f"{n / k:.1f} {unit}"
    return f"{n:.0f} B"


def run(args: argparse.Namespace) -> int:
    prog = "host pull"
    if args.retries < 0 or args.retries > 1000:
        print(f"{prog}: --retries must be from 0 to 1000, got {args.retries}", file=sys.stderr)
        return 2
    link = connect(args, prog)
    if isinstance(link, int):
        return link
    try:
        with link:
            return _run(link, args, prog)
    except (LinkError, DeviceError) as exc:
        print(f"{prog}: {link.name}: {exc}", file=sys.stderr)
        return 1
    except OSError as exc:
        print(f"{prog}: {exc}", file=sys.stderr)
        return 1


def _run(link: SerialLink, args: argparse.Namespace, prog: str) -> int:
    entries = link.list_files()
    if args.list:
        print(f"{'name':<12}  {'bytes':>12}")
        for f in entries:
            print(f"{f.name:<12}  {f.size_bytes:>12}")
    by_name = {f.name.upper(): f for f in entries}
    if args.files:
        names = [n.upper() for n in args.files]
    elif (args.list or args.delete) and not args.all:
        names = []  # only listing or deleting
    else:
        names = [f.name for f in entries]
        if not names:
            print(f"{prog}: the card holds no files", file=sys.stderr)
    names = list(dict.fromkeys(names))
    out_dir = Path(args.out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    rc = 0
    done: list[Path] = []
    for i, name in enumerate(names):
        entry = by_name.get(name)
        if entry is None:
            print(f"{prog}: {name}: no such file on the card (it holds "
                  f"{', '.join(by_name) or 'no files'})", file=sys.stderr)
            rc = 1
            continue
        try:
            dest = _pull_one(link, entry, out_dir, args, prog)
        except KeyboardInterrupt:
            part = out_dir / (name + ".part")
            print(f"\n{prog}: interrupted; the verified part of {name} is in {part}: run "
                  f"again to resume", file=sys.stderr)
            try:
                link.abort()
            except (LinkError, OSError):
                pass
            return 130
        except LinkError as exc:
            part = out_dir / (name + ".part")
            kept = f"; the verified part is in {part}, run again to resume" \
                if part.exists() else ""
            print(f"{prog}: {name}: {exc}{kept}", file=sys.stderr)
            rc = 1
            if not _resync(link):
                rest = names[i + 1:]
                if rest:
                    print(f"{prog}: the link is gone; not copied: {', '.join(rest)}",
                          file=sys.stderr)
                break
            continue
        if dest is None:
            rc = 1
        else:
            done.append(dest)
    if not delete_files(link, args.delete, prog):
        rc = 1
    if args.ingest:
        rc = max(rc, _ingest(done, args.ingest_option))
    return rc


def _resync(link: SerialLink) -> bool:
    try:
        link.sync()
        return True
    except (LinkError, OSError):
        return False


def _pull_one(link: SerialLink, entry: FileEntry, out_dir: Path,
              args: argparse.Namespace, prog: str) -> Path | None:
    """Copy one file; returns its path, or None after a message (not a link fault)."""
    name = entry.name.upper()
    dest = out_dir / name
    part = out_dir / (name + ".part")
    show = args.progress if args.progress is not None else sys.stderr.isatty()
    have = 0
    if part.exists():
        have = part.stat().st_size
        if have and not _still_matches(link, entry, part, have):
            log.warning("%s holds bytes that are not on the card any more; "
                        "fetching %s from the start", part, name)
            have = 0
        elif have:
            log.info("%s: resuming at byte %d", name, have)
    elif dest.exists():
        local = dest.stat().st_size
        if local and not _still_matches(link, entry, dest, local):
            if not args.force:
                print(f"{prog}: {name}: the card's {name} differs from {dest} (a different "
                      f"recording with the same name?); left {dest} alone: move it away, "
                      f"or use --force to replace it", file=sys.stderr)
                return None
            log.warning("%s differs from the card; --force: fetching it again", dest)
        else:
            shutil.copyfile(dest, part)
            have = local
    bar = Progress(name) if show else None
    total = None if not args.whole else entry.size_bytes

    def progress(got: int, _expected: int) -> None:
        if bar is not None:
            bar(have + got, total)

    with open(part, "ab" if have else "wb") as fh:
        if have:
            fh.truncate(have)
        try:
            t = link.get(name, offset=have, out=fh, trim_blank=not args.whole,
                         max_resumes=args.retries, progress=progress)
        except DeviceError as exc:
            fh.close()
            if part.stat().st_size == 0:
                part.unlink(missing_ok=True)  # nothing verified: nothing to keep
            print(f"{prog}: {name}: {exc.code}: {exc.message}", file=sys.stderr)
            return None
        fh.flush()
        os.fsync(fh.fileno())
    if bar is not None:
        bar(have + t.length, total, final=True)
    total_bytes = have + t.length
    if dest.exists() and t.length == 0 and dest.stat().st_size == total_bytes:
        part.unlink()
        print(f"{dest}: {total_bytes} bytes, up to date (nothing new on the card)")
        return dest
    os.replace(part, dest)
    notes = []
    if have:
        notes.append(f"continued from byte {have}")
    if t.resumes:
        notes.append(f"{t.resumes} chunk retries")
    if t.trimmed:
        notes.append("blank tail dropped")
    extra = ", " + ", ".join(notes) if notes else ""
    print(f"{dest}: {total_bytes} bytes (crc32 {t.crc32:08X} of {t.length} fetched{extra})")
    return dest


def _still_matches(link: SerialLink, entry: FileEntry, local: Path, have: int) -> bool:
    """Whether the last bytes of a local copy are still the card's bytes there."""
    # (the listed size is not trusted here: the get's own reply says it)
    k = min(have, OVERLAP_BYTES)
    with open(local, "rb") as fh:
        fh.seek(have - k)
        tail = fh.read(k)
    try:
        t = link.get(entry.name, offset=have - k, length=k)
    except DeviceError:
        return False
    return t.data == tail


def _ingest(paths: list[Path], options: list[str]) -> int:
    from host.cli import main as host_main

    rc = 0
    for p in paths:
        out = p.with_name(p.name + ".ingest")
        print(f"ingesting {p} -> {out}/")
        rc = max(rc, host_main(["ingest", str(p), "-o", str(out), *options]))
    return rc
