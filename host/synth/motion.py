"""The disc's true motion on a fine time grid, and its value at any instant.

A ``Motion`` holds, per grid node, the attitude (body-to-world quaternion),
the body-frame angular velocity and the world-frame acceleration of the disc
centre (kinematic, gravity not included). Phases of a session (hold, throw,
flight, catch) each produce one; ``concat`` joins them and ``at`` evaluates
the joined motion at arbitrary times (sensor sampling instants).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from host.synth import quat


@dataclass(frozen=True)
class Motion:
    t_s: np.ndarray                # (N,) strictly increasing
    quat_wxyz: np.ndarray          # (N, 4) body-to-world
    omega_body_rad_s: np.ndarray   # (N, 3) angular velocity, body frame
    acc_world_mps2: np.ndarray     # (N, 3) acceleration of the centre, world frame

    @property
    def t_end(self) -> float:
        return float(self.t_s[-1])

    @property
    def q_end(self) -> np.ndarray:
        return self.quat_wxyz[-1].copy()


def body_rates(t_s: np.ndarray, q: np.ndarray) -> np.ndarray:
    """Body-frame angular velocity from attitudes on a grid (second order)."""
    q = quat.continuous(q)
    h = np.diff(t_s)
    rel = quat.multiply(quat.conjugate(q[:-1]), q[1:])
    w_mid = quat.to_rotvec(rel) / h[:, None]
    w = np.empty((len(t_s), 3))
    w[1:-1] = 0.5 * (w_mid[1:] + w_mid[:-1])
    w[0] = w_mid[0]
    w[-1] = w_mid[-1]
    return w


def from_attitude(t_s, q, acc_world) -> Motion:
    t_s = np.asarray(t_s, dtype=float)
    q = quat.continuous(quat.normalize(q))
    return Motion(t_s, q, body_rates(t_s, q), np.asarray(acc_world, dtype=float))


def integrate_body_rates(q0: np.ndarray, t_s: np.ndarray, omega_body: np.ndarray) -> np.ndarray:
    """Attitudes from body rates on a grid (midpoint rule), starting at ``q0``."""
    n = len(t_s)
    out = np.empty((n, 4))
    out[0] = quat.normalize(q0)
    h = np.diff(t_s)
    steps = quat.from_rotvec(0.5 * (omega_body[1:] + omega_body[:-1]) * h[:, None])
    for k in range(n - 1):
        out[k + 1] = quat.multiply(out[k], steps[k])
    return quat.normalize(out)


class Joiner:
    """``concat`` one part at a time: each part comes back without a first node
    that repeats the previous part's last instant, its attitudes' signs continued
    from the parts before (so the joined parts equal ``concat`` of them all, bit
    for bit)."""

    def __init__(self) -> None:
        self._t_last = -np.inf
        self._q_last: np.ndarray | None = None    # last node's attitude as its part gave it
        self._flip_last = 1.0                     # and the sign applied to it

    def add(self, p: Motion) -> Motion:
        keep = p.t_s > self._t_last + 1e-12
        q = np.array(p.quat_wxyz[keep], dtype=float)
        if len(q):
            prev = q[:1] if self._q_last is None else self._q_last[None, :]
            chain = np.concatenate([prev, q])
            dots = np.sum(chain[1:] * chain[:-1], axis=-1)
            flips = self._flip_last * np.cumprod(np.where(dots < 0, -1.0, 1.0))
            self._q_last = q[-1].copy()
            self._flip_last = float(flips[-1])
            q = q * flips[:, None]
            self._t_last = float(p.t_s[keep][-1])
        return Motion(p.t_s[keep], q.reshape(-1, 4), p.omega_body_rad_s[keep],
                      p.acc_world_mps2[keep])


def concat(parts: list[Motion]) -> Motion:
    """Join motions end to end; a part starting where the previous ended drops
    its first node."""
    j = Joiner()
    joined = [j.add(p) for p in parts]
    return Motion(np.concatenate([m.t_s for m in joined]),
                  np.concatenate([m.quat_wxyz for m in joined]),
                  np.concatenate([m.omega_body_rad_s for m in joined]),
                  np.concatenate([m.acc_world_mps2 for m in joined]))


@dataclass(frozen=True)
class Kinematics:
    """Motion evaluated at given instants."""

    t_s: np.ndarray
    quat_wxyz: np.ndarray
    omega_body_rad_s: np.ndarray
    alpha_body_rad_s2: np.ndarray    # body-frame angular acceleration
    acc_world_mps2: np.ndarray


def node_derivative(y: np.ndarray, t_s: np.ndarray, uniform: bool) -> np.ndarray:
    """d y / d t at the nodes along axis 0, the arithmetic of ``np.gradient(y, t_s,
    axis=0)`` (second order inside, first order at the ends) with its choice of
    formula given: ``uniform`` as np.gradient picks it for the whole grid that
    ``t_s`` is a stretch of, so a stretch gives the whole grid's values inside."""
    y = np.asarray(y, dtype=float)
    out = np.empty_like(y)
    dx = np.diff(t_s)
    if uniform:
        h = dx[0]
        out[1:-1] = (y[2:] - y[:-2]) / (2.0 * h)
        out[0] = (y[1] - y[0]) / h
        out[-1] = (y[-1] - y[-2]) / h
        return out
    dx1 = dx[:-1]
    dx2 = dx[1:]
    shape = (-1,) + (1,) * (y.ndim - 1)
    a = (-(dx2) / (dx1 * (dx1 + dx2))).reshape(shape)
    b = ((dx2 - dx1) / (dx1 * dx2)).reshape(shape)
    c = (dx1 / (dx2 * (dx1 + dx2))).reshape(shape)
    out[1:-1] = a * y[:-2] + b * y[1:-1] + c * y[2:]
    out[0] = (y[1] - y[0]) / dx[0]
    out[-1] = (y[-1] - y[-2]) / dx[-1]
    return out


