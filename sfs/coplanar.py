"""Coplanar faces of a cell made one: a cell exported as triangles (a mesh modeller's
habit) has its planar faces split along diagonals, and two cells may split a face they
share along different ones, so their faces no longer match. Merging each cell's coplanar
neighbours first gives both cells the same polygon back."""

from __future__ import annotations

import numpy as np

from sfs_base.tol import REL

__all__ = ["merge_coplanar_faces"]

Face = tuple[int, ...]


def _normal(p: np.ndarray) -> np.ndarray:
    n = 0.5 * np.cross(p, np.roll(p, -1, axis=0)).sum(axis=0)
    return n / (np.linalg.norm(n) or 1.0)


def merge_coplanar_faces(verts: np.ndarray, faces: list[Face], tol: float,
                         shared: frozenset[tuple[int, ...]] = frozenset()) -> tuple[list[Face], int]:
    """One cell's faces (oriented alike) with every group of coplanar neighbours — joined by
    an edge, normals parallel, within ``tol`` of one plane — merged into one polygon, where
    the group's outline is a single loop. A face another cell has too (``shared``: sorted
    vertex tuples) is never merged: splitting a face to meet two neighbours is meant.
    Returns the faces and how many were merged away."""
    normals = [_normal(verts[list(f)]) for f in faces]
    parent = list(range(len(faces)))

    def find(i: int) -> int:
        while parent[i] != i:
            parent[i] = parent[parent[i]]
            i = parent[i]
        return i

    edge_face = {(f[k], f[(k + 1) % len(f)]): i for i, f in enumerate(faces) for k in range(len(f))}
    free = [tuple(sorted(f)) not in shared for f in faces]
    for (a, b), i in edge_face.items():
        j = edge_face.get((b, a))
        if j is None or not (free[i] and free[j]) or find(i) == find(j) or float(normals[i] @ normals[j]) < 1 - REL:
            continue
        if np.abs((verts[list(faces[j])] - verts[faces[i][0]]) @ normals[i]).max() <= tol:
            parent[find(i)] = find(j)
    groups: dict[int, list[int]] = {}
    for i in range(len(faces)):
        groups.setdefault(find(i), []).append(i)
    out: list[Face] = []
    merged = 0
    for members in groups.values():
        if len(members) == 1:
            out.append(faces[members[0]])
            continue
        edges = {(f[k], f[(k + 1) % len(f)]) for i in members for f in [faces[i]] for k in range(len(f))}
        outline = {a: b for a, b in edges if (b, a) not in edges}
        start = next(iter(outline))
        loop = [start]
        while outline[loop[-1]] != start and len(loop) <= len(outline):
            loop.append(outline[loop[-1]])
        if len(loop) != len(outline) or len(set(outline.values())) != len(outline):
            out += [faces[i] for i in members]  # a ring or a pinched outline: keep the pieces
            continue
        out.append(tuple(loop))
        merged += len(members) - 1
    return out, merged
