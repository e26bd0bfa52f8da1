"""Force diagram input: validation errors name the object; readers agree with each other."""

import json

import numpy as np
import pytest

from sfs import examples as ex
from sfs.force import build_force_diagram, cell_volume
from sfs.io import read_force_diagram, write_force_json
from sfs_base.errors import InputError

CUBE_V = [[0, 0, 0], [1, 0, 0], [0, 1, 0], [1, 1, 0], [0, 0, 1], [1, 0, 1], [0, 1, 1], [1, 1, 1]]
CUBE_F = [[0, 2, 3, 1], [4, 5, 7, 6], [0, 1, 5, 4], [2, 6, 7, 3], [0, 4, 6, 2], [1, 3, 7, 5]]


def test_cube_is_valid_and_outward():
    f = build_force_diagram(CUBE_V, [CUBE_F])
    assert cell_volume(f.vertices, f.cells[0]) == pytest.approx(1.0)
    assert f.topology_counts() == {"V": 8, "E": 12, "F": 6, "C": 1}


def test_inward_cell_is_flipped_and_reported():
    f = build_force_diagram(CUBE_V, [[face[::-1] for face in CUBE_F]])
    assert cell_volume(f.vertices, f.cells[0]) == pytest.approx(1.0)
    assert any("flipped" in r for r in f.repairs)


@pytest.mark.parametrize("name", ["lattice:3x2x2", "column", "bridge", "voronoi:12"])
def test_examples_are_topological_balls(name):
    f = ex.example(name, seed=3)
    c = f.topology_counts()
    assert c["V"] - c["E"] + c["F"] - c["C"] == 1


def test_near_duplicate_vertices_are_merged():
    v = CUBE_V + [[1 + 1e-12, 1, 1]]
    faces = [list(face) for face in CUBE_F]
    faces[1] = [4, 5, 8, 6]  # uses the near-duplicate of vertex 7
    f = build_force_diagram(v, [faces])
    assert len(f.vertices) == 8
    assert any("merged" in r for r in f.repairs)


def _bad(cells, verts=CUBE_V, match=""):
    with pytest.raises(InputError, match=match) as exc:
        build_force_diagram(verts, cells, source="model.json")
    assert "model.json" in str(exc.value)
    return str(exc.value)


def test_non_planar_face_named():
    v = [list(p) for p in CUBE_V]
    v[7] = [1, 1, 1.2]
    msg = _bad([CUBE_F], v, "non-planar")
    assert "cell 0 face" in msg


def test_open_cell_named():
    assert "cell 0" in _bad([CUBE_F[:-1]], match="open cell")


def test_inconsistent_orientation_named():
    faces = [list(f) for f in CUBE_F]
    faces[2] = faces[2][::-1]
    _bad([faces], match="inconsistent orientation")


def test_degenerate_face_named():
    faces = [list(f) for f in CUBE_F] + [[0, 1, 0]]
    _bad([faces], match="degenerate face")


def test_non_convex_cell_named():
    # an L-shaped prism: planar faces, closed, but not convex
    pts = [[0, 0, 0], [2, 0, 0], [2, 1, 0], [1, 1, 0], [1, 2, 0], [0, 2, 0]]
    v = pts + [[x, y, 1] for x, y, _ in pts]
    faces = [[5, 4, 3, 2, 1, 0], [6, 7, 8, 9, 10, 11]] + [[i, (i + 1) % 6, (i + 1) % 6 + 6, i + 6] for i in range(6)]
    _bad([faces], v, "non-convex")


def test_face_on_three_cells_named():
    _bad([CUBE_F, CUBE_F, CUBE_F], match="at most two")


def test_zero_area_face_named():
    # a sliver triangle on the midpoint of edge 0-1 closes the cell but has no area
    v = CUBE_V + [[0.5, 0, 0]]
    faces = [list(f) for f in CUBE_F]
    faces[2] = [0, 8, 1, 5, 4]
    msg = _bad([faces + [[0, 1, 8]]], v, "zero-area face")
    assert "face 6" in msg


def test_json_and_obj_readers_agree(tmp_path):
    f = ex.bridge(3, 1, 1)
    p = tmp_path / "bridge.json"
    write_force_json(p, f.vertices, f.cells)
    g = read_force_diagram(p)
    obj = tmp_path / "bridge.obj"
    with open(obj, "w") as fh:
        for x in f.vertices:
            fh.write("v %.17g %.17g %.17g\n" % tuple(x))
        for i, c in enumerate(f.cells):
            fh.write(f"g cell{i}\n")
            for face in c:
                fh.write("f " + " ".join(str(k + 1) for k in face) + "\n")
    h = read_force_diagram(obj)
    for other in (g, h):
        assert np.allclose(other.vertices, f.vertices)
        assert other.topology_counts() == f.topology_counts()


