"""Classic RK4 at a fixed step over a batch of columns, every grid point kept.

``rk4_grid(Y, h, n_t, p, engine)`` integrates the rigid model's (12, N) columns
(position, velocity, disc axis, angular momentum; host.sim.batch.initial_states)
for n_t grid points (n_t - 1 steps of h) and returns the states at every point
(n_t, 12, N) and the rates there (n_t, 7, N): the acceleration (3), the
transverse body rate (3) and the spin (1), outputs 0-2, 9-11 and 12 of
``host.sim.rigid.core_rates``. This is what the flight reconstruction
(host.flight.reconstruct.simulate_features) simulates at each fit iteration.

Engines, as in host.sim.batch: ``"c"`` is host.sim._crigid.rk4_fixed (the
batch integrator's compiled derivative, one column at a time with the GIL
released; laws "hummel" and "tables" with aerodynamics on), ``"numpy"`` the
same stages with ``core_rates`` vectorised across columns, ``"auto"`` C where
it is built and implements the law. The engines differ only where libm's
atan2, sin, cos, log differ from numpy's in the last bit
(tests/host/test_fixed_rk4.py gives the measured difference). No finiteness
check: a column that is not finite stays so and leaves the others alone.
"""

from __future__ import annotations

import numpy as np

from host.sim.aero import ARRAY
from host.sim.batch import _c_params, _c_tables, c_engine_supports
from host.sim.batch_rates import BatchRates
from host.sim.rigid import core_rates
from host.sim.types import RigidParams

try:
    from host.sim import _crigid
except ImportError:                  # not built (no C compiler at install): numpy only
    _crigid = None  # type: ignore[assignment]

ENGINES = ("auto", "c", "numpy")

# the compiled engine's inputs for the last parameter set (a fit calls with one p)
_last: list = []


def _c_inputs(p: RigidParams) -> tuple[np.ndarray, tuple | None] | None:
    """(params, tables) of _crigid for p, or None when C does not implement its law."""
    if _last and _last[0] is p:
        return _last[1]
    rates = BatchRates(p)
    got = None
    if c_engine_supports(rates):
        got = (_c_params(rates, 0.0, 0.0, 0.0, None), _c_tables(rates))
    _last[:] = [p, got]
    return got


def uses_c(p: RigidParams, engine: str = "auto") -> bool:
    """Whether rk4_grid integrates these parameters in C with this engine choice."""
    if engine not in ENGINES:
        raise ValueError(f"engine must be one of {', '.join(ENGINES)}, got {engine!r}")
    if engine == "c" and _crigid is None:
        raise RuntimeError("engine 'c': host.sim._crigid is not built (no C compiler when "
                           "`pip install -e .` ran; rebuild: `python setup.py build_ext "
                           "--inplace`)")
    return engine != "numpy" and _crigid is not None and _c_inputs(p) is not None


def _deriv(Y: np.ndarray, p: RigidParams):
    out = core_rates(Y[2], Y[3], Y[4], Y[5], Y[6], Y[7], Y[8], Y[9], Y[10], Y[11], p, ARRAY)
    d = np.stack([Y[3], Y[4], Y[5], out[0], out[1], out[2], out[3], out[4], out[5],
                  out[6], out[7], out[8]])
    return d, out


def _rk4_numpy(Y: np.ndarray, h: float, n_t: int, p: RigidParams,
               states: np.ndarray, rates: np.ndarray) -> None:
    with np.errstate(all="ignore"):
        for i in range(n_t):
            k1, out = _deriv(Y, p)
            states[i] = Y
            rates[i, 0:3] = out[0:3]
            rates[i, 3:6] = out[9:12]
            rates[i, 6] = out[12]
            if i == n_t - 1:
                break
            k2, _ = _deriv(Y + 0.5 * h * k1, p)
            k3, _ = _deriv(Y + 0.5 * h * k2, p)
            k4, _ = _deriv(Y + h * k3, p)
            Y = Y + (h / 6.0) * (k1 + 2.0 * k2 + 2.0 * k3 + k4)


def rk4_grid(Y: np.ndarray, h: float, n_t: int, p: RigidParams,
             engine: str = "auto") -> tuple[np.ndarray, np.ndarray]:
    """(states (n_t, 12, N), rates (n_t, 7, N)) from the columns Y (12, N), step h."""
    if n_t < 1:
        raise ValueError(f"n_t must be at least 1, got {n_t}")
    Y = np.ascontiguousarray(Y, dtype=float)
    if Y.ndim != 2 or Y.shape[0] != 12:
        raise ValueError(f"Y must be (12, N), got {Y.shape}")
    N = Y.shape[1]
    states = np.empty((n_t, 12, N))
    rates = np.empty((n_t, 7, N))
    if uses_c(p, engine):
        params, tables = _c_inputs(p)  # type: ignore[misc]
        _crigid.rk4_fixed(Y, float(h), int(n_t), params, tables, states, rates)
    else:
        _rk4_numpy(Y, h, n_t, p, states, rates)
    return states, rates
