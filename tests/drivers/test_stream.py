"""The streamer against the simulator, through pyserial (sim:// and a pseudo-terminal)."""

import math

import pytest

from drivers.connection import open_port
from drivers.grbl import GrblStreamer, StreamError, prepare_lines
from drivers.pty_sim import PtySim
from drivers.sim import SimConfig
from drivers.worker import run_gcode
from sfs.errors import InputError

FAST = "time_scale=0.0002&baud=2000000&status_mask=3"


def job(n_contours=60, seg=8):
    """A sheet-like job: squares cut in short segments, perforation with S0 bridges, markers."""
    out = ["G21 G90", "M4 S0", "M8"]
    for c in range(n_contours):
        x0, y0 = (c % 10) * 30.0, (c // 10) * 30.0
        out.append(f"; contour {c} outline T{c}")
        out.append(f"G0 X{x0:.3f} Y{y0:.3f}")
        pts = [(x0 + 20 * i / seg, y0) for i in range(1, seg + 1)] + [(x0 + 20, y0 + 20 * i / seg) for i in range(1, seg + 1)]
        for k, (x, y) in enumerate(pts):
            out.append(f"G1 X{x:.3f} Y{y:.3f} S{0 if k % 4 == 3 else 800}" + (" F3000" if k == 0 else ""))
    return out + ["M9", "M5", "G0 X0 Y0"]


def cut_length(lines):
    from cam.gcode import parse_gcode

    return sum(math.dist(m.start, m.end) for m in parse_gcode(lines) if m.power > 0)


def stream(url, lines):
    send, contour = prepare_lines(lines)
    port = open_port(url)
    st = GrblStreamer(port)
    st.connect()
    try:
        prog = st.stream(send, contour)
        return port, prog, None
    except StreamError as exc:
        return port, exc.progress, exc


def test_long_job_no_drops_every_line_answered_once():
    lines = job(150)  # ~2,600 lines
    port, prog, err = stream(f"sim://?{FAST}", lines)
    sim = port.sim
    try:
        assert err is None
        n = len(prepare_lines(lines)[0])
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
        assert prog.acked > 0 and prog.resume_contour is not None and prog.resume_line <= prog.acked
    finally:
        port.close()


def _segment_contours(send, contour):
    """(rounded start, rounded end) of every lit job segment → its contour."""
    from cam.gcode import parse_gcode

    out = {}
    x = y = 0.0
    for ln, c in zip(send, contour):
        moves = parse_gcode([ln], (x, y))
        for m in moves:
            if not m.rapid and " S0" not in ln:
                out[(tuple(round(v, 3) for v in m.start), tuple(round(v, 3) for v in m.end))] = c
            x, y = m.end
    return out


def test_resume_recuts_nothing_finished():
    lines = job(60)
    send, contour = prepare_lines(lines)
    seg_contour = _segment_contours(send, contour)
    port, prog, err = stream(f"sim://?{FAST}&alarm_after=500", lines)
    first = list(port.sim.laser)
    port.close()
    assert err is not None and err.kind == "alarm"
    resume_c = contour[prog.resume_line]
    port2 = open_port(f"sim://?{FAST}")
    st = GrblStreamer(port2)
    st.connect()
    pre = st.modal_preamble(send, prog.resume_line)
    st.stream(pre + send[prog.resume_line:], [resume_c] * len(pre) + contour[prog.resume_line:])
    second = list(port2.sim.laser)
    port2.close()
    key = lambda s: (tuple(round(v, 3) for v in s.start), tuple(round(v, 3) for v in s.end))  # noqa: E731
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
    ("HELLO WORLD", "not a command"),
])
def test_bad_gcode_refused_before_sending(line, match):
    with pytest.raises(InputError, match=match):
        run_gcode("sim://?nosuchoption=1", ["G21", line])  # the port is never opened


def test_pseudo_terminal():
    pty = PtySim(SimConfig(time_scale=0.0002, baud=2000000))
    try:
        res = run_gcode(pty.device, job(10))
        assert res.progress.acked == len(prepare_lines(job(10))[0])
        assert pty.sim.dropped == 0 and len(pty.sim.laser) > 0
    finally:
        pty.close()


def test_check_mode_moves_nothing():
    port = open_port(f"sim://?{FAST}")
    st = GrblStreamer(port)
    st.connect()
    st.check_mode(True)
    send, contour = prepare_lines(job(5))
    st.stream(send, contour)
    assert port.sim.laser == [] and port.sim.state == "Check"
    st.check_mode(False)
    port.close()


def test_refuses_alarm_and_reads_buffer_size():
    from sfs.errors import SfsCamError

    port = open_port("sim://?rx_size=1024&planner=32&grblhal=1")
    st = GrblStreamer(port)
    info = st.connect()
    assert info["rx_size"] == 1024 and info["planner"] == 32
    port.sim.state, port.sim.alarm = "Alarm", 1
    with pytest.raises(SfsCamError, match="Alarm"):
        GrblStreamer(port).connect()
    port.close()
