"""Bottom-left fit of a polygon into a free region, by grid search.

Every grid translation is tested at once — all the shape's vertices against the free
region (``shapely.intersects_xy`` on a prepared geometry) — and the lowest, then leftmost,
that passes is confirmed with an exact ``covers`` test (a notch of the region can poke
in between vertices). Used for part-in-part and to fill the room nesting leaves on a sheet.
"""

from __future__ import annotations

import numpy as np
import shapely
from shapely import affinity
from shapely.geometry import Polygon

from sfs_base.tol import ZERO

__all__ = ["bottom_left_fit", "FREE_ANGLES"]

#: angles tried for "free" rotation
FREE_ANGLES = tuple(float(a) for a in range(0, 360, 15))
MAX_CANDIDATES = 20_000  # grid points per angle; the step grows to stay below


def bottom_left_fit(free, shape: Polygon, angles: tuple[float, ...] | list[float],
                    step: float) -> tuple[float, float, float] | None:
    """(angle, x, y) placing ``shape`` (rotated about the origin, then translated) wholly
    inside ``free`` (a polygon or multipolygon), lowest then leftmost over the grid of
    spacing ``step`` and every angle; None if it fits nowhere."""
    if free.is_empty or shape.area > free.area:
        return None
    shapely.prepare(free)
    fx0, fy0, fx1, fy1 = free.bounds
    best: tuple[float, float, float] | None = None
    for ang in angles:
        g = affinity.rotate(shape, ang, origin=(0, 0))
        gx0, gy0, gx1, gy1 = g.bounds
        span_x, span_y = (fx1 - fx0) - (gx1 - gx0), (fy1 - fy0) - (gy1 - gy0)
        if span_x < 0 or span_y < 0:
            continue
        h = max(step, np.sqrt(max(span_x, ZERO) * max(span_y, ZERO) / MAX_CANDIDATES))
        xs = fx0 - gx0 + np.linspace(0.0, span_x, max(2, int(span_x / h) + 1))
        ys = fy0 - gy0 + np.linspace(0.0, span_y, max(2, int(span_y / h) + 1))
        if best is not None:
            ys = ys[ys <= best[2]]  # nothing higher can win
        if not len(ys):
            continue
        tx, ty = (a.ravel() for a in np.meshgrid(xs, ys))  # row by row: bottom first
        verts = np.asarray(g.exterior.coords)[:-1]
        px = verts[None, :, 0] + tx[:, None]
        py = verts[None, :, 1] + ty[:, None]
        ok = shapely.intersects_xy(free, px.ravel(), py.ravel()).reshape(px.shape).all(axis=1)
        for k in np.flatnonzero(ok)[:64]:
            if free.covers(affinity.translate(g, tx[k], ty[k])):
                if best is None or (ty[k], tx[k]) < (best[2], best[1]):
                    best = (float(ang), float(tx[k]), float(ty[k]))
                break
    return best
