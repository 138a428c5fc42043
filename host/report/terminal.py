"""What ``host ingest`` prints on the terminal: the flight table or the JSON document
on stdout; the card's warnings and progress messages on stderr.

Plain functions over plain values (an ``host.ingest.IngestResult``, the
simulation rows of ``host.ingest.simulate_flight``, the document of
``host.ingest.document``); each prints to the stream given (stdout or stderr
by default) and returns nothing.
"""

from __future__ import annotations

import math
import os
import sys
from collections.abc import Callable
from typing import TextIO

from host.ingest import IngestResult, flight_row
from host.jsonout import json_stream

#: the table's columns and, in the line below the names, their units; with
#: simulations "pred" and "meas" (s) follow
COLUMNS = ("#", "sess", "release", "dur", "sat", "spin", "+-1sd", "spin", "accel", "gyro_ph",
           "mag_ph", "gz", "wobble", "decay", "type", "flag")
UNITS = ("", "", "s", "s", "", "rad/s", "rad/s", "rpm", "rad/s", "rad/s", "rad/s", "rad/s",
         "rad/s", "1/s", "", "")

#: what the table's words and flags mean, printed below it (``legend=False``: not)
LEGEND = (
    "release: the recorder's clock (s since power-up); dur: catch - release",
    "spin: the combined estimate, disc frame, + = counter-clockwise seen from above "
    "(right backhand -)",
    "+-1sd: its 1-sigma; accel, gyro_ph, mag_ph, gz: the four estimators; - = not valid here",
    "sat: yes = gz clipped at the gyro's range; wobble: mean |wxy|; decay: its exponential rate",
    "type: ? = attitude undecided, taken as upright; DISAGREE: estimators differ by > 3 sigma",
)


#: inputs larger than this get progress messages on stderr
PROGRESS_BYTES = 5 << 20


def _num(x, fmt="{:.2f}") -> str:
    return "-" if x is None or (isinstance(x, float) and not math.isfinite(x)) else fmt.format(x)


def print_issues(issues: list, out: TextIO | None = None) -> None:
    """Every issue above "info" severity, one per line (``file:line: severity: message``)."""
    out = out or sys.stderr
    for issue in issues:
        if issue.severity != "info":
            print(str(issue), file=out)


def progress_printer(path: str | list[str], quiet: bool = False
                     ) -> Callable[[str], None] | None:
    """A function printing ``ingest: MESSAGE`` lines to stderr when ``path`` (or the
    files of a list, together) is larger than PROGRESS_BYTES (and not ``quiet``), else
    None."""
    size = 0
    for p in [path] if isinstance(path, str) else path:
        try:
            size += os.path.getsize(p)
        except OSError:
            pass
    big = size > PROGRESS_BYTES
    return ((lambda msg: print(f"ingest: {msg}", file=sys.stderr, flush=True))
            if big and not quiet else None)


def recon_progress(path: str | list[str]) -> Callable[[str], None]:
    """``ingest: FILE: MESSAGE`` lines to stderr for the flight reconstruction (shown on
    any card with many flights, host.flight.reconstruct_ingest); several files are
    named together, comma-separated."""
    name = path if isinstance(path, str) else ", ".join(path)
    return lambda msg: print(f"ingest: {name}: {msg}", file=sys.stderr, flush=True)


def print_json(doc: dict, out: TextIO | None = None) -> None:
    """``doc`` as indented JSON (no NaN: ``host.ingest.document`` made them null), and a
    newline; with ``schema_version`` and rounded as flights.json (``output.versioned``)."""
    from host.report.output import json_text, versioned
    out = out or json_stream()       # the real stdout under host.jsonout's guard
    out.write(json_text(versioned(doc)) + "\n")


def _cells(r: dict) -> list[str]:
    """One table row (the COLUMNS) from a ``flight_row``."""
    return [str(r["index"]), str(r["session"]), _num(r["release_s"], "{:.2f}"),
            _num(r["duration_s"]), "yes" if r["saturated"] else "no",
            _num(r["spin_rad_s"]), _num(r["spin_sigma_rad_s"]), _num(r["spin_rpm"], "{:.0f}"),
            _num(r["accel_fit_rad_s"]), _num(r["gyro_phase_rad_s"]),
            _num(r["mag_phase_rad_s"]), _num(r["gyro_z_rad_s"]),
            _num(r["wobble_mean_rad_s"]), _num(r["wobble_decay_1_s"]), str(r["throw_type"]),
            _flag(r)]


