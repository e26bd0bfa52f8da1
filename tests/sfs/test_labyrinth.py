"""Labyrinth colourings: 2+2 tets, the three solutions, singular cells resolved."""

import numpy as np
import pytest
from hypothesis import example, given
from hypothesis import strategies as st

from sfs import examples as ex
from sfs.complex import tet_adjacency
from sfs.labyrinth import labyrinth_edges, labyrinths
from sfs.tet_checks import check_tet_complex
from sfs.tets import tetrahedralise
from sfs_base.errors import GeometryError


def _edge_kinds(v, edges):
    d = np.abs(v[edges[:, 1]] - v[edges[:, 0]]) > 1e-9
    return sorted(int(k) for k in d.sum(axis=1))


def test_cube_kuhn_three_solutions():
    f = ex.cube()
    tc = tetrahedralise(f)
    found = []
    for split in range(3):
        lab = labyrinths(tc, split)
        assert not lab.singular
        a, b = labyrinth_edges(tc.tets, lab.colours)
        found.append((_edge_kinds(tc.vertices, a), _edge_kinds(tc.vertices, b)))
        # labyrinth edges join equal colours
        assert np.all(lab.colours[a] == 0) and np.all(lab.colours[b] == 1)
    found = sorted(tuple(sorted(p)) for p in found)
    # (3 cube edges at a corner ×2), (3 face diagonals at a corner ×2), (body diagonal, hexagon of 6 cube edges)
    assert found == sorted([([1, 1, 1], [1, 1, 1]), ([2, 2, 2], [2, 2, 2]), tuple(sorted(([3], [1] * 6)))])


def test_cube_five_tet_paths_through_the_central_tet():
    tc = tetrahedralise(ex.cube(), "five")
    central = set(tc.tets[np.argmax(tc.volumes())].tolist())
    for split in range(3):
        lab = labyrinths(tc, split)
        for edges in labyrinth_edges(tc.tets, lab.colours):
            assert len(edges) == 3
            assert len(np.unique(edges)) == 4  # a path of 3 edges
            inside = [set(e) <= central for e in edges.tolist()]
            assert sum(inside) == 1  # exactly one edge of the central tet


@pytest.mark.parametrize("method", ["six", "five"])
def test_periodic_lattice_labyrinth_counts(method):
    pc = ex.periodic_lattice(4, method)
    counts = []
    for split in range(3):
        lab = labyrinths(pc, split)
        assert not lab.singular
        a, b = labyrinth_edges(pc.tets, lab.colours)
        counts.append(len(a) + len(b))
    assert sorted(counts) == ([128, 128, 192] if method == "six" else [128, 128, 128])


def _all_2_2(cx, colours):
    return np.all(colours[cx.tets].sum(axis=1) == 2)


def _mixed_even(cx, colours):
    adj = tet_adjacency(cx.tets)
    c = colours[adj.edges]
    mixed = (c[:, 0] != c[:, 1]) & ~adj.edge_boundary
    return np.all(adj.edge_valence[mixed] % 2 == 0)


def _tets_or_reject(f, method="fan"):
    """The fan tets of a random diagram; one with a sliver cell is refused by name (GeometryError:
    the design core's own check) and is not an input these properties are about."""
    from hypothesis import reject

    from sfs_base.errors import GeometryError

    try:
        return tetrahedralise(f, method)
    except GeometryError:
        reject()


@given(st.integers(min_value=0, max_value=10_000), st.integers(min_value=4, max_value=16), st.integers(0, 2))
@example(seed=541, cells=13, split=1)  # a fan tet thin enough that its resolution was degenerate: now refused
def test_random_complexes_resolve_to_2_2(seed, cells, split):
    f = ex.voronoi(cells, seed=seed)
    tc = _tets_or_reject(f)
    lab = labyrinths(tc, split)
    cx = lab.complex
    assert _all_2_2(cx, lab.colours)
    assert _mixed_even(cx, lab.colours)
    check_tet_complex(cx, f)  # still conforming, same volume
    for s in lab.singular:
        assert s.monochrome  # every reported singular tet names its monochrome triangles
    assert (lab.added_vertices > 0) == bool(lab.singular)  # vertices are added exactly to resolve


@given(st.integers(min_value=0, max_value=10_000), st.integers(min_value=4, max_value=12))
def test_barycentric_is_never_singular(seed, cells):
    f = ex.voronoi(cells, seed=seed)
    tc = tetrahedralise(f, "barycentric")
    adj = tet_adjacency(tc.tets)
    assert np.all(adj.edge_valence[~adj.edge_boundary] % 2 == 0)
    for split in range(3):
        lab = labyrinths(tc, split)
        assert not lab.singular and _all_2_2(tc, lab.colours)


def test_column_singularities_are_reported_and_resolved():
    f = ex.column()
    tc = tetrahedralise(f)
    lab = labyrinths(tc, 0)
    assert lab.singular
    assert set(lab.singular_cells) <= set(range(len(f.cells)))
    assert any(s.odd_edges for s in lab.singular)
    unresolved = labyrinths(tc, 0, resolve=False)
    assert unresolved.complex is tc and not _all_2_2(tc, unresolved.colours)


@given(st.integers(min_value=0, max_value=10_000), st.integers(min_value=4, max_value=14))
def test_reduce_monochrome_never_adds_and_keeps_the_seed(seed, cells):
    from sfs.labyrinth import labyrinth_colouring, reduce_monochrome

    tc = _tets_or_reject(ex.voronoi(cells, seed=seed, relax=0))
    adj = tet_adjacency(tc.tets)
    raw = labyrinth_colouring(tc.tets, len(tc.vertices), 0, 0, adj)

    def mono(c):
        f = c[adj.faces]
        return int(((f[:, 0] == f[:, 1]) & (f[:, 1] == f[:, 2])).sum())

    better = reduce_monochrome(adj.faces, raw, fixed=tc.tets[0])
    assert mono(better) <= mono(raw)
    assert np.array_equal(better[tc.tets[0]], raw[tc.tets[0]])


def test_a_fan_too_thin_to_be_refined_is_refused_with_the_way_out():
    """Voronoi(13, seed 541) after its two Lloyd steps: a fan tet of quality 2.8e-9 passed,
    and the labyrinths' resolution cut it to 9.3e-10, under the degenerate limit, deep in the
    design. (The example itself now relaxes on past its 3e-4 edge, so the diagram is built
    here as it was.)"""
    from sfs.force import build_force_diagram

    rng = np.random.default_rng(541)
    pts = rng.uniform(0.05, 0.95, size=(13, 3))
    for _ in range(2):
        verts, faces_of = ex._clipped_voronoi(pts)
        pts = np.array([verts[sorted({v for f in fs for v in f})].mean(axis=0) for fs in faces_of])
    f = build_force_diagram(*ex._clipped_voronoi(pts), orient=True)
    with pytest.raises(GeometryError, match="too thin to be refined.*--tets barycentric"):
        tetrahedralise(f, "fan")
    tc = tetrahedralise(f, "barycentric")
    for split in range(3):
        check_tet_complex(labyrinths(tc, split).complex, f)
