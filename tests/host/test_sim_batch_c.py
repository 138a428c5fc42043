"""The compiled batch engine (host.sim._crigid, ``simulate_batch(engine="c")``) against the
numpy engine and against single trajectories.

The C engine repeats the numpy engine's floating-point operations in the same order, one
throw at a time; the only differences left are the last bits of atan2, log, sin, cos and
pow (libm's against numpy's own loops), a relative 1e-16 per evaluation. Carried through a
flight by the step control (tol 1e-5: a perturbation of the state grows by at most the
flight's sensitivity, ~1e2 to 1e3 per metre), they give differences of ~1e-13 m. The
tolerances below, 1e-9 m and 1e-10 s, leave a factor >= 1e3 over the largest difference
measured (1.4e-13 m, 1.6e-14 s over 500 releases on both discs) and are still 1e7 below
the centimetre the batch is held to against single runs; the sweep counts and the landed
flags must be equal (an accept/reject decision flipped by a last bit would change them).

Without the extension these tests fail under CI (``CI`` set: CI installs with a C
compiler) and are skipped, with the reason shown, elsewhere.
"""

from __future__ import annotations

import math
import os
import warnings

import numpy as np
import pytest

from host.sim import batch
from host.sim.batch import simulate_batch
from host.sim.batch_rates import BatchRates
from host.sim.discs import resolve_disc
from host.sim.rigid import simulate_rigid
from host.sim.types import Environment, ReleaseState, make_params

D = math.radians
DISCS = ("ultrastar-potts-crowther", "ultrastar-hummel")
KEYS = ("distance_m", "flight_time_s", "landing_x_m", "landing_y_m", "lateral_m",
        "max_height_m", "landed")
TOL_M = 1e-9
TOL_S = 1e-10


@pytest.fixture(autouse=True)
def _built():
    if batch._crigid is not None:
        return
    why = ("host.sim._crigid is not built (no C compiler when `pip install -e .` ran; "
           "rebuild: `python setup.py build_ext --inplace`)")
    if os.environ.get("CI"):
        pytest.fail(why + ": CI installs with a compiler, so this is a failure")
    pytest.skip(why)


def _varied(n: int, seed: int) -> dict[str, np.ndarray]:
    """Columns of n releases: three quarters ordinary throws, a quarter wild ones (any
    attitude, slow, fast spin; these fly outside the fitted range of angle of attack and
    through the flat-plate blend)."""
    rng = np.random.default_rng(seed)
    m = n - n // 4
    w = n - m

    def both(a, b):
        return np.concatenate([a, b])
    cols = {
        "speed_mps": both(rng.uniform(8, 25, m), rng.uniform(0, 30, w)),
        "launch_angle_rad": np.radians(both(rng.uniform(-5, 30, m), rng.uniform(-60, 90, w))),
        "pitch_rad": np.radians(both(rng.uniform(-10, 40, m), rng.uniform(-90, 90, w))),
        "roll_rad": np.radians(both(rng.uniform(-40, 40, m), rng.uniform(-180, 180, w))),
        "spin_rad_s": both(rng.uniform(-100, 100, m), rng.uniform(-300, 300, w)),
        "heading_rad": np.radians(rng.uniform(-180, 180, n)),
        "position_m": np.stack([rng.uniform(-1, 1, n), rng.uniform(-1, 1, n),
                                rng.uniform(0.5, 2.5, n)], axis=1),
        "wobble_rad_s": rng.uniform(-8, 8, (n, 2)),
    }
    return cols


def _assert_engines_agree(a, b) -> None:
    assert a.n_steps == b.n_steps
    assert np.array_equal(a.landed, b.landed)
    for k in ("distance_m", "landing_x_m", "landing_y_m", "lateral_m", "max_height_m"):
        d = np.abs(getattr(a, k) - getattr(b, k))
        assert d.max(initial=0.0) <= TOL_M, (k, float(d.max()))
    d = np.abs(a.flight_time_s - b.flight_time_s)
    assert d.max(initial=0.0) <= TOL_S, float(d.max())


@pytest.mark.parametrize("disc", DISCS)
def test_c_equals_numpy_on_500_varied_releases(disc):
    cols = _varied(500, seed=21)
    num = simulate_batch(cols, disc=disc, engine="numpy")
    c = simulate_batch(cols, disc=disc, engine="c")
    _assert_engines_agree(num, c)
    assert c.landed.all() and np.all(np.isfinite(c.distance_m))


