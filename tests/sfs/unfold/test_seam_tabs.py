"""Seam tabs: a seam too short for flanges is closed by a square tab hinged on one face and
lapped onto the face across, one bolt through both. The bolt's two holes must meet in 3D,
wherever the face across lies in its own pattern's frame."""

import re

import numpy as np
import pytest
from shapely.geometry import Point, Polygon

from sfs.surface import Surface
from sfs.unfold.creases import face_pose
from sfs.unfold.options import UnfoldOptions
from sfs.unfold.polymesh import poly_topology
from sfs.unfold.seam_tabs import seam_tab

OPTS = UnfoldOptions()
CLEAR = OPTS.bolt_clearance  # 4.5 mm for M3 on 0.5 mm steel


def _two_faces(length=20.0, depth_f=30.0, depth_g=30.0, dihedral_deg=35.0, turn_deg=40.0, shift=(100.0, 50.0)):
    """Faces f = (0, 1, 2, 3) and g = (1, 0, 4, 5) sharing the edge 0 → 1 along x, g tilted
    up by ``dihedral_deg``; flat: f as it lies, g laid out turned and shifted (as if in
    another pattern)."""
    c, s = np.cos(np.radians(dihedral_deg)), np.sin(np.radians(dihedral_deg))
    V = np.array([[0, 0, 0], [length, 0, 0], [length, depth_f, 0], [0, depth_f, 0],
                  [0, -depth_g * c, depth_g * s], [length, -depth_g * c, depth_g * s]], float)
    fv = np.array([0, 1, 2, 3, 1, 0, 4, 5])
    surf = Surface(V, fv, np.array([0, 4, 8]), np.full((2, 2), -1), 0)
    flat_f = V[[0, 1, 2, 3], :2]
    g_iso = np.array([[length, 0], [0, 0], [0, -depth_g], [length, -depth_g]])
    t = np.radians(turn_deg)
    R = np.array([[np.cos(t), -np.sin(t)], [np.sin(t), np.cos(t)]])
    flat = np.vstack([flat_f, g_iso @ R.T + np.asarray(shift)])
    return surf, poly_topology(surf), flat


def _the_edge(topo):
    return int(np.flatnonzero(topo.edge_faces[:, 1] >= 0)[0])


def _hole_3d(surf, flat, face, point):
    """Where a flat point of ``face`` (its pattern's frame) lies on the surface."""
    fo = surf.face_offsets
    R, t = face_pose(flat[fo[face]:fo[face + 1]], surf.vertices[surf.face_vertices[fo[face]:fo[face + 1]]])
    return R[:, :2] @ point + t


def test_the_tab_lies_on_the_face_across_and_its_holes_meet():
    surf, topo, flat = _two_faces()
    e = _the_edge(topo)
    tab = seam_tab(surf, topo, flat, e, [[], []], OPTS)
    assert tab is not None and {tab.face, tab.onto} == {0, 1}
    sq = Polygon(tab.polygon)
    assert sq.area == pytest.approx((2 * CLEAR) ** 2) and sq.is_valid
    # the hinge on the edge, the square outside the carrier's face (beside it, where the face across unfolds)
    carrier = Polygon(flat[4 * tab.face:4 * tab.face + 4])
    assert carrier.intersection(sq).area < 1e-9
    assert carrier.exterior.distance(Point((tab.polygon[0] + tab.polygon[1]) / 2)) < 1e-9
    # folded: the tab's hole, carried across the edge into the face across, is that face's hole
    a3 = _hole_3d(surf, flat, tab.face, tab.polygon[0])
    b3 = _hole_3d(surf, flat, tab.face, tab.polygon[1])
    onto_ring = surf.vertices[surf.face_vertices[4 * tab.onto:4 * tab.onto + 4]]
    into = onto_ring.mean(axis=0) - (a3 + b3) / 2
    axis = (b3 - a3) / np.linalg.norm(b3 - a3)
    into -= np.dot(into, axis) * axis
    expected = (a3 + b3) / 2 + CLEAR * into / np.linalg.norm(into)
    got = _hole_3d(surf, flat, tab.onto, tab.hole_onto)
    assert np.linalg.norm(got - expected) < 1e-9
    # and that hole keeps the hardware's clearance from the face's other sides (here 30 mm off)
    assert np.linalg.norm(got - (a3 + b3) / 2) == pytest.approx(CLEAR)


def test_steel_in_the_way_moves_the_tab_to_the_other_side():
    """Where the carrier's own steel covers the tab's place at every station, the other part
    carries it (mutation: ignoring ``steel`` leaves it on the first side)."""
    surf, topo, flat = _two_faces()
    e = _the_edge(topo)
    first = seam_tab(surf, topo, flat, e, [[], []], OPTS)
    side = int(np.flatnonzero(topo.edge_faces[e] == first.face)[0])
    steel = [[], []]
    steel[side] = [Polygon(first.polygon).buffer(30.0)]
    moved = seam_tab(surf, topo, flat, e, steel, OPTS)
    assert moved is not None and moved.face == first.onto and moved.onto == first.face


