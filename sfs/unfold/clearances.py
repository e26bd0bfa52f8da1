"""How close folded pieces that share no surface vertex come, against what their steel needs.

The collision test (:mod:`.collisions`) measures how deep two pieces' middle planes run into
each other, and lets pieces that meet at a shared vertex graze there. Pieces that share no
vertex have no such excuse: their steel must stay apart. A tuck folded in half and a seam's
flange pair are two sheets thick, a face (or a tab lapped onto one) one sheet, so between the
middle planes of two tucks there must be a whole thickness of two sheets (half of each
piece's own), between a tuck and a face one and a half sheets.

The distance between two planar polygons in space is exact here: it is zero where an edge
of one pierces the other, and otherwise taken between an edge of one and an edge of the
other, or a corner of one and the inside of the other.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import shapely

from sfs_base.record import Record
from sfs_base.tol import FLOOR

from .collisions import prepare

__all__ = ["TightPair", "half_thickness", "polygon_distances", "tight_pairs"]


@dataclass(frozen=True)
class TightPair(Record):
    """Two folded pieces sharing no vertex whose middle planes come ``gap_mm`` apart where
    their steel needs ``need_mm``."""

    a: str
    b: str
    gap_mm: float
    need_mm: float


def half_thickness(piece: str, thickness: float) -> float:
    """Half the steel of a piece, by its id: a tuck ("t…") or a flange pair ("s…") is two
    sheets, a face ("f…") or a tab ("b…", which lies on a face) one."""
    return thickness if piece[:1] in ("t", "s") else thickness / 2


def _padded(polys: list[np.ndarray]) -> np.ndarray:
    """(n, k, 3) corners, each ring padded by repeating its last corner (zero-length edges)."""
    k = max(len(P) for P in polys)
    return np.stack([np.vstack([P, np.repeat(P[-1:], k - len(P), axis=0)]) for P in polys])


def _segment_distances(p1: np.ndarray, q1: np.ndarray, p2: np.ndarray, q2: np.ndarray) -> np.ndarray:
    """Distances between segments p1 q1 and p2 q2, all (..., 3) broadcast together; a
    segment may be a point."""
    d1, d2, r = q1 - p1, q2 - p2, p1 - p2
    a = np.einsum("...i,...i", d1, d1)
    e = np.einsum("...i,...i", d2, d2)
    f = np.einsum("...i,...i", d2, r)
    c = np.einsum("...i,...i", d1, r)
    b = np.einsum("...i,...i", d1, d2)
    den = a * e - b * b
    safe_a, safe_e = np.where(a > FLOOR, a, 1.0), np.where(e > FLOOR, e, 1.0)
    s = np.where(den > FLOOR * np.maximum(a * e, 1.0), np.clip((b * f - c * e) / np.where(den > 0, den, 1.0), 0, 1), 0.0)
    t = np.where(e > FLOOR, (b * s + f) / safe_e, 0.0)
    # t out of range: clamp it and find s again for that end
    s = np.where(t < 0, np.clip(-c / safe_a, 0, 1), np.where(t > 1, np.clip((b - c) / safe_a, 0, 1), s))
    s = np.where(a > FLOOR, s, 0.0)
    t = np.clip(t, 0, 1)
    return np.linalg.norm(p1 + d1 * s[..., None] - (p2 + d2 * t[..., None]), axis=-1)


def _inside(X: np.ndarray, P: np.ndarray, n: np.ndarray) -> np.ndarray:
    """(m, q) bool: points X (m, q, 3), projected along n (m, 3) onto the plane of ring P
    (m, k, 3), fall inside it (crossing number in the plane's own axes)."""
    e1 = P[:, 1] - P[:, 0]
    e1 = e1 / np.maximum(np.linalg.norm(e1, axis=1), FLOOR)[:, None]
    e2 = np.cross(n, e1)
    o = P[:, :1]
    px, py = np.einsum("mkj,mj->mk", P - o, e1), np.einsum("mkj,mj->mk", P - o, e2)
    x, y = np.einsum("mqj,mj->mq", X - o, e1), np.einsum("mqj,mj->mq", X - o, e2)
    nxt = (np.arange(P.shape[1]) + 1) % P.shape[1]
    x0, y0 = px[:, None, :], py[:, None, :]
    x1, y1 = px[:, None, nxt], py[:, None, nxt]
    X_, Y_ = x[:, :, None], y[:, :, None]
    straddles = (y0 > Y_) != (y1 > Y_)
    at = x0 + (Y_ - y0) * (x1 - x0) / np.where(y1 != y0, y1 - y0, 1.0)
    return (np.count_nonzero(straddles & (X_ < at), axis=2) % 2) == 1


def polygon_distances(A: np.ndarray, B: np.ndarray, nA: np.ndarray | None = None,
                      nB: np.ndarray | None = None) -> np.ndarray:
    """(m,) the least distance between planar polygons A[i] and B[i] (each (m, k, 3), rings
    padded by repeating a corner; unit normals nA, nB (m, 3) if known): 0 where they cross."""
    if nA is None:
        nA = np.array([prepare(P)[1] for P in A])  # type: ignore[index]
    if nB is None:
        nB = np.array([prepare(P)[1] for P in B])  # type: ignore[index]
    A1, B1 = A[:, (np.arange(A.shape[1]) + 1) % A.shape[1]], B[:, (np.arange(B.shape[1]) + 1) % B.shape[1]]
    best = _segment_distances(A[:, :, None], A1[:, :, None], B[:, None, :], B1[:, None, :]).min(axis=(1, 2))
    for P, P1, Q, nQ in ((A, A1, B, nB), (B, B1, A, nA)):
        k = P.shape[1]
        # a corner of P over the inside of Q (its height above Q's plane), and an edge of P
        # through Q's plane inside Q (they cross): one inside test for both kinds of point
        h = np.einsum("mkj,mj->mk", P - Q[:, :1], nQ)
        h1 = np.einsum("mkj,mj->mk", P1 - Q[:, :1], nQ)
        through = (h * h1) < 0
        f = np.where(through, h / np.where(through, h - h1, 1.0), 0.0)
        inside = _inside(np.concatenate([P, P + f[..., None] * (P1 - P)], axis=1), Q, nQ)
        best = np.minimum(best, np.where(inside[:, :k], np.abs(h), np.inf).min(axis=1))
        best = np.where((through & inside[:, k:]).any(axis=1), 0.0, best)
    return best


def tight_pairs(flaps: dict[str, tuple[np.ndarray, tuple[int, int]]],
                faces: dict[str, tuple[np.ndarray, tuple[int, ...]]], thickness: float) -> list[TightPair]:
    """Every pair of folded pieces — two flaps, or a flap and a face — that share no surface
    vertex and come closer than their steel needs (:func:`half_thickness` of each), closest
    first. flaps : id → (polygon (k, 3), its surface edge); faces : id → (polygon, vertex ids)."""
    items = [(k, P, set(e), True) for k, (P, e) in flaps.items()] + \
            [(k, P, set(v), False) for k, (P, v) in faces.items()]
    items = [it for it in items if prepare(it[1]) is not None]
    if len(items) < 2:
        return []
    need = 2 * thickness  # the most any pair needs (two doubled pieces)
    lo = np.array([P.min(axis=0) for _, P, _, _ in items]) - need
    hi = np.array([P.max(axis=0) for _, P, _, _ in items]) + need
    C = _padded([P for _, P, _, _ in items])
    boxes = shapely.box(lo[:, 0], lo[:, 1], hi[:, 0], hi[:, 1])
    i, j = shapely.STRtree(boxes).query(boxes)  # boxes whose x-y extents meet; z after
    is_flap = np.array([it[3] for it in items])
    keep = (i < j) & (lo[j, 2] <= hi[i, 2]) & (hi[j, 2] >= lo[i, 2]) & (is_flap[i] | is_flap[j])
    pairs = np.array([(a, b) for a, b in zip(i[keep].tolist(), j[keep].tolist()) if not items[a][2] & items[b][2]],
                     dtype=np.int64).reshape(-1, 2)
    if not len(pairs):
        return []
    gaps = polygon_distances(C[pairs[:, 0]], C[pairs[:, 1]])
    out = []
    for (i, j), g in zip(pairs.tolist(), gaps.tolist()):
        want = half_thickness(items[i][0], thickness) + half_thickness(items[j][0], thickness)
        if g < want:
            out.append(TightPair(items[i][0], items[j][0], g, want))
    return sorted(out, key=lambda p: p.gap_mm)
