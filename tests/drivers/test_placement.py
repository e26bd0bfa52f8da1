"""A job read from the state the controller is really in (issue 29 / 32): a work origin set
at the console moves every cut, the bed check sees where they land, and a resume after a
stop puts the controller back in the job's own state before the rest is sent."""

from dataclasses import replace

import pytest
from hypothesis import assume, given, settings
from hypothesis import strategies as st

from drivers.device import JobNeeds, StreamOptions
from drivers.gcode_lines import read_program, strip, words
from drivers.gcode_state import Offsets, ParserState, execute_block, motion_points
from drivers.grbl.connection import open_port
from drivers.grbl.device import GrblDevice
from drivers.grbl.link import GrblLink
from drivers.program_state import check_resume, executed_through, placed, restore_lines, state_before
from profiles import load_machine
from sfs_base.errors import ControllerError
from tests.drivers.jobs import FAST, job, seg_key

BED = (600.0, 400.0)
NEEDS = JobNeeds(load_machine("grbl-1.1-laser"), 3000.0, ((0, 0), (300, 200)))

coord = st.floats(-50, 50, allow_nan=False).map(lambda v: round(v, 3))


@st.composite
def program_lines(draw):
    """Absolute jobs as sfs-cam and other CAM tools write them: a header that may or may not
    set units and modes, then travels, cuts and arcs."""
    head = draw(st.sampled_from([["G21 G90", "M4 S0", "F1000"], ["M4 S0 F1000"], ["G21", "M3 S0 F500"]]))
    body = [f"G0 X{draw(coord)} Y{draw(coord)}"]
    for _ in range(draw(st.integers(1, 8))):
        kind = draw(st.sampled_from(["G0", "G1", "X", "G2"]))
        x, y = draw(coord), draw(coord)
        body.append({"G0": f"G0 X{x} Y{y}", "G1": f"G1 X{x} Y{y} S{draw(st.integers(0, 900))}", "X": f"X{x}",
                     "G2": f"G2 X{x} Y{y} R{200:g}"}[kind])
    return head + body + [draw(st.sampled_from(["M5", "M2", "G0 X0 Y0"]))]


@st.composite
def controller_states(draw):
    wcs = tuple((draw(coord), draw(coord)) for _ in range(6))
    return ParserState(pos=(draw(coord), draw(coord)), units=draw(st.sampled_from([20, 21])),
                       absolute=draw(st.booleans()), motion=draw(st.sampled_from([0, 1])),
                       laser=draw(st.sampled_from([3, 4, 5])), feed=draw(st.sampled_from([0.0, 700.0])),
                       s=draw(st.sampled_from([0.0, 300.0])), wcs=draw(st.integers(0, 5)),
                       offsets=Offsets(wcs, (draw(coord), draw(coord))))


@settings(max_examples=150, deadline=None)
@given(program_lines(), controller_states())
def test_a_placed_program_is_the_program_read_from_that_state(lines, state):
    """The shift a placement takes where it can is exactly what executing every block
    again from the controller's state gives (or the same refusal)."""
    try:
        program = read_program(lines)
    except ValueError:
        assume(False)  # a job GRBL refuses from reset: not one to place
    try:
        want = read_program(lines, initial=state).moves
    except ValueError:
        with pytest.raises(ValueError):
            placed(program, state)
        return
    got = placed(program, state).moves
    assert len(got) == len(want)
    for a, b in zip(got, want):
        assert a.start == pytest.approx(b.start, abs=1e-9) and a.end == pytest.approx(b.end, abs=1e-9)
        assert (a.rapid, a.feed, a.power, a.command) == pytest.approx((b.rapid, b.feed, b.power, b.command))


def test_a_header_the_job_does_not_set_is_read_from_the_controller():
    """Mutation of the shift's condition: a job that never says G21, on a controller left in
    G20, is read in inches — not shifted from its millimetre reading."""
    program = read_program(["M4 S0 F1000", "G0 X10 Y10", "G1 X20 S500"])
    assert "units" not in program.sets
    inches = placed(program, ParserState(units=20))
    assert inches.moves[-1].end == pytest.approx((508.0, 254.0))


def _controller(*lines):
    """A simulated controller given ``lines`` at its console first (kept open)."""
    port = open_port(f"sim://?{FAST}")
    link = GrblLink(port)
    link.wait_welcome(2.0)
    for ln in lines:
        link.command(strip(ln), wait=5.0)
    for _ in range(200):
        if link.query_status().state == "Idle":
            break
    return port


