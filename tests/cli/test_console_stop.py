"""STOP from the shop console: answered at once in every state (a job, a frame, a homing
cycle, an idle laser, six at a time), the motion stopped, the queue held until the operator
releases it; a pause is a feed hold that resumes in place; every console line that moves or
fires is checked as GRBL would run it; a job's drawing is computed once."""

import threading
import time

import pytest

from tests.cli.console_server import ConsoleServer
from tests.drivers.jobs import eventually, job

SLOW = "sim://?time_scale=0.3&baud=2000000&status_mask=3"
FAST = "sim://?time_scale=0.001&baud=2000000&status_mask=3"


def upload(s, laser, name, n):
    import httpx

    r = httpx.post(f"{s.base}/api/jobs", data={"laser": laser, "start": "1"}, headers=s.headers(), timeout=60,
                   files=[("files", (name, ("\n".join(job(n)) + "\n").encode(), "text/plain"))])
    assert r.status_code == 200, r.text
    return r.json()["added"][0]


def job_state(s, jid):
    return s.get(f"/api/jobs/{jid}").json()["job"]["state"]


def card(s, name):
    return next(m for m in s.get("/api/state").json()["machines"] if m["name"] == name)


def timed_stop(s, name):
    t = time.monotonic()
    r = s.post(f"/api/machines/{name}/stop")
    assert r.status_code == 200, r.text
    return time.monotonic() - t, r.json()["result"]


@pytest.fixture
def console(tmp_path):
    s = ConsoleServer(tmp_path / "q.db", {"a": SLOW, "h": "sim://?homing=1&home_time=20&time_scale=1&status_mask=3"})
    yield s
    s.close()


def test_stop_holds_the_queue_until_released(console):
    sim = console.lasers["a"].sim.sim
    first = upload(console, "a", "first.gcode", 60)
    second = upload(console, "a", "second.gcode", 3)
    eventually(lambda: len(sim.laser) > 3, what="the first job cutting")
    took, said = timed_stop(console, "a")
    assert took < 1.0 and "queue of a is held" in said
    eventually(lambda: job_state(console, first) == "interrupted", what="the first job stopped")
    time.sleep(1.5)
    assert job_state(console, second) == "queued" and not sim.laser_on  # nothing started after STOP
    c = card(console, "a")
    assert c["held"].startswith("STOP at") and "job 1 first.gcode: interrupted" in c["notice"]
    assert "laser off confirmed" in c["notice"]
    console.post("/api/machines/a/dismiss", {"notice": c["notice_id"]})
    assert card(console, "a")["notice"] == ""  # until dismissed
    assert console.post("/api/machines/a/release").json()["result"] == "the queue of a is released"
    eventually(lambda: job_state(console, second) == "done", what="the second job, once released")


def test_stop_during_a_frame_is_answered_at_once_and_stops_the_motion(console):
    sim = console.lasers["a"].sim.sim
    timed_stop(console, "a")  # the queue held: the job waits to be framed
    eventually(lambda: "laser off confirmed" in card(console, "a")["notice"], what="the first stop done")
    jid = upload(console, "a", "frame-me.gcode", 60)
    time.sleep(0.5)
    assert job_state(console, jid) == "queued"
    result = {}
    t = threading.Thread(target=lambda: result.update(r=console.post("/api/machines/a/frame",
                                                                    {"job": jid, "confirm": True}, timeout=60)))
    t.start()
    eventually(lambda: sim.state == "Run", what="the frame moving")
    eventually(lambda: card(console, "a")["state"] == "Run", what="the card live during the frame")
    took, _ = timed_stop(console, "a")
    assert took < 1.0
    t.join(10)
    assert result["r"].status_code == 409 and "interrupted by STOP" in result["r"].json()["error"]
    eventually(lambda: sim.state == "Idle" and "laser off confirmed" in card(console, "a")["notice"],
               what="the stop's report on the card")
    at = sim.position()
    time.sleep(0.5)
    assert sim.position() == at and at != (0.0, 0.0) and sim.laser == []  # stopped part way, nothing fired


