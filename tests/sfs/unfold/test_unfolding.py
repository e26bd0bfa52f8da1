"""Patterns and parts: the oracles of oracles.md → "Patterns and parts"."""

import numpy as np
import pytest
from shapely.ops import unary_union

from sfs import examples as ex
from sfs.labyrinth import labyrinths
from sfs.reciprocal import reciprocal
from sfs.surface import Surface, shellular_surface
from sfs.tets import tetrahedralise
from sfs.unfold.bolts import etm_bolts
from sfs.unfold.files import part_record
from sfs.unfold.foldback import fold_back
from sfs.unfold.options import UnfoldOptions
from sfs.unfold.tuck import _convex
from sfs.unfold.unfolding import unfold
from sfs_base.errors import InputError, NeedsScale
from tests.surfaces import saddle


def sfs_surface(scale=400.0):
    lab = labyrinths(tetrahedralise(ex.lattice(2, 2, 1)))
    form, _ = reciprocal(lab.complex, size=scale)
    return shellular_surface(lab.complex, lab.colours, form)


@pytest.fixture(scope="module")
def hp():
    s = saddle()
    return s, unfold(s, UnfoldOptions(patterns=4, parts=7))


def test_counts_and_limits(hp):
    s, u = hp
    assert len(u.patterns) == 4 and len(u.parts) == 28
    assert sorted(np.concatenate([p.faces for p in u.parts]).tolist()) == list(range(s.n_faces))
    for rp in u.report.patterns:
        assert rp.fits
    assert u.report.bolts == sum(len(p.screws) for p in u.parts) > 0
    assert u.report.material_overhead > 0


def test_faces_congruent_and_positive(hp):
    s, u = hp
    fo, fv = s.face_offsets, s.face_vertices
    for lay in u.patterns:
        for f in lay.faces.tolist():
            P = lay.flat[fo[f]:fo[f + 1]]
            Q = s.vertices[fv[fo[f]:fo[f + 1]]]
            dP = np.linalg.norm(P[:, None] - P[None], axis=2)
            dQ = np.linalg.norm(Q[:, None] - Q[None], axis=2)
            assert np.abs(dP - dQ).max() < 1e-9
            x, y = P.T
            assert 0.5 * np.sum(x * np.roll(y, -1) - np.roll(x, -1) * y) > 0


def test_etms_are_isosceles_trapezoids(hp):
    s, u = hp
    for lay in u.patterns:
        q = lay.etm
        Uf, Vf, Vg, Ug = q[:, 0], q[:, 1], q[:, 2], q[:, 3]
        L = np.linalg.norm(s.vertices[lay.tuck_uv[:, 1]] - s.vertices[lay.tuck_uv[:, 0]], axis=1)
        assert np.allclose(np.linalg.norm(Vf - Uf, axis=1), L) and np.allclose(np.linalg.norm(Vg - Ug, axis=1), L)
        bu, bv = Ug - Uf, Vg - Vf
        cross = bu[:, 0] * bv[:, 1] - bu[:, 1] * bv[:, 0]
        assert np.abs(cross).max() < 1e-7 * (np.linalg.norm(bu, axis=1) * np.linalg.norm(bv, axis=1)).max()
        assert np.allclose(np.linalg.norm(Vg - Uf, axis=1), np.linalg.norm(Vf - Ug, axis=1))
        axis = (Vf + Vg) / 2 - (Uf + Ug) / 2
        assert np.abs(np.einsum("ij,ij->i", axis, bu)).max() < 1e-7 * np.abs(axis).max() * np.abs(bu).max()
        assert lay.widths.min() >= u.report.tuck_width_mm - 1e-7


def test_angle_closure_and_convex_vtms(hp):
    _, u = hp
    n = 0
    for lay in u.patterns:
        for w, (theta_sum, defect) in lay.vertex_defect.items():
            assert theta_sum == pytest.approx(defect, abs=1e-9)
            assert _convex(lay.vtms[w])
            n += 1
    assert n > 0


def test_no_overlap(hp):
    s, u = hp
    for k in range(1, 5):
        polys = [p.polygon for p in u.parts if p.pattern == k]
        assert unary_union(polys).area == pytest.approx(sum(p.area for p in polys), rel=1e-9)
        assert all(p.is_valid for p in polys)


