"""A whole recorder session: catch-throw-hold sequences with known truth.

``plan_session`` draws the throws (kinds, release states, phase durations)
from a seed; ``build_session`` turns the plan into the true motion on a fine
grid plus the truth of every flight. The sensor model (``host.synth.sensor``)
then samples that motion.
"""

from __future__ import annotations

import math
import tempfile
from collections.abc import Iterator
from dataclasses import asdict, dataclass, field

import numpy as np

from host.sim.discs import DEFAULT_DISC, DiscParams
from host.sim.types import ReleaseState
from host.synth import handling, quat
from host.synth.flight import flight_to_motion, simulate_flight
from host.synth.motion import Motion, concat

# Throw kinds for a right-handed thrower: (speed m/s, |spin| rad/s, launch deg,
# pitch deg, roll deg, spin sign, swing s, sweep deg). A right-hand hammer is a
# forehand (spin +) released with the disc past vertical, top facing left
# (roll < -90 deg), so it turns over and flies upside down.
KINDS = {
    "backhand_long": dict(speed=(18.0, 23.0), spin=(42.0, 58.0), launch=(4.0, 8.0),
                          pitch=(13.0, 17.0), roll=(-8.0, 4.0), sign=-1, swing=(0.22, 0.30),
                          sweep=(80.0, 110.0)),
    "backhand_short": dict(speed=(10.0, 14.0), spin=(33.0, 44.0), launch=(5.0, 8.0),
                           pitch=(12.0, 16.0), roll=(-6.0, 4.0), sign=-1, swing=(0.18, 0.24),
                           sweep=(50.0, 80.0)),
    "forehand": dict(speed=(14.0, 20.0), spin=(38.0, 52.0), launch=(4.0, 8.0),
                     pitch=(12.0, 16.0), roll=(2.0, 12.0), sign=+1, swing=(0.14, 0.20),
                     sweep=(30.0, 50.0)),
    "hammer": dict(speed=(12.0, 16.0), spin=(36.0, 46.0), launch=(25.0, 35.0),
                   pitch=(20.0, 30.0), roll=(-110.0, -95.0), sign=+1, swing=(0.20, 0.26),
                   sweep=(20.0, 40.0)),
    "slow": dict(speed=(7.0, 9.0), spin=(18.0, 27.0), launch=(8.0, 12.0),
                 pitch=(14.0, 18.0), roll=(-4.0, 4.0), sign=-1, swing=(0.25, 0.35),
                 sweep=(30.0, 50.0)),
}

EXAMPLE_KINDS = ("backhand_long", "backhand_short", "forehand", "backhand_long", "slow",
                 "forehand", "backhand_short", "hammer", "backhand_long", "forehand",
                 "backhand_short", "backhand_long")


@dataclass(frozen=True)
class ThrowPlan:
    kind: str
    release: ReleaseState
    hold_s: float
    carry_s: float          # 0: no walk before this throw
    grip_s: float           # reorient + wind-up
    swing_s: float
    sweep_rad: float        # attitude sweep (about world z) during the swing
    catch_s: float
    catch_height_m: float
    settle_s: float


@dataclass(frozen=True)
class SessionPlan:
    seed: int
    throws: tuple[ThrowPlan, ...]
    start_hold_s: float
    end_hold_s: float
    hand: str = "right"


def _u(rng, lo_hi):
    return float(rng.uniform(*lo_hi))


def plan_throw(kind: str, rng, spin_range=None, speed_scale: float = 1.0,
               hand: str = "right") -> ThrowPlan:
    """One throw of ``kind``; a left hand mirrors the right (spin and roll negated)."""
    if kind not in KINDS:
        raise ValueError(f"unknown throw kind {kind!r} (one of {', '.join(KINDS)})")
    if hand not in ("right", "left"):
        raise ValueError(f"hand must be right or left, got {hand!r}")
    mirror = 1.0 if hand == "right" else -1.0
    k = KINDS[kind]
    spin = _u(rng, spin_range if spin_range is not None else k["spin"]) * k["sign"] * mirror
    rel = ReleaseState(
        speed_mps=_u(rng, k["speed"]) * speed_scale,
        launch_angle_rad=math.radians(_u(rng, k["launch"])),
        pitch_rad=math.radians(_u(rng, k["pitch"])),
        roll_rad=math.radians(_u(rng, k["roll"])) * mirror,
        spin_rad_s=spin,
        heading_rad=float(rng.uniform(-math.pi, math.pi)),
        position_m=(0.0, 0.0, float(rng.uniform(0.9, 1.3)) if kind != "hammer" else 1.9),
        wobble_rad_s=(float(rng.normal(0, 2.0)), float(rng.normal(0, 2.0))),
    )
    carry = float(rng.uniform(3.0, 8.0)) if rng.random() < 0.3 else 0.0
    return ThrowPlan(kind=kind, release=rel, hold_s=float(rng.uniform(3.0, 8.0)), carry_s=carry,
                     grip_s=float(rng.uniform(0.6, 1.1)), swing_s=_u(rng, k["swing"]),
                     sweep_rad=math.radians(_u(rng, k["sweep"])),
                     catch_s=float(rng.uniform(0.08, 0.16)),
                     catch_height_m=float(rng.uniform(0.8, 1.5)),
                     settle_s=float(rng.uniform(0.6, 1.2)))


