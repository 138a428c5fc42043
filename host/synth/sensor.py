"""The IMU as the recorder sees it: from true motion to sensor-frame samples.

Per channel: the chip's output data rate (sample-and-hold: the sampler reads
the chip's latest output, up to 1/ODR old), bias, white noise, the raw LSB
and the raw limits (clipping). The accelerometer measures the specific force
at its own position, ``R^T (a - g) + alpha x r + omega x (omega x r)``: in free
flight that is the aerodynamic force per mass plus the centripetal and
tangential terms of the mounting offset ``r``, not gravity. The magnetometer
measures the Earth's field (configurable strength, inclination, heading)
plus a hard-iron offset.

Sampling: ticks at the nominal rate (optionally off by ``rate_error``) with a
Gaussian timestamp jitter, occasional dropped ticks.

Numbers and their sources are in docs/synthetic.md.
"""

from __future__ import annotations

import copy
import dataclasses
import math
from dataclasses import dataclass, replace

import numpy as np

from host import cardwrite
from host.synth import quat
from host.synth.motion import Motion, at

G0 = 9.80665
DEG = math.pi / 180.0

# LSB sizes (datasheets; docs/card-format.md).
GYRO_LSB_RAD_S = {245: 8.75e-3 * DEG, 500: 17.5e-3 * DEG, 2000: 70e-3 * DEG}
ACCEL_LSB_MPS2 = {2: 1e-3 * G0, 4: 2e-3 * G0, 8: 4e-3 * G0, 16: 12e-3 * G0}
MAG_LSB_T_13 = (1e-4 / 1100.0, 1e-4 / 1100.0, 1e-4 / 980.0)   # gain 1.3 gauss
GYRO_RAW = (-32768, 32767)
ACCEL_RAW = (-2048, 2047)
MAG_RAW = (-2048, 2047)


@dataclass(frozen=True)
class SensorModel:
    """Sensor parameters. ``noise_scale`` multiplies every noise and bias."""

    gyro_fs_dps: int = 2000
    gyro_odr_hz: float | None = None        # None: what the firmware picks for the rate
    gyro_noise_dps_rthz: float = 0.011      # L3GD20H rate noise density
    gyro_bias_sigma_dps: float = 3.0        # zero-rate offset, per axis
    accel_fs_g: int = 16
    accel_odr_hz: float | None = None       # None: what the firmware picks for the rate
    accel_noise_mg: float = 4.0             # rms per sample
    accel_bias_sigma_mg: float = 30.0       # zero-g offset, per axis
    mag_present: bool = True
    mag_odr_hz: float = 220.0
    mag_noise_uT: float = 0.3               # rms per sample
    mag_hard_iron_sigma_uT: float = 3.0
    field_uT: float = 50.0                  # Earth's field strength
    field_inclination_deg: float = 60.0     # dip below horizontal (+ = down)
    field_heading_deg: float = 20.0         # horizontal component's azimuth from world +x
    mount_axes: tuple[str, str, str] = ("+x", "+y", "+z")   # sensor axis along disc x, y, z
    offset_m: tuple[float, float, float] = (0.015, 0.006, -0.018)  # sensor position, disc frame
    noise_scale: float = 1.0
    # where the gyro really clips (dps, negative and positive), when that is not the raw
    # limit: a chip clipping at 1998 of 2000 dps, or at one sign only. The card then
    # holds counts below the raw limit, not flagged as clipped.
    gyro_clip_dps: tuple[float, float] | None = None

    def for_rate(self, rate_hz: float) -> SensorModel:
        """ODRs resolved as the firmware does (``resolveOdr`` in the drivers: gyro
        200/400/800 Hz for rates up to 80/160/more; accelerometer 400 Hz up to
        160 Hz, else 1344 Hz). The native writer checks the card's header against it."""
        g = self.gyro_odr_hz
        if g is None:
            g = 200.0 if rate_hz <= 80 else 400.0 if rate_hz <= 160 else 800.0
        a = self.accel_odr_hz
        if a is None:
            a = 400.0 if rate_hz <= 160 else 1344.0
        return replace(self, gyro_odr_hz=float(g), accel_odr_hz=float(a))

    @property
    def gyro_bandwidth_hz(self) -> float:
        """Noise bandwidth: a quarter of the ODR (the L3GD20H's cut-offs are
        12.5-100 Hz for ODR 100-800 Hz)."""
        return 0.25 * float(self.gyro_odr_hz or 200.0)

    @property
    def gyro_lsb(self) -> float:
        return GYRO_LSB_RAD_S[self.gyro_fs_dps]

    @property
    def accel_lsb(self) -> float:
        return ACCEL_LSB_MPS2[self.accel_fs_g]

    @property
    def gyro_limit_rad_s(self) -> float:
        return GYRO_RAW[1] * self.gyro_lsb

    @property
    def gyro_clip_rad_s(self) -> tuple[float, float]:
        """(negative, positive) rate where the gyro's output stops."""
        if self.gyro_clip_dps is None:
            return GYRO_RAW[0] * self.gyro_lsb, GYRO_RAW[1] * self.gyro_lsb
        return self.gyro_clip_dps[0] * DEG, self.gyro_clip_dps[1] * DEG

    def field_world_T(self) -> np.ndarray:
        inc = math.radians(self.field_inclination_deg)
        hd = math.radians(self.field_heading_deg)
        f = self.field_uT * 1e-6
        return f * np.array([math.cos(inc) * math.cos(hd), math.cos(inc) * math.sin(hd),
                             -math.sin(inc)])


