"""One call from a seed to a card and its truth file.

    cfg = SynthConfig(seed=3, n_throws=6, rate_hz=40)
    synthesize_card(cfg, "card.txt")   # streamed, any length; also card.truth.json
    result = synthesize(cfg)           # or the whole session in memory (short ones)
    write(result, "card.txt")          # the same two files

The truth file (JSON, ``TRUTH_FORMAT``) holds per flight the release and
catch times (seconds since power-up, as the card's ``t_us``), the sampler
ticks they fall in, the spin at release, its mean and decay rate, the wobble
amplitude and decay, the throw kind and the release state used; plus the
disc, the sensor model, the biases drawn, the lost ticks and the power cut.
"""

from __future__ import annotations

import json
import logging
import math
from dataclasses import asdict, dataclass, field, replace
from pathlib import Path

import numpy as np

from host.atomic import atomic_file
from host.sim.discs import DEFAULT_DISC, resolve_disc
from host.synth import quat
from host.synth.motion import Joiner, Motion
from host.synth.output import (
    NativeCardSink,
    PythonCardSink,
    SampleSink,
    WriterError,
    write_card,
)
from host.synth.sensor import (
    Samples,
    Schedule,
    SensorModel,
    SensorStream,
    concat_samples,
    make_schedule,
)
from host.synth.session import (
    FlightStore,
    FlightTruth,
    Session,
    SessionPlan,
    _phase_rate,
    plan_session,
    session_parts,
    simulate_flights,
)

TRUTH_FORMAT = "dfr-synth-truth/1"

log = logging.getLogger(__name__)


@dataclass(frozen=True)
class SynthConfig:
    seed: int = 1
    n_throws: int | None = None            # None: the example mix (12 throws)
    kinds: tuple[str, ...] | None = None   # explicit throw kinds (overrides n_throws)
    rate_hz: float = 40.0
    jitter_ms: float = 0.3
    rate_error: float = 0.0                # fractional sampler rate error (+0.06: seed-like)
    drop_per_min: float = 0.5
    spin_range: tuple[float, float] | None = None   # |spin| rad/s for every throw
    speed_scale: float = 1.0
    hand: str = "right"                    # the thrower's hand (left mirrors spin and roll)
    power_cut: bool = True                 # cut the power during the final hold
    power_up_s: float = 1.2                # recording starts this long after power-up
    dt_s: float = 1e-3                     # grid of the true motion
    sensor: SensorModel = field(default_factory=SensorModel)
    inertia_ratio: float | None = None     # I3/I1 of the disc; None: the disc's (Ultra-Star 1.93)
    disc: str = DEFAULT_DISC               # the flights' disc: a host/sim/discs name or a file


@dataclass(frozen=True)
class SynthResult:
    config: SynthConfig
    session: Session
    samples: Samples
    power_cut_at_us: int | None
    truth: dict


class _Window:
    """The joined motion around the ticks being read: parts are appended at the
    end, nodes no read needs any more are dropped at the start."""

    def __init__(self) -> None:
        self.parts: list[Motion] = []
        self._joined: Motion | None = None

    def extend(self, m: Motion) -> None:
        if len(m.t_s):
            self.parts.append(m)
            self._joined = None

    @property
    def motion(self) -> Motion:
        if self._joined is None:
            self._joined = Motion(*(np.concatenate([getattr(p, f) for p in self.parts])
                                    for f in ("t_s", "quat_wxyz", "omega_body_rad_s",
                                              "acc_world_mps2")))
            self.parts = [self._joined]
        return self._joined

    def drop_before(self, t_s: float, spare: int = 3) -> None:
        """Drop the nodes more than ``spare`` nodes before ``t_s``."""
        m = self.motion
        i = max(0, int(np.searchsorted(m.t_s, t_s)) - spare)
        if i > 0:
            self._joined = Motion(m.t_s[i:], m.quat_wxyz[i:], m.omega_body_rad_s[i:],
                                  m.acc_world_mps2[i:])
            self.parts = [self._joined]


