"""The fixed-grid RK4 of the flight reconstruction (host.sim.fixed_rk4): the compiled engine
(host.sim._crigid.rk4_fixed) against the numpy loop, and the reconstruction with either.

Both engines take the same stages in the same order; the C derivative repeats
host.sim.batch_rates' operations, so what is left is libm's atan2, sin, cos, log against
numpy's in the last bit. Measured over 300 steps of 8 ms on both discs (the columns
below): states within 6.5e-15 and rates within 6.6e-14 of each channel's largest value
in that column, window features within 3.5e-15; the whole reconstruction of a synthetic
flight within 2e-12 (SI) in every fitted value and 1e-11 relative in the sigmas, with the same
number of batches. The tolerances below leave a factor >= 100 over those.

Tests of the compiled engine fail under CI (``CI`` set: CI installs with a C compiler)
when it is not built and are skipped, with the reason shown, elsewhere; the numpy
fallback's tests run everywhere.
"""

from __future__ import annotations

import math
import os
from types import SimpleNamespace

import numpy as np
import pytest

from host.flight import reconstruct as R
from host.flight.reconstruct_synth import synthetic_flight
from host.flight.release import measure_flight
from host.sim import fixed_rk4
from host.sim.batch import initial_states
from host.sim.fixed_rk4 import rk4_grid, uses_c
from host.sim.types import ReleaseState, make_params

D = math.radians
DISCS = ("ultrastar-potts-crowther", "ultrastar-hummel")
REL_GRID = 1e-12           # states and rates, relative to the channel's largest value
REL_FIT = 1e-9             # the reconstruction's values and sigmas, relative

# (speed, launch, pitch, roll, spin): ordinary throws with both signs of roll and spin,
# angles of attack of ~38 deg (above the wind-tunnel disc's CX = 0 at ~27 deg) with both
# roll signs, ~75 deg (the flat-plate blend), a steep roll with fast spin, a nose-down
# hyzer at high roll
COLUMNS = np.array([
    [15.0, D(6), D(14), D(10), -55.0],
    [15.0, D(6), D(14), D(-10), 55.0],
    [14.0, D(2), D(40), D(5), -60.0],
    [14.0, D(2), D(40), D(-5), 60.0],
    [12.0, D(0), D(75), D(30), -30.0],
    [20.0, D(10), D(5), D(-40), 150.0],
    [8.0, D(20), D(-30), D(60), -10.0],
]).T


def _need_c():
    if fixed_rk4._crigid is not None:
        return
    why = ("host.sim._crigid is not built (no C compiler when `pip install -e .` ran; "
           "rebuild: `python setup.py build_ext --inplace`)")
    if os.environ.get("CI"):
        pytest.fail(why + ": CI installs with a compiler, so this is a failure")
    pytest.skip(why)


@pytest.fixture
def engine(monkeypatch):
    """Sets the reconstruction's engine for one call (restored after the test)."""
    def use(name: str):
        monkeypatch.setattr(R, "RK4_ENGINE", name)
    return use


def _states(disc: str, x: np.ndarray = COLUMNS):
    p = make_params(disc)
    return p, initial_states(R._columns(x), p)


def _assert_close(a: np.ndarray, b: np.ndarray, rel: float) -> None:
    """|a - b| within rel of each channel's largest |a| over the grid (axis 0)."""
    scale = np.maximum(np.max(np.abs(a), axis=0, keepdims=True), 1e-300)
    assert np.all(np.isfinite(a)) and np.all(np.isfinite(b))
    worst = float(np.max(np.abs(a - b) / scale))
    assert worst <= rel, worst


@pytest.mark.parametrize("disc", DISCS)
def test_c_and_numpy_grids_agree_on_every_state_and_rate(disc):
    _need_c()
    p, Y = _states(disc)
    assert uses_c(p, "auto") and uses_c(p, "c") and not uses_c(p, "numpy")
    sn, rn = rk4_grid(Y, 0.008, 300, p, "numpy")
    sc, rc = rk4_grid(Y, 0.008, 300, p, "c")
    assert sn.shape == sc.shape == (300, 12, COLUMNS.shape[1])
    assert rn.shape == rc.shape == (300, 7, COLUMNS.shape[1])
    # the first point is the initial state itself, exactly
    assert np.array_equal(sc[0], Y) and np.array_equal(sn[0], Y)
    _assert_close(sn, sc, REL_GRID)
    _assert_close(rn, rc, REL_GRID)


