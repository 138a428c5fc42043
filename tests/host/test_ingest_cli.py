"""`host ingest` end to end: synthetic cards with truth, the flatball logs, bad input."""

from __future__ import annotations

import csv
import json
import math
import os

import numpy as np
import pytest
from flatball_data import FLATBALL_DIR as FLATBALL
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from host.cli import main
from host.ingest import IngestOptions, ingest


@pytest.fixture(scope="module")
def synth_card(tmp_path_factory):
    from host.synth.generate import SynthConfig, synthesize, write
    d = tmp_path_factory.mktemp("card")
    res = synthesize(SynthConfig(seed=3, n_throws=6, rate_hz=40))
    out = write(res, d / "card.txt", writer="python")
    with open(out["truth"]) as f:
        truth = json.load(f)
    return d / "card.txt", truth


def run(argv, capsys):
    code = main(argv)
    out = capsys.readouterr()
    return code, out.out, out.err


def test_missing_file_is_bad_input(tmp_path, capsys):
    missing = tmp_path / "nope.txt"
    code, out, err = run(["ingest", str(missing)], capsys)
    assert code == 1
    assert str(missing) in err and "no such file" in err
    assert "Traceback" not in err + out


def test_directory_is_bad_input(tmp_path, capsys):
    code, _, err = run(["ingest", str(tmp_path)], capsys)
    assert code == 1 and "directory" in err


def test_garbage_file_is_one_clear_error(tmp_path, capsys):
    p = tmp_path / "garbage.bin"
    p.write_bytes(bytes(range(256)) * 20)
    code, out, err = run(["ingest", str(p)], capsys)
    assert code == 1
    assert str(p) in err and "Traceback" not in err + out


@pytest.mark.parametrize("argv, needle", [
    (["--speed", "20"], "--launch-angle"),
    (["--pitch", "5"], "--speed"),
    (["--hand", "both"], "invalid choice"),
    (["--inertia-ratio", "0.5"], "inertia ratio"),
    (["--csv-option", "nonsense=1"], "unknown CSV option"),
    (["--rate", "-3"], "--rate"),
    (["--csv-format", "nosuch"], "unknown --csv-format"),
    (["--mount", "+x,+x,+z"], "--mount"),
    (["--mount", "+x,+y,-z"], "not a rotation"),
])
def test_usage_errors_exit_2(synth_card, capsys, argv, needle):
    code, _, err = run(["ingest", str(synth_card[0]), *argv], capsys)
    assert code == 2
    assert needle in err