def _spin_field(sensor: SensorModel, before: Motion, fm: Motion, f: FlightTruth) -> float:
    """Minus the turning rate of the Earth's field in the body frame over the flight
    (the joined nodes from release to catch: the node before the flight's, and its)."""
    t = np.concatenate([before.t_s[-1:], fm.t_s])
    q = np.concatenate([before.quat_wxyz[-1:], fm.quat_wxyz])
    m = (t >= f.release_t_s) & (t <= f.catch_t_s)
    b_body = quat.rotate_inverse(q[m], sensor.field_world_T())
    return -_phase_rate(t[m], b_body)


def _clipped(sensor: SensorModel, gz: np.ndarray) -> np.ndarray:
    """Ticks whose gyro z count is at the clip (the raw limit, or the chip's own)."""
    if sensor.gyro_clip_dps is None:
        return np.abs(gz) >= 32767
    lo, hi = (v / sensor.gyro_lsb for v in sensor.gyro_clip_rad_s)
    return (gz >= math.floor(hi)) | (gz <= math.ceil(lo))


@dataclass(frozen=True)
class _Streamed:
    config: SynthConfig                 # the sensor's ODRs resolved
    plan: SessionPlan
    flights: tuple[FlightTruth, ...]
    t_end_s: float
    power_cut_at_us: int | None
    truth: dict


def _stream(cfg: SynthConfig, sink: SampleSink) -> _Streamed:
    """Generate the session throw by throw and hold by hold into ``sink``.

    Two passes: the first simulates every flight (kept in a temporary file) and
    so knows when the session ends, which the sampler's schedule needs; the
    second makes the handling motions, joins the parts and reads the sensors in
    chunks of ticks as the motion they need becomes available. Memory is that of
    one phase plus per-tick times; the output equals one pass over whole-session
    arrays."""
    if cfg.spin_range is not None:
        lo, hi = cfg.spin_range
        if not 0 <= lo <= hi:
            raise ValueError(f"spin range must be 0 <= A <= B, got {cfg.spin_range}")
    cfg = replace(cfg, sensor=cfg.sensor.for_rate(cfg.rate_hz))
    plan = plan_session(cfg.seed, kinds=cfg.kinds, n_throws=cfg.n_throws,
                        spin_range=cfg.spin_range, speed_scale=cfg.speed_scale,
                        hand=cfg.hand)
    with FlightStore() as store:
        times, stats = simulate_flights(plan, store, cfg.dt_s, cfg.sensor.gyro_clip_rad_s[1],
                                        cfg.power_up_s, cfg.inertia_ratio, cfg.disc)
        rng = np.random.default_rng(cfg.seed * 1000003 + 17)
        sched = make_schedule(cfg.power_up_s, times.t_end_s, cfg.rate_hz, rng,
                              jitter_ms=cfg.jitter_ms, rate_error=cfg.rate_error,
                              drop_per_min=cfg.drop_per_min)
        cut = None
        if cfg.power_cut:
            last_catch = cfg.power_up_s if times.last_catch_s is None else times.last_catch_s
            t_cut = last_catch + 0.5 * (times.t_end_s - last_catch) + 1.0
            cut = round(float(min(t_cut, times.t_end_s - 0.05)) * 1e6)
        sensors = SensorStream(sched, cfg.sensor, rng)
        sink.start(sched, cut)
        n = len(sched.t_us)
        gz = np.zeros(n, dtype=np.int64)
        flights: list[tuple[FlightTruth, float]] = []
        t_ticks = sched.t_s
        span = (cfg.power_up_s, times.t_end_s)
        lag = sensors.read_lag_s + 2 * cfg.dt_s
        joiner, window = Joiner(), _Window()
        done = 0
        prev = prev_before = Motion(np.zeros(0), np.zeros((0, 4)), np.zeros((0, 3)),
                                    np.zeros((0, 3)))

        # np.gradient (the angular acceleration at the nodes) picks its formula by
        # whether the whole grid is uniform: a stretch is read only once it is known
        # not to be (at once in practice); a uniform session is read whole at the end
        d0: float | None = None
        nonuniform = False
        t_last = -np.inf

        def read_to(b: int) -> None:
            nonlocal done
            if b <= done:
                return
            chunk = sensors.read(window.motion, done, b, span, False if nonuniform else None)
            gz[done:b] = chunk.gyro_counts[:, 2]
            sink.samples(chunk)
            done = b
            if done < n:
                window.drop_before(float(t_ticks[done]) - lag)

        for item in session_parts(plan, store, stats, cfg.dt_s, cfg.power_up_s):
            if isinstance(item, FlightTruth):
                flights.append((item, _spin_field(cfg.sensor, prev_before, prev, item)))
                continue
            joined = joiner.add(item)
            if not len(joined.t_s):
                continue
            prev_before, prev = prev, joined
            sink.motion(joined)
            window.extend(joined)
            steps = np.diff(np.concatenate([[t_last], joined.t_s]) if d0 is not None
                            else joined.t_s)
            t_last = float(joined.t_s[-1])
            if d0 is None and len(steps):
                d0 = float(steps[0])
            nonuniform = nonuniform or bool(np.any(steps != d0))
            wt = window.motion.t_s
            if nonuniform and len(wt) > 3:   # every read of these ticks lies inside the window
                read_to(int(np.searchsorted(t_ticks, wt[-3], side="left")))
        if float(window.motion.t_s[-1]) != times.t_end_s:
            raise RuntimeError("synth: the session's two passes disagree on its end")
        read_to(n)
    truth = make_truth(cfg, plan, flights, sched, gz, sensors.biases, cut)
    return _Streamed(cfg, plan, tuple(f for f, _ in flights), times.t_end_s, cut, truth)


