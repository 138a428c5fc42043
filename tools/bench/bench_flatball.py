#!/usr/bin/env python3
"""The spin estimators on the six real flatball throws, against their unclipped gz.

``../shared/data/flatball`` (misc-protolabs/flatball-ins, CC-BY; see its
README): one throw per file, times from the nominal 81.5 Hz (the logs have no
time column). Printed per throw: gz, each estimator's value and error against
gz, its |error|/sigma, the combined spin, the rejected estimators, the spin
at release (and gz at the release sample), the measured inertia ratio and the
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
    rej = ",".join(s.rejected) or "-"
    ratio = s.inertia_ratio_measured
    print(f"{name}: gz {gz:7.2f} | " + " | ".join(f"{m} {c}" for m, c in zip(METHODS, cells,
                                                                            strict=True))
          + f" | combined {s.spin_rad_s:7.2f} +- {s.sigma_rad_s:.2f} | rejected {rej}"
          + f" | release {s.spin_release_rad_s:7.2f}"
          + (f" | I3/I1 measured {ratio:.3f} +- {s.inertia_ratio_sigma:.3f}"
             if math.isfinite(ratio) else ""))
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
