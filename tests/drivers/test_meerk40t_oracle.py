"""The K40 bytes read by another program: meerk40t's own LHYMicro-GL parser, speed codes and
CRC (a test dependency, never shipped) against ours. The parser follows the packets as a
board would and yields the cuts; they must lie on the G-code within one board step, with
none of the job's cuts missing, and no travel lit."""

import math
import os
import re

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from drivers.gcode_lines import read_program
from drivers.lihuiyu.codes import M_MEASURED, STEP_MM, M, crc8, speed_code, speed_of_code
from drivers.lihuiyu.encode import encode_job
from tests.drivers.jobs import job, record_against_job


def _meerk40t():
    try:
        import meerk40t.lihuiyu.parser  # noqa: F401
    except ImportError:
        if os.environ.get("CI"):
            raise AssertionError("CI installs meerk40t with the test extra (pyproject.toml)") from None
        pytest.skip("meerk40t is not installed (pip install -e '.[test]')")


class _Seg:
    def __init__(self, start, end):
        self.start, self.end = start, end


def meerk40t_cuts(data: bytes, bed_height: float) -> list[_Seg]:
    """What meerk40t's parser cuts from the board bytes, in job mm."""
    _meerk40t()
    from meerk40t.lihuiyu.parser import LihuiyuParser

    parser = LihuiyuParser()
    cuts = []

    def position(p):
        if p is not None and parser.program_mode and parser.laser:
            x0, y0, x1, y1 = p
            cuts.append(_Seg((x0 * STEP_MM, bed_height - y0 * STEP_MM), (x1 * STEP_MM, bed_height - y1 * STEP_MM)))

    parser.position = position
    parser.write(data)
    return cuts


def synthetic_job() -> list[str]:
    """A square, a full circle and a half circle by G2/G3, lines at 30 and 60 degrees, dashes
    with S0 bridges, at feeds from 24 to 12,000 mm/min."""
    out = ["G21 G90", "M4 S0", "; contour 0 outline square", "G0 X10 Y10", "G1 X60 Y10 S600 F1500", "G1 X60 Y60",
           "G1 X10 Y60", "G1 X10 Y10", "; contour 1 hole circle", "G0 X100 Y40", "G2 X100 Y40 I-15 J0 S600 F600",
           "; contour 2 outline arc", "G0 X130 Y40", "G3 X170 Y40 R20 S600 F3000", "; contour 3 crease dashes",
           "G0 X10 Y100"]
    x = 10.0
    for k in range(40):
        x += 0.85 if k % 2 == 0 else 0.65
        out.append(f"G1 X{x:.3f} Y100 S{600 if k % 2 == 0 else 0} F2400")
    for c, (ang, feed) in enumerate(((30, 24), (60, 12000), (-30, 6000), (135, 300)), 4):
        a = math.radians(ang)
        out += [f"; contour {c} outline line", "G0 X150 Y120",
                f"G1 X{150 + 40 * math.cos(a):.3f} Y{120 + 40 * math.sin(a):.3f} S600 F{feed}"]
    for k in range(4):  # 45-degree cuts after travels: a diagonal takes the direction the board holds
        out += [f"; contour {8 + k} outline diagonal", f"G0 X{200 + 20 * k} Y20", f"G1 X{210 + 20 * k} Y30 S600 F1200"]
    return out + ["M5", "G0 X0 Y0"]


@pytest.mark.parametrize("lines", [synthetic_job(), job(n_contours=30, seg=6)], ids=["shapes", "sheet"])
def test_meerk40ts_parser_cuts_what_the_gcode_cuts(lines):
    prog = read_program(lines, 79, 512)
    enc = encode_job(prog, lines, 200.0, 1000, 6000.0)
    cuts = meerk40t_cuts(enc.data, 200.0)
    stray, missed = record_against_job(lines, cuts)
    assert stray <= STEP_MM and missed <= STEP_MM, (stray, missed)
    # the mutation: a board step of 1/1000 mm instead of 1/1000 inch reads far off
    wrong = [_Seg((s.start[0] / 25.4, s.start[1]), (s.end[0] / 25.4, s.end[1])) for s in cuts]
    assert record_against_job(lines, wrong)[0] > 1.0


