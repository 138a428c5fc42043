"""The files of ``host ingest -o OUTDIR``: flights.csv, flights.json, and per flight
its samples (flight_NNN.csv, or .parquet when pyarrow is installed) and its plot
(flight_NNN.png, ``host.report.plots``).

Plain functions over an ``host.ingest.IngestResult`` and its document
(``host.ingest.document``); an OSError from the file system (or
``host.atomic.OutputError`` for a target that must not be replaced) reaches the
caller.

The directory is written atomically (``host.atomic.atomic_dir``): under a
temporary name beside OUTDIR, moved into place at the end, so an interrupted
or failed run leaves no partial set under OUTDIR. Numbers are rounded to what
the measurement can tell (``rounded``): times to the card clock's microsecond,
everything else to 6 significant digits; the document carries
``schema_version``.
"""

from __future__ import annotations

import csv
import importlib.util
import json
import math
import os
from collections.abc import Callable

import numpy as np

from host.atomic import atomic_dir
from host.ingest import IngestResult, MeasuredFlight
from host.recording import Recording

#: version of the JSON document's layout (flights.json, ``--json``); raised when
#: a field changes meaning or goes away (new fields do not raise it)
SCHEMA_VERSION = 1

#: the files of an output directory (earlier ones not written again are removed)
OWNED = ("flights.csv", "flights.json", "flight_[0-9][0-9][0-9]*.csv",
         "flight_[0-9][0-9][0-9]*.parquet", "flight_[0-9][0-9][0-9]*.png")

#: flights.csv's first columns: the flight's events, then its stretch of samples
#: (``source``, the file, only when several were ingested together)
FIRST_COLUMNS = ("index", "source", "session", "release_s", "catch_s", "duration_s", "start_s",
                 "end_s", "start", "stop")

#: significant digits of numbers that are not times (an estimate's sigma is
#: never below 1e-5 of its value)
SIGNIFICANT = 6


def _is_time(key: str) -> bool:
    return key.endswith("_s") and not key.endswith(("_rad_s", "_1_s"))


def _round_value(key: str, v):
    if isinstance(v, bool) or not isinstance(v, float):
        return v
    if not math.isfinite(v):
        return v
    if _is_time(key):
        return round(v, 6)              # a time: the card clock counts microseconds
    return float(f"{v:.{SIGNIFICANT}g}")


def rounded(obj, key: str = ""):
    """A copy of ``obj`` (the document, or a part) with its floats rounded to what
    they can tell: keys ending in ``_s`` (times, not ``_rad_s`` or ``_1_s``) to 1e-6 s,
    other floats to SIGNIFICANT digits. Removes float noise such as
    14.837074000000001."""
    if isinstance(obj, dict):
        return {k: (_round_value(k, v) if isinstance(v, float) else
                    rounded(v, str(k)) if isinstance(v, dict | list | tuple) else v)
                for k, v in obj.items()}
    if isinstance(obj, list | tuple):
        return [rounded(v, key) for v in obj]
    return _round_value(key, obj)


def versioned(doc: dict) -> dict:
    """The document as written: ``schema_version`` first, numbers ``rounded``."""
    return {"schema_version": SCHEMA_VERSION, **rounded(doc)}


def csv_columns(rows: list[dict]) -> list[str]:
    """flights.csv's columns: FIRST_COLUMNS (those present), then the rest in order."""
    keys = list(rows[0].keys()) if rows else ["index"]
    first = [k for k in FIRST_COLUMNS if k in keys]
    return first + [k for k in keys if k not in first]


def sample_table(rec: Recording, mf: MeasuredFlight) -> dict:
    """The flight's samples as columns (times, sequence, the nine channels in SI, the
    clip flags, ``in_fit_window``) for flight_NNN.csv."""
    fr = mf.release
    s = slice(fr.start, fr.stop)
    t = rec.t_s[s]
    cols = {"t_s": t, "seq": rec.seq[s]}
    for j, a in enumerate("xyz"):
        cols[f"acc_{a}_mps2"] = rec.acc_mps2[s, j]
    for j, a in enumerate("xyz"):
        cols[f"gyro_{a}_rad_s"] = rec.gyro_rad_s[s, j]
    if rec.mag_T is not None:
        for j, a in enumerate("xyz"):
            cols[f"mag_{a}_T"] = rec.mag_T[s, j]
    for j, a in enumerate("xyz"):
        cols[f"acc_{a}_clip"] = rec.acc_clip[s, j].astype(np.int8)
    for j, a in enumerate("xyz"):
        cols[f"gyro_{a}_clip"] = rec.gyro_clip[s, j].astype(np.int8)
    cols["in_fit_window"] = ((t >= fr.window[0]) & (t <= fr.window[1])).astype(np.int8)
    return cols


