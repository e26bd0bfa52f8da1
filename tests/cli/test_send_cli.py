"""``sfs-cam send`` and ``sfs-cam queue`` through the real entry point."""

import re
import subprocess
import sys

from tests.drivers.jobs import FAST, job


def run(*args, **kw):
    return subprocess.run([sys.executable, "-m", "sfs_cam", *args], capture_output=True, text=True, **kw)


def test_send_to_the_simulator(tmp_path):
    g = tmp_path / "job.gcode"
    g.write_text("\n".join(job(10)) + "\n")
    r = run("send", str(g), "--port", f"sim://?{FAST}", "--yes", "--frame")
    assert r.returncode == 0, r.stderr
    assert "done:" in r.stdout and "framed the parts with the laser off: X 0.0..290.0 Y 0.0..17.5" in r.stdout


def test_check_mode_parses_a_job_with_arcs_and_moves_nothing(tmp_path):
    """GRBL's check mode moves its parser after every block: an arc after a move is checked
    from where that move ended (a simulator that kept the old position gave error:33)."""
    g = tmp_path / "arcs.gcode"
    g.write_text("\n".join(job(3) + ["G0 X60 Y60", "G1 F600 S500", "G2 X80 Y60 I10 J0", "G3 X60 Y60 R10",
                                     "G2 X60 Y60 I5 J5", "G0 X0 Y0"]) + "\n")
    url = f"sim://?{FAST}"
    r = run("send", str(g), "--port", url, "--check")  # nothing moves: no --yes needed
    assert r.returncode == 0, r.stderr
    assert "check mode: nothing moves" in r.stdout and "done:" in r.stdout
    bad = tmp_path / "bad-arc.gcode"
    bad.write_text("G21 G90\nG0 X60 Y60\nG1 F600 S500\nG2 X80 Y60 I3 J0\n")  # the radius is 3, not 10
    r = run("send", str(bad), "--port", url, "--check")
    assert r.returncode != 0 and "error:33" in r.stderr
    r = run("send", str(g), "--port", url, "--check", "--frame")
    assert r.returncode != 0 and "--frame moves the machine" in r.stderr


def test_frame_is_the_parts_box_not_the_home_move(tmp_path):
    shifted = []
    for ln in job(3):  # every part moved by (15, 5); the job still ends with G0 X0 Y0
        if ln.startswith(("G0 X", "G1 X")) and ln != "G0 X0 Y0":
            w = ln.split()
            x, y = float(w[1][1:]) + 15, float(w[2][1:]) + 5
            ln = " ".join([w[0], f"X{x:.3f}", f"Y{y:.3f}", *w[3:]])
        shifted.append(ln)
    g = tmp_path / "job.gcode"
    g.write_text("\n".join(shifted) + "\n")
    r = run("send", str(g), "--port", f"sim://?{FAST}", "--yes", "--frame")
    assert r.returncode == 0, r.stderr
    assert "framed the parts with the laser off: X 15.0..95.0 Y 5.0..22.5" in r.stdout  # not from X 0


def test_send_takes_the_machine_from_the_sidecar(tmp_path):
    g = tmp_path / "sheet-01.gcode"
    g.write_text("\n".join(job(3)) + "\n")
    (tmp_path / "sheet-01.json").write_text('{"gcode": "sheet-01.gcode", "machine": "grbl-1.1-laser"}')
    r = run("send", str(g), "--port", f"sim://?{FAST}&max_s=1000", "--yes")
    assert "on grbl-1.1-laser" in r.stdout
    # grbl-1.1-laser scales power to its own $30: a controller with another $30 is refused
    from profiles import load_machine

    s = load_machine("grbl-1.1-laser").max_s
    r = run("send", str(g), "--port", f"sim://?{FAST}&max_s={s + 1}", "--yes")
    assert r.returncode == 1 and "$30=" in r.stderr


def test_send_needs_yes_off_a_terminal_and_refuses_bad_gcode(tmp_path):
    g = tmp_path / "job.gcode"
    g.write_text("\n".join(job(2)) + "\n")
    r = run("send", str(g), "--port", f"sim://?{FAST}", stdin=subprocess.DEVNULL)
    assert r.returncode == 1 and "--yes" in r.stderr
    bad = tmp_path / "bad.gcode"
    bad.write_text("G21\nG1 X1 Y1 F100 ~\n")
    r = run("send", str(bad), "--port", "sim://", "--yes")
    assert r.returncode == 1 and "bad.gcode" in r.stderr and "line 2" in r.stderr


