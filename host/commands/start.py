"""``host start``: start a recording session."""

from __future__ import annotations

import argparse

from host.commands._control import run_on_link
from host.commands._device import add_port_arguments

NAME = "start"
HELP = "start recording (a new session in the current log file)"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    add_port_arguments(parser)


def run(args: argparse.Namespace) -> int:
    def action(link) -> list[str]:
        f = link.start()
        return [f"recording: session {f.get('session')} at {f.get('rate_hz')} Hz "
                f"into {f.get('file')}"]

    return run_on_link(args, "host start", action)
