"""Flight reconstruction inside ``host ingest`` (the default; ``--no-reconstruct``: off):
fields, simulations, plots.

``reconstruct_flights(res, disc)`` fits every measured flight of an
``host.ingest.IngestResult`` (host.flight.reconstruct) and simulates each
fitted release to the ground with the same disc. The result gives

- ``fields(index)``: the flat per-flight fields merged into the rows of
  flights.csv / the JSON (release_speed_m_s, launch_angle_deg, pitch_deg,
  aoa_deg, roll_deg, each with its ``*_sigma_*``, the fit's status and note,
  its reduced chi-square, the height prior, what is known of the heading (with a
  magnetometer: the throw's azimuth from magnetic north and the field's dip, with
  sigma), predicted time, distance, lateral);
- ``simulations``: the rows of the document's ``simulations`` (predicted
  against measured flight time), as ``--speed`` gives them;
- ``write_plots(outdir)``: flight_NNN_trajectory.png, side and top views.

A flight that is not fitted (inverted, rolling, too short) gets its status
and note and empty values; nothing else of ingest's output changes.
"""

from __future__ import annotations

import math
import os
from collections.abc import Callable
from dataclasses import dataclass, field

from host.flight.reconstruct import Reconstruction, predict, reconstruct_flight

FIELDS = ("release_speed_m_s", "release_speed_sigma_m_s", "launch_angle_deg",
          "launch_angle_sigma_deg", "pitch_deg", "pitch_sigma_deg", "aoa_deg", "aoa_sigma_deg",
          "roll_deg", "roll_sigma_deg", "recon_spin_rad_s", "recon_spin_sigma_rad_s",
          "recon_status", "recon_note", "recon_chi2_dof", "release_height_m",
          "release_height_note", "heading_note", "mag_heading_deg", "mag_heading_sigma_deg",
          "field_inclination_deg", "field_inclination_sigma_deg", "predicted_time_s",
          "predicted_distance_m", "predicted_lateral_m")


def _f(x) -> float | None:
    return float(x) if x is not None and math.isfinite(float(x)) else None


def _deg(x) -> float | None:
    return None if x is None or not math.isfinite(x) else math.degrees(x)


