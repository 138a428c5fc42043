"""Writing synthetic samples to a card: the native recorder, or the Python writer.

The native recorder (``firmware/native``, the firmware core built for the
host) replays a CSV of sensor-frame physical values, one row per sampler
tick, through emulated sensor registers, the real drivers and the real card
writer: the card is byte-for-byte what the device writes. ``host.cardwrite``
is the pure-Python twin of that writer; tests/host/test_synth_writers.py
proves both give identical cards from the same samples.
"""

from __future__ import annotations

import contextlib
import logging
import os
import shutil
import subprocess
import tempfile
from pathlib import Path
from typing import IO

import numpy as np

from host import cardwrite
from host.synth.motion import Motion
from host.synth.sensor import Samples, Schedule, SensorModel

log = logging.getLogger(__name__)

ROOT = Path(__file__).resolve().parents[2]
PIO_BINARY = ROOT / ".pio" / "build" / "native_recorder" / "program"
GPP_BINARY = ROOT / "build" / "native_recorder"


class WriterError(RuntimeError):
    """The requested card writer cannot be used (message says why)."""


def build_native_recorder(force: bool = False) -> Path:
    """Build the native recorder with g++ through ``firmware/native/build.sh``
    (no PlatformIO needed); rebuilt when a source is newer. Returns its path."""
    script = ROOT / "firmware" / "native" / "build.sh"
    if not script.is_file():
        raise WriterError(f"no native recorder build script at {script}")
    if shutil.which(os.environ.get("CXX", "g++")) is None:
        raise WriterError("g++ not found: cannot build the native recorder")
    srcs = [p for d in (ROOT / "firmware" / "native", ROOT / "firmware" / "lib")
            for p in d.rglob("*") if p.suffix in (".cpp", ".h")]
    newest = max(p.stat().st_mtime for p in [*srcs, script])
    if GPP_BINARY.exists() and not force and GPP_BINARY.stat().st_mtime >= newest:
        return GPP_BINARY
    GPP_BINARY.parent.mkdir(parents=True, exist_ok=True)
    tmp = GPP_BINARY.with_name(f"{GPP_BINARY.name}.tmp{os.getpid()}")
    res = subprocess.run(["bash", str(script), str(tmp)], capture_output=True, text=True)
    if res.returncode != 0:
        raise WriterError("building the native recorder failed:\n" + res.stderr[-4000:])
    os.replace(tmp, GPP_BINARY)
    return GPP_BINARY


def native_recorder(build: bool = True) -> Path:
    """Path of a usable native recorder binary (environment, PlatformIO, or g++)."""
    env = os.environ.get("DFR_NATIVE_RECORDER")
    if env:
        if not Path(env).is_file():
            raise WriterError(f"DFR_NATIVE_RECORDER={env} is not a file")
        return Path(env)
    if PIO_BINARY.is_file():
        return PIO_BINARY
    if build:
        return build_native_recorder()
    if GPP_BINARY.is_file():
        return GPP_BINARY
    raise WriterError("native recorder not built")


def sensor_config(model: SensorModel) -> cardwrite.SensorConfig:
    """The card header's sensor configuration (ODRs must be resolved:
    ``model.for_rate(rate)``)."""
    if model.gyro_odr_hz is None or model.accel_odr_hz is None:
        raise ValueError("sensor_config: resolve the ODRs first (SensorModel.for_rate)")
    return cardwrite.SensorConfig(
        gyro_fs_dps=model.gyro_fs_dps, accel_fs_g=model.accel_fs_g,
        mag_gain_gauss=1.3 if model.mag_present else None,
        gyro_odr_hz=int(model.gyro_odr_hz), accel_odr_hz=int(model.accel_odr_hz),
        mag_odr_hz=int(model.mag_odr_hz))


def mount_arg(model: SensorModel) -> str:
    """The ``--mount`` argument of the native recorder / ``#mount`` line content."""
    x, y, z = model.mount_axes
    ox, oy, oz = model.offset_m
    return f"x={x},y={y},z={z},offset_x_m={ox:g},offset_y_m={oy:g},offset_z_m={oz:g}"


