"""Machine safety at the laser, against the simulator: nothing fires or moves that the
operator did not ask for, and every stop says exactly what it did."""

import math
import os
import signal
import threading
from dataclasses import replace

import pytest

from drivers.device import JobNeeds
from drivers.gcode_lines import read_program, strip, words
from drivers.gcode_state import ParserState, execute_block
from drivers.grbl.connection import open_port
from drivers.grbl.device import check_controller
from drivers.grbl.streamer import GrblStreamer
from drivers.program_state import restore_lines, state_before
from profiles import load_machine
from sfs_base.errors import ControllerError, StreamError
from tests.drivers.jobs import FAST, job, lit_segments, run_job, seg_key

GRBL = load_machine("grbl-1.1-laser")


def _stream(url, lines, **kw):
    program = read_program(lines)
    port = open_port(url)
    st = GrblStreamer(port, **{k: v for k, v in kw.items() if k in ("stall",)})
    st.connect()
    try:
        return port, st.stream(program, should_stop=kw.get("should_stop")), None
    except StreamError as exc:
        return port, exc.progress, exc


def test_a_stop_waits_for_rest_and_never_unlocks():
    """Stopped mid-job: feed hold, then the reset only once the machine rests (no ALARM:3,
    the position kept), M5 and M9 confirmed, and no $X on the wire."""
    slow = "time_scale=0.05&baud=1000000&status_mask=3&accel=100"  # a hold that takes a while
    calls = [0]

    def stop_after_a_while():
        calls[0] += 1
        return calls[0] > 300

    port, prog, err = _stream(f"sim://?{slow}", job(30), should_stop=stop_after_a_while)
    sim = port.sim
    try:
        assert err is not None and err.kind == "aborted"
        assert sim.resets and all(s in ("Hold:0", "Idle") for s in sim.resets)  # reset only at rest
        assert sim.alarm == 0 and sim.state == "Idle"
        assert b"$X" not in sim.wire.log
        assert "feed hold, soft reset, M5, M9; laser off confirmed" in str(err)
        assert not sim.laser_on
        assert prog.resume_contour is not None
    finally:
        port.close()


def test_an_alarm_is_left_to_the_operator_with_a_re_home_note():
    port, prog, err = _stream(f"sim://?{FAST}&alarm_after=200&alarm_code=1", job(30))
    try:
        assert err.kind == "alarm" and "Re-home ($H)" in str(err)
        assert "sent feed hold, soft reset" in str(err)  # the reset clears a critical alarm's lock-up
        assert port.sim.state == "Alarm" and b"$X" not in port.sim.wire.log
    finally:
        port.close()


def test_a_lost_link_says_nothing_was_confirmed():
    port, prog, err = _stream(f"sim://?{FAST}&disconnect_after=200", job(30))
    port.close()
    assert err.kind == "disconnect"
    assert "nothing more could be sent" in str(err) and "laser off" not in str(err)


def test_a_second_ctrl_c_does_not_skip_the_stop():
    """Ctrl-C, and Ctrl-C again while the hold decelerates: still no reset while moving,
    M5 confirmed, and a resume line."""
    slow = "time_scale=1&baud=1000000&status_mask=3&accel=40"  # over a second of deceleration
    program = read_program(job(30))
    port = open_port(f"sim://?{slow}")
    st = GrblStreamer(port)
    st.connect()
    calls = [0]
    second = threading.Timer(0.15, lambda: os.kill(os.getpid(), signal.SIGINT))

    def first_ctrl_c():
        calls[0] += 1
        if calls[0] == 40:
            second.start()  # the second Ctrl-C comes while the hold decelerates
            raise KeyboardInterrupt
        return False

    try:
        with pytest.raises(StreamError) as exc:
            st.stream(program, should_stop=first_ctrl_c)
        second.join()
        assert exc.value.kind == "aborted" and "M5" in str(exc.value)
        assert port.sim.alarm == 0 and all(s in ("Hold:0", "Idle") for s in port.sim.resets)
        assert exc.value.progress.resume_line > 1
    finally:
        port.close()


def test_a_frozen_machine_is_stopped_by_the_watchdog():
    port, prog, err = _stream(f"sim://?{FAST}&stall_after=100", job(30), stall=1.0)
    try:
        assert err is not None and err.kind == "stalled" and "no progress for 1 s" in str(err)
        assert "laser off confirmed" in str(err) and not port.sim.laser_on
    finally:
        port.close()


def test_laser_mode_off_is_refused_before_any_motion():
    port = open_port(f"sim://?{FAST}&laser_mode=0")
    try:
        with pytest.raises(ControllerError, match=r"\$32=0"):
            GrblStreamer(port).connect()
        assert port.sim.blocks_done == 0 and not port.sim.planner
    finally:
        port.close()