def mount_matrix(axes) -> np.ndarray:
    """M with disc = M @ sensor, from ("+x", "-y", ...) naming the sensor axis
    that points along disc x, y, z."""
    m = np.zeros((3, 3))
    used = set()
    for i, spec in enumerate(axes):
        if len(spec) != 2 or spec[0] not in "+-" or spec[1] not in "xyz":
            raise ValueError(f"mount axis {spec!r} is not one of +x, -x, +y, -y, +z, -z")
        j = "xyz".index(spec[1])
        if j in used:
            raise ValueError(f"mount axes {axes} use sensor axis {spec[1]} twice")
        used.add(j)
        m[i, j] = 1.0 if spec[0] == "+" else -1.0
    if np.linalg.det(m) < 0:
        raise ValueError(f"mount axes {axes} are not a right-handed rotation")
    return m


@dataclass(frozen=True)
class Schedule:
    """Sampler ticks: ``t_us`` per tick (sampling instant), ``lost`` True for
    ticks whose sample never reached the card."""

    t_us: np.ndarray     # (N,) int64
    lost: np.ndarray     # (N,) bool

    @property
    def t_s(self) -> np.ndarray:
        return self.t_us.astype(float) * 1e-6


def make_schedule(t_start_s: float, t_stop_s: float, rate_hz: float, rng, *,
                  jitter_ms: float = 0.3, rate_error: float = 0.0,
                  drop_per_min: float = 0.5) -> Schedule:
    """Ticks from ``t_start_s`` to ``t_stop_s``: period (1/rate)/(1+rate_error),
    Gaussian jitter (clipped to 40 % of a period), about ``drop_per_min``
    dropped samples a minute (single or short bursts)."""
    if not rate_hz > 0:
        raise ValueError(f"rate must be > 0 Hz, got {rate_hz}")
    period = 1.0 / (rate_hz * (1.0 + rate_error))
    n = math.floor((t_stop_s - t_start_s) / period) + 1
    jit = rng.normal(0.0, jitter_ms * 1e-3, size=n)
    jit = np.clip(jit, -0.4 * period, 0.4 * period)
    t = t_start_s + np.arange(n) * period + jit
    t_us = np.round(t * 1e6).astype(np.int64)
    t_us = np.maximum.accumulate(t_us)
    t_us[1:] = np.maximum(t_us[1:], t_us[:-1] + 1)
    lost = np.zeros(n, dtype=bool)
    n_events = rng.poisson(drop_per_min * n * period / 60.0)
    for start in rng.integers(1, max(2, n - 1), size=n_events):
        lost[start:start + int(rng.integers(1, 4))] = True
    return Schedule(t_us, lost)


@dataclass(frozen=True)
class Samples:
    """What the sampler reads per tick, sensor frame, physical units, already
    quantised to whole LSBs and clipped at the raw limits (so physical =
    counts x LSB exactly)."""

    t_us: np.ndarray
    lost: np.ndarray
    acc_mps2: np.ndarray
    gyro_rad_s: np.ndarray
    mag_T: np.ndarray | None
    acc_counts: np.ndarray
    gyro_counts: np.ndarray
    mag_counts: np.ndarray | None
    true_gyro_rad_s: np.ndarray     # before bias, noise and clipping (sensor frame)
    true_acc_mps2: np.ndarray
    biases: dict