CSV_COLUMNS = ("t_us", "acc_x_mps2", "acc_y_mps2", "acc_z_mps2",
               "gyro_x_rad_s", "gyro_y_rad_s", "gyro_z_rad_s", "mag_x_T", "mag_y_T", "mag_z_T",
               "fault")     # fault: a dropped sample, the gyro NACKs that tick


def csv_rows(samples: Samples) -> str:
    """The replay CSV's rows of ``samples`` (each ending in a newline): sensor frame,
    SI, the magnetometer's columns zero without one."""
    mag = samples.mag_T if samples.mag_T is not None else np.zeros_like(samples.acc_mps2)
    phys = np.concatenate([np.asarray(d, dtype=float)
                           for d in (samples.acc_mps2, samples.gyro_rad_s, mag)], axis=1)
    fmt = "%d," + ",".join(["%.17g"] * phys.shape[1]) + ",%s\n"
    faults = np.where(samples.lost, "nack_gyro", "").tolist()
    return "".join([fmt % (t, *p, f) for t, p, f in zip(samples.t_us.tolist(), phys.tolist(),
                                                          faults, strict=True)])


def write_csv(path, samples: Samples) -> None:
    """The native recorder's replay CSV: one row per sampler tick, sensor frame, SI."""
    with open(path, "w", encoding="ascii", newline="\n") as fh:
        fh.write(",".join(CSV_COLUMNS) + "\n")
        fh.write(csv_rows(samples))


def write_native(card_path, samples: Samples, model: SensorModel, rate_hz: float,
                 power_cut_at_us: int | None = None, binary: Path | None = None) -> None:
    if model.mag_present and model.mag_odr_hz != 220.0:
        raise WriterError("the native recorder runs the magnetometer at 220 Hz only")
    if float(rate_hz) != int(rate_hz) or not 10 <= rate_hz <= 400:
        raise WriterError(f"the native recorder needs an integer rate of 10-400 Hz, got {rate_hz}")
    exe = native_recorder() if binary is None else binary
    with tempfile.TemporaryDirectory(prefix="dfr_synth_") as tmp:
        csv = Path(tmp) / "samples.csv"
        out = Path(tmp) / "card"
        out.mkdir()
        write_csv(csv, samples)
        cmd = [str(exe), "--csv", str(csv), "--out-dir", str(out), "--rate", f"{rate_hz:g}",
               "--mount", mount_arg(model), "--trim", "--quiet"]
        if not model.mag_present:
            cmd.append("--no-mag")
        if power_cut_at_us is not None:
            cmd += ["--power-cut-at-us", str(int(power_cut_at_us))]
        res = subprocess.run(cmd, capture_output=True, text=True, stdin=subprocess.DEVNULL)
        if res.returncode != 0:
            raise WriterError(f"native recorder failed ({res.returncode}): "
                              f"{(res.stderr or res.stdout).strip()[-2000:]}")
        files = sorted(p for p in out.rglob("*") if p.is_file())
        if len(files) != 1:
            raise WriterError(f"native recorder wrote {len(files)} files, expected one card")
        _check_header(files[0], model)
        shutil.copyfile(files[0], card_path)


def _check_header(path: Path, model: SensorModel) -> None:
    """The recorder's configured ODRs must be the ones the samples were made with."""
    with open(path, "rb") as fh:
        head = fh.read(2048).decode("ascii", "replace")
    want = {"gyro": model.gyro_odr_hz, "accel": model.accel_odr_hz,
            "mag": model.mag_odr_hz if model.mag_present else None}
    for line in head.splitlines():
        if not line.startswith("#sensor,"):
            continue
        kv = dict(p.split("=", 1) for p in line.split("*")[0].split(",")[1:] if "=" in p)
        name, odr = kv.get("name", ""), kv.get("odr_hz")
        expected_hz = want.get(name)
        if odr is not None and expected_hz is not None and float(odr) != float(expected_hz):
            raise WriterError(f"the native recorder configured the {name} at {odr} Hz but the "
                              f"sensor model sampled it at {expected_hz:g} Hz "
                              "(update SensorModel.for_rate to the firmware's rule)")


