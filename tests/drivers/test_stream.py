"""The streamer against the simulator, through pyserial (sim:// and a pseudo-terminal)."""

import math

import pytest

from drivers.gcode_lines import read_program
from drivers.gcode_state import ParserState
from drivers.grbl.connection import open_port
from drivers.grbl.sim.controller import SimConfig
from drivers.grbl.sim.pty import PtySim
from drivers.grbl.streamer import GrblStreamer
from drivers.program_state import restore_lines, state_before
from sfs_base.errors import ControllerError, InputError, StreamError
from tests.drivers.jobs import FAST, cut_length, job, lit_segments, run_job, seg_key


def stream(url, lines):
    program = read_program(lines)
    port = open_port(url)
    st = GrblStreamer(port)
    st.connect()
    try:
        prog = st.stream(program)
        return port, prog, None
    except StreamError as exc:
        return port, exc.progress, exc


def test_long_job_no_drops_every_line_answered_once():
    lines = job(150)  # ~2,600 lines
    port, prog, err = stream(f"sim://?{FAST}", lines)
    sim = port.sim
    try:
        assert err is None
        n = len(read_program(lines))
        assert prog.acked == n and n > 2000
        assert sim.dropped == 0
        assert sim.responses == sim.lines_received == n + 2  # plus $$ and $I
        lit = sum(math.dist(s.start, s.end) for s in sim.laser)
        assert lit == pytest.approx(cut_length(lines), rel=1e-9)
        assert not sim.laser_on
    finally:
        port.close()


@pytest.mark.parametrize("fault,kind,text", [
    ("error_line=300&error_code=20", "error", "Unsupported or invalid g-code"),
    ("alarm_after=400", "alarm", "Hard limit"),
    ("door_after=300", "door", "door"),
    ("disconnect_after=350", "disconnect", "connection lost"),
])
def test_faults_stop_the_laser(fault, kind, text):
    port, prog, err = stream(f"sim://?{FAST}&{fault}", job(60))
    try:
        assert err is not None and err.kind == kind and text in str(err)
        assert not port.sim.laser_on
        assert prog.acked > 0 and prog.resume_contour is not None
        # the resume line is the marker of the contour in progress, at or before the first command
        # not acknowledged (everything acknowledged may have run when the planner was empty)
        program = read_program(job(60))
        assert program.marker_line[prog.resume_contour] == prog.resume_line
        assert prog.resume_line <= program.file_line[min(prog.acked, len(program) - 1)]
    finally:
        port.close()


def test_resume_recuts_nothing_finished():
    lines = job(60)
    program = read_program(lines)
    seg_contour = lit_segments(lines)
    port, prog, err = stream(f"sim://?{FAST}&alarm_after=500", lines)
    first = list(port.sim.laser)
    port.close()
    assert err is not None and err.kind == "alarm"
    resume_c = prog.resume_contour
    start = program.index_at_line(prog.resume_line)
    assert program.contour[start] == resume_c
    port2 = open_port(f"sim://?{FAST}")
    st = GrblStreamer(port2)
    st.connect()
    st.stream(program, start, restore_lines(state_before(program, start), ParserState()))
    second = list(port2.sim.laser)
    port2.close()
    key = seg_key
    done_first = {key(s) for s in first}
    # the second run cuts nothing of a contour before the one in progress ...
    assert all(seg_contour.get(key(s), resume_c) >= resume_c for s in second)
    # ... and those contours were finished in the first run
    for k, c in seg_contour.items():
        if c is not None and c < resume_c:
            assert k in done_first
    # and everything gets cut
    assert set(seg_contour) <= done_first | {key(s) for s in second}


@pytest.mark.parametrize("line,match", [
    ("G1 X1 Y1 (é)", "non-ASCII"),
    ("G1 X1?", "real-time"),
    ("G1 X" + "1" * 80, "at most 79"),
    ("G1 X1 Y1 " + " " * 130, None),  # spaces are stripped: it fits
    ("$RST=*", "system or setting command"),
    ("$32=0", "system or setting command"),
    ("; comment\x0cM3 S1000", "control character"),
    ("; comment\rG1 X40 Y40 S1000", "control character"),
    ("G1 X1 Q5", "not a command"),
    ("HELLO WORLD", "not a command"),
])
def test_bad_gcode_refused_before_sending(line, match):
    if match is None:
        assert read_program(["G21", line]).commands[-1] == "G1X1Y1"
        return
    with pytest.raises(InputError, match=match) as exc:
        run_job("sim://?nosuchoption=1", ["G21", line])  # the port is never opened
    assert "line 2" in str(exc.value)


def test_pseudo_terminal():
    pty = PtySim(SimConfig(time_scale=0.0002, baud=2000000))
    try:
        res = run_job(pty.device, job(10))
        assert res.progress.acked == len(read_program(job(10)))
        assert pty.sim.dropped == 0 and len(pty.sim.laser) > 0
    finally:
        pty.close()


def test_check_mode_moves_nothing():
    port = open_port(f"sim://?{FAST}")
    st = GrblStreamer(port)
    st.connect()
    st.check_mode(True)
    st.stream(read_program(job(5)))
    assert port.sim.laser == [] and port.sim.state == "Check"
    st.check_mode(False)
    port.close()


def test_refuses_alarm_and_reads_buffer_size():
    port = open_port("sim://?rx_size=1024&planner=32&grblhal=1")
    st = GrblStreamer(port)
    info = st.connect()
    assert info.rx_size == 1024 and info.planner == 32
    port.sim.state, port.sim.alarm = "Alarm", 1
    with pytest.raises(ControllerError, match="Alarm"):
        GrblStreamer(port).connect()
    port.close()


def test_an_open_laser_cannot_be_opened_by_a_program_that_ignores_locks(tmp_path):
    """pyserial's exclusive open is an advisory flock: a plain open(2) ignored it. The
    terminal's exclusive mode (TIOCEXCL) makes the kernel refuse it. Tried as an ordinary
    user (root may override TIOCEXCL), on a pseudo-terminal anyone may open."""
    import os
    import subprocess

    if not hasattr(os, "setuid") or os.geteuid() != 0:
        pytest.skip("needs root to try the open as another user")
    sim = PtySim(SimConfig(time_scale=0.01))
    try:
        os.chmod(sim.device, 0o666)
        probe = ["/bin/sh", "-c", ': <> "$1"', "sh", sim.device]  # a plain open(2), read-write, no lock asked

        def as_nobody():
            return subprocess.run(probe, capture_output=True, text=True, preexec_fn=lambda: os.setuid(65534))

        assert as_nobody().returncode == 0  # the control: with nothing open, anyone may open it
        port = open_port(sim.device)
        try:
            r = as_nobody()
            assert r.returncode != 0 and "busy" in r.stderr.lower(), r.stderr
        finally:
            port.close()
        assert as_nobody().returncode == 0  # released with the port
    finally:
        sim.close()
