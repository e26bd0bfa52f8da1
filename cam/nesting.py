"""Multi-sheet nesting on top of sparrow (``spyrrow``), which packs one strip.

sparrow minimises the length of a strip of fixed height. Sheets come from it like this:
pack every part into a strip as high as a sheet's room (the sheet less its margin); if it
is no longer than the sheet, that is the one sheet. Otherwise the strip's length says how
many full sheets the parts need (:func:`sheet_plan`), and sparrow packs those sheets
together, the parts free to move between them (:mod:`cam.sheet_rooms`). What they leave
over goes round again: a strip of the rest, whose parts lying wholly on its first
sheet-length form a sheet, refilled from the leftovers, until a strip fits one sheet. Last,
the last sheet's parts are moved onto earlier sheets where they still fit. Every part is
placed exactly once by a rigid motion.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Callable

import numpy as np
from shapely import affinity
from shapely.geometry import Polygon

from profiles.spec import ROTATIONS, rotation_angles
from sfs_base.errors import InputError
from sfs_base.progress import Stage
from sfs_base.tol import EDGE_MM, ZERO

from .placement import Placement, place
from .sheet_rooms import pack_sheets
from .strip import Clock, edge_slack, now, solve, solve_from, use_clock, wall_seconds

__all__ = ["NestedSheet", "nest_sheets", "ROTATIONS", "rotation_angles", "sheet_plan", "STRIP_SLACK"]

#: seconds of packing when no budget is given (see nest_sheets)
BUDGET = 20.0
FIRST_SHARE = 0.15  # of the budget for the first strip, which sees every part
#: how much longer the first strip (a short solve of every part) may come out than the sheets
#: it should fill: sparrow given its time packs a few per cent tighter (the 60-part benchmark:
#: 3.05 sheet lengths in 6 s, 2.89 in 90 s), so such a strip is shared out over that many
#: sheets, none kept short
STRIP_SLACK = 0.08
#: of the time left after the first strip, for the full sheets packed together (the rest
#: places what they leave over and empties the last sheet)
ROOMS_SHARE = 0.8
#: of that, kept for sparrow to go on from its layout when parts stick out past the sheets
ON_SHARE = 0.3
#: seconds the last sheet's parts get, per earlier sheet, to be fitted into the room left there
REPAIR_S = 2.0
#: of the time left, for going on from a first strip that all but fits one sheet
ONE_MORE_SHARE = 0.6
NEARLY = 1.01  # a layout this much longer than the sheet is shrunk on from where it is


@dataclass(frozen=True)
class NestedSheet:
    """One sheet (``width`` x ``height`` mm) with its placed parts; ``used_length`` is
    the x extent in use, margin included."""

    index: int
    width: float
    height: float
    placements: tuple[Placement, ...]
    used_length: float  # x extent in use, margin included


def _fits_somewhere(shape: Polygon, w: float, h: float, rotations: list[float] | None, slack: float) -> bool:
    angles = rotations if rotations is not None else list(np.arange(0.0, 180.0, 2.0))
    for a in angles:
        minx, miny, maxx, maxy = affinity.rotate(shape, a, origin=(0, 0)).bounds
        if maxx - minx <= w - slack and maxy - miny <= h - slack:
            return True
    return False


def _fill(placement: list[Placement], candidates: list[str], shapes: dict[str, Polygon], usable: tuple[float, float],
          gap: float, rot: list[float] | None, deadline: float) -> list[Placement]:
    """Placements for as many ``candidates`` (largest first) as fit bottom-left into the room
    ``placement`` leaves on a sheet of ``usable`` size (sheet frame without the margin)."""
    from shapely.geometry import box
    from shapely.ops import unary_union

    from .bottom_left import FREE_ANGLES, bottom_left_fit

    taken = unary_union([place(shapes[p.part], p).buffer(gap, join_style="mitre") for p in placement])
    free = box(0.0, 0.0, *usable).difference(taken)
    added: list[Placement] = []
    smallest = min((shapes[c].area for c in candidates), default=0.0)
    for cid in sorted(candidates, key=lambda i: -shapes[i].area):
        if now() > deadline or free.area < smallest:
            break
        shp = shapes[cid]
        found = bottom_left_fit(free, shp, rot if rot is not None else FREE_ANGLES,
                                step=max(2.0, np.sqrt(shp.area) / 12))
        if found is None:
            continue
        pl = Placement(cid, found[0], (found[1], found[2]))
        added.append(pl)
        free = free.difference(place(shp, pl).buffer(gap, join_style="mitre"))
    return added


def _one_sheet(remaining: list[str], shapes: dict[str, Polygon], width: float, w_use: float, h_use: float,
               gap: float, rot: list[float] | None, seed: int, deadline: float,
               progress: Callable[[str], None] | None, n: int) -> tuple[list[str], list[Placement]] | None:
    """A full sheet from a strip that came out ``width`` long: the largest parts, largest
    first, up to the area the strip's density puts on one sheet, packed again; the smallest
    parts are left for the last sheet, which then stays short. A second try aims 4 % lower.
    None if neither fits in time."""
    area = sum(shapes[i].area for i in remaining)
    target = area * w_use / width  # the strip's density times one sheet
    by_size = sorted(remaining, key=lambda i: -shapes[i].area)
    tried: set[tuple[str, ...]] = set()
    later = max(0, math.ceil(width / w_use) - 2)  # full sheets still to come after this one
    share = (deadline - now()) / (later + 1.5)  # each gets as much, half a share spare
    for attempt, factor in enumerate((1.0, 0.96)):
        budget = max(1.0, share if attempt == 0 else 0.5 * share)
        if now() + budget > deadline - later * share:
            return None
        keep, got = [], 0.0
        for i in by_size:
            if got + shapes[i].area <= target * factor:
                keep.append(i)
                got += shapes[i].area
        key = tuple(keep)
        if not keep or len(keep) == len(remaining) or key in tried:
            continue
        tried.add(key)
        if progress:
            progress(f"sheet {n}: packing {len(keep)} parts, {len(remaining) - len(keep)} left for later sheets")
        w2, placed = solve(keep, shapes, h_use, gap, rot, budget, seed + 31 * (attempt + 1))
        if w2 <= w_use + EDGE_MM:
            return keep, placed
    return None


def sheet_plan(width: float, w_use: float, area: float) -> tuple[int, float]:
    """(full sheets, part area kept back for a last, short sheet) for parts of ``area`` whose
    strip came out ``width`` long on sheets ``w_use`` long.

    A full sheet takes a hair less than the strip's density (a sheet packs a little less
    densely than a long strip). Where that margin would ask for a sheet more than the
    strip's count, or the strip all but fits one sheet fewer (:data:`STRIP_SLACK`), the count
    is aimed for, every part on a full sheet.
    """
    target = 0.95 * area * w_use / width
    full = int(area // target)
    if full < 1:
        return 0, area
    count = math.ceil(width / w_use - ZERO)  # the sheets the strip says
    whole = math.floor(width / w_use)
    if whole >= 1 and width <= (1.0 + STRIP_SLACK) * whole * w_use:
        count = whole
    if full >= count:
        return count, 0.0
    return full, area - full * target


def nest_sheets(shapes: dict[str, Polygon], sheet: tuple[float, float], gap: float, margin: float,
                rotations: str = "90", seconds: float | None = None, seed: int = 0,
                progress: Callable[[str], None] | None = None, reproducible: bool = False) -> list[NestedSheet]:
    """Place every shape on as few ``sheet`` = (width, height) sheets as possible.

    gap : least distance between parts; margin : to the sheet edges; rotations : "fixed",
    "90" or "free"; seconds : the whole time budget, or None for one that fits the job (up
    to :data:`BUDGET`, ending once a short first solve fits every part on one sheet: more
    time would only tighten the offcut); seed : sparrow's seed. With
    ``reproducible`` every second of budget is a fixed count of sparrow evaluations on one
    thread, so the same seed gives the same layout on any machine (taking about as long
    here as the budget says, longer on a slower machine).
    Raises :class:`InputError` naming a part that fits no sheet.
    """
    token = use_clock(Clock(reproducible=reproducible))
    try:
        return _nest(shapes, sheet, gap, margin, rotations, BUDGET if seconds is None else seconds, seed, progress,
                     seconds is None)
    finally:
        token.var.reset(token)


def _nest(shapes: dict[str, Polygon], sheet: tuple[float, float], gap: float, margin: float, rotations: str,
          seconds: float, seed: int, progress: Callable[[str], None] | None, fit_budget: bool) -> list[NestedSheet]:
    rot = rotation_angles(rotations)
    w_use, h_use = sheet[0] - 2 * margin, sheet[1] - 2 * margin
    if w_use <= 0 or h_use <= 0:
        raise InputError(f"a {sheet[0]:g} x {sheet[1]:g} mm sheet has no room inside a {margin:g} mm margin")
    # parts in their own frame, moved so the origin is their bounding box corner
    for pid, shp in shapes.items():
        if not _fits_somewhere(shp, w_use, h_use, rot, edge_slack(gap)):
            minx, miny, maxx, maxy = shp.bounds
            raise InputError(f"{maxx - minx:.0f} x {maxy - miny:.0f} mm does not fit a {sheet[0]:g} x {sheet[1]:g} mm "
                             f"sheet inside its {margin:g} mm margin", obj=f"part {pid}")
    remaining = sorted(shapes, key=lambda i: -shapes[i].area)
    t_end = now() + seconds
    deadline = t_end - 0.15 * seconds  # the rest refills earlier sheets from the last one
    sheets: list[NestedSheet] = []

    def add_sheet(placement: list[Placement]) -> None:
        final = tuple(Placement(p.part, p.rotation, (p.translation[0] + margin, p.translation[1] + margin))
                      for p in placement)
        used = max(place(shapes[p.part], p).bounds[2] for p in final) + margin
        sheets.append(NestedSheet(len(sheets), sheet[0], sheet[1], final, float(used)))

    share = sum(shapes[i].area for i in remaining) / (w_use * h_use)
    # one sheet surely: the whole budget, unless a short solve is asked to do (then more
    # time goes on only when it did not fit them)
    first = t_end - now() if share <= 0.5 and not fit_budget else FIRST_SHARE * seconds
    if progress:
        progress(Stage(f"packing all {len(remaining)} parts in one strip", wall_seconds(max(1.0, first))))
    width, placed, raw = solve_from(remaining, shapes, h_use, gap, rot, max(1.0, first), seed)
    more = ONE_MORE_SHARE * (deadline - now())
    if w_use + EDGE_MM < width <= (1 + STRIP_SLACK) * w_use and more >= 1.0:
        # all but one sheet: sparrow goes on shrinking this strip, the likeliest way to one sheet
        if progress:
            progress(Stage(f"shrinking the strip of all {len(remaining)} parts to one sheet", wall_seconds(more)))
        width, placed, raw = solve_from(remaining, shapes, h_use, gap, rot, more, seed, start=raw)
    if width <= w_use + EDGE_MM:
        add_sheet(placed)
        return sheets
    full, _ = sheet_plan(width, w_use, sum(shapes[i].area for i in remaining))
    if full >= 1:
        # the full sheets packed together, parts free to move between them; what sparrow
        # leaves past them (the smallest, mostly) goes on a last, short sheet
        rooms_s = max(1.0, ROOMS_SHARE * (deadline - now()))
        if progress:
            progress(Stage(f"packing {full} sheets together", wall_seconds(rooms_s)))
        rooms, remaining = pack_sheets(remaining, shapes, (w_use, h_use), full, gap, rot, (1 - ON_SHARE) * rooms_s,
                                       seed + 17, more=ON_SHARE * rooms_s)
        for placed in rooms:
            if placed:
                add_sheet(placed)
    while remaining:
        left = max(1.0, deadline - now())
        # the first strip sees every part: give it the lion's share; later strips half of what is left
        per = max(1.0, left * 0.5)
        share = sum(shapes[i].area for i in remaining) / (w_use * h_use)
        if share <= 0.5:
            per = left  # surely the last sheet
        elif share <= 0.8:
            per = max(1.0, 0.55 * left)  # likely the last; keep time to leave the smallest out if not
        if progress:
            progress(Stage(f"sheet {len(sheets) + 1}: packing {len(remaining)} parts", wall_seconds(per)))
        width, placed = solve(remaining, shapes, h_use, gap, rot, per, seed + len(sheets))
        fits = width <= w_use + EDGE_MM
        probe = None if fits else _one_sheet(remaining, shapes, width, w_use, h_use, gap, rot, seed,
                                                    deadline, progress, len(sheets) + 1)
        if fits:
            chosen, placement = remaining, placed
        elif probe is not None:
            chosen, placement = probe
            extra = _fill(placement, [i for i in remaining if i not in set(chosen)], shapes, (w_use, h_use),
                          gap, rot, now() + 0.05 * seconds)
            placement = placement + extra
        else:
            by_id = {p.part: p for p in placed}
            inside = [i for i in remaining if place(shapes[i], by_id[i]).bounds[2] <= w_use + EDGE_MM]
            if not inside:  # the largest part alone then
                inside = [remaining[0]]
                _, placement = solve(inside, shapes, h_use, gap, rot, 1.0, seed)
            else:
                placement = [by_id[i] for i in inside]
            chosen = inside
            # the room the straddling parts left, filled bottom-left from the rest
            extra = _fill(placement, [i for i in remaining if i not in set(inside)], shapes, (w_use, h_use),
                          gap, rot, now() + 0.1 * seconds)
            placement = placement + extra
            chosen = inside + [p.part for p in extra]
            # refill: the largest leftovers that still fit, one at a time
            leftovers = [i for i in remaining if i not in set(chosen)]
            free_area = w_use * h_use - sum(shapes[i].area for i in chosen)
            tries = 0
            refill_s = max(1.0, min(3.0, (deadline - now()) / 6))
            for cand in leftovers:
                if now() + refill_s > deadline - 0.25 * seconds or tries >= 3:
                    break
                if shapes[cand].area > free_area * 0.8:
                    continue
                tries += 1
                if progress:
                    progress(f"sheet {len(sheets) + 1}: refilling with {cand}")
                w2, p2 = solve(chosen + [cand], shapes, h_use, gap, rot, refill_s, seed + tries)
                if w2 <= w_use + EDGE_MM:
                    chosen = chosen + [cand]
                    placement = p2
                    free_area -= shapes[cand].area
        add_sheet(placement)
        done = {p.part for p in placement}
        remaining = [i for i in remaining if i not in done]
    return _empty_last_sheet(sheets, shapes, (w_use, h_use), gap, margin, rot, seed, t_end, progress)


def _empty_last_sheet(sheets: list[NestedSheet], shapes: dict[str, Polygon], usable: tuple[float, float], gap: float,
                      margin: float, rot: list[float] | None, seed: int, t_end: float,
                      progress: Callable[[str], None] | None) -> list[NestedSheet]:
    """Move the last sheet's parts, smallest first, onto earlier sheets where sparrow still
    fits them; a sheet emptied this way is dropped."""
    w_use, h_use = usable
    # first the cheap way: the last sheet's parts into the room left on earlier sheets
    for k in range(len(sheets) - 1):
        if len(sheets) < 2:
            break
        last = sheets[-1]
        sh = sheets[k]
        local = [Placement(p.part, p.rotation, (p.translation[0] - margin, p.translation[1] - margin))
                 for p in sh.placements]
        # its own allowance, not what the packing left of the budget: a sheet holding two small
        # parts is worse than a few seconds over (and a reproducible clock stands still here)
        extra = _fill(local, [p.part for p in last.placements], shapes, usable, gap, rot, now() + REPAIR_S)
        if not extra:
            continue
        if progress:
            progress(f"moving {len(extra)} parts from sheet {len(sheets)} to sheet {k + 1}")
        moved = {p.part for p in extra}
        final = tuple(sh.placements) + tuple(Placement(p.part, p.rotation, (p.translation[0] + margin,
                                                                          p.translation[1] + margin)) for p in extra)
        sheets[k] = NestedSheet(k, sh.width, sh.height, final,
                                float(max(place(shapes[p.part], p).bounds[2] for p in final) + margin))
        rest = tuple(p for p in last.placements if p.part not in moved)
        if rest:
            sheets[-1] = NestedSheet(last.index, last.width, last.height, rest,
                                     max(place(shapes[p.part], p).bounds[2] for p in rest) + margin)
        else:
            sheets.pop()
    while len(sheets) > 1 and now() < t_end - 1.0:
        last = sheets[-1]
        spare = sum(max(0.0, 0.92 * w_use * h_use - sum(shapes[p.part].area for p in sh.placements))
                    for sh in sheets[:-1])
        if sum(shapes[p.part].area for p in last.placements) > spare:
            break  # the earlier sheets have no room for it all: the last sheet stays
        moved_any = False
        for pl in sorted(last.placements, key=lambda p: shapes[p.part].area):
            # the emptiest sheet first: the likeliest to take one part more
            for k in sorted(range(len(sheets) - 1), key=lambda k: sum(shapes[p.part].area for p in sheets[k].placements)):
                sh = sheets[k]
                ids = [p.part for p in sh.placements] + [pl.part]
                if sum(shapes[i].area for i in ids) > 0.92 * w_use * h_use:
                    continue
                budget = min(3.0, t_end - now() - 0.5)
                if budget < 1.0:
                    return sheets
                if progress:
                    progress(f"moving {pl.part} from sheet {len(sheets)} to sheet {k + 1}")
                width, placed, raw = solve_from(ids, shapes, h_use, gap, rot, budget, seed + 101 + k)
                more = min(budget, t_end - now() - 0.5)
                if w_use + EDGE_MM < width <= NEARLY * w_use and more >= 1.0:
                    # a hair too long: sparrow carries on shrinking this layout
                    width, placed, _ = solve_from(ids, shapes, h_use, gap, rot, more, seed + 101 + k, start=raw)
                if width <= w_use + EDGE_MM:
                    final = tuple(Placement(p.part, p.rotation, (p.translation[0] + margin, p.translation[1] + margin))
                                  for p in placed)
                    used = max(place(shapes[p.part], p).bounds[2] for p in final) + margin
                    sheets[k] = NestedSheet(k, sh.width, sh.height, final, float(used))
                    rest = tuple(p for p in last.placements if p.part != pl.part)
                    last = NestedSheet(last.index, last.width, last.height, rest,
                                       max((place(shapes[p.part], p).bounds[2] for p in rest), default=0.0) + margin)
                    sheets[-1] = last
                    moved_any = True
                    break
        if not last.placements:
            sheets.pop()
            continue
        if not moved_any:
            break
    return sheets
