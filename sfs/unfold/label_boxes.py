"""Text boxes for the drawings, and labels placed where they cover nothing else.

A label is a rotated rectangle: its text's advance width (a sans-serif's, erring wide: the
browser may fall back to DejaVu Sans, the widest common one) by its font size, about its
centre. Overlap is the separating-axis test between convex polygons, against every
obstacle at once; a label takes the first of its candidate places that is free.
"""

from __future__ import annotations

import numpy as np

__all__ = ["text_width", "label_box", "circle_box", "as_polygons", "overlapping", "place_label"]

#: advance widths in em of DejaVu Sans (the widest of the fonts a browser picks for
#: "Helvetica, Arial, sans-serif"): digits, the capitals the labels use, and the rest
_EM = {**dict.fromkeys("0123456789", 0.636), "V": 0.684, "M": 0.863, "S": 0.635, "P": 0.603, "U": 0.732,
       " ": 0.318, "°": 0.5, "-": 0.361, "→": 0.838, ".": 0.318}
_OTHER_EM = 0.72  # any other character: a wide capital


def text_width(text: str, size: float) -> float:
    """Advance width (mm) of ``text`` at font ``size`` (mm), erring wide."""
    return size * sum(_EM.get(ch, _OTHER_EM) for ch in text)


def label_box(centre: np.ndarray, angle_deg: float, width: float | np.ndarray, height: float | np.ndarray,
              pad: float | np.ndarray = 0.0) -> np.ndarray:
    """(4, 2) corners of a ``width`` x ``height`` box about ``centre`` (2,), its long side
    turned ``angle_deg`` counter-clockwise from x, grown by ``pad`` all round; given
    centres (c, 2) and widths, heights and pads (c,), (c, 4, 2)."""
    a = np.radians(angle_deg)
    u, v = np.array([np.cos(a), np.sin(a)]), np.array([-np.sin(a), np.cos(a)])
    hw = (np.asarray(width, float) / 2 + pad)[..., None, None]
    hh = (np.asarray(height, float) / 2 + pad)[..., None, None]
    corners = np.array([[-1, -1], [1, -1], [1, 1], [-1, 1]], float)
    return np.asarray(centre, float)[..., None, :] + hw * corners[:, :1] * u + hh * corners[:, 1:] * v


def circle_box(centre: np.ndarray, r: float) -> np.ndarray:
    """(8, 2): the octagon round a circle of radius ``r`` (it holds the circle)."""
    a = np.arange(8) * np.pi / 4 + np.pi / 8
    return centre + (r / np.cos(np.pi / 8)) * np.stack([np.cos(a), np.sin(a)], axis=1)


def _normals(poly: np.ndarray) -> np.ndarray:
    """(..., k, 2) edge normals of polygons (..., k, 2), unit (0 for a repeated vertex)."""
    e = np.roll(poly, -1, axis=-2) - poly
    n = np.stack([-e[..., 1], e[..., 0]], axis=-1)
    length = np.linalg.norm(n, axis=-1, keepdims=True)
    return np.divide(n, length, out=np.zeros_like(n), where=length > 0)


def as_polygons(polys: list[np.ndarray], m: int = 8) -> np.ndarray:
    """(n, m, 2): convex polygons of at most ``m`` corners, each short one repeating its last
    corner (a zero edge has no axis, so the test is unchanged)."""
    if not polys:
        return np.zeros((0, m, 2))
    return np.array([np.vstack([p, np.repeat(p[-1:], m - len(p), axis=0)]) for p in polys])


def overlapping(polys: np.ndarray, others: np.ndarray, slack: float = 1e-9) -> np.ndarray:
    """(c, n) bool: which convex ``polys`` (c, k, 2) overlap which convex ``others``
    (n, m, 2) by more than ``slack`` (touching is not overlapping): the separating-axis test,
    every pair at once."""
    c, n = len(polys), len(others)
    if c == 0 or n == 0:
        return np.zeros((c, n), dtype=bool)
    axes = np.concatenate([np.broadcast_to(_normals(polys)[:, None], (c, n, polys.shape[1], 2)),
                           np.broadcast_to(_normals(others)[None], (c, n, others.shape[1], 2))], axis=2)
    p = np.einsum("cnad,ckd->cnak", axes, polys)
    q = np.einsum("cnad,nmd->cnam", axes, others)
    apart = (p.max(axis=3) <= q.min(axis=3) + slack) | (q.max(axis=3) <= p.min(axis=3) + slack)
    live = np.linalg.norm(axes, axis=3) > 0
    return ~(apart & live).any(axis=2)


def place_label(candidates: np.ndarray, obstacles: np.ndarray, within: np.ndarray | None = None,
                chunk: int = 16) -> int:
    """The index of the first of the convex ``candidates`` (c, k, 2) that overlaps none of
    the convex ``obstacles`` (n, m, 2, see :func:`as_polygons`) and lies inside the rectangle
    ``within`` (lo, hi) (2, 2); -1 if none does. ``chunk`` candidates at a time (most
    labels fit among the first): boxes first, all pairs at once, then the exact test on the
    pairs whose boxes meet."""
    olo, ohi = obstacles.min(axis=1), obstacles.max(axis=1)
    for start in range(0, len(candidates), chunk):
        cand = candidates[start:start + chunk]
        lo, hi = cand.min(axis=1), cand.max(axis=1)
        ok = np.ones(len(cand), dtype=bool)
        if within is not None:
            ok &= (lo >= within[0]).all(axis=1) & (hi <= within[1]).all(axis=1)
        ci, oi = np.nonzero(((lo[:, None] < ohi[None]) & (olo[None] < hi[:, None])).all(axis=2) & ok[:, None])
        if len(ci):
            ok[ci[_pair_overlaps(cand[ci], obstacles[oi])]] = False
        free = np.flatnonzero(ok)
        if len(free):
            return start + int(free[0])
    return -1


def _pair_overlaps(a: np.ndarray, b: np.ndarray, slack: float = 1e-9) -> np.ndarray:
    """(p,) bool: convex a[i] (p, k, 2) overlaps convex b[i] (p, m, 2)."""
    axes = np.concatenate([_normals(a), _normals(b)], axis=1)
    p = np.einsum("pad,pkd->pak", axes, a)
    q = np.einsum("pad,pmd->pam", axes, b)
    apart = (p.max(axis=2) <= q.min(axis=2) + slack) | (q.max(axis=2) <= p.min(axis=2) + slack)
    return ~(apart & (np.linalg.norm(axes, axis=2) > 0)).any(axis=1)
