"""The USB laser's faults, stops and resumes, and the queue driving it: each way out leaves
the beam off, a clear message and a resume point, and the device released."""

import math

import numpy as np
import pytest

from drivers.device import job_needs
from drivers.gcode_lines import moves, read_program
from drivers.lihuiyu.codes import FINISHED, STEP_MM
from drivers.lihuiyu.emulator.backend import EmulatedBackend, EmulatorConfig
from drivers.lihuiyu.emulator.board import BoardConfig
from drivers.lihuiyu.encode import encode_job
from drivers.lihuiyu.stream import BoardStreamer
from drivers.lihuiyu.usb import UDEV_RULE, LhyLink, list_usb_lasers
from drivers.shop.queue import JobQueue
from drivers.shop.worker import run_queue
from profiles import load_machine
from sfs_base.errors import ConnectionFailed, StreamError
from tests.drivers.jobs import job, lit_segments, record_against_job, run_job

BED = (300.0, 200.0)
LINES = job(n_contours=20, seg=6)
PROG = read_program(LINES, 79, 512)
NEEDS = job_needs(PROG, load_machine("lihuiyu-m2nano"))


def backend(**board):
    return EmulatedBackend(board=BoardConfig(**{"time_scale": 1e-4, **board}))


def cut_before(lines, line):
    """The lit moves of the commands before file line ``line``: what a stop says is done."""
    prog = read_program(lines, 79, 512)
    k = prog.index_at_line(line)
    return [ln for ln in lines[:prog.file_line[k - 1]]] if k else []


def test_a_crc_error_is_resent_and_the_job_completes():
    be = backend(crc_error_at=4)
    res = run_job("usb://lihuiyu", LINES, PROG, needs=NEEDS, backend=be)
    b = be.boards[0]
    b.run_out()
    assert b.crc_errors == 1 and res.warnings == ("1 packet(s) resent after a CRC error",)
    assert max(record_against_job(LINES, b.laser)) <= STEP_MM
    # mutation: without the resend the packet is lost and the record misses cuts
    be2 = backend(crc_error_at=4)
    st = BoardStreamer(LhyLink.open("usb://lihuiyu", be2))
    enc = encode_job(PROG, LINES, BED[1], 1000, 6000.0)
    for off in range(0, len(enc.data), 30):
        st._ready(1.0)
        st.link.send(enc.data[off:off + 30])
    st.link.close()
    be2.boards[0].run_out()
    assert record_against_job(LINES, be2.boards[0].laser)[1] > 1.0


def test_a_busy_board_is_waited_for():
    be = backend(busy_at=3, busy_polls=60, buffer_packets=2)
    res = run_job("usb://lihuiyu", LINES, PROG, needs=NEEDS, backend=be)
    b = be.boards[0]
    b.run_out()
    assert res.progress.acked == len(PROG) and b.overruns == 0
    assert max(record_against_job(LINES, b.laser)) <= STEP_MM


def test_a_stop_turns_the_beam_off_and_the_resume_finishes_the_job():
    be = backend(time_scale=2e-3)
    calls = [0]

    def stop_soon():
        calls[0] += 1
        return calls[0] > 40

    with pytest.raises(StreamError) as err:
        run_job("usb://lihuiyu", LINES, PROG, needs=NEEDS, backend=be, should_stop=stop_soon)
    b = be.boards[0]
    assert err.value.kind == "aborted" and "beam off confirmed" in str(err.value)
    assert not b.decoder.beam and not b.decoder.cutting and b.status() == FINISHED
    p = err.value.progress
    assert p.resume_line in PROG.marker_line.values() and p.resume_contour is not None
    first = list(b.laser)
    # everything before the resume point was cut: the resume skips nothing
    done = cut_before(LINES, p.resume_line)
    if any(m.power > 0 for m in moves(done)):
        assert record_against_job(done, first)[1] <= STEP_MM
    run_job("usb://lihuiyu", LINES, PROG, needs=NEEDS, backend=be, start_line=p.resume_line)
    b.run_out()
    assert b.homed == 2  # the resume homes before it goes on
    assert max(record_against_job(LINES, b.laser)) <= STEP_MM
    # mutation: the resumed run alone misses what only the first run cut
    assert p.resume_contour > 0
    assert record_against_job(LINES, b.laser[len(first):])[1] > 1.0


