"""The vectorised batch integrator agrees with single trajectories."""

from __future__ import annotations

import math

import numpy as np
import pytest
from varied_releases import random_releases

from host.sim.batch import release_arrays, simulate_batch
from host.sim.rigid import simulate_rigid
from host.sim.types import Environment, ReleaseState

D = math.radians


@pytest.mark.parametrize("env", [Environment(),
                                 Environment(wind_mps=(-3.0, 2.0, 0.0), wind_profile="log"),
                                 Environment(wind_mps=(2.0, 0.0, 0.5), ground_z_m=0.3)])
def test_batch_equals_single_trajectories(env):
    rels = random_releases(12)
    res = simulate_batch(rels, env=env)
    assert len(res) == 12 and res.landed.all()
    for i, rel in enumerate(rels):
        s = simulate_rigid(rel, env=env, rtol=1e-8, atol=1e-10).summary()
        assert res.distance_m[i] == pytest.approx(s["distance_m"], abs=0.01)
        assert res.landing_x_m[i] == pytest.approx(s["landing_x_m"], abs=0.01)
        assert res.landing_y_m[i] == pytest.approx(s["landing_y_m"], abs=0.01)
        assert res.flight_time_s[i] == pytest.approx(s["flight_time_s"], abs=1e-3)
        assert res.max_height_m[i] == pytest.approx(s["max_height_m"], abs=2e-3)
        assert res.row(i)["lateral_m"] == pytest.approx(s["lateral_m"], abs=0.01)


def test_batch_faithful_and_odd_releases():
    rels = [ReleaseState(speed_mps=0.0, position_m=(0.0, 0.0, 10.0)),
            ReleaseState(speed_mps=15.0, launch_angle_rad=D(90)),
            ReleaseState(speed_mps=15.0, roll_rad=D(180), spin_rad_s=-50.0),
            ReleaseState(speed_mps=12.0, pitch_rad=D(90), spin_rad_s=30.0)]
    for faithful in (False, True):
        res = simulate_batch(rels, faithful=faithful)
        assert res.landed.all() and np.all(np.isfinite(res.distance_m))
    # blended: well posed, equal to the single trajectories. (Faithful linear
    # laws keep |CL| ~ 3 at alpha = +-90 deg while the lift direction flips
    # there: a discontinuous force, so only "finishes" is asked of them.)
    res = simulate_batch(rels)
    for i, rel in enumerate(rels):
        s = simulate_rigid(rel, rtol=1e-8, atol=1e-10).summary()
        assert res.distance_m[i] == pytest.approx(s["distance_m"], abs=0.01)


def test_step_halving_converges():
    rels = random_releases(30, seed=3)
    a = simulate_batch(rels, dt_s=0.01, tol=None)
    b = simulate_batch(rels, dt_s=0.005, tol=None)
    c = simulate_batch(rels, tol=1e-8)
    assert np.max(np.abs(a.distance_m - b.distance_m)) < 0.02
    # RK4: halving the step shrinks the error about 16-fold
    ea = np.max(np.abs(a.distance_m - c.distance_m))
    eb = np.max(np.abs(b.distance_m - c.distance_m))
    assert eb < ea / 8


def test_fast_spin_limits_the_step():
    rel = ReleaseState(speed_mps=15.0, launch_angle_rad=D(5), pitch_rad=D(5), spin_rad_s=-400.0)
    res = simulate_batch([rel], dt_s=0.02)
    assert res.dt_s < 0.02
    s = simulate_rigid(rel, rtol=1e-8, atol=1e-10).summary()
    assert res.distance_m[0] == pytest.approx(s["distance_m"], abs=0.01)


def test_column_input_and_timeout_and_ground_release():
    rels = [ReleaseState(speed_mps=10.0, spin_rad_s=-40.0),
            ReleaseState(speed_mps=5.0, launch_angle_rad=D(-30), position_m=(0.0, 0.0, 0.0)),
            ReleaseState(speed_mps=20.0, launch_angle_rad=D(80), pitch_rad=D(80))]
    cols = release_arrays(rels)
    a = simulate_batch(cols, env=Environment(t_max_s=0.5))
    assert a.landed.tolist() == [False, True, False]
    assert a.flight_time_s.tolist() == [0.5, 0.0, 0.5]
    assert a.distance_m[1] == 0.0
    single = simulate_rigid(rels[0], env=Environment(t_max_s=0.5))
    assert not single.landed
    assert a.landing_x_m[0] == pytest.approx(single.pos_m[-1, 0], abs=1e-3)


def test_bad_batch_input():
    with pytest.raises(ValueError, match="at least one release"):
        simulate_batch([])
    with pytest.raises(ValueError, match="release 1: speed_mps is not finite"):
        simulate_batch([ReleaseState(speed_mps=1.0), ReleaseState(speed_mps=float("nan"))])
    with pytest.raises(ValueError, match="dt_s"):
        simulate_batch([ReleaseState(speed_mps=1.0)], dt_s=0.0)


def test_workers_split_gives_the_same_results():
    rels = random_releases(40, seed=9)
    a = simulate_batch(rels)
    b = simulate_batch(rels, workers=2)
    for k in ("distance_m", "flight_time_s", "landing_x_m", "landing_y_m", "max_height_m"):
        assert np.allclose(getattr(a, k), getattr(b, k), rtol=0, atol=1e-9)
    assert a.landed.tolist() == b.landed.tolist()


def test_batch_faithful_equals_single_for_ordinary_throws():
    rels = random_releases(8, seed=21)
    res = simulate_batch(rels, faithful=True)
    for i, rel in enumerate(rels):
        s = simulate_rigid(rel, faithful=True, rtol=1e-8, atol=1e-10).summary()
        assert res.distance_m[i] == pytest.approx(s["distance_m"], abs=0.01)
        assert res.flight_time_s[i] == pytest.approx(s["flight_time_s"], abs=1e-3)


def test_batch_flies_hummels_releases_like_the_single_model():
    """Hummel's f2302 release (a 14.5 rad/s roll wobble on 51 rad/s spin) and her
    common 14 m/s release: the batch integrator's shared core_rates and step
    control give the single model's flight."""
    from host.sim.frames import HUMMEL_F2302_STATE, release_from_hummel_state
    rels = [release_from_hummel_state(HUMMEL_F2302_STATE),
            ReleaseState(speed_mps=14.0, launch_angle_rad=0.105, pitch_rad=0.192,
                         spin_rad_s=-50.0)]
    res = simulate_batch(rels, faithful=True)
    for i, rel in enumerate(rels):
        s = simulate_rigid(rel, faithful=True, rtol=1e-10, atol=1e-12).summary()
        assert res.landing_x_m[i] == pytest.approx(s["landing_x_m"], abs=0.005)
        assert res.landing_y_m[i] == pytest.approx(s["landing_y_m"], abs=0.005)
        assert res.flight_time_s[i] == pytest.approx(s["flight_time_s"], abs=5e-4)