class _Collect(SampleSink):
    def __init__(self) -> None:
        self.parts: list[Motion] = []
        self.chunks: list[Samples] = []

    def motion(self, m: Motion) -> None:
        self.parts.append(m)

    def samples(self, chunk: Samples) -> None:
        self.chunks.append(chunk)


def synthesize(cfg: SynthConfig) -> SynthResult:
    """The whole session in memory: its true motion, samples and truth (tests and
    short sessions; ``synthesize_card`` streams a session of any length to a card)."""
    sink = _Collect()
    out = _stream(cfg, sink)
    motion = Motion(*(np.concatenate([getattr(p, f) for p in sink.parts])
                      for f in ("t_s", "quat_wxyz", "omega_body_rad_s", "acc_world_mps2")))
    sess = Session(plan=out.plan, motion=motion, flights=out.flights, t_end_s=out.t_end_s)
    return SynthResult(out.config, sess, concat_samples(sink.chunks), out.power_cut_at_us,
                       out.truth)


def _tick_at(t_us: np.ndarray, t_s: float) -> int:
    """Index (seq) of the first tick at or after ``t_s``."""
    return int(np.searchsorted(t_us, math.ceil(t_s * 1e6)))


def make_truth(cfg: SynthConfig, plan: SessionPlan, flights: list[tuple[FlightTruth, float]],
               sched: Schedule, gz_counts: np.ndarray, biases: dict, cut_us) -> dict:
    """The truth file's content: ``flights`` are each flight's truth and the
    field's turning rate in it, ``gz_counts`` the gyro z count of every tick."""
    out = []
    for f, spin_field in flights:
        d = asdict(f)
        d["release_seq"] = _tick_at(sched.t_us, f.release_t_s)
        d["catch_seq"] = _tick_at(sched.t_us, f.catch_t_s)
        d["samples_in_flight"] = d["catch_seq"] - d["release_seq"]
        rec = ~sched.lost[d["release_seq"]:d["catch_seq"]]
        clip = _clipped(cfg.sensor, gz_counts[d["release_seq"]:d["catch_seq"]])[rec]
        d["gz_clip_fraction"] = float(clip.mean()) if clip.size else 0.0
        d["saturated"] = d["gz_clip_fraction"] >= 0.5
        d["spin_release_hz"] = abs(f.spin_release_rad_s) / (2 * math.pi)
        # the Earth's field turns in the body frame at minus the spin relative to it
        d["spin_field_rad_s"] = spin_field
        out.append(d)
    cfg_d = asdict(replace(cfg, sensor=SensorModel()))
    cfg_d.pop("sensor")
    lost = np.nonzero(sched.lost)[0]
    intervals = np.diff(sched.t_us)
    return {
        "format": TRUTH_FORMAT,
        "generator": cfg_d,
        "sensor": asdict(cfg.sensor),
        "gyro_limit_rad_s": cfg.sensor.gyro_limit_rad_s,
        "disc": resolve_disc(cfg.disc).name,
        "biases": biases,
        "session": {
            "t_start_us": int(sched.t_us[0]),
            "t_end_us": int(sched.t_us[-1]),
            "ticks": len(sched.t_us),
            "lost_seq": lost.tolist(),
            "interval_mean_us": float(np.mean(intervals)),
            "interval_std_us": float(np.std(intervals)),
            "power_cut_at_us": cut_us,
            "hand": plan.hand,
        },
        "flights": out,
    }


