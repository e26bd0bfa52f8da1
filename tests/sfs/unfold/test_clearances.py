"""Clearances between folded pieces that share no vertex: the exact polygon distance agrees
with a dense sampling of both polygons (an independent measure: nearest sampled points), and
pieces closer than their steel needs (two doubled tucks: one sheet each side of the middle
plane) are named, whatever the depth test lets pass."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.spatial import cKDTree

from sfs.unfold.clearances import _padded, half_thickness, polygon_distances, tight_pairs
from sfs.unfold.collisions import collisions


def _square(centre, normal, size=10.0, spin=0.0):
    n = np.asarray(normal, float)
    n /= np.linalg.norm(n)
    a = np.cross(n, [1.0, 0.0, 0.0] if abs(n[0]) < 0.9 else [0.0, 1.0, 0.0])
    a /= np.linalg.norm(a)
    b = np.cross(n, a)
    ang = spin + np.arange(4) * np.pi / 2
    return np.asarray(centre, float) + size / 2 * (np.cos(ang)[:, None] * a + np.sin(ang)[:, None] * b)


def _sampled_distance(A, B, n=4000, seed=0):
    rng = np.random.default_rng(seed)

    def pts(P):
        u, v = rng.random(n), rng.random(n)
        flip = u + v > 1
        u[flip], v[flip] = 1 - u[flip], 1 - v[flip]
        tri = rng.integers(1, len(P) - 1, n)  # a fan of a convex ring (equal-area enough for a bound)
        a, b, c = P[0], P[tri], P[tri + 1]
        edges = np.concatenate([P[i] + np.linspace(0, 1, n // 4)[:, None] * (P[(i + 1) % len(P)] - P[i])
                                for i in range(len(P))])
        return np.vstack([a + u[:, None] * (b - a) + v[:, None] * (c - a), edges])

    return float(cKDTree(pts(B)).query(pts(A))[0].min())


coord = st.floats(-20, 20, allow_nan=False)


@settings(max_examples=60, deadline=None)
@given(st.tuples(coord, coord, coord), st.tuples(coord, coord, coord), st.tuples(coord, coord, coord),
       st.tuples(coord, coord, coord), st.floats(0, 3), st.floats(0, 3))
def test_the_exact_distance_agrees_with_dense_samples(ca, na, cb, nb, sa, sb):
    """Never more than the sampled distance (a sample pair is a pair of points of the two),
    and within the samples' spacing of it."""
    if np.linalg.norm(na) < 1e-3 or np.linalg.norm(nb) < 1e-3:
        return
    A, B = _square(np.divide(ca, 4), na, spin=sa), _square(np.divide(cb, 4), nb, spin=sb)
    exact = float(polygon_distances(_padded([A, B])[:1], _padded([A, B])[1:])[0])
    sampled = _sampled_distance(A, B)
    assert exact <= sampled + 1e-9
    assert sampled - exact < 0.6  # 4,000 points a square of 100 mm², 1,000 a side


def test_parallel_tucks_a_sheet_apart_are_tight_and_two_sheets_apart_clear():
    """Two tucks (each two sheets of 0.5 mm) lying 0.6 mm apart, sharing no vertex, touch
    nowhere by the depth test, but their steel overlaps by 0.4 mm; 1.1 mm apart they clear.
    Sharing a vertex, they are the depth test's business (mutation: the half thickness of a
    face for a tuck would let 0.6 pass as 0.5 + 0.25 ... needs 1.0)."""
    A = _square([0, 0, 0], [0, 0, 1])
    for gap, tight in ((0.6, True), (1.1, False)):
        flaps = {"t1": (A, (1, 2)), "t7": (A + [0, 0, gap], (3, 4))}
        assert not collisions(flaps, {}, 0.5)
        got = tight_pairs(flaps, {}, 0.5)
        assert bool(got) == tight, gap
        if tight:
            assert got[0].gap_mm == np.float64(gap) or abs(got[0].gap_mm - gap) < 1e-9
            assert got[0].need_mm == 1.0
    flaps = {"t1": (A, (1, 2)), "t7": (A + [0, 0, 0.6], (2, 4))}
    assert not tight_pairs(flaps, {}, 0.5)
    assert half_thickness("t3", 0.5) == 0.5 and half_thickness("s3", 0.5) == 0.5
    assert half_thickness("f3", 0.5) == 0.25 and half_thickness("b3", 0.5) == 0.25


def test_a_face_needs_less_than_a_tuck():
    """A tuck 0.8 mm off a face clears it (needs 0.5 + 0.25), 0.7 mm does not."""
    F = _square([0, 0, 0], [0, 0, 1], size=40)
    for gap, tight in ((0.8, False), (0.7, True)):
        got = tight_pairs({"t5": (_square([0, 0, gap], [0, 0, 1]), (8, 9))}, {"f2": (F, (0, 1, 2, 3))}, 0.5)
        assert bool(got) == tight and (not got or got[0].need_mm == 0.75)


def test_crossing_pieces_that_share_no_vertex_collide_however_shallow():
    """A tuck whose corner runs 0.2 mm through another that shares no vertex with it: under
    the sheet's 0.5 mm, which pieces meeting at a vertex may graze by, but these have no
    corner to meet at (the issue's lattice pair crossed by 0.527 mm over 1.16 mm): a
    collision, and their distance is 0. Sharing a vertex, the same crossing passes the
    depth test (mutation: the clearance for every pair reads none)."""
    A = _square([0, 0, 0], [0, 0, 1])  # a diamond, corners 5 mm out on the x and y axes
    B = _square([4.8, 0, 0], [1, 0, 0])  # upright, in the plane x = 4.8
    hits = collisions({"t1": (A, (1, 2)), "t9": (B, (5, 6))}, {}, 0.5)
    assert len(hits) == 1 and 0.1 < hits[0].depth_mm < 0.2  # 0.2 mm in, 0.14 from the nearer side
    assert not collisions({"t1": (A, (1, 2)), "t9": (B, (2, 6))}, {}, 0.5)
    got = tight_pairs({"t1": (A, (1, 2)), "t9": (B, (5, 6))}, {}, 0.5)
    assert got and got[0].gap_mm == 0.0


@pytest.mark.slow
def test_the_planes_keep_the_doubled_sheet_apart_on_the_bridge_2x2(monkeypatch):
    """The bridge --subdivide 2x2 by default: with the clearance in the plane search no two
    pieces sharing no vertex come closer than their steel needs, and nothing collides; the
    search as it was (no clearance weight, and pieces sharing no vertex let graze by the
    sheet like those that share one) leaves 13 tight pairs (two of them tucks crossing
    before the corner cuts counted such crossings too)."""
    from sfs.design import DesignOptions, design
    from sfs.examples import example
    from sfs.unfold import tuck_planes
    from sfs.unfold.files import part_record
    from sfs.unfold.foldback import fold_back
    from sfs.unfold.options import UnfoldOptions
    from sfs.unfold.unfolding import unfold

    s = design(example("bridge"), DesignOptions(size=620.0, subdivide=(2, 2))).solutions[0].surface

    def folded():
        u = unfold(s, UnfoldOptions(fit_counts=True, allow_unjoined=True))
        return fold_back([part_record(p, 3.4) for p in u.parts], s.vertices)

    fb = folded()
    assert fb.tight_pair_count == 0 and fb.collision_count == 0
    monkeypatch.setattr(tuck_planes, "TIGHT_WEIGHT", 0.0)
    monkeypatch.setattr(tuck_planes, "APART_MM", 0.5)
    before = folded()
    assert before.tight_pair_count >= 5
