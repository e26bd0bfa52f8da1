"""Nesting validity, cut order precedence and travel, G-code that re-parses to the toolpath."""

from pathlib import Path

import ezdxf
import numpy as np
import pytest
from shapely.geometry import Polygon, box

from cam.gcode import gcode_lines, motion_time
from cam.job import make_job
from cam.placement import place
from cam.prepare import STAGE
from cam.sheet_files import SHEET_LAYERS, write_job
from drivers.gcode_lines import Move, strip, words
from drivers.gcode_lines import moves as parse_gcode
from drivers.gcode_state import ParserState, execute_block
from profiles import load_machine, load_material
from sfs_base.errors import InputError


@pytest.fixture(scope="module")
def job():
    from cam.parts import parts_from_data
    from tests.cam.conftest import part_record

    parts = parts_from_data({"parts": [part_record(i, seed=i) for i in range(10)]})
    m = load_material("cardstock-0.3")
    return make_job(parts, m, load_machine(m.machine), seconds=4, seed=3, reproducible=True)


def test_nest_valid(job):
    sheet_w, sheet_h = job.summary.sheet_mm
    margin, gap = job.material.sheet.margin, job.material.sheet.gap
    seen = []
    for sj in job.sheets:
        polys = []
        for pl in sj.sheet.placements:
            shape = job.parts[pl.part].material  # less its cut-outs: a part may sit inside another's
            placed = place(shape, pl)
            assert placed.area == pytest.approx(shape.area)  # rigid
            assert box(margin, margin, sheet_w - margin, sheet_h - margin).buffer(1e-6).contains(placed)
            polys.append(placed)
            seen.append(pl.part)
        for i in range(len(polys)):
            for j in range(i + 1, len(polys)):
                assert polys[i].distance(polys[j]) >= gap - 1e-6
    assert sorted(seen) == sorted(job.parts)
    assert job.summary.sheets >= job.summary.sheets_lower_bound


def test_cut_order_precedence_and_travel(job):
    for sj in job.sheets:
        done = set()
        last_kind = {}
        for c in sj.toolpath.contours:
            assert c.part not in done, "a part is finished before the next starts"
            if last_kind.get(c.part) is not None:  # engraving, then inner features, then the outline
                assert STAGE[c.kind] >= STAGE[last_kind[c.part]]
            last_kind[c.part] = c.kind
            if c.kind == "outline":
                done.add(c.part)
        outline = {c.part: Polygon(c.points) for c in sj.toolpath.contours if c.kind == "outline"}
        for c in sj.toolpath.contours:  # every inner contour lies inside its outline
            if c.kind != "outline":
                assert outline[c.part].buffer(1e-6).contains(Polygon(c.points) if c.closed and len(c.points) > 2
                                                              else outline[c.part].centroid)
        assert sj.toolpath.travel <= sj.file_order_travel + 1e-6
        assert 0 < sj.travel_lower_bound <= sj.toolpath.travel + 1e-6


def test_gcode_reparses(job):
    sj = job.sheets[0]
    lines = sj.gcode
    assert all(len(ln) <= 79 and ln.isascii() for ln in lines)
    assert lines[-3:] == ["M5 S0", "G0 X0 Y0", "M2"] and "M4 S0" in lines
    moves = parse_gcode(lines)
    assert all(m.power == 0 for m in moves if m.rapid)
    # the beam is off on every travel even where G0 would fire (a controller with $32=0):
    # S0 is in force on every G0 line
    st = ParserState()
    for ln in lines:
        st, _ = execute_block(st, words(strip(ln)) or [])
        if strip(ln).startswith("G0"):
            assert st.s == 0, ln
    cut = sum(np.hypot(m.end[0] - m.start[0], m.end[1] - m.start[1]) for m in moves if m.power > 0)
    assert cut == pytest.approx(sj.toolpath.cut_length, rel=1e-4)
    bw, bh = job.machine.bed_width, job.machine.bed_height
    xs = np.array([m.end for m in moves])
    assert xs.min() >= 0 and xs[:, 0].max() <= bw and xs[:, 1].max() <= bh
    assert sj.seconds > cut / (job.material.cut.speed / 60) * 0.5