def test_an_unplugged_laser_is_reported_with_its_resume_point():
    be = backend(unplug_at=12)
    with pytest.raises(StreamError) as err:
        run_job("usb://lihuiyu", LINES, PROG, needs=NEEDS, backend=be)
    b = be.boards[0]
    assert err.value.kind == "disconnect" and "gone from USB" in str(err.value) and "check that the beam is off" \
        in str(err.value)
    b.run_out()
    assert b.idle and b.accepted == 12
    done = cut_before(LINES, err.value.progress.resume_line)
    if any(m.power > 0 for m in moves(done)):
        assert record_against_job(done, b.laser)[1] <= STEP_MM
    assert list_usb_lasers(be) == []  # gone from the bus


def test_a_silent_board_times_out():
    be = backend(mute=True)
    with LhyLink.open("usb://lihuiyu", be) as link:
        st = BoardStreamer(link, timeout=0.2)
        with pytest.raises(StreamError) as err:
            st.stream(encode_job(PROG, LINES, BED[1], 1000, 6000.0), PROG)
    assert err.value.kind == "timeout" and "has not answered for 0.2 s" in str(err.value)
    assert "the beam is NOT confirmed off: check the machine" in str(err.value)  # said, not assumed


def test_opening_names_what_is_wrong_and_always_releases():
    denied = EmulatedBackend(EmulatorConfig(access_denied=True))
    with pytest.raises(ConnectionFailed, match="permission denied") as err:
        LhyLink.open("usb://lihuiyu", denied)
    assert UDEV_RULE in str(err.value)
    two = EmulatedBackend(EmulatorConfig(devices=2, serials="K40A,K40B"))
    assert [d["serial"] for d in list_usb_lasers(two)] == ["K40A", "K40B"]
    with pytest.raises(ConnectionFailed, match="index 2, but 2 board"):
        LhyLink.open("usb://lihuiyu?index=2", two)
    with pytest.raises(ConnectionFailed, match="no board with serial 'K40C'"):
        LhyLink.open("usb://lihuiyu?serial=K40C", two)
    with pytest.raises(ConnectionFailed, match="no Lihuiyu laser"):
        LhyLink.open("usb://lihuiyu", EmulatedBackend(EmulatorConfig(devices=0)))
    with LhyLink.open("usb://lihuiyu?serial=K40B", two):
        with pytest.raises(ConnectionFailed, match="another program"):
            LhyLink.open("usb://lihuiyu?index=1", two)
        LhyLink.open("usb://lihuiyu?index=0", two).close()  # the other laser is free
    be = backend(unplug_at=3)
    with pytest.raises(StreamError):
        run_job("usb://lihuiyu", LINES, PROG, needs=NEEDS, backend=be)
    assert all(d.claimed_by is None for d in be._devices)  # released on the way out
    LhyLink.open("usb://lihuiyu?index=1", two).close()  # and after the with block


def test_the_queue_drives_a_usb_laser(tmp_path, monkeypatch):
    monkeypatch.setenv("SFS_CAM_USB_EMULATOR", "time_scale=0.0001&serials=queue-test")
    from drivers.lihuiyu.usb import usb_backend

    q = JobQueue(tmp_path / "q.db")
    text = "\n".join(LINES) + "\n"
    a = q.add(text, "a.gcode", "usb://lihuiyu", "lihuiyu-m2nano", lines=len(PROG))
    b = q.add(text, "b.gcode", "usb://lihuiyu", "lihuiyu-m2nano", lines=len(PROG))
    events = []
    assert run_queue(q, "usb://lihuiyu", on_event=events.append, read_job=lambda rec, lines: (read_program(lines, 79, 512), NEEDS)) == 2
    assert [q.get(j).state for j in (a, b)] == ["done", "done"] and q.get(a).acked == len(PROG)
    board = usb_backend().boards[0]
    board.run_out()
    assert board.homed == 2 and len(board.laser) > 0
    assert max(record_against_job(LINES, board.laser)) <= STEP_MM  # both runs, on the same lines
    # a queued USB job without its machine profile fails with the reason, nothing sent, and
    # the worker goes on (a refusal is the job's, not the worker's)
    c = q.add(text, "c.gcode", "usb://lihuiyu", "", lines=len(PROG))
    assert run_queue(q, "usb://lihuiyu") == 1
    assert q.get(c).state == "failed" and "machine profile is needed" in q.get(c).message
    assert board.accepted == 2 * encode_job(PROG, LINES, BED[1], 1000, 6000.0).packets
    np.testing.assert_equal(board.crc_errors, 0)


