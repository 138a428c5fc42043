#!/usr/bin/env python3
"""The spin estimators on the six real flatball throws, against their unclipped gz.

``../shared/data/flatball`` (misc-protolabs/flatball-ins, CC-BY; see its
README): one throw per file, times from the nominal 81.5 Hz (the logs have no
time column). Printed per throw: gz, each estimator's value and error against
gz, its |error|/sigma, the combined spin, the rejected estimators, the spin
at release (and gz at the release sample), the inertia ratio measured by the
gyro phase's nutation line and by the accelerometer's wobble line (each against
the spin of the others; the gyro phase is read with the accelerometer's where
that line is seen, its value with the prior 1.93 +- 0.05 in brackets) and the
rate check; then 003 again with ``--trust-gyro-rate`` (its logger ran slow).

    python tools/bench/bench_flatball.py
"""

from __future__ import annotations

import math
import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT))

DATA = ROOT.parent / "shared" / "data" / "flatball"
if not DATA.is_dir():
    DATA = Path("/work/shared/data/flatball")
METHODS = ("accel_fit", "gyro_phase", "mag_phase")


def _row(name: str, res) -> None:
    mf = res.flights[0]
    fr = mf.release
    s = fr.spin
    gz = s.estimates["gyro_z"].spin_rad_s
    cells = []
    for m in METHODS:
        e = s.estimates[m]
        if e.valid:
            cells.append(f"{e.spin_rad_s:7.2f} ({(e.spin_rad_s / gz - 1) * 100:+5.1f} %, "
                         f"pull {abs(e.spin_rad_s - gz) / e.sigma_rad_s:4.2f})")
        else:
            cells.append(f"n/a ({e.reason[:40]})")
    gp = s.estimates["gyro_phase"].diagnostics
    if "prior_spin_rad_s" in gp:
        v = float(gp["prior_spin_rad_s"])
        cells[1] += f" [with the prior I3/I1: {v:7.2f} ({(v / gz - 1) * 100:+5.1f} %)]"
    rej = ",".join(s.rejected) or "-"
    ratio = s.inertia_ratio_measured
    print(f"{name}: gz {gz:7.2f} | " + " | ".join(f"{m} {c}" for m, c in zip(METHODS, cells,
                                                                            strict=True))
          + f" | combined {s.spin_rad_s:7.2f} +- {s.sigma_rad_s:.2f} | rejected {rej}"
          + f" | release {s.spin_release_rad_s:7.2f}"
          + (f" | I3/I1 gyro phase {ratio:.3f} +- {s.inertia_ratio_sigma:.3f}"
             if math.isfinite(ratio) else "")
          + (f" | I3/I1 accel wobble line {s.inertia_ratio_accel:.3f} +- "
             f"{s.inertia_ratio_accel_sigma:.3f}" if math.isfinite(s.inertia_ratio_accel)
             else " | accel wobble line not seen (chi2 "
             f"{s.estimates['accel_fit'].diagnostics.get('wobble_line_chi2', math.nan):.0f})"))
    for rc in res.summary.get("rate_check", []) if isinstance(res.summary, dict) else []:
        print(f"   {rc['message']}")


def main() -> int:
    from host.ingest import IngestOptions, ingest
    files = sorted(DATA.glob("2025-08-31-*.csv"))
    if not files:
        print("flatball data not found")
        return 1
    with np.errstate(all="ignore"):
        for f in files:
            res = ingest(str(f), IngestOptions(csv=True, csv_format="flatball", mount="+x,-y,-z"))
            _row(f.name[11:17], res)
        f = DATA / "2025-08-31-003-rf.csv"
        res = ingest(str(f), IngestOptions(csv=True, csv_format="flatball", mount="+x,-y,-z",
                                           trust_gyro_rate=True))
        _row("003-rf --trust-gyro-rate", res)
    return 0


if __name__ == "__main__":
    sys.exit(main())
