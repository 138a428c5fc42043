"""`host ingest --jobs N` and several CARDs: the same bytes as one process, errors as the
serial path reports them, Ctrl-C without a trace; the writers that replaced pandas' and
json's give the same text."""

from __future__ import annotations

import io
import json
import math
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from host.cli import main

ROOT = Path(__file__).resolve().parents[2]
EXAMPLE = ROOT / "examples" / "card.txt"


def _raw_throws(seed: int, n_throws: int, rate_hz: float = 40.0) -> np.ndarray:
    from host.synth.generate import SynthConfig, synthesize
    res = synthesize(SynthConfig(seed=seed, n_throws=n_throws, rate_hz=rate_hz, power_cut=False,
                                 drop_per_min=0.0))
    s = res.samples
    keep = ~s.lost
    return np.column_stack([s.acc_counts, s.gyro_counts, s.mag_counts])[keep].astype(np.int64)


def _session(raw: np.ndarray, number: int, t0_us: int, rate_hz: float = 40.0):
    from host.card.writer import CardSession
    t_us = t0_us + np.arange(raw.shape[0], dtype=np.int64) * round(1e6 / rate_hz)
    return CardSession(t_us=t_us, raw=raw, number=number, nominal_hz=rate_hz)


@pytest.fixture(scope="module")
def cards(tmp_path_factory):
    """A card of three sessions with throws, and a copy whose second session has
    damaged lines (bytes flipped, a line cut short, a bare junk line)."""
    from host.card.writer import write_card
    d = tmp_path_factory.mktemp("jobs")
    raws = [_raw_throws(11, 3), _raw_throws(12, 2), _raw_throws(13, 3)]
    sessions = [_session(r, k + 1, 1_000_000 + k * 400_000_000) for k, r in enumerate(raws)]
    multi = d / "multi.txt"
    write_card(str(multi), sessions)
    lines = multi.read_bytes().split(b"\n")
    starts = [i for i, ln in enumerate(lines) if ln.startswith(b"#DFR")]
    assert len(starts) == 3
    a = starts[1] + 200
    for k in (a, a + 7, a + 150, a + 900):
        ln = bytearray(lines[k])
        ln[len(ln) // 2] ^= 0x11
        lines[k] = bytes(ln)
    lines[a + 40] = lines[a + 40][:9]
    lines.insert(a + 500, b"junk that is no card line")
    damaged = d / "damaged.txt"
    damaged.write_bytes(b"\n".join(lines))
    return {"multi": multi, "damaged": damaged}


def _run(argv, capsys):
    code = main(argv)
    out = capsys.readouterr()
    return code, out.out, out.err


def _files(d: Path) -> dict:
    return {p.name: p.read_bytes() for p in sorted(d.iterdir())}


def _same_for_jobs(inputs: list[str], tmp_path, capsys, jobs=(2, 3), plots=False) -> dict:
    """Run ``host ingest INPUTS -o DIR --json`` with --jobs 1 and each of ``jobs``; assert
    stdout, stderr and every output file are the same bytes; return the document."""
    ref = None
    tmp_path.mkdir(parents=True, exist_ok=True)
    for j in (1, *jobs):
        out = tmp_path / f"out{j}"
        argv = ["ingest", *inputs, "-o", str(out), "--json", "--jobs", str(j)]
        code, stdout, stderr = _run(argv + ([] if plots else ["--no-plots"]), capsys)
        assert code == 0, stderr
        got = (stdout, stderr, _files(out))
        if ref is None:
            ref = got
            continue
        assert got[0] == ref[0], f"--jobs {j}: stdout differs"
        assert got[1] == ref[1], f"--jobs {j}: stderr differs"
        assert got[2].keys() == ref[2].keys()
        for name, data in got[2].items():
            assert data == ref[2][name], f"--jobs {j}: {name} differs"
    assert ref is not None
    return json.loads(ref[0])


def test_example_card_same_bytes_with_jobs(tmp_path, capsys):
    doc = _same_for_jobs([str(EXAMPLE)], tmp_path, capsys, jobs=(2,), plots=True)
    assert len(doc["flights"]) == 12
    pngs = list((tmp_path / "out2").glob("flight_*.png"))
    trajectories = [p for p in pngs if p.name.endswith("_trajectory.png")]
    # one signal figure per flight, and a trajectory figure per reconstructed flight
    assert len(pngs) - len(trajectories) == 12
    fitted = [f for f in doc["flights"] if f["recon_status"] in ("ok", "poor")]
    assert len(trajectories) == len(fitted) > 0


def test_multi_session_and_damaged_cards_same_bytes(cards, tmp_path, capsys):
    doc = _same_for_jobs([str(cards["multi"])], tmp_path / "m", capsys)
    assert doc["card"]["sessions"] == 3
    sessions = [f["session"] for f in doc["flights"]]
    assert set(sessions) == {1, 2, 3} and sessions == sorted(sessions)
    assert len(doc["flights"]) == 8
    bad = _same_for_jobs([str(cards["damaged"])], tmp_path / "d", capsys)
    assert bad["card"]["warnings"] >= 5              # the damaged lines, each reported
    assert {f["session"] for f in bad["flights"]} == {1, 2, 3}


def test_several_files_one_numbering_same_bytes(cards, tmp_path, capsys):
    inputs = [str(EXAMPLE), str(cards["multi"]), str(cards["damaged"])]
    doc = _same_for_jobs(inputs, tmp_path, capsys)
    flights = doc["flights"]
    assert [f["index"] for f in flights] == list(range(1, len(flights) + 1))
    assert [f["source"] for f in flights] == ([str(EXAMPLE)] * 12 + [str(cards["multi"])] * 8
                                              + [str(cards["damaged"])] * 8)
    assert doc["card"]["source"] == inputs
    assert [f["source"] for f in doc["card"]["files"]] == inputs
    assert doc["card"]["flights"] == len(flights) == sum(f["flights"]
                                                         for f in doc["card"]["files"])
    # each file's flights are those it gives alone
    code, alone, _ = _run(["ingest", str(cards["multi"]), "--json"], capsys)
    assert code == 0
    rows = json.loads(alone)["flights"]
    for a, b in zip(rows, flights[12:20], strict=True):
        assert {k: v for k, v in b.items() if k not in ("index", "source")} == \
            {k: v for k, v in a.items() if k != "index"}
    with open(tmp_path / "out2" / "flights.csv") as fh:
        assert fh.readline().startswith("index,source,session,")
    assert len(list((tmp_path / "out2").glob("flight_*.csv"))) == len(flights)


def test_several_files_table_names_each_file(cards, capsys):
    code, out, _ = _run(["ingest", str(EXAMPLE), str(cards["multi"]), "--jobs", "2"], capsys)
    assert code == 0
    lines = out.splitlines()
    assert lines[0].startswith(f"{EXAMPLE}: card, 1 session(s)")
    assert lines[1].startswith(f"{cards['multi']}: card, 3 session(s)")
    assert any(ln.split()[:2] == ["20", "3"] for ln in lines)     # flight 20, session 3


@pytest.mark.parametrize("jobs", ["1", "2"])
def test_first_bad_file_in_order_is_the_error(cards, tmp_path, capsys, jobs):
    garbage = tmp_path / "garbage.bin"
    garbage.write_bytes(bytes(range(256)) * 20)
    missing = tmp_path / "missing.txt"
    out = tmp_path / "out"
    code, stdout, err = _run(["ingest", str(cards["multi"]), str(garbage), str(EXAMPLE),
                              str(missing), "-o", str(out), "--jobs", jobs], capsys)
    assert code == 1
    assert err.strip().splitlines() == [err.strip()]                  # one line
    assert str(garbage) in err and "not a card" in err and str(missing) not in err
    assert "Traceback" not in err + stdout
    assert not out.exists() and not [p for p in tmp_path.iterdir() if ".partial" in p.name]


def test_worker_bug_is_one_line_and_a_killed_worker_names_the_file(cards, capsys, monkeypatch):
    import host.ingest_jobs as jobs

    real = jobs.measure_segments

    def boom(rec, segments, opts, tsig):
        if rec.session == 2:
            raise RuntimeError("estimator bug")
        return real(rec, segments, opts, tsig)

    monkeypatch.setattr(jobs, "measure_segments", boom)     # the forked workers inherit it
    code, _, err = _run(["ingest", str(cards["multi"]), "--jobs", "2"], capsys)
    assert code == 1 and "internal error: RuntimeError: estimator bug" in err
    assert "Traceback" not in err

    def killed(*_args):
        os._exit(3)

    monkeypatch.setattr(jobs, "measure_segments", killed)
    code, _, err = _run(["ingest", str(cards["multi"]), "--jobs", "2"], capsys)
    assert code == 1
    assert f"{cards['multi']}: a worker process ended abruptly" in err


def test_worker_warnings_come_in_input_order(cards, capsys, caplog, monkeypatch):
    """An estimator's warning, logged inside a worker, reaches the log in the order one
    process would have logged it."""
    import logging

    import host.flight.release as release
    real = release.estimate_wobble

    def flaky(win, **kw):
        if win.n and int(win.t_s[0] * 10) % 3 == 0:
            raise ValueError(f"test failure at {win.t_s[0]:.3f}")
        return real(win, **kw)

    monkeypatch.setattr(release, "estimate_wobble", flaky)   # the forked workers inherit it
    got = {}
    for jobs in ("1", "2"):
        caplog.clear()
        with caplog.at_level(logging.WARNING):
            code, out, err = _run(["ingest", str(EXAMPLE), str(cards["multi"]), "--json",
                                   "--jobs", jobs], capsys)
        assert code == 0, err
        got[jobs] = (out, [r.getMessage() for r in caplog.records
                           if "wobble estimation failed" in r.getMessage()])
    assert len(got["1"][1]) >= 3
    assert got["2"] == got["1"]


@pytest.mark.parametrize("value, needle", [("-1", "--jobs"), ("x", "--jobs"),
                                           ("513", "--jobs")])
def test_jobs_usage_errors(value, needle, capsys):
    code, _, err = _run(["ingest", str(EXAMPLE), "--jobs", value], capsys)
    assert code == 2 and needle in err


def test_jobs_zero_is_one_per_cpu(capsys):
    code, out, err = _run(["ingest", str(EXAMPLE), "--json", "--jobs", "0"], capsys)
    assert code == 0, err
    code1, out1, _ = _run(["ingest", str(EXAMPLE), "--json"], capsys)
    assert code1 == 0 and out == out1


def test_chunks_keep_progress_counts():
    from host.ingest import PROGRESS_FLIGHTS
    from host.ingest_jobs import CHUNK, _chunk
    for n in (1, 7, 12, 100, 4500):
        for jobs in (2, 3, 8):
            c = _chunk(n, jobs)
            assert 1 <= c <= CHUNK and PROGRESS_FLIGHTS % c == 0
    assert _chunk(4500, 2) == CHUNK and _chunk(12, 2) == 2 and _chunk(3, 4) == 1


def _children(pid: int) -> list[int]:
    out = []
    for d in os.listdir("/proc"):
        if d.isdigit():
            try:
                with open(f"/proc/{d}/stat") as fh:
                    if int(fh.read().rsplit(")", 1)[1].split()[1]) == pid:
                        out.append(int(d))
            except (OSError, IndexError, ValueError):
                pass
    return out


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="reads /proc")
def test_ctrl_c_stops_workers_and_leaves_no_output(tmp_path):
    """SIGINT to the process group (as a terminal's Ctrl-C) while the pool measures:
    exit 130, one line, no traceback, no output directory, the workers gone."""
    from host.card.writer import write_card
    raw = _raw_throws(21, 6)
    block = np.vstack([raw, raw[: 400]])
    big = np.tile(block, (40, 1))                      # 240 flights, about 9 MB
    card = tmp_path / "big.txt"
    write_card(str(card), [_session(big, 1, 1_000_000)])
    assert card.stat().st_size > 5 << 20               # so that progress is printed
    out = tmp_path / "out"
    proc = subprocess.Popen([sys.executable, "-m", "host", "ingest", str(card), "-o", str(out),
                             "--no-plots", "--jobs", "2"], cwd=ROOT, stderr=subprocess.PIPE,
                            stdout=subprocess.PIPE, start_new_session=True)
    assert proc.stderr is not None
    err = b""
    workers: list[int] = []
    deadline = time.monotonic() + 120
    while time.monotonic() < deadline:
        line = proc.stderr.readline()
        err += line
        if not line or b"read " in line:
            break
    for _ in range(100):                               # the pool forks at its first task
        workers = _children(proc.pid)
        if len(workers) >= 2:
            break
        time.sleep(0.05)
    assert len(workers) >= 2, err
    time.sleep(0.5)
    os.killpg(proc.pid, signal.SIGINT)
    stdout, rest = proc.communicate(timeout=60)
    err += rest
    assert stdout == b""
    assert proc.returncode == 130, err
    text = err.decode()
    assert "Traceback" not in text and "KeyboardInterrupt" not in text
    assert text.strip().splitlines()[-1] == "host ingest: interrupted"
    assert not out.exists() and not [p for p in tmp_path.iterdir() if ".partial" in p.name]
    time.sleep(0.5)
    assert [w for w in workers if os.path.exists(f"/proc/{w}")
            and "Z" not in open(f"/proc/{w}/stat").read().rsplit(")", 1)[1].split()[0]] == []


