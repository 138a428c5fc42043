"""Flight reconstruction: the rigid model's release state fitted to one recorded flight.

The fitted parameters are the release speed, launch angle, pitch, roll and
spin, the accelerometer's zero-g offset along the disc axis (a nuisance with
its prior) and the release height (a prior only: nothing the sensors see in
the air depends on it; the measured flight time bounds it from below, the
catch cannot come after the landing). The heading is free (no wind: the
flight does not depend on it). What is compared, per window of the flight
(host.flight.airdata): the normal and in-plane specific force, the roll and
pitch rates in the flight frame times the in-plane force, the turning of the
in-plane force's line, the spin (gz where it is not clipped, otherwise the
spin estimate as a constraint on the simulated mean spin) and, where the
recording has a magnetometer, the field along the disc axis (n . B + offset,
B and the offset solved linearly: it gives the throw's azimuth from magnetic
north and the field's dip). These features do not depend on the spin phase,
which the model cannot predict over a whole flight.

The simulations are the rigid model's own equations (``host.sim.rigid.core_rates``
with the disc's law) integrated by classic RK4 on a fixed grid, vectorised
across columns: the base release and one column per perturbed parameter in
one call, so each least-squares iteration costs one batch
(``scipy.optimize.least_squares``, dogbox, bounds; the best start of each
sign of roll fitted side by side, stacked). The start is the air data's speed
and angle of attack at release with the best launch angle and roll of a
coarse batch grid.

The covariance is (J^T J)^-1 of the sigma-weighted residuals, scaled by the
reduced chi-square when that exceeds 1; a fit is flagged poor when the
reduced chi-square exceeds POOR_CHI2, a parameter ends on a bound, or the
solver did not converge. docs/ingest.md ("Air data and flight
reconstruction") describes the method and its measured accuracy.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field

import numpy as np
from scipy.optimize import least_squares

from host.flight import wobble as wobble_mod
from host.flight.airdata import (
    ACC_BIAS_SIGMA_MPS2,
    MIN_WINDOW_SAMPLES,
    AirData,
    air_data,
    body_rates,
)
from host.flight.reconstruct_mag import (
    MIN_MAG_WINDOWS,
    axial_offset_at_rest,
    field_values,
    mag_fit,
    mag_measured,
    mag_rms,
)
from host.flight.reconstruct_mag import PRIOR_T as MAG_PRIOR_T
from host.recording import Recording
from host.sim.batch import initial_states
from host.sim.discs import DiscParams, resolve_disc
from host.sim.fixed_rk4 import rk4_grid
from host.sim.types import Environment, ReleaseState, RigidParams, make_params

PARAMS = ("speed_mps", "launch_angle_rad", "pitch_rad", "roll_rad", "spin_rad_s",
          "acc_bias_z_mps2", "height_m")
N_DYN = 5                          # parameters that need a simulation
#: release height prior (m): a hand's height at release; not observable in the air
HEIGHT_PRIOR_M = (1.0, 0.3)
#: the catch cannot come after the landing: a one-sided residual, this sigma (m)
LANDING_SIGMA_M = 0.02
#: reduced chi-square above which a fit is flagged poor (residuals twice their sigmas, rms)
POOR_CHI2 = 4.0
#: fewest feature windows a fit needs; a flight too short for that many windows of one
#: spin turn is cut into MIN_WINDOWS windows of at least SHORT_WINDOW_TURNS of a turn
MIN_WINDOWS = 3
SHORT_WINDOW_TURNS = 0.5
#: floors of the feature sigmas (model and timing error the statistics do not see)
FORCE_FLOOR_MPS2 = 0.05
RATE_FLOOR_RAD_S = 0.01
PHASE_FLOOR_RAD = 0.01
#: floor of the spin prior's sigma, relative (when gz is clipped)
SPIN_PRIOR_REL = 0.005
#: the other sign of roll is reported as not excluded within this chi-square difference
AMBIGUOUS_DCHI2 = 4.0
#: the RK4 grid: at most MAX_STEP_S, and NUTATION_STEP_RAD of the nutation per step (RK4
#: damps the nutation above ~2 rad per step and the spin then drifts)
MAX_STEP_S = 0.025
NUTATION_STEP_RAD = 1.8
#: a solver stopped at its batch limit is still converged when the Gauss-Newton step
#: left is shorter than this many sigmas (the polish's tolerances are tighter than that)
CONVERGED_STEP_SIGMA = 0.3
#: most batches of the stacked pair's fit and of its polish
PAIR_NFEV = 25
POLISH_NFEV = 30
#: the start's grid (one batch): the air data's speed times START_SPEEDS (the speed at
#: release is extrapolated over the first 0.1 s, where a fast throw at a high angle of
#: attack slows quickly: speed and launch angle trade), launch angles and rolls
START_SPEEDS = (0.92, 1.0, 1.08)
START_LAUNCHES_DEG = tuple(float(a) for a in np.arange(-6.0, 25.0, 2.0))
START_ROLLS_DEG = (-30.0, -15.0, -5.0, 5.0, 15.0, 30.0)
#: release columns whose simulations are kept
CACHE_ROWS = 8
#: long flights are fitted over growing spans (continuation): first the windows that end
#: within FIRST_SPAN_S of the release, then spans SPAN_GROWTH times longer, then the whole
#: flight, each stage started from the last (at most STAGE_NFEV batches per stage). The
#: late, stalled part of a long flight depends on the release so nonlinearly that a
#: start from the air data alone ended in local minima (bench flights 8, 40, 79: reduced
#: chi-square 3-30 where the truth gives 1)
FIRST_SPAN_S = 2.0
SPAN_GROWTH = 1.6
STAGE_NFEV = 10
#: spin prior's floor (relative) in a partial stage: the estimate is the flight's mean,
#: which a part of the flight need not have
STAGE_SPIN_PRIOR_REL = 0.05
#: the wobble at release (release_wobble): the two lines are fitted to at least this many
#: samples after the release, over host.flight.wobble.EARLY_S or longer at a slow rate
WOBBLE_SAMPLES = 10
#: the step of the wobble's forward differences (its covariance, _wobble_covariance)
WOBBLE_STEP_RAD_S = 0.1
#: forward-difference steps of the dynamic parameters
_STEPS = np.array([0.02, math.radians(0.1), math.radians(0.1), math.radians(0.1), 0.05])
_LO = np.array([3.0, math.radians(-30), math.radians(-40), math.radians(-75), -300.0,
                -3.0, 0.0])
_HI = np.array([45.0, math.radians(60), math.radians(80), math.radians(75), 300.0, 3.0, 3.0])


@dataclass(frozen=True)
class Reconstruction:
    """One flight's fitted release state, its sigmas and the fit's quality."""

    status: str                       # "ok" | "poor" | "skipped"
    attitude: str                     # from the air data: upright / inverted / rolling / unknown
    reason: str
    values: dict = field(default_factory=dict)     # PARAMS -> value (SI)
    sigmas: dict = field(default_factory=dict)     # PARAMS -> 1 sigma
    observable: dict = field(default_factory=dict)  # PARAMS -> "fitted" | "prior" | ...
    residual_rms: dict = field(default_factory=dict)   # channel -> rms (SI)
    chi2_dof: float = math.nan
    n_windows: int = 0
    nfev: int = 0
    elapsed_s: float = 0.0
    measured_time_s: float = math.nan
    air: AirData | None = None
    cov: np.ndarray | None = None                  # covariance of PARAMS (SI)

    @property
    def ok(self) -> bool:
        return self.status in ("ok", "poor")

    @property
    def aoa_rad(self) -> float:
        """Angle of attack at release, pitch - launch with roll 0 (conventions);
        with roll, the angle between the velocity and the disc plane."""
        if not self.ok:
            return math.nan
        return release_aoa(self.values["launch_angle_rad"], self.values["pitch_rad"],
                           self.values["roll_rad"])

    @property
    def aoa_sigma_rad(self) -> float:
        """From the covariance of launch angle, pitch and roll (strongly correlated: the
        angle of attack is known better than either)."""
        if not self.ok or self.cov is None:
            return math.nan
        v = self.values
        x = np.array([v["launch_angle_rad"], v["pitch_rad"], v["roll_rad"]])
        g = np.empty(3)
        for k in range(3):
            e = np.zeros(3)
            e[k] = 1e-6
            g[k] = (release_aoa(*(x + e)) - release_aoa(*(x - e))) / 2e-6
        c = self.cov[1:4, 1:4]
        return float(math.sqrt(max(float(g @ c @ g), 0.0)))

    def release_state(self, heading_rad: float = 0.0) -> ReleaseState:
        """The fitted release as the simulator's input (height: the prior / bound)."""
        if not self.ok:
            raise ValueError(f"no reconstruction: {self.reason}")
        v = self.values
        return ReleaseState(speed_mps=v["speed_mps"], launch_angle_rad=v["launch_angle_rad"],
                            pitch_rad=v["pitch_rad"], roll_rad=v["roll_rad"],
                            spin_rad_s=v["spin_rad_s"], heading_rad=heading_rad,
                            position_m=(0.0, 0.0, v["height_m"]))


