"""Many rigid-model throws at once: numpy-vectorised across throws.

``simulate_batch(releases, env, disc, ...)`` integrates the same equations as
``host.sim.rigid`` (the shared ``core_rates``; position, velocity, disc axis,
angular momentum) for every release at once: classic RK4 whose operations act
on arrays of all throws still in the air, each throw with its own time and
step. The step is controlled per throw by the embedded 3rd-order estimate
that RK4 gets for free with the derivative at the new point (FSAL: weights
1/6, 1/3, 1/3, 0, 1/6), so 4 derivative evaluations per step; ``tol=None``
gives fixed steps instead. No step exceeds 2 / (|H| / Ixx), the free nutation
rate of that throw, which keeps RK4 inside its stability region at any spin.

Each throw stops at ground contact, located inside the step on the cubic
Hermite interpolant of its height (height and vertical speed at both ends,
Newton in a bracket), and the landing point is interpolated the same way.
Landed throws leave the working arrays at once, so a batch costs what its
throws' steps add up to. The stepping, the step control and the ground
contact are host.sim.integrate.integrate_columns; this module builds the
initial states and collects the results. tools/bench/bench_batch.py measures
throughput and the distance error against tight single-trajectory references.

Engines: ``engine="c"`` integrates with host.sim._crigid (host/sim/_crigid.c,
built by setup.py where a C compiler is present): the same derivative, step
control, error norm and ground contact, one throw at a time in a C loop with
the GIL released; ``engine="numpy"`` with integrate_columns. The default
``"auto"`` takes C where it is built and the law is one it implements
("hummel", "tables"; the seed law and ``aero_on=False`` use numpy).
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from host.sim.batch_rates import BatchRates
from host.sim.discs import DiscParams, resolve_disc
from host.sim.integrate import integrate_columns
from host.sim.integrate.columns import ColumnsResult
from host.sim.types import Environment, ReleaseState, RigidParams, make_params

try:
    from host.sim import _crigid
except ImportError:                  # not built (no C compiler at install): numpy only
    _crigid = None  # type: ignore[assignment]

ENGINES = ("auto", "c", "numpy")


@dataclass(frozen=True)
class BatchResult:
    """Per-throw outcomes, arrays of length N in the order of the releases."""

    distance_m: np.ndarray       # horizontal distance release -> landing
    flight_time_s: np.ndarray
    landing_x_m: np.ndarray
    landing_y_m: np.ndarray
    lateral_m: np.ndarray        # landing y minus release y
    max_height_m: np.ndarray     # above the ground
    landed: np.ndarray           # bool: False if t_max was reached in the air
    dt_s: float
    n_steps: int

    def __len__(self) -> int:
        return int(self.distance_m.shape[0])

    def row(self, i: int) -> dict:
        """One throw's results with the keys of Flight.summary()."""
        return {"distance_m": float(self.distance_m[i]),
                "flight_time_s": float(self.flight_time_s[i]),
                "max_height_m": float(self.max_height_m[i]),
                "lateral_m": float(self.lateral_m[i]),
                "landing_x_m": float(self.landing_x_m[i]),
                "landing_y_m": float(self.landing_y_m[i]),
                "landed": bool(self.landed[i])}


def release_arrays(releases: Sequence[ReleaseState]) -> dict[str, np.ndarray]:
    """Columns of a sequence of ReleaseState (for building batches quickly)."""
    if len(releases) == 0:
        raise ValueError("simulate_batch needs at least one release")
    cols = {k: np.array([getattr(r, k) for r in releases], dtype=float)
            for k in ("speed_mps", "launch_angle_rad", "pitch_rad", "roll_rad",
                      "spin_rad_s", "heading_rad")}
    cols["position_m"] = np.array([r.position_m for r in releases], dtype=float)
    cols["wobble_rad_s"] = np.array([r.wobble_rad_s for r in releases], dtype=float)
    return cols