def test_motion_time_trapezoid():
    accel = 100.0
    one = [Move((0, 0), (100, 0), False, 600.0, 1)]  # 10 mm/s, 100 mm
    assert motion_time(one, accel, 6000) == pytest.approx(10 + 10 / accel, rel=1e-6)
    # a straight line cut in 100 pieces keeps its speed through the junctions
    pieces = [Move((i, 0), (i + 1, 0), False, 600.0, 1) for i in range(100)]
    assert motion_time(pieces, accel, 6000) == pytest.approx(10 + 10 / accel, rel=1e-3)
    # a zig-zag must slow down at every corner
    zig = [Move((i, (i % 2) * 1.0), (i + 1, ((i + 1) % 2) * 1.0), False, 600.0, 1) for i in range(100)]
    assert motion_time(zig, accel, 6000) > 1.2 * np.sqrt(2) * 100 / 10


def test_golden_gcode():
    """A small job pinned line by line (the format, not the numbers of a big one)."""
    from cam.prepare import Contour
    from cam.toolpath import Toolpath

    sq = Contour("outline", np.array([[10.0, 10.0], [20.0, 10.0], [20.0, 20.0], [10.0, 20.0]]), True, "A")
    perf = Contour("perforate", np.array([[12.0, 15.0], [13.0, 15.0], [14.0, 15.0], [15.0, 15.0]]), False, "A",
                   np.array([False, True, False]))
    tp = Toolpath((perf, sq), 0.0, 0.0)
    m = load_material("stainless-0.5")
    lines = gcode_lines(tp, m, load_machine("grblhal-fibre"), (100, 100), title="golden")
    golden = (Path(__file__).parent / "golden_small.gcode").read_text().splitlines()
    assert lines == golden


def test_solid_fold_lines_and_circles_read_back(tmp_path, job):
    """--fold-lines solid: ezdxf reads each perforated fold as one polyline on FOLD_VALLEY or
    FOLD_MOUNTAIN, through its bridges, and no dashes; the SVG has the same, and every hole
    cut as a circle is a <circle> of the hole's centre and radius (issue 32: 16,339 separate
    dashes for a LightBurn user, holes as polygons). Mutation: the dashed files fail it."""
    import xml.etree.ElementTree as ET

    from cam.sheet_files import FOLD_LAYERS

    sj = job.sheets[0]
    folds = [c for c in sj.toolpath.contours if c.kind == "perforate"]
    holes = [c for c in sj.toolpath.contours if c.circle is not None and c.segments_off is None and c.lead_in is None]
    assert folds and holes

    def holds(d):
        msp = ezdxf.readfile(d / "sheet-01.dxf").modelspace()
        whole = [e for e in msp if e.dxf.layer in FOLD_LAYERS]
        if any(e.dxf.layer.startswith("PERFORATE") for e in msp) or len(whole) != len(folds):
            return False
        want = sorted(tuple(np.round(c.path()[0][0], 3)) + (len(c.path()[0]), c.fold) for c in folds)
        got = sorted(tuple(np.round(np.array(e.get_points("xy"))[0], 3)) + (len(e), e.dxf.layer.split("_")[1].lower())
                     for e in whole)
        svg = ET.parse(d / "sheet-01.svg").getroot()
        ns = "{http://www.w3.org/2000/svg}"
        circles = np.array([(float(e.get("cx")), float(e.get("cy")), float(e.get("r")))
                            for e in svg.iter(f"{ns}circle")]).reshape(-1, 3)
        exact = np.array([(c.circle[0], sj.sheet.height - c.circle[1], c.circle[2]) for c in holes])
        # every hole one circle, to the file's precision (rounding both would flip at a half)
        off = np.abs(circles[:, None] - exact[None]).max(axis=2) if len(circles) else np.zeros((0, len(exact)))
        one_each = len(circles) == len(exact) and (off.min(axis=0) < 0.002).all() and (off.min(axis=1) < 0.002).all()
        svg_folds = sum(len(g.findall(f"{ns}polyline")) for g in svg.iter(f"{ns}g") if g.get("id") in FOLD_LAYERS)
        return want == got and svg_folds == len(folds) and bool(one_each)

    (tmp_path / "solid").mkdir()
    write_job(job, tmp_path / "solid", solid_folds=True)
    assert holds(tmp_path / "solid")
    (tmp_path / "dashed").mkdir()
    write_job(job, tmp_path / "dashed")
    assert not holds(tmp_path / "dashed")