def _lost_events(lost: np.ndarray, seq: np.ndarray) -> list[tuple[int, str, dict[str, str | int]]]:
    """The events of the lost ticks (the gyro NACKed) at their place among the
    recorded samples ``seq``, and the clean end's ``!stop``, as the firmware writes them."""
    events: list[tuple[int, str, dict[str, str | int]]] = []
    starts = np.nonzero(lost & ~np.concatenate([[False], lost[:-1]]))[0]
    for s in starts:
        e = s
        while e < len(lost) and lost[e]:
            e += 1
        idx = int(np.searchsorted(seq, e))          # before the next recorded sample
        # as the firmware logs a read failure: fault, the lost samples, recovery
        events.append((idx, "fault", {"sensor": "gyro", "status": "nack"}))
        events.append((idx, "lost", {"count": int(e - s), "from_seq": int(s),
                                     "reason": "sensor"}))
        events.append((idx, "recovered", {"sensor": "gyro"}))
    # a clean end: !stop counts the sampler's ticks, recorded or lost
    events.append((len(seq), "stop", {"reason": "command", "samples": len(lost)}))
    return events


def _raw(samples: Samples) -> np.ndarray:
    blocks = [samples.acc_counts, samples.gyro_counts]
    if samples.mag_counts is not None:
        blocks.append(samples.mag_counts)
    return np.concatenate(blocks, axis=1)


def card_session(samples: Samples, model: SensorModel, rate_hz: float) -> cardwrite.CardSession:
    """The Python writer's session: lost ticks (the gyro NACKed) become seq gaps
    with ``!fault``, ``!lost`` and ``!recovered`` events, as the firmware writes them."""
    keep = ~samples.lost
    seq = np.nonzero(keep)[0].astype(np.int64)
    ox, oy, oz = model.offset_m
    return cardwrite.CardSession(
        t_us=samples.t_us[keep], raw=_raw(samples)[keep], seq=seq, config=sensor_config(model),
        nominal_hz=rate_hz, mount=dict(zip("xyz", model.mount_axes, strict=True)),
        offset_m=(ox, oy, oz), events=tuple(_lost_events(samples.lost, seq)), stop=None)


def write_python(card_path, samples: Samples, model: SensorModel, rate_hz: float,
                 power_cut_at_us: int | None = None) -> None:
    """The same card from ``host.cardwrite`` (byte-identical to the native
    recorder's for a clean end). A power cut keeps the whole 512-byte sectors
    logged before it; the native recorder may also keep its last padded flush
    (every 250 ms), so after a cut the two can differ by up to a sector."""
    text = cardwrite.card_text([card_session(samples, model, rate_hz)])
    if power_cut_at_us is not None:
        text = _power_cut(text, power_cut_at_us)
    with open(card_path, "w", encoding="ascii", newline="\n") as fh:
        fh.write(text)


