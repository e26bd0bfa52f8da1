"""A job is read once: from the file (or the upload) to the first line on the wire, the
G-code is executed by the program model once per command, and every check, the drawing and
the estimate use what that reading found (issue 29)."""

import cProfile
import pstats

from drivers.gcode_lines import read_program
from drivers.gcode_state import execute_block
from sfs_cam.cli import main
from sfs_cam.job_details import checked_job
from tests.drivers.jobs import FAST, job


def executions(fn) -> int:
    """How often ``fn()`` ran the program model's execute_block."""
    prof = cProfile.Profile()
    prof.runcall(fn)
    code = execute_block.__code__
    return sum(st[1] for key, st in pstats.Stats(prof).stats.items()
               if key[0] == code.co_filename and key[2] == code.co_name)


def test_send_reads_the_job_once(tmp_path, capsys):
    lines = job(30, seg=6)
    g = tmp_path / "sheet.gcode"
    g.write_text("\n".join(lines) + "\n")
    commands = len(read_program(lines))
    n = executions(lambda: main(["send", str(g), "--port", f"sim://?{FAST}", "--yes", "--machine", "grbl-1.1-laser"]))
    assert "done:" in capsys.readouterr().out
    assert n == commands, (n, commands)  # the bed check, the box, the estimate and the needs walked it 4 more times


def test_an_upload_is_read_once_for_its_checks_and_its_drawing():
    lines = job(30, seg=6)
    data = ("\n".join(lines) + "\n").encode()
    commands = len(read_program(lines))
    out = []
    n = executions(lambda: out.append(checked_job("sheet.gcode", data, "grbl-1.1-laser")))
    assert out[0][0] == "ok" and len(out[0][2]) == commands
    assert n == commands, (n, commands)


def test_a_k40_job_is_encoded_from_that_reading(tmp_path, capsys, monkeypatch):
    """The board's bytes come from the moves the reading found, not from executing the
    G-code again."""
    monkeypatch.setenv("SFS_CAM_USB_EMULATOR", "time_scale=0.0001")
    lines = job(30, seg=6)
    g = tmp_path / "sheet.gcode"
    g.write_text("\n".join(lines) + "\n")
    commands = len(read_program(lines))
    n = executions(lambda: main(["send", str(g), "--port", "usb://lihuiyu", "--yes", "--machine", "lihuiyu-m2nano"]))
    assert "done:" in capsys.readouterr().out
    assert n == commands, (n, commands)


def test_an_uploaded_job_is_not_read_again_when_the_worker_runs_it(tmp_path, monkeypatch):
    """Upload to the console (read in its checking process), then Start: the worker streams
    the program that reading found — no block is executed again in the server's process,
    however many threads it has (a counting wrapper, not a profiler: the worker is a thread)."""
    import drivers.gcode_lines as gl
    import drivers.program_state as ps
    from tests.cli.console_server import ConsoleServer
    from tests.drivers.jobs import eventually

    calls = []

    def counted(state, ws):
        calls.append(1)
        return execute_block(state, ws)

    monkeypatch.setattr(gl, "execute_block", counted)
    monkeypatch.setattr(ps, "execute_block", counted)
    server = ConsoleServer(tmp_path / "q.db", {"a": f"sim://?{FAST}"})
    try:
        data = ("\n".join(job(30, seg=6)) + "\n").encode()
        import httpx

        r = httpx.post(f"{server.base}/api/jobs", data={"laser": "a"}, files=[("files", ("sheet.gcode", data))],
                       headers=server.headers(), timeout=60)
        assert r.status_code == 200, r.text
        jid = r.json()["added"][0]
        before = len(calls)
        assert server.post(f"/api/jobs/{jid}/resume").status_code == 200  # Start
        eventually(lambda: server.get("/api/state").json()["queue"] == [], what="the job done")
        assert len(server.lasers["a"].sim.sim.laser) > 0
        assert len(calls) == before == 0, (before, len(calls))
    finally:
        server.close()
