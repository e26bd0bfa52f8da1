"""Bad input through the real CLI: one error line (no traceback), the exit status, and an
output folder left exactly as it was."""

import json
import subprocess
import sys

import pytest


def run(*args):
    return subprocess.run([sys.executable, "-m", "sfs_cam", *args], capture_output=True, text=True, timeout=120)


def _box(V, x0, x1, y0, y1, z0, z1):
    def c(x, y, z):
        p = [float(x), float(y), float(z)]
        if p not in V:
            V.append(p)
        return V.index(p)

    return [[c(x0, y0, z0), c(x0, y1, z0), c(x1, y1, z0), c(x1, y0, z0)],
            [c(x0, y0, z1), c(x1, y0, z1), c(x1, y1, z1), c(x0, y1, z1)],
            [c(x0, y0, z0), c(x1, y0, z0), c(x1, y0, z1), c(x0, y0, z1)],
            [c(x0, y1, z0), c(x0, y1, z1), c(x1, y1, z1), c(x1, y1, z0)],
            [c(x0, y0, z0), c(x0, y0, z1), c(x0, y1, z1), c(x0, y1, z0)],
            [c(x1, y0, z0), c(x1, y1, z0), c(x1, y1, z1), c(x1, y0, z1)]]


def _force(cells_of, **extra):
    V: list = []
    cells = [_box(V, *b) for b in cells_of]
    return json.dumps({"vertices": V, "cells": cells, **extra})


CUBE = [(0, 1, 0, 1, 0, 1)]
SQUARE = "v 0 0 0\nv 100 0 0\nv 100 100 0\nv 0 100 0\n"
#: (name, input file name, its text, the command after "sfs-cam", exit status, words the line must hold)
CASES = [
    ("obj corner out of range", "bad.obj", SQUARE + "f 1 2 9\n", ["unfold", "{src}"], 1, ["bad.obj", "line 5", "9"]),
    ("obj face of two corners", "bad.obj", SQUARE + "f 1 2\n", ["unfold", "{src}"], 1, ["line 5", "three corners"]),
    ("obj repeated corner", "bad.obj", SQUARE + "f 1 2 2 3\n", ["unfold", "{src}"], 1, ["line 5", "repeats"]),
    ("obj bad vertex", "bad.obj", "v 0 x 0\n", ["unfold", "{src}"], 1, ["line 1", "vertex"]),
    ("fewer faces than patterns", "one.obj", SQUARE + "f 1 2 3 4\n", ["unfold", "{src}", "--patterns", "4"], 1,
     ["1 face", "--patterns"]),
    ("a tuck turning round", "sq.obj", SQUARE + "f 1 2 3 4\n", ["unfold", "{src}", "--max-turn", "180"], 1,
     ["--max-turn 180", "180 degrees"]),
    ("one tetrahedral cell", "tet.json",
     '{"vertices": [[0,0,0],[1,0,0],[0,1,0],[0,0,1]], "cells": [[[0,2,1],[0,1,3],[1,2,3],[0,3,2]]]}',
     ["design", "{src}", "--no-preview"], 1, ["no two tetrahedra share a face"]),
    ("load on no vertex", "f.json", _force(CUBE, loads=[[0, 1, 99]]), ["design", "{src}"], 1, ["f.json", "loads 0"]),
    ("loads not a list", "f.json", _force(CUBE, loads="top"), ["design", "{src}"], 1, ['"loads" must be a list']),
    ("load on an inner face", "f.json", _force([(0, 1, 0, 1, 0, 1), (0, 1, 0, 1, 1, 2)], loads=[[4, 5, 6, 7]]),
     ["design", "{src}"], 1, ["loads 0", "between two cells"]),
    ("overlapping cells", "f.json", _force([(0, 1, 0, 1, 0, 1), (0.5, 1.5, 0.5, 1.5, 0.5, 1.5)]),
     ["design", "{src}"], 1, ["cell 0 and cell 1 overlap"]),
    ("two cells on one side of their face", "f.json",
     json.dumps({"vertices": [[0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0], [0, 0, 1], [1, 0, 1], [1, 1, 1], [0, 1, 1],
                              [0.5, 0.5, 0.5]],  # a pyramid on the cube's top face, its apex inside the cube
                 "cells": [[[0, 3, 2, 1], [4, 5, 6, 7], [0, 1, 5, 4], [1, 2, 6, 5], [2, 3, 7, 6], [3, 0, 4, 7]],
                           [[4, 7, 6, 5], [4, 5, 8], [5, 6, 8], [6, 7, 8], [7, 4, 8]]]}),
     ["design", "{src}"], 1, ["lie on the same side of the face they share"]),
    ("cells at a T-junction", "f.json", _force([(0, 2, 0, 1, 0, 1), (0, 1, 0, 1, 1, 2), (1, 2, 0, 1, 1, 2)]),
     ["design", "{src}", "--no-preview"], 1, ["not a 2-manifold", "T-junction"]),
    ("send an SVG", "x.svg", "<svg xmlns='http://www.w3.org/2000/svg'/>\n", ["send", "{src}", "--port", "loop://", "--yes"],
     1, ["x.svg", "not G-code", "SVG"]),
    ("send to no GRBL", "x.gcode", "G0 X1\n", ["send", "{src}", "--port", "loop://", "--yes"], 1,
     ["loop://", "nothing answers like GRBL"]),
    ("parts for another sheet", "parts.json",
     '{"format": 2, "made_for": {"thickness_mm": 0.5, "hole_mm": 3.4}, "parts": [{"id": "A", '
     '"outline": [[0, 0], [100, 0], [100, 100], [0, 100]]}]}',
     ["nest", "{src}", "--profile", "cardstock-0.3", "--time", "1"], 1,
     ["parts.json", "sheet 0.5 mm, the profile's 0.3 mm", "--accept-profile"]),
    ("a zero sheet", None, "", ["nest", "parts.json", "--sheet", "0x0"], 2, ["--sheet", "positive"]),
    ("an option's typo", None, "", ["run", "--exmaple", "piece"], 2, ["--exmaple", "did you mean --example?"]),
    ("a command's typo", None, "", ["rn"], 2, ["'rn'", "did you mean run?"]),
]