def quantize(phys: np.ndarray, lsb, lo: int, hi: int) -> np.ndarray:
    """Raw counts: nearest LSB (half away from zero), clipped at the raw limits;
    the card writer's rule (``host.cardwrite.quantize``), as an int64 array."""
    return np.asarray(cardwrite.quantize(phys, lsb, lo, hi), dtype=np.int64)


def _held(t_s: np.ndarray, odr_hz: float, phase_s: float) -> tuple[np.ndarray, np.ndarray]:
    """(instant, index) of the chip's latest output at each read: the chip
    updates its output registers every 1/ODR and the sampler reads the latest."""
    idx = np.floor((t_s - phase_s) * odr_hz)
    return idx / odr_hz + phase_s, idx.astype(np.int64)


#: rows of noise drawn at a time when a chip's noise stream is skipped over
_SKIP_ROWS = 1 << 16


class _ChipNoise:
    """White noise per chip output (a held output read twice reads the same),
    drawn in output order from the chip's own place in the random stream, so
    the ticks can be read in consecutive chunks and get the draws one call over
    all of them would give."""

    def __init__(self, rng, sigma: float, n_outputs: int) -> None:
        self._rng = copy.deepcopy(rng)      # this chip's draws start here
        self._sigma = sigma
        self._last_idx: int | None = None
        self._last_row = np.zeros(3)
        left = n_outputs                    # the caller's stream goes on after them
        while left > 0:
            k = min(left, _SKIP_ROWS)
            rng.normal(0.0, sigma, size=(k, 3))
            left -= k

    def rows(self, idx: np.ndarray) -> np.ndarray:
        uniq, inv = np.unique(idx, return_inverse=True)
        if len(uniq) == 0:
            return np.zeros((0, 3))
        carry = self._last_idx is not None and int(uniq[0]) == self._last_idx
        if self._last_idx is not None and int(uniq[0]) < self._last_idx:
            raise ValueError("sensor reads must come in time order")
        new = self._rng.normal(0.0, self._sigma, size=(len(uniq) - int(carry), 3))
        rows = np.concatenate([self._last_row[None, :], new]) if carry else new
        self._last_idx = int(uniq[-1])
        self._last_row = rows[-1].copy()
        return rows[inv.reshape(-1)]


def _n_outputs(t_s: np.ndarray, odr_hz: float, phase_s: float) -> int:
    return len(np.unique(_held(t_s, odr_hz, phase_s)[1]))


