"""Part-in-part: small parts placed inside the large cut-outs of bigger ones before nesting.

A cut-out's material is scrap once it is cut, so a part that fits inside one (with the gap
to the cut-out's edge) costs no sheet at all. Each host then goes through nesting with its
guests fixed in its own frame. One level only: a guest hosts nothing. The cut order must
finish every guest before its host is cut (the slug of the cut-out then drops with the
guest already free), which ``order_cuts`` does when it is told who sits inside whom.

Placement inside a cut-out is bottom-left on a grid of translations (``bottom_left``).
"""

from __future__ import annotations

from dataclasses import dataclass

from .bottom_left import FREE_ANGLES, bottom_left_fit
from .placement import Placement, place
from .prepare import PreparedPart

__all__ = ["Inlay", "fill_cutouts"]

#: grid points per side of a cut-out when searching for a place
GRID = 48


@dataclass(frozen=True)
class Inlay:
    """``guest`` sits inside a cut-out of ``host``, placed in the host's own frame."""

    guest: str
    host: str
    placement: Placement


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
            x0, y0, x1, y1 = free.bounds
            found = bottom_left_fit(free, shape, angles, step=max(x1 - x0, y1 - y0) / GRID)
            if found is None:
                continue
            pl = Placement(gid, found[0], (found[1], found[2]))
            inlays.append(Inlay(gid, host, pl))
            guests.add(gid)
            hosts.add(host)
            free = free.difference(place(shape, pl).buffer(gap, join_style="mitre"))
    return inlays
