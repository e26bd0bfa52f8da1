"""Whether a laid-out pattern overlaps itself, and at which surface vertices."""

from __future__ import annotations

import shapely
from shapely.geometry import Polygon
from shapely.ops import unary_union

from ..surface import Surface
from .polymesh import PolyTopology
from .tuck import PatternLayout

__all__ = ["overlapping_vertices"]


def overlapping_vertices(s: Surface, topo: PolyTopology, layout: PatternLayout) -> list[int]:
    """Vertices of faces/ETMs that overlap (a little slack for shared boundaries)."""
    polys, owners = [], []
    for f in layout.faces.tolist():
        polys.append(Polygon(layout.face_polygon(s, f)))
        owners.append(("f", f))
    for k, q in enumerate(layout.etm):
        polys.append(Polygon(q))
        owners.append(("e", k))
    total = sum(p.area for p in polys)
    union = unary_union(polys).area
    if total - union <= 1e-7 * total:
        return []
    tree = shapely.STRtree(polys)
    left, right = tree.query(polys, predicate="overlaps")
    verts: set[int] = set()
    fo, fv = s.face_offsets, s.face_vertices
    for i, j in zip(left.tolist(), right.tolist()):
        if i >= j or polys[i].intersection(polys[j]).area <= 1e-9 * max(polys[i].area, polys[j].area):
            continue
        for kind, ref in (owners[i], owners[j]):
            if kind == "f":
                verts.update(fv[fo[ref]:fo[ref + 1]].tolist())
            else:
                verts.update(layout.tuck_uv[ref].tolist())
    return sorted(verts)