class SensorStream:
    """The sensor model over one schedule, read in consecutive chunks of ticks.

    The random draws are those of one ``measure`` call over the whole schedule
    (phases, biases, then each chip's noise in output order), so reading the
    ticks in any chunks gives the same samples; ``rng`` is left where
    ``measure`` leaves it. Each chunk needs the motion around its ticks only
    (``read``)."""

    def __init__(self, sched: Schedule, model: SensorModel, rng) -> None:
        if model.gyro_odr_hz is None or model.accel_odr_hz is None:
            raise ValueError("measure: resolve the ODRs first (SensorModel.for_rate)")
        t = sched.t_s
        k = model.noise_scale
        self.sched, self.model = sched, model
        self.m_ds = mount_matrix(model.mount_axes)
        self.offset_m = np.asarray(model.offset_m, dtype=float)
        self.gyro_phase_s = rng.uniform(0, 1 / model.gyro_odr_hz)
        self.g_bias = rng.normal(0, model.gyro_bias_sigma_dps * DEG * k, size=3)
        g_sigma = model.gyro_noise_dps_rthz * DEG * math.sqrt(model.gyro_bandwidth_hz * math.pi / 2)
        self._g_noise = _ChipNoise(rng, g_sigma * k,
                                   _n_outputs(t, model.gyro_odr_hz, self.gyro_phase_s))
        self.accel_phase_s = rng.uniform(0, 1 / model.accel_odr_hz)
        self.a_bias = rng.normal(0, model.accel_bias_sigma_mg * 1e-3 * G0 * k, size=3)
        self._a_noise = _ChipNoise(rng, model.accel_noise_mg * 1e-3 * G0 * k,
                                   _n_outputs(t, model.accel_odr_hz, self.accel_phase_s))
        self.m_bias = np.zeros(3)
        self._m_noise: _ChipNoise | None = None
        if model.mag_present:
            self.mag_phase_s = rng.uniform(0, 1 / model.mag_odr_hz)
            self.m_bias = rng.normal(0, model.mag_hard_iron_sigma_uT * 1e-6 * k, size=3)
            self._m_noise = _ChipNoise(rng, model.mag_noise_uT * 1e-6 * k,
                                       _n_outputs(t, model.mag_odr_hz, self.mag_phase_s))
        self.biases = {"gyro_rad_s": self.g_bias.tolist(), "accel_mps2": self.a_bias.tolist(),
                       "mag_T": self.m_bias.tolist()}

    @property
    def read_lag_s(self) -> float:
        """How far before its tick a read's chip output can be (its ODR period)."""
        odrs = [self.model.gyro_odr_hz, self.model.accel_odr_hz]
        if self.model.mag_present:
            odrs.append(self.model.mag_odr_hz)
        return 1.0 / min(float(o) for o in odrs if o)

    def read(self, motion: Motion, a: int, b: int, span_s: tuple[float, float] | None = None,
             uniform: bool | None = None) -> Samples:
        """Samples of ticks ``a`` to ``b - 1``. ``motion`` is the whole motion, or a
        stretch of it holding the nodes around these ticks' reads (3 more each
        side); then ``span_s`` is the whole motion's (first, last) instant and
        ``uniform`` whether its grid is uniform (``motion.at``)."""
        model = self.model
        assert model.gyro_odr_hz is not None and model.accel_odr_hz is not None
        lo, hi = (motion.t_s[0], motion.t_s[-1]) if span_s is None else span_s
        t = self.sched.t_us[a:b].astype(float) * 1e-6       # = sched.t_s[a:b], not all of it
        m_ds, r = self.m_ds, self.offset_m
        g_world = np.array([0.0, 0.0, -G0])

        # gyro
        tg, ig = _held(t, model.gyro_odr_hz, self.gyro_phase_s)
        kg = at(motion, np.clip(tg, lo, hi), uniform)
        w_sensor = kg.omega_body_rad_s @ m_ds          # = (M^T w)^T row-wise
        gyro = w_sensor + self.g_bias + self._g_noise.rows(ig)
        if model.gyro_clip_dps is not None:
            gyro = np.clip(gyro, *model.gyro_clip_rad_s)
        gyro_counts = quantize(gyro, model.gyro_lsb, *GYRO_RAW)

        # accelerometer: specific force at the sensor's position
        ta, ia = _held(t, model.accel_odr_hz, self.accel_phase_s)
        ka = at(motion, np.clip(ta, lo, hi), uniform)
        f_cm = quat.rotate_inverse(ka.quat_wxyz, ka.acc_world_mps2 - g_world)
        w = ka.omega_body_rad_s
        f = f_cm + np.cross(ka.alpha_body_rad_s2, r) + np.cross(w, np.cross(w, r))
        f_sensor = f @ m_ds
        acc = f_sensor + self.a_bias + self._a_noise.rows(ia)
        acc_counts = quantize(acc, model.accel_lsb, *ACCEL_RAW)

        mag = mag_counts = None
        if self._m_noise is not None:
            tm, im = _held(t, model.mag_odr_hz, self.mag_phase_s)
            km = at(motion, np.clip(tm, lo, hi), uniform)
            bw = np.broadcast_to(model.field_world_T(), (len(t), 3))
            b_s = quat.rotate_inverse(km.quat_wxyz, bw) @ m_ds + self.m_bias \
                + self._m_noise.rows(im)
            mag_counts = quantize(b_s, np.array(MAG_LSB_T_13), *MAG_RAW)
            mag = mag_counts * np.array(MAG_LSB_T_13)

        return Samples(
            t_us=self.sched.t_us[a:b], lost=self.sched.lost[a:b],
            acc_mps2=acc_counts * model.accel_lsb, gyro_rad_s=gyro_counts * model.gyro_lsb,
            mag_T=mag, acc_counts=acc_counts, gyro_counts=gyro_counts, mag_counts=mag_counts,
            true_gyro_rad_s=w_sensor, true_acc_mps2=f_sensor, biases=self.biases)


def concat_samples(chunks: list[Samples]) -> Samples:
    """Consecutive chunks of one schedule's samples as one ``Samples``."""
    def cat(name: str):
        parts = [getattr(c, name) for c in chunks]
        return None if parts[0] is None else np.concatenate(parts)
    out = {f.name: cat(f.name) for f in dataclasses.fields(Samples) if f.name != "biases"}
    return Samples(**out, biases=chunks[0].biases)


def measure(motion: Motion, sched: Schedule, model: SensorModel, rng) -> Samples:
    """Sensor readings of ``motion`` at the ticks of ``sched`` (ODRs must be
    resolved: ``model.for_rate(rate)``)."""
    return SensorStream(sched, model, rng).read(motion, 0, len(sched.t_us))
