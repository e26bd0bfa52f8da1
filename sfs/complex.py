"""Adjacency of a tetrahedral complex: triangles, edges, neighbours and edge rings.

Everything is computed from the tet array alone, vectorised, so it works for periodic
complexes (where vertex positions do not determine the topology) as well.

Tets are assumed positively oriented: ``det(p1 - p0, p2 - p0, p3 - p0) > 0`` (for a
periodic complex, in the unwrapped coordinates). Then for every edge ``(a, b)`` of a tet
``(a, b, x, y)`` written as an even permutation, ``y`` follows ``x`` in the right-handed
order about the direction ``a → b``; this gives the cyclic order of tets around an edge
without any geometry.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from sfs_base.errors import TopologyError

__all__ = ["LOCAL_EDGES", "TetAdjacency", "tet_adjacency", "edge_rings", "tet_volumes", "unique_rows",
           "unique_edges"]

#: local edges (i, j) of a tet with the other two local vertices (k, l) such that the
#: permutation (i, j, k, l) is even
LOCAL_EDGES = np.array(
    [(0, 1, 2, 3), (0, 2, 3, 1), (0, 3, 1, 2), (1, 2, 0, 3), (1, 3, 2, 0), (2, 3, 0, 1)],
    dtype=np.int64,
)


def tet_volumes(vertices: np.ndarray, tets: np.ndarray) -> np.ndarray:
    """Signed volumes.

    vertices : (n, 3) float
    tets : (t, 4) int
    returns : (t,) float
    """
    p = vertices[tets]
    return np.einsum("ij,ij->i", p[:, 1] - p[:, 0], np.cross(p[:, 2] - p[:, 0], p[:, 3] - p[:, 0])) / 6.0


@dataclass(frozen=True)
class TetAdjacency:
    """Combinatorial structure of a tet complex.

    faces : (f, 3) int — unique triangles, vertex ids sorted
    face_tets : (f, 2) int — the tets on each triangle; column 1 is -1 on the boundary
    tet_faces : (t, 4) int — triangle id opposite each local vertex
    neighbours : (t, 4) int — tet across the triangle opposite each local vertex, or -1
    edges : (e, 2) int — unique edges, sorted
    tet_edges : (t, 6) int — edge id of each local edge in :data:`LOCAL_EDGES` order
    edge_valence : (e,) int — number of tets around each edge
    edge_boundary : (e,) bool — edge lies on a boundary triangle
    """

    faces: np.ndarray
    face_tets: np.ndarray
    tet_faces: np.ndarray
    neighbours: np.ndarray
    edges: np.ndarray
    tet_edges: np.ndarray
    edge_valence: np.ndarray
    edge_boundary: np.ndarray

    @property
    def interior_faces(self) -> np.ndarray:
        """Ids of triangles shared by two tets."""
        return np.flatnonzero(self.face_tets[:, 1] >= 0)

    @property
    def boundary_faces(self) -> np.ndarray:
        """Ids of triangles on one tet only."""
        return np.flatnonzero(self.face_tets[:, 1] < 0)


def unique_rows(keys: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Unique rows of a non-negative int array ``keys`` (m, k): (first occurrence (u,) int,
    inverse (m,) int), the unique rows in lexicographic order.

    This is ``trimesh.grouping.unique_rows`` (the same packing of a row into one int64),
    kept here because importing trimesh costs 0.7 s on every command for ten lines.
    """
    n = int(keys.max()) + 1 if keys.size else 1
    if n ** keys.shape[1] < 2 ** 62:
        scalar = np.zeros(len(keys), dtype=np.int64)
        for c in range(keys.shape[1]):
            scalar = scalar * n + keys[:, c]
        _, first, inv = np.unique(scalar, return_index=True, return_inverse=True)
    else:  # pragma: no cover - only for astronomically large vertex counts
        _, first, inv = np.unique(keys, axis=0, return_index=True, return_inverse=True)
    return first, inv.ravel()


