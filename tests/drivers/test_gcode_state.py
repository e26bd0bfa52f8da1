"""The one model of GRBL's execution against the simulated GRBL (an independent reading of
gcode.c): random programs in inches and millimetres, relative and absolute, with G92,
G10 L2/L20, G54/G55, G53, G28 and arcs end where the controller says its head is; and job
files a stranger could write (G20, G92) are checked on the bed in machine millimetres."""

import math

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from drivers.gcode_lines import bad_character, moves, read_program, strip, words
from drivers.gcode_state import BlockRefused, ParserState, execute_block
from drivers.grbl.connection import open_port
from drivers.grbl.link import GrblLink
from sfs_base.errors import InputError

num = st.floats(-40, 40).map(lambda v: round(v, 3))
block = st.one_of(
    st.sampled_from(["G20", "G21", "G90", "G91", "G54", "G55", "G92.1", "G28.1"]),
    st.tuples(st.sampled_from(["G28.1", "G92.1"]), num).map(lambda t: f"{t[0]} X{t[1]}"),
    st.tuples(st.sampled_from(["G0", "G1 F900", ""]), num, num).map(lambda t: f"{t[0]} X{t[1]} Y{t[2]}"),
    st.tuples(num, num).map(lambda t: f"G92 X{t[0]} Y{t[1]}"),
    st.tuples(st.sampled_from(["L2 P1", "L2 P2", "L20 P0", "L20 P2"]), num, num).map(
        lambda t: f"G10 {t[0]} X{t[1]} Y{t[2]}"),
    st.tuples(num, num).map(lambda t: f"G53 G0 X{t[0]} Y{t[1]}"),
    st.tuples(num, num).map(lambda t: f"G28 X{t[0]} Y{t[1]}"),
    st.tuples(st.sampled_from(["G2", "G3"]), st.floats(2, 30), st.floats(-math.pi, math.pi),
              st.floats(0.2, 5.0)).map(lambda t: ("arc",) + t),
)


def _arc_line(state, kind, r, a0, sweep):
    """An arc GRBL accepts from where the model says the head is: centre at r from it."""
    scale = 25.4 if state.units == 20 else 1.0
    x, y = state.pos
    cx, cy = x - r * math.cos(a0), y - r * math.sin(a0)
    a1 = a0 + (-sweep if kind == "G2" else sweep)
    ex, ey = cx + r * math.cos(a1), cy + r * math.sin(a1)
    wx, wy = (ex - state.work_offset[0], ey - state.work_offset[1]) if state.absolute else (ex - x, ey - y)
    return f"{kind} X{wx / scale:.4f} Y{wy / scale:.4f} I{(cx - x) / scale:.4f} J{(cy - y) / scale:.4f} F900"


@settings(max_examples=25, deadline=None)
@given(st.lists(block, min_size=1, max_size=10))
def test_the_model_ends_where_the_simulated_grbl_ends(blocks):
    port = open_port("sim://?time_scale=0.0001&baud=2000000&status_mask=1")
    try:
        link = GrblLink(port)
        link.wait_welcome(2.0)
        state = ParserState()
        for b in blocks:
            line = _arc_line(state, *b[1:]) if isinstance(b, tuple) else b
            try:
                state, _ = execute_block(state, words(strip(line)))
            except BlockRefused:
                continue
            link.command(strip(line), wait=5.0)
        for _ in range(200):
            st_now = link.query_status()
            if st_now.state == "Idle":
                break
        assert st_now.pos == pytest.approx(state.pos, abs=2e-3), blocks
    finally:
        port.close()


