"""Ingestion: card or CSV -> recordings -> flights -> spin, wobble, release states.

``ingest(path, options)`` does all of it and returns an :class:`IngestResult`
without writing anything; ``host.commands.ingest`` prints and writes it
(with ``host.report``).
Bad input raises :class:`IngestError` with a message that names the file
(and the line, when there is one) and the problem.
"""

from __future__ import annotations

import logging
import math
import os
from collections.abc import Callable
from dataclasses import dataclass, field, replace
from typing import TYPE_CHECKING

import numpy as np

# the estimators (and the numerical libraries they load) are imported where they are
# used, so that ``host ingest`` checks its arguments before loading them
from host.flight.spin import DEFAULT_INERTIA_RATIO, DEFAULT_INERTIA_RATIO_SIGMA
from host.recording import Issue, Recording

if TYPE_CHECKING:
    from host.flight.release import FlightRelease
    from host.flight.split import FlightSegment

log = logging.getLogger(__name__)


#: relative time-base uncertainty of a log whose times come from a nominal rate
#: (the flatball logger's effective rate varied from 75 to 82 Hz between throws)
RATE_ONLY_TIME_SIGMA = 0.02


class IngestError(Exception):
    """Bad input: the message names the file, the line when known, and the problem."""


@dataclass(frozen=True)
class IngestOptions:
    hand: str = "right"
    inertia_ratio: float = DEFAULT_INERTIA_RATIO
    inertia_ratio_sigma: float = DEFAULT_INERTIA_RATIO_SIGMA
    threshold_rad_s: float | None = None     # split_flights threshold for unsaturated throws
    trim_s: float = 0.1                      # samples this close to release/catch are not fitted
    mount: str | None = None                 # "+x,-y,-z": overrides the card's #mount
    csv: bool | None = None                  # True: CSV, False: card, None: by content
    csv_format: str | None = None            # CSV preset name
    csv_options: dict = field(default_factory=dict)   # extra keywords for host.csvimport
    rate_hz: float | None = None             # sample rate for CSVs without a time column
    gyro_bias: bool = True                   # take the gyro bias (from quiet stretches) off
    time_sigma_rel: float | None = None      # time-base uncertainty; None: 0 with real
    #                                          timestamps, RATE_ONLY_TIME_SIGMA without
    trust_gyro_rate: bool = False            # rescale time-based spins by the gz-measured rate
    plateau_clips: bool = True               # mark flat gyro plateaus at the extremes clipped


@dataclass(frozen=True)
class MeasuredFlight:
    """A flight: its place in the recordings, its segment and its measurements."""

    number: int                  # 1, 2, ... over the whole input
    recording: int               # index into IngestResult.recordings
    segment: FlightSegment
    release: FlightRelease


@dataclass(frozen=True)
class IngestResult:
    source: str
    kind: str                    # "card" | "csv"
    recordings: list
    flights: list                # MeasuredFlight
    issues: list                 # host.recording.Issue
    summary: dict


