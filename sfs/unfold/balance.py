"""Moving faces between patterns until each laid-out pattern fits the size limit.

A partition balanced by surface area can still leave one pattern too long once it is laid
flat with its tucks, while its neighbour has room to spare. Rather than halve it (two more
patterns, more seams), faces at the overshooting ends of the flat pattern move to the
neighbour with the most room, one at a time, each move kept only if the pattern shrinks
and the neighbour still fits (or is no worse). Patterns stay connected.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from shapely.ops import unary_union

from sfs_base.errors import GeometryError

from ..surface import Surface
from .boxes import box_excess
from .options import UnfoldOptions
from .overlap import overlapping_vertices, pattern_polygons
from .patterns import disk_cut, face_neighbours
from .polymesh import PolyTopology
from .tuck import flatten_pattern

__all__ = ["fitted_partition"]


@dataclass(frozen=True)
class _Fit:
    excess: float  # mm over the limit at the best turn (negative: room left); inf: does not lie flat
    turn: float  # radians: the box's long side
    centres: dict[int, np.ndarray]  # face → its flat centroid


def _fit(s: Surface, topo: PolyTopology, faces: np.ndarray, opts: UnfoldOptions) -> _Fit:
    """How the region lies flat as one disk: its excess over ``max_size`` with room for flanges."""
    tucked, _ = disk_cut(topo, faces)
    try:
        lay = flatten_pattern(s, topo, faces, tucked, opts.min_width, max_turn=opts.max_turn_rad,
                              tuck_angles=opts.tuck_angles, widths=opts.widths,
                              joint_axes=False)  # the shape is what counts here
    except GeometryError:  # NeedsCut included: cutting is layout_with_cuts' business
        return _Fit(np.inf, 0.0, {})
    if overlapping_vertices(s, topo, lay):
        return _Fit(np.inf, 0.0, {})
    polys, etms = pattern_polygons(s, lay)
    shape = unary_union(polys + etms).buffer(opts.min_width / 2)
    excess, turn = box_excess(shape, opts.max_size)
    return _Fit(excess, turn, {int(f): np.asarray(p.centroid.coords[0]) for f, p in zip(lay.faces.tolist(), polys)})


def _connected(faces: set[int], nb: list[list[tuple[int, int]]]) -> bool:
    start = next(iter(faces))
    seen, todo = {start}, [start]
    while todo:
        for b, _ in nb[todo.pop()]:
            if b in faces and b not in seen:
                seen.add(b)
                todo.append(b)
    return len(seen) == len(faces)


def fitted_partition(s: Surface, topo: PolyTopology, labels: np.ndarray, opts: UnfoldOptions,
                     budget: int = 60, tries_per_move: int = 6) -> np.ndarray:
    """``labels`` (f,) int with boundary faces moved until every region fits ``max_size``, no
    move helps, or ``budget`` trial layouts are spent. A region that does not lie flat as one
    disk is left alone (it will be cut). Returns new labels."""
    labels = labels.copy()
    k = int(labels.max()) + 1
    nb = face_neighbours(topo)
    fits = [_fit(s, topo, np.flatnonzero(labels == r), opts) for r in range(k)]
    spent = 0
    while spent < budget:
        over = [r for r in range(k) if 0 < fits[r].excess < np.inf]
        if not over or all(f.excess > 0 for f in fits):
            break
        r = max(over, key=lambda q: fits[q].excess)
        mine = np.flatnonzero(labels == r)
        d = np.array([np.cos(fits[r].turn), np.sin(fits[r].turn)])
        flat = np.array([fits[r].centres[int(f)] for f in mine])
        along, across = flat @ d, flat @ np.array([-d[1], d[0]])
        reach = np.maximum(np.abs(along - along.mean()), np.abs(across - across.mean()))
        moved, attempts = False, 0
        for i in np.argsort(-reach):
            if attempts >= tries_per_move or spent >= budget:
                break
            f = int(mine[i])
            others = sorted({int(labels[b]) for b, _ in nb[f] if labels[b] >= 0 and labels[b] != r},
                            key=lambda q: fits[q].excess)
            if not others or not _connected(set(mine.tolist()) - {f}, nb):
                continue
            o = others[0]  # the neighbour with the most room
            attempts += 1
            labels[f] = o
            new_r = _fit(s, topo, np.flatnonzero(labels == r), opts)
            new_o = _fit(s, topo, np.flatnonzero(labels == o), opts)
            spent += 2
            if new_r.excess < fits[r].excess and new_o.excess <= max(0.0, fits[o].excess):
                fits[r], fits[o] = new_r, new_o
                moved = True
                break
            labels[f] = r
        if not moved:
            break
    return labels
