"""The M2-Nano's language: codes, the encoder, and the emulated board's record of a job."""

import math
import re

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from drivers.device import job_needs
from drivers.gcode_lines import read_program
from drivers.lihuiyu.codes import MAX_FEED, MIN_FEED, STEP_MM, crc8, distance, frame, packets, speed_code, speed_of_code
from drivers.lihuiyu.emulator.backend import EmulatedBackend
from drivers.lihuiyu.emulator.board import BoardConfig
from drivers.lihuiyu.emulator.decoder import BoardDecoder
from drivers.lihuiyu.encode import encode_job, step_runs
from profiles import load_machine
from sfs_base.errors import InputError
from tests.drivers.jobs import job, lit_moves, lit_runs, record_against_job, run_job

BED = (300.0, 200.0)


def stream(lines, board=None, **kw):
    """Stream ``lines`` to one emulated board through pyusb; the backend, its board and the result."""
    be = EmulatedBackend(board=board or BoardConfig(time_scale=1e-4))
    prog = read_program(lines, 79, 512)
    res = run_job("usb://lihuiyu", lines, prog, needs=job_needs(prog, load_machine("lihuiyu-m2nano")),
                    backend=be, **kw)
    be.boards[0].run_out()
    return be, be.boards[0], res


def test_crc8_is_the_one_wire_crc():
    assert crc8(b"123456789") == 0xA1  # the CRC-8/MAXIM check value
    p = packets(b"IPP")[0]
    f = frame(p)
    assert f[:2] == b"\xa6\x00" and f[32] == 0xA6 and f[33] == crc8(p) and len(f) == 34
    assert frame(p, corrupt=True)[33] != f[33]


@given(st.integers(0, 3000))
def test_distances_read_back(n):
    d = BoardDecoder()
    d.feed(b"ICV1552121016001079NRBS1E")
    moves = d.feed(b"B" + distance(n) + b"U")
    assert sum(m.end[0] - m.start[0] for m in moves) == n and d.unknown == 0


@given(st.floats(MIN_FEED, MAX_FEED))
def test_speed_codes_read_back(feed):
    assert speed_of_code(speed_code(feed)) == pytest.approx(feed, rel=0.01)


def test_feeds_the_board_cannot_run_are_refused():
    for feed in (MIN_FEED / 2, MAX_FEED * 1.1):
        with pytest.raises(InputError, match=f"feed {feed:g} mm/min is outside"):
            speed_code(feed)


@settings(max_examples=200)
@given(st.integers(-400, 400), st.integers(-400, 400), st.floats(-0.5, 0.5), st.floats(-0.5, 0.5),
       st.floats(-0.5, 0.5), st.floats(-0.5, 0.5))
def test_step_runs_stay_on_the_line(dx, dy, s0, s1, e0, e1):
    start, end = (s0, s1), (dx + e0, dy + e1)
    runs = step_runs(dx, dy, start, end)
    x_major = abs(dx) >= abs(dy)
    sx, sy = (1 if dx >= 0 else -1), (1 if dy >= 0 else -1)
    pts = [(0, 0)]
    for diag, n in runs:
        for _ in range(n):
            x, y = pts[-1]
            pts.append((x + sx, y + sy) if diag else (x + sx, y) if x_major else (x, y + sy))
    assert pts[-1] == (dx, dy)
    p = np.array(pts, float)
    a, b = np.array(start), np.array(end)
    ab = b - a
    t = np.clip(((p - a) @ ab) / max(ab @ ab, 1e-12), 0, 1)
    off = np.linalg.norm(p - (a + t[:, None] * ab), axis=1)
    assert off.max() <= 1.0 + 1e-9  # within one step of the true line


def test_the_record_is_the_toolpath_within_one_step():
    lines = job(n_contours=12, seg=6)
    be, board, res = stream(lines)
    assert res.progress.acked == res.progress.total
    assert board.crc_errors == 0 and board.overruns == 0 and board.decoder.unknown == 0 and board.homed == 1
    stray, missed = record_against_job(lines, board.laser)
    assert stray <= STEP_MM and missed <= STEP_MM, (stray / STEP_MM, missed / STEP_MM)
    # mutation: a job moved by two steps no longer matches the record
    moved = [ln.replace("G1 X", "G1 X0").replace("X0", "X") for ln in lines]
    shifted = [ln if not ln.startswith("G1 X") else
               "G1 X{:.3f}{}".format(float(ln.split()[1][1:]) + 2 * STEP_MM, ln[ln.index(" Y"):]) for ln in moved]
    assert max(record_against_job(shifted, board.laser)) > 1.5 * STEP_MM


