"""The assembly sheet as Chromium lays it out (issue 32): on the trial piece and the lattice
piece no label's ink — engraved labels, crease kinds and angles, part names in the folded
views — covers another's or a hole; each building step has its view with every built part
named; the 1:1 pages are at one millimetre a millimetre. The ink boxes are the browser's
own measure of the glyphs it draws, through each text's transform, not the placer's
estimate."""

import json
import subprocess
import sys

import pytest
import shapely
from shapely.geometry import Point, Polygon

from tests.browser import webdriver

PIECES = {
    "trial": ["--example", "piece"],
    "lattice": ["--example", "lattice:3x3x1", "--subdivide", "2x2", "--patch", "0.5", "--size", "833"],
}

_LAYOUT_JS = """
// the ink of every text: its glyphs' extent as the browser measures them (canvas measureText,
// same font), placed by the text's own box (getBBox: the em box from the baseline) and
// carried through its transform into the svg's units
const full = [...document.querySelectorAll('svg.full, svg.scale')].map(s => ({
  cls: s.getAttribute('class'), px_per_unit: s.getScreenCTM().a, width_px: s.getBoundingClientRect().width,
  viewbox_w: s.viewBox.baseVal.width}));
const ctx = document.createElement('canvas').getContext('2d');
const out = [];
const drawings = [...document.querySelectorAll('svg.part, svg.folded')];
for (const svg of drawings) {  // drawn 12 px a unit: text is laid out in whole pixels
  svg.style.width = (12 * svg.viewBox.baseVal.width) + 'px';
  svg.style.height = (12 * svg.viewBox.baseVal.height) + 'px';
}
for (const svg of drawings) {
  const inv = svg.getScreenCTM().inverse();
  const texts = [...svg.querySelectorAll('text')].map(t => {
    const b = t.getBBox(), m = inv.multiply(t.getScreenCTM()), cs = getComputedStyle(t);
    const k = parseFloat(t.getAttribute('font-size')) / 100;
    ctx.font = `${cs.fontWeight} 100px ${cs.fontFamily}`;
    const mt = ctx.measureText(t.textContent);
    const base = b.y + k * mt.fontBoundingBoxAscent;
    const x0 = b.x - k * mt.actualBoundingBoxLeft, x1 = b.x + k * mt.actualBoundingBoxRight;
    const y0 = base - k * mt.actualBoundingBoxAscent, y1 = base + k * mt.actualBoundingBoxDescent;
    return {cls: t.getAttribute('class'), text: t.textContent,
            em: [b.height, k * (mt.fontBoundingBoxAscent + mt.fontBoundingBoxDescent)],
            box: [[x0, y0], [x1, y0], [x1, y1], [x0, y1]].map(([x, y]) => [m.a * x + m.c * y + m.e,
                                                                             m.b * x + m.d * y + m.f])};
  });
  const holes = [...svg.querySelectorAll('circle.hole')].map(c => [c.cx.baseVal.value, c.cy.baseVal.value,
                                                                   c.r.baseVal.value]);
  const title = svg.querySelector('title');
  out.push({cls: svg.getAttribute('class'), title: title ? title.textContent : '', texts, holes});
}
return {svgs: out, full, px_per_mm: 96 / 25.4};
"""


@pytest.fixture(scope="module", params=sorted(PIECES))
def piece(request, tmp_path_factory):
    """A piece designed and unfolded through the CLI as a user would, and the sheet's layout
    read back from Chromium."""
    d = tmp_path_factory.mktemp(request.param)
    for args in (["design", *PIECES[request.param], "--no-preview", "-o", str(d / "design")],
                 ["unfold", str(d / "design" / "surface.obj"), "-o", str(d / "unfold")]):
        r = subprocess.run([sys.executable, "-m", "sfs_cam", *args], capture_output=True, text=True)
        assert r.returncode == 0, r.stderr
    return d / "unfold", layout(d / "unfold" / "assembly.html", tmp_path_factory.mktemp("chromium"))