def release_aoa(launch_rad: float, pitch_rad: float, roll_rad: float) -> float:
    """Angle between the release velocity and the disc plane (+ air on the underside)."""
    n = np.array([-math.sin(pitch_rad) * math.cos(roll_rad), -math.sin(roll_rad),
                  math.cos(pitch_rad) * math.cos(roll_rad)])
    v = np.array([math.cos(launch_rad), 0.0, math.sin(launch_rad)])
    return math.asin(max(-1.0, min(1.0, -float(v @ n))))


# --- the batch simulation of features -----------------------------------------------------


@dataclass(frozen=True)
class Grid:
    """The fixed RK4 grid from release to the catch and the window-averaging matrix."""

    t_s: np.ndarray             # (n_t,) from 0
    dt_s: float
    avg: np.ndarray             # (n_windows, n_t) rows sum to 1
    centre: np.ndarray          # (n_windows, n_t) linear interpolation at the centres


def make_grid(t_lo: np.ndarray, t_hi: np.ndarray, t_end_s: float, spin_rad_s: float,
              p: RigidParams) -> Grid:
    nut = p.izz_kg_m2 / p.ixx_kg_m2 * max(abs(spin_rad_s), 1.0)
    dt = min(MAX_STEP_S, NUTATION_STEP_RAD / nut)
    n = max(2, math.ceil(t_end_s / dt))
    dt = t_end_s / n
    t = np.arange(n + 1) * dt
    avg = np.zeros((t_lo.size, t.size))
    for k, (a, b) in enumerate(zip(t_lo, t_hi, strict=True)):
        sel = (t >= a) & (t <= b)
        if not sel.any():
            sel[np.argmin(np.abs(t - 0.5 * (a + b)))] = True
        avg[k, sel] = 1.0 / np.count_nonzero(sel)
    centre = np.zeros_like(avg)
    tc = np.clip(0.5 * (t_lo + t_hi), 0.0, t[-1])
    i = np.minimum((tc / dt).astype(int), t.size - 2)
    u = (tc - t[i]) / dt
    centre[np.arange(tc.size), i] = 1.0 - u
    centre[np.arange(tc.size), i + 1] += u
    return Grid(t, dt, avg, centre)