def plan_session(seed: int, kinds=None, n_throws: int | None = None, spin_range=None,
                 speed_scale: float = 1.0, hand: str = "right") -> SessionPlan:
    """Throws of the given kinds (default: the example mix, cycled to
    ``n_throws``)."""
    rng = np.random.default_rng(seed)
    if kinds is None:
        n = len(EXAMPLE_KINDS) if n_throws is None else n_throws
        kinds = [EXAMPLE_KINDS[i % len(EXAMPLE_KINDS)] for i in range(n)]
    throws = tuple(plan_throw(k, rng, spin_range, speed_scale, hand) for k in kinds)
    return SessionPlan(seed=seed, throws=throws, start_hold_s=float(rng.uniform(4.0, 8.0)),
                       end_hold_s=float(rng.uniform(4.0, 6.0)), hand=hand)


@dataclass(frozen=True)
class FlightTruth:
    index: int              # throw number from 1, as host ingest numbers flights
    kind: str
    release_t_s: float
    catch_t_s: float
    duration_s: float
    spin_release_rad_s: float
    spin_mean_rad_s: float
    spin_decay_per_s: float           # spin(t) ~ spin0 exp(-k t)
    wobble_release_rad_s: float       # |omega_xy| at release
    wobble_decay_per_s: float         # |omega_xy|(t) ~ w0 exp(-k t)
    saturated: bool                   # replaced in the truth file by the recorded clip fraction
    release: dict
    catch_speed_mps: float
    flight_source: str
    spin_min_abs_rad_s: float = 0.0   # smallest and largest |spin| during the flight
    spin_max_abs_rad_s: float = 0.0
    # What each indirect estimator sees, as mean rates over the flight:
    # the spin relative to the air flow (the in-plane velocity's azimuth in the
    # body frame turns at minus this: accelerometer sinusoid), and the turning
    # rate of the body-frame wobble vector (omega_x, omega_y) (gyro x/y phase:
    # +(I3/I1 - 1) spin for free nutation, -spin for a precession forced by
    # aerodynamic moments).
    spin_air_rad_s: float = 0.0
    wobble_phase_rate_rad_s: float = 0.0
    extra: dict = field(default_factory=dict)


@dataclass(frozen=True)
class Session:
    plan: SessionPlan
    motion: Motion
    flights: tuple[FlightTruth, ...]
    t_end_s: float


def _decay_rate(t, y) -> float:
    """k of y ~ y0 exp(-k t) by a log-linear fit (0 when y is ~0)."""
    y = np.abs(np.asarray(y))
    ok = y > 1e-6
    if ok.sum() < 3:
        return 0.0
    slope = np.polyfit(t[ok], np.log(y[ok]), 1)[0]
    return float(-slope)


def _phase_rate(t, v) -> float:
    """Mean turning rate (rad/s, + counter-clockwise about z) of the x/y part of
    vectors ``v`` (N, 3), from a line through the unwrapped azimuth."""
    v = np.asarray(v)
    ok = np.hypot(v[:, 0], v[:, 1]) > 1e-3 * max(1e-12, float(np.max(np.abs(v[:, :2]))))
    if ok.sum() < 3:
        return float("nan")
    ph = np.unwrap(np.arctan2(v[ok, 1], v[ok, 0]))
    return float(np.polyfit(t[ok], ph, 1)[0])


def _mean(t, y) -> float:
    """Time average of y over t (trapezoids)."""
    return float(np.sum(0.5 * (y[1:] + y[:-1]) * np.diff(t)) / (t[-1] - t[0]))


def _catch_time(fl, height_m: float) -> float:
    """When the catcher takes the disc: the first time after the apex that the
    centre is below ``height_m``, but not before 80 % of the time to the ground
    (a low throw is caught late, near the ground)."""
    t = np.asarray(fl.t_s, dtype=float) - float(fl.t_s[0])
    z = fl.pos_m[:, 2]
    apex = int(np.argmax(z))
    below = np.nonzero(z[apex:] <= height_m)[0]
    t_c = float(t[-1]) if below.size == 0 else float(t[apex + below[0]])
    return float(min(max(t_c, 0.8 * t[-1]), t[-1]))