# --- the writers that replaced pandas' to_csv and json's indent=1 encoder -------------

def test_samples_csv_is_pandas_text():
    import pandas as pd

    from host.report.output import samples_csv
    rng = np.random.default_rng(5)
    n = 300
    special = np.array([0.0, -0.0, 1e-300, -1e300, 5e-324, 123456789.123, 1.5, np.inf, -np.inf,
                        4.5e-05, 1 / 3])
    for with_nan in (False, True):
        f = rng.normal(0, 10, n) * 10.0 ** rng.integers(-8, 8, n)
        f[: special.size] = special
        if with_nan:
            f[rng.integers(0, n, 20)] = np.nan
        cols = {"t_s": np.cumsum(rng.uniform(0.01, 0.03, n)) + 1e4,
                "seq": np.arange(n, dtype=np.int64) + 2**40, "acc_x_mps2": f,
                "acc_x_clip": (rng.uniform(size=n) < 0.1).astype(np.int8),
                "mag_x_T": rng.normal(0, 5e-5, n)}
        want = io.StringIO()
        pd.DataFrame(cols).to_csv(want, index=False, float_format="%.9g")
        assert samples_csv(cols) == want.getvalue()
    empty = {k: v[:0] for k, v in cols.items()}
    want = io.StringIO()
    pd.DataFrame(empty).to_csv(want, index=False, float_format="%.9g")
    assert samples_csv(empty) == want.getvalue()


