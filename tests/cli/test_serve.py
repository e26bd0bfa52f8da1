"""``sfs-cam serve``'s API over real HTTP: uploads checked before they are stored, jobs run by
the server's own workers, STOP, confirmations, the token."""

import time

import httpx
import pytest

from tests.cli.console_server import ConsoleServer
from tests.drivers.jobs import eventually, job

SLOW = "sim://?time_scale=0.3&baud=2000000&status_mask=3"
FAST = "sim://?time_scale=0.001&baud=2000000&status_mask=3"


@pytest.fixture
def server(tmp_path):
    s = ConsoleServer(tmp_path / "q.db", {"a": SLOW, "b": FAST})
    yield s
    s.close()


def gcode(n=10):
    return ("\n".join(job(n)) + "\n").encode()


def upload(s, laser, files, **kw):
    return httpx.post(f"{s.base}/api/jobs", data={"laser": laser, "start": "1"}, files=[("files", f) for f in files],
                      headers=s.headers(), timeout=30, **kw)


def state(s):
    return httpx.get(f"{s.base}/api/state", headers=s.headers(), timeout=10).json()


def job_state(s, jid):
    return httpx.get(f"{s.base}/api/jobs/{jid}", headers=s.headers(), timeout=10).json()["job"]


def test_an_uploaded_job_runs_to_the_end(server):
    r = upload(server, "b", [("../../etc/sheet-01.gcode", gcode(), "text/plain")])
    assert r.status_code == 200, r.text
    (jid,) = r.json()["added"]
    eventually(lambda: job_state(server, jid)["state"] == "done", what="the job done")
    j = job_state(server, jid)
    assert j["name"] == "sheet-01.gcode" and j["acked"] == j["lines"]  # the name only, no path
    assert len(server.lasers["b"].sim.sim.laser) > 0
    assert [h["id"] for h in state(server)["history"]] == [jid]


def test_an_uploaded_job_waits_for_start(server):
    """From the console, a sheet does not start cutting the moment it is uploaded: it waits
    (paused) until the operator, having placed the sheet, starts it."""
    r = httpx.post(f"{server.base}/api/jobs", data={"laser": "b"}, files=[("files", ("w.gcode", gcode(), "text/plain"))],
                   headers=server.headers(), timeout=30)
    (jid,) = r.json()["added"]
    time.sleep(1.0)
    j = job_state(server, jid)
    assert j["state"] == "paused" and j["message"].startswith("waiting for Start")
    assert server.lasers["b"].sim.sim.laser == [] and server.lasers["b"].sim.sim.lines_received == 0
    assert server.post(f"/api/jobs/{jid}/resume").json()["state"] == "queued"
    eventually(lambda: job_state(server, jid)["state"] == "done", what="the started job done")


def test_uploads_are_checked_before_they_are_stored(server):
    r = upload(server, "b", [("drawing.gcode", b"<svg xmlns='http://www.w3.org/2000/svg'></svg>\n", "text/plain")])
    assert r.status_code == 400 and "not G-code: it looks like SVG" in r.json()["error"]
    far = b"G21 G90\nM4 S0\nG0 X900 Y10\n"
    r = upload(server, "b", [("far.gcode", far, "text/plain")])
    assert r.status_code == 400 and "leaves the 600 x 400 mm bed" in r.json()["error"]
    side = b'{"gcode": "sheet-01.gcode", "machine": "grblhal-fibre"}'
    r = upload(server, "b", [("sheet-01.gcode", gcode(), "text/plain"), ("sheet-01.json", side, "application/json")])
    assert r.status_code == 400 and "sheet-01.gcode was made for grblhal-fibre; laser b is grbl-1.1-laser" in \
        r.json()["error"]
    r = upload(server, "b", [("notes.txt", b"hello", "text/plain")])
    assert r.status_code == 400 and "notes.txt: not a job file" in r.json()["error"]
    r = upload(server, "b", [("sheet-01.json", side, "application/json")])
    assert r.status_code == 400 and "no G-code among the files" in r.json()["error"]
    r = upload(server, "b", [("empty.gcode", b"; nothing here\n", "text/plain")])
    assert r.status_code == 400 and "empty.gcode: no commands" in r.json()["error"]
    r = upload(server, "b", [("a.gcode", gcode(), "text/plain"), ("a.gcode", gcode(3), "text/plain")])
    assert r.status_code == 400 and "a.gcode is given twice" in r.json()["error"]
    r = upload(server, "b", [("accent.gcode", "G0 X1 ; côté\n".encode(), "text/plain")])
    assert r.status_code == 400 and "'ô'" in r.json()["error"]  # named as written, not as 'Ã´'
    r = upload(server, "b", [("inch.gcode", b"G20 G90\nM4 S0\nG1 X50 Y10 S100 F1000\n", "text/plain")])
    assert r.status_code == 400 and "leaves the 600 x 400 mm bed" in r.json()["error"]  # 50 inches
    r = upload(server, "z", [("a.gcode", gcode(), "text/plain")])
    assert r.status_code == 404 and "no laser named 'z'" in r.json()["error"]
    assert state(server)["queue"] == [] and state(server)["history"] == []  # nothing stored