def _columns(x: np.ndarray, wobble_rad_s: tuple[float, float] = (0.0, 0.0)
             ) -> dict[str, np.ndarray]:
    """Release columns (host.sim.batch layout) for a (N_DYN, N) parameter block, all with
    the wobble ``wobble_rad_s`` (body rates about the flight frame's x and y)."""
    n = x.shape[1]
    return {"speed_mps": x[0], "launch_angle_rad": x[1], "pitch_rad": x[2], "roll_rad": x[3],
            "spin_rad_s": x[4], "heading_rad": np.zeros(n),
            "position_m": np.zeros((n, 3)),
            "wobble_rad_s": np.tile(np.asarray(wobble_rad_s, dtype=float), (n, 1))}


def _features_of(Y: np.ndarray, out: np.ndarray,
                 p: RigidParams) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(..., 5, N): normal force, in-plane force |f_x|, p, q and spin at the states
    Y (..., 12, N), with the rates ``out`` (..., 7, N): acceleration, transverse rate, spin;
    and the flight frame's x (the in-plane force's direction, negated) and the axis."""
    n = Y[..., 6:9, :] / np.linalg.norm(Y[..., 6:9, :], axis=-2, keepdims=True)
    f = out[..., 0:3, :].copy()
    f[..., 2, :] += p.g_mps2
    u = Y[..., 3:6, :] - np.asarray(p.wind_mps, dtype=float)[:, None]
    up = u - np.sum(u * n, axis=-2, keepdims=True) * n
    xf = up / np.maximum(np.linalg.norm(up, axis=-2, keepdims=True), 1e-12)
    wt = out[..., 3:6, :]
    fx = np.sum(f * xf, axis=-2)
    # the accelerometer sees the in-plane force's size and direction: along -x below the
    # angle of attack where CX changes sign (about 27 deg for the wind-tunnel disc), along x
    # above it; the phase follows the direction
    xf = xf * np.where(fx > 0.0, -1.0, 1.0)[..., None, :]
    yf = np.cross(n, xf, axis=-2)
    # the rates are compared times the in-plane force's size (host.flight.reconstruct
    # ._measured): the flight frame turns over where that force changes sign, and rates
    # in it jump there, while |f_x| (p, q) does not
    fa = np.abs(fx)
    return np.stack([np.sum(f * n, axis=-2), fa, fa * np.sum(wt * xf, axis=-2),
                     fa * np.sum(wt * yf, axis=-2), out[..., 6, :]], axis=-2), xf, n


def _phase(xf: np.ndarray, n: np.ndarray, r: np.ndarray, h: float) -> np.ndarray:
    """(n_t, N): the flight frame's x turned about the axis (from a frame that does not
    turn about it) minus the integrated spin, from release."""
    cr = np.cross(xf[:-1], xf[1:], axis=-2)
    turn = np.arctan2(np.sum(n[:-1] * cr, axis=-2), np.sum(xf[:-1] * xf[1:], axis=-2))
    # the turn of the in-plane force's line, not of its direction: where the force
    # changes sign (CX = 0) x turns over by pi, whose sign a perturbation can decide
    # either way; mod pi the phase goes through it continuously (the residuals compare
    # phases mod pi too)
    turn = np.mod(turn + 0.5 * np.pi, np.pi) - 0.5 * np.pi
    spin = 0.5 * h * (r[:-1] + r[1:])
    out = np.zeros(r.shape)
    out[1:] = np.cumsum(turn - spin, axis=0)
    return out


#: the RK4 grid's engine (host.sim.fixed_rk4): "auto" (C where built), "c" or "numpy"
RK4_ENGINE = "auto"


def simulate_features(x_dyn: np.ndarray, grid: Grid, p: RigidParams,
                      wobble_rad_s: tuple[float, float] = (0.0, 0.0)
                      ) -> tuple[np.ndarray, np.ndarray]:
    """Window-averaged features (n_windows, 9, N: those of _features_of, the phase at
    the centres and the axis in the world frame, heading 0) and the height change at
    the grid's end (N,) for the (N_DYN, N) release columns: classic RK4, fixed step
    (host.sim.fixed_rk4.rk4_grid with RK4_ENGINE), all released with ``wobble_rad_s``."""
    Y = initial_states(_columns(x_dyn, wobble_rad_s), p)
    h = grid.dt_s
    states, rates = rk4_grid(Y, h, grid.t_s.size, p, RK4_ENGINE)
    with np.errstate(all="ignore"):
        feats, xf, n = _features_of(states, rates, p)
    win = np.einsum("wt,tfn->wfn", grid.avg, feats)
    phase = grid.centre @ _phase(xf, n, rates[:, 6], h)
    axis = np.einsum("wt,tcn->wcn", grid.avg, states[:, 6:9])
    axis /= np.linalg.norm(axis, axis=1, keepdims=True)
    win = np.concatenate([win, phase[:, None], axis], axis=1)
    return win, states[-1, 2] - states[0, 2]


# --- the fit ------------------------------------------------------------------------------


@dataclass
class _Problem:
    grid: Grid
    p: RigidParams
    meas: np.ndarray            # (n_windows, 5) measured features, NaN = not used
    sig: np.ndarray             # (n_windows, 5)
    spin_prior: tuple[float, float] | None   # (mean spin, sigma) when gz is not used
    bias_sigma: float
    height_prior: tuple[float, float]
    mag: np.ndarray | None = None         # (n_windows, 2): field along the axis and sigma
    mag_prior: tuple[float, float] = MAG_PRIOR_T    # its axial offset's prior (T)
    wobble: tuple[float, float] = (0.0, 0.0)        # measured wobble at release (rad/s)
    wobble_sigma: float = 0.0                       # its sigma, per component (rad/s)
    nfev: int = 0
    _cache: dict = field(default_factory=dict)

    def evaluate(self, x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Residuals and Jacobian at one parameter vector (one batch)."""
        return self.evaluate_many(x[None, :])[0]

    def evaluate_many(self, X: np.ndarray) -> list[tuple[np.ndarray, np.ndarray]]:
        """Residuals and forward-difference Jacobians at the rows of X, all simulated in
        one batch (the base and one perturbed column per dynamic parameter each); the
        simulations of the last few release columns are kept, so a row asked for again
        (the solver's accepted point, the start of a polish) costs no batch."""
        m = N_DYN + 1
        keys = [x[:N_DYN].tobytes() for x in X]
        sims = {k: self._cache[k] for k in keys if k in self._cache}
        todo = [s for s, k in enumerate(keys) if k not in sims]
        if todo:
            cols = np.repeat(X[todo, :N_DYN].T, m, axis=1)
            for s in range(len(todo)):
                for j in range(N_DYN):
                    cols[j, s * m + j + 1] += _STEPS[j]
            win, dz = simulate_features(cols, self.grid, self.p, self.wobble)
            self.nfev += 1
            for s, row in enumerate(todo):
                sims[keys[row]] = (win[:, :, s * m:(s + 1) * m], dz[s * m:(s + 1) * m])
                self._cache[keys[row]] = sims[keys[row]]
            while len(self._cache) > CACHE_ROWS:
                self._cache.pop(next(iter(self._cache)))
        out = []
        for x, k in zip(X, keys, strict=True):
            win, dz = sims[k]
            r0 = self._residuals(x, win[:, :, 0], dz[0])
            J = np.empty((r0.size, x.size))
            for j in range(N_DYN):
                J[:, j] = (self._residuals(x, win[:, :, j + 1], dz[j + 1]) - r0) / _STEPS[j]
            for j in (5, 6):                 # bias and height: no simulation needed
                e = np.zeros_like(x)
                e[j] = 1e-3
                J[:, j] = (self._residuals(x + e, win[:, :, 0], dz[0]) - r0) / 1e-3
            out.append((r0, J))
        return out

    def head(self, n_windows: int, t_lo: np.ndarray, t_hi: np.ndarray,
             spin_rad_s: float) -> _Problem:
        """The same problem over the first ``n_windows`` windows only (a stage of the
        continuation), simulated to the end of the last of them."""
        grid = make_grid(t_lo[:n_windows], t_hi[:n_windows], float(t_hi[n_windows - 1]),
                         spin_rad_s, self.p)
        prior = self.spin_prior
        if prior is not None:
            prior = (prior[0], max(prior[1], STAGE_SPIN_PRIOR_REL * abs(prior[0])))
        mag = None
        if self.mag is not None:
            mag = self.mag[:n_windows]
            if np.count_nonzero(np.isfinite(mag[:, 0])) < MIN_MAG_WINDOWS:
                mag = None
        return _Problem(grid, self.p, self.meas[:n_windows], self.sig[:n_windows], prior,
                        self.bias_sigma, self.height_prior, mag, self.mag_prior, self.wobble)

    def simulated(self, x: np.ndarray) -> np.ndarray:
        """The window features (n_windows, 6) simulated for ``x`` (from the cache)."""
        key = x[:N_DYN].tobytes()
        if key not in self._cache:
            self.evaluate_many(x[None, :])
        return self._cache[key][0][:, :, 0]

    def _phase_residuals(self, sim_phase: np.ndarray, raw: bool = False) -> np.ndarray:
        """The change of the measured phase from window to window against the simulated
        change, wrapped: a rate, so that a small error of spin does not wrap the
        residual over a long flight (the phase itself is known only up to a constant)."""
        m = self.meas[:, 5]
        ok = np.flatnonzero(np.isfinite(m))
        if ok.size < 3:
            return np.zeros(0)
        a, b = ok[:-1], ok[1:]
        d = (m[b] - m[a]) - (sim_phase[b] - sim_phase[a])
        # mod pi: the measured in-plane force turns over where CX changes sign, as the
        # simulated line does not (_phase)
        if raw:
            return 0.5 * np.angle(np.exp(2j * d))
        # sin: periodic and smooth (a wrapped difference jumps, which made the forward
        # differences, and so the sigmas, absurd for an outlying window)
        return 0.5 * np.sin(2.0 * d) / np.hypot(self.sig[a, 5], self.sig[b, 5])

    def spin_slope(self, sim_gz: np.ndarray) -> tuple[float, np.ndarray]:
        """The measured spin's change per second beyond the simulated one (a nuisance,
        solved linearly: the disc's spin damping is the least known of its coefficients,
        and a recorder bolted on adds to it) and the window times from their weighted
        mean; (0, tau) when fewer than 3 windows have gz."""
        t = self.grid.centre @ self.grid.t_s
        d = self.meas[:, 4] - sim_gz
        ok = np.isfinite(d)
        tau = np.zeros_like(t)
        if np.count_nonzero(ok) < 3:
            return 0.0, tau
        w = 1.0 / self.sig[ok, 4] ** 2
        tau = t - float(np.sum(w * t[ok]) / np.sum(w))
        return float(np.sum(w * d[ok] * tau[ok]) / np.sum(w * tau[ok] ** 2)), tau

    def _residuals(self, x: np.ndarray, sim: np.ndarray, dz: float) -> np.ndarray:
        pred = sim[:, :5].copy()
        pred[:, 0] += x[5]               # the measured normal force includes the bias
        c, tau = self.spin_slope(sim[:, 4])
        pred[:, 4] += c * tau
        res = (self.meas[:, :5] - pred) / self.sig[:, :5]
        out = [res[np.isfinite(res)], self._phase_residuals(sim[:, 5])]
        if self.spin_prior is not None:
            mean_spin = float(np.mean(sim[:, 4]))
            out.append(np.array([(mean_spin - self.spin_prior[0]) / self.spin_prior[1]]))
        if self.mag is not None:
            out.append(mag_fit(self.mag, sim[:, 6:9], self.mag_prior)[0])
        h0, sh = self.height_prior
        # catch <= landing: the disc is still above the ground at the catch; one-sided,
        # smoothed over LANDING_SIGMA_M (min(above, 0) has a kink where the solver's
        # linear model switches the wall on and off: bench flight 58 stopped on it at
        # reduced chi-square 2.8 with the truth at 0.3)
        above = x[6] + dz
        wall = 0.5 * (above - math.hypot(above, LANDING_SIGMA_M))
        out.append(np.array([x[5] / self.bias_sigma, (x[6] - h0) / sh,
                             wall / LANDING_SIGMA_M]))
        return np.concatenate(out)


