"""Calibration coupons, read from the files a shop gets: every cell cut at the values
engraved on it and listed in its JSON, the kerf comb measuring the kerf it is cut with,
the perforation strips at their densities, and a K40's panel steps read by meerk40t."""

import json
import re
import subprocess
import sys

import ezdxf
import numpy as np
import pytest
import shapely
from shapely.geometry import LineString, box

from profiles import SHIPPED, MaterialProfile, load_machine, load_material, load_profile


def _materials():
    """The bundled material profiles."""
    return sorted(p.stem for p in SHIPPED.glob("*.toml") if isinstance(load_profile(str(p)), MaterialProfile))


@pytest.fixture(scope="module")
def coupons(tmp_path_factory):
    """``sfs-cam coupon`` (all three) for every bundled material profile."""
    out = {}
    for name in _materials():
        d = tmp_path_factory.mktemp(name)
        r = subprocess.run([sys.executable, "-m", "sfs_cam", "coupon", "--profile", name, "-o", str(d)],
                           capture_output=True, text=True)
        assert r.returncode == 0, r.stderr
        out[name] = d
    return out


def _contours(gcode: str):
    """(kind, part, [(x0, y0, x1, y1, S, F)...]) per '; contour' block: an independent reading
    of the file's G0/G1 lines (modal position and feed; S on every move we write)."""
    blocks, cur = [], None
    x = y = 0.0
    feed = None
    for ln in gcode.splitlines():
        m = re.match(r";\s*contour\s+\d+\s+(\S+)\s+(\S+)", ln)
        if m:
            cur = (m.group(1), m.group(2), [])
            blocks.append(cur)
            continue
        if ln.startswith(";") or not ln.strip():
            continue
        words = dict(re.findall(r"([A-Z])(-?[\d.]+)", ln))
        g = ln.split()[0]
        nx, ny = float(words.get("X", x)), float(words.get("Y", y))
        if "F" in words:
            feed = float(words["F"])
        if g in ("G1", "G2", "G3") and cur is not None:
            cur[2].append((x, y, nx, ny, float(words.get("S", 0)), feed))
        x, y = nx, ny
    return blocks


@pytest.mark.parametrize("name", _materials())
def test_every_power_cell_is_cut_at_the_values_it_is_listed_with(coupons, name):
    d = coupons[name]
    material = load_material(name)
    machine = load_machine(material.machine)
    cells = {c["id"]: c for c in json.loads((d / "coupon-power.json").read_text())["cells"]}
    blocks = _contours((d / "coupon-power.gcode").read_text())
    cut = {part: moves for kind, part, moves in blocks if kind == "outline"}
    assert set(cut) == set(cells) | {"plate"}
    for cid, cell in cells.items():
        lit = [mv for mv in cut[cid] if mv[4] > 0]
        assert lit, cid
        assert {mv[4] for mv in lit} == {round(cell["values"]["power"] / 100 * machine.max_s)}, cid
        assert {mv[5] for mv in lit} == {min(cell["values"]["speed"], machine.max_feed)}, cid
    assert {mv[4] for mv in cut["plate"] if mv[4] > 0} == {round(material.cut.power / 100 * machine.max_s)}
    # every engraving before the first cut; every cell before the plate that holds it
    kinds = [k for k, _, _ in blocks]
    assert max(i for i, k in enumerate(kinds) if k == "engrave") < kinds.index("outline")
    assert [p for k, p, _ in blocks if k == "outline"][-1] == "plate"
    # the grid spans the values round the profile's, each pair once
    pairs = {(c["values"]["power"], c["values"]["speed"]) for c in cells.values()}
    assert len(pairs) == len(cells) >= 9 and (material.cut.power, material.cut.speed) in pairs


@pytest.mark.parametrize("name", _materials())
def test_the_kerf_comb_gives_back_the_kerf_it_is_cut_with(coupons, name):
    """From the DXF: the comb's lines, widened by a beam of kerf k, leave strips whose total
    width L gives (W - L) / n = k, the formula engraved on it; the fit holes are the listed
    diameters once the profile's kerf is taken by the beam."""
    d = coupons[name]
    material = load_material(name)
    meta = json.loads((d / "coupon-kerf.json").read_text())
    comb, = [c for c in meta["cells"] if c["test"] == "kerf comb"]
    W, n = comb["values"]["width_mm"], comb["values"]["strips"]
    doc = ezdxf.readfile(d / "coupon-kerf.dxf")
    cx, cy = comb["centre"]
    lines = []
    for e in doc.modelspace().query("LWPOLYLINE[layer=='CUT']"):
        pts = np.array([p[:2] for p in e.get_points()])
        if e.closed:
            pts = np.vstack([pts, pts[:1]])
        if np.all(np.abs(pts[:, 0] - cx) <= W / 2 + 1e-6) and np.all(np.abs(pts[:, 1] - cy) <= 10.0 + 1e-6):
            lines.append(LineString(pts))
    assert len(lines) == n  # the outline and n - 1 cuts
    region = box(cx - W / 2 - 5, cy - 15, cx + W / 2 + 5, cy + 15)
    for k in (0.05, 0.2, 0.4):
        kerf_cut = shapely.union_all([ln.buffer(k / 2, cap_style="flat") for ln in lines])
        comb_box = box(cx - W / 2, cy - 10, cx + W / 2, cy + 10).buffer(1e-6)
        strips = [g for g in shapely.get_parts(region.difference(kerf_cut)) if comb_box.contains(g)]
        assert len(strips) == n
        L = sum(g.bounds[2] - g.bounds[0] for g in strips)
        assert (W - L) / n == pytest.approx(k, abs=1e-6)
    holes = sorted(e.dxf.radius for e in doc.modelspace().query("CIRCLE[layer=='HOLES']"))
    want = sorted(c["values"]["diameter_mm"] / 2 - material.kerf / 2 for c in meta["cells"] if c["test"] == "screw fit")
    assert holes == pytest.approx(want, abs=1e-6) and len(holes) == 5