def json_text(doc: dict) -> str:
    """``json.dumps(doc, indent=1, allow_nan=False)``, the same text, made faster: the
    rows of ``doc["flights"]`` (flat dicts of numbers and strings) go through json's C
    encoder (its item separator carries the indentation), the rest as json does it."""
    items = []
    for k, v in doc.items():
        if k == "flights" and isinstance(v, list) and v:
            text = "[\n" + ",\n".join(f"  {_row_json(r)}" for r in v) + "\n ]"
        else:
            text = json.dumps(v, indent=1, allow_nan=False).replace("\n", "\n ")
        items.append(f" {json.dumps(k)}: {text}")
    return "{\n" + ",\n".join(items) + "\n}" if items else "{}"


_SCALARS = frozenset((int, float, str, bool, type(None)))


def _row_json(row) -> str:
    """One flight row as ``json.dumps`` with indent 1 prints it at depth 2."""
    if not isinstance(row, dict) or not row or not all(type(v) in _SCALARS
                                                       for v in row.values()):
        return json.dumps(row, indent=1, allow_nan=False).replace("\n", "\n  ")
    inner = json.dumps(row, separators=(",\n   ", ": "), allow_nan=False)
    return "{\n   " + inner[1:-1] + "\n  }"


def samples_csv(cols: dict) -> str:
    """``pandas.DataFrame(cols).to_csv(index=False, float_format="%.9g")``, the same
    text, without pandas: a header of the names, then a line per sample; floats as
    %.9g (NaN empty), integers as they are."""
    names = list(cols)
    arrays = [np.asarray(cols[k]) for k in names]
    floats = [a.dtype.kind == "f" for a in arrays]
    lines = [",".join(names)]
    if any(f and np.isnan(a).any() for a, f in zip(arrays, floats, strict=True)):
        # %-formatting, as pandas' float_format does it
        text = [["" if v != v else "%.9g" % v for v in a.tolist()] if f  # noqa: UP031
                else [str(v) for v in a.tolist()] for a, f in zip(arrays, floats, strict=True)]
        lines += [",".join(r) for r in zip(*text, strict=True)]
    else:
        fmt = ",".join("%.9g" if f else "%d" for f in floats)
        lines += [fmt % r for r in zip(*(a.tolist() for a in arrays), strict=True)]
    return "\n".join(lines) + "\n"


def _write_summary(doc: dict, outdir: str) -> list[str]:
    """flights.csv (the document's flight rows, empty for missing) and flights.json."""
    doc = versioned(doc)
    rows = doc["flights"]
    path = os.path.join(outdir, "flights.csv")
    with open(path, "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=csv_columns(rows))
        w.writeheader()
        for r in rows:
            w.writerow({k: ("" if v is None else v) for k, v in r.items()})
    jpath = os.path.join(outdir, "flights.json")
    with open(jpath, "w") as f:
        f.write(json_text(doc))
    return [path, jpath]


def write_outputs(res: IngestResult, doc: dict, outdir: str, plots: bool = True,
                  progress: Callable[[str], None] | None = None,
                  extra: Callable[[str], list[str]] | None = None) -> list[str]:
    """flights.csv, flights.json, flight_NNN.csv|parquet and flight_NNN.png in
    ``outdir`` (atomically: see the module doc); returns the paths written.
    ``extra(dir)`` writes more files of the OWNED patterns into the same directory
    (``host ingest --reconstruct``: flight_NNN_trajectory.png)."""
    with atomic_dir(outdir, OWNED) as tmp:
        written = _write_all(res, doc, tmp, plots, progress)
        if extra is not None:
            written += extra(tmp)
    return [os.path.join(outdir, os.path.basename(p)) for p in written]


def _write_all(res: IngestResult, doc: dict, outdir: str, plots: bool,
               progress: Callable[[str], None] | None) -> list[str]:
    written = _write_summary(doc, outdir)
    parquet = importlib.util.find_spec("pyarrow") is not None
    if parquet:
        import pandas as pd
    if plots:
        from host.report.plots import plot_flight
    for k, mf in enumerate(res.flights):
        rec = res.recordings[mf.recording]
        stem = os.path.join(outdir, f"flight_{mf.number:03d}")
        if parquet:
            pd.DataFrame(sample_table(rec, mf)).to_parquet(stem + ".parquet", index=False)
            written.append(stem + ".parquet")
        else:
            with open(stem + ".csv", "w", newline="") as f:
                f.write(samples_csv(sample_table(rec, mf)))
            written.append(stem + ".csv")
        if plots:
            written.append(plot_flight(rec, mf.release, stem + ".png",
                                       title=_title(res, mf, rec)))
        if progress and (k + 1) % 25 == 0:
            progress(f"wrote {k + 1}/{len(res.flights)} flights")
    return written


def _title(res: IngestResult, mf: MeasuredFlight, rec: Recording) -> str:
    """The plot's title: file name, flight number, session."""
    source = os.path.basename(str(res.summary.get("source", ""))) or "?"
    return f"{source}: flight {mf.number} (session {rec.session})"