@dataclass
class Reconstructions:
    disc: str | None
    results: dict = field(default_factory=dict)       # flight number -> Reconstruction
    flights: dict = field(default_factory=dict)       # flight number -> predicted Flight

    def fields(self, number: int) -> dict:
        rc: Reconstruction | None = self.results.get(number)
        out: dict = dict.fromkeys(FIELDS)
        if rc is None:
            return out
        out["recon_status"] = rc.status
        out["recon_note"] = rc.reason if rc.status != "skipped" else f"{rc.attitude}: {rc.reason}"
        if not rc.ok:
            return out
        v, s = rc.values, rc.sigmas
        out.update(release_speed_m_s=_f(v["speed_mps"]), release_speed_sigma_m_s=_f(s["speed_mps"]),
                   launch_angle_deg=_deg(v["launch_angle_rad"]),
                   launch_angle_sigma_deg=_deg(s["launch_angle_rad"]),
                   pitch_deg=_deg(v["pitch_rad"]), pitch_sigma_deg=_deg(s["pitch_rad"]),
                   aoa_deg=_deg(rc.aoa_rad), aoa_sigma_deg=_deg(rc.aoa_sigma_rad),
                   roll_deg=_deg(v["roll_rad"]), roll_sigma_deg=_deg(s["roll_rad"]),
                   recon_spin_rad_s=_f(v["spin_rad_s"]),
                   recon_spin_sigma_rad_s=_f(s["spin_rad_s"]), recon_chi2_dof=_f(rc.chi2_dof),
                   release_height_m=_f(v["height_m"]),
                   release_height_note=rc.observable.get("height_m"),
                   heading_note=rc.observable.get("heading_rad"))
        if "mag_heading_rad" in v:      # the magnetometer's: the throw's azimuth from north
            out.update(mag_heading_deg=_deg(v["mag_heading_rad"] % (2 * math.pi)),
                       mag_heading_sigma_deg=_deg(s["mag_heading_rad"]),
                       field_inclination_deg=_deg(v["field_inclination_rad"]),
                       field_inclination_sigma_deg=_deg(s["field_inclination_rad"]))
        fl = self.flights.get(number)
        if fl is not None:
            summ = fl.summary()
            out.update(predicted_time_s=_f(summ["flight_time_s"]),
                       predicted_distance_m=_f(summ["distance_m"]),
                       predicted_lateral_m=_f(summ["lateral_m"]))
        return out

    def merge(self, doc: dict) -> None:
        """Add the fields to every flight row of an ingest document."""
        for row in doc.get("flights", []):
            row.update(self.fields(int(row["index"])))

    @property
    def simulations(self) -> list[dict]:
        out = []
        for number, rc in sorted(self.results.items()):
            d: dict = {"index": number, "model": "rigid", "source": "reconstructed release",
                       "disc": self.disc, "measured_time_s": _f(rc.measured_time_s)}
            f = self.fields(number)
            if f["predicted_time_s"] is None:
                d["error"] = f["recon_note"] or "no reconstruction"
                d["recon_status"] = f["recon_status"]
            else:
                d.update(predicted_time_s=f["predicted_time_s"],
                         time_diff_s=f["predicted_time_s"] - rc.measured_time_s,
                         distance_m=f["predicted_distance_m"], lateral_m=f["predicted_lateral_m"],
                         landed=bool(self.flights[number].landed))
                for k in ("release_speed_m_s", "release_speed_sigma_m_s", "launch_angle_deg",
                          "launch_angle_sigma_deg", "pitch_deg", "pitch_sigma_deg", "roll_deg",
                          "roll_sigma_deg", "recon_status"):
                    d[k] = f[k]
            out.append(d)
        return out

    def write_plots(self, outdir: str) -> list[str]:
        """flight_NNN_trajectory.png (side and top view) for every predicted flight."""
        if not self.flights:
            return []
        import matplotlib
        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
        written = []
        for number, fl in sorted(self.flights.items()):
            rc = self.results[number]
            fig, (ax1, ax2) = plt.subplots(2, 1, figsize=(7.0, 6.0), sharex=True)
            x, y, z = fl.pos_m[:, 0], fl.pos_m[:, 1], fl.pos_m[:, 2]
            ax1.plot(x, z)
            ax1.set_ylabel("height (m)")
            ax1.set_title(f"flight {number}: reconstructed release "
                          f"{rc.values['speed_mps']:.1f} m/s, launch "
                          f"{math.degrees(rc.values['launch_angle_rad']):.1f} deg, pitch "
                          f"{math.degrees(rc.values['pitch_rad']):.1f} deg, roll "
                          f"{math.degrees(rc.values['roll_rad']):.1f} deg ({rc.status})",
                          fontsize=8)
            t_meas = rc.measured_time_s
            if math.isfinite(t_meas) and t_meas <= fl.t_s[-1]:
                k = int(min(len(fl.t_s) - 1, max(0, round(t_meas / (fl.t_s[1] - fl.t_s[0])))))
                ax1.plot([x[k]], [z[k]], "x", label=f"measured end ({t_meas:.2f} s)")
                ax2.plot([x[k]], [y[k]], "x")
                ax1.legend(fontsize=7)
            ax2.plot(x, y)
            ax2.set_xlabel("downrange (m)")
            ax2.set_ylabel("left (m)")
            ax2.set_aspect("equal", adjustable="datalim")
            for ax in (ax1, ax2):
                ax.grid(True, alpha=0.3)
            path = os.path.join(outdir, f"flight_{number:03d}_trajectory.png")
            fig.savefig(path, dpi=100)
            plt.close(fig)
            written.append(path)
        return written


def check_disc(disc: str, reconstruct: bool) -> None:
    """ValueError (a usage message) for --disc with --no-reconstruct or an unusable disc."""
    if not reconstruct:
        raise ValueError("--disc has no effect with --no-reconstruct")
    from host.sim.discs import DiscFileError, load_disc
    try:
        load_disc(disc)
    except DiscFileError as exc:
        raise ValueError(f"--disc: {exc}") from None


def reconstruct_flights(res, disc: str | None = None,
                        progress: Callable[[str], None] | None = None) -> Reconstructions:
    """Fit and simulate every flight of ``res`` (an IngestResult) with ``disc``."""
    out = Reconstructions(disc)
    n = len(res.flights)
    for k, mf in enumerate(res.flights):
        rec = res.recordings[mf.recording]
        rc = reconstruct_flight(rec, mf.release, disc=disc)
        out.results[mf.number] = rc
        fl = predict(rc, disc=disc) if rc.ok else None
        if fl is not None:
            out.flights[mf.number] = fl
        if progress and n >= 10 and (k + 1) % 10 == 0:
            progress(f"reconstructed {k + 1}/{n} flights")
    return out
