"""host start / stop / rate / rm, and the connection errors every serial
command shares, against the native recorder (the firmware core) on a pty."""

from __future__ import annotations

import os
import pty
import threading

import pytest
from native_recorder import Served, wait_for

from host.card import read_card
from host.cli import main
from host.serial import SerialLink

pytestmark = pytest.mark.e2e


def test_stop_rate_start_make_the_sessions_the_card_shows(recorder, tmp_path, capsys):
    with Served(recorder, tmp_path / "card") as s:
        p = ["--port", s.pty]
        with SerialLink.open(s.pty) as link:   # power-up's session begins at the first tick
            wait_for(lambda: link.status()["rec"] == 1)
        assert main(["rate", *p]) == 0
        assert capsys.readouterr().out.strip() == "rate 40 Hz (recording)"
        assert main(["stop", *p]) == 0
        out = capsys.readouterr().out
        assert out.startswith("stopped: session 1 of LOG00001.TXT, ")
        assert main(["stop", *p]) == 1
        assert "state: not recording" in capsys.readouterr().err
        assert main(["rate", "100", *p]) == 0
        assert "rate set to 100 Hz (not recording)" in capsys.readouterr().out
        assert main(["start", *p]) == 0
        assert capsys.readouterr().out.strip() == \
            "recording: session 2 at 100 Hz into LOG00001.TXT"
        assert main(["start", *p]) == 1
        assert "already recording" in capsys.readouterr().err
        with SerialLink.open(s.pty) as link:
            wait_for(lambda: link.status()["seq"] > 100)
        assert main(["stop", *p]) == 0
        n2 = int(capsys.readouterr().out.rsplit(", ", 1)[1].split()[0])
        assert main(["pull", *p, "-o", str(tmp_path / "out")]) == 0
    card = read_card(tmp_path / "out" / "LOG00001.TXT")
    assert [x.nominal_rate_hz for x in card.sessions] == [40, 100]
    assert card.sessions[1].n == n2
    assert [e.name for e in card.sessions[1].events] == ["stop"]


def test_rm_deletes_old_files_and_refuses_the_live_one(recorder, tmp_path, capsys):
    card = tmp_path / "card"
    card.mkdir()
    (card / "LOG00001.TXT").write_bytes(b"#old\n" * 100)
    with Served(recorder, card) as s:   # records into LOG00002.TXT
        p = ["--port", s.pty]
        assert main(["rm", *p, "LOG00002.TXT"]) == 1
        err = capsys.readouterr().err
        assert "busy" in err and "host stop" in err
        assert main(["rm", *p, "log00001.txt", "NOPE.TXT"]) == 1
        cap = capsys.readouterr()
        assert "deleted LOG00001.TXT" in cap.out and "NOPE.TXT: not_found" in cap.err
        assert not (card / "LOG00001.TXT").exists()
        assert (card / "LOG00002.TXT").exists()
        assert main(["rm", *p, "../etc/passwd"]) == 1
        assert "bad_argument" in capsys.readouterr().err


def test_rate_out_of_range_is_a_usage_error(capsys):
    assert main(["rate", "9", "--port", "/nonexistent"]) == 2
    assert "10 to 400 Hz" in capsys.readouterr().err


def test_a_port_in_use_is_named_as_such(recorder, tmp_path, capsys):
    with Served(recorder, tmp_path / "card") as s, SerialLink.open(s.pty):
        assert main(["status", "--port", s.pty]) == 1
        err = capsys.readouterr().err
        assert "in use by another program" in err and s.pty in err


def _other_device(reply: bytes | None):
    """A pty whose far end is not a recorder: silent (reply None) or sending
    ``reply`` for every line it gets. Returns (path, stop)."""
    master, slave = pty.openpty()
    path = os.ttyname(slave)
    import tty
    tty.setraw(slave)
    done = threading.Event()

    def serve():
        while not done.is_set():
            try:
                data = os.read(master, 1024)
            except OSError:
                return
            if reply is not None and b"\n" in data:
                try:
                    os.write(master, reply)
                except OSError:         # stop() closed the pty meanwhile
                    return

    th = threading.Thread(target=serve, daemon=True)
    th.start()

    def stop():
        done.set()
        os.close(slave)
        os.close(master)
        th.join(2)

    return path, stop


@pytest.mark.parametrize("reply, words", [
    (None, "silent"),
    (b"AT\r\nERROR\r\n", "not in the recorder's protocol"),
    (b"ok id device=gps fw=2 protocol=1\n", "not a disc flight recorder"),
])
def test_a_device_that_is_not_the_recorder_is_a_clear_error(reply, words, capsys):
    path, stop = _other_device(reply)
    try:
        for cmd in (["status"], ["pull", "--list"], ["start"], ["rm", "X.TXT"]):
            # a silent device costs the whole timeout; one that answers gets
            # time to answer even on a loaded machine
            wait = "0.3" if reply is None else "1.0"
            assert main([*cmd, "--port", path, "--timeout", wait]) == 1
            err = capsys.readouterr().err
            assert words in err and path in err and "Traceback" not in err
    finally:
        stop()
