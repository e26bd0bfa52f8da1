"""The assembly plan and sheet, from the written parts: every seam bolted once, when its
second part arrives; the bill counts what the holes need; the sheet prints with a picture
and a table on every pattern's page and every crease's angle on the drawings."""

import copy
import json
import math
import re

import numpy as np
import pytest

from sfs.unfold.assembly import assembly_plan, bolt_length
from sfs.unfold.files import write_unfolding
from sfs.unfold.options import UnfoldOptions
from sfs.unfold.unfolding import unfold
from tests.browser import print_pdf
from tests.surfaces import saddle


@pytest.fixture(scope="module")
def written(tmp_path_factory):
    out = tmp_path_factory.mktemp("assembly")
    u = unfold(saddle(8, 400.0), UnfoldOptions(patterns=2, parts=4))
    write_unfolding(u, out, 3.4)
    return out, json.loads((out / "parts.json").read_text())["parts"]


def _plan_holds(plan, parts):
    """Every seam between two parts of a pattern is bolted exactly once, in the step that
    adds the second of its parts, to parts already built; every part is added once."""
    pattern_of = {p["id"]: p["pattern"] for p in parts}
    seam_parts = {}
    for p in parts:
        for sm in p["seams"]:
            if sm["with"] != p["id"]:
                seam_parts.setdefault(sm["id"], set()).update({p["id"], sm["with"]})
    for pa in plan.patterns:
        built, bolted = set(), []
        for st in pa.steps:
            if st.part in built or not set(st.joins) <= built or (built and not st.joins):
                return False
            for sid in st.seams:
                if seam_parts[sid] != {st.part} | (seam_parts[sid] & built) or not seam_parts[sid] & built:
                    return False
            built.add(st.part)
            bolted += st.seams
        inside = {s for s, ps in seam_parts.items() if all(pattern_of[x] == pa.pattern for x in ps)}
        if built != set(pa.parts) or sorted(bolted) != sorted(inside):
            return False
    return True


def test_every_seam_is_bolted_once_when_its_second_part_arrives(written):
    _, parts = written
    plan = assembly_plan(parts)
    assert _plan_holds(plan, parts)
    holes = sum(len(p["screws"]) for p in parts)
    assert plan.bill.bolts == holes // 2 == plan.bill.nuts and plan.bill.washers == holes
    assert plan.bill.bolt_length_mm == 6 and bolt_length(1.5) == 8  # 2 sheets, 2 washers, a nut, a thread
    assert {s.part for s in plan.joining} == {"pattern 1", "pattern 2"} and plan.joining[1].seams


def test_the_plan_check_catches_a_seam_bolted_too_early(written):
    """Mutation: two steps swapped, so a part is bolted to one not yet built."""
    _, parts = written
    plan = assembly_plan(parts)
    bad = copy.deepcopy(plan)
    steps = bad.patterns[0].steps
    steps[0], steps[-1] = steps[-1], steps[0]
    assert not _plan_holds(bad, parts)


def _pages(pdf):
    import pypdf

    return [(p.extract_text(), len(p.images)) for p in pypdf.PdfReader(pdf).pages]


def _tiles(part):
    """How many 1:1 pages a part's drawing takes (its outline and the drawing's margin)."""
    from sfs.unfold.assembly_sheet import PAGE_MM
    from sfs.unfold.part_drawing import PAD

    span = np.ptp(np.asarray(part["outline"], float), axis=0) + 2 * PAD
    return math.ceil(span[0] / PAGE_MM[0]) * math.ceil(span[1] / PAGE_MM[1])


def _sheet_holds(pages, parts):
    """A cover with the bill and the fold-angle convention; per pattern a page with its
    folded view (every part named), parts table and building order, a page of how each part
    folds (the strip of pictures, every part's order), its building steps six to a page,
    its parts' drawings four to a page with a fold angle per crease, then each part at 1:1
    with the scale bar."""
    patterns = sorted({p["pattern"] for p in parts})
    per = {k: [p for p in parts if p["pattern"] == k] for k in patterns}
    want = 1 + sum(2 + math.ceil(len(ps) / 6) + math.ceil(len(ps) / 4) + sum(map(_tiles, ps)) for ps in per.values())
    if len(pages) != want:
        return False
    cover = pages[0][0]
    if "assembly sheet" not in cover or "screws" not in cover or "Reading a fold angle" not in cover:
        return False
    i = 1
    for k, mine in per.items():
        text = pages[i][0]
        if f"Pattern {k}:" not in text or "Building order" not in text or "seams" not in text:
            return False
        folding, pictures = pages[i + 1]
        if "folding each part" not in folding or pictures < 1 or not all(p["id"] in folding for p in mine):
            return False
        i += 1
        steps = "".join(pages[i + 1 + j][0] for j in range(math.ceil(len(mine) / 6)))
        if steps.count("Step ") != len(mine):
            return False
        i += 1 + math.ceil(len(mine) / 6)
        flat = math.ceil(len(mine) / 4)
        angles = sum(pages[i + j][0].count("°") for j in range(flat))  # one per crease
        if angles != sum(len(p["folds"]) for p in mine):
            return False
        i += flat
        for p in mine:
            for _ in range(_tiles(p)):
                if f"{p['id']} (pattern {k}) at 1:1" not in pages[i][0] or "50 mm" not in pages[i][0]:
                    return False
                i += 1
    return True


