"""Multi-sheet nesting on top of sparrow (``spyrrow``), which packs one strip.

sparrow minimises the length of a strip of fixed height. Sheets come from it like this:
pack everything left into a strip as high as the sheet (minus margins); if it is no longer
than the sheet, that is the last sheet. Otherwise the parts lying wholly on the first
sheet-length of the strip form a sheet, which is then refilled — the largest leftover
parts are tried one at a time and kept when sparrow still packs the set within the sheet —
and the rest goes round again. Every part is placed exactly once by a rigid motion.
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from typing import Callable

import numpy as np
import spyrrow
from shapely import affinity
from shapely.geometry import Polygon

from sfs.errors import InputError

__all__ = ["Placement", "NestedSheet", "nest_sheets", "ROTATIONS", "place"]

ROTATIONS = {"fixed": [0.0], "90": [0.0, 90.0, 180.0, 270.0], "free": None}


@dataclass(frozen=True)
class Placement:
    """Rotate by ``rotation`` degrees about the part origin, then translate."""

    part: str
    rotation: float
    translation: tuple[float, float]


@dataclass(frozen=True)
class NestedSheet:
    index: int
    width: float
    height: float
    placements: tuple[Placement, ...]
    used_length: float  # x extent in use, margin included


def place(shape: Polygon, pl: Placement) -> Polygon:
    return affinity.translate(affinity.rotate(shape, pl.rotation, origin=(0, 0)), *pl.translation)


def _fits_somewhere(shape: Polygon, w: float, h: float, rotations: list[float] | None) -> bool:
    angles = rotations if rotations is not None else list(np.arange(0.0, 180.0, 2.0))
    for a in angles:
        minx, miny, maxx, maxy = affinity.rotate(shape, a, origin=(0, 0)).bounds
        if maxx - minx <= w + 1e-9 and maxy - miny <= h + 1e-9:
            return True
    return False


def _solve(ids: list[str], shapes: dict[str, Polygon], height: float, gap: float, rotations: list[float] | None,
           seconds: float, seed: int) -> tuple[float, list[Placement]]:
    items = [spyrrow.Item(i, list(shapes[i].exterior.coords)[:-1], demand=1, allowed_orientations=rotations)
             for i in ids]
    inst = spyrrow.StripPackingInstance("sheet", float(height), items)
    # sparrow's separation is measured on slightly simplified shapes: ask for a hair more so
    # that the real distance is never below the gap
    sep = gap * 1.01 + 0.02 if gap > 0 else None
    cfg = spyrrow.StripPackingConfig(early_termination=True, total_computation_time=max(1, int(round(seconds))),
                                     min_items_separation=sep, seed=seed, num_workers=1)
    sol = inst.solve(cfg)
    return float(sol.width), [Placement(p.id, float(p.rotation), (float(p.translation[0]), float(p.translation[1])))
                              for p in sol.placed_items]


def nest_sheets(shapes: dict[str, Polygon], sheet: tuple[float, float], gap: float, margin: float,
                rotations: str = "90", seconds: float = 20.0, seed: int = 0,
                progress: Callable[[str], None] | None = None) -> list[NestedSheet]:
    """Place every shape on as few ``sheet`` = (width, height) sheets as possible.

    gap : least distance between parts; margin : to the sheet edges; rotations : "fixed",
    "90" or "free"; seconds : the whole time budget; seed : for reproducible runs.
    Raises :class:`InputError` naming a part that fits no sheet.
    """
    if rotations not in ROTATIONS:
        raise InputError(f"rotations must be one of {', '.join(ROTATIONS)}")
    rot = ROTATIONS[rotations]
    w_use, h_use = sheet[0] - 2 * margin, sheet[1] - 2 * margin
    if w_use <= 0 or h_use <= 0:
        raise InputError(f"a {sheet[0]:g} x {sheet[1]:g} mm sheet has no room inside a {margin:g} mm margin")
    # parts in their own frame, moved so the origin is their bounding box corner
    for pid, shp in shapes.items():
        if not _fits_somewhere(shp, w_use, h_use, rot):
            minx, miny, maxx, maxy = shp.bounds
            raise InputError(f"{maxx - minx:.0f} x {maxy - miny:.0f} mm does not fit a {sheet[0]:g} x {sheet[1]:g} mm "
                             f"sheet inside its {margin:g} mm margin", obj=f"part {pid}")
    remaining = sorted(shapes, key=lambda i: -shapes[i].area)
    t_end = time.monotonic() + seconds
    deadline = t_end - 0.15 * seconds  # the rest refills earlier sheets from the last one
    sheets: list[NestedSheet] = []
    while remaining:
        left = max(1.0, deadline - time.monotonic())
        # the first strip sees every part: give it the lion's share; later strips half of what is left
        per = max(1.0, left * (0.45 if not sheets else 0.5))
        if sum(shapes[i].area for i in remaining) <= 0.8 * w_use * h_use:
            per = left  # very likely the last sheet
        if progress:
            progress(f"sheet {len(sheets) + 1}: packing {len(remaining)} parts")
        width, placed = _solve(remaining, shapes, h_use, gap, rot, per, seed + len(sheets))
        if width <= w_use + 1e-6:
            chosen, placement = remaining, placed
        else:
            by_id = {p.part: p for p in placed}
            inside = [i for i in remaining if place(shapes[i], by_id[i]).bounds[2] <= w_use + 1e-6]
            if not inside:  # the largest part alone then
                inside = [remaining[0]]
                _, placement = _solve(inside, shapes, h_use, gap, rot, 1.0, seed)
            else:
                placement = [by_id[i] for i in inside]
            chosen = inside
            # refill: the largest leftovers that still fit, one at a time
            leftovers = [i for i in remaining if i not in set(chosen)]
            free_area = w_use * h_use - sum(shapes[i].area for i in chosen)
            tries = 0
            refill_s = max(1.0, min(3.0, (deadline - time.monotonic()) / 6))
            for cand in leftovers:
                if time.monotonic() + refill_s > deadline - 0.25 * seconds or tries >= 3:
                    break
                if shapes[cand].area > free_area * 0.8:
                    continue
                tries += 1
                if progress:
                    progress(f"sheet {len(sheets) + 1}: refilling with {cand}")
                w2, p2 = _solve(chosen + [cand], shapes, h_use, gap, rot, refill_s, seed + tries)
                if w2 <= w_use + 1e-6:
                    chosen = chosen + [cand]
                    placement = p2
                    free_area -= shapes[cand].area
        # to sheet coordinates
        final = tuple(Placement(p.part, p.rotation, (p.translation[0] + margin, p.translation[1] + margin))
                      for p in placement)
        used = max(place(shapes[p.part], p).bounds[2] for p in final) + margin
        sheets.append(NestedSheet(len(sheets), sheet[0], sheet[1], final, float(used)))
        done = {p.part for p in final}
        remaining = [i for i in remaining if i not in done]
    return _empty_last_sheet(sheets, shapes, (w_use, h_use), gap, margin, rot, seed, t_end, progress)


def _empty_last_sheet(sheets: list[NestedSheet], shapes: dict[str, Polygon], usable: tuple[float, float], gap: float,
                      margin: float, rot: list[float] | None, seed: int, t_end: float,
                      progress: Callable[[str], None] | None) -> list[NestedSheet]:
    """Move the last sheet's parts, smallest first, onto earlier sheets where sparrow still
    fits them; a sheet emptied this way is dropped."""
    w_use, h_use = usable
    while len(sheets) > 1 and time.monotonic() < t_end - 1.0:
        last = sheets[-1]
        moved_any = False
        for pl in sorted(last.placements, key=lambda p: shapes[p.part].area):
            for k in range(len(sheets) - 1):
                sh = sheets[k]
                ids = [p.part for p in sh.placements] + [pl.part]
                if sum(shapes[i].area for i in ids) > 0.92 * w_use * h_use:
                    continue
                budget = min(3.0, t_end - time.monotonic() - 0.5)
                if budget < 1.0:
                    return sheets
                if progress:
                    progress(f"moving {pl.part} from sheet {len(sheets)} to sheet {k + 1}")
                width, placed = _solve(ids, shapes, h_use, gap, rot, budget, seed + 101 + k)
                if width <= w_use + 1e-6:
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
