"""Cut order on a sheet: precedence first, then as little travel as possible.

Within a part the order follows the safety rule, not the kinds: engraving first, while no
cut can have moved the part; then every inner feature — holes, perforations and cut-outs —
in one route; then the outline that frees the part. One part is finished before the next,
and a part nested inside another's cut-out before its host. Within each stage and across
parts, travel is cut by nearest neighbour (closed contours may start at any vertex, open
ones at either end), then 2-opt and Or-opt on each stage's route (:mod:`cam.route`) and
2-opt over the order of the parts. The result is never worse than the given order.
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from typing import Mapping

import numpy as np
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import minimum_spanning_tree
from scipy.spatial import Delaunay, QhullError
from shapely.geometry import MultiPoint

from sfs_base.tol import ZERO

from .nesting import NestedSheet
from .placement import Placement, place_points
from .prepare import KIND_ORDER, STAGE, Contour, PreparedPart
from .route import exit_point, improved_route

__all__ = ["Toolpath", "sheet_contours", "order_cuts", "travel_length", "travel_lower_bound", "file_order",
           "with_lead_ins", "power_passes"]


@dataclass(frozen=True)
class Toolpath:
    """A sheet's contours in cutting order, each starting where it is entered, with the
    travel and the lit cut length (mm)."""

    contours: tuple[Contour, ...]  # in cutting order, each starting where it is entered
    travel: float
    cut_length: float


def sheet_contours(sheet: NestedSheet, parts: dict[str, PreparedPart]) -> list[list[Contour]]:
    """Every placed part's contours in sheet coordinates, part by part."""
    return [[_moved(c, pl) for c in parts[pl.part].contours] for pl in sheet.placements]


def _moved(c: Contour, pl: Placement) -> Contour:
    circle = None
    if c.circle is not None:
        (x, y), = place_points(np.array([c.circle[:2]]), pl)
        circle = (float(x), float(y), c.circle[2])
    return replace(c, points=place_points(c.points, pl), circle=circle)


def _enter(c: Contour, at: np.ndarray) -> tuple[Contour, np.ndarray, float]:
    """Enter contour ``c`` from ``at``: best start vertex (closed) or end (open)."""
    p = c.points
    if c.closed:
        k = int(np.argmin(np.einsum("ij,ij->i", p - at, p - at)))
        q = np.roll(p, -k, axis=0)
        off = None if c.segments_off is None else np.roll(c.segments_off, -k)
        return replace(c, points=q, segments_off=off), q[0], float(np.linalg.norm(q[0] - at))
    d0, d1 = np.linalg.norm(p[0] - at), np.linalg.norm(p[-1] - at)
    if d1 < d0:
        off = None if c.segments_off is None else c.segments_off[::-1].copy()
        c = replace(c, points=p[::-1].copy(), segments_off=off)
        return c, c.points[-1], float(d1)
    return c, p[-1], float(d0)


def _order_part(contours: list[Contour], at: np.ndarray) -> tuple[list[Contour], np.ndarray, float]:
    out: list[Contour] = []
    travel = 0.0
    for stage in sorted({STAGE[c.kind] for c in contours}):
        group = [c for c in contours if STAGE[c.kind] == stage]
        stage_start, route = at, []
        # nearest neighbour over every vertex a contour of the group can be entered at (any
        # vertex of a closed one, the ends of an open one); a cut contour's vertices are
        # masked out. One pass over the group's vertices a step: a group is a part's stage.
        verts = np.vstack([c.points if c.closed else c.points[[0, -1]] for c in group])
        sizes = [len(c.points) if c.closed else 2 for c in group]
        first = np.concatenate([[0], np.cumsum(sizes)])
        owner = np.repeat(np.arange(len(group)), sizes)
        dead = np.zeros(len(verts))
        for _ in range(len(group)):
            j = int(owner[np.argmin(np.hypot(verts[:, 0] - at[0], verts[:, 1] - at[1]) + dead)])
            dead[first[j]:first[j + 1]] = np.inf
            c, end, d = _enter(group[j], at)
            route.append(c)
            at = end if not c.closed else c.points[0]
        route = improved_route(route, stage_start)
        travel += travel_length(route, stage_start)
        out += route
        at = exit_point(route[-1])
    return out, at, travel


def travel_length(contours: list[Contour], start: np.ndarray = np.zeros(2)) -> float:
    at = np.asarray(start, float)
    total = 0.0
    for c in contours:
        total += float(np.linalg.norm(c.start - at))
        at = exit_point(c)
    return total


