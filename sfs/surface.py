"""The shellular surface: one vertex per tet, one face per interior mixed force edge.

A face dual to a mixed edge is the cycle of form nodes of the tets around that edge. It
lies in the plane perpendicular to the edge, so faces are planar exactly when the
reciprocal is exact. Faces dual to labyrinth edges are never built. At the boundary a
mixed edge has an open fan of tets; its face is closed by the two external force edges,
cut at ``boundary_length``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import connected_components

from sfs_base.errors import TopologyError
from sfs_base.record import Record

from .complex import TetAdjacency, edge_rings, tet_adjacency, unique_edges
from .reciprocal import FormDiagram
from .tets import TetComplex

__all__ = ["Surface", "SurfaceReport", "shellular_surface", "surface_report", "face_corners"]


@dataclass(frozen=True)
class Surface:
    """A polygonal surface.

    vertices : (n, 3) float
    face_vertices : (Σ k,) int — the faces' vertex ids, face after face
    face_offsets : (f + 1,) int — face i is ``face_vertices[face_offsets[i]:face_offsets[i+1]]``
    face_source : (f, 2) int — the force edge each face is dual to (or, after smoothing,
        the parent face id in column 0 and -1)
    n_nodes : the first ``n_nodes`` vertices are form nodes (one per tet); the rest are
        ends of external force edges
    """

    vertices: np.ndarray
    face_vertices: np.ndarray
    face_offsets: np.ndarray
    face_source: np.ndarray
    n_nodes: int

    @property
    def n_faces(self) -> int:
        return len(self.face_offsets) - 1

    @property
    def face_sizes(self) -> np.ndarray:
        return np.diff(self.face_offsets)

    def faces(self) -> list[list[int]]:
        """Faces as Python lists (for writers)."""
        fv = self.face_vertices.tolist()
        fo = self.face_offsets.tolist()
        return [fv[fo[i]:fo[i + 1]] for i in range(len(fo) - 1)]


def face_corners(face_offsets: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """For every corner: its face, the next corner and the previous corner (flat ids)."""
    sizes = np.diff(face_offsets)
    face = np.repeat(np.arange(len(sizes)), sizes)
    idx = np.arange(face_offsets[-1])
    local = idx - face_offsets[face]
    nxt = face_offsets[face] + (local + 1) % sizes[face]
    prv = face_offsets[face] + (local - 1) % sizes[face]
    return face, nxt, prv


def shellular_surface(tc: TetComplex, colours: np.ndarray, form: FormDiagram | None = None,
                      boundary_length: float | None = None, adj: TetAdjacency | None = None) -> Surface:
    """Build the SFS surface of a 2+2-coloured tet complex.

    form : the reciprocal; without it (periodic or topology-only use) vertices are tet
        centroids and boundary faces are left open (no external edges)
    boundary_length : drawn length of the external force edges (default: the mean member
        length)
    Faces are oriented right-handed about the force edge from its A to its B vertex.
    """
    if adj is None:
        adj = tet_adjacency(tc.tets)
    ec = colours[adj.edges]
    mixed = np.flatnonzero(ec[:, 0] != ec[:, 1])
    if form is None:
        mixed = mixed[~adj.edge_boundary[mixed]]
    ring, off, first_face, last_face = edge_rings(tc.tets, adj, mixed)
    t = len(tc.tets)
    if form is not None:
        nodes = form.nodes
        bf = adj.boundary_faces
        ext_index = np.full(len(adj.faces), -1, dtype=np.int64)
        ext_index[bf] = t + np.arange(len(bf))
        if boundary_length is None:
            lengths = np.linalg.norm(nodes[form.edges[:, 1]] - nodes[form.edges[:, 0]], axis=1)
            boundary_length = float(lengths.mean()) if len(lengths) else 1.0
        ext_pts = nodes[form.ext_nodes] + boundary_length * form.ext_dir
        verts = np.vstack([nodes, ext_pts])
    else:
        verts = tc.vertices[tc.tets].mean(axis=1) if not tc.periodic else np.zeros((t, 3))
        ext_index = None
    sizes = np.diff(off)
    is_path = first_face >= 0
    new_sizes = sizes + 2 * is_path
    new_off = np.concatenate(([0], np.cumsum(new_sizes)))
    fv = np.empty(new_off[-1], dtype=np.int64)
    # place ring tets after a one-slot gap for paths
    pos = np.repeat(new_off[:-1] + is_path, sizes) + (np.arange(off[-1]) - np.repeat(off[:-1], sizes))
    fv[pos] = ring
    if is_path.any():
        assert ext_index is not None
        fv[new_off[:-1][is_path]] = ext_index[first_face[is_path]]
        fv[new_off[1:][is_path] - 1] = ext_index[last_face[is_path]]
    # orient from the A vertex to the B vertex
    lo_is_b = colours[adj.edges[mixed, 0]] == 1
    if lo_is_b.any():
        for f in np.flatnonzero(lo_is_b):
            a, b = new_off[f], new_off[f + 1]
            fv[a:b] = fv[a:b][::-1]
    if len(fv) and fv.min() < 0:  # a ring that runs onto the boundary without an external face there
        raise TopologyError("the surface is not a 2-manifold: a ring of tets round an edge meets the boundary "
                            "without a boundary face; do cells of the force diagram meet at a T-junction, a face of "
                            "one against part of a face of another?")
    return Surface(verts, fv, new_off, adj.edges[mixed].copy(), t)


@dataclass(frozen=True)
class SurfaceReport(Record):
    """Counts and checks of a surface (see :func:`surface_report`)."""

    V: int
    E: int
    F: int
    chi: int
    genus: float | None
    components: int
    boundary_loops: int
    boundary_edges: int
    nonmanifold_edges: int
    nonmanifold_vertices: int
    orientable: bool
    manifold: bool
    odd_interior_faces: int
    face_sizes: dict[int, int]
    interior_vertex_degrees: dict[int, int]
    max_planarity: float
    interior_vertices: int
    anticlastic_vertices: int
    max_angle_defect: float | None
    gauss_bonnet_error: float


def surface_report(s: Surface) -> SurfaceReport:
    """Counts and checks: manifoldness, orientation, parity, planarity, χ, genus, curvature."""
    fv, fo = s.face_vertices, s.face_offsets
    nf = s.n_faces
    if nf == 0:
        raise TopologyError("the surface has no faces")
    face, nxt, prv = face_corners(fo)
    edges, ce = unique_edges(fv, fv[nxt])
    efaces = np.bincount(ce, minlength=len(edges))
    used = np.unique(fv)
    V, E, F = len(used), len(edges), nf
    chi = V - E + F
    boundary_edges = int((efaces == 1).sum())
    nonmanifold_edges = int((efaces > 2).sum())
    # orientation: an edge on two faces must be traversed once each way
    forward = fv < fv[nxt]
    fw = np.bincount(ce, weights=forward, minlength=len(edges))
    orientable = bool(np.all(fw[efaces == 2] == 1))
    # vertex manifoldness: the corners at a vertex form one fan
    two = np.flatnonzero(efaces == 2)
    order = np.argsort(ce, kind="stable")
    starts = np.searchsorted(ce[order], two)
    c1, c2 = order[starts], order[starts + 1]
    # corners c1 (u->v in f1) and c2 (v->u in f2 if oriented): join the corners at each end
    a1, b1 = c1, nxt[c1]
    a2, b2 = c2, nxt[c2]
    same_dir = fv[a1] == fv[a2]
    j_u = np.where(same_dir, a2, b2)
    j_v = np.where(same_dir, b2, a2)
    m = len(fv)
    g = coo_matrix((np.ones(2 * len(two)), (np.concatenate([a1, b1]), np.concatenate([j_u, j_v]))), shape=(m, m))
    _, comp = connected_components(g, directed=False)
    fans = np.zeros(int(fv.max()) + 1, dtype=np.int64)
    pairs = np.unique(np.stack([fv, comp], axis=1), axis=0)
    np.add.at(fans, pairs[:, 0], 1)
    nonmanifold_vertices = int((fans[used] > 1).sum())
    # boundary loops: components of the boundary-edge graph
    be = edges[efaces == 1]
    loops = 0
    if len(be):
        n = int(fv.max()) + 1
        gb = coo_matrix((np.ones(len(be)), (be[:, 0], be[:, 1])), shape=(n, n))
        ncomp, lab = connected_components(gb, directed=False)
        loops = len(np.unique(lab[np.unique(be)]))
    # connected components of the surface
    n = int(fv.max()) + 1
    gs = coo_matrix((np.ones(len(edges)), (edges[:, 0], edges[:, 1])), shape=(n, n))
    _, lab = connected_components(gs, directed=False)
    components = len(np.unique(lab[used]))
    genus = (2 * components - chi - loops) / 2 if orientable else None
    # face parity: faces not touching the boundary should have an even number of sides
    sizes = s.face_sizes
    bvert = np.zeros(n, dtype=bool)
    bvert[be.ravel()] = True
    touches = np.zeros(nf, dtype=bool)
    np.logical_or.at(touches, face, bvert[fv])
    odd_interior = int(((sizes % 2 == 1) & ~touches).sum())
    # degree of interior vertices
    deg = np.bincount(edges.ravel(), minlength=n)
    interior_v = used[~bvert[used]]
    planarity = _planarity(s)
    # angle defects
    p = s.vertices
    e1 = p[fv[nxt]] - p[fv]
    e0 = p[fv[prv]] - p[fv]
    ang = np.arctan2(np.linalg.norm(np.cross(e0, e1), axis=1), np.einsum("ij,ij->i", e0, e1))
    asum = np.bincount(fv, weights=ang, minlength=n)
    defect = 2 * np.pi - asum[interior_v]
    turning = np.pi - asum[used[bvert[used]]]
    hist = np.bincount(sizes)
    return SurfaceReport(
        V=int(V), E=int(E), F=int(F), chi=int(chi),
        genus=genus, components=components, boundary_loops=int(loops),
        boundary_edges=boundary_edges, nonmanifold_edges=nonmanifold_edges,
        nonmanifold_vertices=nonmanifold_vertices, orientable=orientable,
        manifold=nonmanifold_edges == 0 and nonmanifold_vertices == 0,
        odd_interior_faces=odd_interior,
        face_sizes={int(k): int(v) for k, v in enumerate(hist) if v},
        interior_vertex_degrees={int(k): int(v) for k, v in enumerate(np.bincount(deg[interior_v])) if v},
        max_planarity=planarity,
        interior_vertices=int(len(interior_v)),
        anticlastic_vertices=int((defect < 0).sum()),
        max_angle_defect=float(defect.max(initial=-np.inf)) if len(defect) else None,
        gauss_bonnet_error=float(abs(defect.sum() + turning.sum() - 2 * np.pi * chi)),
    )


def _planarity(s: Surface) -> float:
    """Largest distance of a face vertex from its face's best-fit plane over the face size."""
    fv, fo = s.face_vertices, s.face_offsets
    sizes = s.face_sizes
    worst = 0.0
    for k in np.unique(sizes):
        if k <= 3:
            continue
        ids = np.flatnonzero(sizes == k)
        idx = fo[ids][:, None] + np.arange(k)[None]
        pts = s.vertices[fv[idx]]  # (m, k, 3)
        cen = pts.mean(axis=1, keepdims=True)
        q = pts - cen
        _, sv, vt = np.linalg.svd(q, full_matrices=False)
        normal = vt[:, -1, :]
        dev = np.abs(np.einsum("mkj,mj->mk", q, normal)).max(axis=1)
        size = np.linalg.norm(q, axis=2).max(axis=1)
        ok = size > 0
        if ok.any():
            worst = max(worst, float((dev[ok] / size[ok]).max()))
    return worst