@pytest.mark.browser
def test_the_assembly_sheet_prints_a_picture_and_a_table_per_pattern(written, tmp_path):
    out, parts = written
    html = (out / "assembly.html").read_text()
    assert html.count('class="folded view"') == len({p["pattern"] for p in parts})
    print_pdf(out / "assembly.html", tmp_path / "sheet.pdf", tmp_path / "profile")
    assert _sheet_holds(_pages(tmp_path / "sheet.pdf"), parts)
    # mutation: a pattern's building steps left out are caught
    broken = tmp_path / "broken.html"
    broken.write_text(re.sub(r'<section class="page"><h2>Pattern 1, building steps</h2>.*?</section>', "", html,
                             count=1, flags=re.S))
    print_pdf(broken, tmp_path / "broken.pdf", tmp_path / "profile")
    assert not _sheet_holds(_pages(tmp_path / "broken.pdf"), parts)


def test_seams_with_no_bolts_are_named_on_the_sheet(written, tmp_path):
    """A seam no bolt closes is listed by id with its two parts and length, in the bill and
    on the sheet (issue 32: the sheet only counted them). One seam of the written kit is
    made boltless on both sides; the plan reads it from the records (mutation: the count
    without the list leaves the sheet silent)."""
    from sfs.unfold.assembly_sheet import write_assembly_sheet

    out, parts = written
    parts = json.loads(json.dumps(parts))  # a copy: the fixture is shared
    first = next(sm for p in parts for sm in p["seams"] if sm["with"] != p["id"])
    for p in parts:
        for sm in p["seams"]:
            if sm["id"] == first["id"]:
                sm["bolts"] = 0
    plan = assembly_plan(parts)
    loose = plan.bill.unbolted
    assert [u.seam for u in loose] == [first["id"]] and plan.bill.unbolted_seams == 1
    owner = next(p["id"] for p in parts if first in p["seams"])
    assert sorted(loose[0].parts) == sorted([owner, first["with"]])
    assert assembly_plan(json.loads((out / "parts.json").read_text())["parts"]).bill.unbolted == []
    vertices = np.array(saddle(8, 400.0).vertices)
    sheet = tmp_path / "assembly.html"
    write_assembly_sheet(sheet, parts, vertices, plan, 3.4)
    html = sheet.read_text()
    section = html.split("Seams with no bolts", 1)[1].split("<h2>", 1)[0]
    length = np.linalg.norm(vertices[first["edge"][0]] - vertices[first["edge"][1]])
    assert f"<td>{first['id']}</td>" in section and first["with"] in section and f"{length:.0f}" in section


def _own_tuck_holes(part):
    """Holes of a part record cut in tucks whose two halves are both on it, read from the
    polygons (a tuck split by a seam between parts carries that seam's bolts)."""
    from shapely.geometry import Point, Polygon

    halves = {}
    for r in part["regions"]:
        if r["kind"] == "tuck":
            halves.setdefault(r["id"][:-1], []).append(Polygon(r["polygon"]).buffer(1e-6))
    whole = [g for v in halves.values() if len(v) == 2 for g in v]
    return sum(1 for h in part["screws"] if any(g.covers(Point(h)) for g in whole))


def test_every_bolt_of_a_pattern_is_in_its_building_steps(written):
    """Tucks and seams that close within a part are bolted as it is folded, in its step; the
    steps' bolts add up to the pattern's, counted from the holes."""
    _, parts = written
    plan = assembly_plan(parts)
    by_id = {p["id"]: p for p in parts}
    for pa in plan.patterns:
        assert sum(st.bolts + st.tuck_bolts + st.closing_bolts for st in pa.steps) == pa.bolts
        for st in pa.steps:
            assert 2 * st.tuck_bolts == _own_tuck_holes(by_id[st.part])
    assert any(st.tuck_bolts for pa in plan.patterns for st in pa.steps), "some tucks are bolted within a part"
    # a seam between two parts of a pattern made a seam of one part with itself (the
    # other part's side moved onto it): its bolts close as that part is folded
    pa = plan.patterns[0]
    st = next(s for s in pa.steps if s.seams)
    sid = st.seams[0]
    recs = copy.deepcopy(parts)
    a = next(p for p in recs if p["id"] == st.part)
    b = next(p for p in recs if any(sm["id"] == sid for sm in p["seams"]) and p["id"] != st.part)
    mine = next(sm for sm in a["seams"] if sm["id"] == sid)
    theirs = next(sm for sm in b["seams"] if sm["id"] == sid)
    b["seams"].remove(theirs)
    b["screws"] = b["screws"][:len(b["screws"]) - theirs["bolts"]]
    a["seams"].append({**theirs, "with": a["id"]})
    mine["with"] = a["id"]
    a["screws"] = a["screws"] + a["screws"][:theirs["bolts"]]
    moved = assembly_plan(recs)
    step = next(s for p in moved.patterns for s in p.steps if s.part == a["id"])
    assert sid in step.closes and step.closing_bolts == mine["bolts"]
    assert sid not in [s for p in moved.patterns for x in p.steps for s in x.seams]
    sheet_text = __import__("sfs.unfold.assembly_sheet", fromlist=["_step_text"])._step_text(step)
    assert sid in sheet_text and "Fold" in sheet_text