def test_the_bed_check_sees_the_work_origin_the_operator_set():
    """G10 L20 at X400 Y300 (a sheet's corner) moves a 290 mm wide job to X690: refused
    before anything moves, naming the origin and the line; at X100 Y50 it runs, shifted."""
    lines = job(20)  # squares over 290 x 50 mm
    port = _controller("G0 X400 Y300", "G10 L20 P1 X0 Y0")
    try:
        with pytest.raises(ControllerError, match=r"work origin G54 at X400\.000 Y300\.000.*off the 600 x 400 mm bed"):
            GrblDevice("sim://", NEEDS, port=port).run(lines)
        assert port.sim.laser == []
    finally:
        port.close()
    port = _controller("G0 X100 Y50", "G10 L20 P1 X0 Y0")
    try:
        res = GrblDevice("sim://", NEEDS, port=port).run(lines)
        assert res.progress.origin == pytest.approx((100.0, 50.0))
        want = {((a[0] + 100, a[1] + 50), (b[0] + 100, b[1] + 50)) for a, b in
                (seg_key(m) for m in read_program(lines).moves if m.power > 0)}
        assert {seg_key(s) for s in port.sim.laser} <= {(tuple(round(v, 3) for v in a), tuple(round(v, 3) for v in b))
                                                        for a, b in want}
    finally:
        port.close()


def test_a_controller_left_in_inches_reads_a_job_without_g21_in_inches():
    lines = ["M4 S0 F100", "G0 X10 Y10", "G1 X30 S500", "M5"]
    port = _controller("G20")
    try:
        with pytest.raises(ControllerError, match=r"X762\.0 Y254\.0, off the 600 x 400 mm bed"):
            GrblDevice("sim://", NEEDS, port=port).run(lines)
    finally:
        port.close()


def test_a_resume_runs_at_the_origin_its_first_part_ran_at():
    """A STOP resets GRBL, and a reset clears G92: a resume that would cut elsewhere on the
    sheet is refused; with the origin set back it runs there."""
    lines = job(20)
    port = _controller("G0 X50 Y40", "G92 X0 Y0")
    try:
        dev = GrblDevice("sim://", NEEDS, port=port)
        with pytest.raises(ControllerError, match=r"started with its work origin at X10\.000 Y10\.000.*G54 \+ G92 at X50\.000 Y40\.000"):
            dev.run(lines, StreamOptions(start_line=40, origin=(10.0, 10.0)))
        res = dev.run(lines, StreamOptions(start_line=40, origin=(50.0, 40.0)))
        assert res.progress.acked == res.progress.total
    finally:
        port.close()


GCODE = ["G21 G90", "M4 S0 F1200", "G0 X5 Y5", "G10 L20 P2 X0 Y0", "G55", "G1 X10 Y0 S600", "G0 X20 Y20",
         "G92 X0 Y0", "G1 X5 Y5 S700", "G20", "G1 X0.5 Y0", "G91", "G1 X0.1 Y0.1", "G90", "G21", "G2 X10 Y0 R6",
         "G54", "G0 X1 Y1", "M5"]


@pytest.mark.parametrize("k", range(1, 19))
def test_restore_lines_then_the_rest_is_the_whole_program(k):
    """From a controller that lost everything (reset, offsets zeroed), the restore lines
    and commands k.. end in the state the whole program ends in, and cut the same moves."""
    program = read_program(GCODE)
    whole = state_before(program, len(program))
    st = ParserState()
    tail = []
    pre = restore_lines(state_before(program, k), ParserState())
    for n, cmd in enumerate(pre + list(program.commands[k:])):
        st, ms = execute_block(st, words(cmd))
        for m in ms if n >= len(pre) else ():
            pts = [m.start] + motion_points(m)
            tail += [(a, b, m.power) for a, b in zip(pts, pts[1:]) if m.power > 0]
    assert replace(st, pos=whole.pos, offsets=whole.offsets) == whole
    assert st.pos == pytest.approx(whole.pos, abs=1e-3) and st.offsets.g92 == pytest.approx(whole.offsets.g92, abs=1e-3)
    assert [pytest.approx(o, abs=1e-3) for o in whole.offsets.wcs] == list(st.offsets.wcs)
    assert check_resume(program, k, pre, ParserState()) is None
    want = [(m.start, m.end, m.power) for m in program.moves if m.command >= k and m.power > 0]
    assert [(pytest.approx(a), pytest.approx(b), p) for a, b, p in want] == tail


# GRBL 1.1h's own parser (grbl-sim's gvalidate built from gnea/grbl, not shipped) read
# restore_lines(state_before(GCODE, k), reset) + GCODE[k:] from a fresh EEPROM, for every k in
# 1..18, and the whole GCODE, each followed by G28.1, $# and $G: every one reported these
# lines (recorded 2026-12-20; G28 is where the head ended). Three of the restore lines it read:
GRBL_END = ("[G54:0.000,0.000,0.000]", "[G55:5.000,5.000,0.000]", "[G28:21.000,21.000,0.000]",
            "[G92:20.000,20.000,0.000]", "[GC:G0 G54 G17 G21 G90 G94 M5 M9 T0 F1200 S700]")