def _shift(m: Motion, t0: float) -> Motion:
    return Motion(m.t_s + t0, m.quat_wxyz, m.omega_body_rad_s, m.acc_world_mps2)


class FlightStore:
    """The simulated flights, in throw order, kept in an unnamed temporary file
    between the two passes over a session (a long session's flights on the 1 ms
    grid would not fit in memory; a file is written and read once, faster than
    simulating every flight twice). Use as a context manager."""

    def __init__(self) -> None:
        self._fh = tempfile.TemporaryFile()
        self._reading = False

    def put(self, *arrays: np.ndarray) -> None:
        for a in arrays:
            np.save(self._fh, np.asarray(a), allow_pickle=False)

    def get(self, n: int) -> list[np.ndarray]:
        if not self._reading:
            self._fh.seek(0)
            self._reading = True
        return [np.load(self._fh, allow_pickle=False) for _ in range(n)]

    def close(self) -> None:
        self._fh.close()

    def __enter__(self) -> FlightStore:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


@dataclass(frozen=True)
class SessionTimes:
    """What the first pass over a session knows before any handling motion is
    made: when the session ends and the last catch (seconds since power-up)."""

    t_end_s: float
    last_catch_s: float | None


def _flight_stats(fl, fm: Motion, gyro_limit_rad_s: float) -> dict:
    """The truth of one flight that its own motion gives (times are added later)."""
    w_b = fm.omega_body_rad_s
    tf = fm.t_s
    v_catch = np.asarray(fl.vel_mps)[min(len(fm.t_s), len(fl.vel_mps)) - 1]
    return dict(
        spin_release_rad_s=float(w_b[0, 2]),
        spin_mean_rad_s=_mean(tf, w_b[:, 2]),
        spin_decay_per_s=_decay_rate(tf, w_b[:, 2]),
        wobble_release_rad_s=float(np.hypot(*w_b[0, :2])),
        wobble_decay_per_s=_decay_rate(tf, np.hypot(w_b[:, 0], w_b[:, 1])),
        saturated=bool(np.any(np.abs(w_b[:, 2]) > gyro_limit_rad_s)),
        catch_speed_mps=float(np.linalg.norm(v_catch)),
        flight_source=str(fl.info.get("flight_source", fl.model)),
        spin_air_rad_s=-_phase_rate(tf, quat.rotate_inverse(
            fm.quat_wxyz, np.asarray(fl.vel_mps)[:len(tf)])),
        wobble_phase_rate_rad_s=_phase_rate(tf, w_b),
        spin_min_abs_rad_s=float(np.min(np.abs(w_b[:, 2]))),
        spin_max_abs_rad_s=float(np.max(np.abs(w_b[:, 2]))),
        extra={"landed": bool(fl.landed), "distance_m": float(np.hypot(
            *(fl.pos_m[len(fm.t_s) - 1, :2] - fl.pos_m[0, :2])))},
    )


def simulate_flights(plan: SessionPlan, store: FlightStore, dt_s: float = 1e-3,
                     gyro_limit_rad_s: float = 40.03, t0_s: float = 0.0,
                     inertia_ratio: float | None = None,
                     disc: DiscParams | str = DEFAULT_DISC) -> tuple[SessionTimes, list[dict]]:
    """First pass: every throw's flight simulated (to ``store``) and its own truth;
    the session's end from the phase durations (each handling phase lasts exactly
    its planned duration; a flight until its catch)."""
    stats = []
    t = t0_s + plan.start_hold_s
    last_catch = None
    for th in plan.throws:
        fl = simulate_flight(th.release, dt_s, inertia_ratio=inertia_ratio, disc=disc)
        fm = flight_to_motion(fl, _catch_time(fl, th.catch_height_m))
        v_catch = np.asarray(fl.vel_mps)[min(len(fm.t_s), len(fl.vel_mps)) - 1]
        store.put(fm.t_s, fm.quat_wxyz, fm.omega_body_rad_s, fm.acc_world_mps2,
                  quat.normalize(np.asarray(fl.quat_wxyz, dtype=float)[0]), v_catch)
        stats.append(_flight_stats(fl, fm, gyro_limit_rad_s))
        if th.carry_s > 0:
            t = t + th.carry_s
        t = t + th.hold_s
        t = t + th.grip_s
        t = t + th.swing_s
        t = t + fm.t_end
        last_catch = t
        t = t + th.catch_s
        t = t + th.settle_s
    t = t + plan.end_hold_s
    return SessionTimes(t_end_s=t, last_catch_s=last_catch), stats