def test_written_gcode_keeps_the_beam_off_on_travel_even_in_spindle_mode():
    """On a controller left at $32=0, G0 fires at the S in force: our G-code must carry S0
    on every G0. The same job without it does fire on travel (the check can fail)."""
    import numpy as np

    from cam.gcode import gcode_lines
    from cam.prepare import Contour
    from cam.toolpath import Toolpath
    from profiles import load_machine, load_material

    squares = tuple(Contour("outline", np.array([[x, 10.0], [x + 10, 10.0], [x + 10, 20.0], [x, 20.0]]), True, "A")
                    for x in (10.0, 40.0, 70.0))
    lines = gcode_lines(Toolpath(squares, 0.0, 0.0), load_material("cardstock-0.3"), load_machine("grbl-1.1-laser"),
                        (100, 100))
    good = read_program(lines)
    bad = read_program([ln.replace(" S0", "") if ln.startswith("G0") else ln for ln in lines])
    for program, fires in ((good, False), (bad, True)):
        port = open_port(f"sim://?{FAST}&laser_mode=0")
        try:
            st = GrblStreamer(port)
            st.connect(require_laser_mode=False)
            st.stream(program)
            lit = lit_segments(lines)
            stray = [s for s in port.sim.laser if seg_key(s) not in lit]
            assert bool(stray) == fires
        finally:
            port.close()


def test_resume_mid_contour_travels_there_dark():
    """Resuming at a line inside a contour (after its G0): the preamble travels to the
    line's start with the beam off, so the first cut is the job's own segment."""
    lines = job(12)
    program = read_program(lines)
    k = next(i for i, c in enumerate(program.commands) if program.contour[i] == 5 and c.startswith("G1"))
    start_line = program.file_line[k + 1]  # the second cut of contour 5
    port = open_port(f"sim://?{FAST}")
    try:
        res_port = port
        st = GrblStreamer(port)
        st.connect()
        start = program.index_at_line(start_line)
        st.stream(program, start, restore_lines(state_before(program, start), ParserState()))
        lit = lit_segments(lines)
        assert res_port.sim.laser and all(seg_key(s) in lit for s in res_port.sim.laser)
        # and the preamble itself is what removes the stray cut: without its travel there is one
        port2 = open_port(f"sim://?{FAST}")
        st2 = GrblStreamer(port2)
        st2.connect()
        pre = [p for p in restore_lines(state_before(program, start), ParserState()) if not p.startswith("G53G0")]
        st2.stream(program, start, pre)
        assert any(seg_key(s) not in lit for s in port2.sim.laser)
        port2.close()
    finally:
        port.close()


def test_resume_line_is_the_files_own_line():
    lines = job(20)
    port, prog, err = _stream(f"sim://?{FAST}&alarm_after=150", lines)
    port.close()
    assert lines[prog.resume_line - 1].startswith(f"; contour {prog.resume_contour} ")


def test_controller_settings_checked_against_the_job():
    port = open_port(f"sim://?{FAST}&max_s=1000&max_feed=6000&accel=500")
    try:
        info = GrblStreamer(port).connect()
    finally:
        port.close()
    ok = JobNeeds(GRBL, 3000.0, ((0, 0), (100, 100)))
    assert check_controller(info, ok) == []
    with pytest.raises(ControllerError, match=r"\$30=1000"):
        check_controller(info, JobNeeds(replace(GRBL, max_s=255), 3000.0, ((0, 0), (100, 100))))
    with pytest.raises(ControllerError, match=r"\$110=6000"):
        check_controller(info, JobNeeds(GRBL, 9000.0, ((0, 0), (100, 100))))
    assert "time estimate" in check_controller(info, JobNeeds(replace(GRBL, acceleration=2000.0), 3000.0, ((0, 0), (1, 1))))[0]
    with pytest.raises(ControllerError, match=r"\$30"):  # and refused before anything moves
        run_job(f"sim://?{FAST}", job(2), needs=JobNeeds(replace(GRBL, max_s=255), 3000.0, ((0, 0), (100, 100))))


def test_every_g0_of_a_program_is_dark_by_its_own_words():
    """The property the streamer relies on, on the reader: the parser state keeps S in force."""
    st = ParserState()
    for ln in ["M4 S0", "G1 X1 S800 F100", "G0 X5 S0", "G1 X6 S800"]:
        st, _ = execute_block(st, words(strip(ln)))
        if ln.startswith("G0"):
            assert st.s == 0
    assert math.isclose(st.s, 800)


def test_a_hold_that_does_not_take_is_sent_again():
    """On the real firmware (grbl-sim) a hold sent while GRBL parsed its buffered lines did
    not take: the machine kept running at full feed. The stop holds again until it rests,
    long before the job would have ended."""
    slow = "time_scale=0.05&baud=1000000&status_mask=3&accel=100&lost_holds=1"
    calls = [0]

    def stop_soon():
        calls[0] += 1
        return calls[0] > 300

    lines = job(30)
    port, prog, err = _stream(f"sim://?{slow}", lines, should_stop=stop_soon)
    sim = port.sim
    try:
        assert err.kind == "aborted" and "laser off confirmed" in str(err)
        assert sim.wire.log.count(b"!") >= 2 and sim.alarm == 0
        # it came to rest holding (Hold:0), not by running out of buffered moves (Idle)
        assert sim.resets == ["Hold:0"]
    finally:
        port.close()