def test_the_high_angle_columns_go_through_the_sign_change_of_the_in_plane_force():
    # what the CX-sign-change columns are there for: the in-plane force along the
    # in-plane air velocity changes sign during the flight (features flip xf there)
    p, Y = _states("ultrastar-potts-crowther")
    s, r = rk4_grid(Y, 0.008, 300, p, "numpy")
    n = s[:, 6:9] / np.linalg.norm(s[:, 6:9], axis=1, keepdims=True)
    u = s[:, 3:6]
    up = u - np.sum(u * n, axis=1, keepdims=True) * n
    f = r[:, 0:3].copy()
    f[:, 2] += p.g_mps2
    fx = np.sum(f * up, axis=1)
    for col in (2, 3):
        assert np.any(fx[:, col] > 0) and np.any(fx[:, col] < 0)
    assert np.all(fx[:, 0] < 0)              # an ordinary throw: drag side throughout


@pytest.mark.parametrize("disc", DISCS)
def test_simulated_features_agree_between_engines(disc, engine):
    _need_c()
    p = make_params(disc)
    lo = np.arange(0.0, 2.2, 0.1)
    grid = R.make_grid(lo, lo + 0.1, 2.39, 60.0, p)
    engine("numpy")
    wn, dn = R.simulate_features(COLUMNS, grid, p)
    engine("c")
    wc, dc = R.simulate_features(COLUMNS, grid, p)
    assert wn.shape == wc.shape == (lo.size, 9, COLUMNS.shape[1])
    _assert_close(wn, wc, REL_GRID)
    assert np.max(np.abs(dn - dc)) < 1e-12


@pytest.mark.parametrize("name", ["numpy", "c"])
def test_a_column_that_is_not_finite_leaves_the_others_alone(name):
    if name == "c":
        _need_c()
    p, Y = _states("ultrastar-potts-crowther")
    bad = Y.copy()
    bad[3, 2] = np.nan                       # one column's velocity
    bad[9, 4] = np.inf                       # another's angular momentum
    s, r = rk4_grid(bad, 0.01, 120, p, name)
    good = [0, 1, 3, 5, 6]
    s0, r0 = rk4_grid(Y[:, good], 0.01, 120, p, name)
    # columns are independent: the finite ones are those of a batch without the others
    assert np.array_equal(s[:, :, good], s0)
    assert np.array_equal(r[:, :, good], r0)
    assert not np.all(np.isfinite(s[-1, :, 2])) and not np.all(np.isfinite(s[-1, :, 4]))


@pytest.mark.parametrize("name", ["numpy", "c"])
def test_one_grid_point_is_the_initial_state_and_its_rates(name):
    if name == "c":
        _need_c()
    p, Y = _states("ultrastar-hummel")
    s, r = rk4_grid(Y, 0.01, 1, p, name)
    _, r2 = rk4_grid(Y, 0.01, 2, p, "numpy")
    assert np.array_equal(s[0], Y)
    _assert_close(r2[:1], r, REL_GRID)
    # the spin rate is H.n / Izz at the start
    n = Y[6:9] / np.linalg.norm(Y[6:9], axis=0)
    np.testing.assert_allclose(r[0, 6], np.sum(Y[9:12] * n, axis=0) / p.izz_kg_m2,
                               rtol=1e-14)
    np.testing.assert_allclose(r[0, 6], COLUMNS[4], rtol=1e-12)


