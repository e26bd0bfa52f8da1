"""Crease patterns whose faces join in a tree fold rigidly, exactly: no solve needed.

Where a part's faces, joined across the sides they share, form a tree (no loop round a
vertex), every crease can turn by exactly its share of the written angle, the faces stay
rigid, and each face's pose is its parent's turned about the side between them. Three out
of four parts of a large kit are such trees; the bar-and-hinge solve is left the rest.
"""

from __future__ import annotations

from collections import deque

import numpy as np

from .bar_hinge import BarHinge

__all__ = ["tree_parts", "tree_frames"]


def _side_hinges(model: BarHinge) -> dict[tuple[int, int], int]:
    return {(min(a, b), max(a, b)): i for i, (a, b) in enumerate(model.hinges[:, :2].tolist())}


def _face_sides(model: BarHinge) -> dict[tuple[int, int], list[tuple[int, int, int]]]:
    """(lo, hi) → (face, a, b) for every face running the side a → b."""
    out: dict[tuple[int, int], list[tuple[int, int, int]]] = {}
    for fi, f in enumerate(model.faces):
        for a, b in zip(f.tolist(), np.roll(f, -1).tolist()):
            out.setdefault((min(a, b), max(a, b)), []).append((fi, a, b))
    return out


def tree_parts(model: BarHinge) -> np.ndarray:
    """(parts,) True where a part's faces, joined across shared sides, form a tree."""
    parts = int(model.part.max()) + 1 if len(model.part) else 0
    faces = np.bincount(model.face_part, minlength=parts)
    shared = np.zeros(parts, np.int64)
    for fs in _face_sides(model).values():
        if len(fs) == 2:
            shared[model.face_part[fs[0][0]]] += 1
    return shared == faces - 1


def _rotations(axis: np.ndarray, angles: np.ndarray) -> np.ndarray:
    """(m, 3, 3) rotations about the unit axis (3,) by angles (m,) (right hand)."""
    x, y, z = axis
    K = np.array([[0.0, -z, y], [z, 0.0, -x], [-y, x, 0.0]])
    s, c = np.sin(angles)[:, None, None], np.cos(angles)[:, None, None]
    return np.eye(3) + s * K + (1 - c) * (K @ K)


def tree_frames(model: BarHinge, trees: np.ndarray, shares: np.ndarray) -> np.ndarray:
    """(m, n, 3) the vertices of the tree parts at m sets of crease shares (m, h) of their
    written angles (the others' vertices flat): from each part's first face (held flat, as
    the solve holds its first triangle) across every shared side, the face across turned
    about the side, taken the way the face on this side runs it, by minus the angle."""
    m = len(shares)
    angles = shares * model.target  # (m, h)
    X = np.repeat(model.flat[None], m, axis=0)
    hinge_of = _side_hinges(model)
    sides = _face_sides(model)
    neighbours: dict[int, list[tuple[int, int, int]]] = {}
    for key, fs in sides.items():
        if len(fs) == 2:
            (f, a, b), (g, _, _) = fs
            neighbours.setdefault(f, []).append((g, a, b))
            neighbours.setdefault(g, []).append((f, b, a))
    first_face: dict[int, int] = {}
    for fi, p in enumerate(model.face_part.tolist()):
        first_face.setdefault(p, fi)
    for p in np.flatnonzero(trees).tolist():
        root = first_face[p]
        R = {root: np.repeat(np.eye(3)[None], m, axis=0)}
        t = {root: np.zeros((m, 3))}
        q = deque([root])
        while q:
            f = q.popleft()
            for g, a, b in neighbours.get(f, []):
                if g in R:
                    continue
                h = hinge_of[(min(a, b), max(a, b))]
                pa, pb = model.flat[a], model.flat[b]  # a valley lifts the face across either way round
                Re = _rotations((pb - pa) / np.linalg.norm(pb - pa), -angles[:, h])
                R[g] = R[f] @ Re
                t[g] = np.einsum("mij,j->mi", R[f], pa) - np.einsum("mij,j->mi", R[g], pa) + t[f]
                q.append(g)
        for fi in np.flatnonzero(model.face_part == p).tolist():
            vs = model.faces[fi]
            X[:, vs] = np.einsum("mij,vj->mvi", R[fi], model.flat[vs]) + t[fi][:, None, :]
    return X
