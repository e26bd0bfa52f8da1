"""Reciprocal: exact perpendicularity, equilibrium, one node per tet, signs."""

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from sfs import examples as ex
from sfs.complex import tet_adjacency
from sfs.labyrinth import labyrinths
from sfs.reciprocal import form_checks, power_centres, reciprocal
from sfs.tets import tetrahedralise


def test_zero_weights_give_circumcentres():
    rng = np.random.default_rng(0)
    v = rng.normal(size=(4, 3))
    c = power_centres(v, np.array([[0, 1, 2, 3]]))[0]
    d = np.linalg.norm(v - c, axis=1)
    assert np.ptp(d) < 1e-12


@pytest.mark.parametrize("name,method", [("cube", "fan"), ("lattice:3x3x2", "fan"), ("lattice:2x2x2", "five"),
                                         ("bridge", "fan"), ("column", "barycentric"), ("voronoi:12", "barycentric")])
@pytest.mark.parametrize("weights", ["even", "lp"])
def test_exact_reciprocal(name, method, weights):
    f = ex.example(name, seed=1)
    tc = tetrahedralise(f, method)
    cx = labyrinths(tc).complex
    form, info = reciprocal(cx, weights=weights)
    adj = tet_adjacency(cx.tets)
    assert len(form.nodes) == cx.n_tets
    assert len(form.edges) == len(adj.interior_faces)
    assert len(form.ext_nodes) == len(adj.boundary_faces)
    chk = form_checks(form, cx)
    assert chk.max_angle_deg <= 1e-6
    assert chk.equilibrium <= 1e-9
    assert form.margin > 0
    assert np.all(form.signed_length > 0)
    tri = cx.vertices[form.edge_faces]
    area = 0.5 * np.linalg.norm(np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0]), axis=1)
    assert np.allclose(np.abs(form.force), area)


def test_patch_size_shrinks_patches():
    f = ex.lattice(2, 2, 2)
    cx = labyrinths(tetrahedralise(f)).complex
    adj = tet_adjacency(cx.tets)
    fint = adj.interior_faces
    inside = cx.tet_cell[adj.face_tets[fint, 0]] == cx.tet_cell[adj.face_tets[fint, 1]]
    ratios = []
    for patch in (1.0, 0.3):
        form, _ = reciprocal(cx, patch=patch)
        s = form.signed_length
        ratios.append(s[inside].mean() / s[~inside].mean())
        assert form_checks(form, cx).max_angle_deg <= 1e-6
    assert ratios[1] < 0.6 * ratios[0]


@given(st.integers(min_value=1, max_value=3), st.integers(min_value=1, max_value=3), st.integers(min_value=1, max_value=3))
def test_lattices_are_exact_and_one_signed(nx, ny, nz):
    cx = labyrinths(tetrahedralise(ex.lattice(nx, ny, nz))).complex
    form, _ = reciprocal(cx)
    chk = form_checks(form, cx)
    assert chk.max_angle_deg <= 1e-6 and chk.equilibrium <= 1e-9
    assert chk.negative_members == 0


def test_size_sets_the_form_diagonal():
    cx = labyrinths(tetrahedralise(ex.bridge())).complex
    form, _ = reciprocal(cx, size=620.0)
    assert np.linalg.norm(np.ptp(form.nodes, axis=0)) == pytest.approx(620.0)
