"""Classic RK4 with the FSAL 3rd-order estimate across the columns of a state (the batch).

Every column of a (n, N) state (N throws) has its own time and step; the
loop stops each at its ground contact, located on the Hermite cubic of its
height, and drops it from the working arrays. States: position in rows 0-2,
velocity in rows 3-5.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from host.sim.integrate.control import StepControl
from host.sim.integrate.hermite import cubic_root, hermite

# I control, growth limited to 4x; the error exponent of a 3rd-order estimate.
COLUMNS_CONTROL = StepControl(reject_exp=-0.25, grow_max=4.0, grow_exp=-0.25)


def rk43_columns(rates: Callable[[np.ndarray], np.ndarray], Y: np.ndarray, K1: np.ndarray,
                 hs: np.ndarray):
    """One classic RK4 step of every column of Y (steps hs) from K1 = rates(Y).

    Returns (Y_new, k4, k5 = rates(Y_new)); y4 - y3 = hs (k4 - k5) / 6 is the
    FSAL 3rd-order error estimate (as host.sim.integrate.floats.RK43).
    """
    k2 = rates(Y + (0.5 * hs) * K1)
    k3 = rates(Y + (0.5 * hs) * k2)
    k4 = rates(Y + hs * k3)
    Yn = Y + (hs / 6.0) * (K1 + 2.0 * (k2 + k3) + k4)
    return Yn, k4, rates(Yn)


@dataclass(frozen=True)
class ColumnsResult:
    """Per-column outcome of `integrate_columns` (arrays of length N)."""

    t_end: np.ndarray            # landing time, or t_max in the air
    x_end: np.ndarray            # landing (or last) position x
    y_end: np.ndarray            # landing (or last) position y
    z_max: np.ndarray            # highest point, the apex interpolated inside its step
    landed: np.ndarray
    n_steps: int                 # sweeps over the working columns


class _Columns:
    """Working state of `integrate_columns`: the columns still in the air and the outcome."""

    def __init__(self, Y: np.ndarray, t_max: float, zg: float):
        N = Y.shape[1]
        self.t_end = np.full(N, t_max)
        self.x_end = np.empty(N)
        self.y_end = np.empty(N)
        self.z_max = Y[2].copy()
        self.landed = np.zeros(N, dtype=bool)
        # released on or below the ground going down: lands at once
        now = (Y[2] <= zg) & (Y[5] <= 0)
        self.t_end[now] = 0.0
        self.x_end[now] = Y[0, now]
        self.y_end[now] = Y[1, now]
        self.landed[now] = True
        self.keep = ~now

    def record(self, idx, ok, hit, hs, T, Y, Yn, zg, zm) -> None:
        """Apex and ground contact inside the accepted steps; zm, the highest point of
        each working column so far, is updated in place."""
        z0, z1 = Y[2], Yn[2]
        vz0, vz1 = Y[5], Yn[5]
        # apex inside the step: quadratic through the vertical speeds
        top = ok & (vz0 > 0) & (vz1 <= 0)
        if top.any():
            acc = (vz0[top] - vz1[top]) / hs[top]
            zt = z0[top] + vz0[top] ** 2 / (2.0 * np.maximum(acc, 1e-12))
            zm[top] = np.maximum(zm[top], zt)
        if ok.all():
            np.maximum(zm, z1, out=zm)
        else:
            np.copyto(zm, np.maximum(zm, z1), where=ok)
        if hit.any():
            hh = hs[hit]
            s = cubic_root(z0[hit] - zg, vz0[hit], z1[hit] - zg, vz1[hit], hh)
            j = idx[hit]
            self.t_end[j] = T[hit] + s * hh
            self.x_end[j] = hermite(Y[0, hit], Y[3, hit], Yn[0, hit], Yn[3, hit], hh, s)
            self.y_end[j] = hermite(Y[1, hit], Y[4, hit], Yn[1, hit], Yn[4, hit], hh, s)
            self.landed[j] = True


def _check_finite(finite, hs, idx, T, fixed: bool) -> None:
    tiny = ~finite & (hs < 1e-9)
    if np.any(tiny):
        raise FloatingPointError(f"batch: throw {int(idx[tiny][0])} not finite "
                                 f"at t = {float(T[tiny][0]):.3f} s")
    if fixed:
        bad = idx[~finite]
        raise FloatingPointError(f"batch: throw {int(bad[0])} not finite")


class _Work:
    """Work arrays of `integrate_columns`, allocated once for the widest batch and used as
    views of the current width: the state and its successor, the first and the last
    derivative (they swap roles after an accepted sweep, FSAL), the stages, scratch."""

    names = ("Y", "Yn", "K1", "K5", "k2", "k3", "k4", "S", "A")

    def __init__(self, n_rows: int, width: int):
        self.full = {k: np.empty((n_rows, width)) for k in self.names}
        self.width = -1
        self.views: dict[str, np.ndarray] = {}

    def at(self, width: int) -> dict[str, np.ndarray]:
        if width != self.width:
            self.views = {k: v[:, :width] for k, v in self.full.items()}
            self.width = width
        return self.views

    def swap(self, a: str, b: str) -> None:
        """Exchange the roles of two arrays (no copy)."""
        f, v = self.full, self.views
        f[a], f[b] = f[b], f[a]
        v[a], v[b] = v[b], v[a]


def _into(rates):
    """``rates(Y, out)`` writing the derivative into out: the rates' own ``into`` if it
    has one (host.sim.batch_rates.BatchRates), else a copy of ``rates(Y)``."""
    into = getattr(rates, "into", None)
    if into is not None:
        return into

    def copy(Y, out):
        out[...] = rates(Y)
    return copy


def _rk4_sweep(f, w: dict[str, np.ndarray], hs: np.ndarray) -> None:
    """One classic RK4 step of every column of w["Y"] with steps hs, as `rk43_columns`
    (the same operations on the same operands, written into the work arrays):
    w["Yn"] the new state, w["k4"] the last stage and w["K5"] = rates(Yn)."""
    Y, K1, k2, k3, k4, S = w["Y"], w["K1"], w["k2"], w["k3"], w["k4"], w["S"]
    half = 0.5 * hs
    np.multiply(K1, half, S)
    S += Y
    f(S, k2)
    np.multiply(k2, half, S)
    S += Y
    f(S, k3)
    np.multiply(k3, hs, S)
    S += Y
    f(S, k4)
    # Yn = Y + (hs / 6) (K1 + 2 (k2 + k3) + k4)
    np.add(k2, k3, S)
    S *= 2.0
    np.add(K1, S, S)
    S += k4
    S *= hs / 6.0
    np.add(Y, S, w["Yn"])
    f(w["Yn"], w["K5"])


def _error(w: dict[str, np.ndarray], hs: np.ndarray, tol: float, n_rows: float) -> np.ndarray:
    """The FSAL estimate's RMS error of each column, scaled by tol (1 + |y|)."""
    A, S = w["A"], w["S"]
    np.abs(w["Y"], A)
    np.abs(w["Yn"], S)
    np.maximum(A, S, out=A)
    A *= tol
    A += tol                                   # tol + tol max(|Y|, |Yn|)
    with np.errstate(invalid="ignore", over="ignore"):
        np.subtract(w["k4"], w["K5"], S)
        S /= A
        S *= S
        # the sum of squares in a fixed order per column (a reduction over the rows, as
        # einsum, may sum in another order for a narrow batch than for a wide one)
        if S.shape[0] == 12:
            S[0:6] += S[6:12]
            S[0:3] += S[3:6]
            ss = S[0] + S[1]
            ss += S[2]
        else:
            ss = S[0].copy()
            for row in S[1:]:
                ss += row
        return (hs / 6.0) * np.sqrt(ss / n_rows)