def at(m: Motion, t_s: np.ndarray, uniform: bool | None = None) -> Kinematics:
    """Evaluate ``m`` at times ``t_s`` (clamped to the grid's span).

    Attitude: the node before, turned by the mean body rate over the
    interval (exact for a constant rate); rates and accelerations: linear.
    ``uniform``: when ``m`` is a stretch of a longer motion, whether that
    motion's grid is uniform (``node_derivative``); None: ``m`` is the whole.
    """
    t = np.clip(np.asarray(t_s, dtype=float), m.t_s[0], m.t_s[-1])
    i = np.clip(np.searchsorted(m.t_s, t, side="right") - 1, 0, len(m.t_s) - 2)
    h = m.t_s[i + 1] - m.t_s[i]
    u = (t - m.t_s[i]) / h
    w0 = m.omega_body_rad_s[i]
    w1 = m.omega_body_rad_s[i + 1]
    w = w0 + (w1 - w0) * u[:, None]
    # rotation from node i to node i+1, in body frame of node i
    rel = quat.to_rotvec(quat.multiply(quat.conjugate(m.quat_wxyz[i]), m.quat_wxyz[i + 1]))
    q = quat.normalize(quat.multiply(m.quat_wxyz[i], quat.from_rotvec(rel * u[:, None])))
    if uniform is None:
        alpha_nodes = np.gradient(m.omega_body_rad_s, m.t_s, axis=0)
    else:
        alpha_nodes = node_derivative(m.omega_body_rad_s, m.t_s, uniform)
    a0 = alpha_nodes[i]
    a1 = alpha_nodes[i + 1]
    alpha = a0 + (a1 - a0) * u[:, None]
    acc = m.acc_world_mps2[i] + (m.acc_world_mps2[i + 1] - m.acc_world_mps2[i]) * u[:, None]
    return Kinematics(t, q, w, alpha, acc)