def test_outputs_read_back(tmp_path, job):
    write_job(job, tmp_path)
    doc = ezdxf.readfile(tmp_path / "sheet-01.dxf")
    assert doc.header["$INSUNITS"] == 4
    assert set(SHEET_LAYERS) <= {layer.dxf.name for layer in doc.layers}
    assert len(doc.modelspace().query('LWPOLYLINE[layer=="CUT"]')) >= len(job.sheets[0].sheet.placements)
    svg = (tmp_path / "sheet-01.svg").read_text()
    for name, (_, colour) in SHEET_LAYERS.items():
        assert f'id="{name}" fill="none" stroke="{colour}"' in svg
    assert (tmp_path / "summary.json").is_file() and (tmp_path / "sheet-01.gcode").is_file()
    # valley and mountain perforations on their own layers: the valley's slots are the longer
    # ones (cardstock: density 0.5 against 0.6), so a swap of the layers would show

    def mean_slot(layer):
        lengths = [np.hypot(*np.subtract(e.dxf.end, e.dxf.start)[:2]) for e in doc.modelspace().query(f"LINE[layer=='{layer}']")]
        lengths += [sum(np.hypot(*np.subtract(b, a)) for a, b in zip(e.get_points("xy"), e.get_points("xy")[1:]))
                    for e in doc.modelspace().query(f"LWPOLYLINE[layer=='{layer}']")]
        assert lengths, layer
        return float(np.mean(lengths))

    assert mean_slot("PERFORATE_VALLEY") > mean_slot("PERFORATE_MOUNTAIN")
    # screw holes are exact circles, each where its part's hole went, of the kerfed radius
    circles = doc.modelspace().query("CIRCLE[layer=='HOLES']")
    holes = [c for c in job.sheets[0].toolpath.contours if c.kind == "hole"]
    assert len(circles) == len(holes) > 0
    r = (job.material.hole_diameter - job.material.kerf) / 2
    assert all(abs(c.dxf.radius - r) < 1e-9 for c in circles)
    centres = np.array([np.mean(h.points, axis=0) for h in holes])
    for c in circles:
        assert np.min(np.linalg.norm(centres - np.array(c.dxf.center)[:2], axis=1)) < 1e-6


def test_oversize_part_and_bed_errors(job):
    from cam.parts import parts_from_data

    big = parts_from_data({"parts": [{"id": "huge", "outline": [[0, 0], [900, 0], [900, 50], [0, 50]]}]})
    m = load_material("cardstock-0.3")
    with pytest.raises(InputError, match="part huge"):
        make_job(big, m, load_machine("grbl-1.1-laser"), seconds=1)
    with pytest.raises(InputError, match="bed"):
        make_job(big, m, load_machine("grbl-1.1-laser"), sheet=(2500, 1250), seconds=1)


def test_lead_ins_and_tabs(tmp_path):
    """Pierce points in the scrap (never on any part), tabs left uncut, and the G-code still
    re-parses to the toolpath's cut length."""
    from dataclasses import replace as dc_replace

    from shapely.geometry import LineString, Point

    from cam.parts import parts_from_data
    from tests.cam.conftest import part_record

    parts = parts_from_data({"parts": [part_record(i, seed=i) for i in range(4)]})
    m = dc_replace(load_material("cardstock-0.3"), lead_in=2.0, tabs=3, tab_width=0.8, overcut=1.0)
    job = make_job(parts, m, load_machine(m.machine), seconds=1, seed=1, reproducible=True)
    sj = job.sheets[0]
    solid = [place(job.parts[pl.part].material, pl) for pl in sj.sheet.placements]
    leads = [c for c in sj.toolpath.contours if c.lead_in is not None]
    kinds = {c.kind for c in leads}
    assert {"outline", "cutout", "hole"} <= kinds
    for c in leads:
        seg = LineString([c.lead_in, c.points[0]])
        assert seg.length <= 2.0 + 1e-9
        if c.kind == "outline":
            assert seg.length <= 0.4 * m.sheet.gap + 1e-9
        assert all(s.distance(Point(c.lead_in)) > 0 for s in solid)  # pierced in scrap
    for c in sj.toolpath.contours:
        if c.kind == "outline":
            pts = np.vstack([c.points, c.points[:1]])
            seg = np.linalg.norm(np.diff(pts, axis=0), axis=1)
            assert seg[c.segments_off].sum() == pytest.approx(3 * 0.8, rel=1e-6)
        if c.closed and c.op == "cut":  # the overcut retraces 1 mm of the ring past its start
            path, _ = c.path()
            ring = LineString(np.vstack([c.points, c.points[:1]]))
            tail = path[-(len(path) - len(c.points) - 1 - (c.lead_in is not None)) - 1:]
            assert LineString(tail).length == pytest.approx(1.0, rel=1e-6)
            assert max(ring.distance(Point(q)) for q in tail) < 1e-6
    moves = parse_gcode(sj.gcode)
    assert all(mv.power == 0 for mv in moves if mv.rapid)
    cut = sum(np.hypot(mv.end[0] - mv.start[0], mv.end[1] - mv.start[1]) for mv in moves if mv.power > 0)
    assert cut == pytest.approx(sj.toolpath.cut_length, rel=1e-4)
    write_job(job, tmp_path)
    doc = ezdxf.readfile(tmp_path / "sheet-01.dxf")
    assert len(doc.modelspace().query("LWPOLYLINE[layer=='CUT']")) > 0