def test_synthetic_card_json_and_files(synth_card, tmp_path, capsys):
    card, truth = synth_card
    outdir = tmp_path / "out"
    code, out, err = run(["ingest", str(card), "-o", str(outdir), "--json", "--no-plots"],
                         capsys)
    assert code == 0, err
    doc = json.loads(out)
    summ = doc["card"]
    assert summ["sessions"] == 1
    assert summ["samples"] > 2000
    assert summ["median_rate_hz"] == pytest.approx(40.0, rel=0.01)
    assert summ["lost_samples"] == len(truth["session"]["lost_seq"])
    assert any("truncated" in i for i in summ["issues"])      # the power cut's last line
    # the gyro bias, from the holds, is the one the sensor model drew (mount: identity)
    assert summ["gyro_bias_rad_s"][0] == pytest.approx(truth["biases"]["gyro_rad_s"], abs=0.005)
    flights = doc["flights"]
    assert len(flights) == len(truth["flights"])
    for f, t in zip(flights, truth["flights"], strict=True):
        for key in ("index", "start_s", "end_s", "duration_s", "saturated", "spin_rad_s",
                    "spin_sigma_rad_s", "accel_fit_rad_s", "gyro_phase_rad_s",
                    "mag_phase_rad_s", "gyro_z_rad_s"):
            assert key in f
        # ingestion: gz clipped anywhere in the flight; the truth's `saturated`: in most of
        # its samples. A spin decaying through the gyro's limit (a long flight) is both.
        assert f["saturated"] == (t["gz_clip_fraction"] > 0)
        assert f["spin_rad_s"] == pytest.approx(t["spin_mean_rad_s"], rel=0.01)
        assert f["mag_phase_rad_s"] == pytest.approx(t["spin_mean_rad_s"], rel=0.005)
        assert abs(f["release_s"] - t["release_t_s"]) < 0.1
        kind = t["kind"]
        if kind.startswith(("backhand", "forehand")):
            assert f["throw_type"].rstrip("?") == kind.split("_")[0]
    # files: flights.csv, flights.json, samples and plots per flight
    with open(outdir / "flights.csv") as fh:
        rows = list(csv.DictReader(fh))
    assert len(rows) == len(flights)
    assert float(rows[0]["spin_rad_s"]) == pytest.approx(flights[0]["spin_rad_s"])
    with open(outdir / "flights.json") as fh:
        assert json.load(fh)["flights"] == flights
    for k in range(1, len(flights) + 1):
        samples = outdir / f"flight_{k:03d}.csv"
        if not samples.exists():
            samples = samples.with_suffix(".parquet")   # when pyarrow is installed
        assert samples.stat().st_size > 1000
    import pandas as pd
    first = outdir / "flight_001.csv"
    df = pd.read_csv(first) if first.exists() else pd.read_parquet(first.with_suffix(".parquet"))
    assert list(df.columns[:3]) == ["t_s", "seq", "acc_x_mps2"] and "in_fit_window" in df
    seg = flights[0]
    assert df["t_s"].iloc[0] >= seg["release_s"] - 0.1
    assert df["t_s"].iloc[-1] <= seg["catch_s"] + 0.1
    assert df["in_fit_window"].sum() > 0.5 * len(df)


def test_plots_per_flight(tmp_path, capsys):
    from host.synth.generate import SynthConfig, synthesize, write
    res = synthesize(SynthConfig(seed=5, n_throws=2, rate_hz=40, power_cut=False))
    write(res, tmp_path / "card.txt", writer="python")
    code, _out, err = run(["ingest", str(tmp_path / "card.txt"), "-o", str(tmp_path / "o")],
                         capsys)
    assert code == 0, err
    # the signal plots; a fitted flight adds flight_NNN_trajectory.png (reconstruction,
    # on by default)
    pngs = sorted((tmp_path / "o").glob("flight_[0-9][0-9][0-9].png"))
    assert len(pngs) == 2
    for p in pngs:
        assert p.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and p.stat().st_size > 10_000


def test_table_and_no_plots(synth_card, tmp_path, capsys):
    """The table's own columns (without the reconstruction's, which test_reconstruct's
    ingest test checks)."""
    card, truth = synth_card
    code, out, _ = run(["ingest", str(card), "-o", str(tmp_path), "--no-plots",
                        "--no-reconstruct"], capsys)
    assert code == 0
    lines = out.splitlines()
    assert f"{len(truth['flights'])} flight(s)" in lines[0]
    from host.report.terminal import LEGEND
    header, units = lines[1].split(), lines[2].split()
    assert header[:4] == ["#", "sess", "release", "dur"]
    # every number column has its unit below it (rad/s, rpm, s, 1/s)
    assert units == ["s", "s", "rad/s", "rad/s", "rpm", "rad/s", "rad/s", "rad/s", "rad/s",
                     "rad/s", "1/s"]
    assert len(lines) == 3 + len(truth["flights"]) + len(LEGEND)
    legend = "\n".join(lines[-len(LEGEND):])
    for word in ("sat:", "+-1sd:", "?", "DISAGREE", "decay:", "release:"):
        assert word in legend
    # rpm is the spin's: rad/s * 60 / 2pi
    row = lines[3].split()
    assert float(row[7]) == pytest.approx(float(row[5]) * 60 / (2 * math.pi), abs=0.6)
    assert not list(tmp_path.glob("*.png"))
    assert (tmp_path / "flights.csv").exists()


