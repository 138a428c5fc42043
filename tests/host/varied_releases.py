"""Varied release states for the batch tests (one draw shared by several files)."""

from __future__ import annotations

import math

import numpy as np

from host.sim.types import ReleaseState

D = math.radians


def random_releases(n: int, seed: int = 7) -> list[ReleaseState]:
    """``n`` releases: 8-25 m/s, launch -5..30 deg, pitch -10..40, roll +-40, spin
    +-100 rad/s, heading +-90 deg, wobble +-5 rad/s, position +-1 m, 0.5-2 m high."""
    rng = np.random.default_rng(seed)
    return [ReleaseState(speed_mps=rng.uniform(8, 25), launch_angle_rad=D(rng.uniform(-5, 30)),
                         pitch_rad=D(rng.uniform(-10, 40)), roll_rad=D(rng.uniform(-40, 40)),
                         spin_rad_s=rng.uniform(-100, 100), heading_rad=D(rng.uniform(-90, 90)),
                         wobble_rad_s=tuple(rng.uniform(-5, 5, 2)),
                         position_m=(rng.uniform(-1, 1), rng.uniform(-1, 1), rng.uniform(0.5, 2)))
            for _ in range(n)]