def _looks_like_card(path: str) -> bool:
    with open(path, "rb") as f:
        head = f.read(4096)
    if head.lstrip(b"\0\xff\r\n").startswith(b"#DFR"):
        return True
    lines = head.split(b"\n")[:20]
    checked = sum(1 for ln in lines if len(ln.rstrip(b"\r")) >= 3
                  and ln.rstrip(b"\r")[-3:-2] == b"*")
    return checked >= max(1, len([ln for ln in lines if ln.strip()]) // 2)


def load(path: str, opts: IngestOptions) -> tuple[str, list[Recording], list[Issue], dict]:
    """Read a card or CSV into recordings (disc frame). Raises IngestError."""
    if not os.path.exists(path):
        raise IngestError(f"{path}: no such file")
    if os.path.isdir(path):
        raise IngestError(f"{path}: is a directory, not a card or CSV file")
    try:
        as_csv = opts.csv if opts.csv is not None else not _looks_like_card(path)
        binary = as_csv and opts.csv is None and _binary_bytes(path)
    except OSError as exc:
        raise IngestError(f"{path}: cannot read: {exc.strerror or exc}") from None
    if binary:
        raise IngestError(f"{path}: not a card and not a CSV log: {binary[0]} of its first "
                          f"{binary[1]} bytes are not text")
    if as_csv:
        try:
            return ("csv", *_load_csv(path, opts))
        except IngestError as exc:
            if opts.csv is not None:
                raise
            raise IngestError(f"{path}: not a card (no line ends in a card checksum), and "
                              f"not a CSV log this reader knows: {_short(str(exc), path)}"
                              ) from None
    return ("card", *_load_card(path, opts))


def _binary_bytes(path: str) -> tuple[int, int] | None:
    """(non-text bytes, bytes looked at) of the file's start if it is not text, else None."""
    with open(path, "rb") as f:
        head = f.read(4096)
    text = set(range(32, 127)) | {9, 10, 13}
    bad = sum(1 for b in head if b not in text)
    return (bad, len(head)) if head and bad > len(head) // 20 else None


def _short(msg: str, path: str, limit: int = 240) -> str:
    """The reason without the repeated file name, cut to ``limit`` characters."""
    msg = msg.removeprefix(f"{path}: ")
    return msg if len(msg) <= limit else msg[:limit] + "..."


def _load_card(path: str, opts: IngestOptions):
    from host.card import CardError, read_card
    try:
        card = read_card(path, mount=opts.mount)
    except CardError as exc:
        raise IngestError(str(exc) if path in str(exc) else f"{path}: {exc}") from None
    except ValueError as exc:        # a bad --mount
        raise IngestError(f"{path}: {exc}") from None
    recs = [s.to_recording() for s in card.sessions if s.n > 0]
    st = card.stats
    extra = {"lines": st.lines, "damaged_lines": st.damaged_lines,
             "unwritten_bytes": st.unwritten_bytes, "events": st.events}
    return recs, list(card.issues), extra


#: CsvOptions fields that take numbers, and how to split list/mapping options
_CSV_FLOATS = ("rate_hz", "gyro_fs_dps", "acc_fs_g")


def csv_options_from_strings(pairs: dict) -> dict:
    """Turn ``--csv-option KEY=VALUE`` strings into host.csvimport keywords.

    ``columns=ax:acc-x,gz:gyro-z`` maps roles to column names, ``names=a,b,c``
    names the columns of a file without a header; numbers are converted.
    Raises ValueError on an unknown key or a bad value.
    """
    from host.csvimport import CsvOptions
    out: dict = {}
    known = set(CsvOptions.__dataclass_fields__)
    for k, v in pairs.items():
        if k not in known:
            raise ValueError(f"unknown CSV option --csv-option {k}=...; known keys: "
                             f"{', '.join(CsvOptions.__dataclass_fields__)}")
        if k in _CSV_FLOATS:
            try:
                out[k] = float(v)
            except ValueError:
                raise ValueError(f"--csv-option {k}={v}: not a number") from None
        elif k == "columns":
            try:
                out[k] = dict(item.split(":", 1) for item in v.split(",") if item)
            except ValueError:
                raise ValueError(f"--csv-option columns={v}: expected ROLE:NAME,... "
                                 "(e.g. columns=gz:gyro-z,ax:acc-x)") from None
        elif k == "names":
            out[k] = [n.strip() for n in v.split(",")]
        else:
            out[k] = v
    return out


def _load_csv(path: str, opts: IngestOptions):
    from host import csvimport
    kw = dict(opts.csv_options)
    if opts.rate_hz:
        kw["rate_hz"] = opts.rate_hz
    if opts.mount:
        kw["mount"] = opts.mount
    try:
        out = csvimport.read_csv(path, preset=opts.csv_format, **kw)
    except (ValueError, TypeError, OSError) as exc:
        msg = str(exc)
        raise IngestError(msg if path in msg else f"{path}: {msg}") from None
    timed = "t" in (out.columns or {})
    # every assumption of the import (units, time base, full scales, clip levels, mount,
    # preset, importer version) and the disc's inertia-ratio prior, for the JSON
    assumptions = {**out.assumptions, "inertia_ratio_prior": {
        "ratio": opts.inertia_ratio, "sigma": opts.inertia_ratio_sigma}}
    return [out.recording], list(out.issues), {"rows": out.rows, "skipped_rows": out.skipped_rows,
                                               "time_from_rate": not timed,
                                               "assumptions": assumptions}


def summarise(kind: str, recs: list[Recording], issues: list[Issue], extra: dict) -> dict:
    """Card summary: sessions, samples, median rate, gaps, warnings."""
    n = sum(r.n for r in recs)
    dts = [np.diff(r.t_s) for r in recs if r.n > 1]
    dt = np.concatenate(dts) if dts else np.zeros(0)
    rate = float(1.0 / np.median(dt)) if dt.size else float("nan")
    gaps = lost = 0
    for r in recs:
        d = np.diff(r.seq)
        gaps += int(np.count_nonzero(d > 1))
        lost += int(np.sum(d[d > 1] - 1))
    by_sev: dict = {}
    for i in issues:
        by_sev[i.severity] = by_sev.get(i.severity, 0) + 1
    return dict(kind=kind, sessions=len(recs), samples=n, median_rate_hz=rate,
                duration_s=float(sum(r.t_s[-1] - r.t_s[0] for r in recs if r.n > 1)),
                gaps=gaps, lost_samples=lost, warnings=by_sev.get("warning", 0),
                errors=by_sev.get("error", 0), issues=[str(i) for i in issues], **extra)


@dataclass(frozen=True)
class Prepared:
    """A file read and split, before its flights are measured (``prepare``)."""

    path: str
    kind: str
    recordings: list             # per session, gyro bias off and plateau clips marked
    issues: list
    extra: dict
    time_sigma_rel: float
    biases: list                 # per session: the gyro bias taken off, or None
    segments: list               # per session: its FlightSegments


def prepare(path: str, opts: IngestOptions,
            say: Callable[[str], None] = lambda _msg: None) -> Prepared:
    """Read ``path`` and split its sessions into flights (no estimator run yet)."""
    from host.flight.clip import with_plateau_clips
    from host.flight.release import gyro_bias, without_gyro_bias
    from host.flight.split import split_flights
    kind, recs, issues, extra = load(path, opts)
    say(f"read {sum(r.n for r in recs)} samples in {len(recs)} session(s)")
    tsig = opts.time_sigma_rel
    if tsig is None:
        tsig = RATE_ONLY_TIME_SIGMA if extra.get("time_from_rate") else 0.0
    biases = []
    if opts.gyro_bias:
        for ri, rec in enumerate(recs):
            b = gyro_bias(rec)
            biases.append(None if b is None else [float(v) for v in b])
            if b is not None:
                recs[ri] = without_gyro_bias(rec, b)
    segments = []
    for ri, rec in enumerate(recs):
        if opts.plateau_clips:
            rec = recs[ri] = with_plateau_clips(rec)
        try:
            segments.append(split_flights(rec, threshold_rad_s=opts.threshold_rad_s))
        except ValueError as exc:
            raise IngestError(f"{path}: session {rec.session}: {exc}") from None
    return Prepared(path, kind, recs, issues, extra, tsig, biases, segments)


def measure_segments(rec: Recording, segments: list, opts: IngestOptions,
                     time_sigma_rel: float) -> list:
    """host.flight.release.measure_flight of each segment of ``rec``, in order."""
    from host.flight.release import measure_flight
    return [measure_flight(rec, seg, hand=opts.hand, inertia_ratio=opts.inertia_ratio,
                           inertia_ratio_sigma=opts.inertia_ratio_sigma, trim_s=opts.trim_s,
                           time_sigma_rel=time_sigma_rel) for seg in segments]


def finish(prep: Prepared, releases: list, opts: IngestOptions) -> IngestResult:
    """The IngestResult of a prepared file and its flights' measurements (``releases``:
    per session, one FlightRelease per segment)."""
    recs = prep.recordings
    flights: list[MeasuredFlight] = []
    rate_checks = []
    for ri, rec in enumerate(recs):
        first = len(flights)
        for seg, fr in zip(prep.segments[ri], releases[ri], strict=True):
            flights.append(MeasuredFlight(len(flights) + 1, ri, seg, fr))
        rate_checks.append(_rate_check(rec, flights, first, prep.time_sigma_rel,
                                       opts.trust_gyro_rate))
    summary = summarise(prep.kind, recs, prep.issues, prep.extra)
    summary["source"] = prep.path
    summary["flights"] = len(flights)
    summary["time_sigma_rel"] = prep.time_sigma_rel
    summary["gyro_bias_rad_s"] = prep.biases     # per session, None: not enough quiet
    summary["rate_check"] = [rc.as_dict() | {"message": rc.message} for rc in rate_checks]
    summary["plateau_clips"] = [r.meta.get("plateau_clips", []) for r in recs]
    return IngestResult(prep.path, prep.kind, recs, flights, prep.issues, summary)


def ingest(path: str, opts: IngestOptions | None = None,
           progress: Callable[[str], None] | None = None, jobs: int = 1) -> IngestResult:
    """Read ``path`` and measure every flight in it; ``jobs`` > 1: the flights are
    measured in that many processes (``host.ingest_jobs``), with the same results."""
    opts = IngestOptions() if opts is None else opts
    say = progress or (lambda _msg: None)
    prep = prepare(path, opts, say)
    if jobs > 1:
        from host.ingest_jobs import measure_pooled
        releases = measure_pooled([prep], opts, jobs, say)[0]
    else:
        releases = []
        for rec, segs in zip(prep.recordings, prep.segments, strict=True):
            out = []
            for k in range(0, len(segs), PROGRESS_FLIGHTS):
                out += measure_segments(rec, segs[k:k + PROGRESS_FLIGHTS], opts,
                                        prep.time_sigma_rel)
                if len(out) % PROGRESS_FLIGHTS == 0:
                    say(f"session {rec.session}: {len(out)}/{len(segs)} flights measured")
            say(f"session {rec.session}: {len(segs)} flight(s)")
            releases.append(out)
    return finish(prep, releases, opts)


#: flights between two progress messages of a session
PROGRESS_FLIGHTS = 50


def ingest_files(paths: list[str], opts: IngestOptions | None = None,
                 progress: Callable[[str], None] | None = None, jobs: int = 1) -> IngestResult:
    """``ingest`` of several files as one result (``merge``): flights numbered over all of
    them in the order given. The first file (in that order) that cannot be read raises
    its IngestError. ``jobs`` > 1: files are read and their flights measured in that
    many processes (``host.ingest_jobs``), with the same results."""
    opts = IngestOptions() if opts is None else opts
    if len(paths) == 1:
        return ingest(paths[0], opts, progress, jobs)
    if jobs > 1:
        from host.ingest_jobs import ingest_pooled
        return merge(ingest_pooled(paths, opts, jobs, progress))
    return merge([ingest(p, opts, _prefixed(progress, p)) for p in paths])


def _prefixed(progress: Callable[[str], None] | None, path: str
              ) -> Callable[[str], None] | None:
    """``progress`` with each message led by ``path``."""
    if progress is None:
        return None
    return lambda msg: progress(f"{path}: {msg}")


def merge(results: list[IngestResult]) -> IngestResult:
    """Several files' results as one: recordings and issues in order, flights numbered
    1.. over all; the summary adds up the counts and keeps each file's own summary
    under ``files`` (``source`` is the list of files). One result is returned as it is."""
    if len(results) == 1:
        return results[0]
    recs: list = []
    flights: list = []
    issues: list = []
    for res in results:
        for mf in res.flights:
            flights.append(replace(mf, number=len(flights) + 1,
                                   recording=mf.recording + len(recs)))
        recs += res.recordings
        issues += res.issues
    kinds = {res.kind for res in results}
    kind = kinds.pop() if len(kinds) == 1 else "mixed"
    summary = summarise(kind, recs, issues, {})
    summary["source"] = [res.source for res in results]
    summary["flights"] = len(flights)
    summary["files"] = [res.summary for res in results]
    return IngestResult(", ".join(res.source for res in results), kind, recs, flights, issues,
                        summary)


def _rate_check(rec: Recording, flights: list, first: int, tsig: float, apply: bool):
    """The session's clock against gz (host.flight.ratecheck); applied to its flights if asked."""
    from host.flight.ratecheck import apply_rate, check_rate
    dt = np.diff(rec.t_s)
    rate = float(1.0 / np.median(dt)) if dt.size else float("nan")
    mine = flights[first:]
    rc = check_rate(rec.session, rate, [(mf.number, mf.release) for mf in mine], tsig)
    if apply and rc.mismatch:
        for k, mf in enumerate(mine):
            flights[first + k] = replace(mf, release=apply_rate(mf.release, rc))
        rc = replace(rc, applied=True)
    return rc


def _f(x) -> float | None:
    """JSON-safe float: None for NaN/inf."""
    if x is None:
        return None
    x = float(x)
    return x if math.isfinite(x) else None


def flight_row(mf: MeasuredFlight) -> dict:
    """One flat row per flight (flights.csv and the JSON's flight list)."""
    from host.flight.spin import METHODS
    fr = mf.release
    s = fr.spin
    row: dict[str, object] = {
        "index": mf.number, "session": fr.session, "start": fr.start, "stop": fr.stop,
        "start_s": _f(mf.segment.start_s), "end_s": _f(mf.segment.end_s),
        "release_s": _f(fr.release_s), "catch_s": _f(fr.catch_s),
        "duration_s": _f(fr.duration_s), "saturated": fr.saturated,
        "spin_rad_s": _f(s.spin_rad_s), "spin_sigma_rad_s": _f(s.sigma_rad_s),
        "spin_rpm": _f(s.spin_rad_s * 60.0 / (2 * math.pi)),
        "disagree": s.disagree, "chi2_dof": _f(s.chi2_dof),
        "indirect_rad_s": _f(s.indirect_rad_s), "gz_pull": _f(s.gz_pull),
        "spin_sign": s.spin_sign, "spin_magnitude_rad_s": _f(s.magnitude_rad_s),
        "rejected": ",".join(s.rejected), "gz_constraint": s.constraint,
        "spin_release_rad_s": _f(s.spin_release_rad_s),
        "spin_release_sigma_rad_s": _f(s.spin_release_sigma_rad_s),
        "spin_decay_1_s": _f(s.decay_1_s),
    }
    for m in METHODS:
        e = s.estimates[m]
        row[f"{m}_rad_s"] = _f(e.spin_rad_s)
        row[f"{m}_sigma_rad_s"] = _f(e.sigma_rad_s)
        row[f"{m}_note"] = e.reason
    # where the phase follows the nutation line, its slope over the spin the other
    # estimators measured is the disc's I3/I1 (docs/ingest.md)
    row["inertia_ratio_measured"] = _f(s.inertia_ratio_measured)
    row["inertia_ratio_sigma"] = _f(s.inertia_ratio_sigma)
    # the accelerometer's wobble-line rate over that spin, where the line is seen: the
    # gyro phase is read with it (combined with the prior)
    row["inertia_ratio_accel"] = _f(s.inertia_ratio_accel)
    row["inertia_ratio_accel_sigma"] = _f(s.inertia_ratio_accel_sigma)
    w = fr.wobble
    row.update({
        "wobble_mean_rad_s": _f(w.mean_rad_s), "wobble_max_rad_s": _f(w.max_rad_s),
        "wobble_release_rad_s": _f(w.release_rad_s),
        "wobble_release_sigma_rad_s": _f(w.release_sigma_rad_s),
        # how the wobble at release was found (two-line / extrapolated) and the window's
        # extrapolation back to the release, whichever was used
        "wobble_release_method": w.release_method,
        "wobble_extrap_release_rad_s": _f(w.extrap_release_rad_s),
        "wobble_decay_1_s": _f(w.decay_1_s), "wobble_decay_sigma_1_s": _f(w.decay_sigma_1_s),
        "wobble_start_rad_s": _f(w.start_rad_s),
        "wobble_start_sigma_rad_s": _f(w.start_sigma_rad_s),
        "wobble_note": w.reason,
        "attitude": fr.attitude, "throw_type": fr.throw_type, "hand": fr.hand,
        "n_samples": fr.n_samples,
    })
    return row


def simulate_flight(mf: MeasuredFlight, speed_mps: float, launch_angle_rad: float,
                    pitch_rad: float, roll_rad: float = 0.0, model: str = "rigid") -> dict:
    """Simulate one flight with its measured spin; predicted against measured flight time."""
    from host.flight.release import to_release_state
    from host.sim import simulate
    fr = mf.release
    out = {"index": mf.number, "model": model, "measured_time_s": _f(fr.duration_s)}
    if fr.attitude == "inverted":
        out["error"] = "inverted flight: the simulator models upright discs"
        return out
    try:
        rs = to_release_state(fr, speed_mps, launch_angle_rad, pitch_rad, roll_rad)
        flight = simulate(rs, model=model)
    except (ValueError, ArithmeticError) as exc:
        out["error"] = str(exc)
        return out
    summ = flight.summary()
    pred = summ["flight_time_s"]
    out.update(spin_rad_s=_f(rs.spin_rad_s), predicted_time_s=_f(pred),
               time_diff_s=_f(pred - fr.duration_s), distance_m=_f(summ["distance_m"]),
               lateral_m=_f(summ["lateral_m"]), landed=bool(summ["landed"]))
    return out


def document(res: IngestResult, simulations: list | None = None) -> dict:
    """The JSON document of ``host ingest --json`` and flights.json."""
    summ = {k: (_f(v) if isinstance(v, float) else v) for k, v in res.summary.items()}
    if "files" in res.summary:       # several files (merge): each flight names its own
        summ["files"] = [{k: (_f(v) if isinstance(v, float) else v) for k, v in f.items()}
                         for f in res.summary["files"]]
        rows = []
        for mf in res.flights:
            row = flight_row(mf)
            rows.append({"index": row["index"], "source": res.recordings[mf.recording].source,
                         **row})
    else:
        rows = [flight_row(mf) for mf in res.flights]
    doc = {"card": summ, "flights": rows}
    if simulations is not None:
        doc["simulations"] = simulations
    return doc