def test_stop_during_homing_aborts_it(console):
    sim = console.lasers["h"].sim.sim
    eventually(lambda: card(console, "h")["state"] == "Alarm", what="the laser in Alarm until homed")
    result = {}
    t = threading.Thread(target=lambda: result.update(r=console.post("/api/machines/h/home", {"confirm": True},
                                                                    timeout=60)))
    t.start()
    eventually(lambda: sim.state == "Home", what="the homing cycle")
    took, _ = timed_stop(console, "h")
    assert took < 1.0
    eventually(lambda: sim.state == "Alarm" and sim.alarm == 6, timeout=2.0, what="the homing aborted by the reset")
    t.join(10)
    assert result["r"].status_code == 409
    eventually(lambda: "ALARM:6" in card(console, "h")["notice"], what="the stop's report")


def test_six_stops_at_once_on_an_idle_laser_are_all_answered(console):
    out = []
    threads = [threading.Thread(target=lambda: out.append(timed_stop(console, "a"))) for _ in range(6)]
    for t in threads:
        t.start()
    for t in threads:
        t.join(10)
    assert len(out) == 6 and all(took < 1.0 for took, _ in out)
    eventually(lambda: "laser off confirmed" in card(console, "a")["notice"], what="the stop done")


def test_pause_is_a_feed_hold_that_resumes_in_place(console):
    sim = console.lasers["a"].sim.sim
    jid = upload(console, "a", "long.gcode", 60)
    later = upload(console, "a", "later.gcode", 2)
    eventually(lambda: len(sim.laser) > 3, what="the job cutting")
    assert console.post(f"/api/jobs/{jid}/pause").json()["state"] == "held"
    eventually(lambda: sim.state == "Hold:0", what="the machine resting in the hold")
    cut = len(sim.laser)
    time.sleep(1.0)
    assert len(sim.laser) == cut and not sim.laser_on and job_state(console, later) == "queued"
    assert card(console, "a")["job"] == jid  # the job is still the laser's: nothing else can start
    assert console.post(f"/api/jobs/{jid}/resume").json()["state"] == "running"
    eventually(lambda: len(sim.laser) > cut, what="cutting again from where it stopped")
    assert sim.resets == []  # a hold, not a reset


def test_console_lines_are_checked_as_grbl_runs_them(tmp_path):
    s = ConsoleServer(tmp_path / "q.db", {"b": FAST})
    try:
        sim = s.lasers["b"].sim.sim
        assert s.post("/api/machines/b/console", {"line": "G0 X10 Y10", "confirm": True}).status_code == 200
        eventually(lambda: sim.position() == (10.0, 10.0), what="the move")
        r = s.post("/api/machines/b/console", {"line": "G28"})
        assert r.status_code == 428 and "stored position" in r.json()["error"] and r.json()["confirm"]
        r = s.post("/api/machines/b/console", {"line": "G2 X100 Y100 I-150 J0"})
        assert r.status_code == 409 and "off the 600 x 400 mm bed" in r.json()["error"]
        assert s.post("/api/machines/b/console", {"line": "$32=0"}).status_code == 428
        assert s.post("/api/machines/b/console", {"line": "$32=0", "confirm": True}).status_code == 200
        r = s.post("/api/machines/b/console", {"line": "M3 S1000", "confirm": True})
        assert r.status_code == 409 and "laser mode is off" in r.json()["error"]
        assert sim.modal.laser == 5  # never sent
        r = s.post("/api/machines/b/console", {"line": "G20 G0 X30"})
        assert r.status_code == 409 and "X762.000" in r.json()["error"]
        assert s.post("/api/machines/b/console", {"line": "~"}).status_code == 428
        assert sim.position() == (10.0, 10.0) and sim.laser == []
    finally:
        s.close()


def test_a_jobs_drawing_is_computed_once_at_upload(tmp_path, monkeypatch):
    import sfs_cam.job_details as details

    s = ConsoleServer(tmp_path / "q.db", {"b": FAST})
    try:
        jid = upload(s, "b", "once.gcode", 5)

        def never(*a, **k):
            raise AssertionError("recomputed")

        monkeypatch.setattr(details, "job_details", never)
        for _ in range(3):
            d = s.get(f"/api/jobs/{jid}").json()
            assert len(d["path"]) > 5 and d["cut_box"] == [[0.0, 0.0], [140.0, 17.5]]
    finally:
        s.close()