def test_json_text_is_json_dumps_indent_1():
    from host.report.output import json_text
    docs = [
        {"schema_version": 1, "card": {"a": [1, 2.5, None], "b": {}, "c": [], "d": "é\"\n"},
         "flights": [{"index": 1, "x": 1.25, "s": "a,b", "n": None, "t": True},
                     {"index": 2, "x": -0.0, "s": "ü", "n": 3, "t": False}]},
        {"flights": []},
        {"card": {"x": 1}, "flights": [{"index": 1, "nested": [1, 2]}, {}], "z": [[], {}]},
        {},
    ]
    for doc in docs:
        assert json_text(doc) == json.dumps(doc, indent=1, allow_nan=False)
    with pytest.raises(ValueError):
        json_text({"flights": [{"x": math.nan}]})


@pytest.mark.parametrize("argv, preset, want", [
    (["ingest", "--bogus"], None, "1"),                  # host ingest: one BLAS thread
    (["ingest", "--bogus"], "3", "3"),                   # unless the user chose
    (["simulate", "--bogus"], None, "None"),             # other commands: untouched
])
def test_host_ingest_sets_one_blas_thread_before_numpy(argv, preset, want):
    env = {k: v for k, v in os.environ.items() if k != "OPENBLAS_NUM_THREADS"}
    if preset is not None:
        env["OPENBLAS_NUM_THREADS"] = preset
    code = ("import os, sys\nfrom host import cli\nsys.argv = ['host', *sys.argv[1:]]\n"
            "rc = cli.main()\nprint(rc, os.environ.get('OPENBLAS_NUM_THREADS'))")
    out = subprocess.run([sys.executable, "-c", code, *argv], cwd=ROOT, env=env,
                         capture_output=True, text=True, timeout=120)
    assert out.stdout.split() == ["2", want], out.stderr