@pytest.mark.parametrize("name,file,text,argv,status,words", CASES, ids=[c[0] for c in CASES])
def test_bad_input_is_one_line_and_leaves_the_output_alone(tmp_path, name, file, text, argv, status, words):
    src = tmp_path / (file or "none")
    if file:
        src.write_text(text)
    out = tmp_path / "out"
    out.mkdir()
    (out / "keep.txt").write_text("the user's own file")
    args = [a.format(src=src) for a in argv]
    if argv[0] in ("unfold", "design", "nest", "run"):
        args += ["-o", str(out)]
    r = run(*args)
    assert r.returncode == status, r.stderr
    assert "Traceback" not in r.stderr
    errors = [ln for ln in r.stderr.strip().splitlines() if "error:" in ln]
    assert len(errors) == 1 and r.stderr.strip().splitlines()[-1] == errors[0], r.stderr
    for w in words:
        assert w in errors[0], errors[0]
    assert sorted(p.name for p in out.iterdir()) == ["keep.txt"]
    assert (out / "keep.txt").read_text() == "the user's own file"
    assert sorted(p.name for p in tmp_path.iterdir() if p.name.startswith(".")) == []  # no staging left behind


def test_a_rerun_takes_away_its_own_stale_files_only(tmp_path):
    """Designing again into the same folder without smoothing removes the first run's
    smoothed surface (the folder's manifest lists what sfs-cam wrote) but not the user's file."""
    out = tmp_path / "d"
    assert run("design", "--example", "lattice:1x1x1", "--no-preview", "-o", str(out)).returncode == 0
    assert (out / "surface_smooth.obj").is_file()
    (out / "notes.txt").write_text("mine")
    r = run("design", "--example", "lattice:1x1x1", "--smooth", "0", "--no-preview", "-o", str(out))
    assert r.returncode == 0, r.stderr
    assert not (out / "surface_smooth.obj").exists() and (out / "surface.obj").is_file()
    assert (out / "notes.txt").read_text() == "mine"


def test_profiles_show_prints_toml_that_loads_back(tmp_path):
    from dataclasses import replace

    from profiles import load_profile

    for name in ("stainless-0.5", "grblhal-fibre"):
        r = run("profiles", "show", name)
        assert r.returncode == 0 and "Operation(" not in r.stdout and "# mm" in r.stdout
        path = tmp_path / f"{name}.toml"
        path.write_text(r.stdout)
        assert replace(load_profile(str(path)), source="") == replace(load_profile(name), source="")
