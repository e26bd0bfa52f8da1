"""Surfaces written as OBJ come back exactly: the planarity a report gives is the file's."""

import numpy as np

from sfs.io import read_obj_surface, write_obj, write_ply
from tests.surfaces import saddle


def test_obj_and_ply_keep_every_coordinate(tmp_path):
    s = saddle(6, 300.0)
    rng = np.random.default_rng(0)
    v = s.vertices + rng.normal(0, 1e-3, s.vertices.shape) + 1e6  # a model far from the origin
    from sfs.surface import Surface

    s = Surface(v, s.face_vertices, s.face_offsets, s.face_source, s.n_nodes)
    write_obj(tmp_path / "s.obj", s)
    back = read_obj_surface(tmp_path / "s.obj")
    assert np.array_equal(back.vertices, s.vertices) and np.array_equal(back.face_vertices, s.face_vertices)
    write_ply(tmp_path / "s.ply", s)
    lines = (tmp_path / "s.ply").read_text().splitlines()
    first = lines.index("end_header") + 1
    ply = np.array([[float(x) for x in ln.split()] for ln in lines[first:first + len(v)]])
    assert np.array_equal(ply, s.vertices)
