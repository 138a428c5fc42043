"""The batch's fused derivative and tables, its agreement with single runs on both discs,
the worker split and the edge cases of the batch size (issue 18, row 5)."""

from __future__ import annotations

import math

import numpy as np
import pytest
from varied_releases import random_releases

from host.sim.aero_tables import FusedTables
from host.sim.batch import release_arrays, simulate_batch
from host.sim.batch_rates import BatchRates, generic_rates
from host.sim.discs import load_disc
from host.sim.integrate.hermite import cubic_root, hermite
from host.sim.rigid import simulate_rigid
from host.sim.types import Environment, ReleaseState, make_params

D = math.radians
DISCS = ("ultrastar-potts-crowther", "ultrastar-hummel")
KEYS = ("distance_m", "flight_time_s", "max_height_m", "landing_x_m", "landing_y_m", "lateral_m",
        "landed")


def _states(n: int, seed: int) -> np.ndarray:
    """Columns of flight-like states: angles of attack inside and far outside the tables,
    axes slightly off unit length, spins of both signs, a few columns near rest."""
    rng = np.random.default_rng(seed)
    Y = np.empty((12, n))
    Y[0:2] = rng.normal(0, 10, (2, n))
    Y[2] = rng.uniform(0, 5, n)
    Y[3:6] = rng.normal(0, 6, (3, n))
    Y[3] += rng.uniform(0, 20, n)
    Y[6:9] = rng.normal(0, 0.3, (3, n))
    Y[8] += rng.choice([-1.0, 1.0], n)
    Y[6:9] *= rng.uniform(0.98, 1.02, n)
    Y[9:12] = rng.normal(0, 0.02, (3, n))
    Y[9:12] += 0.002352 * rng.uniform(-100, 100, n) * Y[6:9]
    Y[3:6, :3] = 0.0                         # still air relative to the disc
    return Y


@pytest.mark.parametrize("disc", [*DISCS, "ultrastar-seed"])
@pytest.mark.parametrize("faithful", [False, True])
@pytest.mark.parametrize("env", [Environment(),
                                 Environment(wind_mps=(-3.0, 2.0, 0.5), wind_profile="log")])
def test_fused_rates_equal_core_rates_bit_for_bit(disc, faithful, env):
    p = make_params(disc, env, faithful)
    rates = BatchRates(p)
    Y = _states(700, seed=len(disc) + faithful)
    alpha = np.degrees(np.arctan2(
        -np.sum((Y[3:6] - np.array(env.wind_mps)[:, None]) * Y[6:9], axis=0), 1.0))
    assert np.any(alpha < -25) and np.any(np.abs(alpha) < 10)   # both sides of the blend
    assert np.array_equal(rates(Y), generic_rates(Y, p))
    # narrower calls reuse the work arrays; a strided output view is filled the same way
    for w in (300, 7, 1):
        big = np.full((12, w + 5), np.nan)
        rates.into(Y[:, :w], big[:, :w])
        assert np.array_equal(big[:, :w], generic_rates(Y[:, :w], p))
        assert np.all(np.isnan(big[:, w:]))


def test_fused_tables_equal_the_splines_bit_for_bit():
    t = load_disc("ultrastar-potts-crowther").aero.tables
    f = FusedTables(t)
    rng = np.random.default_rng(3)
    knots = np.concatenate([t.cl.knots, t.cm.knots, t.crr.y])
    alpha = np.concatenate([rng.uniform(-0.6, 0.9, 3000), knots, np.nextafter(knots, 1),
                            np.nextafter(knots, -1)])
    adv = np.concatenate([rng.uniform(-0.1, 2.5, 3000),
                          rng.choice(np.array(t.crr.x), alpha.size - 3000)])
    C, crr = f.evaluate(alpha, adv)
    cl, cd, cm = t.cl_cd_cm(alpha)
    assert np.array_equal(C[0], cl) and np.array_equal(C[1], cd) and np.array_equal(C[2], cm)
    assert np.array_equal(crr, t.crr(adv, alpha))


@pytest.mark.parametrize("disc", DISCS)
def test_batch_within_a_centimetre_of_single_runs(disc):
    rels = random_releases(40, seed=11)
    res = simulate_batch(rels, disc=disc)
    assert res.landed.all()
    for i, rel in enumerate(rels):
        s = simulate_rigid(rel, disc=disc).summary()
        assert abs(res.distance_m[i] - s["distance_m"]) <= 0.01, i
        assert abs(res.flight_time_s[i] - s["flight_time_s"]) <= 1e-3, i
        assert abs(res.max_height_m[i] - s["max_height_m"]) <= 0.01, i


@pytest.mark.parametrize("disc", DISCS)
def test_worker_split_gives_identical_results(disc):
    cols = release_arrays(random_releases(41, seed=5))
    one = simulate_batch(cols, disc=disc)
    for workers in (2, 3):
        split = simulate_batch(cols, disc=disc, workers=workers)
        for k in KEYS:
            assert np.array_equal(getattr(one, k), getattr(split, k)), (workers, k)


def test_each_throw_is_independent_of_its_batch():
    """A throw's result is the same alone, in a batch and in another order."""
    rels = random_releases(12, seed=2)
    both = simulate_batch(rels)
    rev = simulate_batch(rels[::-1])
    for i in (0, 5, 11):
        alone = simulate_batch([rels[i]])
        for k in KEYS:
            assert getattr(alone, k)[0] == getattr(both, k)[i] == getattr(rev, k)[11 - i]


def test_batch_sizes_zero_and_one():
    one = [ReleaseState(speed_mps=14.0, launch_angle_rad=0.1, pitch_rad=0.2, spin_rad_s=-50.0)]
    with pytest.raises(ValueError, match="at least one release"):
        simulate_batch([])
    empty = {k: v[:0] for k, v in release_arrays(one).items()}
    for workers in (1, 2):
        r = simulate_batch(empty, workers=workers)
        assert len(r) == 0 and r.n_steps == 0 and r.distance_m.shape == (0,)
        a = simulate_batch(one, workers=workers)          # one throw: no split
        s = simulate_rigid(one[0]).summary()
        assert len(a) == 1 and a.landed[0]
        assert a.distance_m[0] == pytest.approx(s["distance_m"], abs=0.01)


def test_cubic_root_of_an_element_does_not_depend_on_the_others():
    rng = np.random.default_rng(4)
    n = 300
    za, zb = rng.uniform(1e-9, 0.3, n), -rng.uniform(0.0, 0.3, n)
    va, vb = rng.normal(0, 10, n), rng.normal(-5, 5, n)
    h = rng.uniform(1e-4, 0.02, n)
    s = cubic_root(za, va, zb, vb, h)
    assert np.all((s >= 0) & (s <= 1))
    assert np.max(np.abs(hermite(za, va, zb, vb, h, s))) < 1e-12
    for i in (0, 17, 299):
        sl = slice(i, i + 1)
        assert cubic_root(za[sl], va[sl], zb[sl], vb[sl], h[sl])[0] == s[i]