def initial_states(cols: dict[str, np.ndarray], p: RigidParams) -> np.ndarray:
    """(12, N) initial states, the same formulas as host.sim.rigid.initial_state."""
    for k, v in cols.items():
        if not np.all(np.isfinite(v)):
            bad = int(np.argwhere(~np.isfinite(np.atleast_2d(v.T).T))[0][0])
            raise ValueError(f"release {bad}: {k} is not finite")
    h, la = cols["heading_rad"], cols["launch_angle_rad"]
    th, ph = cols["pitch_rad"], cols["roll_rad"]
    ch, sh = np.cos(h), np.sin(h)
    v = cols["speed_mps"] * np.stack([np.cos(la) * ch, np.cos(la) * sh, np.sin(la)])
    # n = Rz(h) Ry(-pitch) Rx(roll) e3 = Rz(h) (-sin p cos r, -sin r, cos p cos r)
    nx0 = -np.sin(th) * np.cos(ph)
    ny0 = -np.sin(ph)
    n = np.stack([ch * nx0 - sh * ny0, sh * nx0 + ch * ny0, np.cos(th) * np.cos(ph)])
    pos = cols["position_m"].T.copy()
    w = np.asarray(p.wind_mps, dtype=float)[:, None]
    if p.log_wind:
        z0 = p.roughness_m
        hh = np.maximum(pos[2] - p.ground_z_m, z0)
        w = w * (np.log(hh / z0) / math.log(p.wind_ref_height_m / z0))
    u = v - w
    up = u - np.sum(u * n, axis=0) * n
    norm = np.linalg.norm(up, axis=0)
    fb = np.stack([ch, sh, np.zeros_like(ch)])
    fb = fb - np.sum(fb * n, axis=0) * n
    bad = norm < 1e-9 * np.maximum(1.0, np.linalg.norm(u, axis=0))
    up = np.where(bad, fb, up)
    norm = np.linalg.norm(up, axis=0)
    deg = norm < 1e-12                       # heading along the axis too
    if np.any(deg):
        alt = np.cross(n.T, np.array([0.0, 1.0, 0.0])).T
        up = np.where(deg, alt, up)
        norm = np.linalg.norm(up, axis=0)
    fx = up / norm
    fy = np.cross(n.T, fx.T).T
    wp, wq = cols["wobble_rad_s"].T
    H = p.ixx_kg_m2 * (wp * fx + wq * fy) + p.izz_kg_m2 * cols["spin_rad_s"] * n
    return np.concatenate([pos, v, n, H], axis=0)


def c_engine_supports(rates: BatchRates) -> bool:
    """Whether host.sim._crigid implements this derivative (laws "hummel" and "tables"
    with aerodynamics on)."""
    return bool(rates.fused) and (rates.law == "hummel" or rates.tables is not None)


def _c_params(rates: BatchRates, t_max: float, zg: float, dt_s: float,
              tol: float | None) -> np.ndarray:
    """The parameter vector of _crigid.integrate (the P_* order of host/sim/_crigid.c)."""
    c = rates.p.aero
    tab = rates.tables
    w = rates.wind[:, 0]
    log_wind = rates.log_wind
    hummel = rates.law == "hummel"
    vals = [1.0 if tab is not None else 0.0, 1.0 if rates.blend else 0.0,
            1.0 if log_wind else 0.0, rates.izz, rates.inv_ixx, rates.inv_m, rates.g,
            rates.d, rates.k, rates.cnr, w[0], w[1], w[2],
            rates.z0 if log_wind else 1.0, rates.log_ref if log_wind else 1.0,
            rates.lo, rates.hi, rates.bw, rates.cn90, rates.cdf, rates.k_cp,
            c.CRp, c.CMq, 0.5 * (c.CRp + c.CMq), rates.sqrt_dg,
            c.alpha0_rad if hummel else 0.0, c.CLa, c.CL0, c.CDa, c.CD0, c.CMa, c.CM0, c.CRr,
            t_max, zg, dt_s, -1.0 if tol is None else tol]
    if tab is not None:
        vals += [tab.u_lo, tab.u_hi, tab.ax_lo, tab.ax_hi, tab.al_lo, tab.al_hi]
    else:
        vals += [0.0] * 6
    return np.array(vals, dtype=float)


def _c_tables(rates: BatchRates) -> tuple | None:
    """FusedTables' precomputed arrays in the order _crigid.integrate takes them."""
    t = rates.tables
    if t is None:
        return None
    if t.clamp1 is None:
        lo, hi = np.full(3, t.u_lo), np.full(3, t.u_hi)
    else:
        lo, hi = np.ravel(t.clamp1[0]), np.ravel(t.clamp1[1])
    f8 = np.ascontiguousarray
    return (f8(t.union, dtype=float), f8(t.coef1, dtype=float), f8(t.left1, dtype=float),
            f8(lo, dtype=float), f8(hi, dtype=float),
            f8(t.ax_knots, dtype=float), f8(t.ax_left, dtype=float),
            f8(t.ax_row, dtype=np.int64), f8(t.al_piece, dtype=np.int64),
            f8(t.al_left, dtype=float), f8(t.patch, dtype=float))


def _integrate_c(rates: BatchRates, Y: np.ndarray, t_max: float, zg: float, dt_s: float,
                 h0: np.ndarray, tol: float | None) -> ColumnsResult:
    """integrate_columns' result for these columns, computed by host.sim._crigid."""
    N = Y.shape[1]
    t_end, x_end, y_end, z_max = (np.empty(N) for _ in range(4))
    landed = np.zeros(N, dtype=bool)
    n_steps = _crigid.integrate(np.ascontiguousarray(Y, dtype=float),
                                np.ascontiguousarray(h0, dtype=float),
                                _c_params(rates, t_max, zg, dt_s, tol), _c_tables(rates),
                                t_end, x_end, y_end, z_max, landed)
    return ColumnsResult(t_end=t_end, x_end=x_end, y_end=y_end, z_max=z_max, landed=landed,
                         n_steps=n_steps)


def _concat(parts: list[BatchResult]) -> BatchResult:
    cat = {k: np.concatenate([getattr(r, k) for r in parts])
           for k in ("distance_m", "flight_time_s", "landing_x_m", "landing_y_m", "lateral_m",
                     "max_height_m", "landed")}
    return BatchResult(**cat, dt_s=min(r.dt_s for r in parts),
                       n_steps=max(r.n_steps for r in parts))


