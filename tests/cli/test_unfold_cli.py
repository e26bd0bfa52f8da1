"""``sfs-cam unfold`` end to end through the real entry point."""

import json
import subprocess
import sys

from sfs.io import write_obj
from tests.surfaces import saddle


def run(*args):
    return subprocess.run([sys.executable, "-m", "sfs_cam", *args], capture_output=True, text=True)


def test_unfold_writes_parts(tmp_path):
    src = tmp_path / "saddle.obj"
    write_obj(src, saddle(8, 400.0))
    out = tmp_path / "parts"
    r = run("unfold", str(src), "--patterns", "2", "--parts", "4", "-o", str(out))
    assert r.returncode == 0, r.stderr
    data = json.loads((out / "parts.json").read_text())
    assert len(data["parts"]) == 8
    for p in data["parts"]:
        assert (out / "dxf" / f"{p['id']}.dxf").is_file() and (out / "svg" / f"{p['id']}.svg").is_file()
    assert (out / "overview.png").read_bytes()[:4] == b"\x89PNG"
    rep = json.loads((out / "report.json").read_text())
    assert rep["fold_back"]["max_vertex_deviation_mm"] < 1e-3 and rep["fold_back"]["hole_pairs"] > 0
    assembly = json.loads((out / "assembly.json").read_text())
    assert set(assembly["parts"]) == {p["id"] for p in data["parts"]}
    assert "material overhead" in r.stdout


def test_unfold_bad_surface_no_output(tmp_path):
    s = saddle(4, 200.0)
    v = s.vertices.copy()
    v[6, 2] += 5.0
    src = tmp_path / "bent.obj"
    from sfs.surface import Surface

    write_obj(src, Surface(v, s.face_vertices, s.face_offsets, s.face_source, 0))
    out = tmp_path / "never"
    r = run("unfold", str(src), "-o", str(out))
    assert r.returncode == 1
    assert len(r.stderr.strip().splitlines()) == 1 and "bent.obj" in r.stderr and "non-planar" in r.stderr
    assert not out.exists()


def test_holes_that_break_out_are_refused(tmp_path):
    """Needle flanges on 0.2 mm boundary edges (the issue's own example): 240 holes break out
    of their parts. That is an error naming a part and what to change, and nothing is written."""
    d = tmp_path / "A"
    r = run("design", "--example", "lattice:3x3x1", "--subdivide", "2x2", "--patch", "0.5", "--boundary-length", "0.2",
            "--size", "937", "--no-preview", "-o", str(d))
    assert r.returncode == 0, r.stderr
    r = run("unfold", str(d / "surface.obj"), "-o", str(d / "u"))
    assert r.returncode == 1 and "break out of their parts" in r.stderr and "--tuck-width" in r.stderr
    assert not (d / "u").exists()