def _flag(r: dict) -> str:
    """DISAGREE (with the estimators left out) and SIGN? (sign undecided), else empty."""
    out = []
    if r["disagree"]:
        out.append(f"DISAGREE(-{r['rejected']})" if r.get("rejected") else "DISAGREE")
    if r.get("spin_sign") == "unknown" and r.get("spin_magnitude_rad_s") is not None:
        out.append(f"SIGN?|{r['spin_magnitude_rad_s']:.2f}|")
    return " ".join(out)


#: the reconstruction's status in the table: a poor fit stands out
FIT_LABEL = {"ok": "ok", "poor": "POOR", "skipped": "skip"}


def _pm(d: dict, key: str) -> str:
    """value+-sigma of a reconstructed field (``key`` and its ``*_sigma_*``), '-' if none."""
    v = d.get(key)
    sig = d.get(key.replace("_m_s", "_sigma_m_s").replace("_deg", "_sigma_deg"))
    if v is None:
        return "-"
    return f"{v:.1f}+-{sig:.1f}" if sig is not None else f"{v:.1f}"


def print_table(res: IngestResult, sims: list | None = None, out: TextIO | None = None,
                legend: bool = True) -> None:
    """The card summary line, then one row per flight (with ``sims``: predicted/measured
    time) under a line of names and one of units, then the LEGEND."""
    out = out or sys.stdout
    for s in res.summary.get("files", [res.summary]):     # several files: a line each
        print(f"{s['source']}: {s['kind']}, {s['sessions']} session(s), {s['samples']} samples, "
              f"median rate {_num(s['median_rate_hz'], '{:.1f}')} Hz, {s['gaps']} gap(s), "
              f"{s['warnings']} warning(s), {s['flights']} flight(s)", file=out)
    if not res.flights:
        print("no flights found", file=out)
        return
    cols, units = list(COLUMNS), list(UNITS)
    rows = []
    simd = {d["index"]: d for d in sims or []}
    if sims:
        cols += ["pred", "meas"]
        units += ["s", "s"]
    recon = bool(sims) and any("source" in d for d in sims or [])
    if recon:          # host ingest --reconstruct: the fitted release, value+-sigma
        cols += ["V", "launch", "pitch", "roll", "fit"]
        units += ["m/s", "deg", "deg", "deg", ""]
    for mf in res.flights:
        r = flight_row(mf)
        row = _cells(r)
        if sims:
            d = simd.get(r["index"], {})
            row += [_num(d.get("predicted_time_s")), _num(d.get("measured_time_s"))]
        if recon:
            d = simd.get(r["index"], {})
            row += [_pm(d, k) for k in ("release_speed_m_s", "launch_angle_deg", "pitch_deg",
                                        "roll_deg")]
            row.append(FIT_LABEL.get(d.get("recon_status"), "-"))
        rows.append(row)
    width = [max(len(c), len(u), *(len(r[i]) for r in rows))
             for i, (c, u) in enumerate(zip(cols, units, strict=True))]
    for head in (cols, units):
        print("  ".join(c.rjust(w) for c, w in zip(head, width, strict=True)).rstrip(),
              file=out)
    for cells in rows:
        print("  ".join(v.rjust(w) for v, w in zip(cells, width, strict=True)).rstrip(),
              file=out)
    if recon:          # why a flight has no reconstructed release
        for mf in res.flights:
            d = simd.get(mf.number, {})
            if d.get("recon_status") == "skipped":
                print(f"flight {mf.number}: not reconstructed: {d.get('error')}", file=out)
    if legend:
        for line in LEGEND:
            print(line, file=out)
        if recon:
            print("pred: the flight time simulated from the reconstructed release (V, launch, "
                  "pitch, roll +-1sd); meas: dur", file=out)
            print("fit: ok, POOR (the recording does not fit the model well: do not trust "
                  "it; flights.csv recon_note says why) or skip (inverted, rolling, too "
                  "short)", file=out)
        elif sims:
            print("pred: the simulated flight time with the measured spin; meas: dur", file=out)
