"""``sfs-cam unfold`` end to end through the real entry point."""

import json
import subprocess
import sys

import numpy as np
import pytest

from sfs.io import write_obj
from tests.surfaces import hardware_clearance, saddle


def run(*args):
    return subprocess.run([sys.executable, "-m", "sfs_cam", *args], capture_output=True, text=True)


def _saddle_obj(folder, n=8, size=400.0):
    src = folder / "saddle.obj"
    write_obj(src, saddle(n, size))
    return src


def _shows_both_crease_kinds(png, folds):
    """The picture a user gets has blue (valley) and green (mountain) creases, in proportion
    to the pattern's creases — read from the file's pixels, not from the drawing code. The
    legend alone is a few dozen pixels of each; the part shades are neither blue nor green."""
    import matplotlib.image as mpimg

    rgb = (mpimg.imread(png)[..., :3] * 255).astype(int)
    r, g, b = rgb[..., 0], rgb[..., 1], rgb[..., 2]
    blue, green = int(((b - np.maximum(r, g)) > 40).sum()), int(((g - np.maximum(r, b)) > 40).sum())
    assert blue > 5 * folds and green > 5 * folds, (png.name, blue, green, folds)


def test_unfold_writes_parts(tmp_path):
    src = tmp_path / "saddle.obj"
    write_obj(src, saddle(8, 400.0))
    out = tmp_path / "parts"
    r = run("unfold", str(src), "--patterns", "2", "--parts", "4", "-o", str(out))
    assert r.returncode == 0, r.stderr
    data = json.loads((out / "parts.json").read_text())
    assert len(data["parts"]) == 8
    assert data["made_for"] == {"thickness_mm": 0.5, "tuck_width_mm": 18.0, "fastener": "M3", "hole_mm": 3.4}
    for p in data["parts"]:
        assert (out / "dxf" / f"{p['id']}.dxf").is_file() and (out / "svg" / f"{p['id']}.svg").is_file()
    assert (out / "overview.png").read_bytes()[:4] == b"\x89PNG"
    first = min(p["pattern"] for p in data["parts"])  # patterns count from 1
    _shows_both_crease_kinds(out / f"overview-{first}.png",
                             sum(len(p["folds"]) for p in data["parts"] if p["pattern"] == first))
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


@pytest.mark.slow
def test_short_edges_get_no_needle_bolts(tmp_path):
    """The issue's own example (0.2 mm boundary edges) used to give 0.2 mm needle flanges
    with a 3.4 mm hole at the tip, 240 of them breaking out. Those tucks now carry no bolt,
    each is reported, and every hole written keeps its washer clear of creases and edges."""
    d = tmp_path / "A"
    r = run("design", "--example", "lattice:3x3x1", "--subdivide", "2x2", "--patch", "0.5", "--boundary-length", "0.2",
            "--size", "937", "--no-preview", "-o", str(d))
    assert r.returncode == 0, r.stderr
    r = run("unfold", str(d / "surface.obj"), "-o", str(d / "u"))
    assert r.returncode == 0, r.stderr
    assert "short tucks and seams carry none" in r.stdout
    rep = json.loads((d / "u" / "report.json").read_text())
    assert rep["unbolted_count"] > 0 and all("no room" in x for x in rep["unbolted"])
    parts = json.loads((d / "u" / "parts.json").read_text())["parts"]
    assert hardware_clearance(parts) >= 4.5 - 1e-5


def test_hardware_that_does_not_fit_is_refused(tmp_path):
    """A washer wider than the tucks leave room for: one error naming the part and the hole,
    with what to change, and nothing written."""
    out = tmp_path / "never"
    r = run("unfold", str(_saddle_obj(tmp_path)), "--washer", "12", "--tuck-width", "18", "-o", str(out))
    assert r.returncode == 1
    errors = [ln for ln in r.stderr.splitlines() if "error" in ln]
    assert len(errors) == 1 and "screw hole at" in errors[0] and "P1-" in errors[0] and "--tuck-width" in errors[0]
    assert not out.exists()


