"""The USB laser through the real entry point: ports, send (with the panel asked on a
terminal), run's checks and the whole pipeline onto the emulated K40 (below pyusb)."""

import json
import os
import pty
import subprocess
import sys
import time

import pytest

from tests.drivers.jobs import job


def run(*args, emulator="time_scale=0.0001", **kw):
    env = {**os.environ, "SFS_CAM_USB_EMULATOR": emulator}
    return subprocess.run([sys.executable, "-m", "sfs_cam", *args], capture_output=True, text=True, env=env, **kw)


def test_ports_lists_the_usb_lasers():
    r = run("ports", emulator="devices=2&serials=K40A")
    assert r.returncode == 0, r.stderr
    assert "usb://lihuiyu?index=0        1a86:5512  Lihuiyu M2-Nano (CH341), bus 1 address 2, serial K40A" in r.stdout
    assert "usb://lihuiyu?index=1" in r.stdout
    assert "no USB lasers" in run("ports", emulator="devices=0").stdout


def test_send_streams_to_the_board(tmp_path):
    g = tmp_path / "job.gcode"
    g.write_text("\n".join(job(10)) + "\n")
    r = run("send", str(g), "--port", "usb://lihuiyu", "--machine", "lihuiyu-m2nano", "--yes", "--frame")
    assert r.returncode == 0, r.stderr
    assert "set the laser's panel to 80 % for outline" in r.stdout
    assert "framed the parts with the laser off" in r.stdout and "done:" in r.stdout
    assert "controller Lihuiyu M2-Nano on usb://lihuiyu" in r.stdout
    r = run("send", str(g), "--port", "usb://lihuiyu", "--yes")  # no machine: nothing to place the job with
    assert r.returncode == 1 and "pass --machine" in r.stderr and len(r.stderr.strip().splitlines()) == 1
    r = run("send", str(g), "--port", "usb://lihuiyu", "--machine", "lihuiyu-m2nano", "--yes", emulator="devices=0")
    assert r.returncode == 1 and "no Lihuiyu laser (USB 1a86:5512) found" in r.stderr


def _two_powers(tmp_path):
    lines = job(6)
    g = tmp_path / "two.gcode"
    g.write_text("\n".join(lines[:30] + [ln.replace("S800", "S150") for ln in lines[30:]]) + "\n")
    return g


def test_a_second_panel_power_is_refused_unattended(tmp_path):
    r = run("send", str(_two_powers(tmp_path)), "--port", "usb://lihuiyu", "--machine", "lihuiyu-m2nano", "--yes")
    assert r.returncode == 1
    assert "the job needs the panel at 80 % for outline; then 15 % for outline" in r.stderr


def test_the_operator_is_asked_at_each_panel_power(tmp_path):
    """On a terminal the job stops with the beam off where the power changes, and goes on
    when the operator says so."""
    master, slave = pty.openpty()
    env = {**os.environ, "SFS_CAM_USB_EMULATOR": "time_scale=0.0001"}
    p = subprocess.Popen([sys.executable, "-m", "sfs_cam", "send", str(_two_powers(tmp_path)), "--port",
                          "usb://lihuiyu", "--machine", "lihuiyu-m2nano"], stdin=slave, stdout=slave, stderr=slave,
                         env=env, close_fds=True)
    os.close(slave)
    seen = b""

    def until(text, timeout=60.0):
        nonlocal seen
        end = time.monotonic() + timeout
        while text.encode() not in seen:
            assert time.monotonic() < end, seen.decode(errors="replace")[-2000:]
            try:
                seen += os.read(master, 4096)
            except OSError:
                break
        assert text.encode() in seen, seen.decode(errors="replace")[-2000:]

    until("send to usb://lihuiyu? [y/N]")
    os.write(master, b"y\n")
    until("the beam is off: set the panel to 15 % for outline")
    until("continue? [y/N]")
    os.write(master, b"y\n")
    until("done:")
    assert p.wait(30) == 0
    os.close(master)


def test_run_refuses_a_material_needing_panel_changes_before_any_work(tmp_path):
    t0 = time.monotonic()
    r = run("run", "--profile", "cardstock-0.3", "--machine", "lihuiyu-m2nano", "--sheet", "300x200", "-o",
            str(tmp_path / "out"))
    assert r.returncode == 1 and time.monotonic() - t0 < 20
    assert ("lihuiyu-m2nano has no power control and cardstock-0.3 needs 15 % (engrave), then 60 % (perforate, cut)"
            in r.stderr)
    assert not (tmp_path / "out").exists()


@pytest.fixture(scope="module")
def k40_run(tmp_path_factory):
    """The whole pipeline onto the emulated M2-Nano over usb:// (the issue's own command), in
    this process so that the board's record can be read: one record per sheet, split where
    the board homed for it."""
    from drivers.lihuiyu.usb import usb_backend
    from sfs_cam.cli import main

    out = tmp_path_factory.mktemp("k40") / "card"
    with pytest.MonkeyPatch.context() as mp:
        mp.setenv("SFS_CAM_USB_EMULATOR", "time_scale=0.0001&serials=k40-run")
        assert main(["run", "--example", "bridge", "--size", "300", "--profile", "cardstock-0.3-k40", "--port",
                     "usb://lihuiyu", "--yes", "--time", "1", "--quiet", "-o", str(out)]) == 0
        board = usb_backend().boards[0]
    board.run_out()
    return out, board


@pytest.mark.slow
def test_run_cuts_the_bridge_on_the_k40(k40_run):
    out, board = k40_run
    res = json.loads((out / "stream" / "result.json").read_text())
    assert res["port"] == "usb://lihuiyu" and all(sh["ok"] for sh in res["sheets"])
    assert len(res["sheets"]) == len(list((out / "nest").glob("sheet-*.gcode"))) == board.homed


@pytest.mark.slow
def test_every_written_sheet_cuts_as_its_toolpath(k40_run):
    """Each sheet's stretch of the board's record is its G-code's lit moves within one step,
    every packet's CRC good, no byte the board does not know."""
    from drivers.gcode_lines import read_program, split_program
    from drivers.lihuiyu.codes import STEP_MM
    from drivers.lihuiyu.encode import encode_job
    from tests.drivers.jobs import record_against_job

    out, board = k40_run
    sheets = sorted((out / "nest").glob("sheet-*.gcode"))
    bounds = board.homes + [len(board.laser)]
    packets = 0
    for k, sheet in enumerate(sheets):
        lines = split_program(sheet.read_text())
        stray, missed = record_against_job(lines, board.laser[bounds[k]:bounds[k + 1]])
        assert stray <= STEP_MM and missed <= STEP_MM, (sheet.name, stray, missed)
        packets += encode_job(read_program(lines, 79, 512), lines, 200.0, 1000, 6000.0).packets
    assert board.accepted == packets and board.crc_errors == 0 and board.decoder.unknown == 0
    # mutation: the first sheet's record against the second sheet's G-code does not match
    if len(sheets) > 1:
        assert max(record_against_job(split_program(sheets[1].read_text()), board.laser[bounds[0]:bounds[1]])) > 1.0