def session_parts(plan: SessionPlan, store: FlightStore, stats: list[dict], dt_s: float = 1e-3,
                  t0_s: float = 0.0) -> Iterator[Motion | FlightTruth]:
    """Second pass: the session's motion, phase by phase in session time (each a
    ``Motion``, to be joined in order), and after each flight's motion its
    ``FlightTruth``. Flights come from ``store`` (``simulate_flights``)."""
    rng = np.random.default_rng(plan.seed + 7919)
    t = t0_s
    last: Motion | None = None

    def shifted(m: Motion) -> Motion:
        nonlocal t, last
        last = m
        out = _shift(m, t)
        t = t + m.t_end
        return out

    q = handling.level_attitude(rng, 5.0)
    yield shifted(handling.hold(plan.start_hold_s, q, rng, dt_s, tremor_scale=0.2))
    for i, th in enumerate(plan.throws):
        assert last is not None
        q = last.q_end
        if th.carry_s > 0:
            yield shifted(handling.carry(th.carry_s, q, rng, dt_s))
            q = last.q_end
        yield shifted(handling.hold(th.hold_s, q, rng, dt_s))
        q = last.q_end
        t_fm, q_fm, w_fm, a_fm, q_rel, v_catch = store.get(6)
        fm = Motion(t_fm, q_fm, w_fm, a_fm)
        rel = th.release
        sign = 1.0 if rel.spin_rad_s >= 0 else -1.0
        # swing start: the release tilt turned back against the spin, about world z
        q_start = quat.multiply(quat.from_axis_angle([0, 0, 1], -sign * th.sweep_rad), q_rel)
        v_rel = rel.speed_mps * np.array([
            math.cos(rel.launch_angle_rad) * math.cos(rel.heading_rad),
            math.cos(rel.launch_angle_rad) * math.sin(rel.heading_rad),
            math.sin(rel.launch_angle_rad)])
        back = -0.35 * v_rel / max(rel.speed_mps, 1e-9)
        yield shifted(handling.reorient(th.grip_s, q, q_start, dt_s, displacement_m=back))
        left = np.array([-math.sin(rel.heading_rad), math.cos(rel.heading_rad), 0.0])
        lateral = 0.25 * rel.speed_mps * sign * left
        yield shifted(handling.swing(th.swing_s, last.q_end, q_rel, rel.spin_rad_s, v_rel,
                                     lateral, dt_s))
        t_release = t
        # join: the flight's own first attitude is the release attitude
        yield shifted(fm)
        t_catch = t
        yield FlightTruth(index=i + 1, kind=th.kind, release_t_s=t_release, catch_t_s=t_catch,
                          duration_s=t_catch - t_release, release=_release_dict(rel),
                          **stats[i])
        yield shifted(handling.catch(th.catch_s, fm.q_end, fm.omega_body_rad_s[-1], v_catch,
                                     rng, dt_s))
        q_hold = handling.level_attitude(rng, 12.0)
        yield shifted(handling.reorient(th.settle_s, last.q_end, q_hold, dt_s))
    assert last is not None
    yield shifted(handling.hold(plan.end_hold_s, last.q_end, rng, dt_s))


def build_session(plan: SessionPlan, dt_s: float = 1e-3, gyro_limit_rad_s: float = 40.03,
                  t0_s: float = 0.0, inertia_ratio: float | None = None,
                  disc: DiscParams | str = DEFAULT_DISC) -> Session:
    """The true motion of the whole session and the truth of every flight, in
    memory (short sessions; ``host.synth.generate`` streams long ones)."""
    with FlightStore() as store:
        times, stats = simulate_flights(plan, store, dt_s, gyro_limit_rad_s, t0_s, inertia_ratio,
                                        disc)
        items = list(session_parts(plan, store, stats, dt_s, t0_s))
    flights = tuple(x for x in items if isinstance(x, FlightTruth))
    motion = concat([x for x in items if isinstance(x, Motion)])
    return Session(plan=plan, motion=motion, flights=flights, t_end_s=times.t_end_s)


def _release_dict(rel: ReleaseState) -> dict:
    d = asdict(rel)
    d["position_m"] = list(d["position_m"])
    d["wobble_rad_s"] = list(d["wobble_rad_s"])
    d["launch_angle_deg"] = math.degrees(rel.launch_angle_rad)
    d["pitch_deg"] = math.degrees(rel.pitch_rad)
    d["roll_deg"] = math.degrees(rel.roll_rad)
    d["heading_deg"] = math.degrees(rel.heading_rad)
    return d
