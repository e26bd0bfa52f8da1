"""``sfs-cam machine`` against the simulated GRBL on a pseudo-terminal, as an operator at
a terminal would run it (the console driven through a pty)."""

import os
import pty
import select
import subprocess
import sys
import time

import pytest

from drivers.grbl.session import describe_report
from drivers.grbl.sim.config import SimConfig
from drivers.grbl.sim.pty import PtySim


def run(*args):
    return subprocess.run([sys.executable, "-m", "sfs_cam", "machine", *args], capture_output=True, text=True,
                          timeout=60)


@pytest.fixture
def laser():
    sim = PtySim(SimConfig(time_scale=0.01, status_mask=3))
    yield sim
    sim.close()


def test_status_explains_every_field():
    rows = dict(describe_report("<Hold:0|MPos:10.000,5.500,0.000|Bf:14,120|Ln:7|FS:1500,600|Pn:DX|WCO:1,2,0|"
                                "Ov:100,50,80|A:CF>"))
    assert rows["state"] == "Hold:0: feed hold, at rest (~ resumes)"
    assert rows["machine position"] == "X 10.000 mm Y 5.500 mm Z 0.000 mm"
    assert rows["buffers free"] == "14 planner blocks, 120 bytes of receive buffer"
    assert rows["line number"] == "7" and rows["feed, power"] == "1500 mm/min, S600"
    assert rows["inputs"] == "door open, X limit switch" and rows["work offset"].startswith("X 1 mm")
    assert rows["overrides"] == "feed 100 %, rapid 50 %, power 80 %"
    assert rows["accessories"] == "laser on, dynamic (M4), air assist (M8)"
    with pytest.raises(ValueError):
        describe_report("ok")


def test_status_home_jog_and_unlock_over_a_pty(laser):
    r = run("status", "--port", laser.device)
    assert r.returncode == 0, r.stderr
    assert "state          Idle: ready" in r.stdout and "buffers free   15 planner blocks" in r.stdout
    r = run("jog", "--port", laser.device, "--x", "12.5", "--y", "4", "--feed", "3000", "--machine", "grbl-1.1-laser")
    assert r.returncode == 0 and "jogged to X12.500 Y4.000 (Idle)" in r.stdout, r.stderr
    assert laser.sim.position() == pytest.approx((12.5, 4.0))
    assert not laser.sim.laser  # a jog never fires
    r = run("jog", "--port", laser.device, "--x", "-20", "--machine", "grbl-1.1-laser")
    assert r.returncode == 1 and "the jog would go to X-7.5 Y4, off the 600 x 400 mm bed" in r.stderr
    assert laser.sim.position() == pytest.approx((12.5, 4.0))  # refused before anything moved
    r = run("unlock", "--port", laser.device, "--yes")
    assert r.returncode == 1 and "not in Alarm: there is nothing to unlock" in r.stderr
    r = run("home", "--port", laser.device)
    assert r.returncode == 1 and "error:5 Homing cycle is not enabled" in r.stderr


def test_alarm_is_unlocked_only_when_asked_and_named(tmp_path):
    sim = PtySim(SimConfig(time_scale=0.01, homing=True))  # $22=1: in Alarm until homed
    try:
        r = run("jog", "--port", sim.device, "--x", "5")
        assert r.returncode == 1 and "in Alarm; home it" in r.stderr
        assert sim.sim.state == "Alarm"
        r = run("unlock", "--port", sim.device)  # no terminal, no --yes: nothing sent
        assert r.returncode == 1 and "pass --yes" in r.stderr and sim.sim.state == "Alarm"
        r = run("unlock", "--port", sim.device, "--yes")
        assert r.returncode == 0 and "the position may be wrong: home ($H) before cutting" in r.stdout
        assert sim.sim.state == "Idle"
        r = run("home", "--port", sim.device)
        assert r.returncode == 0 and "homed: Idle" in r.stdout
    finally:
        sim.close()