def layout(html, profile):
    driver = webdriver(profile)
    try:
        driver.get(html.as_uri())
        return driver.execute_script(_LAYOUT_JS)
    finally:
        driver.quit()


def overlaps(svg, slack=0.01):
    """Pairs (text, text) and (text, hole) whose areas share more than ``slack`` (mm²)."""
    boxes = [Polygon(t["box"]) for t in svg["texts"]]
    holes = [Point(x, y).buffer(r, 16) for x, y, r in svg["holes"]]
    tree = shapely.STRtree(boxes)
    bad = []
    for i, j in zip(*tree.query(boxes, predicate="intersects")):
        if i < j and boxes[i].intersection(boxes[j]).area > slack:
            bad.append((svg["texts"][i]["text"], svg["texts"][j]["text"]))
    for h in holes:
        bad += [(svg["texts"][i]["text"], "hole") for i in tree.query(h, predicate="intersects")
                if boxes[i].intersection(h).area > slack]
    return bad


@pytest.mark.browser
def test_no_label_covers_another_or_a_hole(piece):
    _, found = piece
    drawings = [s for s in found["svgs"] if s["cls"] == "part"]
    assert drawings and all(any(t["cls"] == "crease" for t in s["texts"]) for s in drawings)
    # the ink is placed by the em box: the browser's box and the font's measure agree
    for s in found["svgs"]:
        for t in s["texts"]:
            assert t["em"][0] == pytest.approx(t["em"][1], rel=0.04), t
    bad = {i: overlaps(s) for i, s in enumerate(found["svgs"])}
    assert not any(bad.values()), {i: b[:3] for i, b in bad.items() if b}


@pytest.mark.browser
def test_every_step_has_its_view_with_every_built_part_named(piece):
    out, found = piece
    plan = json.loads((out / "assembly.json").read_text())["plan"]
    steps = [s for s in found["svgs"] if s["title"].startswith("step ")]
    assert len(steps) == sum(len(pa["steps"]) for pa in plan["patterns"])
    k = 0
    for pa in plan["patterns"]:
        built = []
        for st in pa["steps"]:
            built.append(st["part"])
            names = sorted(t["text"] for t in steps[k]["texts"] if t["cls"] == "name")
            assert names == sorted(built), (pa["pattern"], st["part"])
            k += 1


@pytest.mark.browser
def test_the_full_size_pages_print_a_millimetre_a_millimetre(piece):
    out, found = piece
    parts = json.loads((out / "parts.json").read_text())["parts"]
    full = [s for s in found["full"] if s["cls"] == "full"]
    assert len(full) >= len(parts)
    for s in found["full"]:
        assert s["px_per_unit"] == pytest.approx(found["px_per_mm"], rel=1e-3)
    bar = next(s for s in found["full"] if s["cls"] == "scale")
    assert bar["width_px"] == pytest.approx(62 * found["px_per_mm"], rel=1e-3)


def test_the_overlap_check_sees_a_label_over_another():
    """Mutation: a crease label moved onto an engraved one, and one onto a hole, are caught."""
    svg = {"texts": [{"text": "S3 P1-7", "box": [[0, 0], [20, 0], [20, 6], [0, 6]]},
                     {"text": "M 84°", "box": [[15, 2], [30, 2], [30, 7], [15, 7]]},
                     {"text": "V 90°", "box": [[40, 0], [52, 0], [52, 5], [40, 5]]}],
           "holes": [[53, 2.5, 1.7]]}
    assert overlaps(svg) == [("S3 P1-7", "M 84°"), ("V 90°", "hole")]
    svg["texts"][1]["box"] = [[20.5, 0], [30, 0], [30, 5], [20.5, 5]]
    svg["holes"] = [[56, 2.5, 1.7]]
    assert overlaps(svg) == []