def _measured(air: AirData) -> tuple[np.ndarray, np.ndarray]:
    """Measured features and sigmas (n_windows, 6): f_n, |f_x|, |f_x| p, |f_x| q, gz and
    the phase. The roll and pitch rates are taken times the in-plane force: where it
    vanishes the flight frame's direction, and so what p and q mean, is undefined, and
    the product goes through zero smoothly (its sigma: |f_x| times the rates' sigma,
    which includes the direction's uncertainty sigma_|A| / |A|, and |(p, q)| times
    the force's)."""
    f = air.features
    fa = f.f_inplane_mps2
    # and the size of the in-plane force known to its floored sigma: times |(p, q)|
    s_pq = np.hypot(fa * np.hypot(f.pq_sigma_rad_s, RATE_FLOOR_RAD_S),
                    np.hypot(f.p_rad_s, f.q_rad_s) * np.hypot(f.f_inplane_sigma_mps2,
                                                               FORCE_FLOOR_MPS2))
    meas = np.stack([f.f_normal_mps2, fa, fa * f.p_rad_s, fa * f.q_rad_s, f.spin_rad_s,
                     f.phase_rad], axis=1)
    sig = np.stack([np.hypot(f.f_normal_sigma_mps2, FORCE_FLOOR_MPS2),
                    np.hypot(f.f_inplane_sigma_mps2, FORCE_FLOOR_MPS2),
                    np.hypot(s_pq, RATE_FLOOR_RAD_S * FORCE_FLOOR_MPS2),
                    np.hypot(s_pq, RATE_FLOOR_RAD_S * FORCE_FLOOR_MPS2),
                    np.hypot(f.spin_sigma_rad_s, RATE_FLOOR_RAD_S),
                    np.hypot(f.phase_sigma_rad, PHASE_FLOOR_RAD)], axis=1)
    bad = ~(np.isfinite(sig) & (sig > 0))
    meas = np.where(bad, np.nan, meas)
    return meas, np.where(bad, 1.0, sig)