@pytest.mark.slow
def test_tuck_widths_from_the_forces(tmp_path):
    """--tuck-width force reads the design's form.json next to the surface and reports what
    the force widths cost against uniform ones; without a form.json it is one clear error."""
    d = tmp_path / "d"
    assert run("design", "--example", "piece", "--no-preview", "-o", str(d)).returncode == 0
    r = run("unfold", str(d / "surface.obj"), "--tuck-width", "force", "-o", str(d / "u"))
    assert r.returncode == 0, r.stderr
    assert "tuck widths from the member forces: overhead" in r.stdout and "with uniform widths" in r.stdout
    rep = json.loads((d / "u" / "report.json").read_text())
    assert rep["tuck_widths"] == "force" and rep["uniform_overhead"] < rep["material_overhead"]
    lone = tmp_path / "lone"
    lone.mkdir()
    (lone / "surface.obj").write_bytes((d / "surface.obj").read_bytes())
    r = run("unfold", str(lone / "surface.obj"), "--tuck-width", "force", "-o", str(lone / "u"))
    errors = [ln for ln in r.stderr.splitlines() if "error" in ln]
    assert r.returncode == 1 and len(errors) == 1 and "form.json: no such file" in errors[0]
    assert not (lone / "u").exists()


@pytest.mark.slow
def test_a_surface_in_metres_is_unfolded_in_millimetres(tmp_path):
    """The header 'sfs-cam design' writes (# … units: m) is read: the same saddle written in
    metres unfolds to the same parts as in millimetres."""
    from sfs.surface import Surface

    mm = saddle(8, 400.0)
    m = Surface(mm.vertices / 1000.0, mm.face_vertices, mm.face_offsets, mm.face_source, mm.n_nodes)
    write_obj(tmp_path / "mm.obj", mm, "sfs-cam shellular surface, units: mm")
    write_obj(tmp_path / "m.obj", m, "sfs-cam shellular surface, units: m")
    outs = {}
    for name in ("mm", "m"):
        r = run("unfold", str(tmp_path / f"{name}.obj"), "--patterns", "2", "--parts", "4", "-o", str(tmp_path / name))
        assert r.returncode == 0, r.stderr
        outs[name] = json.loads((tmp_path / name / "parts.json").read_text())["parts"]
    assert "m.obj is in m (its header): 1000 mm each" in r.stdout
    assert [p["outline"] for p in outs["m"]] == [p["outline"] for p in outs["mm"]] or np.allclose(
        np.concatenate([np.ravel(p["outline"]) for p in outs["m"]]),
        np.concatenate([np.ravel(p["outline"]) for p in outs["mm"]]), atol=1e-6)


@pytest.mark.slow
def test_a_surface_too_small_says_which_scales_build_it(tmp_path):
    """A 60 mm saddle cannot take 18 mm tucks: the error gives the --scale range, and the
    range is right — just inside its low end it builds, just outside it does not."""
    import re

    src = _saddle_obj(tmp_path, 8, 60.0)
    r = run("unfold", str(src), "--patterns", "1", "--parts", "1", "-o", str(tmp_path / "never"))
    assert r.returncode == 1 and not (tmp_path / "never").exists()
    m = re.search(r"--scale ([\d.]+) to ([\d.]+)", r.stderr)
    assert m, r.stderr
    lo, hi = float(m.group(1)), float(m.group(2))
    assert 1 < lo < hi
    for scale, ok in ((lo * 1.02, True), (lo * 0.97, False), (hi * 1.05, False)):
        r = run("unfold", str(src), "--patterns", "1", "--parts", "1", "--scale", f"{scale:.4f}",
                "-o", str(tmp_path / f"s{scale:.3f}"))
        refused_for_its_scale = r.returncode == 1 and ("median edge" in r.stderr or "mm limit" in r.stderr)
        assert refused_for_its_scale != ok, (scale, r.stderr[-400:])


@pytest.mark.slow
def test_the_papers_4_by_7_is_fitted_to_a_small_surface(tmp_path):
    """A 36-face saddle by default: not 4 patterns of 7 parts of one or two faces but 3
    patterns (12 faces each) of 6 parts (2 faces each), and the summary says so; counts
    given are kept."""
    src = _saddle_obj(tmp_path, 6, 600.0)
    r = run("unfold", str(src), "-o", str(tmp_path / "auto"))
    assert r.returncode == 0, r.stderr
    rep = json.loads((tmp_path / "auto" / "report.json").read_text())
    assert rep["faces"] == 36 and rep["patterns_requested"] == 3 and rep["parts_requested"] == 6
    assert "4 patterns x 7 parts fitted to the 36-face surface: 3 x 6" in r.stdout
    parts = json.loads((tmp_path / "auto" / "parts.json").read_text())["parts"]
    assert len(parts) <= 3 * 6 + 3
    r = run("unfold", str(src), "--patterns", "4", "--parts", "7", "-o", str(tmp_path / "asked"))
    rep = json.loads((tmp_path / "asked" / "report.json").read_text())
    assert r.returncode == 0 and rep["parts_requested"] == 7 and rep["counts_fitted"] == ""
