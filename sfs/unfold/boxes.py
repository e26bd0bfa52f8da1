"""Whether a flat pattern fits the size limit, turned any way: its bounding box over every turn."""

from __future__ import annotations

import numpy as np
from shapely.geometry import Polygon

from sfs_base.tol import EDGE_MM

__all__ = ["box_excess", "fit", "largest_scale"]


def _extents(poly: Polygon) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(turns (t,), widths (t,), heights (t,)) of ``poly``'s bounding box at every turn of its
    convex hull: each hull edge's direction and a quarter-degree grid."""
    hull = np.asarray(poly.convex_hull.exterior.coords)[:-1]
    d = np.diff(np.vstack([hull, hull[:1]]), axis=0)
    turns = np.concatenate([np.arctan2(d[:, 1], d[:, 0]) % np.pi, np.linspace(0.0, np.pi, 720, endpoint=False)])
    c, s = np.cos(turns), np.sin(turns)
    x = hull[:, 0][None] * c[:, None] + hull[:, 1][None] * s[:, None]
    y = -hull[:, 0][None] * s[:, None] + hull[:, 1][None] * c[:, None]
    return turns, np.ptp(x, axis=1), np.ptp(y, axis=1)


def fit(poly: Polygon, limit: tuple[float, float]) -> tuple[float, float, bool]:
    """(long side, short side, fits) of ``poly``'s bounding box turned to fit ``limit``: the
    smallest-area box that fits, or, when none does, the smallest-area box (the minimum
    rotated rectangle alone is a proxy that can miss a fit)."""
    _, ex, ey = _extents(poly)
    ok = (ex <= max(limit) + EDGE_MM) & (ey <= min(limit) + EDGE_MM)
    area = ex * ey
    i = int(np.argmin(np.where(ok, area, np.inf))) if ok.any() else int(np.argmin(area))
    return float(max(ex[i], ey[i])), float(min(ex[i], ey[i])), bool(ok.any())


def largest_scale(poly: Polygon, limit: tuple[float, float], margin: float) -> float:
    """The largest factor ``poly`` may be scaled by and, with ``margin`` mm all round (that
    does not scale: the tucks), still fit ``limit`` at its best turn."""
    _, ex, ey = _extents(poly)
    lo, hi = min(limit) - margin, max(limit) - margin
    if lo <= 0:
        return 0.0
    k = np.minimum(hi / np.maximum(ex, EDGE_MM), lo / np.maximum(ey, EDGE_MM))
    k2 = np.minimum(hi / np.maximum(ey, EDGE_MM), lo / np.maximum(ex, EDGE_MM))
    return float(max(k.max(), k2.max()))


def box_excess(poly: Polygon, limit: tuple[float, float]) -> tuple[float, float]:
    """(excess, turn): how far ``poly`` overshoots ``limit`` at its best turn, in mm (negative:
    the slack it leaves), and that turn in radians (the box's long side along it)."""
    turns, ex, ey = _extents(poly)
    e = np.maximum(ex - max(limit), ey - min(limit))
    i = int(np.argmin(e))
    return float(e[i]), float(turns[i])