def travel_lower_bound(contours: list[Contour], start: np.ndarray = np.zeros(2)) -> float:
    """A lower bound on the dark travel of any order of ``contours`` from ``start``.

    The head enters a contour at one of its vertices (at its pierce point, with a lead-in)
    and leaves it at a vertex, so any order is a path from the start through every contour
    whose steps are at least the vertex distances between them. Two bounds on that path are
    taken, the larger: the minimum spanning tree over contours and the start, and the sum
    over contours of the distance to the nearest other one (or the start). Both need only
    the shortest links between groups of points, and every such link is an edge of the
    Delaunay triangulation of all the vertices (its diametral circle is empty)."""
    if not contours:
        return 0.0
    groups = [np.asarray(start, float)[None]]
    for c in contours:
        pts = c.points if c.closed else c.points[[0, -1]]
        groups.append(pts if c.lead_in is None else np.vstack([c.lead_in, pts]))
    pts = np.vstack(groups)
    owner = np.repeat(np.arange(len(groups)), [len(g) for g in groups])
    a, b = _delaunay_edges(pts)
    cross = owner[a] != owner[b]
    a, b = a[cross], b[cross]
    w = np.hypot(*(pts[a] - pts[b]).T)
    n = len(groups)
    nearest = np.full(n, np.inf)
    np.minimum.at(nearest, owner[a], w)
    np.minimum.at(nearest, owner[b], w)
    # the contours' sum (the start is left, not entered)
    near = float(nearest[1:].sum())
    # the spanning tree over groups; csgraph reads a stored 0 as no edge, so a touching pair
    # weighs the smallest positive number instead
    u, v = np.minimum(owner[a], owner[b]), np.maximum(owner[a], owner[b])
    key = u.astype(np.int64) * n + v
    o = np.lexsort((w, key))
    keep = np.r_[True, key[o][1:] != key[o][:-1]]
    o = o[keep]
    graph = coo_matrix((np.maximum(w[o], np.finfo(float).tiny), (u[o], v[o])), shape=(n, n)).tocsr()
    tree = float(minimum_spanning_tree(graph).sum())
    return max(near, tree)