def test_engine_choice_errors_and_fallbacks(monkeypatch):
    p = make_params("ultrastar-hummel")
    with pytest.raises(ValueError, match="engine must be one of"):
        uses_c(p, "fortran")
    with pytest.raises(ValueError, match="n_t must be at least 1"):
        rk4_grid(np.zeros((12, 1)), 0.01, 0, p)
    with pytest.raises(ValueError, match=r"Y must be \(12, N\)"):
        rk4_grid(np.zeros((11, 1)), 0.01, 3, p)
    # a law the compiled derivative does not implement: numpy under "auto"
    p_vac = make_params("ultrastar-hummel", aero_on=False)
    assert not uses_c(p_vac, "auto")
    _, Y = _states("ultrastar-hummel")
    s, r = rk4_grid(Y, 0.01, 50, p_vac, "auto")
    # in a vacuum the acceleration is gravity alone and the centre follows a parabola
    np.testing.assert_allclose(r[:, 2], -p_vac.g_mps2)
    t = 0.01 * 49
    np.testing.assert_allclose(s[-1, 2], Y[2] + Y[5] * t - 0.5 * p_vac.g_mps2 * t * t,
                               rtol=1e-12)
    # without the extension: "auto" integrates with numpy, "c" says why it cannot
    monkeypatch.setattr(fixed_rk4, "_crigid", None)
    assert not uses_c(p, "auto")
    s, _ = rk4_grid(Y, 0.01, 5, p, "auto")
    assert np.all(np.isfinite(s))
    with pytest.raises(RuntimeError, match="not built"):
        rk4_grid(Y, 0.01, 5, p, "c")


def test_the_compiled_function_checks_its_buffers():
    _need_c()
    p, Y = _states("ultrastar-hummel")
    params, tables = fixed_rk4._c_inputs(p)
    n = Y.shape[1]
    states, rates = np.empty((4, 12, n)), np.empty((4, 7, n))
    with pytest.raises(ValueError, match="states has"):
        fixed_rk4._crigid.rk4_fixed(Y, 0.01, 5, params, tables, states, rates)
    with pytest.raises(ValueError, match="12 rows"):
        fixed_rk4._crigid.rk4_fixed(Y[:11].copy(), 0.01, 4, params, tables, states, rates)
    with pytest.raises(TypeError, match="wrong item type"):
        fixed_rk4._crigid.rk4_fixed(Y.astype(np.float32), 0.01, 4, params, tables,
                                    states, rates)


def _release() -> ReleaseState:
    launch, roll = D(6.0), D(8.0)
    pitch = launch + math.asin(math.sin(D(8.0)) / math.cos(roll))
    return ReleaseState(speed_mps=15.0, launch_angle_rad=launch, pitch_rad=pitch,
                        roll_rad=roll, spin_rad_s=-55.0, position_m=(0.0, 0.0, 1.2))


@pytest.mark.parametrize("disc", DISCS)
def test_the_reconstruction_is_the_same_with_either_engine(disc, engine):
    _need_c()
    sf = synthetic_flight(_release(), 100.0, disc=disc, seed=3)
    rec = sf.recording
    seg = SimpleNamespace(index=1, start=0, stop=rec.n,
                          saturated=bool(rec.gyro_clip[:, 2].any()), release_s=0.0,
                          catch_s=sf.landing_s)
    fl = measure_flight(rec, seg)
    out = {}
    for name in ("numpy", "c"):
        engine(name)
        out[name] = R.reconstruct_flight(rec, fl, disc=disc)
    a, b = out["numpy"], out["c"]
    assert a.status == b.status == "ok", (a.reason, b.reason)
    assert a.nfev == b.nfev
    assert a.values.keys() == b.values.keys()
    for k in a.values:
        # relative to the value or its sigma, whichever is larger (a field in tesla, a
        # bias near 0)
        scale = max(abs(a.values[k]), a.sigmas.get(k, 0.0))
        assert abs(a.values[k] - b.values[k]) <= REL_FIT * scale, k
    assert a.sigmas.keys() == b.sigmas.keys()
    for k in a.sigmas:
        assert abs(a.sigmas[k] - b.sigmas[k]) <= REL_FIT * abs(a.sigmas[k]), k
    assert a.chi2_dof == pytest.approx(b.chi2_dof, rel=REL_FIT)
    assert a.observable == b.observable
