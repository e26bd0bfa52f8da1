"""The job queue: survives restarts, kill -9 leaves jobs interrupted, one worker per port."""

import math
import os
import signal
import subprocess
import sys
import time

import pytest

from drivers.shop.queue import JobQueue, QueueError
from drivers.shop.worker import run_queue
from tests.drivers.jobs import FAST, Worker, eventually, job


def gcode(n=20):
    return "\n".join(job(n)) + "\n"


def test_jobs_survive_a_restart(tmp_path):
    db = tmp_path / "q.db"
    q = JobQueue(db)
    a = q.add(gcode(), "a.gcode", "sim://", lines=10)
    b = q.add(gcode(), "b.gcode", "sim://", lines=10)
    q.pause(b)
    q.close()
    q2 = JobQueue(db)
    assert [(r.id, r.state) for r in q2.list()] == [(a, "queued"), (b, "paused")]
    assert q2.gcode(a) == gcode()
    assert [e[1] for e in q2.events(b)] == ["queued", "paused"]
    q2.close()


def test_run_streams_in_order_and_only_once(tmp_path):
    q = JobQueue(tmp_path / "q.db")
    url = f"sim://?{FAST}"
    ids = [q.add(gcode(8), f"j{i}.gcode", url, lines=1) for i in range(3)]
    q.cancel(ids[1])
    assert run_queue(q, url) == 2
    assert [q.get(i).state for i in ids] == ["done", "cancelled", "done"]
    assert run_queue(q, url) == 0  # nothing runs twice
    with pytest.raises(QueueError):
        q.claim(ids[0])


def test_failure_is_recorded_and_retry_requeues(tmp_path):
    q = JobQueue(tmp_path / "q.db")
    url = f"sim://?{FAST}&error_line=60"
    j = q.add(gcode(20), "bad.gcode", url, lines=1)
    run_queue(q, url)
    rec = q.get(j)
    assert rec.state == "failed" and "error:20" in rec.message and rec.acked > 0
    q.retry(j)
    assert q.get(j).state == "queued" and q.get(j).acked == 0


def test_second_worker_refused(tmp_path):
    q = JobQueue(tmp_path / "q.db")
    with q.port_lock("sim://x"):
        other = JobQueue(tmp_path / "q.db")
        with pytest.raises(QueueError, match="another worker"):
            with other.port_lock("sim://x"):
                pass
        with other.port_lock("sim://y"):  # another port is fine
            pass