def _batch_worker(args):
    cols, kw = args
    return simulate_batch(cols, **kw)


def _split(cols: dict, workers: int, kw: dict) -> BatchResult:
    """simulate_batch over ``workers`` equal shares of the columns: the first here, the
    others in forked processes at the same time."""
    import multiprocessing as mp
    from concurrent.futures import ProcessPoolExecutor

    n_all = len(cols["speed_mps"])
    edges = np.linspace(0, n_all, workers + 1).astype(int)
    chunks = [({k: v[a:b] for k, v in cols.items()}, kw) for a, b in itertools.pairwise(edges)]
    with ProcessPoolExecutor(workers - 1, mp_context=mp.get_context("fork")) as ex:
        futures = [ex.submit(_batch_worker, c) for c in chunks[1:]]
        parts = [_batch_worker(chunks[0])]
        parts += [f.result() for f in futures]
    return _concat(parts)


def simulate_batch(releases: Sequence[ReleaseState] | dict, env: Environment | None = None,
                   disc: DiscParams | str | None = None, faithful: bool = False,
                   dt_s: float = 0.02, tol: float | None = 1e-6,
                   aero_on: bool = True, workers: int = 1,
                   engine: str = "auto") -> BatchResult:
    """Integrate every release until ground contact (or env.t_max_s).

    ``releases``: a sequence of ReleaseState, or the dict of columns that
    ``release_arrays`` returns (arrays of equal length N; position_m (N, 3),
    wobble_rad_s (N, 2)), which skips building N objects.

    ``tol``: per-throw step control (relative and absolute tolerance of the
    embedded 3rd-order estimate of classic RK4 with FSAL, RMS over the state);
    ``dt_s`` is then the largest step. ``tol=None``: fixed steps of ``dt_s``.
    Either way no step exceeds 2 / (|H| / Ixx), the throw's nutation limit.
    ``workers`` > 1 splits the throws into that many equal shares: this process
    integrates the first, ``workers - 1`` forked processes the others (worth it
    from a few hundred throws on, on a machine with that many idle cores). Each
    throw's result depends on that throw alone, so the split changes no result.
    ``engine``: "c" (host.sim._crigid; RuntimeError if it is not built), "numpy"
    (integrate_columns) or "auto" (C where it is built). Either way a law the C
    engine does not implement (the seed law, ``aero_on=False``) is integrated by
    numpy. The engines agree to ~1e-12 m (tests/host/test_sim_batch_c.py).
    """
    if engine not in ENGINES:
        raise ValueError(f"engine must be one of {', '.join(ENGINES)}, got {engine!r}")
    if engine == "c" and _crigid is None:
        raise RuntimeError("engine 'c': host.sim._crigid is not built (no C compiler when "
                           "`pip install -e .` ran; rebuild: `python setup.py build_ext "
                           "--inplace`)")

    env = Environment() if env is None else env
    d = resolve_disc(disc)
    p = make_params(d, env, faithful, aero_on)
    cols = releases if isinstance(releases, dict) else release_arrays(releases)
    n_all = len(cols["speed_mps"])
    if workers > 1 and n_all >= 2 * workers:
        return _split(cols, workers, dict(env=env, disc=d, faithful=faithful, dt_s=dt_s,
                                          tol=tol, aero_on=aero_on, engine=engine))
    if not (dt_s > 0 and math.isfinite(dt_s)):
        raise ValueError(f"dt_s must be positive, got {dt_s}")
    if tol is not None and not (tol > 0 and math.isfinite(tol)):
        raise ValueError(f"tol must be positive or None, got {tol}")
    Y = initial_states(cols, p)
    N = Y.shape[1]
    zg = p.ground_z_m
    inv_ixx = 1.0 / p.ixx_kg_m2

    def cap(Yc):
        w = np.sqrt(Yc[9] ** 2 + Yc[10] ** 2 + Yc[11] ** 2) * inv_ixx
        return np.minimum(dt_s, 2.0 / np.maximum(w, 1e-300))

    h_cap0 = cap(Y)
    x0 = Y[0].copy()
    y0 = Y[1].copy()
    h0 = h_cap0 if tol is None else np.minimum(h_cap0, 0.01)
    rates = BatchRates(p)
    if engine != "numpy" and _crigid is not None and c_engine_supports(rates):
        res = _integrate_c(rates, Y, float(env.t_max_s), zg, dt_s, h0, tol)
    else:
        res = integrate_columns(rates, Y, float(env.t_max_s), zg, cap, h0, tol)
    xl, yl = res.x_end, res.y_end
    dist = np.hypot(xl - x0, yl - y0)
    return BatchResult(distance_m=dist, flight_time_s=res.t_end, landing_x_m=xl,
                       landing_y_m=yl, lateral_m=yl - y0, max_height_m=res.z_max - zg,
                       landed=res.landed, dt_s=float(np.min(h_cap0)) if N else dt_s,
                       n_steps=res.n_steps)