def test_stop_interrupts_the_job_with_its_resume_line(server):
    sim = server.lasers["a"].sim.sim
    (jid,) = upload(server, "a", [("long.gcode", gcode(60), "text/plain")]).json()["added"]
    eventually(lambda: len(sim.laser) > 5, what="the laser cutting")
    live = next(m for m in state(server)["machines"] if m["name"] == "a")
    assert live["job"] == jid and 0 < live["executing"] <= live["acked"] < live["total"]  # run, not only sent
    assert live["contours"] == 60 and 0 <= live["contour"] < 60
    # the page's motion buttons are refused while the job runs
    r = server.post("/api/machines/a/jog", {"confirm": True, "dx": 5}, timeout=10)
    assert r.status_code == 409 and "running a job" in r.json()["error"]
    r = server.post("/api/machines/a/stop", timeout=10)
    assert r.status_code == 200
    eventually(lambda: job_state(server, jid)["state"] == "interrupted", what="the job interrupted")
    j = job_state(server, jid)
    assert j["message"].count("stopped by the operator") == 1 and "(STOP)" in j["message"] and f"resume from line {j['resume_line']}" in j["message"]
    n = len(sim.laser)
    time.sleep(0.5)
    assert len(sim.laser) == n and not sim.laser_on  # the beam stopped, and stays off
    assert j["resume_line"] > 1


def test_motion_needs_confirmation(server):
    r = server.post("/api/machines/b/jog", {"dx": 5}, timeout=10)
    assert r.status_code == 428 and "needs confirm: true" in r.json()["error"]
    r = server.post("/api/machines/b/jog", {"dx": 5, "dy": 2, "feed": 3000, "confirm": True}, timeout=10)
    assert r.status_code == 200, r.text
    eventually(lambda: server.lasers["b"].sim.sim.position() == pytest.approx((5.0, 2.0)), what="the jog")
    r = server.post("/api/machines/b/jog", {"dx": -50, "confirm": True}, timeout=10)
    assert r.status_code == 409 and "off the 600 x 400 mm bed" in r.json()["error"]
    r = server.post("/api/machines/b/console", {"line": "?"}, timeout=10)
    assert r.status_code == 200 and "state: Idle" in r.json()["result"]
    r = server.post("/api/machines/b/console", {"line": "G0 X20"}, timeout=10)
    assert r.status_code == 428 and "moves to X20.00 Y2.00 (machine)" in r.json()["error"]
    r = server.post("/api/machines/b/console", {"line": "G0 X20", "confirm": True}, timeout=10)
    assert r.status_code == 200, r.text
    eventually(lambda: server.lasers["b"].sim.sim.position() == pytest.approx((20.0, 2.0)), what="the move")


def test_frame_traces_the_parts_box_with_the_laser_off(server):
    sim = server.lasers["a"].sim.sim
    (long,) = upload(server, "a", [("long.gcode", gcode(60), "text/plain")]).json()["added"]
    eventually(lambda: len(sim.laser) > 0, what="the long job cutting")
    (jid,) = upload(server, "a", [("next.gcode", gcode(3), "text/plain")]).json()["added"]
    server.post("/api/machines/a/stop", timeout=10)
    eventually(lambda: job_state(server, long)["state"] == "interrupted", what="the long job stopped")
    server.post(f"/api/jobs/{jid}/pause", timeout=10)
    eventually(lambda: not server.lasers["a"].running, what="the worker idle")
    cut = len(sim.laser)
    r = server.post("/api/machines/a/frame", {"job": jid, "confirm": True}, timeout=60)
    assert r.status_code == 200 and r.json()["result"] == "framed X 0.0..80.0 Y 0.0..17.5 mm with the laser off"
    eventually(lambda: sim.position() == pytest.approx((0.0, 0.0)) and sim.state == "Idle", what="the frame done")
    assert len(sim.laser) == cut  # nothing fired