def test_route_improvement_never_lengthens_and_keeps_every_contour():
    """2-opt on a stage's route: the same contours (open ones possibly run the other way),
    travel never longer than the greedy route, and on scattered dash lines clearly shorter."""
    from cam.prepare import Contour
    from cam.route import improved_route
    from cam.toolpath import travel_length

    rng = np.random.default_rng(3)
    for trial in range(5):
        starts = rng.uniform(0, 300, (60, 2))
        route = [Contour("perforate", np.vstack([p, p + rng.uniform(-15, 15, 2)]), False, "p")
                 for p in starts]
        route += [Contour("hole", p + 2 * np.c_[np.cos(t), np.sin(t)], True, "p")
                  for p, t in zip(rng.uniform(0, 300, (20, 2)), [np.linspace(0, 6, 8)] * 20)]
        better = improved_route(list(route), np.zeros(2))
        assert travel_length(better) <= travel_length(route) + 1e-9
        key = lambda c: tuple(np.round(np.sort(c.points, axis=0).ravel(), 9))  # noqa: E731
        assert sorted(map(key, better)) == sorted(map(key, route))
    assert travel_length(better) < 0.7 * travel_length(route)  # a random order: 2-opt must gain a lot


def _arcs(lines):
    """(centre, radius, clockwise) of every G2/G3 line, re-read from the G-code."""
    st, out = ParserState(), []
    for ln in lines:
        ws = words(strip(ln)) or []
        nxt, _ = execute_block(st, ws)
        ij = dict((k, v) for k, v in ws if k in "IJ")
        if nxt.motion in (2, 3) and ij:
            (x, y) = st.pos
            c = (x + ij["I"], y + ij["J"])
            out.append((c, float(np.hypot(x - c[0], y - c[1])), nxt.motion == 2, st.pos == nxt.pos))
        st = nxt
    return out


def test_holes_are_true_arcs_in_the_gcode(job):
    """Every screw hole is one full G2/G3 circle about its centre at the kerfed radius,
    checked by re-reading the G-code; the chords the reader makes of it stay on the circle;
    a machine without arcs gets the polygon instead."""
    from dataclasses import replace as dc_replace

    from cam.gcode import gcode_lines

    sj = job.sheets[0]
    holes = [c for c in sj.toolpath.contours if c.kind == "hole"]
    arcs = [a for a in _arcs(sj.gcode) if a[3]]  # the full circles
    assert len(arcs) == len(holes) * job.material.cut.passes > 0
    centres = np.array([h.circle[:2] for h in holes])
    matched = set()
    for c, r, _, _ in arcs:  # each circle about a hole's centre, at its radius (G-code keeps 3 decimals)
        k = int(np.argmin(np.linalg.norm(centres - c, axis=1)))
        assert np.linalg.norm(centres[k] - c) < 0.002 and abs(holes[k].circle[2] - r) < 0.002
        matched.add(k)
    assert len(matched) == len(holes)
    chords = [m for m in parse_gcode(sj.gcode) if m.power > 0]
    for (cx, cy), r, _, _ in arcs[:5]:
        near = [m for m in chords if abs(np.hypot(m.end[0] - cx, m.end[1] - cy) - r) < 0.01]
        assert len(near) > 16  # the circle is cut in many short chords, not one line
    flat = gcode_lines(sj.toolpath, job.material, dc_replace(job.machine, arcs=False), job.summary.sheet_mm)
    assert not _arcs(flat) and len(flat) > len(sj.gcode)


