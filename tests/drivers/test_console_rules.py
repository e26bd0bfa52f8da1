"""Console lines read as GRBL reads them: what moves, fires, changes offsets or settings is
found whatever letters it uses, arcs are bed-checked along their sweep, and a position is
always the machine's (inches scaled, offsets applied)."""

import math

from hypothesis import given, settings
from hypothesis import strategies as st

from drivers.gcode_state import Offsets, ParserState
from drivers.grbl.console_rules import console_verdict

BED = (600.0, 400.0)
ON = {32: 1}
OFF = {32: 0}
AT = ParserState(pos=(100.0, 100.0))


def verdict(line, state=AT, s=ON):
    return console_verdict(line, state, s, BED)


def test_lines_that_move_without_an_axis_word_need_confirmation():
    home = ParserState(pos=(100.0, 100.0), offsets=Offsets(g28=(10.0, 20.0)))
    v = verdict("G28", home)
    assert v.kind == "motion" and v.moves and v.points[-1] == (10.0, 20.0) and v.confirm and not v.refused
    far = ParserState(pos=(100.0, 100.0), offsets=Offsets(g30=(700.0, 20.0)))
    assert "off the 600 x 400 mm bed" in verdict("G30", far).refused
    assert verdict("$H").confirm and verdict("$H").kind == "home"
    assert verdict("~").confirm  # a cycle start resumes held motion


def test_laser_mode_off_refuses_what_would_fire_at_rest():
    assert verdict("$32=0").confirm and "beam would stay on" in verdict("$32=0").confirm[0]
    assert "laser mode is off" in verdict("M3 S1000", s=OFF).refused
    assert "laser mode is off" in verdict("S500", ParserState(pos=(1.0, 1.0), laser=3), OFF).refused
    armed = verdict("M3 S1000")
    assert not armed.refused and "arms the beam" in armed.confirm[0]
    assert verdict("M5", s=OFF).refused is None and not verdict("M5", s=OFF).confirm
    fires = verdict("G1 X110 S300 F600", ParserState(pos=(100.0, 100.0), laser=4))
    assert any("fires the beam at S300" in c for c in fires.confirm)


def test_arcs_are_checked_along_their_sweep():
    # ends on the bed, the circle through (-50, 100) off it
    assert "off the 600 x 400 mm bed" in verdict("G2 X100 Y100 I-75 J0").refused
    assert verdict("G2 X100 Y100 I-50 J0").refused is None  # touches X0 only
    assert "error:22" in verdict("G2 Z0 I-150 J0").refused  # no feed set yet: gvalidate says error:22 too
    assert "off the" in verdict("G2 X300 Y350 R100", ParserState(pos=(100.0, 350.0))).refused  # over the top
    assert verdict("G3 X300 Y350 R100", ParserState(pos=(100.0, 350.0))).refused is None  # under it


def test_units_and_offsets_are_the_machines():
    assert "off the" in verdict("G20 G0 X30").refused  # 762 mm
    assert verdict("G20 G0 X20").refused is None  # 508 mm
    shifted = verdict("G92 X0 Y0", ParserState(pos=(300.0, 300.0)))
    assert "changes the work offsets" in shifted.confirm[0] and not shifted.moves
    after = ParserState(pos=(300.0, 300.0), offsets=Offsets(g92=(300.0, 300.0)))
    assert "X800.000" in verdict("G0 X500 Y50", after).refused
    assert verdict("G53 G0 X500 Y50", after).refused is None  # machine coordinates
    g10 = verdict("G10 L20 P1 X0 Y0", ParserState(pos=(300.0, 300.0)))
    assert "changes the work offsets" in g10.confirm[0] and not g10.moves
    moved_origin = ParserState(pos=(300.0, 300.0), offsets=Offsets(wcs=((300.0, 300.0),) + ((0.0, 0.0),) * 5))
    assert "X800.000" in verdict("G0 X500 Y50", moved_origin).refused
    assert verdict("G55", after).confirm  # other work coordinates


def test_what_cannot_be_checked_is_refused_by_name():
    assert "probing" in verdict("G38.2 X10 F100").refused
    assert "startup blocks" in verdict("$N0=G0X1000").refused
    assert "a jog takes" in verdict("$J=M3X1F100").refused
    assert "off the" in verdict("$J=G91 X-150 F1000").refused
    assert verdict("$J=G91 X-50 F1000").confirm
    for safe in ("$$", "$#", "$G", "$I", "?", "G21", "G90", "F1000", "G4 P0.5"):
        v = verdict(safe)
        assert not v.refused and not v.confirm, (safe, v)


def _exact_box(cx, cy, r, a0, sweep):
    """The box of a circular arc, exactly: its ends and the quadrant points inside the sweep."""
    angles = [a0, a0 + sweep] + [k * math.pi / 2 for k in range(-8, 9)
                                 if min(a0, a0 + sweep) < k * math.pi / 2 < max(a0, a0 + sweep)]
    xs = [cx + r * math.cos(a) for a in angles]
    ys = [cy + r * math.sin(a) for a in angles]
    return min(xs), min(ys), max(xs), max(ys)


@settings(max_examples=200, deadline=None)
@given(cx=st.floats(-100, 700), cy=st.floats(-100, 500), r=st.floats(5, 300), a0=st.floats(-math.pi, math.pi),
       sweep=st.floats(0.05, 2 * math.pi - 0.05), cw=st.booleans())
def test_an_arc_is_refused_exactly_when_it_leaves_the_bed(cx, cy, r, a0, sweep, cw):
    s = -sweep if cw else sweep
    start = (cx + r * math.cos(a0), cy + r * math.sin(a0))
    end = (cx + r * math.cos(a0 + s), cy + r * math.sin(a0 + s))
    if not (0 <= start[0] <= BED[0] and 0 <= start[1] <= BED[1]):
        return
    x0, y0, x1, y1 = _exact_box(cx, cy, r, a0, s)
    margin = 0.01  # chords stray 0.002 mm at most from the arc
    inside = x0 >= margin and y0 >= margin and x1 <= BED[0] - margin and y1 <= BED[1] - margin
    outside = x0 < -margin or y0 < -margin or x1 > BED[0] + margin or y1 > BED[1] + margin
    v = verdict(f"G{2 if cw else 3} X{end[0]:.6f} Y{end[1]:.6f} I{cx - start[0]:.6f} J{cy - start[1]:.6f} F600",
                ParserState(pos=start))
    if inside:
        assert v.refused is None, v
    elif outside:
        assert v.refused is not None and "off the" in v.refused