def test_the_console_at_a_terminal(laser):
    master, slave = pty.openpty()
    p = subprocess.Popen([sys.executable, "-m", "sfs_cam", "machine", "console", "--port", laser.device,
                          "--machine", "grbl-1.1-laser"], stdin=slave, stdout=slave, stderr=slave, close_fds=True)
    os.close(slave)
    seen = b""

    def send(line, expect, timeout=30.0):
        nonlocal seen
        seen = b""
        os.write(master, line.encode() + b"\n")
        end = time.monotonic() + timeout
        while expect.encode() not in seen:
            assert time.monotonic() < end, seen.decode(errors="replace")
            if select.select([master], [], [], 0.5)[0]:  # never blocks past the deadline
                seen += os.read(master, 4096)
        return seen.decode(errors="replace")

    send("", "> ")
    send("G0 X20 Y10", "moves to X20.00 Y10.00 (machine). Send it? [y/N]")  # asked first
    send("n", "not sent")
    assert laser.sim.position() == (0.0, 0.0)
    send("G0 X20 Y10", "Send it?")
    send("y", "ok")
    out = send("?", "machine position")
    assert "state:" in out
    send("G0 X700", "off the 600 x 400 mm bed")  # checked before it is sent
    send("G4 P0", "ok")
    send("!", "feed hold sent")
    send("~", "cycle start (resume) sent")
    send("$X", "clears the alarm without homing")  # an unlock is asked first ...
    send("y", "not in Alarm: there is nothing to unlock")  # ... and refused where there is none
    send("$$", "$32=1")  # a report passes as typed
    send("reset", "laser off confirmed")
    os.write(master, b"quit\n")
    assert p.wait(30) == 0
    os.close(master)
    assert laser.sim.position() == pytest.approx((20.0, 10.0))


@pytest.mark.slow
def test_the_work_origin_is_set_at_the_head_and_send_cuts_from_it(laser, tmp_path):
    """``machine origin`` at the sheet's corner: ``send`` then cuts there, and refuses a job
    that would leave the bed from there (before anything moves)."""
    run("jog", "--port", laser.device, "--x", "100", "--y", "50", "--machine", "grbl-1.1-laser")
    r = run("origin", "--port", laser.device)  # not a terminal, not --yes: nothing changes
    assert r.returncode == 1 and "pass --yes" in r.stderr
    assert laser.sim.modal.offsets[0] == [0.0, 0.0]
    r = run("origin", "--port", laser.device, "--yes", "--machine", "grbl-1.1-laser")
    assert r.returncode == 0 and "work origin G54 at X100.000 Y50.000 machine mm" in r.stdout, r.stderr
    job = tmp_path / "j.gcode"
    job.write_text("G21 G90\nM4 S0 F1000\nG0 X0 Y0\nG1 X30 Y0 S500\nM5\n")
    send = [sys.executable, "-m", "sfs_cam", "send", str(job), "--port", laser.device, "--yes", "--machine",
            "grbl-1.1-laser"]
    r = subprocess.run(send, capture_output=True, text=True, timeout=60)
    assert r.returncode == 0 and "work origin X100.000 Y50.000 machine mm" in r.stdout, r.stderr
    assert [(s.start, s.end) for s in laser.sim.laser] == [((100.0, 50.0), (130.0, 50.0))]
    job.write_text("G21 G90\nM4 S0 F1000\nG0 X0 Y0\nG1 X550 Y0 S500\nM5\n")
    r = subprocess.run(send, capture_output=True, text=True, timeout=60)
    assert r.returncode == 1 and "line 4 of" in r.stderr and "X650.0 Y50.0, off the 600 x 400 mm bed" in r.stderr
    assert len(laser.sim.laser) == 1
    r = run("origin", "--port", laser.device, "--yes", "--x", "0", "--y", "0")
    assert r.returncode == 0 and "work origin G54 at X0.000 Y0.000" in r.stdout