def _delaunay_edges(pts: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The edges (i, j) of the Delaunay triangulation of ``pts`` (m, 2), with each point
    Qhull leaves out (a repeat, to rounding) joined to the vertex it coincides with; every
    pair where there are too few points, or they lie on one line, to triangulate."""
    if len(pts) >= 4:
        try:
            tri = Delaunay(pts)
        except QhullError:
            pass
        else:
            s = tri.simplices
            cop = tri.coplanar  # (point, facet, nearest vertex)
            e = np.vstack([s[:, [0, 1]], s[:, [1, 2]], s[:, [2, 0]], cop[:, [0, 2]]])
            return e[:, 0], e[:, 1]
    i, j = np.triu_indices(len(pts), 1)
    return i, j


def file_order(parts: list[list[Contour]]) -> list[Contour]:
    """The order as given (parts as placed, contours as prepared, starts unchanged)."""
    return [c for part in parts for c in sorted(part, key=lambda c: KIND_ORDER[c.kind])]


def _two_opt(pts: np.ndarray, max_rounds: int = 50) -> list[int]:
    """2-opt on an open path that starts at ``pts[0]`` (fixed); returns the order of 1..n.

    Each round scans every first cut ``a`` and evaluates every second cut at once."""
    n = len(pts) - 1
    idx = np.arange(1, n + 1)
    if n < 4:
        return idx.tolist()
    for _ in range(max_rounds):
        improved = False
        for a in range(0, n - 1):
            path = np.concatenate([[0], idx])  # positions 0..n
            p = pts[path]
            i0, i1 = p[a], p[a + 1]
            b = np.arange(a + 2, n + 1)
            j0 = p[b]
            j1 = np.vstack([p[b[:-1] + 1], np.full((1, 2), np.nan)]) if len(b) else p[b]
            before = np.linalg.norm(i0 - i1) + np.nan_to_num(np.linalg.norm(j0 - j1, axis=1))
            after = np.linalg.norm(j0 - i0, axis=1) + np.nan_to_num(np.linalg.norm(i1 - j1, axis=1))
            gain = before - after
            k = int(np.argmax(gain)) if len(gain) else -1
            if k >= 0 and gain[k] > ZERO:
                bb = b[k]
                idx[a:bb] = idx[a:bb][::-1]
                improved = True
        if not improved:
            break
    return idx.tolist()


def order_cuts(parts: list[list[Contour]], start: np.ndarray = np.zeros(2),
               inside: Mapping[int, int] | None = None) -> Toolpath:
    """Order the contours of a sheet (see module docstring).

    inside : guest part index → host part index for part-in-part; every guest is then
    finished before its host is started, since the host's cut-out frees the guest's slug.
    """
    start = np.asarray(start, float)
    inside = dict(inside or {})
    n = len(parts)
    centres = np.array([MultiPoint(np.vstack([c.points for c in p])).centroid.coords[0] for p in parts]) \
        if n else np.zeros((0, 2))
    units = [i for i in range(n) if i not in inside]
    guests: dict[int, list[int]] = {u: [] for u in units}
    for g, h in inside.items():
        guests[h].append(g)

    def run(order: list[int]) -> tuple[list[Contour], float]:
        at, total, seq = start, 0.0, []
        for u in order:
            todo = list(guests[u])
            while todo:  # the guests nearest first, then their host
                g = min(todo, key=lambda i: float(np.linalg.norm(centres[i] - at)))
                todo.remove(g)
                cs, at, t = _order_part(parts[g], at)
                seq += cs
                total += t
            cs, at, t = _order_part(parts[u], at)
            seq += cs
            total += t
        return seq, total

    # nearest neighbour over units by centre, then 2-opt on centre distances
    order: list[int] = []
    left = set(units)
    at = start
    while left:
        j = min(left, key=lambda i: float(np.linalg.norm(centres[i] - at)))
        order.append(j)
        left.discard(j)
        at = centres[j]
    pts = np.vstack([start[None], centres[order]]) if order else start[None]
    idx = _two_opt(pts)
    order = [order[i - 1] for i in idx]
    seq, total = run(order)
    if all(g < h for g, h in inside.items()):  # the given order is a fallback only if it keeps precedence
        given = file_order(parts)
        given_travel = travel_length(given, start)
        if given_travel < total:
            seq, total = given, given_travel
    cut = sum(c.length() for c in seq)
    return Toolpath(tuple(seq), total, cut)


def power_passes(tp: Toolpath, power: Mapping[str, float], start: np.ndarray = np.zeros(2)) -> Toolpath:
    """The same cuts in one pass per power, for a laser whose power is set on its panel:
    engraving first, then perforations, then cuts, operations of equal power in one pass,
    each pass in the given order. Precedence holds: only engraving and perforations move
    earlier, and neither frees a part. ``power`` : operation → %."""
    first: dict[float, int] = {}
    for k, op in enumerate(("engrave", "perforate", "cut")):
        first.setdefault(power[op], k)
    seq = sorted(tp.contours, key=lambda c: first[power[c.op]])  # stable: each pass keeps its order
    return Toolpath(tuple(seq), travel_length(seq, start), tp.cut_length)


def with_lead_ins(tp: Toolpath, length: float, material: list, outside: float,
                  start: np.ndarray = np.zeros(2)) -> Toolpath:
    """Pierce every closed cut ``length`` mm off its entry point, on its scrap side: outside an
    outline (at most ``outside`` mm, so the gap to a neighbour stays clear), inside a cut-out
    or hole (at most 40 % of the way to its far side). A lead-in that would touch any part's
    ``material`` (shapely polygons on the sheet) is shortened, and dropped if it still does.
    """
    if length <= 0:
        return tp
    import shapely
    from shapely.geometry import LineString, Polygon

    tree = shapely.STRtree(material)
    out = []
    for c in tp.contours:
        if not c.closed or c.op != "cut" or len(c.points) < 3:
            out.append(c)
            continue
        p = c.points
        e1, e2 = p[0] - p[-1], p[1] - p[0]
        n = np.array([e1[1], -e1[0]]) / (np.linalg.norm(e1) or 1.0) + np.array([e2[1], -e2[0]]) / (np.linalg.norm(e2) or 1.0)
        n /= np.linalg.norm(n) or 1.0
        ring = Polygon(p)
        probe = p[0] + 1e-3 * n
        if ring.contains(shapely.Point(probe)) == (c.kind == "outline"):
            n = -n  # point into the scrap: outward for outlines, inward for cut-outs and holes
        if c.kind == "outline":
            room = outside
        else:
            far = LineString([p[0] + 1e-6 * n, p[0] + n * 4 * ring.length]).intersection(ring.exterior)
            room = 0.4 * (shapely.distance(shapely.Point(p[0]), far) if not far.is_empty else 0.0)
        lead = min(length, room)
        chosen = None
        for _ in range(3):
            if lead < 0.05:
                break
            pierce = p[0] + lead * n
            seg = LineString([pierce, p[0] + 0.02 * lead * n])
            if not len(tree.query(seg, predicate="intersects")):
                chosen = pierce
                break
            lead /= 2
        out.append(c if chosen is None else replace(c, lead_in=chosen))
    seq = tuple(out)
    return Toolpath(seq, travel_length(list(seq), start), sum(c.length() for c in seq))