@pytest.mark.slow
def test_a_one_sheet_job_is_given_the_whole_budget(monkeypatch):
    """A job that surely fits one sheet gets all the seconds the user gave to its one strip
    (it used to get 85 % of them), measured on the reproducible clock."""
    import cam.nesting as nesting
    import cam.strip

    # the clock's seconds are what is checked: sparrow need not spend 200,000 evaluations on each
    monkeypatch.setattr(cam.strip, "EVALUATIONS_PER_SECOND", 20_000)

    asked = []
    real, real_from = nesting.solve, nesting.solve_from

    def spy(ids, shapes, height, gap, rot, seconds, seed):
        asked.append(seconds)
        return real(ids, shapes, height, gap, rot, seconds, seed)

    def spy_from(ids, shapes, height, gap, rot, seconds, seed, start=None):
        asked.append(seconds)
        return real_from(ids, shapes, height, gap, rot, seconds, seed, start=start)

    monkeypatch.setattr(nesting, "solve", spy)
    monkeypatch.setattr(nesting, "solve_from", spy_from)
    shapes = {f"s{i}": box(0, 0, 50, 30) for i in range(4)}
    sheets = nesting.nest_sheets(shapes, (1000.0, 500.0), gap=5.0, margin=5.0, seconds=7.0, reproducible=True)
    assert len(sheets) == 1 and asked == [pytest.approx(7.0)]
    # with no budget given, a short first solve that fits them on one sheet is the answer
    # (issue 33: the main job spent 20 s tightening the offcut of its one sheet); a smaller
    # default budget keeps the test short, the rule is the same
    monkeypatch.setattr(nesting, "BUDGET", 8.0)
    asked.clear()
    sheets = nesting.nest_sheets(shapes, (1000.0, 500.0), gap=5.0, margin=5.0, reproducible=True)
    assert len(sheets) == 1 and asked == [pytest.approx(nesting.FIRST_SHARE * nesting.BUDGET)]
    # ... and when it does not fit them, the rest of the budget goes on as before
    asked.clear()
    many = {f"b{i}": box(0, 0, 300, 200) for i in range(9)}  # 12 % of a sheet each: two sheets
    sheets = nesting.nest_sheets(many, (1000.0, 500.0), gap=5.0, margin=5.0, reproducible=True)
    assert len(sheets) == 2 and asked[0] == pytest.approx(nesting.FIRST_SHARE * nesting.BUDGET) and len(asked) > 1


@pytest.mark.slow
def test_a_first_strip_that_all_but_fits_one_sheet_is_shrunk_on_to_it(monkeypatch):
    """A first strip a few per cent longer than the sheet is not cut into sheets at once:
    sparrow goes on from that layout with most of the budget left (issue 33: 40 parts on 2
    sheets, the second 1 % full, where sparrow's strip on the same evaluations fitted one;
    benchmarks/nest.py (d) measures it). Every fresh solve of all the parts is made to come
    out 4 % long; the going-on gets the parts on one sheet and the sheets are never packed
    (mutation: ONE_MORE_SHARE 0 goes to packing sheets)."""
    import cam.nesting as nesting
    import cam.strip

    monkeypatch.setattr(cam.strip, "EVALUATIONS_PER_SECOND", 20_000)  # the clock's seconds are what is checked

    calls, combs = [], []
    real_from, real_pack = nesting.solve_from, nesting.pack_sheets

    def first_too_long(ids, shapes, height, gap, rot, seconds, seed, start=None):
        width, placed, raw = real_from(ids, shapes, height, gap, rot, seconds, seed, start=start)
        calls.append((seconds, start is not None))
        return (1.04 * 990.0 if start is None and len(ids) == 6 else width), placed, raw

    def pack(*args, **kw):
        combs.append(args[3])  # the sheet count
        return real_pack(*args, **kw)

    monkeypatch.setattr(nesting, "solve_from", first_too_long)
    monkeypatch.setattr(nesting, "pack_sheets", pack)
    monkeypatch.setattr(nesting, "BUDGET", 10.0)  # the default budget's rule, shorter
    shapes = {f"s{i}": box(0, 0, 200, 100) for i in range(6)}
    sheets = nesting.nest_sheets(shapes, (1000.0, 500.0), gap=5.0, margin=5.0, reproducible=True)
    assert len(sheets) == 1 and len(sheets[0].placements) == 6 and not combs
    assert calls[1][1] and calls[1][0] == pytest.approx(nesting.ONE_MORE_SHARE * (0.85 * 10.0 - calls[0][0]))
    monkeypatch.setattr(nesting, "ONE_MORE_SHARE", 0.0)
    nesting.nest_sheets(shapes, (1000.0, 500.0), gap=5.0, margin=5.0, reproducible=True)
    assert combs == [1]