GRBL_READ = {
    8: ["G21G90", "G10L2P2X5Y5", "G55", "M5S0", "M9", "G53G0X25Y25", "G92X0Y0", "G1F1200", "G0", "M4S0", "S600"],
    12: ["G21G90", "G10L2P2X5Y5", "G55", "M5S0", "M9", "G53G0X37.7Y25", "G92X12.7Y0", "G1F1200", "G1", "M4S0",
         "G91", "G20", "S700"],
    16: ["G21G90", "G10L2P2X5Y5", "G55", "M5S0", "M9", "G53G0X35Y25", "G92X10Y0", "G1F1200", "G1", "M4S0", "S700"],
}


@pytest.mark.parametrize("k", sorted(GRBL_READ))
def test_grbls_own_parser_ends_the_resumed_program_where_the_whole_one_ends(k):
    """The restore lines are still the ones GRBL's parser was given, and the model's end
    state is what that parser reported (offsets, G92, position, modal words)."""
    program = read_program(GCODE)
    assert restore_lines(state_before(program, k), ParserState()) == GRBL_READ[k]
    whole = state_before(program, len(program))
    wcs, g28, g92 = (tuple(float(v) for v in line[line.index(":") + 1:-1].split(",")[:2]) for line in GRBL_END[1:4])
    assert whole.offsets.wcs[1] == wcs and whole.pos == g28 and whole.offsets.g92 == g92
    gc = GRBL_END[4]
    assert f"G{54 + whole.wcs} " in gc and f"G{whole.units} G{90 if whole.absolute else 91} " in gc
    assert f"F{whole.feed:g} S{whole.s:g}" in gc


def test_a_resume_inside_a_modal_arc_is_refused_not_cut_straight():
    """Mutation of the restore lines' own check: a line that continues a G2 from before the
    resume point (no G2 of its own) would be cut as a straight G1."""
    lines = ["G21 G90", "M4 S0 F600", "G0 X100 Y100", "G2 X110 Y100 R5 S500", "X100 Y100 R5", "M5"]
    program = read_program(lines)
    port = _controller()
    try:
        with pytest.raises(ControllerError, match="cannot be resumed at line 5"):
            GrblDevice("sim://", NEEDS, port=port).run(lines, StreamOptions(start_line=5))
        assert port.sim.laser == []
        assert state_before(program, 4).motion == 2
    finally:
        port.close()


def test_grbl_refuses_a_lone_motion_word_the_model_does_too():
    """gvalidate: "G1" with no feed is error:22, "F100 / G2" error:26 (the restore lines
    must never send either)."""
    for lines in (["G1"], ["F100", "G2"], ["G2 F100"]):
        with pytest.raises(ValueError, match="error:2[26]"):
            read_program(lines)
    read_program(["F100", "G1"])


def test_after_a_restart_the_last_command_is_found_from_machine_moves():
    program = read_program(["G21 G90", "G0 X300 Y300", "G92 X0 Y0", "M4 S0 F1000", "G1 X10 Y0 S500",
                            "G1 X10 Y10", "M5"])
    assert executed_through(program, (310.0, 300.0), 0) == 4  # machine mm: the G92 offset counted
    assert executed_through(program, (10.0, 0.0), 0) is None


def test_a_queued_job_stopped_then_resumed_without_its_g92_origin_is_refused_and_kept(tmp_path):
    """STOP resets GRBL, which clears the G92 origin the job was started at: the queue
    recorded that origin, so the resume is refused before anything moves (the job stays
    interrupted with its resume line); with the origin set again the rest is cut there."""
    from drivers.shop.queue import JobQueue
    from drivers.shop.worker import run_queue

    q = JobQueue(tmp_path / "q.db")
    lines = job(20)
    j = q.add("\n".join(lines) + "\n", "sheet.gcode", "sim://x", lines=len(lines))
    port = _controller("G0 X50 Y40", "G92 X0 Y0")
    try:
        run_queue(q, "sim://x", once=True, port=port, stop_now=lambda: len(port.sim.laser) > 40)
        rec = q.get(j)
        assert rec.state == "interrupted" and rec.work_origin == pytest.approx((50.0, 40.0))
        line = rec.resume_line
        assert line > 1
        q.resume(j)
        run_queue(q, "sim://x", once=True, port=port)
        rec = q.get(j)
        assert rec.state == "interrupted" and rec.resume_line == line, rec
        assert "started with its work origin at X50.000 Y40.000" in rec.message
        link = GrblLink(port)
        for cmd in ("G92.1", "G0 X50 Y40", "G92 X0 Y0"):  # the operator sets the origin again
            link.command(cmd, wait=5.0)
        before = len(port.sim.laser)
        q.resume(j)
        run_queue(q, "sim://x", once=True, port=port)
        assert q.get(j).state == "done"
        cut = {seg_key(s) for s in port.sim.laser[before:]}
        want = {(tuple(round(v + o, 3) for v, o in zip(a, (50, 40))), tuple(round(v + o, 3) for v, o in zip(b, (50, 40))))
                for a, b in (seg_key(m) for m in read_program(lines).moves if m.power > 0)}
        assert cut and cut <= want
    finally:
        port.close()
        q.close()
