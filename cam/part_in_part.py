"""Part-in-part: small parts placed inside the large cut-outs of bigger ones before nesting.

A cut-out's material is scrap once it is cut, so a part that fits inside one (with the gap
to the cut-out's edge) costs no sheet at all. Each host then goes through nesting with its
guests fixed in its own frame. One level only: a guest hosts nothing. The cut order must
finish every guest before its host is cut (the slug of the cut-out then drops with the
guest already free), which ``order_cuts`` does when it is told who sits inside whom.

Placement inside a cut-out is bottom-left on a grid of translations: every guest vertex is
tested against the free region at once (``shapely.contains_xy``), and the first grid point
that passes is confirmed with an exact polygon containment test.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import shapely
from shapely import affinity
from shapely.geometry import Polygon

from .nesting import Placement
from .prepare import PreparedPart

__all__ = ["Inlay", "fill_cutouts", "compose"]

#: grid points per side of a cut-out when searching for a place
GRID = 48
#: angles tried for "free" rotation
FREE_ANGLES = tuple(float(a) for a in range(0, 360, 15))


@dataclass(frozen=True)
class Inlay:
    """``guest`` sits inside a cut-out of ``host``, placed in the host's own frame."""

    guest: str
    host: str
    placement: Placement


def compose(host: Placement, inner: Placement) -> Placement:
    """The placement of a guest on the sheet: ``host`` ∘ ``inner`` (both rotate, then translate)."""
    a = np.radians(host.rotation)
    c, s = np.cos(a), np.sin(a)
    tx, ty = inner.translation
    x = c * tx - s * ty + host.translation[0]
    y = s * tx + c * ty + host.translation[1]
    return Placement(inner.part, (host.rotation + inner.rotation) % 360.0, (float(x), float(y)))


def _place_in(free, shape: Polygon, angles: tuple[float, ...]) -> tuple[float, float, float] | None:
    """(angle, x, y): the bottom-left placement of ``shape`` wholly inside ``free`` (a
    (multi)polygon), over every angle; None if there is none."""
    fx0, fy0, fx1, fy1 = free.bounds
    best: tuple[float, float, float] | None = None
    for ang in angles:
        g = affinity.rotate(shape, ang, origin=(0, 0))
        gx0, gy0, gx1, gy1 = g.bounds
        if gx1 - gx0 > fx1 - fx0 or gy1 - gy0 > fy1 - fy0:
            continue
        xs = np.linspace(fx0 - gx0, fx1 - gx1, GRID)
        ys = np.linspace(fy0 - gy0, fy1 - gy1, GRID)
        tx, ty = (a.ravel() for a in np.meshgrid(xs, ys))  # row by row: bottom first
        verts = np.asarray(g.exterior.coords)[:-1]
        px = verts[None, :, 0] + tx[:, None]
        py = verts[None, :, 1] + ty[:, None]
        ok = shapely.contains_xy(free, px.ravel(), py.ravel()).reshape(px.shape).all(axis=1)
        for k in np.flatnonzero(ok)[:64]:  # exact check: a notch of the cut-out may poke in between vertices
            cand = affinity.translate(g, tx[k], ty[k])
            if free.contains(cand):
                if best is None or (ty[k], tx[k]) < (best[2], best[1]):
                    best = (ang, float(tx[k]), float(ty[k]))
                break
    return best


def fill_cutouts(parts: dict[str, PreparedPart], gap: float, rotations: list[float] | None) -> list[Inlay]:
    """Put parts into the cut-outs of others where they fit, largest cut-outs and guests first.

    gap : least distance between a guest and its cut-out's edge (and between guests);
    rotations : allowed angles (None for free rotation).
    """
    angles = tuple(rotations) if rotations is not None else FREE_ANGLES
    by_area = sorted(parts, key=lambda i: -parts[i].nest_shape.area)
    smallest = min((parts[i].nest_shape.area for i in parts), default=0.0)
    holes = [(pid, h) for pid in parts for h in parts[pid].cutouts if h.area > smallest]
    holes.sort(key=lambda t: -t[1].area)
    inlays: list[Inlay] = []
    hosts: set[str] = set()
    guests: set[str] = set()
    for host, hole in holes:
        if host in guests:
            continue
        free = hole.buffer(-gap, join_style="mitre")
        for gid in by_area:
            if gid == host or gid in guests or gid in hosts:
                continue
            shape = parts[gid].nest_shape
            if free.is_empty or shape.area > free.area:
                continue
            found = _place_in(free, shape, angles)
            if found is None:
                continue
            pl = Placement(gid, found[0], (found[1], found[2]))
            inlays.append(Inlay(gid, host, pl))
            guests.add(gid)
            hosts.add(host)
            free = free.difference(affinity.translate(affinity.rotate(shape, pl.rotation, origin=(0, 0)),
                                                      *pl.translation).buffer(gap, join_style="mitre"))
    return inlays