def test_one_pass_per_panel_power(job):
    """A laser whose power is set on its panel cuts a sheet in one pass per power: all the
    engraving first, then the rest in the order the precedence rule gave it."""
    from cam.toolpath import power_passes

    sj = job.sheets[0]
    powers = {"engrave": 15.0, "perforate": 60.0, "cut": 60.0}
    tp = power_passes(sj.toolpath, powers)
    ops = [c.op for c in tp.contours]
    k = ops.count("engrave")
    assert 0 < k < len(ops) and set(ops[:k]) == {"engrave"} and "engrave" not in ops[k:]
    rest = [c for c in sj.toolpath.contours if c.op != "engrave"]
    assert [id(c) for c in tp.contours[k:]] == [id(c) for c in rest]  # the order the rule gave
    changes = sum(1 for a, b in zip(tp.contours, tp.contours[1:]) if powers[a.op] != powers[b.op])
    before = sum(1 for a, b in zip(sj.toolpath.contours, sj.toolpath.contours[1:]) if powers[a.op] != powers[b.op])
    assert changes == 1 < before
    assert power_passes(sj.toolpath, {"engrave": 30.0, "perforate": 30.0, "cut": 30.0}).contours == \
        sj.toolpath.contours  # one power: nothing moves


def test_feeds_the_usb_board_cannot_run_are_refused_by_name():
    from dataclasses import replace

    from cam.job import check_feeds

    m = load_material("cardstock-0.3-k40")
    board = load_machine("lihuiyu-m2nano")
    check_feeds(m, board)
    fast = replace(m, engrave=replace(m.engrave, speed=20000.0))
    with pytest.raises(InputError, match=r"\[engrave\] speed = 20000 mm/min, but the board of lihuiyu-m2nano runs"):
        check_feeds(fast, board)
    check_feeds(fast, load_machine("grbl-1.1-laser"))  # GRBL caps the feed itself
    slow = replace(m, cut=replace(m.cut, speed=20.0))
    with pytest.raises(InputError, match=r"\[cut\] speed = 20 mm/min, but the board of lihuiyu-m2nano runs 24–14400"):
        check_feeds(slow, board)
    from drivers.lihuiyu.codes import MAX_FEED, MIN_FEED

    assert (board.min_feed, board.max_feed) == (MIN_FEED, MAX_FEED)  # the profile says what the codec can encode


def test_a_part_moved_off_the_last_sheet_is_shrunk_on_when_a_hair_too_long(monkeypatch):
    """Emptying the last sheet: a layout that comes out a hair longer than the sheet is
    handed back to sparrow to shrink on from where it is (a warm start), rather than dropped."""
    import cam.nesting as nesting
    from cam.placement import Placement

    usable = (100.0, 100.0)
    shapes = {f"q{i}": box(0, 0, 45, 45) for i in range(4)} | {"c": box(0, 0, 30, 30)}
    corners = [(0.0, 0.0), (55.0, 0.0), (0.0, 55.0), (55.0, 55.0)]  # 10 mm gaps: "c" fits no gap
    full = nesting.NestedSheet(0, 110.0, 110.0, tuple(Placement(f"q{i}", 0.0, (x + 5, y + 5))
                                                   for i, (x, y) in enumerate(corners)), 105.0)
    last = nesting.NestedSheet(1, 110.0, 110.0, (Placement("c", 0.0, (5.0, 5.0)),), 40.0)
    calls = []

    def sparrow(ids, shapes_, height, gap, rot, seconds, seed, start=None):
        calls.append(start)
        width = 100.4 if start is None else 99.0  # a hair too long, then shrunk to fit
        return width, [Placement(i, 0.0, (0.0, 0.0)) for i in ids], "layout"

    monkeypatch.setattr(nesting, "solve_from", sparrow)
    token = nesting.use_clock(nesting.Clock(reproducible=True))  # the clock at 0 s of a 30 s budget
    try:
        out = nesting._empty_last_sheet([full, last], shapes, usable, 0.0, 5.0, None, 0, 30.0, None)
    finally:
        token.var.reset(token)
    assert calls == [None, "layout"]  # the second call starts from the first's layout
    assert len(out) == 1 and {p.part for p in out[0].placements} == set(shapes)


