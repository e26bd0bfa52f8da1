"""Catmull–Clark counts and invariants; anticlastic subdivision stays exact."""

import numpy as np
import pytest

from sfs import examples as ex
from sfs.labyrinth import labyrinths
from sfs.reciprocal import form_checks, reciprocal
from sfs.subdivision import anticlastic_subdivision, catmull_clark
from sfs.surface import Surface, shellular_surface, surface_report
from sfs.tet_checks import check_tet_complex
from sfs.tets import tetrahedralise


def _surface(name="bridge"):
    f = ex.example(name)
    lab = labyrinths(tetrahedralise(f))
    form, _ = reciprocal(lab.complex)
    return f, lab, shellular_surface(lab.complex, lab.colours, form)


def test_catmull_clark_counts_and_chi():
    _, _, s = _surface()
    r0 = surface_report(s)
    c, op = catmull_clark(s, 1)
    r1 = surface_report(c)
    nsum = int(s.face_sizes.sum())
    assert r1.F == nsum
    assert r1.E == 2 * r0.E + nsum
    assert r1.V == r0.V + r0.E + r0.F
    assert r1.chi == r0.chi and r1.manifold
    assert op.shape == (r1.V, len(s.vertices))
    assert np.allclose(op.sum(axis=1), 1.0)  # affine combinations


def test_catmull_clark_keeps_saddles():
    _, _, s = _surface("lattice:2x2x2")
    c, _ = catmull_clark(s, 1)
    # old interior vertices (the first V rows) keep a negative angle defect
    rep = surface_report(Surface(c.vertices, c.face_vertices, c.face_offsets, c.face_source, 0))
    assert rep.chi == surface_report(s).chi
    fv, fo = c.face_vertices, c.face_offsets
    from sfs.surface import face_corners
    face, nxt, prv = face_corners(fo)
    p = c.vertices
    e1, e0 = p[fv[nxt]] - p[fv], p[fv[prv]] - p[fv]
    ang = np.arctan2(np.linalg.norm(np.cross(e0, e1), axis=1), np.einsum("ij,ij->i", e0, e1))
    asum = np.bincount(fv, weights=ang, minlength=len(p))
    interior_old = np.arange(s.n_nodes)  # form nodes are interior vertices
    assert np.all(2 * np.pi - asum[interior_old] < 0)


def test_catmull_clark_textbook_cube():
    # a closed cube: the textbook vertex rule moves a corner to (Q + 2R + (n-3)P)/n
    v = np.array([[x, y, z] for z in (0, 1) for y in (0, 1) for x in (0, 1)], float)
    faces = [[0, 2, 3, 1], [4, 5, 7, 6], [0, 1, 5, 4], [2, 6, 7, 3], [0, 4, 6, 2], [1, 3, 7, 5]]
    fo = np.arange(0, 25, 4)
    s = Surface(v, np.concatenate(faces), fo, np.zeros((6, 2), int), 0)
    c, _ = catmull_clark(s, 1)
    # corner 0: Q = mean of 3 face centres, R = mean of 3 edge midpoints, n = 3
    Q = np.mean([[0.5, 0.5, 0], [0.5, 0, 0.5], [0, 0.5, 0.5]], axis=0)
    R = np.mean([[0.5, 0, 0], [0, 0.5, 0], [0, 0, 0.5]], axis=0)
    assert np.allclose(c.vertices[0], (Q + 2 * R) / 3)
    assert surface_report(c).chi == 2


def test_three_levels_on_a_sphere():
    _, _, s = _surface("cube")
    c, _ = catmull_clark(s, 3)
    assert surface_report(c).chi == surface_report(s).chi


@pytest.mark.parametrize("n,m", [(1, 2), (2, 2), (3, 2)])
def test_anticlastic_subdivision(n, m):
    f, lab, s = _surface("bridge")
    sub, cols = anticlastic_subdivision(lab.complex, lab.colours, n, m)
    assert sub.n_tets == n * m * lab.complex.n_tets
    vol = sub.volumes().reshape(-1, n * m)
    assert np.allclose(vol, lab.complex.volumes()[:, None] / (n * m), rtol=1e-9)
    assert np.all(cols[sub.tets].sum(axis=1) == 2)
    check_tet_complex(sub, f)
    form, _ = reciprocal(sub)
    chk = form_checks(form, sub)
    assert chk.max_angle_deg <= 1e-6 and chk.equilibrium <= 1e-9
    r = surface_report(shellular_surface(sub, cols, form))
    assert r.chi == surface_report(s).chi and r.manifold
    assert r.max_planarity <= 1e-9


def test_anticlastic_subdivision_periodic_chi():
    pc = ex.periodic_lattice(4)
    lab = labyrinths(pc, 1)
    sub, cols = anticlastic_subdivision(pc, lab.colours, 2, 3)
    assert surface_report(shellular_surface(sub, cols)).chi == -128
