"""Tuck corners cut back at vertices: tucks folded halfway between their faces (as a folder
guesses) clear each other there, and the cut tucks are still tucks that carry their bolts
(oracles: fabrication — the fold-back from the written files)."""

import json

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from shapely.geometry import Polygon

from sfs.unfold import unfolding
from sfs.unfold.files import part_record
from sfs.unfold.foldback import fold_back
from sfs.unfold.options import UnfoldOptions
from sfs.unfold.tuck import etm_halves
from sfs.unfold.unfolding import unfold
from tests.surfaces import hardware_clearance, saddle


def _triangulated_saddle(n, size, k):
    from sfs.surface import Surface

    q = saddle(n, size, k)
    F = q.face_vertices.reshape(-1, 4)
    tri = np.concatenate([F[:, [0, 1, 2]], F[:, [0, 2, 3]]]).ravel()
    return Surface(q.vertices, tri, np.arange(0, len(tri) + 1, 3), np.full((len(tri) // 3, 2), -1), 0)


def _folded(u, s):
    records = json.loads(json.dumps([part_record(p, 3.4) for p in u.parts]))  # as parts.json holds them
    return records, fold_back(records, s.vertices)


def test_cut_corners_clear_the_tucks_folded_halfway(monkeypatch):
    """A triangulated saddle (degree-6 vertices): folded halfway, tucks at a shared vertex
    cut into each other unless their corners are cut back; cut, none do."""
    s = _triangulated_saddle(8, 420.0, 1 / 420.0)
    opts = UnfoldOptions(patterns=2, parts=3, max_size=(2000.0, 2000.0))
    u = unfold(s, opts)
    records, fb = _folded(u, s)
    assert u.report.cut_corners > 0
    assert fb.worst_mm < 1e-4 and fb.collision_count == 0 and fb.halfway_collision_count == 0
    assert hardware_clearance(records) >= opts.bolt_clearance - 1e-6
    # the mutation: no corner cut
    monkeypatch.setattr(unfolding, "cut_vertex_corners", lambda s, topo, layouts, opts, fractions=None: (list(layouts), 0))
    _, bare = _folded(unfold(s, opts), s)
    assert bare.halfway_collision_count > 0


@settings(max_examples=4, deadline=None)
@given(st.integers(5, 8), st.floats(0.0015, 0.003), st.booleans())
def test_cut_tucks_are_mirror_halves_inside_the_uncut_ones(n, k, triangles):
    s = _triangulated_saddle(n, 400.0, k) if triangles else saddle(n, 400.0, k=k)
    u = unfold(s, UnfoldOptions(patterns=1, parts=2, max_size=(2000.0, 2000.0)))
    for lay in u.patterns:
        for i in range(len(lay.tucks)):
            U_f, V_f, V_g, U_g = lay.etm[i]
            Um, Vm = (U_f + U_g) / 2, (V_f + V_g) / 2
            half_f, half_g = etm_halves(lay, i)
            # each valley end on the mid-line, between its ends and in order
            for q in half_f[[3, 2]]:
                t = np.dot(q - Um, Vm - Um) / np.dot(Vm - Um, Vm - Um)
                assert np.linalg.norm(Um + t * (Vm - Um) - q) < 1e-9 and -1e-9 <= t <= 1 + 1e-9
            assert np.dot(half_f[2] - half_f[3], Vm - Um) > 0
            # inside the uncut half, convex, and the second half its mirror image
            assert Polygon([U_f, V_f, Vm, Um]).buffer(1e-7).covers(Polygon(half_f))
            assert Polygon(half_f).convex_hull.area == pytest.approx(Polygon(half_f).area, rel=1e-9)
            d = (Vm - Um) / np.linalg.norm(Vm - Um)
            mirror = Um + (2 * np.outer((half_f - Um) @ d, d) - (half_f - Um))
            assert np.allclose(mirror, half_g[[3, 2, 1, 0]], atol=1e-7)


def test_tucks_crossing_away_from_a_vertex_are_cut_clear(monkeypatch):
    """The built-in bridge at 620 mm: two deep tucks behind one face meet halfway along their
    planes' crossing line (5.6 mm), not at a vertex; a corner cut takes that stretch off one
    of them, and no tuck loses its last bolt to a cut."""
    from sfs.design import DesignOptions, design
    from sfs.examples import example

    s = design(example("bridge"), DesignOptions(size=620.0)).solutions[0].surface
    u = unfold(s, UnfoldOptions())
    records, fb = _folded(u, s)
    assert fb.worst_mm < 1e-4 and fb.collision_count == 0 and fb.halfway_collision_count == 0
    assert hardware_clearance(records) >= UnfoldOptions().bolt_clearance - 1e-6
    monkeypatch.setattr(unfolding, "cut_crossing_corners", lambda s, topo, layouts, part_of, opts: (list(layouts), 0, []))
    bare = unfold(s, UnfoldOptions())
    _, fb_bare = _folded(bare, s)
    assert fb_bare.halfway_collision_count >= 1 and fb_bare.halfway_collisions[0].depth_mm > 2.0
    assert u.report.cut_corners > bare.report.cut_corners
    assert u.report.unbolted_count <= bare.report.unbolted_count


def test_a_cut_that_takes_a_tucks_last_bolt_is_refused():
    """No cut on the surfaces measured has needed the rule yet, so it is shown directly on
    30 mm tucks: a valley end moved a little keeps the bolt, moved far it would not."""
    from sfs.unfold.bolts import etm_bolts
    from sfs.unfold.corner_cuts import _Ends, _keeps_a_bolt
    from sfs.unfold.polymesh import poly_topology

    s = saddle(8, 240.0, k=0.002)
    opts = UnfoldOptions(patterns=1, parts=2, max_size=(2000.0, 2000.0))
    layouts = list(unfold(s, opts).patterns)
    ends = _Ends(s, poly_topology(s), layouts)
    for i, (li, k) in enumerate(ends.keys):
        assert len(etm_bolts(layouts[li].etm[k], opts.bolt_clearance, opts.bolt_spacing)[0]) >= 1
        ends.t[i] = (0.0, 1.0)
        assert _keeps_a_bolt(ends, i, 0, 0.02, opts) and _keeps_a_bolt(ends, i, 1, 0.98, opts)
        assert not _keeps_a_bolt(ends, i, 0, 0.95, opts)


def test_halfway_planes_are_cleared_by_slits_where_asked():
    """The bridge with --subdivide 2x2: one pair of deep tucks still meets folded halfway
    after the cuts. By default the chosen planes clear it, and slitting it for a folder's
    guess alone would cost a fifth pattern, so it is not slit (the assembly sheet gives the
    angles); --flap-planes halfway slits it, and then nothing meets halfway."""
    from sfs.design import DesignOptions, design
    from sfs.examples import example

    s = design(example("bridge"), DesignOptions(size=620.0, subdivide=(2, 2))).solutions[0].surface
    u = unfold(s, UnfoldOptions())
    _, fb = _folded(u, s)
    assert len(u.patterns) == 4 and not u.report.reslit_edges
    assert fb.collision_count == 0 and fb.halfway_collision_count >= 1
    h = unfold(s, UnfoldOptions(flap_planes="halfway"))
    _, fb = _folded(h, s)
    assert h.report.reslit_edges and fb.collision_count == 0 and fb.halfway_collision_count == 0


def test_stacked_tucks_are_cut_so_the_part_folds_from_flat_clear(monkeypatch):
    """A 6 x 6 saddle as one part: at its degree-4 vertices the tucks of opposite edges fold
    into planes a few degrees apart, their wedges overlapping seen across them. Folded they
    clear each other, stacked; on the way from flat (the folding simulation, from the part's
    FOLD file) they meet unless a corner is cut back as if they lay in one plane."""
    from sfs.unfold import corner_cuts
    from sfs.unfold.fold_files import part_fold
    from sfs.unfold.folding import folding_paths

    s = saddle(6, 300.0, k=0.004)
    opts = UnfoldOptions(patterns=1, parts=1, max_size=(2000.0, 2000.0))

    def folded_from_flat():
        u = unfold(s, opts)
        records, fb = _folded(u, s)
        assert fb.worst_mm < 1e-4 and fb.collision_count == 0
        [path], _ = folding_paths([part_fold(r, s.vertices) for r in records], rounds=0)
        return u, path

    u, path = folded_from_flat()
    assert path.contact_at is None and path.end_mm < 1e-3
    # the mutation: only tucks in exactly one plane cut so
    monkeypatch.setattr(corner_cuts, "STACKED_DEG", 1e-4)
    bare, met = folded_from_flat()
    assert met.contact_at is not None and met.contact[0][:1] == met.contact[1][:1] == "t"
    assert u.report.cut_corners > bare.report.cut_corners and u.report.material_overhead < bare.report.material_overhead


def test_stacked_wedges_overlap_whichever_way_they_lie():
    """Two tuck wedges at one vertex in planes 30 degrees apart: B's edge seen inside A's
    wedge (the configuration the bridge 2x2 left meeting on the way), each side inside the
    other's (opposite edges), and B turned away (no overlap)."""
    from sfs.unfold.corner_cuts import _overlapping

    ba, da = np.array([1.0, 0.0, 0.0]), np.array([0.0, 0.0, -1.0])  # A's edge, and into A
    n = np.cross(ba, da)

    def wedge_b(edge_deg, opening):  # B's edge at edge_deg in A's frame, B's plane tilted 30 degrees
        e = np.radians(edge_deg)
        bb = np.cos(e) * ba + np.sin(e) * da
        p = opening * (-np.sin(e) * ba + np.cos(e) * da)
        return bb, np.cos(np.radians(30)) * p + np.sin(np.radians(30)) * n

    sin30 = np.sin(np.radians(30.0))
    alpha_a, alpha_b = np.radians(93.0), np.radians(80.8)
    bb, db = wedge_b(65.0, 1.0)  # B opens on from its edge, away from A's edge
    phi_a, phi_b = _overlapping(sin30, ba, da, bb, db, alpha_a, alpha_b)
    assert np.degrees(phi_a) == pytest.approx(65.0, abs=0.5), "A's side must stop short of B's edge"
    assert 0 < phi_b < alpha_b
    bb, db = wedge_b(160.0, -1.0)  # opposite edges, the wedges swinging toward each other
    assert _overlapping(sin30, ba, da, bb, db, alpha_a, alpha_b) is not None
    bb, db = wedge_b(120.0, 1.0)  # beyond A's wedge, opening away from it
    assert _overlapping(sin30, ba, da, bb, db, alpha_a, alpha_b) is None
    assert _overlapping(np.sin(np.radians(60.0)), ba, da, *wedge_b(65.0, 1.0), alpha_a, alpha_b) is None


@pytest.mark.slow
def test_tucks_stacked_by_the_chosen_planes_are_cut_too(monkeypatch):
    """The bridge with --subdivide 2x2: the plane search lays tucks 221 and 222 against the
    backs of their faces, 32 degrees apart and overlapping, where halfway they were not
    stacked. The corners cut again in the chosen planes clear their way from flat; cut only
    for the halfway planes (the mutation), the part holding both meets there."""
    from sfs.design import DesignOptions, design
    from sfs.examples import example
    from sfs.unfold import corner_cuts
    from sfs.unfold.fold_files import part_fold
    from sfs.unfold.folding import folding_paths

    s = design(example("bridge"), DesignOptions(size=620.0, subdivide=(2, 2))).solutions[0].surface

    def contacts():
        records, fb = _folded(unfold(s, UnfoldOptions()), s)
        assert fb.collision_count == 0 and fb.worst_mm < 1e-4
        paths, _ = folding_paths([part_fold(r, s.vertices) for r in records], rounds=0)
        return [{c[:-1] for c in p.contact} for p in paths]

    assert {"t221", "t222"} not in contacts()
    halfway_only = corner_cuts.cut_vertex_corners
    monkeypatch.setattr(unfolding, "cut_vertex_corners",
                        lambda s, topo, layouts, opts, fractions=None: halfway_only(s, topo, layouts, opts))
    assert {"t221", "t222"} in contacts()
