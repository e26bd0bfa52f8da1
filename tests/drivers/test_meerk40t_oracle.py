"""The K40 bytes read by another program: meerk40t's own LHYMicro-GL parser, speed codes and
CRC (a test dependency, never shipped) against ours. The parser follows the packets as a
board would and yields the cuts; they must lie on the G-code within one board step, with
none of the job's cuts missing, and no travel lit."""

import math
import os

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from drivers.gcode_lines import read_program
from drivers.lhy_codes import STEP_MM, crc8, speed_code
from drivers.lhy_encode import encode_job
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


@settings(max_examples=200, deadline=None)
@given(st.binary(min_size=30, max_size=30))
def test_the_packet_crc_is_meerk40ts(payload):
    _meerk40t()
    from meerk40t.lihuiyu.controller import onewire_crc_lookup

    assert crc8(payload) == onewire_crc_lookup(payload)