@pytest.mark.parametrize("sheets_long,full,short_last", [
    (2.98, 3, False),  # a 5 % margin per sheet would plan 3 full sheets and a 4th for the smallest parts
    (3.05, 3, False),  # a quick strip a hair over 3 lengths: sparrow given the time fits 3
    (2.10, 2, False),
    (3.25, 3, True),  # past the slack: 3 full sheets and a short last one, the smallest parts kept for it
    (2.50, 2, True),
])
def test_sheet_plan_aims_for_the_strips_count(sheets_long, full, short_last):
    """The sheets planned from the strip of every part never outnumber the strip's count;
    within STRIP_SLACK of one sheet fewer, that count is aimed for, every part shared out."""
    from cam.nesting import STRIP_SLACK, sheet_plan

    area, w = 6.8e6, 2480.0
    got, last = sheet_plan(sheets_long * w, w, area)
    assert got == full and (last > 0) == short_last
    assert last < area / full  # the last sheet is the short one
    count = int(np.ceil(sheets_long))
    if sheets_long <= (1 + STRIP_SLACK) * int(sheets_long):
        count -= 1
    assert got + (last > 0) <= count
    assert sheet_plan(0.9 * w, w, area) == (0, area)  # under one sheet: no full sheet planned


def test_parts_use_the_sheet_up_to_its_margin():
    """sparrow keeps its separation from the strip's edges too; the strip is widened by it so
    that a sheet's usable room is all the margin leaves: two 100 mm squares with the gap
    between them fill a sheet exactly (with 5 mm more all round they needed a second sheet)."""
    from cam.nesting import nest_sheets
    from cam.strip import edge_slack

    gap, margin = 5.0, 10.0
    slack = edge_slack(gap)
    shapes = {"a": box(0, 0, 100, 100), "b": box(0, 0, 100, 100)}
    sheet = (200 + gap + 2 * margin + slack, 100 + 2 * margin + slack)
    sheets = nest_sheets(shapes, sheet, gap=gap, margin=margin, rotations="fixed", seconds=1.0, reproducible=True)
    assert len(sheets) == 1
    placed = [place(shapes[p.part], p) for p in sheets[0].placements]
    room = box(margin, margin, sheet[0] - margin, sheet[1] - margin)
    assert all(room.contains(p) for p in placed) and placed[0].distance(placed[1]) >= gap - 1e-9
    assert min(p.bounds[1] for p in placed) < margin + 1.0  # down to the margin, not a gap inside it


def test_the_sheet_dxf_is_sound_as_ezdxf_audits_it_and_cuts_what_the_toolpath_cuts(tmp_path, job):
    """The polylines are written as raw group codes (issue 33: 10x faster): ezdxf's own audit
    finds nothing to fix, every handle is unique and below $HANDSEED, every entity is owned
    by the modelspace, and the cut geometry read back is the toolpath's, run for run."""
    from cam.sheet_files import _lit_runs, layer_of

    write_job(job, tmp_path)
    doc = ezdxf.readfile(tmp_path / "sheet-01.dxf")
    audit = doc.audit()
    assert not audit.errors and not audit.fixes, (audit.errors, audit.fixes)
    msp = doc.modelspace()
    handles = [e.dxf.handle for e in doc.entitydb.values()]
    assert len(handles) == len(set(handles))
    assert max(int(h, 16) for h in handles) < int(doc.header["$HANDSEED"], 16)
    assert all(e.dxf.owner == msp.layout_key for e in msp)
    got = sorted((e.dxf.layer, e.closed, tuple(map(tuple, np.round(e.get_points("xy"), 9))))
                 for e in msp.query("LWPOLYLINE") if e.dxf.layer != "SHEET")
    want = []
    for c in job.sheets[0].toolpath.contours:
        if c.circle is not None and c.segments_off is None and c.lead_in is None:
            continue
        closed = c.closed and c.segments_off is None
        runs = [c.points] if closed else _lit_runs(c)
        want += [(layer_of(c), closed, tuple(map(tuple, np.round(np.asarray(r, float), 9)))) for r in runs]
    assert got == sorted(want) and len(got) > 100


