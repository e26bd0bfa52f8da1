"""Whether a laid-out pattern overlaps itself, and at which surface vertices."""

from __future__ import annotations

import numpy as np
import shapely
from shapely.geometry import Polygon
from shapely.ops import unary_union

from sfs_base.tol import REL

from ..surface import Surface
from .polymesh import PolyTopology
from .tuck import PatternLayout

__all__ = ["overlapping_vertices", "pattern_polygons"]


def pattern_polygons(s: Surface, layout: PatternLayout) -> tuple[list[Polygon], list[Polygon]]:
    """The laid-out faces (in ``layout.faces`` order) and ETMs as shapely polygons, built in
    one call each rather than one by one."""
    fo = s.face_offsets
    a, b = fo[layout.faces], fo[layout.faces + 1]
    sizes = b - a
    corner = np.repeat(a, sizes) + np.arange(int(sizes.sum())) - np.repeat(np.cumsum(sizes) - sizes, sizes)
    faces = shapely.polygons(shapely.linearrings(layout.flat[corner], indices=np.repeat(np.arange(len(a)), sizes)))
    etms = shapely.polygons(np.asarray(layout.etm, float).reshape(-1, 4, 2)) if len(layout.etm) else []
    return list(faces), list(etms)


def overlapping_vertices(s: Surface, topo: PolyTopology, layout: PatternLayout) -> list[int]:
    """Vertices of faces/ETMs that overlap (a little slack for shared boundaries): of every
    pair whose interiors overlap by more than REL of the larger, once the pattern's overlap
    in all (its polygons' area less their union's) is more than 1e-7 of its area."""
    faces, etms = pattern_polygons(s, layout)
    polys = np.array(faces + etms, dtype=object)
    owners = [("f", f) for f in layout.faces.tolist()] + [("e", k) for k in range(len(etms))]
    left, right = shapely.STRtree(polys).query(polys, predicate="overlaps")
    keep = left < right
    left, right = left[keep], right[keep]
    area = shapely.area(polys)
    inter = shapely.area(shapely.intersection(polys[left], polys[right]))
    hit = inter > REL * np.maximum(area[left], area[right])
    if not hit.any():
        return []
    total = float(area.sum())
    # a pair's overlap is at most the pattern's: only tiny ones need the union to tell
    if inter.max() <= 1e-7 * total and total - unary_union(list(polys)).area <= 1e-7 * total:
        return []
    verts: set[int] = set()
    fo, fv = s.face_offsets, s.face_vertices
    for i, j in zip(left[hit].tolist(), right[hit].tolist()):
        for kind, ref in (owners[i], owners[j]):
            if kind == "f":
                verts.update(fv[fo[ref]:fo[ref + 1]].tolist())
            else:
                verts.update(layout.tuck_uv[ref].tolist())
    return sorted(verts)