def test_the_queue_pauses_a_usb_job_in_place_and_resumes_it(tmp_path, monkeypatch):
    """A held job on the M2-Nano is the board's own pause (meerk40t's PN): the head stands
    where it is, the beam cuts nothing, and resume goes on in place — no second homing,
    nothing cut twice, the record the job within one step."""
    import time

    from tests.drivers.jobs import Worker, eventually

    monkeypatch.setenv("SFS_CAM_USB_EMULATOR", "time_scale=0.01&serials=queue-pause")
    from drivers.lihuiyu.usb import usb_backend

    lines = job(n_contours=40, seg=6)
    prog = read_program(lines, 79, 512)
    needs = job_needs(prog, load_machine("lihuiyu-m2nano"))
    q = JobQueue(tmp_path / "q.db")
    jid = q.add("\n".join(lines) + "\n", "p.gcode", "usb://lihuiyu", "lihuiyu-m2nano", lines=len(prog))
    w = Worker(lambda: run_queue(JobQueue(tmp_path / "q.db"), "usb://lihuiyu", read_job=lambda rec, ls: (read_program(ls, 79, 512), needs)))
    eventually(lambda: q.get(jid).acked > len(prog) // 3, what="a third of the job acknowledged")
    q.pause(jid)
    assert q.get(jid).state == "held"
    board = usb_backend().boards[0]
    eventually(lambda: board.paused, what="the board paused")
    cut, at = len(board.laser), board.position
    time.sleep(0.5)
    assert len(board.laser) == cut and board.position == at  # standing, cutting nothing
    q.resume(jid)
    assert w.join() == 1
    assert q.get(jid).state == "done" and board.homed == 1 and not board.paused
    board.run_out()
    assert max(record_against_job(lines, board.laser)) <= STEP_MM
    lit = sum(math.dist(s.start, s.end) for s in board.laser)
    assert lit == pytest.approx(sum(math.dist(a, b) for a, b in lit_segments(lines)), rel=1e-3)  # nothing twice


class ScriptedLink:
    """A link whose board answers a script of status bytes (the last one repeats), and
    which records every packet sent."""

    url = "usb://scripted"

    def __init__(self, *script):
        self.script, self.sent = list(script), []

    def status(self):
        return self.script.pop(0) if len(self.script) > 1 else self.script[0]

    def send(self, payload):
        self.sent.append(payload)


OK, BUSY, CRC, FIN, M3, POWER = 0xCE, 0xEE, 0xCF, 0xEC, 0xCC, 0xEF


@pytest.mark.parametrize("after_send, sends, outcome", [
    ((OK,), 1, "taken"),
    ((BUSY, BUSY, OK), 1, "taken"),
    ((FIN, CRC, OK), 2, "taken"),  # a stale finished, then the CRC error: resent, not counted as taken
    ((M3,), 1, "taken"),  # an M3-Nano's ok/finished, once it has held
    ((FIN,), 1, "taken"),  # finished and staying so: the packet was taken and run
    ((BUSY,), 1, "the board has not confirmed a packet"),  # a board that stays busy: bounded
    ((POWER,), 1, "power low"),
])
def test_status_bytes_after_a_send_are_read_as_meerk40t_reads_them(after_send, sends, outcome):
    link = ScriptedLink(OK, *after_send)
    st = BoardStreamer(link, stall=0.3, settle=0.05)
    if outcome == "taken":
        st.send_packet(b"F" * 30)
        assert len(link.sent) == sends
    else:
        with pytest.raises(TimeoutError, match=outcome):
            st.send_packet(b"F" * 30)


def test_an_m3_nanos_finished_ends_the_wait_for_the_end():
    BoardStreamer(ScriptedLink(BUSY, BUSY, M3), stall=0.5).wait_finished(0.0)
    with pytest.raises(TimeoutError, match="has not finished"):
        BoardStreamer(ScriptedLink(BUSY, OK), stall=0.2).wait_finished(0.0)  # ok is not finished


def test_a_board_that_stays_busy_ends_the_job_within_the_stall_timeout(tmp_path, monkeypatch):
    """The busy board of issue 30: ``send`` returns within the stall timeout (twice: the job,
    then its abort), says it stalled and where to resume, and the board's beam is off."""
    import subprocess
    import sys
    import time

    g = tmp_path / "job.gcode"
    g.write_text("\n".join(LINES) + "\n")
    env = {**__import__("os").environ, "SFS_CAM_USB_EMULATOR": "time_scale=0.01&busy_at=5&busy_polls=100000000"}
    t = time.monotonic()
    r = subprocess.run([sys.executable, "-m", "sfs_cam", "send", str(g), "--port", "usb://lihuiyu", "--machine",
                        "lihuiyu-m2nano", "--yes", "--stall-timeout", "2"], capture_output=True, text=True,
                       env=env, timeout=60)
    took = time.monotonic() - t
    assert r.returncode != 0 and "has not confirmed a packet" in r.stderr and "--resume-line" in r.stderr, r.stderr
    assert took < 20, took
