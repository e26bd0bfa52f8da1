"""``sfs-cam design`` end to end in a temporary folder, through the real entry point."""

import json
import subprocess
import sys

import numpy as np
import pytest

from sfs_cam.cli import main


def run(*args):
    return subprocess.run([sys.executable, "-m", "sfs_cam", *args], capture_output=True, text=True)


def test_design_example_writes_every_output(tmp_path):
    out = tmp_path / "bridge"
    assert main(["design", "--example", "bridge", "-o", str(out)]) == 0
    names = {p.name for p in out.iterdir()}
    assert {"force.json", "form.json", "surface.obj", "surface.ply", "surface_smooth.obj", "report.json",
            "preview.png"} <= names
    rep = json.loads((out / "report.json").read_text())
    sol = rep["solutions"][0]
    assert sol["surface"]["manifold"] and sol["reciprocal"]["max_angle_deg"] <= 1e-6
    # the files alone are enough to re-check perpendicularity
    force = json.loads((out / "force.json").read_text())
    form = json.loads((out / "form.json").read_text())
    v = np.array(force["vertices"])
    nodes = np.array(form["nodes"])
    worst = 0.0
    for e in form["edges"]:
        a, b = e["nodes"]
        tri = v[e["force_face"]]
        n = np.cross(tri[1] - tri[0], tri[2] - tri[0])
        d = nodes[b] - nodes[a]
        worst = max(worst, np.linalg.norm(np.cross(d, n)) / (np.linalg.norm(d) * np.linalg.norm(n)))
    assert worst < 1e-9
    assert (out / "preview.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    obj = (out / "surface.obj").read_text().splitlines()
    assert sum(1 for ln in obj if ln.startswith("f ")) == sol["surface"]["F"]


def test_design_all_three_solutions(tmp_path):
    out = tmp_path / "cube"
    r = run("design", "--example", "lattice:2x2x1", "--labyrinth", "all", "--subdivide", "2x1", "--no-preview",
            "-o", str(out))
    assert r.returncode == 0, r.stderr
    for k in range(3):
        assert (out / f"labyrinth-{k}" / "surface.obj").is_file()
    rep = json.loads((out / "report.json").read_text())
    assert [s["split"] for s in rep["solutions"]] == [0, 1, 2]
    assert "labyrinth 2" in r.stdout


def test_design_from_file(tmp_path):
    src = tmp_path / "cube.json"
    src.write_text(json.dumps({
        "vertices": [[0, 0, 0], [1, 0, 0], [0, 1, 0], [1, 1, 0], [0, 0, 1], [1, 0, 1], [0, 1, 1], [1, 1, 1]],
        "cells": [[[0, 2, 3, 1], [4, 5, 7, 6], [0, 1, 5, 4], [2, 6, 7, 3], [0, 4, 6, 2], [1, 3, 7, 5]]]}))
    r = run("design", str(src), "--tets", "five", "--smooth", "2", "--no-preview", "-o", str(tmp_path / "o"))
    assert r.returncode == 0, r.stderr
    assert (tmp_path / "o" / "surface_smooth.ply").read_text().startswith("ply")


def test_bad_input_one_line_no_output(tmp_path):
    src = tmp_path / "bad.json"
    src.write_text('{"vertices": [[0,0,0],[1,0,0],[0,1,0],[0,0,1]], "cells": [[[0,1,2],[0,1,3]]]}')
    out = tmp_path / "never"
    r = run("design", str(src), "-o", str(out))
    assert r.returncode == 1
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and "bad.json" in lines[0] and "cell 0" in lines[0]
    assert not out.exists()
    assert not any(p.name.startswith(".never") for p in tmp_path.iterdir())


@pytest.mark.parametrize("args,msg", [
    (["--example", "nosuch"], "unknown example"),
    (["--example", "lattice:ax2"], "whole numbers"),
])
def test_bad_example_errors(tmp_path, args, msg):
    r = run("design", *args, "-o", str(tmp_path / "o"))
    assert r.returncode == 1 and msg in r.stderr


def test_usage_errors_exit_2(tmp_path):
    r = run("design", "--example", "cube", "--patch", "2", "-o", str(tmp_path / "o"))
    assert r.returncode == 2 and "patch" in r.stderr
    assert run("--help").returncode == 0
    assert "--subdivide" in run("design", "--help").stdout


def test_apex_file_and_bad_apex(tmp_path):
    apex = tmp_path / "apex.json"
    apex.write_text('{"0": 7}')
    r = run("design", "--example", "cube", "--apex", str(apex), "--no-preview", "-o", str(tmp_path / "o"))
    assert r.returncode == 0, r.stderr
    tets = json.loads((tmp_path / "o" / "force.json").read_text())["tets"]
    assert all(7 in t for t in tets)
    r = run("design", "--example", "cube", "--apex", "nosuchrule", "-o", str(tmp_path / "p"))
    assert r.returncode == 1 and "--apex" in r.stderr


def test_singular_example_reports_resolution(tmp_path):
    r = run("design", "--example", "voronoi:12", "--seed", "3", "--no-preview", "-o", str(tmp_path / "v"))
    assert r.returncode == 0, r.stderr
    lab = json.loads((tmp_path / "v" / "report.json").read_text())["solutions"][0]["labyrinths"]
    assert lab["all_tets_2_2"]
    if lab["singular_tets"]:
        assert lab["singular"][0]["monochrome_triangles"] and lab["resolution_added_vertices"] > 0


def test_units_are_checked_and_recorded(tmp_path):
    """A force diagram's "units" must be a length unit; the outputs say theirs: the force
    diagram's, or mm where --size scaled the form."""
    from sfs import examples as ex
    from sfs_base.files import write_json

    f = ex.lattice(1, 1, 1)
    src = tmp_path / "cube.json"
    write_json(src, {"vertices": f.vertices, "cells": [[list(face) for face in c] for c in f.cells], "units": "furlongs"})
    r = run("design", str(src), "--no-preview", "-o", str(tmp_path / "never"))
    assert r.returncode == 1 and "cube.json" in r.stderr and "'furlongs' is not a length unit" in r.stderr
    assert not (tmp_path / "never").exists()
    write_json(src, {"vertices": f.vertices, "cells": [[list(face) for face in c] for c in f.cells], "units": "m"})
    for args, unit in (([], "m"), (["--size", "500"], "mm")):
        out = tmp_path / unit
        assert run("design", str(src), *args, "--no-preview", "-o", str(out)).returncode == 0
        assert json.loads((out / "form.json").read_text())["units"] == unit
        assert json.loads((out / "force.json").read_text())["units"] == "m"
        assert f"units: {unit}" in (out / "surface.obj").read_text().splitlines()[0]
        assert f"comment units: {unit}" in (out / "surface.ply").read_text()
        assert json.loads((out / "report.json").read_text())["force_diagram"]["units"] == "m"


@pytest.mark.slow
def test_a_folded_form_is_an_error_not_a_result(tmp_path):
    """voronoi:100 with the fan tetrahedralisation gives a form with 713 members of the
    other sign and nodes out of equilibrium by 0.5: with --tets fan asked for, exit 1,
    nothing written, and the advice that works (the barycentric split is exact on it); by
    default (auto) the tool takes that advice itself and says so."""
    out = tmp_path / "v"
    r = run("design", "--example", "voronoi:100", "--seed", "0", "--tets", "fan", "--no-preview", "-o", str(out))
    assert r.returncode == 1 and "not a funicular form" in r.stderr and "members have the other sign" in r.stderr
    assert "--tets barycentric" in r.stderr and not out.exists()
    r = run("design", "--example", "voronoi:100", "--seed", "0", "--no-preview", "-o", str(out))
    assert r.returncode == 0, r.stderr
    assert "tets (barycentric: the fan did not do, the form diagram of labyrinth 0 is not a funicular form" in r.stdout
    report = json.loads((out / "report.json").read_text())
    assert report["tets"]["method"] == "barycentric" and "members have the other sign" in report["tets"]["why"]
    rec = report["solutions"][0]["reciprocal"]
    assert rec["negative_members"] == 0 and rec["equilibrium"] <= 1e-6
