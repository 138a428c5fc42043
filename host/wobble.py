"""Deprecated location, re-exported for one release; use host.flight.wobble."""

from host.flight.wobble import (
    WobbleEstimate,
    estimate_wobble,
    release_wobble_vector,
)

__all__ = [
    "WobbleEstimate",
    "estimate_wobble",
    "release_wobble_vector",
]