def test_rhino_obj_with_objects_and_a_default_group(tmp_path):
    """Rhino writes every cell as ``o Cell_i`` followed by ``g Default``: the cells are the
    objects, and the one group name shared by all must not merge them."""
    f = ex.bridge(3, 1, 1)
    obj = tmp_path / "rhino.obj"
    with open(obj, "w") as fh:
        fh.write("# Rhino\n")
        for x in f.vertices:
            fh.write("v %.17g %.17g %.17g\n" % tuple(x))
        for i, c in enumerate(f.cells):
            fh.write(f"o Cell_{i}\ng Default\n")
            for face in c:
                fh.write("f " + " ".join(str(k + 1) for k in face) + "\n")
    h = read_force_diagram(obj)
    assert len(h.cells) == len(f.cells) and h.topology_counts() == f.topology_counts()


def test_compas_volmesh_and_cellnetwork_json(tmp_path):
    f = ex.lattice(2, 1, 1)
    vertex = {str(i): {"x": x, "y": y, "z": z} for i, (x, y, z) in enumerate(f.vertices.tolist())}
    volmesh = {"dtype": "compas.datastructures/VolMesh",
               "data": {"vertex": vertex, "cell": {str(i): [list(face) for face in c] for i, c in enumerate(f.cells)}}}
    faces = {}
    cell = {}
    for i, c in enumerate(f.cells):
        keys = []
        for face in c:
            k = tuple(sorted(face))
            if k not in faces:
                faces[k] = (str(len(faces)), list(face))
            keys.append(int(faces[k][0]))
        cell[str(i)] = keys
    network = {"dtype": "compas.datastructures/CellNetwork",
               "data": {"vertex": vertex, "edge": {}, "face": {key: fv for key, fv in faces.values()}, "cell": cell}}
    for name, data in (("vm.json", volmesh), ("cn.json", network)):
        p = tmp_path / name
        p.write_text(json.dumps(data))
        g = read_force_diagram(p)
        assert g.topology_counts() == f.topology_counts()
        assert sum(cell_volume(g.vertices, c) for c in g.cells) == pytest.approx(2.0)


@pytest.mark.parametrize("text,match", [
    ("{not json", "not valid JSON"),
    ('{"vertices": [[0,0,0]], "cells": []}', "at least 4 vertices"),
    ('{"foo": 1}', "expected"),
    ('{"vertices": [[0,0,0],[1,0,0],[0,1,0],[0,0,1]], "cells": [[[0,1,2],[0,1,9],[0,2,3],[1,2,3]]]}', "out of range"),
])
def test_bad_files_name_the_file(tmp_path, text, match):
    p = tmp_path / "bad.json"
    p.write_text(text)
    with pytest.raises(InputError, match=match) as exc:
        read_force_diagram(p)
    assert str(p) in str(exc.value)


def test_unknown_format_and_missing_file(tmp_path):
    with pytest.raises(InputError, match="no such file"):
        read_force_diagram(tmp_path / "nope.json")
    q = tmp_path / "x.stl"
    q.write_text("solid")
    with pytest.raises(InputError, match="unknown format"):
        read_force_diagram(q)


def test_cells_as_triangles_split_differently_on_a_shared_face_read_as_polygons():
    """Two boxes exported as triangles, their shared square split along one diagonal in one
    cell and the other in the next: each cell's coplanar triangles are merged back, so the
    cells share one face again and the diagram is the plain two-box lattice."""
    f = ex.lattice(2, 1, 1)
    cells = []
    for ci, cell in enumerate(f.cells):
        tris = []
        for face in cell:
            a, b, c, d = face
            tris += [[a, b, c], [a, c, d]] if ci == 0 else [[b, c, d], [b, d, a]]
        cells.append(tris)
    g = build_force_diagram(f.vertices, cells)
    assert g.topology_counts() == f.topology_counts()
    assert all(len(face) == 4 for c in g.cells for face in c)
    assert any("coplanar" in r for r in g.repairs)
    from sfs.tets import tetrahedralise

    assert tetrahedralise(g).n_tets == tetrahedralise(f).n_tets  # the tets then conform again


