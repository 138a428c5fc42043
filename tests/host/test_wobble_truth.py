"""What the synthesiser's wobble truth is, and what a flight window can measure of it.

The truth file's ``wobble_release_rad_s`` is |w_xy| (body frame) at the release,
the rigid simulator's initial state. Torque-free it stays constant; the rigid
model's damping moments (Hummel's CMq, CRp multiplying the raw rates in rad/s)
damp it at k = rho A V^2 d (|CMq| + |CRp|) / (4 I1), 5-48 /s for the example
card's throws, so 0.1 s after the release, where the estimators' window starts,
little of it is left. The window measures the wobble there and its decay.
"""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest

from host.flight.wobble import estimate_wobble
from host.ingest import IngestOptions, ingest
from host.recording import Recording
from host.sim.discs import resolve_disc
from host.sim.rigid import simulate_rigid
from host.sim.types import Environment
from host.synth import SynthConfig, quat, synthesize, write
from host.synth.session import plan_session

DISC = resolve_disc("ultrastar-hummel")      # the synthesiser's disc (host.synth.flight)


def _wxy_power(fl) -> np.ndarray:
    w = quat.rotate_inverse(quat.normalize(np.asarray(fl.quat_wxyz)), np.asarray(fl.omega_rad_s))
    return w[:, 0] ** 2 + w[:, 1] ** 2


@pytest.mark.parametrize("throw", [0, 2, 4])
def test_torque_free_wobble_from_the_synthesisers_release_state_is_constant(throw):
    rel = plan_session(2015).throws[throw].release
    fl = simulate_rigid(rel, Environment(t_max_s=1.0), disc=DISC, aero_on=False,
                        dense_dt_s=1e-3, rtol=1e-10, atol=1e-12)
    wxy = np.sqrt(_wxy_power(fl))
    assert wxy[0] == pytest.approx(math.hypot(*rel.wobble_rad_s), rel=1e-9)
    assert float(np.max(np.abs(wxy / wxy[0] - 1))) < 1e-6


@pytest.mark.parametrize("throw", [0, 2, 4, 8])
def test_the_damping_moments_alone_decay_the_wobble_at_hummels_rate(throw):
    # the forcing moments off (pitch CM, spin roll CRr), the damping terms kept
    rel = plan_session(2015).throws[throw].release
    disc = replace(DISC, aero=replace(DISC.aero, CM0=0.0, CMa=0.0, CRr=0.0))
    fl = simulate_rigid(rel, Environment(t_max_s=0.2), disc=disc, dense_dt_s=1e-3,
                        rtol=1e-10, atol=1e-12)
    p = _wxy_power(fl)[:51]
    k = -0.5 * float(np.polyfit(fl.t_s[:51], np.log(p), 1)[0])
    predicted = (0.25 * DISC.rho_kg_m3 * DISC.area_m2 * rel.speed_mps ** 2 * DISC.diameter_m
                 * (abs(DISC.aero.CMq) + abs(DISC.aero.CRp)) / DISC.ixx_kg_m2)
    # the speed falls a little over the 50 ms
    assert k == pytest.approx(predicted, rel=0.1)
    # without the damping terms the wobble is not damped at all
    undamped = replace(DISC, aero=replace(disc.aero, CMq=0.0, CRp=0.0))
    fl0 = simulate_rigid(rel, Environment(t_max_s=0.2), disc=undamped, dense_dt_s=1e-3,
                         rtol=1e-10, atol=1e-12)
    assert float(np.max(np.abs(np.sqrt(_wxy_power(fl0)[:101] / p[0]) - 1))) < 1e-3


def test_window_wobble_and_decay_against_the_true_motion(tmp_path):
    res = synthesize(SynthConfig(seed=5, rate_hz=100.0, n_throws=6))
    path = tmp_path / "card.txt"
    write(res, path, writer="python")
    out = ingest(str(path), IngestOptions())
    m = res.session.motion
    assert len(out.flights) == len(res.truth["flights"])
    start_pulls, decay_pulls = [], []
    for mf in out.flights:
        w = mf.release.wobble
        t0, t1 = mf.release.window
        sel = (m.t_s >= t0) & (m.t_s <= t0 + 0.2)
        true_start = float(np.sqrt(np.mean(np.sum(m.omega_body_rad_s[sel, :2] ** 2, axis=1))))
        assert w.start_rad_s == pytest.approx(true_start, rel=0.1)
        start_pulls.append((w.start_rad_s - true_start) / w.start_sigma_rad_s)
        # the true decay: the same fit on the true body rates over the same window
        sel = (m.t_s >= t0) & (m.t_s <= t1)
        n = int(np.count_nonzero(sel))
        no = np.zeros((n, 3), dtype=bool)
        true = estimate_wobble(Recording(
            source="truth", session=1, t_s=m.t_s[sel], seq=np.arange(n),
            acc_mps2=np.zeros((n, 3)), gyro_rad_s=m.omega_body_rad_s[sel], mag_T=None,
            acc_clip=no, gyro_clip=no, nominal_rate_hz=1000.0, gyro_limit_rad_s=None))
        decay_pulls.append((w.decay_1_s - true.decay_1_s) / w.decay_sigma_1_s)
    assert np.all(np.abs(start_pulls) <= 3.0), start_pulls
    assert np.all(np.abs(decay_pulls) <= 3.0), decay_pulls