def test_kill_9_leaves_the_job_interrupted_with_progress(tmp_path):
    db = tmp_path / "q.db"
    url = "sim://?time_scale=0.05&baud=115200&status_mask=3"  # slow enough to kill mid-job
    q = JobQueue(db)
    j = q.add(gcode(60), "long.gcode", url, lines=1000)
    env = dict(os.environ, SFS_CAM_DATA=str(tmp_path))
    proc = subprocess.Popen([sys.executable, "-m", "sfs_cam", "queue", "run", "--port", url, "--db", str(db)],
                            env=env, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    try:
        eventually(lambda: q.get(j).state == "running" and q.get(j).acked > 50, what="the worker to be mid-job")
        os.kill(proc.pid, signal.SIGKILL)
        proc.wait(10)
    finally:
        if proc.poll() is None:
            proc.kill()
    assert q.get(j).state == "running"  # the record says what it was doing ...
    listed = subprocess.run([sys.executable, "-m", "sfs_cam", "queue", "list", "--db", str(db)],
                            capture_output=True, text=True, env=env)
    assert f"job {j} was left running" in listed.stdout  # ... and the next look shows it interrupted
    assert "interrupted" in listed.stdout.splitlines()[-1]
    rec = q.get(j)
    assert rec.state == "interrupted" and rec.acked > 50 and "resume from line" in rec.message
    q.resume(j)
    assert q.get(j).state == "queued"


def test_pause_holds_a_running_job_where_it_is_and_resume_goes_on(tmp_path):
    """Pausing a running job is a feed hold, not a stop: the machine rests with the beam
    off, nothing else starts, and resume (``~``) goes on from the very point it stopped,
    with no reset and nothing cut twice."""
    from drivers.grbl.sim.controller import SimConfig
    from drivers.grbl.sim.pty import PtySim
    from tests.drivers.jobs import lit_segments

    pty = PtySim(SimConfig(time_scale=0.02, baud=1000000, status_mask=3))
    db = tmp_path / "q.db"
    q = JobQueue(db)
    j = q.add(gcode(40), "p.gcode", pty.device, lines=700)
    other = q.add(gcode(2), "next.gcode", pty.device, lines=40)
    worker = Worker(lambda: run_queue(JobQueue(db), pty.device))
    try:
        sim = pty.sim
        eventually(lambda: q.get(j).state == "running" and q.get(j).acked > 30, what="the job to be running")
        q.pause(j)
        assert q.get(j).state == "held"
        eventually(lambda: sim.state == "Hold:0", what="the machine at rest in the feed hold")
        cut, at = len(sim.laser), sim.position()
        time.sleep(0.6)
        assert len(sim.laser) == cut and sim.position() == at and not sim.laser_on  # resting, beam off
        assert q.get(other).state == "queued"  # nothing else starts while it is held
        q.resume(j)
        assert q.get(j).state == "running"
        assert worker.join() == 2
        assert q.get(j).state == "done" and q.get(other).state == "done"
        assert sim.resets == []  # resumed, never reset
        want = sum(math.dist(a, b) for n in (40, 2) for a, b in lit_segments(job(n)))
        assert sum(math.dist(s.start, s.end) for s in sim.laser) == pytest.approx(want)  # nothing cut twice
    finally:
        pty.close()


def test_after_kill_9_the_resume_starts_where_the_controller_stopped(tmp_path):
    """The worker dies mid-job; the controller runs on through its buffer and rests. The
    next worker asks it where it is and resumes after what it finished: nothing finished is
    cut again but the one contour that was cut short."""
    from drivers.grbl.sim.controller import SimConfig
    from drivers.grbl.sim.pty import PtySim
    from tests.drivers.jobs import lit_segments, seg_key

    pty = PtySim(SimConfig(time_scale=0.05, baud=115200, status_mask=3))
    db = tmp_path / "q.db"
    q = JobQueue(db)
    lines = job(30)
    j = q.add("\n".join(lines) + "\n", "k.gcode", pty.device, lines=len(lines))
    proc = subprocess.Popen([sys.executable, "-m", "sfs_cam", "queue", "run", "--port", pty.device, "--db", str(db)],
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    try:
        eventually(lambda: q.get(j).state == "running" and q.get(j).acked > 150, what="the worker to be mid-job")
        os.kill(proc.pid, signal.SIGKILL)
        proc.wait(10)
        sim = pty.sim
        eventually(lambda: sim.state == "Idle" and not sim.planner, what="the controller to finish its buffer")
        first = list(sim.laser)
        assert q.recover() == [j]
        q.resume(j)
        events = []
        assert run_queue(q, pty.device, once=True, on_event=events.append) == 1
        assert q.get(j).state == "done", q.get(j).message
        assert any("the controller finished line" in e for e in events)
        second = sim.laser[len(first):]
        seg_contour = lit_segments(lines)
        again = [s for s in second if seg_key(s) in {seg_key(f) for f in first}]
        assert len({seg_contour[seg_key(s)] for s in again}) <= 1  # at most the contour cut short
        assert set(seg_contour) <= {seg_key(s) for s in first + second}  # and everything is cut
    finally:
        if proc.poll() is None:
            proc.kill()
        pty.close()


def test_one_device_one_worker_whatever_its_name(tmp_path):
    """A symlink to the device (as /dev/serial/by-id/... is) is the same device: its lock is
    refused, and so is opening the device itself while another program has it open."""
    from drivers.grbl.connection import open_port
    from drivers.grbl.sim.pty import PtySim
    from sfs_base.errors import ConnectionFailed

    pty = PtySim()
    link = tmp_path / "by-id-laser"
    link.symlink_to(pty.device)
    try:
        q = JobQueue(tmp_path / "q.db")
        with q.port_lock(pty.device):
            with pytest.raises(QueueError, match="another worker"):
                with JobQueue(tmp_path / "other.db").port_lock(str(link)):
                    pass
        port = open_port(pty.device)
        try:
            with pytest.raises(ConnectionFailed, match="another program"):
                open_port(str(link))
        finally:
            port.close()
    finally:
        pty.close()


def test_the_database_is_the_owners_only(tmp_path):
    q = JobQueue(tmp_path / "new" / "q.db")
    q.add(gcode(2), "a.gcode", "sim://")
    assert (tmp_path / "new" / "q.db").stat().st_mode & 0o077 == 0
    assert (tmp_path / "new").stat().st_mode & 0o077 == 0


def test_waiting_jobs_can_be_reordered(tmp_path):
    q = JobQueue(tmp_path / "q.db")
    a, b, c = (q.add(gcode(2), f"{n}.gcode", "sim://x") for n in "abc")
    other = q.add(gcode(2), "o.gcode", "sim://y")
    q.down(a)
    assert q.next_for("sim://x").id == b and [r.id for r in q.list() if r.port == "sim://x"] == [b, a, c]
    q.up(c)
    assert [r.id for r in q.list() if r.port == "sim://x"] == [b, c, a]
    q.up(b)  # already first: nothing moves
    assert q.next_for("sim://x").id == b and q.next_for("sim://y").id == other
    assert [e[1] for e in q.events(a)] == ["queued", "moved"]
    q.claim(b)
    with pytest.raises(QueueError, match="only a waiting job moves"):
        q.down(b)
    q.close()


def test_a_queue_from_before_reordering_keeps_its_order(tmp_path):
    import sqlite3

    db = tmp_path / "old.db"
    con = sqlite3.connect(db)
    con.executescript("""
        CREATE TABLE blobs (hash TEXT PRIMARY KEY, gcode TEXT NOT NULL);
        CREATE TABLE jobs (id INTEGER PRIMARY KEY AUTOINCREMENT, name TEXT NOT NULL, hash TEXT NOT NULL,
            port TEXT NOT NULL, machine TEXT NOT NULL, profile TEXT NOT NULL, state TEXT NOT NULL,
            lines INTEGER NOT NULL DEFAULT 0, acked INTEGER NOT NULL DEFAULT 0, resume_line INTEGER NOT NULL DEFAULT 1,
            resume_contour INTEGER, message TEXT NOT NULL DEFAULT '', worker_pid INTEGER,
            created REAL NOT NULL, updated REAL NOT NULL);
        CREATE TABLE events (id INTEGER PRIMARY KEY AUTOINCREMENT, job INTEGER NOT NULL, time REAL NOT NULL,
            kind TEXT NOT NULL, detail TEXT NOT NULL DEFAULT '');
        INSERT INTO blobs VALUES ('h', 'G0 X1');
        INSERT INTO jobs (name, hash, port, machine, profile, state, created, updated)
            VALUES ('first', 'h', 'p', '', '', 'queued', 0, 0), ('second', 'h', 'p', '', '', 'queued', 0, 0);
    """)
    con.close()
    q = JobQueue(db)
    assert [r.name for r in q.list()] == ["first", "second"] and q.next_for("p").name == "first"
    new = q.add("G0 X2\n", "third", "p")
    q.up(new)
    assert [r.name for r in q.list()] == ["first", "third", "second"]
    q.close()