def test_speed_codes_equal_meerk40ts_at_every_feed():
    _meerk40t()
    from meerk40t.lihuiyu.laserspeed import LaserSpeed

    feeds = np.unique(np.round(np.concatenate([np.geomspace(24, 14400, 3000), np.linspace(24, 14400, 3000),
                                                [24, 25.4, 420, 1524, 14400]]), 3))
    differ = [(f, speed_code(f), LaserSpeed(board="M2", speed=f / 60.0, raster_step=0).speedcode) for f in feeds
              if speed_code(f) != LaserSpeed(board="M2", speed=f / 60.0, raster_step=0).speedcode]
    assert differ == [], differ[:5]
    # the twitchless form, meerk40t's driver default
    twitchless = [(f, speed_code(f, twitchless=True)) for f in feeds[::3] if speed_code(f, twitchless=True) !=
                  LaserSpeed(board="M2", speed=f / 60.0, raster_step=0, suffix_c=True).speedcode]
    assert twitchless == [], twitchless[:5]


def test_the_board_runs_a_code_at_meerk40ts_measured_speed():
    """The speed a code runs at, as meerk40t's reader of speed codes works it out with the
    measured slope, is the speed our estimate and emulated board credit it with."""
    _meerk40t()
    from meerk40t.lihuiyu.laserspeed import get_speed_from_code

    for feed in (24.0, 300.0, 1500.0, 6000.0, 14400.0):
        for tw in (False, True):
            code = speed_code(feed, twitchless=tw)
            theirs = 60.0 * get_speed_from_code(code, board="M2", fix_speeds=True)
            assert speed_of_code(code, M_MEASURED) == pytest.approx(theirs, rel=1e-9)
            assert speed_of_code(code, M_MEASURED) == pytest.approx(feed * M_MEASURED / M, rel=0.01)


@settings(max_examples=200, deadline=None)
@given(st.binary(min_size=30, max_size=30))
def test_the_packet_crc_is_meerk40ts(payload):
    _meerk40t()
    from meerk40t.lihuiyu.controller import onewire_crc_lookup

    assert crc8(payload) == onewire_crc_lookup(payload)


def meerk40t_path(data: bytes) -> list[tuple[int, int]]:
    """Every point meerk40t's parser moves the head to (board steps), travels and homes included."""
    _meerk40t()
    from meerk40t.lihuiyu.parser import LihuiyuParser

    parser = LihuiyuParser()
    path: list[tuple[int, int]] = []
    parser.position = lambda p: p is not None and path.append((int(p[2]), int(p[3])))
    parser.write(data)
    return path


@pytest.mark.parametrize("lines", [synthetic_job(), job(n_contours=30, seg=6)], ids=["shapes", "sheet"])
def test_meerk40ts_parser_moves_the_head_where_our_board_does(lines):
    """The whole path, travels included: the jogs between cuts (``N…SE`` in the cutting mode)
    land where our decoder, and so the emulated board, puts the head."""
    from drivers.lihuiyu.emulator.decoder import BoardDecoder

    enc = encode_job(read_program(lines, 79, 512), lines, 200.0, 1000, 6000.0)
    ours = [m.end for m in BoardDecoder().feed(enc.data)]
    assert len(ours) > 50 and meerk40t_path(enc.data) == ours
    if lines[3:4] == ["G0 X10 Y10"]:  # the shapes have 45-degree cuts right after travels
        # the mutation: without the directions declared again after SE, the board's reversal
        # of the X direction at E sends the diagonal after a travel the wrong way
        bare = re.sub(rb"SE[LR][TB]", b"SE", enc.data)
        assert meerk40t_path(bare) != ours