@dataclass(frozen=True)
class CardResult:
    """What ``synthesize_card`` wrote: the card, its truth file and the writer used."""

    config: SynthConfig
    power_cut_at_us: int | None
    truth: dict
    card: str
    truth_path: str
    writer: str


def synthesize_card(cfg: SynthConfig, card_path, writer: str = "auto") -> CardResult:
    """Generate the session and write its card and truth file as it goes, in memory
    independent of the session's length: the same card and truth as
    ``write(synthesize(cfg), card_path, writer)``. Both files appear complete or not
    at all. ``writer="auto"`` uses the Python writer when the native recorder cannot
    be built or run (a warning says why)."""
    if writer not in ("auto", "native", "python"):
        raise ValueError(f"writer must be auto, native or python, got {writer!r}")
    with atomic_file(str(card_path), "w+b") as out:
        out_ = None
        if writer in ("auto", "native"):
            try:
                out_ = _write_with(cfg, NativeCardSink(out, cfg.sensor.for_rate(cfg.rate_hz),
                                                       cfg.rate_hz))
            except WriterError as exc:
                if writer == "native":
                    raise
                log.warning("native recorder unavailable (%s); using the Python card writer",
                            str(exc).splitlines()[0])
                out.seek(0)
                out.truncate()
        if out_ is None:
            out_ = _write_with(cfg, PythonCardSink(out, cfg.sensor.for_rate(cfg.rate_hz),
                                                   cfg.rate_hz))
    streamed, used = out_
    truth = dict(streamed.truth)
    truth["card"] = Path(card_path).name
    truth["writer"] = used
    tp = truth_path(card_path)
    with atomic_file(str(tp), "w", encoding="utf-8") as fh:
        json.dump(truth, fh, indent=1, sort_keys=False)
        fh.write("\n")
    return CardResult(streamed.config, streamed.power_cut_at_us, truth, str(card_path), str(tp),
                      used)


def _write_with(cfg: SynthConfig, sink: SampleSink) -> tuple[_Streamed, str]:
    try:
        streamed = _stream(cfg, sink)
    except BaseException:
        sink.abort()
        raise
    return streamed, sink.finish()


def truth_path(card_path) -> Path:
    p = Path(card_path)
    return p.with_name(p.name + ".truth.json") if p.suffix != ".txt" else \
        p.with_name(p.stem + ".truth.json")


def write(result: SynthResult, card_path, writer: str = "auto") -> dict:
    """Write the card and its truth file; returns ``{"card", "truth", "writer"}``."""
    used = write_card(card_path, result.samples, result.config.sensor, result.config.rate_hz,
                      writer=writer, power_cut_at_us=result.power_cut_at_us)
    truth = dict(result.truth)
    truth["card"] = Path(card_path).name
    truth["writer"] = used
    tp = truth_path(card_path)
    with open(tp, "w", encoding="utf-8") as fh:
        json.dump(truth, fh, indent=1, sort_keys=False)
        fh.write("\n")
    return {"card": str(card_path), "truth": str(tp), "writer": used}