def _warm_start(prob: _Problem, v0: float, a0: float, spin: float) -> list[np.ndarray]:
    """The best of a coarse grid of speeds, launch angles and rolls about the air data's
    speed, at its angle of attack (one batch), and the best with the other sign of roll: a turn of
    the flight path can be traded against a small change of spin when gz is clipped."""
    V, L, R = (g.ravel() for g in np.meshgrid(v0 * np.asarray(START_SPEEDS),
                                               np.radians(START_LAUNCHES_DEG),
                                               np.radians(START_ROLLS_DEG), indexing="ij"))
    # pitch such that the angle of attack at release is a0 with this roll
    P = L + np.arcsin(np.clip(math.sin(a0) / np.cos(R), -1.0, 1.0))
    cols = np.stack([V, L, P, R, np.full(L.size, spin)])
    win, dz = simulate_features(cols, prob.grid, prob.p, prob.wobble)
    prob.nfev += 1
    if prob.spin_prior is not None:
        # the estimate is the mean over the flight: the release spin is larger by the decay
        cols[4] *= spin / np.mean(win[:, 4, :], axis=0)
    base = np.array([0.0, 0.0, 0.0, 0.0, 0.0, 0.0, prob.height_prior[0]])
    costs = []
    for k in range(L.size):
        x = base.copy()
        x[:N_DYN] = cols[:, k]
        r = prob._residuals(x, win[:, :, k], dz[k])
        costs.append(float(np.dot(r, r)) if np.all(np.isfinite(r)) else math.inf)
    order = np.argsort(costs)
    first = int(order[0])
    other = next(int(k) for k in order if np.sign(R[k]) != np.sign(R[first]))
    starts = []
    for k in (first, other):
        x = base.copy()
        x[:N_DYN] = cols[:, k]
        starts.append(np.clip(x, _LO + 1e-6, _HI - 1e-6))
    return starts


def _stacked(prob: _Problem, starts: list[np.ndarray], max_nfev: int, xtol: float,
             ftol: float):
    """Both starts fitted as one least-squares problem (stacked parameters,
    block-diagonal Jacobian: one batch per iteration for both); the solver's result
    and the two parameter vectors."""
    k = len(PARAMS)

    def split(z):
        return np.stack([z[:k], z[k:]])

    def fun(z):
        return np.concatenate([r for r, _ in prob.evaluate_many(split(z))])

    def jac(z):
        (ra, Ja), (rb, Jb) = prob.evaluate_many(split(z))
        J = np.zeros((ra.size + rb.size, 2 * k))
        J[:ra.size, :k] = Ja
        J[ra.size:, k:] = Jb
        return J

    sol = least_squares(fun, np.concatenate(starts), jac=jac,
                        bounds=(np.tile(_LO, 2), np.tile(_HI, 2)), x_scale="jac",
                        method="dogbox", xtol=xtol, ftol=ftol, max_nfev=max_nfev)
    return sol, list(split(sol.x))