def test_send_reports_a_fault(tmp_path):
    g = tmp_path / "job.gcode"
    g.write_text("\n".join(job(20)) + "\n")
    r = run("send", str(g), "--port", f"sim://?{FAST}&alarm_after=100", "--yes")
    assert r.returncode == 1 and "ALARM:1" in r.stderr and "Hard limit" in r.stderr


def test_queue_cli(tmp_path):
    g = tmp_path / "job.gcode"
    g.write_text("\n".join(job(5)) + "\n")
    db = str(tmp_path / "q.db")
    url = f"sim://?{FAST}"
    assert run("queue", "add", str(g), "--port", url, "--db", db).returncode == 0
    r = run("queue", "run", "--port", url, "--db", db)
    assert r.returncode == 0 and "done" in r.stdout
    log = (tmp_path / "sfs-cam.log").read_text()  # the worker's trail, next to the database
    assert "drivers.shop.worker" in log and "job 1 job.gcode: running" in log and "job 1 job.gcode: done" in log
    r = run("queue", "list", "--db", db)
    head, row = r.stdout.splitlines()[:2]
    assert head.split()[:3] == ["job", "state", "commands"] and row.split()[:3] == ["1", "done", "91/91"]
    shown = dict((ln.split(None, 1) + [""])[:2] for ln in run("queue", "show", "1", "--db", db).stdout.splitlines()
                 if ln and not ln.startswith(" "))
    assert re.fullmatch(r"\d{4}-\d\d-\d\d \d\d:\d\d:\d\d", shown["created"].strip())  # a date, not Unix seconds
    r = run("queue", "cancel", "1", "--db", db)
    assert r.returncode == 1 and "cannot" in r.stderr


def test_sim_on_a_pseudo_terminal(tmp_path):
    import re
    import signal

    proc = subprocess.Popen([sys.executable, "-m", "sfs_cam", "sim", "--time-scale", "0.0002"],
                            stdout=subprocess.PIPE, text=True)
    try:
        first = proc.stdout.readline()
        device = re.search(r"(/dev/\S+)", first).group(1)
        g = tmp_path / "job.gcode"
        g.write_text("\n".join(job(5)) + "\n")
        r = run("send", str(g), "--port", device, "--yes")
        assert r.returncode == 0, r.stderr
    finally:
        proc.send_signal(signal.SIGTERM)
        out, _ = proc.communicate(timeout=10)
    assert proc.returncode == 0 and "0 bytes dropped" in out


def test_queue_add_checks_the_job_against_the_bed_before_queueing(tmp_path):
    """A job that leaves its machine's bed is refused at 'queue add', not found at the laser
    hours later; a port that is not plugged in yet is fine, and said."""
    g = tmp_path / "sheet-01.gcode"
    g.write_text("\n".join(job(3)) + "\n")
    (tmp_path / "sheet-01.json").write_text('{"gcode": "sheet-01.gcode", "machine": "grbl-1.1-laser"}')
    db = str(tmp_path / "q.db")
    r = run("queue", "add", str(g), "--port", str(tmp_path / "ttyNOTYET"), "--db", db)
    assert r.returncode == 0 and "is not there now" in r.stdout
    from profiles import load_machine

    wide = load_machine("grbl-1.1-laser").bed_width + 10
    far = tmp_path / "far.gcode"
    far.write_text("\n".join(job(3) + [f"G0 X{wide:g} Y0 S0"]) + "\n")
    (tmp_path / "far.json").write_text('{"gcode": "far.gcode", "machine": "grbl-1.1-laser"}')
    r = run("queue", "add", str(far), "--port", "sim://", "--db", db)
    assert r.returncode == 1 and "leaves the" in r.stderr and "far.gcode" in r.stderr
    assert run("queue", "list", "--db", db).stdout.count("\n") == 2  # a header and the first job: only it is queued


def test_a_list_read_through_head_ends_quietly(tmp_path):
    """'sfs-cam queue show 1 | head -1': the pipe closes early; no BrokenPipeError traceback."""
    g = tmp_path / "job.gcode"
    g.write_text("\n".join(job(5)) + "\n")
    db = str(tmp_path / "q.db")
    assert run("queue", "add", str(g), "--port", "sim://", "--db", db).returncode == 0
    cmd = f"{sys.executable} -m sfs_cam queue show 1 --db {db} | head -1"
    r = subprocess.run(["bash", "-o", "pipefail", "-c", cmd], capture_output=True, text=True)
    assert "Traceback" not in r.stderr and "BrokenPipe" not in r.stderr
    assert r.stdout.count("\n") == 1
