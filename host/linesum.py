"""The line checksum of the card format and of the serial protocol's command
lines: the XOR of every byte of a line's body (the part before ``*``), written
as ``*HH``. Dependency-free, so the serial client loads without numpy."""

from __future__ import annotations


def line_checksum(body: str | bytes) -> int:
    """XOR of all bytes of ``body`` (0 for an empty body)."""
    x = 0
    for b in body.encode("ascii") if isinstance(body, str) else bytes(body):
        x ^= b
    return x