def test_simulation_reports_predicted_against_measured(synth_card, capsys):
    card, _truth = synth_card
    code, out, err = run(["ingest", str(card), "--json", "--speed", "14", "--launch-angle", "4",
                          "--pitch", "8", "--model", "seed2d"], capsys)
    assert code == 0, err
    doc = json.loads(out)
    sims = doc["simulations"]
    assert len(sims) == len(doc["flights"])
    for s, f in zip(sims, doc["flights"], strict=True):
        assert s["measured_time_s"] == pytest.approx(f["duration_s"])
        if "error" in s:
            assert f["attitude"] == "inverted" or f["spin_rad_s"] is None
            continue
        assert s["spin_rad_s"] == pytest.approx(f["spin_release_rad_s"])
        assert 0.3 < s["predicted_time_s"] < 10
        # the JSON rounds each of the three to 1e-6 s on its own
        assert s["time_diff_s"] == pytest.approx(s["predicted_time_s"] - s["measured_time_s"],
                                                 abs=1.5e-6)


def test_damaged_card_still_gives_its_flights(synth_card, tmp_path, capsys):
    card, truth = synth_card
    blob = bytearray(card.read_bytes())
    # flip bytes in a few lines between flights and cut the file at the end
    for pos in range(2000, len(blob) // 2, 9000):
        blob[pos] ^= 0x55
    bad = tmp_path / "damaged.txt"
    bad.write_bytes(bytes(blob))
    code, out, err = run(["ingest", str(bad), "--json"], capsys)
    assert code == 0
    assert "checksum" in err or "damaged" in err
    assert len(json.loads(out)["flights"]) == len(truth["flights"])


@settings(max_examples=15, deadline=None,
          suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(cuts=st.lists(st.tuples(st.integers(0, 10**6), st.binary(min_size=0, max_size=40)),
                     max_size=6), keep=st.floats(0.0, 1.0))
def test_mutated_cards_never_traceback(synth_card, tmp_path, capsys, cuts, keep):
    card, _ = synth_card
    blob = bytearray(card.read_bytes())
    blob = blob[: max(1, int(len(blob) * keep))]
    for pos, data in cuts:
        p = pos % max(len(blob), 1)
        blob[p:p + len(data)] = data
    path = tmp_path / "mutant.txt"
    path.write_bytes(bytes(blob))
    code, out, err = run(["ingest", str(path), "--json"], capsys)
    assert code in (0, 1)
    assert "Traceback" not in err
    if code == 0:
        json.loads(out)


def test_ingest_api_options_hand(synth_card):
    card, _ = synth_card
    right = ingest(str(card), IngestOptions(hand="right"))
    left = ingest(str(card), IngestOptions(hand="left"))
    swap = {"backhand": "forehand", "forehand": "backhand", "hammer": "thumber",
            "thumber": "hammer"}
    for a, b in zip(right.flights, left.flights, strict=True):
        ta, tb = a.release.throw_type, b.release.throw_type
        assert swap.get(ta.rstrip("?"), ta.rstrip("?")) == tb.rstrip("?")


# ----------------------------------------------------------------------------- flatball

FLATBALL_FILES = {"001-rb": "backhand", "002-rb": "backhand", "003-rf": "forehand",
                  "004-rf": "forehand", "005-rh": "hammer", "006-rh": "hammer"}


def _flatball(name):
    if FLATBALL is None:
        pytest.skip("flatball data not found (see tests/host/flatball_data.py)")
    path = FLATBALL / f"2025-08-31-{name}.csv"
    # the logger's IMU z points out of the bottom face (|a| in flight along -z)
    res = ingest(str(path), IngestOptions(csv=True, csv_format="flatball", mount="+x,-y,-z"))
    assert len(res.flights) == 1
    return res.flights[0].release


@pytest.mark.parametrize("name", sorted(FLATBALL_FILES))
def test_flatball_throw_type_and_spin_sign(name):
    fr = _flatball(name)
    assert fr.throw_type == FLATBALL_FILES[name]
    gz = fr.spin.estimates["gyro_z"]
    assert gz.valid          # the ISM330DHCX at 4000 dps does not clip these throws
    for m in ("accel_fit", "gyro_phase", "mag_phase"):
        e = fr.spin.estimates[m]
        if e.valid:
            assert math.copysign(1, e.spin_rad_s) == math.copysign(1, gz.spin_rad_s), m


@pytest.mark.parametrize("name", ["001-rb", "002-rb", "004-rf", "005-rh", "006-rh"])
def test_flatball_estimators_without_gz_agree_with_gz(name):
    # times come from the nominal 81.5 Hz rate (the log has none), so every
    # estimator that counts turns per second carries the rate's error; gz does not
    fr = _flatball(name)
    gz = fr.spin.estimates["gyro_z"].spin_rad_s
    mag = fr.spin.estimates["mag_phase"]
    assert mag.valid
    assert mag.spin_rad_s == pytest.approx(gz, rel=0.025)
    acc = fr.spin.estimates["accel_fit"]
    if acc.valid:
        assert acc.spin_rad_s == pytest.approx(gz, rel=0.025)


def test_flatball_hammer_wobble_phase_and_inertia_ratio():
    # the hammers wobble strongly (|wxy| ~ 4 rad/s): the seed's gyro-phase method
    # works, and its phase rate over gz measures I3/I1 - 1 of the loaded disc
    for name in ("005-rh", "006-rh"):
        fr = _flatball(name)
        gp = fr.spin.estimates["gyro_phase"]
        assert gp.valid and gp.diagnostics["reading"].startswith("nutation")
        gz = fr.spin.estimates["gyro_z"].spin_rad_s
        assert gp.spin_rad_s == pytest.approx(gz, rel=0.025)
        assert 1.85 < 1 + gp.diagnostics["slope"] / gz < 1.98
        from host.ingest import flight_row
        res = ingest(str(FLATBALL / f"2025-08-31-{name}.csv"),
                     IngestOptions(csv=True, csv_format="flatball", mount="+x,-y,-z"))
        row = flight_row(res.flights[0])
        assert row["inertia_ratio_measured"] == pytest.approx(1 + gp.diagnostics["slope"] / gz)
        assert fr.wobble.decay_1_s == pytest.approx(1.0, abs=0.3)


def test_flatball_003_runs_slow_clock():
    # in 003 every turns-per-second estimator agrees with the others but not with
    # gz: that log's effective sample rate was about 75 Hz, not the nominal 81.5
    fr = _flatball("003-rf")
    est = fr.spin.estimates
    gz = est["gyro_z"].spin_rad_s
    assert est["mag_phase"].spin_rad_s == pytest.approx(est["accel_fit"].spin_rad_s, rel=0.02)
    ratio = est["mag_phase"].spin_rad_s / gz
    assert 1.05 < ratio < 1.11
    assert fr.spin.disagree


def test_flatball_cli_with_mount(capsys):
    if FLATBALL is None:
        pytest.skip("flatball data not found (see tests/host/flatball_data.py)")
    path = FLATBALL / "2025-08-31-005-rh.csv"
    code, out, err = run(["ingest", str(path), "--csv-format", "flatball", "--mount", "+x,-y,-z",
                          "--json"], capsys)
    assert code == 0, err
    doc = json.loads(out)
    assert doc["card"]["kind"] == "csv" and doc["card"]["time_sigma_rel"] > 0
    assert doc["flights"][0]["throw_type"] == "hammer"
    assert any("malformed" in i for i in doc["card"]["issues"])
    assert os.path.basename(str(path)) in err    # the warnings name the file


@settings(max_examples=25, deadline=None,
          suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(text=st.text(alphabet="0123456789,.-#*\n abcxyzgt", max_size=400),
       raw=st.binary(max_size=64))
def test_random_files_never_traceback(tmp_path, capsys, text, raw):
    path = tmp_path / "random.txt"
    path.write_bytes(text.encode() + raw)
    code, out, err = run(["ingest", str(path), "--json"], capsys)
    assert code in (0, 1)
    assert "Traceback" not in err
    if code == 1:
        assert str(path) in err
    else:
        json.loads(out)


def test_binary_and_prose_files_get_one_clear_error(tmp_path, capsys):
    blob = tmp_path / "photo.jpg"
    blob.write_bytes(bytes(range(256)) * 20)
    prose = tmp_path / "notes.txt"
    prose.write_text("shopping list\neggs\nmilk\n")
    for path, reason in ((blob, "not a card and not a CSV log"),
                         (prose, "not a card (no line ends in a card checksum)")):
        code, out, err = run(["ingest", str(path)], capsys)
        assert code == 1
        assert out == ""
        lines = [ln for ln in err.splitlines() if ln.strip()]
        assert len(lines) == 1 and str(path) in lines[0] and reason in lines[0]
        assert "Traceback" not in err and len(lines[0]) < 400


def test_outputs_are_rounded_and_versioned(synth_card, tmp_path, capsys):
    """flights.csv/json carry no float noise (times to the card's microsecond, the
    rest to 6 significant digits), say their schema_version, and list the flight's
    events (release, catch) before its stretch of samples (start_s, end_s)."""
    card, _ = synth_card
    out = tmp_path / "o"
    code, stdout, _ = run(["ingest", str(card), "-o", str(out), "--no-plots", "--json"], capsys)
    assert code == 0
    doc = json.loads(stdout)
    assert doc["schema_version"] == 1
    assert json.loads((out / "flights.json").read_text()) == doc
    with open(out / "flights.csv") as f:
        reader = csv.reader(f)
        head = next(reader)
        rows = list(reader)
    assert head[:9] == ["index", "session", "release_s", "catch_s", "duration_s", "start_s",
                        "end_s", "start", "stop"]
    for row in rows:
        for key, cell in zip(head, row, strict=True):
            try:
                v = float(cell)
            except ValueError:
                continue
            digits = cell.lstrip("-").replace(".", "").lstrip("0").split("e")[0]
            if key.endswith("_s") and not key.endswith(("_rad_s", "_1_s")):
                assert round(v, 6) == v, (key, cell)
            else:
                assert len(digits) <= 6, (key, cell)


# ---------------------------------------------------------------------------- the figure


def _flight_figure(card, flight=0, change=None):
    import dataclasses

    from host.report.plots import flight_figure
    res = ingest(str(card), IngestOptions())
    mf = res.flights[flight]
    fr = mf.release
    if change is not None:
        fr = change(fr, dataclasses.replace)
    return flight_figure(res.recordings[mf.recording], fr, f"{card.name}: flight {mf.number}")


def _close(fig):
    import matplotlib.pyplot as plt
    plt.close(fig)


def test_figure_reads_without_the_docs(synth_card):
    """Print size, one shared time axis labelled on every panel row, release/catch and
    the window explained, the file named, residuals under both fits, the nutation
    factor beside the gyro phase."""
    card, _ = synth_card
    # the first flight with a gyro x/y phase estimate (with the wind-tunnel disc some
    # flights wobble below the estimator's 0.3 rad/s and rightly get none)
    k = next(i for i, mf in enumerate(ingest(str(card), IngestOptions()).flights)
             if mf.release.spin.estimates["gyro_phase"].valid)
    fig = _flight_figure(card, flight=k)
    try:
        w, h = fig.get_size_inches()
        assert (w, h) == (7.2, 9.0) and fig.dpi == 200
        axes = fig.axes
        assert len(axes) == 8     # acc, mag, gyro; ripple, resid, phase, resid, wobble
        assert len({tuple(round(v, 9) for v in ax.get_xlim()) for ax in axes}) == 1
        labelled = [ax for ax in axes if ax.get_xlabel()]
        assert len(labelled) == 6 and all("t (s" in ax.get_xlabel() for ax in labelled)
        legend_texts = [t.get_text() for lg in fig.legends for t in lg.get_texts()]
        assert "release, catch" in legend_texts and "estimation window (fits)" in legend_texts
        assert fig._suptitle.get_text().startswith(f"{card.name}: flight {k + 1}")
        assert "rpm" in fig._suptitle.get_text()
        ylabels = [ax.get_ylabel() for ax in axes]
        assert sum("resid" in y for y in ylabels) == 2
        phase_labels = [t.get_text() for t in axes[5].get_legend().get_texts()]
        assert any("I3/I1" in t for t in phase_labels)
        # the ripple panel is centred: the baseline is off, what is left is ~ the ripple
        ripple = np.concatenate([ln.get_ydata() for ln in axes[3].get_lines()
                                 if ln.get_label().endswith("baseline")])
        assert abs(np.nanmean(ripple)) < 0.5 and np.nanstd(ripple) < 10.0
    finally:
        _close(fig)


def test_figure_draws_no_fit_for_an_invalid_estimate(synth_card):
    card, _ = synth_card

    def invalid_accel(fr, replace):
        est = dict(fr.spin.estimates)
        est["accel_fit"] = replace(est["accel_fit"], valid=False, reason="made invalid")
        return replace(fr, spin=replace(fr.spin, estimates=est))

    fig = _flight_figure(card, change=invalid_accel)
    try:
        ripple, resid = fig.axes[3], fig.axes[4]
        assert not [ln for ln in ripple.get_lines() if ln.get_label().startswith("fit")]
        assert not [ln for ln in resid.get_lines() if ln.get_label().startswith("resid")]
        assert "made invalid" in ripple.get_title(loc="left")
        assert any(t.get_text() == "no fit used" for t in resid.texts)
    finally:
        _close(fig)


def test_figure_without_magnetometer_has_no_empty_panel(tmp_path):
    from host.synth.generate import SensorModel, SynthConfig, synthesize, write
    cfg = SynthConfig(seed=5, kinds=("backhand_long",), rate_hz=40,
                      sensor=SensorModel(mag_present=False))
    write(synthesize(cfg), tmp_path / "nomag.txt", writer="python")
    fig = _flight_figure(tmp_path / "nomag.txt")
    try:
        assert len(fig.axes) == 7
        assert not any("magnetometer" in ax.get_title() for ax in fig.axes)
    finally:
        _close(fig)


@pytest.mark.parametrize("rate", [40.0, 100.0])
def test_wobble_release_method_and_extrapolation_in_the_files(rate, tmp_path, capsys):
    """flights.csv and flights.json say how the wobble at release was found
    (``wobble_release_method``), carry the window's extrapolation beside it and the
    wobble's note; the two files agree."""
    from host.synth.generate import SynthConfig, synthesize, write
    res = synthesize(SynthConfig(seed=8, n_throws=3, rate_hz=rate, power_cut=False))
    write(res, tmp_path / "card.txt", writer="python")
    out = tmp_path / "o"
    code, _, err = run(["ingest", str(tmp_path / "card.txt"), "-o", str(out), "--no-plots",
                        "--no-reconstruct"], capsys)
    assert code == 0, err
    flights = json.loads((out / "flights.json").read_text())["flights"]
    with open(out / "flights.csv") as fh:
        rows = list(csv.DictReader(fh))
    assert len(rows) == len(flights) == 3
    ingested = ingest(str(tmp_path / "card.txt"))
    for f, row, mf in zip(flights, rows, ingested.flights, strict=True):
        w = mf.release.wobble
        assert f["wobble_release_method"] == row["wobble_release_method"] == w.release_method
        assert f["wobble_extrap_release_rad_s"] == pytest.approx(w.extrap_release_rad_s,
                                                                 rel=1e-5)
        assert float(row["wobble_extrap_release_rad_s"]) == f["wobble_extrap_release_rad_s"]
        assert f["wobble_note"] == row["wobble_note"] == w.reason
        # measure_flight hands the samples after the release over: the two-line fit at
        # every rate; a wobble it cannot decide is empty, with the reason in the note
        assert f["wobble_release_method"] == "two-line"
        if f["wobble_release_rad_s"] is None:
            assert row["wobble_release_rad_s"] == "" and "undecided" in f["wobble_note"]
        else:
            assert float(row["wobble_release_rad_s"]) == f["wobble_release_rad_s"]