def _svg_arc_centre(x1, y1, x2, y2, r, large, sweep):
    """The centre of an SVG arc of radius r from its endpoints and flags (SVG 1.1, F.6.5)."""
    xp, yp = (x1 - x2) / 2, (y1 - y2) / 2
    sign = 1.0 if large != sweep else -1.0
    coef = sign * np.sqrt(max(r * r - xp * xp - yp * yp, 0.0) / (xp * xp + yp * yp))
    return coef * yp + (x1 + x2) / 2, -coef * xp + (y1 + y2) / 2


def test_holes_with_lead_ins_stay_true_circles_in_every_file(tmp_path):
    """Issue 32: with lead-ins, holes became 41-gons in the DXF and SVG and the overcut was
    in the G-code only. Now every hole is a CIRCLE / <circle>, its lead-in a line from the
    G-code's pierce point to where its arc starts, and its overcut an arc ending where the
    G-code's last arc of the hole ends, on the hole's own circle (mutation: a flipped SVG
    sweep puts the arc's centre off the hole's)."""
    import re as _re
    import xml.etree.ElementTree as ET
    from dataclasses import replace as dc_replace

    from cam.parts import parts_from_data
    from tests.cam.conftest import part_record

    parts = parts_from_data({"parts": [part_record(i, seed=i) for i in range(3)]})
    m = dc_replace(load_material("cardstock-0.3"), lead_in=2.0, overcut=1.0)
    job = make_job(parts, m, load_machine(m.machine), seconds=1, seed=1, reproducible=True)
    write_job(job, tmp_path)
    sj = job.sheets[0]
    # the G-code's holes: pierce (G0), lead-in end (G1), full circle, overcut end (last arc)
    holes, cur = [], None
    for ln in sj.gcode:
        if ln.startswith("; contour") and " hole " in ln + " ":
            cur = []
            holes.append(cur)
        elif ln.startswith("; contour"):
            cur = None
        elif cur is not None:
            cur.append(tuple(float(v) for v in _re.findall(r"[XY](-?[\d.]+)", ln)[:2]))
    assert holes and all(len(h) == 4 for h in holes)
    msp = ezdxf.readfile(tmp_path / "sheet-01.dxf").modelspace()
    circles = msp.query("CIRCLE[layer=='HOLES']")
    arcs = msp.query("ARC[layer=='HOLES']")
    lines = msp.query("LINE[layer=='HOLES']")
    assert len(circles) == len(arcs) == len(lines) == len(holes)
    assert not msp.query("LWPOLYLINE[layer=='HOLES']")
    lead = {(round(e.dxf.start[0], 3), round(e.dxf.start[1], 3)): e for e in lines}
    for pierce, entry, _, end in holes:
        e = lead[pierce]
        assert np.allclose((e.dxf.end.x, e.dxf.end.y), entry, atol=2e-3)
        arc = min(arcs, key=lambda a: min(np.hypot(a.start_point.x - entry[0], a.start_point.y - entry[1]),
                                          np.hypot(a.end_point.x - entry[0], a.end_point.y - entry[1])))
        ends = [(arc.start_point.x, arc.start_point.y), (arc.end_point.x, arc.end_point.y)]
        assert any(np.allclose(p, end, atol=2e-3) for p in ends) and any(np.allclose(p, entry, atol=2e-3) for p in ends)
    svg = ET.parse(tmp_path / "sheet-01.svg").getroot()
    ns = "{http://www.w3.org/2000/svg}"
    g = next(x for x in svg.iter(f"{ns}g") if x.get("id") == "HOLES")
    h = sj.sheet.height
    centres = [(float(c.get("cx")), float(c.get("cy")), float(c.get("r"))) for c in g.iter(f"{ns}circle")]
    assert len(centres) == len(holes) and len(list(g.iter(f"{ns}line"))) == len(holes)
    for p in g.iter(f"{ns}path"):
        x1, y1, r, _, _, large, sweep, x2, y2 = (float(v) for v in _re.findall(r"-?[\d.]+", p.get("d")))
        cx, cy = _svg_arc_centre(x1, y1, x2, y2, r, large, sweep)
        assert min(np.hypot(cx - a, cy - b) for a, b, _ in centres) < 2e-3
        assert any(np.allclose((x2, h - y2), end, atol=2e-3) for *_, end in holes)
