"""The simulator answers like GRBL 1.1h (gnea/grbl: protocol.c, gcode.c, system.c,
settings.c, report.c), line by line: a table of what the firmware replies."""

import time

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from drivers.grbl.connection import open_port
from drivers.grbl.link import GrblLink

# (lines sent before, line, GRBL 1.1h's reply)
TABLE = [
    ([], "F0", "ok"),
    ([], "G4P0.01", "ok"),
    ([], "G20", "ok"),
    ([], "G53G0X1", "ok"),
    ([], "G92X0Y0", "ok"),
    ([], "G10L2P1X5", "ok"),
    ([], "G28", "ok"),
    ([], "G55", "ok"),
    ([], "G61", "ok"),
    ([], "G80", "ok"),
    ([], "G93", "ok"),
    ([], "T1", "ok"),
    ([], "N10G0X1", "ok"),
    (["G1F300"], "G2X10Y0I5J0", "ok"),
    (["G1F300"], "G3X10Y0R5", "ok"),
    (["G1F300"], "G2X10Y0", "error:35"),  # no offsets in the plane
    (["G1F300"], "G2X0Y0R5", "error:33"),  # radius mode to the same point
    ([], "M7", "error:20"),  # not in the default build
    ([], "G1X1", "error:22"),  # no feed yet
    ([], "G1", "error:22"),
    ([], "G0X1X2", "error:25"),
    ([], "G0G1X1", "error:21"),
    ([], "G1.5X1", "error:23"),
    ([], "G0X1P2", "error:36"),  # unused word
    ([], "G80X1", "error:31"),
    ([], "S-1", "error:4"),
    ([], "Q1", "error:20"),
    ([], "1G0", "error:1"),
    ([], "$", "ok"),
    ([], "$G", "ok"),
    ([], "$#", "ok"),
    ([], "$N", "ok"),
    ([], "$J=G91X1F100", "ok"),
    ([], "$J=X1", "error:22"),  # a jog needs its own F
    ([], "$J=M3X1F100", "error:16"),
    ([], "$H", "error:5"),  # homing is off
    ([], "$0=2", "error:6"),
    ([], "$99=1", "error:3"),
    ([], "$110=-5", "error:4"),
    ([], "$20=1", "error:10"),  # soft limits need homing
    ([], "$X", "ok"),
    ([], "G1X1F100" + "0" * 75, "error:11"),  # 80 characters after stripping
    # spaces are not counted (the line still fits GRBL's 128-byte receive buffer: a longer
    # one sent at once may overflow it, as on the real board, when the machine is loaded)
    ([], "G1 X1 F100 " + " " * 100, "ok"),
]


@pytest.fixture
def link():
    """A fresh controller at the origin for every row."""
    port = open_port("sim://?time_scale=0.0001&baud=2000000")
    ln = GrblLink(port)
    assert ln.wait_welcome(2.0)
    yield ln
    assert port.sim.fault is None
    port.close()


def _reply(ln, line):
    ln.write(line.encode() + b"\n")
    end = time.monotonic() + 15  # a bound for a loaded machine: the reply comes in milliseconds
    while time.monotonic() < end:
        got = ln.readline(0.05)
        if got and (got == "ok" or got.startswith("error:")):
            return got
    return None


@pytest.mark.parametrize("before,line,expect", TABLE)
def test_replies_like_grbl(link, before, line, expect):
    for b in before:
        assert _reply(link, b) == "ok"
    assert _reply(link, line) == expect


def test_reports_and_settings():
    port = open_port("sim://?status_mask=3")
    ln = GrblLink(port)
    try:
        assert ln.wait_welcome(2.0)
        assert len([s for s in ln.command("$$") if s.startswith("$")]) == 34
        st = ln.query_status()
        assert st.wco == (0.0, 0.0) and st.planner_free == 15  # WCO on the first report, Bf by $10
        ln.write(b"\x91")  # feed override +10 %
        assert ln.query_status().overrides == (110, 100, 100)  # Ov on the next
        assert [m for m in ln.command("$G") if m.startswith("[GC:G0 G54 G17 G21 G90 G94 M5 M9")]
    finally:
        port.close()


def test_a_hold_decelerates_then_rests_and_a_reset_at_rest_keeps_position():
    port = open_port("sim://?time_scale=1&baud=1000000&accel=50")
    ln = GrblLink(port)
    try:
        assert ln.wait_welcome(2.0)
        ln.command("G1X200F3000")
        time.sleep(0.3)
        ln.write(b"!")
        states = []
        end = time.monotonic() + 5
        while time.monotonic() < end and (not states or states[-1] != "Hold:0"):
            states.append(ln.query_status().state)
        assert states[0] == "Hold:1" and states[-1] == "Hold:0"
        pos = ln.status.pos
        ln.write(b"\x18")
        assert ln.wait_welcome(2.0)
        ln.drain(0.1)
        assert not ln.alarms and ln.query_status().state == "Idle" and ln.status.pos == pos
        ln.command("G1X400F3000")
        time.sleep(0.2)
        ln.write(b"\x18")  # a reset while moving: position lost
        assert ln.wait_welcome(2.0)
        ln.drain(0.1)
        assert ln.alarms == [3] and ln.query_status().state == "Alarm"
        with pytest.raises(Exception, match="error:9"):
            ln.command("G0X0")
    finally:
        port.close()


def test_restoring_defaults_turns_laser_mode_off():
    """What a `$RST=*` in a job would do: why jobs may not carry $ lines."""
    port = open_port("sim://?laser_mode=1")
    ln = GrblLink(port)
    try:
        assert ln.wait_welcome(2.0)
        ln.command("$RST=*")
        assert ln.wait_welcome(2.0)
        settings = {s.split("=")[0]: s.split("=")[1] for s in ln.command("$$") if s.startswith("$")}
        assert settings["$32"] == "0"
    finally:
        port.close()


@settings(max_examples=300, deadline=None)
@given(st.lists(st.sampled_from(["G1 X1.5 Y-2", " ", "/", "(c;x)", ";rest", "g0x1", "\t", "\n", "\r", "X" * 30, "é"]),
                max_size=12),
       st.integers(1, 40))
def test_the_line_buffer_takes_runs_as_it_takes_characters(parts, chunk):
    """A run of plain characters taken at once is kept as GRBL's one-at-a-time loop keeps it:
    the same lines, the same overflow, however the bytes arrive (in chunks of ``chunk``)."""
    from drivers.grbl.sim.line_buffer import LineBuffer

    data = "".join(parts).encode("latin-1")

    def lines(fast):
        buf, rx, out = LineBuffer(20), bytearray(), []
        for k in range(0, len(data), chunk):
            rx += data[k:k + chunk]
            while rx:
                ended = buf.take_plain(rx) if fast else None
                if ended is False:
                    break
                if ended is None:
                    c = rx.pop(0)
                    if c not in (10, 13):
                        buf.take_char(chr(c))
                        continue
                out.append((bytes(buf.line), buf.flags == "!"))
                buf.clear()
        return out

    assert lines(True) == lines(False)