def test_a_face_split_to_meet_two_neighbours_stays_split():
    """A long box whose top is split in two coplanar squares, each shared with one of two
    boxes above it: those squares are faces it shares, so they are not merged."""
    import numpy as np

    xs, ys, zs = np.arange(3.0), np.arange(2.0), np.arange(3.0)
    V = np.array([[x, y, z] for z in zs for y in ys for x in xs])

    def vid(i, j, k):
        return i + 3 * (j + 2 * k)

    def box(i0, i1, k):
        c = {(a, b, d): vid(i, b, k + d) for a, i in ((0, i0), (1, i1)) for b in (0, 1) for d in (0, 1)}
        return c

    low = box(0, 2, 0)  # one cell two units long: its top split at x = 1
    mid = [vid(1, 0, 1), vid(1, 1, 1)]
    bottom = [[low[0, 0, 0], low[0, 1, 0], low[1, 1, 0], low[1, 0, 0]]]
    top = [[low[0, 0, 1], vid(1, 0, 1), vid(1, 1, 1), low[0, 1, 1]],
           [vid(1, 0, 1), low[1, 0, 1], low[1, 1, 1], vid(1, 1, 1)]]
    sides = [[low[0, 0, 0], low[1, 0, 0], low[1, 0, 1], mid[0], low[0, 0, 1]],
             [low[0, 1, 0], low[0, 1, 1], mid[1], low[1, 1, 1], low[1, 1, 0]],
             [low[0, 0, 0], low[0, 0, 1], low[0, 1, 1], low[0, 1, 0]],
             [low[1, 0, 0], low[1, 1, 0], low[1, 1, 1], low[1, 0, 1]]]
    cells = [bottom + top + sides]
    for i in (0, 1):
        c = box(i, i + 1, 1)
        cells.append([[c[0, 0, 0], c[0, 1, 0], c[1, 1, 0], c[1, 0, 0]], [c[0, 0, 1], c[1, 0, 1], c[1, 1, 1], c[0, 1, 1]],
                      [c[0, 0, 0], c[1, 0, 0], c[1, 0, 1], c[0, 0, 1]], [c[0, 1, 0], c[0, 1, 1], c[1, 1, 1], c[1, 1, 0]],
                      [c[0, 0, 0], c[0, 0, 1], c[0, 1, 1], c[0, 1, 0]], [c[1, 0, 0], c[1, 1, 0], c[1, 1, 1], c[1, 0, 1]]])
    g = build_force_diagram(V, cells, orient=True)
    tops = [f for f in g.cells[0] if len(f) == 4 and all(g.vertices[v][2] == 1.0 for v in f)]
    assert len(tops) == 2 and not any("coplanar" in r for r in g.repairs)


@pytest.mark.parametrize("name", ["volmesh_compas216.json", "cellnetwork_compas216.json"])
def test_files_written_by_compas_2(name):
    """What COMPAS 2.16 writes for two cubes side by side reads as that lattice (its VolMesh
    lists every halfface once per edge of its cell: 24 entries for a cube's 6 faces)."""
    from pathlib import Path

    f = read_force_diagram(Path(__file__).with_name("data") / name)
    assert f.topology_counts() == ex.lattice(2, 1, 1).topology_counts()


def test_the_voronoi_example_passes_its_own_checks_where_scipy_gives_a_tiny_face():
    """voronoi:200 --seed 0 has, after the two Lloyd steps, a face 7e-7 across (five seeds
    nearly on one sphere) that the checks refuse as zero-area; the example then relaxes
    once more instead of failing its own validation."""
    import numpy as np

    from sfs import examples
    from sfs.force import build_force_diagram
    from sfs_base.errors import InputError

    rng = np.random.default_rng(0)
    pts = rng.uniform(0.05, 0.95, size=(200, 3))
    for _ in range(2):
        verts, faces_of = examples._clipped_voronoi(pts)
        pts = np.array([verts[sorted({v for f in fs for v in f})].mean(axis=0) for fs in faces_of])
    with pytest.raises(InputError, match="zero-area"):  # what the example used to hand on
        build_force_diagram(*examples._clipped_voronoi(pts), orient=True)
    assert len(examples.voronoi(200, seed=0).cells) == 200


def test_the_voronoi_example_relaxes_past_an_edge_too_short_to_tetrahedralise():
    """voronoi:12 --seed 1788 had, after its two Lloyd steps, an edge 2e-4 of the median
    (four seeds nearly on one circle): the checks pass it, but barycentric tetrahedralisation
    then makes a tet next to it flat (found by test_tets' random Voronois). The example now
    relaxes on until its shortest edge is at least SHORTEST_EDGE of the median, and builds."""
    import numpy as np

    from sfs import examples
    from sfs.tets import tetrahedralise

    rng = np.random.default_rng(1788)
    pts = rng.uniform(0.05, 0.95, size=(12, 3))
    for _ in range(2):
        verts, faces_of = examples._clipped_voronoi(pts)
        pts = np.array([verts[sorted({v for f in fs for v in f})].mean(axis=0) for fs in faces_of])
    assert examples._shortest_edge_ratio(*examples._clipped_voronoi(pts)) < 1e-3  # what it used to hand on
    f = examples.voronoi(12, seed=1788)
    assert examples._shortest_edge_ratio(np.asarray(f.vertices), f.cells) >= examples.SHORTEST_EDGE
    tetrahedralise(f, "barycentric")