def test_a_face_too_narrow_for_the_square_takes_no_tab():
    """The square must lie whole on the face across, its hole clear of that face's far side:
    a face 8 mm deep takes none (9 mm needed); both faces 8 mm deep: no tab at all. An edge
    shorter than the square takes none either."""
    surf, topo, flat = _two_faces(depth_g=8.0)
    tab = seam_tab(surf, topo, flat, _the_edge(topo), [[], []], OPTS)
    assert tab is not None and tab.onto == 0  # carried by the narrow face, onto the deep one
    surf, topo, flat = _two_faces(depth_f=8.0, depth_g=8.0)
    assert seam_tab(surf, topo, flat, _the_edge(topo), [[], []], OPTS) is None
    surf, topo, flat = _two_faces(length=2 * CLEAR - 0.5)
    assert seam_tab(surf, topo, flat, _the_edge(topo), [[], []], OPTS) is None


@pytest.fixture(scope="module")
def bridge_2x2():
    from sfs.design import DesignOptions, design
    from sfs.examples import example

    return design(example("bridge"), DesignOptions(size=620.0, subdivide=(2, 2))).solutions[0].surface


@pytest.mark.slow
def test_the_bridge_2x2_seams_too_short_for_flanges_are_tabbed(bridge_2x2, tmp_path):
    """The bridge --subdivide 2x2 has two seams of 19.7 and 20.5 mm that no flange's bolt
    fits (issue 31: they were left joined by nothing). Each now gets a tab; read back from
    the written parts.json, every seam between parts is joined, every tab's hole meets the
    hole of the face it laps onto, nothing collides, and the assembly sheet says to fold the
    tab. Mutations of the written file: a lapped face's hole 1 mm off is a 1 mm gap; the
    hole left out leaves bolts without partners."""
    import copy
    import json

    from sfs.unfold.assembly import assembly_plan
    from sfs.unfold.files import write_unfolding
    from sfs.unfold.foldback import fold_back
    from sfs.unfold.unfolding import unfold

    u = unfold(bridge_2x2, UnfoldOptions(fit_counts=True))
    out = tmp_path / "kit"
    r = write_unfolding(u, out, OPTS.hole)
    assert r.seam_tabs == 2 and r.unbolted_count == 0
    parts = json.loads((out / "parts.json").read_text())["parts"]
    seams = [sm for p in parts for sm in p["seams"]]
    assert all(sm["join"] in ("flanges", "tab") and sm["bolts"] >= 1 for sm in seams)
    tab_ids = sorted({sm["id"] for sm in seams if sm["join"] == "tab"})
    assert len(tab_ids) == 2
    fb = fold_back(parts, bridge_2x2.vertices)
    assert fb.unpaired_holes == 0 and fb.max_hole_pair_gap_mm < 1e-4 and fb.collision_count == 0
    assert fb.hole_pairs == r.bolts // 2
    # the face each tab laps onto: the part across holds one hole more than its flaps carry
    carrier = next(p for p in parts if any(rg["kind"] == "tab" for rg in p["regions"]))
    tab = next(rg for rg in carrier["regions"] if rg["kind"] == "tab")
    onto_part = next(sm["with"] for sm in carrier["seams"] if sm["join"] == "tab")
    moved = copy.deepcopy(parts)
    onto = next(p for p in moved if p["id"] == onto_part)
    from sfs.unfold.foldback import _holes_on_faces, _holes_on_flaps

    lapped = _holes_on_faces(onto, len(_holes_on_flaps(onto)))
    assert lapped, tab["id"]
    k = next(i for i, h in enumerate(onto["screws"]) if np.allclose(h, lapped[0][1]))
    onto["screws"][k] = [onto["screws"][k][0] + 1.0, onto["screws"][k][1]]
    assert fold_back(moved, bridge_2x2.vertices).max_hole_pair_gap_mm > 0.9
    del onto["screws"][k]
    assert fold_back(moved, bridge_2x2.vertices).unpaired_holes > 0
    plan = assembly_plan(parts)
    assert plan.bill.tab_seams == tab_ids and plan.bill.unbolted_seams == 0
    sheet = (out / "assembly.html").read_text()
    for t in tab_ids:
        assert re.search(rf"Fold the tabs? of [^.]*\b{t}\b[^.]* flat onto the face across", sheet), t


@pytest.mark.slow
def test_a_seam_nothing_joins_is_an_error_naming_it(bridge_2x2, monkeypatch):
    """Where no tab fits either (here: made so), the unfold stops with one error naming the
    seam, its parts and length; --allow-unjoined writes it and the report lists it."""
    from sfs.unfold import parts as parts_module
    from sfs.unfold.unfolding import unfold
    from sfs_base.errors import GeometryError

    monkeypatch.setattr(parts_module, "seam_tab", lambda *a, **k: None)
    with pytest.raises(GeometryError, match=r"2 seams are joined by nothing \(first: S\d+ on edge \(\d+, \d+\) "
                                            r"of P\d-\d / P\d-\d, 19\.7 mm\)"):
        unfold(bridge_2x2, UnfoldOptions(fit_counts=True))
    u = unfold(bridge_2x2, UnfoldOptions(fit_counts=True, allow_unjoined=True))
    assert u.report.seam_tabs == 0 and sum("no room for a tab" in x for x in u.report.unbolted) == 2
