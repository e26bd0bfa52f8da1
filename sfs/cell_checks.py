"""Checks between the cells of a force diagram: a face is shared by at most two cells, and
no two cells overlap (convex cells of a force diagram tile space: they may only touch).
Two overlapping cells, or two cells on the same side of the face they share, give a surface
that looks valid and a structure that is not."""

from __future__ import annotations

import numpy as np
from scipy.optimize import linprog
from scipy.spatial import cKDTree

from sfs_base.errors import InputError

__all__ = ["check_shared_faces", "check_overlaps", "overlap_depth"]

Cell = tuple[tuple[int, ...], ...]

#: of the diagram's diagonal: cells may overlap this deep (float noise of shared faces)
OVERLAP_REL = 1e-6


def check_shared_faces(cells: list[Cell], names: list[str], source: str | None) -> None:
    owners: dict[tuple[int, ...], list[int]] = {}
    for ci, cell in enumerate(cells):
        for f in cell:
            owners.setdefault(tuple(sorted(f)), []).append(ci)
    for key, cs in owners.items():
        if len(cs) > 2:
            raise InputError(f"face {list(key)} is on {len(cs)} cells "
                             f"({', '.join(names[c] for c in cs)}); at most two may share a face",
                             source=source, obj=names[cs[2]])
        if len(cs) == 2 and cs[0] == cs[1]:
            raise InputError(f"face {list(key)} appears twice in the same cell",
                             source=source, obj=names[cs[0]])


def _halfspaces(V: np.ndarray, cell: Cell) -> tuple[np.ndarray, np.ndarray]:
    """(k, 3) unit outward normals and (k,) offsets of a convex cell's faces (n · x ≤ d)."""
    N, d = [], []
    for f in cell:
        P = V[list(f)]
        n = np.cross(P[1:-1] - P[0], P[2:] - P[0]).sum(axis=0)  # the fan of a planar polygon
        n /= np.linalg.norm(n)
        N.append(n)
        d.append(float(n @ P.mean(axis=0)))
    return np.array(N), np.array(d)


def overlap_depth(a: tuple[np.ndarray, np.ndarray], b: tuple[np.ndarray, np.ndarray]) -> float:
    """Radius of the largest ball inside both convex cells, given as half-spaces (0 when they
    only touch or are apart): one LP, max t with n · x + t ≤ d on every face of both."""
    N = np.vstack([a[0], b[0]])
    d = np.concatenate([a[1], b[1]])
    res = linprog(c=[0, 0, 0, -1], A_ub=np.column_stack([N, np.ones(len(N))]), b_ub=d,
                  bounds=[(None, None)] * 3 + [(None, None)], method="highs")
    return max(0.0, float(res.x[3])) if res.status == 0 else 0.0


def check_overlaps(V: np.ndarray, cells: list[Cell], names: list[str], diag: float, source: str | None) -> None:
    """Raise :class:`InputError` naming two cells that overlap deeper than 1e-6 of the
    diagram's diagonal. Only cells whose boxes overlap in volume are tested."""
    lo = np.array([V[[v for f in c for v in f]].min(axis=0) for c in cells])
    hi = np.array([V[[v for f in c for v in f]].max(axis=0) for c in cells])
    centre, radius = (lo + hi) / 2, np.linalg.norm(hi - lo, axis=1) / 2
    pairs = np.array(sorted(cKDTree(centre).query_pairs(2 * radius.max())), dtype=np.int64).reshape(-1, 2)
    tol = OVERLAP_REL * diag
    i, j = pairs[:, 0], pairs[:, 1]
    boxed = np.all(np.minimum(hi[i], hi[j]) - np.maximum(lo[i], lo[j]) > tol, axis=1)
    spaces: dict[int, tuple[np.ndarray, np.ndarray]] = {}
    corners: dict[int, np.ndarray] = {}
    for a, b in pairs[boxed].tolist():
        for c in (a, b):
            if c not in spaces:
                spaces[c] = _halfspaces(V, cells[c])
                corners[c] = V[sorted({v for f in cells[c] for v in f})]
        # a face plane of one with all of the other outside it separates them (neighbours:
        # the face they share); only what no face separates needs the LP
        if any(np.any(np.all(corners[q] @ spaces[p][0].T - spaces[p][1] >= -tol, axis=0)) for p, q in ((a, b), (b, a))):
            continue
        depth = overlap_depth(spaces[a], spaces[b])
        if depth > tol:
            shared = {tuple(sorted(f)) for f in cells[a]} & {tuple(sorted(f)) for f in cells[b]}
            how = "lie on the same side of the face they share" if shared else "overlap"
            raise InputError(f"{names[a]} and {names[b]} {how} (a ball of radius {depth:.3g} fits inside both): "
                             "the cells of a force diagram may only touch", source=source, obj=names[b])