def test_waiting_jobs_are_reordered_from_the_api(server):
    sim = server.lasers["a"].sim.sim
    (long,) = upload(server, "a", [("long.gcode", gcode(60), "text/plain")]).json()["added"]
    eventually(lambda: len(sim.laser) > 0, what="the long job cutting")
    x, y = (upload(server, "a", [(f"{n}.gcode", gcode(2), "text/plain")]).json()["added"][0] for n in "xy")
    assert [j["id"] for j in state(server)["queue"]] == [long, x, y]
    assert server.post(f"/api/jobs/{y}/up", timeout=10).status_code == 200
    assert [j["id"] for j in state(server)["queue"]] == [long, y, x]
    r = server.post(f"/api/jobs/{long}/down", timeout=10)
    assert r.status_code == 409 and "only a waiting job moves" in r.json()["error"]
    server.post("/api/machines/a/stop", timeout=10)
    eventually(lambda: job_state(server, long)["state"] == "interrupted", what="the long job stopped")
    time.sleep(1.0)
    assert job_state(server, y)["state"] == "queued"  # STOP holds the queue ...
    assert server.post("/api/machines/a/release").status_code == 200  # ... until the operator releases it
    eventually(lambda: job_state(server, x)["state"] == "done", what="the rest run in the new order")
    assert job_state(server, y)["updated"] < job_state(server, x)["updated"]


def test_a_usb_laser_in_the_console(tmp_path, monkeypatch):
    """The M2-Nano as one of the console's lasers: its jobs run through the emulated board,
    STOP aborts it with the beam off, and console commands are refused by name."""
    from drivers.lihuiyu.codes import STEP_MM
    from drivers.lihuiyu.usb import usb_backend
    from tests.drivers.jobs import record_against_job

    monkeypatch.setenv("SFS_CAM_USB_EMULATOR", "time_scale=0.05&serials=console-k40")
    s = ConsoleServer(tmp_path / "q.db", {"k": ("usb://lihuiyu", "lihuiyu-m2nano")})
    try:
        eventually(lambda: state(s)["machines"][0]["state"] == "Idle", what="the board polled")
        (jid,) = upload(s, "k", [("card.gcode", gcode(4), "text/plain")]).json()["added"]
        eventually(lambda: job_state(s, jid)["state"] == "done", what="the card job done")
        board = usb_backend().boards[0]
        board.run_out()
        assert max(record_against_job(job(4), board.laser)) <= STEP_MM and board.crc_errors == 0
        r = s.post("/api/machines/k/jog", {"dx": 5, "confirm": True}, timeout=10)
        assert r.status_code == 409 and "no console commands" in r.json()["error"]
        (long,) = upload(s, "k", [("long.gcode", gcode(60), "text/plain")]).json()["added"]
        eventually(lambda: job_state(s, long)["acked"] > 0, what="the long job under way")
        s.post("/api/machines/k/stop", timeout=10)
        eventually(lambda: job_state(s, long)["state"] == "interrupted", what="the long job stopped")
        assert "board stopped, beam off confirmed" in job_state(s, long)["message"]
        assert not board.decoder.beam and not board.decoder.cutting
    finally:
        s.close()


def test_serve_prints_its_token_and_ctrl_c_stops_it_with_a_stream_open(tmp_path):
    """``sfs-cam serve`` always has a token and prints the address that carries it; Ctrl-C
    stops it at once even while a page follows the event stream."""
    import os
    import re
    import signal
    import socket
    import subprocess
    import sys

    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    env = {**os.environ, "SFS_CAM_DATA": str(tmp_path)}
    p = subprocess.Popen([sys.executable, "-m", "sfs_cam", "serve", "--port", str(port), "--machine", f"a={FAST}"],
                         stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env)
    try:
        first = p.stdout.readline()
        m = re.search(r"http://127\.0\.0\.1:\d+/\?token=(\S+)", first)
        assert m, first
        token = m.group(1)
        base = f"http://127.0.0.1:{port}"
        def up():
            try:
                return httpx.get(f"{base}/api/state", headers={"X-SFS-Token": token}).status_code == 200
            except httpx.ConnectError:
                return False

        eventually(up, what="the server up")
        assert httpx.get(f"{base}/api/state").status_code == 401
        # an upload is checked in a worker process, which imports the entry module again
        r = httpx.post(f"{base}/api/jobs", data={"laser": "a"}, files=[("files", ("w.gcode", gcode(), "text/plain"))],
                       headers={"X-SFS-Token": token}, timeout=60)
        assert r.status_code == 200 and len(r.json()["added"]) == 1, r.text
        with httpx.stream("GET", f"{base}/api/events?token={token}", timeout=10) as r:
            assert next(r.iter_lines()).startswith("data: ")
            t = time.monotonic()
            p.send_signal(signal.SIGINT)
            assert p.wait(10) in (0, 130)  # stopped (130: the conventional exit status of Ctrl-C)
            assert time.monotonic() - t < 2.0  # the streams end at once (uvicorn alone would wait 3 s for them)
    finally:
        if p.poll() is None:
            p.kill()