def unique_edges(u: np.ndarray, v: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Undirected edges u–v (m,) int each: (sorted vertex pairs (e, 2) int, edge of each (m,) int)."""
    key = np.stack([np.minimum(u, v), np.maximum(u, v)], axis=1)
    first, inv = unique_rows(key)
    return key[first], inv


def tet_adjacency(tets: np.ndarray) -> TetAdjacency:
    """Triangles, edges and neighbours of a tet complex.

    tets : (t, 4) int
    Raises ValueError when a triangle is on more than two tets.
    """
    tets = np.asarray(tets, dtype=np.int64)
    t = len(tets)
    opp = np.array([[1, 2, 3], [0, 2, 3], [0, 1, 3], [0, 1, 2]])
    tri = np.sort(tets[:, opp].reshape(-1, 3), axis=1)  # (4t, 3): face opposite local k
    first, inv = unique_rows(tri)
    faces = tri[first]
    nf = len(faces)
    counts = np.bincount(inv, minlength=nf)
    if counts.max(initial=0) > 2:
        bad = faces[int(np.argmax(counts))]
        raise TopologyError(f"triangle {bad.tolist()} is on {counts.max()} tets")
    owner = np.repeat(np.arange(t), 4)
    order = np.argsort(inv, kind="stable")
    face_tets = np.full((nf, 2), -1, dtype=np.int64)
    starts = np.concatenate(([0], np.cumsum(counts)[:-1]))
    face_tets[:, 0] = owner[order[starts]]
    two = counts == 2
    face_tets[two, 1] = owner[order[starts[two] + 1]]
    tet_faces = inv.reshape(t, 4)
    other = np.where(face_tets[tet_faces, 0] == np.arange(t)[:, None],
                     face_tets[tet_faces, 1], face_tets[tet_faces, 0])

    loc = tets[:, LOCAL_EDGES[:, :2]].reshape(-1, 2)
    ekeys = np.sort(loc, axis=1)
    efirst, einv = unique_rows(ekeys)
    edges = ekeys[efirst]
    valence = np.bincount(einv, minlength=len(edges))
    bfaces = faces[face_tets[:, 1] < 0]
    bedge = np.zeros(len(edges), dtype=bool)
    if len(bfaces):
        be = np.sort(bfaces[:, [0, 1, 1, 2, 0, 2]].reshape(-1, 2), axis=1)
        # look the boundary edges up among all edges
        n = int(tets.max()) + 1
        allkey = edges[:, 0] * n + edges[:, 1]
        bkey = np.unique(be[:, 0] * n + be[:, 1])
        bedge[np.searchsorted(allkey, bkey)] = True
    return TetAdjacency(faces, face_tets, tet_faces, other, edges, einv.reshape(t, 6), valence, bedge)


def edge_rings(tets: np.ndarray, adj: TetAdjacency, edge_ids: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Tets around the given edges in right-handed order about ``low → high`` vertex.

    For an interior edge the ring is a cycle; for a boundary edge a path, starting at
    the tet whose preceding triangle is on the boundary.

    edge_ids : (m,) int
    returns : (ring_tets, offsets, first_face, last_face) — ring_tets flat (Σ k,) int with
        offsets (m + 1,); first_face / last_face (m,) int: the boundary triangle before
        the first and after the last tet of a path, -1 for a cycle
    """
    t = len(tets)
    # incidences (tet, local edge) of the requested edges
    want = np.zeros(len(adj.edges), dtype=np.int64) - 1
    want[edge_ids] = np.arange(len(edge_ids))
    ti, le = np.nonzero(want[adj.tet_edges] >= 0)
    eid = want[adj.tet_edges[ti, le]]
    a = tets[ti, LOCAL_EDGES[le, 0]]
    b = tets[ti, LOCAL_EDGES[le, 1]]
    flip = a > b
    k = np.where(flip, LOCAL_EDGES[le, 3], LOCAL_EDGES[le, 2])  # local vertex x
    l_ = np.where(flip, LOCAL_EDGES[le, 2], LOCAL_EDGES[le, 3])  # local vertex y
    nxt_tet = adj.neighbours[ti, k]  # across (a, b, y)
    prv_tet = adj.neighbours[ti, l_]  # across (a, b, x)
    next_face = adj.tet_faces[ti, k]
    prev_face = adj.tet_faces[ti, l_]
    # incidence index of (edge, tet) pairs
    key = eid * t + ti
    order = np.argsort(key)
    skey = key[order]

    def find(e: np.ndarray, tt: np.ndarray) -> np.ndarray:
        q = e * t + tt
        pos = np.searchsorted(skey, q)
        pos = np.minimum(pos, len(skey) - 1)
        ok = (tt >= 0) & (skey[pos] == q)
        return np.where(ok, order[pos], -1)

    nxt = find(eid, nxt_tet)
    has_prev = find(eid, prv_tet) >= 0
    m = len(edge_ids)
    size = np.bincount(eid, minlength=m)
    # start: a tet without predecessor (path), else the smallest incidence (cycle)
    start = np.full(m, -1, dtype=np.int64)
    no_prev = np.flatnonzero(~has_prev)
    start[eid[no_prev]] = no_prev
    cyc = start < 0
    first_inc = np.full(m, np.iinfo(np.int64).max)
    np.minimum.at(first_inc, eid, np.arange(len(eid)))
    start[cyc] = first_inc[cyc]
    offsets = np.concatenate(([0], np.cumsum(size)))
    ring = np.empty(offsets[-1], dtype=np.int64)
    cur = start.copy()
    last_inc = start.copy()
    for step in range(int(size.max(initial=0))):
        live = np.flatnonzero(step < size)
        ring[offsets[live] + step] = ti[cur[live]]
        last_inc[live] = cur[live]
        cur[live] = nxt[cur[live]]
    first_face = np.where(cyc, -1, prev_face[start])
    last_face = np.where(cyc, -1, next_face[last_inc])
    return ring, offsets, first_face, last_face
