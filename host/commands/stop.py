"""``host stop``: end the recording session."""

from __future__ import annotations

import argparse

from host.commands._control import run_on_link
from host.commands._device import add_port_arguments

NAME = "stop"
HELP = "stop recording (ends the session; the card keeps everything recorded)"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    add_port_arguments(parser)


def run(args: argparse.Namespace) -> int:
    def action(link) -> list[str]:
        f = link.stop()
        return [f"stopped: session {f.get('session')}, {f.get('samples')} samples"]

    return run_on_link(args, "host stop", action)
