"""Finding and opening the recorder, shared by the serial commands
(devices, status, pull, stream, rm, start, stop, rate).

Not a command itself. ``add_port_arguments`` gives every serial command the
same ``--port`` and ``--timeout`` options; ``connect`` turns them into an open
``SerialLink`` or a one-line error message (never a traceback):

    link = connect(args, "host status")
    if isinstance(link, int):
        return link          # the message is already on stderr
    with link:
        ...

Without ``--port`` (and without ``$DFR_PORT``) the recorder is looked for
among the serial ports: a single port with the Teensy's USB vendor id is used;
none, or more than one, is an error that lists what was found.
"""

from __future__ import annotations

import argparse
import os
import sys
from dataclasses import dataclass

from host.serial_link import LinkError, SerialLink

# USB ids: PJRC (Teensy) vendor 0x16C0; the Teensy's USB-serial product ids.
TEENSY_VID = 0x16C0
TEENSY_SERIAL_PIDS = frozenset({0x0483, 0x0487, 0x0489, 0x048A, 0x048B, 0x048C, 0x04D0})
PORT_ENV = "DFR_PORT"


@dataclass(frozen=True)
class PortInfo:
    """One serial port the operating system knows."""

    device: str                 # what to pass to --port
    description: str
    vid: int | None
    pid: int | None
    serial_number: str | None
    location: str | None

    @property
    def is_teensy(self) -> bool:
        return self.vid == TEENSY_VID

    @property
    def usb_id(self) -> str:
        if self.vid is None or self.pid is None:
            return "-"
        return f"{self.vid:04X}:{self.pid:04X}"

    @property
    def kind(self) -> str:
        if not self.is_teensy:
            return "usb" if self.vid is not None else "other"
        return "teensy-serial" if self.pid in TEENSY_SERIAL_PIDS else "teensy"


def list_ports() -> list[PortInfo]:
    """Serial ports, the Teensy's first, then other USB ports, then the rest
    (each group sorted by device name)."""
    from serial.tools import list_ports as lp  # pyserial

    ports = [PortInfo(device=p.device, description=p.description or "",
                      vid=p.vid, pid=p.pid, serial_number=p.serial_number,
                      location=p.location)
             for p in lp.comports()]
    rank = {"teensy-serial": 0, "teensy": 1, "usb": 2, "other": 3}
    return sorted(ports, key=lambda p: (rank[p.kind], p.device))


def add_port_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--port", default=None, metavar="DEVICE",
                        help="serial device of the recorder, e.g. /dev/ttyACM0 or COM3 "
                             f"(default: ${PORT_ENV}, else the one Teensy found; "
                             "`host devices` lists the ports)")
    parser.add_argument("--timeout", type=float, default=3.0, metavar="S",
                        help="seconds to wait for each reply line (default 3)")


def find_port() -> tuple[str | None, str]:
    """(device, "") for the one recorder-like port, else (None, why not)."""
    try:
        ports = list_ports()
    except Exception as exc:  # noqa: BLE001 - pyserial's listing can fail in odd ways
        return None, f"cannot list serial ports ({exc}); give --port"
    teensies = [p for p in ports if p.is_teensy]
    if len(teensies) == 1:
        return teensies[0].device, ""
    if not teensies:
        others = ", ".join(p.device for p in ports) or "none"
        return None, (f"no recorder (Teensy USB id {TEENSY_VID:04X}:*) among the serial ports "
                      f"(found: {others}); is it plugged in? Give --port DEVICE")
    names = ", ".join(p.device for p in teensies)
    return None, f"{len(teensies)} Teensy ports found ({names}); choose one with --port"


def connect(args: argparse.Namespace, prog: str) -> SerialLink | int:
    """An open, synchronised link for ``args.port`` (or the port found), or
    the exit code (1 no device or link trouble, 2 usage) after a message."""
    if not (args.timeout > 0) or args.timeout > 3600:
        print(f"{prog}: --timeout must be a number of seconds in (0, 3600], "
              f"got {args.timeout:g}", file=sys.stderr)
        return 2
    device = args.port or os.environ.get(PORT_ENV) or None
    if device is None:
        device, why = find_port()
        if device is None:
            print(f"{prog}: {why}", file=sys.stderr)
            return 1
    try:
        return SerialLink.open(device, timeout_s=args.timeout)
    except LinkError as exc:
        print(f"{prog}: {exc}", file=sys.stderr)
        return 1
