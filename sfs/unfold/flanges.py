"""Which seams get flanges: the edges between faces that are not tucked (pattern seams and
slits) get a flange on each side, except where a flange could not carry one bolt with its
hardware (a needle of steel) or would lie on other steel of its own part (two flanges
reaching into one notch of a pattern's outline). Those seams stay bare: the faces just meet,
their neighbours' bolts hold them, and the report lists them.
"""

from __future__ import annotations

from functools import lru_cache

import numpy as np
import shapely
from shapely.geometry import Polygon

from ..surface import Surface, face_corners
from .bolts import flange, flange_bolts
from .options import UnfoldOptions
from .polymesh import PolyTopology
from .tuck import PatternLayout, etm_halves

__all__ = ["edge_corner", "seam_flanges"]


def edge_corner(topo: PolyTopology, fo: np.ndarray, f: int, e: int) -> int:
    """The corner of face ``f`` whose edge to the next corner is surface edge ``e``."""
    return next(c for c in range(fo[f], fo[f + 1]) if topo.corner_edge[c] == e)


@lru_cache(maxsize=1 << 16)
def _room_for_a_bolt(ax: float, ay: float, bx: float, by: float, width: float, clear: float, spacing: float) -> bool:
    """Whether the flange on a → b takes a bolt (asked again every round of corner cuts,
    whose flat corners do not move)."""
    return bool(len(flange_bolts(np.array([ax, ay]), np.array([bx, by]), width, clear, spacing)))


def seam_flanges(s: Surface, topo: PolyTopology, layouts: list[PatternLayout], flat: np.ndarray,
                 tucked_edge: np.ndarray, part_of: np.ndarray, opts: UnfoldOptions
                 ) -> tuple[list[int], dict[int, str]]:
    """(edges that carry flanges, bare edge → why) over the untucked edges between two faces.

    flat : (Σ k, 2) every corner where its pattern put it; part_of : (f,) the part of each face
    """
    _, nxt, _ = face_corners(s.face_offsets)
    fo = s.face_offsets
    ef = topo.edge_faces
    width = opts.min_width / 2
    bare: dict[int, str] = {}
    candidates: list[tuple[int, int, Polygon]] = []  # (edge, part, flange) for each side
    for e in np.flatnonzero((ef[:, 1] >= 0) & ~tucked_edge).tolist():
        c = edge_corner(topo, fo, int(ef[e, 0]), e)
        if not _room_for_a_bolt(*flat[c].tolist(), *flat[nxt[c]].tolist(), width, opts.bolt_clearance,
                                opts.bolt_spacing):
            bare[e] = "no room for a flange and its bolt"
            continue
        for side in (0, 1):
            f = int(ef[e, side])
            c = edge_corner(topo, fo, f, e)
            candidates.append((e, int(part_of[f]), Polygon(flange(flat[c], flat[nxt[c]], width))))
    # the other steel of every part: its faces and tucks (whole, or the half a seam leaves)
    sizes = np.diff(fo)
    faces = shapely.polygons(shapely.linearrings(flat, indices=np.repeat(np.arange(s.n_faces), sizes)))
    steel: list[tuple[int, int, Polygon]] = [(-1, int(p), q) for p, q in zip(part_of.tolist(), faces)]
    for lay in layouts:
        if not len(lay.tucks):
            continue
        halves = np.stack([np.stack(etm_halves(lay, k)) for k in range(len(lay.tucks))])  # (m, 2, 4, 2)
        polys = shapely.polygons(halves.reshape(-1, 4, 2))
        owners = part_of[np.asarray(lay.tuck_faces, dtype=np.int64)].ravel().tolist()  # f, g of each tuck in turn
        steel += [(-1, int(o), q) for o, q in zip(owners, polys)]
    if not candidates:
        return [], bare
    every = steel + candidates
    first = len(steel)
    part_ids = np.array([part for _, part, _ in every])
    # one tree a part: every pattern is laid out round the same origin, so one tree of all
    # of them would pair each flange with the steel of every other pattern lying there too
    by_part = np.argsort(part_ids, kind="stable")
    bounds = np.flatnonzero(np.diff(part_ids[by_part])) + 1
    on_steel: set[int] = set()
    for group in np.split(by_part, bounds):
        mine_i = group[group >= first]
        if not len(mine_i):
            continue
        polys = [every[j][2] for j in group.tolist()]
        left, right = shapely.STRtree(polys).query([every[i][2] for i in mine_i.tolist()], predicate="intersects")
        for i, j in zip(mine_i[left].tolist(), group[right].tolist()):
            e, _, mine = candidates[i - first]
            if j != i and e not in on_steel and mine.intersection(every[j][2]).area > 1e-6 * mine.area:
                on_steel.add(e)
    for e, _, _ in candidates:  # in the seams' order
        if e in on_steel:
            bare.setdefault(e, "its flange would lie on other steel of the part")
    return [e for e in dict.fromkeys(c[0] for c in candidates) if e not in bare], bare
