"""Several sheets packed at once: one sparrow strip with a fixed comb in it whose teeth mark
the sheets off, so parts move freely between sheets while sparrow packs.

Cutting a long strip at sheet lengths leaves the parts that straddle each cut, and packing
sheet by sheet fixes which parts share a sheet before sparrow has seen how they pack. Here
the strip holds one more item, a comb that may not turn: a spine along the top of the strip
and ``count + 1`` teeth down to its bottom edge, a sheet's room apart. The comb spans the
strip across, so it can only slide along it, and the rooms between its teeth are the sheets.
sparrow, shortening the strip, pulls every part it can into a room; the parts it leaves past
the comb's end (on a strip as long as the comb, none) go on later sheets::

    ┌──────────────────────────────────────────┐  spine
    │ ┌───────────┐ ┌───────────┐ ┌──────────┐ │
    │ │  sheet 1  │ │  sheet 2  │ │  sheet 3 │ │   the rest
    └─┘           └─┘           └─┘          └─┘  teeth
"""

from __future__ import annotations

import spyrrow
from shapely.geometry import Polygon, box

from sfs_base.tol import EDGE_MM

from .placement import Placement, place
from .strip import separation, sparrow_config

__all__ = ["pack_sheets", "comb_outline", "TOOTH"]

TOOTH = 2.0  # mm, the comb's teeth and spine: thin, they take no room from the sheets
SLACK = 0.05  # mm the comb may shift across the strip (sparrow cannot place an exact fit)


def comb_outline(count: int, room: tuple[float, float], gap: float) -> tuple[list[tuple[float, float]], float, float]:
    """The comb for ``count`` rooms of ``room`` = (length, height) mm with parts ``gap`` apart:
    its outline (from its lower left corner), the length of a tooth below the spine and the
    strip's height.

    Teeth stand a room plus two gaps apart, since sparrow keeps its separation from the comb
    as from any part, and the spine sits a room plus two gaps above the strip's bottom edge
    (sparrow keeps the separation from the strip's edges too)."""
    w, h = room
    g, s = max(gap, 0.0), separation(gap) or 0.0
    between = w + 2 * g
    tooth = h + 2 * g - s - SLACK
    pts = [(0.0, 0.0), (TOOTH, 0.0)]
    for k in range(count):
        x = TOOTH + k * (between + TOOTH)
        pts += [(x, tooth), (x + between, tooth), (x + between, 0.0), (x + between + TOOTH, 0.0)]
    length = (count + 1) * TOOTH + count * between
    pts += [(length, tooth + TOOTH), (0.0, tooth + TOOTH)]
    return pts, tooth, 2 * s + tooth + TOOTH + SLACK


def pack_sheets(ids: list[str], shapes: dict[str, Polygon], room: tuple[float, float], count: int, gap: float,
                rotations: list[float] | None, seconds: float, seed: int, more: float = 0.0
                ) -> tuple[list[list[Placement]], list[str]]:
    """``ids`` packed together onto ``count`` sheets whose room (the sheet less its margin) is
    ``room`` = (length, height) mm: per sheet its placements in the room's frame, and the
    parts left over. Every placement is checked on the part's real outline, so a part that
    is in no room whole is left over. ([], ids) when sparrow cannot start the layout. If
    parts are left over, sparrow goes on from its layout for up to ``more`` seconds: it
    shrinks the strip past the sheets, so what sticks out is pushed in where there is room."""
    outline, tooth, height = comb_outline(count, room, gap)
    items = [spyrrow.Item("\0comb", outline, demand=1, allowed_orientations=[0.0])]
    items += [spyrrow.Item(i, list(shapes[i].exterior.coords)[:-1], demand=1, allowed_orientations=rotations)
              for i in ids]
    inst = spyrrow.StripPackingInstance("sheets", height, items)
    try:
        sol = inst.solve(sparrow_config(seconds, seed, separation(gap), len(items)))
    except RuntimeError:  # no first layout found (sparrow builds one greedily)
        return [], list(ids)
    rooms, left = _rooms(sol, ids, shapes, room, count, gap, tooth)
    if left and more >= 1.0:
        rooms, left = _rooms(inst.solve(sparrow_config(more, seed + 1, separation(gap), len(items)), initial_solution=sol),
                             ids, shapes, room, count, gap, tooth)
    return rooms, left


def _rooms(sol: "spyrrow.StripPackingSolution", ids: list[str], shapes: dict[str, Polygon], room: tuple[float, float],
           count: int, gap: float, tooth: float) -> tuple[list[list[Placement]], list[str]]:
    """The comb layout ``sol`` read as sheets: each room's placements and the parts in none."""
    w, h = room
    g = max(gap, 0.0)
    at = {p.id: p for p in sol.placed_items}
    cx, cy = at.pop("\0comb").translation
    rooms: list[list[Placement]] = [[] for _ in range(count)]
    left: list[str] = []
    y0 = cy + tooth - g - h  # every room's bottom: a gap below the spine, a room high
    pitch = w + 2 * g + TOOTH
    frame = box(-EDGE_MM, -EDGE_MM, w + EDGE_MM, h + EDGE_MM)
    for i in ids:
        p = at[i]
        rot, (tx, ty) = float(p.rotation), (float(p.translation[0]), float(p.translation[1]))
        k = int((place(shapes[i], Placement(i, rot, (tx, ty))).bounds[0] - cx - TOOTH) // pitch)
        pl = Placement(i, rot, (tx - (cx + TOOTH + g + k * pitch), ty - y0))
        if 0 <= k < count and frame.contains(place(shapes[i], pl)):
            rooms[k].append(pl)
        else:
            left.append(i)
    return rooms, left
