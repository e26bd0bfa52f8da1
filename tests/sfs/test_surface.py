"""The shellular surface: 2-manifold, even faces, planar, χ and genus, curvature."""

import pytest
from hypothesis import given
from hypothesis import strategies as st

from sfs import examples as ex
from sfs.labyrinth import labyrinth_edges, labyrinths
from sfs.reciprocal import reciprocal
from sfs.surface import shellular_surface, surface_report
from sfs.tets import tetrahedralise


@pytest.mark.parametrize("method,split,expect", [
    ("six", "face-diagonal", (192, -128, 65, {6: 256})),
    ("six", "other", (128, -64, 33, {4: 192, 6: 128})),
    ("five", "any", (128, -64, 33, {4: 128, 6: 128})),
])
def test_periodic_lattice_topology(method, split, expect):
    pc = ex.periodic_lattice(4, method)
    seen = False
    for s in range(3):
        lab = labyrinths(pc, s)
        a, b = labyrinth_edges(pc.tets, lab.colours)
        n_lab = len(a) + len(b)
        if split == "face-diagonal" and n_lab != 192 or split == "other" and n_lab != 128:
            continue
        seen = True
        r = surface_report(shellular_surface(pc, lab.colours))
        assert (n_lab, r.chi, r.genus, r.face_sizes) == expect
        assert r.chi == 64 - n_lab  # χ = V₀ − L
        assert r.manifold and r.orientable and r.boundary_edges == 0
        assert r.interior_vertex_degrees == {4: len(pc.tets)}
        assert r.odd_interior_faces == 0
    assert seen


@pytest.mark.parametrize("name,method", [("cube", "fan"), ("lattice:3x2x2", "fan"), ("bridge", "five"),
                                         ("column", "fan"), ("voronoi:10", "barycentric")])
def test_open_surfaces_are_planar_manifolds(name, method):
    f = ex.example(name, seed=4)
    lab = labyrinths(tetrahedralise(f, method))
    form, _ = reciprocal(lab.complex)
    surf = shellular_surface(lab.complex, lab.colours, form)
    r = surface_report(surf)
    assert r.manifold and r.orientable
    assert r.odd_interior_faces == 0
    assert r.max_planarity <= 1e-9
    assert set(r.interior_vertex_degrees) == {4}
    assert r.anticlastic_vertices == r.interior_vertices  # saddles everywhere
    assert r.gauss_bonnet_error <= 1e-8
    assert r.genus == (2 * r.components - r.chi - r.boundary_loops) / 2


@given(st.integers(min_value=0, max_value=10_000), st.integers(min_value=4, max_value=10), st.integers(0, 2))
def test_random_resolved_complexes_give_manifolds(seed, cells, split):
    from hypothesis import reject

    from sfs_base.errors import GeometryError

    f = ex.voronoi(cells, seed=seed)
    try:
        tc = tetrahedralise(f)
    except GeometryError:  # a sliver cell the fan cannot split: refused by name (issue 12)
        reject()
    lab = labyrinths(tc, split)
    form, _ = reciprocal(lab.complex)  # the boundary faces need the external edges
    r = surface_report(shellular_surface(lab.complex, lab.colours, form))
    assert r.manifold and r.orientable
    assert r.odd_interior_faces == 0
    assert set(r.interior_vertex_degrees) == {4}


def test_gauss_bonnet_closed():
    pc = ex.periodic_lattice(4)
    lab = labyrinths(pc, 1)
    r = surface_report(shellular_surface(pc, lab.colours))
    assert r.chi == -128