@pytest.mark.parametrize("disc", DISCS)
@pytest.mark.parametrize("env,faithful,tol", [
    (Environment(wind_mps=(-3.0, 2.0, 0.5), wind_profile="log"), False, 1e-5),
    (Environment(wind_mps=(2.0, -1.0, 0.5), ground_z_m=0.3, t_max_s=3.0), False, 1e-5),
    (Environment(), True, 1e-5),
    (Environment(rho_kg_m3=1.0), False, 1e-6),
    (Environment(), False, None),
])
def test_c_equals_numpy_in_wind_faithful_and_fixed_steps(disc, env, faithful, tol):
    cols = _varied(120, seed=3)
    kw = dict(disc=disc, env=env, faithful=faithful, tol=tol)
    if tol is None:
        kw["dt_s"] = 0.005
    with warnings.catch_warnings():
        # faithful laws at a wild attitude can make the numpy engine's arrays overflow
        # harmlessly in a rejected step; the C engine warns about nothing
        warnings.simplefilter("ignore", RuntimeWarning)
        num = simulate_batch(cols, engine="numpy", **kw)
    c = simulate_batch(cols, engine="c", **kw)
    _assert_engines_agree(num, c)
    if env.t_max_s == 3.0:
        assert not c.landed.all()          # the timeout path is exercised too


@pytest.mark.parametrize("disc", DISCS)
def test_c_within_a_centimetre_of_single_runs(disc):
    cols = _varied(60, seed=8)
    keep = cols["speed_mps"][:45]          # the ordinary throws
    rels = [ReleaseState(speed_mps=float(keep[i]),
                         launch_angle_rad=float(cols["launch_angle_rad"][i]),
                         pitch_rad=float(cols["pitch_rad"][i]),
                         roll_rad=float(cols["roll_rad"][i]),
                         spin_rad_s=float(cols["spin_rad_s"][i]),
                         heading_rad=float(cols["heading_rad"][i]),
                         wobble_rad_s=tuple(float(v) for v in cols["wobble_rad_s"][i]),
                         position_m=tuple(float(v) for v in cols["position_m"][i]))
            for i in range(keep.size)]
    res = simulate_batch(rels, disc=disc, engine="c")
    assert res.landed.all()
    for i, rel in enumerate(rels):
        s = simulate_rigid(rel, disc=disc, rtol=1e-8, atol=1e-10).summary()
        assert abs(res.distance_m[i] - s["distance_m"]) <= 0.01, i
        assert abs(res.flight_time_s[i] - s["flight_time_s"]) <= 1e-3, i
        assert abs(res.max_height_m[i] - s["max_height_m"]) <= 0.01, i


def test_default_engine_is_c_and_split_gives_identical_results():
    cols = _varied(81, seed=5)
    c1 = simulate_batch(cols, engine="c")
    auto = simulate_batch(cols)
    c2 = simulate_batch(cols, engine="c", workers=2)
    n2 = simulate_batch(cols, engine="numpy", workers=2)
    n1 = simulate_batch(cols, engine="numpy")
    for k in KEYS:
        assert np.array_equal(getattr(c1, k), getattr(auto, k)), k
        assert np.array_equal(getattr(c1, k), getattr(c2, k)), k
        assert np.array_equal(getattr(n1, k), getattr(n2, k)), k
    _assert_engines_agree(n1, c1)


def test_sizes_zero_and_one_and_independence():
    cols = _varied(9, seed=1)
    empty = {k: v[:0] for k, v in cols.items()}
    for workers in (1, 2):
        r = simulate_batch(empty, engine="c", workers=workers)
        assert len(r) == 0 and r.n_steps == 0 and r.distance_m.shape == (0,)
    full = simulate_batch(cols, engine="c")
    for i in (0, 4, 8):
        one = simulate_batch({k: v[i:i + 1] for k, v in cols.items()}, engine="c")
        assert len(one) == 1
        for k in KEYS:
            assert getattr(one, k)[0] == getattr(full, k)[i], (i, k)
        num = simulate_batch({k: v[i:i + 1] for k, v in cols.items()}, engine="numpy")
        _assert_engines_agree(num, one)