def integrate_columns(rates: Callable[[np.ndarray], np.ndarray], Y: np.ndarray, t_max: float,
                      ground_z: float, cap: Callable[[np.ndarray], np.ndarray],
                      h0: np.ndarray, tol: float | None) -> ColumnsResult:
    """Integrate every column of Y (n, N) from t = 0 until its ground contact or t_max.

    ``rates(Y)`` is the derivative of the columns given (with an ``into(Y, out)``
    method it writes into ``out`` instead); ``cap(Y)`` the largest step each
    column may take, ``h0`` the first steps. ``tol``: relative and absolute
    tolerance of the FSAL estimate (RMS over the n components), the steps
    controlled by `COLUMNS_CONTROL`; None: fixed steps (the cap). The arithmetic
    is that of `rk43_columns`; work arrays are allocated once and reused, and
    the columns that land leave them at once. Each column's result depends on
    that column alone. Raises FloatingPointError for a column that stays
    non-finite.
    """
    ctl = COLUMNS_CONTROL
    zg = ground_z
    out = _Columns(Y, t_max, zg)
    idx = np.arange(Y.shape[1])[out.keep]
    n_rows = float(Y.shape[0])
    work = _Work(Y.shape[0], idx.size)
    f = _into(rates)
    w = work.at(idx.size)
    w["Y"][...] = Y[:, out.keep]
    T = np.zeros(idx.size)
    H = h0[out.keep]
    zm = out.z_max[idx]                                # highest point of each working column
    if idx.size:
        f(w["Y"], w["K1"])
    n_steps = 0
    while idx.size:
        Yc = w["Y"]
        hs = np.minimum(np.minimum(H, cap(Yc)), t_max - T)
        _rk4_sweep(f, w, hs)
        Yn, K5 = w["Yn"], w["K5"]
        n_steps += 1
        if tol is None:
            finite = np.isfinite(np.sum(Yn, axis=0) + np.sum(K5, axis=0))
            ok = finite
            H = hs
        else:
            err = _error(w, hs, tol, n_rows)
            finite = np.isfinite(err) & np.isfinite(np.sum(Yn, axis=0))
            ok = finite & (err <= 1.0)
            H = hs * ctl.factors(err, finite, ok)
        if not finite.all():
            _check_finite(finite, hs, idx, T, tol is None)
        hit = ok & (Yc[2] > zg) & (Yn[2] <= zg)
        out.record(idx, ok, hit, hs, T, Yc, Yn, zg, zm)
        if ok.all():
            T = T + hs
        else:
            rej = ~ok
            np.copyto(Yn, Yc, where=rej)
            np.copyto(K5, w["K1"], where=rej)
            T = np.where(ok, T + hs, T)
        work.swap("Y", "Yn")
        work.swap("K1", "K5")
        done = hit.copy()
        air = ~hit & (T >= t_max - 1e-12)              # still in the air at t_max
        if air.any():
            j = idx[air]
            Yc = w["Y"]
            out.x_end[j] = Yc[0, air]
            out.y_end[j] = Yc[1, air]
            done |= air
        if done.any():
            out.z_max[idx[done]] = zm[done]
            go = ~done
            Yk, Kk = w["Y"][:, go], w["K1"][:, go]
            T, H, idx, zm = T[go], H[go], idx[go], zm[go]
            w = work.at(idx.size)
            w["Y"][...] = Yk
            w["K1"][...] = Kk
    return ColumnsResult(t_end=out.t_end, x_end=out.x_end, y_end=out.y_end, z_max=out.z_max,
                         landed=out.landed, n_steps=n_steps)
