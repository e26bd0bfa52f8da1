"""Connectivity and planar frames of a polygonal surface, for fabrication.

Every face gets an isometric 2D frame (origin at its first vertex, x along its first
edge, y = n × x) in which it is counter-clockwise: flattening a face is reading its frame.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from sfs_base.errors import InputError
from sfs_base.tol import FLOOR, TINY

from ..complex import unique_edges
from ..surface import Surface, face_corners

__all__ = ["PolyTopology", "poly_topology", "check_fabricable"]


@dataclass(frozen=True)
class PolyTopology:
    """Edges, faces and frames of a polygonal surface.

    edges : (e, 2) int — sorted vertex pairs
    edge_faces : (e, 2) int — the faces on each edge (-1 for a boundary edge)
    corner_edge : (Σ k,) int — edge id of the side leaving each corner
    corner_face : (Σ k,) int
    normals : (f, 3) float — unit Newell normals
    areas : (f,) float
    centroids : (f, 3) float
    frames : (f, 3, 3) float — rows x, y, n of each face frame; origin = first vertex
    local : (Σ k, 2) float — every corner in its face's frame
    """

    edges: np.ndarray
    edge_faces: np.ndarray
    corner_edge: np.ndarray
    corner_face: np.ndarray
    normals: np.ndarray
    areas: np.ndarray
    centroids: np.ndarray
    frames: np.ndarray
    local: np.ndarray

    def face_adjacency(self) -> np.ndarray:
        """(m, 3) int rows (face a, face b, edge) for every interior edge."""
        inner = np.flatnonzero(self.edge_faces[:, 1] >= 0)
        return np.stack([self.edge_faces[inner, 0], self.edge_faces[inner, 1], inner], axis=1)


def poly_topology(s: Surface) -> PolyTopology:
    fv, fo = s.face_vertices, s.face_offsets
    face, nxt, _ = face_corners(fo)
    u, v = fv, fv[nxt]
    edges, inv = unique_edges(u, v)
    count = np.bincount(inv, minlength=len(edges))
    if count.max(initial=0) > 2:
        bad = int(np.argmax(count))
        raise InputError(f"non-manifold edge {edges[bad].tolist()} is on {count[bad]} faces",
                         obj=f"faces {sorted(set(face[inv == bad].tolist()))}")
    order = np.argsort(inv, kind="stable")
    starts = np.searchsorted(inv[order], np.arange(len(edges)))
    ef = np.full((len(edges), 2), -1, dtype=np.int64)
    ef[:, 0] = face[order[starts]]
    two = count == 2
    ef[two, 1] = face[order[starts[two] + 1]]
    p = s.vertices
    # Newell's area vector summed over ragged faces (sfs.force's works on padded cells)
    cross = np.cross(p[u], p[v])
    vec = np.zeros((s.n_faces, 3))
    np.add.at(vec, face, 0.5 * cross)
    area = np.linalg.norm(vec, axis=1)
    normals = vec / np.where(area > 0, area, 1.0)[:, None]
    cen = np.zeros((s.n_faces, 3))
    np.add.at(cen, face, p[u])
    cen /= np.diff(fo)[:, None]
    first = fo[:-1]
    x = p[fv[first + 1]] - p[fv[first]]
    x /= np.linalg.norm(x, axis=1)[:, None]
    y = np.cross(normals, x)
    frames = np.stack([x, y, normals], axis=1)
    rel = p[fv] - p[fv[first[face]]]
    local = np.einsum("cij,cj->ci", frames[face][:, :2], rel)
    return PolyTopology(edges, ef, inv, face, normals, area, cen, frames, local)


def check_fabricable(s: Surface, topo: PolyTopology, planar_tol: float = 1e-6,
                     source: str | None = None) -> None:
    """Reject what cannot be made from flat sheet: zero-area or non-planar faces."""
    fv = s.face_vertices
    face = topo.corner_face
    zero = np.flatnonzero(topo.areas <= FLOOR * max(float(topo.areas.max(initial=0)), TINY))
    if len(zero):
        raise InputError("zero-area faces cannot be cut", source=source, obj=f"faces {zero[:20].tolist()}")
    p = s.vertices[fv]
    dev = np.abs(np.einsum("ij,ij->i", p - topo.centroids[face], topo.normals[face]))
    size = np.sqrt(topo.areas)[face]
    bad = np.unique(face[dev > planar_tol * size])
    if len(bad):
        worst = float((dev / size).max())
        raise InputError(f"{len(bad)} non-planar faces (worst {worst:.2e} of the face size); "
                         "only planar faces can be cut from flat sheet", source=source,
                         obj=f"faces {bad[:20].tolist()}")
