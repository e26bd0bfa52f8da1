"""Engraved marks, checked on what the laser gets: the parts.json written by unfold, read by
cam and turned into contours (oracles.md → "Patterns and parts": labels)."""

import json
import re
from collections import Counter

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from shapely.geometry import LineString, Polygon
from shapely.ops import unary_union

import sfs.unfold.marks as marks
from cam.parts import read_parts
from cam.prepare import prepare_part
from profiles import load_material
from sfs.design import DesignOptions, design
from sfs.examples import example
from sfs.unfold.files import write_unfolding
from sfs.unfold.unfolding import unfold


def _bridge_folder(tmp_path):
    surface = design(example("bridge"), DesignOptions(size=620.0)).solutions[0].surface
    u = unfold(surface)
    write_unfolding(u, tmp_path, 3.4, 0.5)
    return tmp_path


@pytest.fixture(scope="module")
def bridge(tmp_path_factory):
    folder = _bridge_folder(tmp_path_factory.mktemp("marks"))
    return folder, json.loads((folder / "parts.json").read_text())


def _engraving_problems(folder):
    """Per part: engraved glyphs outside the part, across a crease, or on a hole or slot."""
    profile = load_material("stainless-0.5")
    written = {p["id"]: p for p in json.loads((folder / "parts.json").read_text())["parts"]}
    problems = []
    for part in read_parts(folder / "parts.json"):
        pp = prepare_part(part, profile)
        glyphs = [Polygon(c.points).buffer(0) for c in pp.contours if c.kind == "engrave"]
        cuts = unary_union([Polygon(c.points).buffer(0.5) for c in pp.contours if c.kind in ("hole", "perforate")])
        folds = unary_union([LineString(f["points"]).buffer(0.5) for f in written[part.id]["folds"]])
        inner = part.polygon.buffer(-0.5)
        for g in glyphs:
            if not inner.contains(g) or g.intersects(cuts) or g.intersects(folds):
                problems.append(part.id)
    return problems


def test_engraving_clear_of_creases_holes_and_edges(bridge):
    folder, data = bridge
    assert sum(len(p["labels"]) for p in data["parts"]) > 100
    assert _engraving_problems(folder) == []


def test_engraving_check_catches_marks_placed_blindly(tmp_path, monkeypatch):
    """Mutation: marks placed without looking at creases and holes fail the check above."""
    real = marks.place_marks
    monkeypatch.setattr("sfs.unfold.parts.place_marks",
                        lambda outline, creases, holes, r, requests, clearance: real(
                            outline, [], np.zeros((0, 2)), r, requests, clearance))
    assert _engraving_problems(_bridge_folder(tmp_path)) != []


def test_seam_ids_name_the_edge_on_both_sides(bridge):
    _, data = bridge
    seen = Counter()
    for p in data["parts"]:
        ids = [m.group(1) for lb in p["labels"] if (m := re.fullmatch(r"S(\d+)( .*)?", lb["text"]))]
        assert len(ids) == len(set(ids)), f"{p['id']} repeats a seam id"
        seen.update(ids)
    assert seen and set(seen.values()) == {2}  # every seam id on both sides of its cut


def test_every_crease_says_which_way_it_folds(bridge):
    folder, data = bridge
    report = json.loads((folder / "report.json").read_text())
    assert report["unplaced_mark_count"] == 0
    for p in data["parts"]:
        letters = [lb for lb in p["labels"] if lb["text"] in ("V", "M")]
        assert len(letters) == len(p["folds"])
        for f in p["folds"]:
            line = LineString(f["points"])
            d = np.subtract(*f["points"][::-1][:2])
            want = "V" if f["kind"] == "valley" else "M"
            near = [lb for lb in letters if lb["text"] == want and line.distance(
                LineString([lb["at"], lb["at"]]).centroid) < 3 * lb["height"]
                and abs(np.sin(np.arctan2(d[1], d[0]) - np.radians(lb["angle"]))) < 1e-6]
            assert near, f"{p['id']}: no {want} along the crease at {f['points'][0]}"
        assert p["labels"][0]["text"].startswith(p["id"])


@settings(max_examples=300, deadline=None)
@given(st.text(alphabet="0123456789ABCDEFGHIJKLMNOPQRSTUVWXYZ-. fily", min_size=1, max_size=12))
def test_text_extent_from_the_glyphs_is_the_text_paths(text):
    """The extent read off the laid-out glyphs' boxes, to the last bit what matplotlib's
    TextPath of the whole string gives (its vertices' extent), where both can say: strings
    of the label alphabet put together from their pairs' layouts (kerning pair by pair),
    others (here with the ligatures fi, fl, ff) shaped whole."""
    from sfs.unfold.marks import _extent_by_glyphs, _extent_by_path

    fast = _extent_by_glyphs(text)
    assert fast is not None
    if text.strip():
        assert fast == _extent_by_path(text)
    else:
        assert fast == (0.0, 0.0)  # only spaces: no glyph drawn


def test_every_part_of_the_trial_piece_says_which_side_is_up(tmp_path, monkeypatch):
    """Issue 32: 4 of the trial piece's 28 parts were engraved without "UP" (a full-size name
    was taken over a smaller one with its side) and the report said every mark was placed.
    Now the name tries every size and face before dropping "UP", and a drop is reported
    (mutation: the largest face only, sizes before wordings, drops it again, and the report
    counts it)."""
    from sfs.examples import example_design

    size, sub = example_design("piece")
    surface = design(example("piece"), DesignOptions(size=size, subdivide=sub)).solutions[0].surface
    u = unfold(surface)
    names = [p.labels[0].text for p in u.parts]
    assert len(names) == 28 and all(n == f"{p.id} UP" for n, p in zip(names, u.parts)), names
    assert u.report.unplaced_mark_count == 0

    real = marks.MarkRequest
    monkeypatch.setattr("sfs.unfold.parts.MarkRequest",
                        lambda *a, **k: real(*a, **{**k, "wording_first": False, "anchors": ()}))
    worse = unfold(surface)
    dropped = [p.id for p in worse.parts if not p.labels[0].text.endswith(" UP")]
    assert dropped and worse.report.unplaced_mark_count >= len(dropped)
    assert all(f"{pid}: no room for the mark UP of {pid}" in worse.report.unplaced_marks for pid in dropped)


@settings(max_examples=50, deadline=None)
@given(st.lists(st.tuples(st.sampled_from(["S12 P3-4", "V", "M", "P1-7 UP", "S3"]),
                          st.floats(-2e3, 2e3), st.floats(-2e3, 2e3), st.floats(1.0, 8.0)), min_size=1, max_size=6),
       st.floats(-np.pi, np.pi))
def test_mark_boxes_made_together_are_mark_box_corner_for_corner(marks, angle):
    """The boxes a chunk of candidates is tested with are the ones placed: the array-made
    boxes equal mark_box's, every corner to the bit (mutation: width and height swapped)."""
    from sfs.unfold.marks import _mark_boxes, mark_box

    chunk = [(t, np.array([x, y]), h) for t, x, y, h in marks]
    for (text, at, h), box in zip(chunk, _mark_boxes(chunk, angle)):
        assert np.array_equal(np.asarray(box.exterior.coords), np.asarray(mark_box(text, at, h, angle).exterior.coords))
