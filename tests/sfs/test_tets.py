"""Tetrahedralisation: volumes add up, nothing degenerate, conforming, valences as expected."""

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from sfs import examples as ex
from sfs.complex import tet_adjacency
from sfs.force import cell_volume
from sfs.tet_checks import check_tet_complex
from sfs.tets import tetrahedralise
from sfs_base.errors import InputError


@pytest.mark.parametrize("method", ["fan", "five", "barycentric"])
@pytest.mark.parametrize("name", ["cube", "lattice:3x2x2", "column", "bridge", "voronoi:15"])
def test_volumes_conforming(name, method):
    f = ex.example(name, seed=2)
    tc = tetrahedralise(f, method)
    vol = tc.volumes()
    assert vol.min() > 0
    total = sum(cell_volume(f.vertices, c) for c in f.cells)
    assert vol.sum() == pytest.approx(total, rel=1e-12)
    adj = tet_adjacency(tc.tets)
    # every triangle on one tet (boundary) or two (interior), counted from the tets themselves
    tri = np.sort(tc.tets[:, [[1, 2, 3], [0, 2, 3], [0, 1, 3], [0, 1, 2]]].reshape(-1, 3), axis=1)
    uniq, count = np.unique(tri, axis=0, return_counts=True)
    assert set(count.tolist()) <= {1, 2} and len(uniq) == len(adj.faces)
    assert (adj.face_tets[:, 1] >= 0).sum() == (count == 2).sum()


def test_kuhn_split_of_a_cube():
    tc = tetrahedralise(ex.cube())
    assert tc.n_tets == 6
    assert all({0, 7} <= set(t) for t in tc.tets.tolist())  # all share the body diagonal 0-7
    adj = tet_adjacency(tc.tets)
    val = dict(zip(map(tuple, adj.edges.tolist()), adj.edge_valence.tolist()))
    assert val[(0, 7)] == 6


def test_six_tet_lattice_valences():
    tc = tetrahedralise(ex.lattice(3, 3, 3))
    adj = tet_adjacency(tc.tets)
    v = tc.vertices
    d = v[adj.edges[:, 1]] - v[adj.edges[:, 0]]
    kind = (np.abs(d) > 1e-9).sum(axis=1)  # 1 axis edge, 2 face diagonal, 3 body diagonal
    inner = ~adj.edge_boundary
    assert set(adj.edge_valence[inner & (kind == 2)]) == {4}
    assert set(adj.edge_valence[kind == 3]) == {6}
    assert set(adj.edge_valence[inner & (kind == 1)]) == {6}


def test_five_tet_cube():
    tc = tetrahedralise(ex.cube(), "five")
    vol = np.sort(tc.volumes())
    assert vol == pytest.approx([1 / 6] * 4 + [1 / 3])


def test_valence_rule_and_explicit_apex_stay_conforming():
    f = ex.lattice(2, 2, 1)
    for apex in ("valence", {0: 1, 3: 17}):
        tc = tetrahedralise(f, "fan", apex)
        check_tet_complex(tc, f)
    with pytest.raises(InputError, match="not a vertex"):
        tetrahedralise(f, "fan", {0: 17})


@given(st.integers(min_value=0, max_value=10_000), st.integers(min_value=4, max_value=14))
def test_random_voronoi_tetrahedralises(seed, cells):
    """Barycentric always works; a fan that would make a flat tet in a sliver cell is refused
    with the cell named (a known limit of the fan, see issue 12), and is then not tested."""
    from hypothesis import reject

    from sfs_base.errors import GeometryError

    f = ex.voronoi(cells, seed=seed)
    check_tet_complex(tetrahedralise(f, "barycentric"), f)
    try:
        tc = tetrahedralise(f, "fan")
    except GeometryError as exc:
        assert "degenerate tet" in str(exc) and "cell" in str(exc)
        reject()
    check_tet_complex(tc, f)
