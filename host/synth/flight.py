"""Free flights for synthetic sessions: the project's rigid-body simulator
(``host.sim.simulate(..., model="rigid")``, proper inertia and gyroscopic
coupling) with the simulator's default disc (the wind-tunnel tables,
``ultrastar-potts-crowther``) or another, output on the fine grid the sensor
model samples, turned into a ``Motion``.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from host.sim import simulate
from host.sim.discs import DEFAULT_DISC, DiscParams, resolve_disc
from host.sim.types import Environment, Flight, ReleaseState
from host.synth import quat
from host.synth.motion import Motion

#: integration tolerances: attitude errors well below the sensors' resolution
RTOL, ATOL = 1e-8, 1e-10


def simulate_flight(release: ReleaseState, dt_s: float, t_max_s: float = 12.0,
                    inertia_ratio: float | None = None,
                    disc: DiscParams | str = DEFAULT_DISC) -> Flight:
    """The flight of ``release`` from release to the ground, output every ``dt_s``.

    ``disc``: a disc-library name, a disc file or ``DiscParams``.
    ``inertia_ratio`` (I3/I1) replaces the disc's by changing I1 (a recorder box
    or a different disc changes the ratio; the aerodynamics stay the disc's).
    """
    disc = resolve_disc(disc)
    if inertia_ratio is not None:
        if not 1.0 < inertia_ratio <= 3.0:
            raise ValueError(f"inertia ratio I3/I1 must be in (1, 3], got {inertia_ratio}")
        disc = replace(disc, ixx_kg_m2=disc.izz_kg_m2 / inertia_ratio)
    fl = simulate(release, model="rigid", env=Environment(t_max_s=t_max_s),
                  dense_dt_s=dt_s, rtol=RTOL, atol=ATOL, disc=disc)
    if fl.quat_wxyz is None or fl.omega_rad_s is None:
        raise RuntimeError("the rigid simulator returned no attitude or angular velocity")
    fl.info.setdefault("flight_source", f"host.sim.{fl.model}")
    return fl


def flight_to_motion(fl: Flight, t_end_s: float | None = None) -> Motion:
    """The flight from release (t = 0) to ``t_end_s`` as a Motion (local time).

    Body rates: the world angular velocity turned into the body frame;
    accelerations: the velocity differentiated on the output grid.
    """
    t = np.asarray(fl.t_s, dtype=float) - float(fl.t_s[0])
    keep = slice(None) if t_end_s is None else t <= t_end_s + 1e-12
    t = t[keep]
    q = quat.continuous(quat.normalize(np.asarray(fl.quat_wxyz)[keep]))
    w_b = quat.rotate_inverse(q, np.asarray(fl.omega_rad_s)[keep])
    acc = np.gradient(np.asarray(fl.vel_mps)[keep], t, axis=0)
    return Motion(t, q, w_b, acc)
