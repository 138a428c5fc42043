"""``host rm``: delete files on the recorder's card."""

from __future__ import annotations

import argparse
import sys

from host.commands._control import refusal, run_on_link
from host.commands._device import add_port_arguments
from host.serial_link import DeviceError

NAME = "rm"
HELP = "delete files on the recorder's card (not the one being recorded)"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("files", nargs="+", metavar="FILE",
                        help="8.3 file names, e.g. LOG00001.TXT")
    add_port_arguments(parser)


def run(args: argparse.Namespace) -> int:
    failed: list[str] = []

    def action(link) -> list[str]:
        out = []
        for name in args.files:
            try:
                link.delete(name)
                out.append(f"deleted {name.upper()}")
            except DeviceError as exc:
                print(f"host rm: {name}: {refusal(exc)}", file=sys.stderr)
                failed.append(name)
        return out

    rc = run_on_link(args, "host rm", action)
    return rc or (1 if failed else 0)