def _fit_pair(prob: _Problem, starts: list[np.ndarray]):
    """Both starts fitted side by side (_stacked), then each polished on its own.
    Returns the better one's solver result (x, cost, status, message) and the other's
    (x, cost)."""
    _, xs = _stacked(prob, starts, PAIR_NFEV, 1e-4, 1e-3)
    # each polished on its own: stacked, the two shared one trust region, and a start
    # still far from its minimum kept the steps of the other short (bench flights 9, 21:
    # the polish stopped at its limit 1.4-1.8 sigma from the minimum, which a single
    # polish reached in 3-4 batches)
    pols = [_polish(prob, x) for x in xs]
    order = np.argsort([p.cost for p in pols])
    best, other = pols[order[0]], pols[order[1]]
    return best, (other.x, float(other.cost))


def _polish(prob: _Problem, x0: np.ndarray):
    return least_squares(lambda x: prob.evaluate(x)[0], x0, jac=lambda x: prob.evaluate(x)[1],
                         bounds=(_LO, _HI), x_scale="jac", method="trf", xtol=1e-5,
                         ftol=1e-5, max_nfev=POLISH_NFEV)


def spans(t_hi_s: np.ndarray) -> list[int]:
    """Window counts of the continuation's stages (the last: all windows)."""
    n = int(t_hi_s.size)
    out: list[int] = []
    span = FIRST_SPAN_S
    while True:
        k = int(np.searchsorted(t_hi_s, span, side="right"))
        if k >= n or (t_hi_s[-1] - span) < 0.25 * span:
            break
        if k >= MIN_WINDOWS and (not out or k > out[-1]):
            out.append(k)
        span *= SPAN_GROWTH
    return [*out, n]