def test_ground_releases():
    rels = [ReleaseState(speed_mps=10.0, launch_angle_rad=D(-20), position_m=(1.0, 2.0, 0.0)),
            ReleaseState(speed_mps=10.0, launch_angle_rad=D(-20), position_m=(0.0, 0.0, -0.5)),
            ReleaseState(speed_mps=10.0, launch_angle_rad=D(-80), position_m=(0.0, 0.0, 0.01)),
            ReleaseState(speed_mps=12.0, launch_angle_rad=D(10), position_m=(0.0, 0.0, 0.0)),
            ReleaseState(speed_mps=0.0, position_m=(0.0, 0.0, 0.0))]
    c = simulate_batch(rels, engine="c")
    num = simulate_batch(rels, engine="numpy")
    _assert_engines_agree(num, c)
    assert c.landed.all()
    # on or below the ground going down: lands at once where it is
    for i in (0, 1, 4):
        assert c.flight_time_s[i] == 0.0 and c.distance_m[i] == 0.0
    assert (c.landing_x_m[0], c.landing_y_m[0]) == (1.0, 2.0)
    # 1 cm up going down at 9.8 m/s: the ground within the first step
    assert 0.0 < c.flight_time_s[2] < 2e-3
    assert c.max_height_m[2] == pytest.approx(0.01, abs=1e-12)
    # from the ground going up: flies, as the single model does
    s = simulate_rigid(rels[3], rtol=1e-8, atol=1e-10).summary()
    assert c.flight_time_s[3] > 0.2
    assert abs(c.distance_m[3] - s["distance_m"]) <= 0.01
    assert abs(c.flight_time_s[3] - s["flight_time_s"]) <= 1e-3


def test_bad_input_and_non_finite_flights():
    with pytest.raises(ValueError, match="release 1: speed_mps is not finite"):
        simulate_batch([ReleaseState(speed_mps=10.0), ReleaseState(speed_mps=float("nan"))],
                       engine="c")
    with pytest.raises(ValueError, match="engine must be one of"):
        simulate_batch([ReleaseState(speed_mps=10.0)], engine="fortran")
    rels = [ReleaseState(speed_mps=15.0), ReleaseState(speed_mps=1e150),
            ReleaseState(speed_mps=1e150)]
    for tol, msg in ((1e-5, r"^batch: throw 1 not finite at t = 0\.000 s$"),
                     (None, r"^batch: throw 1 not finite$")):
        with pytest.raises(FloatingPointError, match=msg):
            simulate_batch(rels, engine="c", tol=tol)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", RuntimeWarning)
            with pytest.raises(FloatingPointError, match=msg):
                simulate_batch(rels, engine="numpy", tol=tol)


def test_laws_without_c_fall_back_to_numpy(monkeypatch):
    cols = _varied(30, seed=4)
    p = make_params(resolve_disc("ultrastar-seed"), Environment(), False, True)
    assert not batch.c_engine_supports(BatchRates(p))
    p = make_params(resolve_disc(None), Environment(), False, False)
    assert not batch.c_engine_supports(BatchRates(p))
    for disc in DISCS:
        p = make_params(resolve_disc(disc), Environment(), False, True)
        assert batch.c_engine_supports(BatchRates(p))

    def refuse(*_args):
        raise AssertionError("the C engine was called for a law it does not implement")
    real = batch._crigid
    monkeypatch.setattr(batch, "_crigid", type("Stub", (), {"integrate": staticmethod(refuse)}))
    off_c = simulate_batch(cols, engine="c", aero_on=False)
    seed_c = simulate_batch(cols, engine="c", disc="ultrastar-seed")
    monkeypatch.setattr(batch, "_crigid", real)
    off_n = simulate_batch(cols, engine="numpy", aero_on=False)
    seed_n = simulate_batch(cols, engine="numpy", disc="ultrastar-seed")
    for k in KEYS:
        assert np.array_equal(getattr(off_c, k), getattr(off_n, k)), k
        assert np.array_equal(getattr(seed_c, k), getattr(seed_n, k)), k


def test_not_built(monkeypatch):
    cols = _varied(10, seed=6)
    want = simulate_batch(cols, engine="numpy")
    monkeypatch.setattr(batch, "_crigid", None)
    with pytest.raises(RuntimeError, match="_crigid is not built"):
        simulate_batch(cols, engine="c")
    got = simulate_batch(cols)                           # auto: numpy
    for k in KEYS:
        assert np.array_equal(getattr(want, k), getattr(got, k)), k