def test_nothing_is_cut_in_travel_and_dashes_keep_their_length():
    # a perforated line at 30 degrees: 1.2 mm dashes, 0.8 mm bridges, then a long travel
    ux, uy = math.cos(math.radians(30)), math.sin(math.radians(30))
    lines = ["G21 G90", "M4 S0", "; contour 0 valley P1", "G0 X20 Y20 S0"]
    at = 0.0
    for _ in range(20):
        at += 1.2
        lines.append(f"G1 X{20 + at * ux:.4f} Y{20 + at * uy:.4f} S300 F900")
        at += 0.8
        lines.append(f"G1 X{20 + at * ux:.4f} Y{20 + at * uy:.4f} S0")
    lines += ["; contour 1 outline P1", "G0 X250 Y150 S0", "G1 X280 Y150 S300", "M5", "G0 X0 Y0"]
    be, board, res = stream(lines)
    stray, missed = record_against_job(lines, board.laser)
    assert stray <= STEP_MM and missed <= STEP_MM
    runs = lit_runs([(s.start, s.end) for s in board.laser])
    assert len(runs) == 21
    assert np.allclose(runs[:20], 1.2, atol=2 * STEP_MM) and runs[20] == pytest.approx(30.0, abs=2 * STEP_MM)
    assert np.allclose(lit_runs(lit_moves(lines)), runs, atol=2 * STEP_MM)


def test_the_job_starts_by_homing_and_panel_powers_are_named():
    lines = job(n_contours=3, seg=2)
    prog = read_program(lines, 79, 512)
    enc = encode_job(prog, lines, BED[1], 1000, 6000.0)
    assert enc.data.startswith(b"IPP" + b"F" * 27) and len(enc.data) % 30 == 0
    assert [(p.power, p.kinds) for p in enc.panel] == [(80.0, ("outline",))]
    two = lines[:8] + [ln.replace("S800", "S150") for ln in lines[8:]]
    steps = encode_job(read_program(two, 79, 512), two, BED[1], 1000, 6000.0).panel
    assert [s.power for s in steps] == [80.0, 15.0] and steps[1].offset % 30 == 0


def test_points_off_the_bed_are_refused():
    lines = ["G21 G90", "M4 S0", "G0 X10 Y230", "G1 X20 Y230 S500 F900"]
    with pytest.raises(InputError, match="line 3: X10 Y230 is off the bed"):
        encode_job(read_program(lines), lines, BED[1], 1000, 6000.0)


def test_every_default_mode_move_ends_its_packet():
    """meerk40t ends the packet after a default-mode move (``S1P``): a board that does not
    clear its state at ``I`` could take two ``P`` in one packet for a home, and offset every
    cut after it. Only the job's home (``IPP``) holds two; every ``S1P`` is followed by
    padding alone; travels between cuts are jogs inside the cutting mode (``N…SE``, no
    ``P`` at all), as meerk40t and K40 Whisperer travel; and the board still cuts the job's path."""
    lines = job(n_contours=30, seg=6) + ["G0 X250 Y150", "G1 X260 Y150 S500 F3000", "G0 X0 Y0"]
    prog = read_program(lines, 79, 512)
    enc = encode_job(prog, lines, 200.0, 1000, 6000.0)
    pk = [enc.data[k:k + 30] for k in range(0, len(enc.data), 30)]
    travels = [p for p in pk if b"S1P" in p]
    assert travels and all(p.count(b"P") == 1 and set(p[p.index(b"S1P") + 3:]) <= {ord("F")} for p in travels)
    assert [p for p in pk if p.count(b"P") > 1] == [pk[0]] and pk[0].startswith(b"IPP")
    assert enc.data.count(b"@NSE") == enc.data.count(b"@NSEFNSE") == 1 and len(re.findall(rb"N[BTLR][a-z|0-9]+(?:[LR][a-z|0-9]+)?SE", enc.data)) > 30
    be = EmulatedBackend(board=BoardConfig(time_scale=1e-4))
    run_job("usb://lihuiyu", lines, prog, needs=job_needs(prog, load_machine("lihuiyu-m2nano")), backend=be)
    be.boards[0].run_out()
    assert max(record_against_job(lines, be.boards[0].laser)) <= STEP_MM


def test_the_estimate_is_the_emulated_boards_time_at_the_measured_speed():
    """The board runs a speed code at ≈ 92 % of its nominal speed (meerk40t's measurement):
    the job's estimate says so, and equals the time the emulated board takes; the nominal
    estimate is the option, short by 8 % of the cutting time (here about half the job). The
    travel from home to the job's first point counts too."""
    from drivers.lihuiyu.codes import PACKET
    from drivers.lihuiyu.emulator.board import EmulatedBoard

    lines = job(n_contours=12, seg=6)
    prog = read_program(lines, 79, 512)
    for tw in (False, True):
        enc = encode_job(prog, lines, 200.0, 1000, 6000.0, twitchless=tw)
        board = EmulatedBoard(BoardConfig(buffer_packets=10 ** 6, rapid=100.0))
        for k in range(0, len(enc.data), PACKET):
            board.receive(b"\0" + frame(enc.data[k:k + PACKET])[2:32] + bytes([crc8(enc.data[k:k + PACKET])]))
        board.run_out()
        assert board.accepted == enc.packets
        assert float(enc.seconds.sum()) == pytest.approx(board.machine_time, rel=0.01)
        nominal = encode_job(prog, lines, 200.0, 1000, 6000.0, twitchless=tw, board_speed="nominal")
        assert float(nominal.seconds.sum()) < 0.97 * board.machine_time
