"""Do the folded flaps run through each other? Tucks (folded in half: one double flap per
tucked edge), flanges (one pair per seam edge, back to back) and faces, as planar polygons
in 3D.

Two polygons in different planes meet along the line where the planes cross; what each
polygon covers of that line is a set of intervals (its edges crossing the other plane, in
pairs, so a non-convex face works too), and the length both cover is how far they run
through each other. Flaps that only touch — at the vertex they share, or along their own
edge — cover next to nothing in common; anything longer than the sheet thickness is a
collision. A flap is not tested against the faces of its own edge.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..record import Record

__all__ = ["Collision", "overlap_length", "collisions"]


@dataclass(frozen=True)
class Collision(Record):
    """Two folded pieces (``t<edge>`` a tuck, ``s<edge>`` a seam's flanges, ``f<face>``) run
    ``depth_mm`` through each other."""

    a: str
    b: str
    depth_mm: float


def _plane(P: np.ndarray) -> tuple[np.ndarray, float] | None:
    c = P.mean(axis=0)
    n = np.cross(P[np.arange(len(P))] - c, P[(np.arange(len(P)) + 1) % len(P)] - c).sum(axis=0)
    norm = np.linalg.norm(n)
    if norm < 1e-12:
        return None
    n = n / norm
    return n, float(n @ c)


def _intervals(P: np.ndarray, n: np.ndarray, d: float, x0: np.ndarray, u: np.ndarray) -> list[tuple[float, float]]:
    """What polygon P (k, 3) covers of the line x0 + t u, which lies in P's plane and in the
    plane n · x = d: its edges cross that plane at points, taken in pairs along the line."""
    s = P @ n - d
    s = np.where(np.abs(s) < 1e-6, 1e-6, s)  # a corner on the plane (to a micron) counts on one side
    s1 = np.roll(s, -1)
    cross = np.flatnonzero(s * s1 < 0)
    if len(cross) < 2:
        return []
    Q, Q1 = P[cross], np.roll(P, -1, axis=0)[cross]
    f = (s[cross] / (s[cross] - s1[cross]))[:, None]
    t = np.sort(((Q + f * (Q1 - Q)) - x0) @ u)
    return [(float(t[i]), float(t[i + 1])) for i in range(0, len(t) - 1, 2)]


def overlap_length(A: np.ndarray, B: np.ndarray) -> float:
    """Length of the segment(s) two planar polygons (k, 3) share (0 for parallel planes)."""
    pa, pb = _plane(A), _plane(B)
    if pa is None or pb is None:
        return 0.0
    (na, da), (nb, db) = pa, pb
    u = np.cross(na, nb)
    if np.linalg.norm(u) < 1e-6:  # parallel planes (coplanar overlap is not measured here)
        return 0.0
    u /= np.linalg.norm(u)
    # a point on both planes: the least-norm solution of na·x = da, nb·x = db
    M = np.stack([na, nb])
    x0 = M.T @ np.linalg.solve(M @ M.T, np.array([da, db]))
    ia, ib = _intervals(A, nb, db, x0, u), _intervals(B, na, da, x0, u)
    return float(sum(max(0.0, min(a1, b1) - max(a0, b0)) for a0, a1 in ia for b0, b1 in ib))


def collisions(flaps: dict[str, tuple[np.ndarray, tuple[int, int]]], faces: dict[str, tuple[np.ndarray, tuple[int, ...]]],
               clearance: float) -> list[Collision]:
    """Every pair of flaps, and of a flap and a face not on its edge, that overlap by more
    than ``clearance`` mm.

    flaps : id → (polygon (k, 3), its surface edge); faces : id → (polygon (k, 3), vertex ids)
    """
    items = [(k, P, set(e), True) for k, (P, e) in flaps.items()] + \
            [(k, P, set(v), False) for k, (P, v) in faces.items()]
    lo = np.array([P.min(axis=0) for _, P, _, _ in items]) - clearance
    hi = np.array([P.max(axis=0) for _, P, _, _ in items]) + clearance
    out: list[Collision] = []
    for i in range(len(items)):
        if not items[i][3]:
            continue  # pairs start at a flap
        touch = np.flatnonzero(np.all(lo <= hi[i], axis=1) & np.all(hi >= lo[i], axis=1))
        for j in touch.tolist():
            if j == i or (items[j][3] and j < i):
                continue
            if not items[j][3] and items[i][2] <= items[j][2]:
                continue  # the faces of the flap's own edge
            depth = overlap_length(items[i][1], items[j][1])
            if depth > clearance:
                out.append(Collision(items[i][0], items[j][0], depth))
    return out