def reconstruct(rec: Recording, release_s: float, catch_s: float, spin_rad_s: float,
                spin_sigma_rad_s: float, disc: DiscParams | str | None = None,
                env: Environment | None = None, trim_s: float = 0.1,
                height_prior_m: tuple[float, float] = HEIGHT_PRIOR_M,
                acc_bias_sigma_mps2: float = ACC_BIAS_SIGMA_MPS2,
                offset_m=None, use_mag: bool = True,
                use_wobble: bool = True) -> Reconstruction:
    """Fit the release state of the flight released at ``release_s`` and caught (or
    landed) at ``catch_s`` in ``rec`` (disc frame, gyro bias removed); the
    magnetometer's axis measurement enters where the recording has one (and
    ``use_mag``); the wobble at release measured by the gyro (release_wobble) is
    given to the simulations (``use_wobble``)."""
    t0 = time.perf_counter()
    dur = catch_s - release_s
    skip = _skipped_factory(dur)
    if not (math.isfinite(spin_rad_s) and abs(spin_rad_s) > 1.0):
        return skip("unknown", "no spin estimate")
    trim = min(trim_s, 0.25 * max(dur, 0.0))
    i = int(np.searchsorted(rec.t_s, release_s + trim, side="left"))
    j = int(np.searchsorted(rec.t_s, catch_s - trim, side="right"))
    if j - i < 8:
        return skip("unknown", f"too few samples in the air ({max(j - i, 0)})")
    d = resolve_disc(disc)
    p = make_params(d, env)
    part = rec.slice(i, j)
    air = air_data(part, release_s, spin_rad_s, d, p.rho_kg_m3, offset_m, acc_bias_sigma_mps2)
    short = _short_window_s(part, spin_rad_s)
    if air.attitude == "upright" and np.count_nonzero(air.valid) < MIN_WINDOWS and short:
        # a short or slow flight: MIN_WINDOWS shorter windows (down to SHORT_WINDOW_TURNS
        # of a spin turn; their fits' sigmas grow as the offset and the turning force
        # separate less well over less of a turn)
        air = air_data(part, release_s, spin_rad_s, d, p.rho_kg_m3, offset_m,
                       acc_bias_sigma_mps2, window_s=short)
    if air.attitude != "upright":
        return skip(air.attitude, air.reason or "not an upright flight", air)
    v0, _, a0, _ = air.at_release()
    if not (math.isfinite(v0) and math.isfinite(a0)):
        return skip(air.attitude, "the air data cannot be inverted (angle of attack outside "
                    "the disc's tables)", air)
    meas, sig = _measured(air)
    f = air.features
    if np.count_nonzero(air.valid) < MIN_WINDOWS:
        return skip(air.attitude, f"too few samples in the air for a fit ({len(f)} windows, "
                    f"{np.count_nonzero(air.valid)} usable; {MIN_WINDOWS} needed)", air)
    use_gz = np.count_nonzero(np.isfinite(meas[:, 4])) >= max(2, len(f) // 2)
    # the estimators' mean spin is partly relative to the air flow (accelerometer) or the
    # field (magnetometer), which turn slowly against the body: SPIN_PRIOR_REL floor
    prior = None if use_gz else (spin_rad_s, max(spin_sigma_rad_s,
                                                 SPIN_PRIOR_REL * abs(spin_rad_s)))
    grid = make_grid(f.t_lo_s, f.t_hi_s, dur, spin_rad_s, p)
    wob = release_wobble(rec, release_s, spin_rad_s, f) if use_wobble else None
    prob = _Problem(grid, p, meas, sig, prior, acc_bias_sigma_mps2, height_prior_m,
                    mag_measured(f) if use_mag else None,
                    axial_offset_at_rest(rec) or MAG_PRIOR_T,
                    (0.0, 0.0) if wob is None else wob[0], 0.0 if wob is None else wob[1])
    stages = [prob.head(k, f.t_lo_s, f.t_hi_s, spin_rad_s) for k in spans(f.t_hi_s)[:-1]]
    first = stages[0] if stages else prob
    starts = _warm_start(first, float(np.clip(v0, _LO[0] + 1, _HI[0] - 1)), a0, spin_rad_s)
    for st in stages:
        _, starts = _stacked(st, starts, STAGE_NFEV, 1e-4, 1e-3)
    sol, alt = _fit_pair(prob, starts)
    prob.nfev += sum(st.nfev for st in stages)
    return _result(sol, prob, air, dur, time.perf_counter() - t0, alt)


def release_wobble(rec: Recording, release_s: float, spin_rad_s: float,
                   f) -> tuple[tuple[float, float], float] | None:
    """The wobble at release in the simulator's convention (body rates about the flight
    frame's x and y, host.sim.types.ReleaseState.wobble_rad_s) and the sigma of its size,
    or None when the first samples after the release do not give it.

    The gyro gives it in the disc frame (host.flight.wobble.release_wobble_vector: the
    two lines fitted to the first EARLY_S after the release). The flight frame's x in
    the disc frame is the in-plane force's direction turned by pi (drag along -x), known
    at the first window with a phase (its phase_rad: arg(A) minus the integrated spin
    at its centre); back at the release it is that angle plus the spin integrated from
    the release to the centre (the flight frame's own turn over that time, tenths of a
    second, is neglected)."""
    i0 = int(np.searchsorted(rec.t_s, release_s, side="left"))
    dt = float(np.median(np.diff(rec.t_s[i0:i0 + 8]))) if rec.n > i0 + 2 else math.inf
    early_s = max(wobble_mod.EARLY_S, (WOBBLE_SAMPLES + 2) * dt)
    if not math.isfinite(early_s):
        return None
    i1 = int(np.searchsorted(rec.t_s, release_s + early_s + 2.0 * dt, side="right"))
    got = wobble_mod.release_wobble_vector(rec.slice(i0, i1), release_s, spin_rad_s,
                                           early_s, WOBBLE_SAMPLES)
    ok = np.flatnonzero(np.isfinite(f.phase_rad))
    if got is None or ok.size == 0:
        return None
    k = int(ok[0])
    tc = release_s + float(f.t_s[k])
    j = int(np.searchsorted(rec.t_s, tc, side="right"))
    seg = rec.slice(i0, max(j, i0 + 1))
    w, _ = body_rates(seg, spin_rad_s)
    t = np.concatenate([[release_s], np.asarray(seg.t_s, dtype=float), [tc]])
    gz = np.concatenate([[w[0, 2]], w[:, 2], [w[-1, 2]]])
    keep = (t >= release_s) & (t <= tc)
    t, gz = t[keep], gz[keep]
    turned = float(np.sum(0.5 * (gz[1:] + gz[:-1]) * np.diff(t))) if t.size > 1 else 0.0
    theta = float(f.phase_rad[k]) + math.pi + turned
    pq = got[0] * complex(math.cos(theta), -math.sin(theta))
    return (float(pq.real), float(pq.imag)), float(got[1])


def _short_window_s(part: Recording, spin_rad_s: float) -> float | None:
    """The window length that cuts ``part`` into MIN_WINDOWS windows, or None when such
    windows would span less than SHORT_WINDOW_TURNS of a spin turn or fewer than
    MIN_WINDOW_SAMPLES samples."""
    t = np.asarray(part.t_s, dtype=float)
    if t.size < 2:
        return None
    w = (float(t[-1]) - float(t[0])) / MIN_WINDOWS
    dt = float(np.median(np.diff(t)))
    if w * abs(spin_rad_s) < SHORT_WINDOW_TURNS * 2.0 * math.pi or w < MIN_WINDOW_SAMPLES * dt:
        return None
    return w * (1.0 - 1e-9)      # MIN_WINDOWS whole windows despite rounding


def _skipped_factory(dur: float):
    def skip(attitude: str, reason: str, air: AirData | None = None) -> Reconstruction:
        return Reconstruction("skipped", attitude, reason, measured_time_s=dur, air=air)
    return skip


def _wobble_covariance(prob: _Problem, x: np.ndarray, r: np.ndarray,
                       J: np.ndarray) -> np.ndarray:
    """The parameters' covariance from the measured wobble's own uncertainty (its sigma
    per component, linear propagation: dx/dw = -(J^T J)^-1 J^T dr/dw; one batch)."""
    cols = np.repeat(x[:N_DYN, None], 2, axis=1)
    D = np.empty((r.size, 2))
    for j in range(2):
        w = list(prob.wobble)
        w[j] += WOBBLE_STEP_RAD_S
        win, dz = simulate_features(cols[:, j:j + 1], prob.grid, prob.p, (w[0], w[1]))
        D[:, j] = (prob._residuals(x, win[:, :, 0], dz[0]) - r) / WOBBLE_STEP_RAD_S
    prob.nfev += 2
    G = -np.linalg.pinv(J.T @ J) @ J.T @ D
    return (G @ G.T) * prob.wobble_sigma ** 2


def remaining_step(r: np.ndarray, J: np.ndarray) -> float:
    """Length, in sigmas of the fit's own covariance, of the Gauss-Newton step left
    from a point with residuals r and Jacobian J: sqrt(r^T J (J^T J)^-1 J^T r)."""
    g = J.T @ r
    return float(math.sqrt(max(float(g @ np.linalg.pinv(J.T @ J) @ g), 0.0)))


def _result(sol, prob: _Problem, air: AirData, dur: float, elapsed: float,
            alt=None) -> Reconstruction:
    r, J = prob.evaluate(sol.x)
    n_meas = int(np.count_nonzero(np.isfinite(prob.meas)))
    n_mag = 0 if prob.mag is None else int(np.count_nonzero(np.isfinite(prob.mag[:, 0])))
    # the magnetometer: its windows and the offset's prior, less B (3) and the offset
    n_gz = int(np.count_nonzero(np.isfinite(prob.meas[:, 4])))
    dof = max(n_meas + (prob.spin_prior is not None) - N_DYN - 1 + (n_mag - 3 if n_mag else 0)
              - (n_gz >= 3), 1)
    chi2 = float(np.dot(r, r)) / dof
    cov = np.linalg.pinv(J.T @ J) * max(1.0, chi2)
    if prob.wobble_sigma > 0.0:
        cov = cov + _wobble_covariance(prob, sol.x, r, J)
    sig = np.sqrt(np.maximum(np.diag(cov), 0.0))
    values = {k: float(v) for k, v in zip(PARAMS, sol.x, strict=True)}
    sigmas = {k: float(s) for k, s in zip(PARAMS, sig, strict=True)}
    observable = dict.fromkeys(PARAMS[:5], "fitted")
    observable["acc_bias_z_mps2"] = "fitted with prior"
    h0, sh = prob.height_prior
    if abs(values["height_m"] - h0) < 0.5 * sh:
        observable["height_m"] = "prior"
        sigmas["height_m"] = sh          # nothing but the prior: not scaled by the fit
    else:
        observable["height_m"] = "bounded by the flight time"
    win = prob.simulated(sol.x)
    observable["heading_rad"] = "not observable (no wind, no magnetometer): taken as 0"
    if prob.mag is not None:
        field_values(prob.mag, win[:, 6:9], max(1.0, chi2), values, sigmas, observable,
                     prob.mag_prior)
    diff = prob.meas[:, :5] - win[:, :5] - np.array([sol.x[5], 0, 0, 0, 0])
    slope, tau = prob.spin_slope(win[:, 4])
    diff[:, 4] -= slope * tau
    if np.count_nonzero(np.isfinite(prob.meas[:, 4])) >= 3:
        values["spin_slope_excess_rad_s2"] = slope
    names = ("f_normal_mps2", "f_inplane_mps2", "p_rad_s", "q_rad_s", "spin_rad_s")
    # the rates' residuals back in rad/s (the fit compares them times |f_x|)
    with np.errstate(divide="ignore", invalid="ignore"):
        diff[:, 2:4] /= prob.meas[:, 1:2]
    rms = {nm: float(np.sqrt(np.nanmean(diff[:, k] ** 2)))
           for k, nm in enumerate(names) if np.any(np.isfinite(diff[:, k]))}
    ph = prob._phase_residuals(win[:, 5], raw=True)
    if ph.size:
        rms["phase_step_rad"] = float(np.sqrt(np.mean(ph**2)))
    if prob.mag is not None:
        rms["mag_axial_T"] = mag_rms(prob.mag, win[:, 6:9], prob.mag_prior)
    on_bound = [k for k, v, lo, hi in zip(PARAMS, sol.x, _LO, _HI, strict=True)
                if k != "height_m" and (v - lo < 1e-4 * (hi - lo) or hi - v < 1e-4 * (hi - lo))]
    reasons = []
    if chi2 > POOR_CHI2:
        reasons.append(f"reduced chi-square {chi2:.1f} > {POOR_CHI2:g}")
    if on_bound:
        reasons.append("on a bound: " + ", ".join(on_bound))
    if sol.status <= 0:
        step = remaining_step(r, J)
        if step > CONVERGED_STEP_SIGMA:
            reasons.append(f"solver stopped at its batch limit {step:.1f} sigma from the "
                           "minimum")
    if (alt is not None and np.sign(alt[0][3]) != np.sign(sol.x[3])
            and 2.0 * (alt[1] - sol.cost) < AMBIGUOUS_DCHI2):
        dchi2 = 2.0 * (alt[1] - sol.cost)
        observable["roll_rad"] = (f"sign ambiguous: roll {math.degrees(alt[0][3]):+.1f} deg "
                                  f"fits nearly as well (delta chi2 {dchi2:.1f})")
        reasons.append("roll sign ambiguous")
    return Reconstruction(
        status="poor" if reasons else "ok", attitude=air.attitude, reason="; ".join(reasons),
        values=values, sigmas=sigmas, observable=observable, residual_rms=rms, chi2_dof=chi2,
        n_windows=len(air.features), nfev=prob.nfev, elapsed_s=elapsed, measured_time_s=dur,
        air=air, cov=cov)


def reconstruct_flight(rec: Recording, flight, disc: DiscParams | str | None = None,
                       env: Environment | None = None, **kw) -> Reconstruction:
    """``reconstruct`` for a measured flight (host.flight.release.FlightRelease): its
    release and catch times, its spin estimate; an inverted flight is not fitted."""
    if flight.attitude == "inverted":
        return Reconstruction("skipped", "inverted",
                              "inverted flight: the rigid model's tables are for an upright "
                              "disc", measured_time_s=flight.duration_s)
    return reconstruct(rec, flight.release_s, flight.catch_s, flight.spin_rad_s,
                       flight.spin_sigma_rad_s, disc=disc, env=env, **kw)


def predict(result: Reconstruction, disc: DiscParams | str | None = None,
            env: Environment | None = None):
    """The flight the fitted release predicts (host.sim.simulate_rigid, to the ground
    from the fitted height), or None when there is no fit."""
    if not result.ok:
        return None
    from host.sim.rigid import simulate_rigid
    return simulate_rigid(result.release_state(), env=env, disc=disc)