# programs and where GRBL 1.1h's own parser left its position: grbl-sim's gvalidate, built
# from gnea/grbl for this table (not shipped), asked with G28.1 then $# after each program
GVALIDATE = [
    (["G20 G90", "G1 X2 Y1 F40"], (50.8, 25.4)),
    (["G0 X300 Y300", "G92 X0 Y0", "G1 X500 Y50 F1000"], (800, 350)),
    (["G0 X3 Y3", "G28.1 X5"], (5, 3)),  # axis words with G28.1 are a move
    (["G0 X10 Y10", "G92 X0 Y0", "G92.1 Y5"], (10, 15)),  # aimed with the offset G92.1 then clears
    (["G0 X5 Y5", "G10 L20 P0 X0 Y0", "G0 X10"], (15, 5)),
    (["G0 X5", "G92 X1", "G10 L20 P0 X0", "G0 X10"], (15, 0)),  # L20 keeps the G92 offset out of the WCS
    (["G10 L2 P2 X100 Y50", "G55", "G0 X1 Y2", "G54", "G91", "G0 X1"], (102, 52)),
    (["G0 X20 Y5", "G28.1", "G0 X40 Y40", "G28 X30 Y30"], (20, 5)),
    (["G0 X10", "G53 G0 Y7", "G91 G0 X-3"], (7, 7)),
    (["G1 F300 X10", "G2 X20 Y0 R5"], (20, 0)),
    (["G1 F300 X10", "G3 X10 Y10 R-5"], (10, 10)),
    (["G20", "G1 F10 X1", "G2 X1 Y1 I0 J0.5"], (25.4, 25.4)),
    (["G1 F100 X10", "M2", "X20"], (20, 0)),
    (["G0 X5 Y5", "G92 X1 Y1", "G20", "G0 X1"], (29.4, 5)),
]


@pytest.mark.parametrize("lines, grbl", GVALIDATE)
def test_the_model_ends_where_grbls_own_parser_ends(lines, grbl):
    state = ParserState()
    for ln in lines:
        state, _ = execute_block(state, words(strip(ln)))
    assert state.pos == pytest.approx(grbl, abs=1e-6)


@pytest.mark.parametrize("lines, grbl", GVALIDATE)
def test_the_simulated_grbl_ends_where_grbls_own_parser_ends(lines, grbl):
    port = open_port("sim://?time_scale=0.0001&baud=2000000&status_mask=1")
    try:
        link = GrblLink(port)
        link.wait_welcome(2.0)
        for ln in lines:
            link.command(strip(ln), wait=5.0)
        for _ in range(200):
            now = link.query_status()
            if now.state == "Idle":
                break
        assert now.pos == pytest.approx(grbl, abs=2e-3)
    finally:
        port.close()


def test_a_job_in_inches_or_with_g92_is_checked_in_machine_millimetres():
    assert moves(["G20 G90", "G1 X2 Y1 F40"])[-1].end == pytest.approx((50.8, 25.4))
    shifted = moves(["G0 X300 Y300", "G92 X0 Y0", "G1 X500 Y50 F1000"])
    assert shifted[-1].end == pytest.approx((800.0, 350.0)) and len(shifted) == 2  # G92 moves nothing
    lines = ["G21", "G10 L20 P1 X0 Y0", "G0 X10"]
    assert moves(["G0 X5 Y5"] + lines)[-1].end == pytest.approx((15.0, 5.0))


def test_blocks_grbl_refuses_or_the_checks_cannot_follow_are_named_by_line():
    for bad, why in (["G38.2 X10 F100", "probing"], ["G0 G1 X1", "error:21"], ["M0", "pauses the program"],
                     ["G18", "XZ plane"], ["G2 X10 Y0 F100", "I/J or R"]):
        with pytest.raises(InputError, match=why) as e:
            read_program(["G21", bad], source="stranger.gcode")
        assert "stranger.gcode" in str(e.value) and "line 2" in str(e.value)


def _grbl_strip(raw: str) -> str:
    """protocol.c's reading of a line, character by character: comments in ( ) and after ;
    dropped, whitespace, control characters and '/' dropped, the rest upper case."""
    out, paren = [], False
    for c in raw:
        if paren:
            paren = c != ")"
        elif c == ";":
            break
        elif c == "(":
            paren = True
        elif not (c <= " " or c == "/"):
            out.append(c.upper())
    return "".join(out)


@settings(max_examples=400)
@given(st.text(alphabet=st.sampled_from(list("G1X0.5Y-3;()/ \tfF") + ["\x7f", "\xe9", "\x01", "\r", "ß"]),
               max_size=30))
def test_the_line_reader_is_grbls_character_by_character(raw):
    """The reader's fast path for plain ASCII lines reads them as the char-by-char rule."""
    assert strip(raw) == _grbl_strip(raw)
    plain = all(0x20 <= ord(c) <= 0x7E or c == "\t" for c in raw)
    assert (bad_character(raw) is None) == plain