@pytest.mark.parametrize("name", _materials())
def test_each_perforation_strip_is_cut_at_its_density(coupons, name):
    """From the G-code: on each strip's fold the lit slots plus the kerf the beam adds are
    (1 - density) of a period, and the bridges the rest."""
    d = coupons[name]
    material = load_material(name)
    cells = {c["id"]: c for c in json.loads((d / "coupon-perforation.json").read_text())["cells"]}
    blocks = _contours((d / "coupon-perforation.gcode").read_text())
    seen = set()
    for kind, part, moves in blocks:
        if kind != "perforate":
            continue
        v = cells[part]["values"]
        lit = np.array([np.hypot(x1 - x0, y1 - y0) for x0, y0, x1, y1, s, _ in moves if s > 0])
        dark = np.array([np.hypot(x1 - x0, y1 - y0) for x0, y0, x1, y1, s, _ in moves if s == 0])
        assert np.allclose(lit + material.kerf, (1 - v["density"]) * v["period"], atol=2e-3), part
        assert np.allclose(dark - material.kerf, v["density"] * v["period"], atol=2e-3), part
        seen.add(part)
    assert seen == set(cells)
    densities = {c["test"]: set() for c in cells.values()}
    for c in cells.values():
        densities[c["test"]].add(c["values"]["density"])
    for fold in ("valley", "mountain"):
        assert getattr(material, fold).density in densities[fold] and len(densities[fold]) >= 3


def test_a_k40_cuts_the_power_grid_a_column_a_panel_setting_as_meerk40t_reads_it(coupons):
    """The K40 (power set on its panel): the board's bytes, read by meerk40t's parser, cut what
    the coupon's G-code cuts; the panel steps are the engraving's, then one per power column
    in rising order, then the plate's."""
    from drivers.gcode_lines import read_program
    from drivers.lihuiyu.encode import encode_job
    from tests.drivers.jobs import record_against_job
    from tests.drivers.test_meerk40t_oracle import meerk40t_cuts

    name = next(n for n in _materials() if load_material(n).machine == "lihuiyu-m2nano")
    material, machine = load_material(name), load_machine("lihuiyu-m2nano")
    lines = (coupons[name] / "coupon-power.gcode").read_text().splitlines()
    enc = encode_job(read_program(lines, machine.line_length, machine.rx_buffer), lines, machine.bed_height,
                     machine.max_s, machine.rapid)
    cells = json.loads((coupons[name] / "coupon-power.json").read_text())["cells"]
    columns = sorted({c["values"]["power"] for c in cells})
    steps = [round(p.power, 6) for p in enc.panel]
    assert steps == [material.engrave.power, *columns, material.cut.power]
    stray, missed = record_against_job(lines, meerk40t_cuts(enc.data, machine.bed_height))
    assert stray <= 0.1 and missed <= 0.1, (stray, missed)


def test_bad_coupon_values_are_one_clear_error_and_no_files(tmp_path):
    r = subprocess.run([sys.executable, "-m", "sfs_cam", "coupon", "power", "--profile", "cardstock-0.3-k40",
                        "--speeds", "20000", "-o", str(tmp_path / "c")], capture_output=True, text=True)
    assert r.returncode == 1 and "20000" in r.stderr and "lihuiyu-m2nano" in r.stderr and not (tmp_path / "c").exists()
    r = subprocess.run([sys.executable, "-m", "sfs_cam", "coupon", "--densities", "0.5,1.5", "-o", str(tmp_path / "c")],
                       capture_output=True, text=True)
    assert r.returncode == 1 and "--densities" in r.stderr and not (tmp_path / "c").exists()
    r = subprocess.run([sys.executable, "-m", "sfs_cam", "coupon", "powr", "-o", str(tmp_path / "c")],
                       capture_output=True, text=True)
    assert r.returncode == 2 and "did you mean power" in r.stderr