def _power_cut(text: str, cut_us: int) -> str:
    """What survives a power cut at ``cut_us``: every whole 512-byte sector of
    the lines logged before the cut (the partly filled sector is lost, as when
    the cut comes before the recorder's next flush)."""
    end = 0
    pos = 0
    for line in text.splitlines(keepends=True):
        pos += len(line)
        body = line.split("*", 1)[0]
        if body[:1].isdigit() and int(body.split(",", 2)[1]) > cut_us:
            break
        end = pos
    return text[:(end // 512) * 512]


def write_card(card_path, samples: Samples, model: SensorModel, rate_hz: float, *,
               writer: str = "auto", power_cut_at_us: int | None = None) -> str:
    """Write the card; returns the writer used ("native" or "python")."""
    if writer not in ("auto", "native", "python"):
        raise ValueError(f"writer must be auto, native or python, got {writer!r}")
    if writer in ("auto", "native"):
        try:
            write_native(card_path, samples, model, rate_hz, power_cut_at_us)
            return "native"
        except WriterError as exc:
            if writer == "native":
                raise
            log.warning("native recorder unavailable (%s); using the Python card writer",
                        str(exc).splitlines()[0])
    write_python(card_path, samples, model, rate_hz, power_cut_at_us)
    return "python"


class SampleSink:
    """Where a streamed session goes (``host.synth.generate``): ``start`` once the
    sampler's schedule and the power cut are known, then the joined motion parts
    and the sample chunks in time order, then ``finish`` (or ``abort``)."""

    def start(self, sched: Schedule, power_cut_at_us: int | None) -> None:
        """The session's ticks are known (before the first chunk)."""

    def motion(self, m: Motion) -> None:
        """A joined part of the true motion."""

    def samples(self, chunk: Samples) -> None:
        """The next ticks' samples."""

    def finish(self) -> str:
        """All samples are in; returns the writer used ("native", "python" or "")."""
        return ""

    def abort(self) -> None:
        """Generation failed: clean up, write nothing."""


class NativeCardSink(SampleSink):
    """The card from the native recorder, fed the replay CSV on its standard input
    chunk by chunk while the session is generated (the same card as
    ``write_native``); ``finish`` copies it to ``out`` (a binary file)."""

    def __init__(self, out: IO[bytes], model: SensorModel, rate_hz: float,
                 binary: Path | None = None) -> None:
        if model.mag_present and model.mag_odr_hz != 220.0:
            raise WriterError("the native recorder runs the magnetometer at 220 Hz only")
        if float(rate_hz) != int(rate_hz) or not 10 <= rate_hz <= 400:
            raise WriterError(
                f"the native recorder needs an integer rate of 10-400 Hz, got {rate_hz}")
        self.out, self.model, self.rate_hz = out, model, rate_hz
        self.exe = native_recorder() if binary is None else binary
        self._stack = contextlib.ExitStack()
        self._proc: subprocess.Popen[bytes] | None = None
        self._reading = False

    def start(self, sched: Schedule, power_cut_at_us: int | None) -> None:  # noqa: ARG002
        self._dir = Path(self._stack.enter_context(
            tempfile.TemporaryDirectory(prefix="dfr_synth_")))
        (self._dir / "card").mkdir()
        cmd = [str(self.exe), "--csv", "-", "--out-dir", str(self._dir / "card"), "--rate",
               f"{self.rate_hz:g}", "--mount", mount_arg(self.model), "--trim", "--quiet"]
        if not self.model.mag_present:
            cmd.append("--no-mag")
        if power_cut_at_us is not None:
            cmd += ["--power-cut-at-us", str(int(power_cut_at_us))]
        log = self._stack.enter_context(open(self._dir / "log", "w+b"))
        self._log = log
        self._proc = subprocess.Popen(cmd, stdin=subprocess.PIPE, stdout=log, stderr=log)
        self._stack.callback(self._stop)
        self._reading = True
        self._send(",".join(CSV_COLUMNS) + "\n")

    def _send(self, text: str) -> None:
        if not self._reading or self._proc is None or self._proc.stdin is None:
            return
        try:
            self._proc.stdin.write(text.encode("ascii"))
        except BrokenPipeError:     # it stopped reading: the power cut (or a failure, below)
            self._reading = False

    def samples(self, chunk: Samples) -> None:
        self._send(csv_rows(chunk))

    def _stop(self) -> None:
        """The recorder gone (killed if it still runs) and its input closed."""
        assert self._proc is not None
        if self._proc.poll() is None and not self._reading:
            self._proc.wait()
        if self._proc.poll() is None:
            self._proc.kill()
            self._proc.wait()
        if self._proc.stdin is not None:
            with contextlib.suppress(BrokenPipeError):
                self._proc.stdin.close()

    def finish(self) -> str:
        assert self._proc is not None
        with self._stack:
            with contextlib.suppress(BrokenPipeError):
                if self._proc.stdin is not None:
                    self._proc.stdin.close()
            rc = self._proc.wait()
            if rc != 0:
                self._log.seek(0)
                msg = self._log.read().decode("ascii", "replace").strip()[-2000:]
                raise WriterError(f"native recorder failed ({rc}): {msg}")
            files = sorted(p for p in (self._dir / "card").rglob("*") if p.is_file())
            if len(files) != 1:
                raise WriterError(f"native recorder wrote {len(files)} files, expected one card")
            _check_header(files[0], self.model)
            with open(files[0], "rb") as src:
                shutil.copyfileobj(src, self.out)
        return "native"

    def abort(self) -> None:
        self._reading = False
        if self._proc is not None and self._proc.poll() is None:
            self._proc.kill()
        self._stack.close()


class PythonCardSink(SampleSink):
    """The card from the Python writer, written to ``out`` (a binary file) chunk by
    chunk: the same bytes as ``write_python``."""

    def __init__(self, out: IO[bytes], model: SensorModel, rate_hz: float) -> None:
        self.out, self.model, self.rate_hz = out, model, rate_hz

    def start(self, sched: Schedule, power_cut_at_us: int | None) -> None:
        seq = np.nonzero(~sched.lost)[0].astype(np.int64)
        self._events = _lost_events(sched.lost, seq)   # in index order
        self._next_event = 0
        self._cut = power_cut_at_us
        self._ticks = 0             # ticks so far
        self._written = 0           # recorded samples so far
        self._start = self.out.tell()
        self._end: int | None = None    # bytes kept by the power cut, once it is reached
        ox, oy, oz = self.model.offset_m
        cs = cardwrite.CardSession(
            t_us=np.zeros(0, np.int64), raw=np.zeros((0, 0), np.int64),
            config=sensor_config(self.model), nominal_hz=self.rate_hz,
            mount=dict(zip("xyz", self.model.mount_axes, strict=True)), offset_m=(ox, oy, oz))
        self._put(cardwrite.format_header(cs.number, fw=cs.fw, nominal_hz=cs.nominal_hz,
                                          config=cs.config, mount=cs.mount,
                                          offset_m=cs.offset_m))

    def _put(self, text: str) -> None:
        self.out.write(text.encode("ascii"))

    def _events_to(self, index: int) -> None:
        """The events placed before recorded sample ``index`` (and any earlier)."""
        ev = self._events
        while self._next_event < len(ev) and ev[self._next_event][0] <= index:
            self._put(cardwrite.format_event(ev[self._next_event][1], ev[self._next_event][2]))
            self._next_event += 1

    def samples(self, chunk: Samples) -> None:
        keep = ~chunk.lost
        seq = np.nonzero(keep)[0].astype(np.int64) + self._ticks
        self._ticks += len(chunk.t_us)
        if self._end is not None:
            return
        t_us = chunk.t_us[keep]
        raw = _raw(chunk)[keep]
        stop = len(seq)
        if self._cut is not None:
            past = np.nonzero(t_us > self._cut)[0]
            if past.size:
                stop = int(past[0])
        pos = 0
        while pos < stop:
            self._events_to(self._written + pos)
            nxt = (self._events[self._next_event][0] - self._written
                   if self._next_event < len(self._events) else stop)
            end = min(stop, nxt)
            self._put(cardwrite.format_samples(seq[pos:end], t_us[pos:end], raw[pos:end]))
            pos = end
        self._written += stop
        self._events_to(self._written)
        if stop < len(seq):     # the power went before this sample: nothing more reaches the card
            self._end = self.out.tell()

    def finish(self) -> str:
        if self._end is None:
            self._events_to(self._written)      # those after the last sample, !stop
            self._end = self.out.tell()
        if self._cut is not None:   # only whole 512-byte sectors survive the cut
            self.out.flush()
            self.out.truncate(self._start + ((self._end - self._start) // 512) * 512)
            self.out.seek(0, os.SEEK_END)
        return "python"