def test_screws_mirrored_and_seams_matched(hp):
    _, u = hp
    for lay in u.patterns:
        for q in lay.etm:
            Um, Vm = (q[0] + q[3]) / 2, (q[1] + q[2]) / 2
            ax = (Vm - Um) / np.linalg.norm(Vm - Um)
            for a, b in zip(*etm_bolts(q, 4.5, 40.0)):
                rel = a - Um
                mirrored = Um + 2 * np.dot(rel, ax) * ax - rel
                assert np.allclose(mirrored, b)
    by_id = {p.id: p for p in u.parts}
    for p in u.parts:
        for other, n in p.neighbours.items():
            assert by_id[other].neighbours.get(p.id) == n


def test_saddle_with_holes():
    s = saddle(10, 500.0, holes=[(3, 3), (6, 6), (6, 2)])
    u = unfold(s, UnfoldOptions(patterns=4, parts=5))
    assert sorted(np.concatenate([p.faces for p in u.parts]).tolist()) == list(range(s.n_faces))
    for lay in u.patterns:
        for w, (a, b) in lay.vertex_defect.items():
            assert a == pytest.approx(b, abs=1e-9)


def test_design_core_surface_unfolds():
    s = sfs_surface()
    u = unfold(s, UnfoldOptions(patterns=4, parts=3, max_size=(3000, 3000)))
    fb = fold_back([part_record(p, 3.4) for p in u.parts], s.vertices)  # the records parts.json holds
    assert fb.worst_mm < 1e-4  # the records keep 6 decimals
    for p in u.parts:
        assert p.polygon.is_valid


def test_bad_inputs_named():
    s = saddle(4, 200.0)
    v = s.vertices.copy()
    v[6, 2] += 5.0  # lift one vertex: its four quads stop being planar
    bent = Surface(v, s.face_vertices, s.face_offsets, s.face_source, 0)
    with pytest.raises(InputError, match="non-planar") as exc:
        unfold(bent, source="bent.obj")
    assert "bent.obj" in str(exc.value) and "faces" in str(exc.value)
    big = saddle(2, 3000.0, k=0.0)
    with pytest.raises(InputError, match="limit"):
        unfold(big)
    # an edge on three faces
    fv = np.concatenate([s.face_vertices, [6, 7, 24]])  # 6-7 is an interior edge of the grid
    fo = np.concatenate([s.face_offsets, [s.face_offsets[-1] + 3]])
    nm = Surface(s.vertices, fv, fo, np.full((len(fo) - 1, 2), -1), 0)
    with pytest.raises(InputError, match="non-manifold"):
        unfold(nm)


def test_edges_too_short_for_the_hardware_say_what_to_change():
    with pytest.raises(InputError, match="millimetres"):
        unfold(saddle(4, 2.0))  # 0.5 mm edges: a surface in metres
    with pytest.raises(NeedsScale, match="scaled by 1.8 to [\\d.]+ it would build") as exc:
        unfold(saddle(4, 40.0))  # 10 mm edges: real, but too small for M3 with washers
    lo, hi = exc.value.scale
    unfold(saddle(4, 40.0 * lo * 1.01))  # and at the scale it names, it builds


def test_a_face_moved_onto_another_is_found_overlapping_and_a_hair_is_not(hp):
    """The layout's overlap check on the saddle's patterns, which lie flat: none. One face
    slid by half its width onto its neighbour: the vertices of both (and of no face far
    off); slid by 1e-7 of its width: shared sides only touch, none."""
    from dataclasses import replace as with_

    from sfs.unfold.overlap import overlapping_vertices
    from sfs.unfold.polymesh import poly_topology

    s, u = hp
    topo = poly_topology(s)
    lay = u.patterns[0]
    assert overlapping_vertices(s, topo, lay) == []
    fo, fv = s.face_offsets, s.face_vertices
    k = 0  # the first tuck: faces f and g side by side across it
    f, g = lay.tuck_faces[k].tolist()
    P = lay.flat[fo[f]:fo[f + 1]]
    towards = lay.flat[fo[g]:fo[g + 1]].mean(axis=0) - P.mean(axis=0)
    for step, want in ((0.5, True), (1e-7, False)):
        flat = lay.flat.copy()
        flat[fo[f]:fo[f + 1]] += step * towards
        got = overlapping_vertices(s, topo, with_(lay, flat=flat))
        if want:
            assert set(fv[fo[f]:fo[f + 1]].tolist()) <= set(got)
            far = [h for h in lay.faces.tolist() if np.linalg.norm(lay.flat[fo[h]:fo[h + 1]].mean(axis=0)
                                                                   - P.mean(axis=0)) > 4 * np.linalg.norm(towards)]
            assert far and not set(got) >= set(fv[fo[far[0]]:fo[far[0] + 1]].tolist())
        else:
            assert got == []
