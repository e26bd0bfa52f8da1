"""``sfs-cam run`` on other inputs and paths: a random force diagram, an interrupted stream,
a laser checked before any work, quiet output, and design alone as the README shows it."""

import json
import subprocess
import sys

import pytest

from tests.cli.pipeline_checks import check_pipeline


def _run(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "sfs_cam", "run", *args], capture_output=True, text=True)


@pytest.mark.slow
def test_run_pipeline_on_a_random_force_diagram(tmp_path):
    """Random Voronoi cells, given as a file: unfold may split off extra patterns where a
    random surface is too curved or too large for one, but every stage must hold."""
    from sfs.examples import voronoi
    from sfs.io import write_force_json

    force = voronoi(3, seed=3)
    src = tmp_path / "random.json"
    write_force_json(src, force.vertices, force.cells)
    out = tmp_path / "random"
    r = _run(str(src), "--time", "1", "--size", "560", "--time-scale", "0.0002", "-o", str(out))
    assert r.returncode == 0, r.stderr
    sol, unfold, nest = check_pipeline(out)
    assert unfold.patterns_requested == 3 and len(unfold.patterns) >= 3  # 40 faces: 4 x 7 fitted to 3 x 6
    assert unfold.counts_fitted.startswith("4 patterns x 7 parts fitted to the 40-face surface")
    assert json.loads((out / "design" / "report.json").read_text())["force_diagram"]["C"] == 3


@pytest.mark.slow
def test_run_interrupted_mid_stream_then_resumed(tmp_path):
    import re

    out = tmp_path / "b"
    url = "sim://?time_scale=0.0002&baud=2000000&status_mask=3&rx_size=1024&alarm_after=300"
    r = subprocess.run([sys.executable, "-m", "sfs_cam", "run", "--example", "lattice:1x1x1", "--size", "500",
                        "--patterns", "1", "--parts", "2", "--time", "1", "--port", url, "--yes", "-o", str(out)],
                       capture_output=True, text=True)
    assert r.returncode == 1 and "ALARM:1" in r.stderr
    line = int(re.search(r"--resume-line (\d+)", r.stderr).group(1))
    gcode = (out / "nest" / "sheet-01.gcode").read_text().splitlines()
    assert gcode[line - 1].startswith("; contour")  # the file's own line: the contour's marker
    r2 = subprocess.run([sys.executable, "-m", "sfs_cam", "send", str(out / "nest" / "sheet-01.gcode"),
                         "--port", "sim://?time_scale=0.0002&baud=2000000&rx_size=1024", "--yes",
                         "--resume-line", str(line)], capture_output=True, text=True)
    assert r2.returncode == 0, r2.stderr
    assert "done:" in r2.stdout


@pytest.mark.parametrize("port,message", [
    ("/dev/ttyNOPE", "cannot open /dev/ttyNOPE"),
    ("sim://?laser_mode=0", "laser mode is off"),
])
def test_run_checks_the_laser_before_any_work(tmp_path, port, message):
    """A laser that cannot take the job is found before the design starts: no stage runs,
    nothing is written (0.6 s here; the bound is loose for a loaded CI machine)."""
    import time

    out = tmp_path / "b"
    t0 = time.monotonic()
    r = _run("--port", port, "--yes", "-o", str(out))
    assert time.monotonic() - t0 < 5.0
    assert r.returncode == 1 and message in r.stderr
    assert "tetrahedralise" not in r.stderr and "unfold" not in r.stderr  # no stage started
    assert not out.exists()


@pytest.mark.slow
def test_quiet_run_prints_no_progress(tmp_path):
    r = _run("--example", "lattice:1x1x1", "--patterns", "1", "--parts", "2", "--time", "1", "--quiet",
             "--no-stream", "-o", str(tmp_path / "q"))
    assert r.returncode == 0, r.stderr
    assert "run: " not in r.stderr and "stream:" in r.stdout


@pytest.mark.slow
def test_json_run_prints_one_object_for_scripts(tmp_path):
    """--json: no progress, and stdout is one JSON object whose numbers are the files' own."""
    out = tmp_path / "j"
    r = _run("--example", "lattice:1x1x1", "--patterns", "1", "--parts", "2", "--time", "1", "--json", "-o", str(out))
    assert r.returncode == 0, r.stderr
    assert "run: " not in r.stderr
    summary = json.loads(r.stdout)
    assert summary["output"] == str(out) and summary["stream"]["ok"] is True
    assert summary["unfold"]["parts"] == len(json.loads((out / "unfold" / "parts.json").read_text())["parts"])
    assert summary["nest"]["sheets"] == json.loads((out / "nest" / "summary.json").read_text())["sheets"]


@pytest.mark.slow
def test_design_alone_then_unfold_as_the_readme_shows(tmp_path):
    """'sfs-cam design --example bridge' designs at the size 'run' uses, so 'unfold' takes it."""
    d = tmp_path / "d"
    assert subprocess.run([sys.executable, "-m", "sfs_cam", "design", "--example", "bridge", "--no-preview", "-o",
                           str(d)], capture_output=True).returncode == 0
    r = subprocess.run([sys.executable, "-m", "sfs_cam", "unfold", str(d / "surface.obj"), "-o", str(d / "u")],
                       capture_output=True, text=True)
    assert r.returncode == 0, r.stderr


@pytest.mark.slow
def test_run_can_stop_after_nesting(tmp_path):
    """--no-stream: every stage up to nest/ is written, nothing is streamed, and a stream/ left
    by an earlier run in the same folder goes (it would tell of sheets this run did not send)."""
    out = tmp_path / "b"
    (out / "stream").mkdir(parents=True)
    (out / "stream" / "result.json").write_text("{}")
    r = _run("--example", "lattice:1x1x1", "--size", "500", "--patterns", "1", "--parts", "2", "--time", "1",
             "--no-stream", "-o", str(out))
    assert r.returncode == 0, r.stderr
    assert "stream: none (--no-stream)" in r.stdout
    assert (out / "nest" / "sheet-01.gcode").is_file() and not (out / "stream").exists()
    assert "not streamed" in (out / "report.html").read_text()
    r = _run("--example", "lattice:1x1x1", "--no-stream", "--port", "sim://", "--yes", "-o", str(tmp_path / "c"))
    assert r.returncode != 0 and "use one of them" in r.stderr and not (tmp_path / "c").exists()
