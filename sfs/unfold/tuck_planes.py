"""Where every folded flap goes: the plane, through its edge and behind its two faces, that
a tuck (folded in half) or a seam's flange pair is folded into — chosen so that flaps do
not run through each other.

Around its edge a flap may swing through the back wedge between its two faces: fraction
0 lies against the back of the first face, 1 against the second, 0.5 halfway (where a
folder would put it). Every flap starts halfway; then, flap by flap, the fraction that
overlaps the flaps and faces it can reach least is kept (planes through a neighbour's base
first, a coarse sweep of the wedge, fine steps round a near miss), for a few sweeps. Among
planes that run into nothing, the one whose steel keeps its distance from the pieces that
share no vertex with it (:mod:`.clearances`) is preferred. What still overlaps is returned,
so the caller can slit those tucks into shallow flanges.
"""

from __future__ import annotations

from typing import Callable, NamedTuple

import numpy as np
from scipy.spatial import cKDTree

from sfs_base.tol import ZERO

from ..surface import Surface
from .clearances import polygon_distances
from .collisions import APART_MM, COPLANAR_MM, Prepared, may_run_into, penetration_prepared, prepare
from .creases import cross3, flap_pose, rotation_about, tuck_plane
from .polymesh import PolyTopology

__all__ = ["Flap", "Planes", "wedge_direction", "wedge_fraction", "flap_pose_at", "choose_planes", "FRACTIONS"]

#: fractions of the back wedge tried for every flap: halfway and a coarse sweep first, out
#: to flat against the back of a face ...
COARSE = (0.5, 0.35, 0.65, 0.2, 0.8, 0.05, 0.95, 0.0, 1.0)
#: ... then steps of 1/40 round the best (coarser steps leave flaps at a vertex crossing by a
#: little more than the sheet is thick)
FINE_STEPS = tuple(sorted((k / 40 for k in range(-6, 7) if k), key=abs))
FRACTIONS = COARSE
#: mm of overlap left after the coarse sweep below which the fine steps are tried
FINE_BELOW_MM = 2.0
#: what a mm of steel lacking between pieces that share no vertex (:mod:`.clearances`) costs
#: against a mm run into another beyond the clearance: a tie-break, so a plane that keeps
#: its distance is taken where one as clear exists, never one that runs in deeper
TIGHT_WEIGHT = 1e-3
#: a cost below this is the tie-break alone (a flap that runs into nothing): the fine steps
#: are for near misses of running in, not for it
TIGHT_ONLY = 1e-2

#: a flap to place: edge id, flat leg (a, b) on the edge's 3D vertices (u, v), a flat point
#: inside it, and its flat polygon (k, 2)
Flap = tuple[int, np.ndarray, np.ndarray, int, int, np.ndarray, np.ndarray]


class Planes(NamedTuple):
    """The back-wedge fraction of every flap's edge; the flaps (by edge) that still run
    into others deeper than the clearance, with their summed overlap in mm; and which two
    flaps (by edge) run into each other (the rest of the crossing ones meet faces)."""

    fractions: dict[int, float]
    crossing: dict[int, float]
    pairs: list[tuple[int, int]] = []


def _wedge(s: Surface, topo: PolyTopology, edge: int) -> tuple[np.ndarray, np.ndarray, float] | None:
    """(unit edge direction, unit direction into the first face, signed angle of the back
    wedge about the edge), or None for an edge with one face."""
    a, b = topo.edges[edge]
    e = s.vertices[b] - s.vertices[a]
    e /= np.linalg.norm(e)
    f, g = topo.edge_faces[edge]
    if g < 0:
        return None

    def inward(face: int) -> np.ndarray:
        t = cross3(topo.normals[face], e)
        return t if np.dot(t, topo.centroids[face] - s.vertices[a]) > 0 else -t

    tf, tg = inward(f), inward(g)
    span, mid = _angle_about(e, tf, tg), _angle_about(e, tf, tuck_plane(s, topo, edge))
    if not (0 < mid < span or span < mid < 0):  # the back wedge is the other way round
        span -= np.copysign(2 * np.pi, span)
    return e, tf, span


def _angle_about(e: np.ndarray, x: np.ndarray, y: np.ndarray) -> float:
    """Signed angle from x to y about the unit axis e."""
    return float(np.arctan2(np.dot(cross3(x, y), e), np.dot(x, y)))


def wedge_direction(s: Surface, topo: PolyTopology, edge: int, fraction: float) -> np.ndarray:
    """(3,) unit direction, perpendicular to the edge, ``fraction`` of the way through the
    back wedge from the first face of the edge to the second."""
    w = _wedge(s, topo, edge)
    if w is None:
        return tuck_plane(s, topo, edge)
    e, tf, span = w
    return rotation_about(e, fraction * span) @ tf


def wedge_fraction(s: Surface, topo: PolyTopology, edge: int, direction: np.ndarray) -> float | None:
    """The fraction of the back wedge whose plane holds ``direction`` (3,) (a ray from the
    edge), or None when that plane is not behind the faces."""
    w = _wedge(s, topo, edge)
    return None if w is None else _fraction_in(w, direction)


def _fraction_in(w: tuple[np.ndarray, np.ndarray, float], direction: np.ndarray) -> float | None:
    e, tf, span = w
    d = direction - np.dot(direction, e) * e
    if np.linalg.norm(d) < ZERO:
        return None
    x = _angle_about(e, tf, d) / span
    if x < 0:  # the angle measured the other way round
        x = (_angle_about(e, tf, d) + np.copysign(2 * np.pi, span)) / span
    return x if 0.0 <= x <= 1.0 else None


class _Swing(NamedTuple):
    """A flap swinging about its edge: at fraction x it is ``anchor + (at0 - anchor) @
    R(axis, x · span).T`` — one rotation, not a new pose per fraction."""

    anchor: np.ndarray  # (3,) a point of the edge
    at0: np.ndarray  # (k, 3) the flap against the back of the edge's first face
    wedge: tuple[np.ndarray, np.ndarray, float] | None

    def polygon(self, fraction: float) -> np.ndarray:
        if self.wedge is None:
            return self.at0
        e, _, span = self.wedge
        return self.anchor + (self.at0 - self.anchor) @ rotation_about(e, fraction * span).T


def _swing(s: Surface, topo: PolyTopology, flap: Flap) -> _Swing:
    return _Swing(s.vertices[flap[3]], _polygon3(s, topo, flap, 0.0), _wedge(s, topo, flap[0]))


def _fractions() -> tuple[float, ...]:
    return FRACTIONS  # read at call time, so a caller may narrow the search


def flap_pose_at(s: Surface, topo: PolyTopology, flap: Flap, fraction: float) -> tuple[np.ndarray, np.ndarray]:
    """(R (3, 3), t (3,)): the flat flap at ``fraction`` of its back wedge is R [x, y, 0] + t."""
    e, a, b, u, v, inside, _ = flap
    return flap_pose(a, b, inside, s.vertices[u], s.vertices[v], wedge_direction(s, topo, e, fraction))


def _polygon3(s: Surface, topo: PolyTopology, flap: Flap, fraction: float) -> np.ndarray:
    R, t = flap_pose_at(s, topo, flap, fraction)
    poly = flap[6]
    return np.column_stack([poly, np.zeros(len(poly))]) @ R.T + t


def _spheres(P: list[np.ndarray]) -> tuple[np.ndarray, np.ndarray]:
    """Centre (n, 3) and radius (n,) of a ball round each set of points."""
    lo = np.array([q.min(axis=0) for q in P])
    hi = np.array([q.max(axis=0) for q in P])
    return (lo + hi) / 2, np.linalg.norm(hi - lo, axis=1) / 2


def _base_ray(flap: Flap, P3: np.ndarray, w: int) -> np.ndarray:
    """Unit direction (3,) of a folded flap's base from its corner on vertex ``w``: its
    polygon starts leg (u, v) and ends with the base corners of v, then u."""
    i, j = (0, len(P3) - 1) if flap[3] == w else (1, 2)
    d = P3[j] - P3[i]
    return d / np.linalg.norm(d)


def _aligned(flaps: list[Flap], swings: list[_Swing], k: int, flaps_at: dict[int, list[int]],
             P3: list[np.ndarray]) -> list[float]:
    """Fractions that put flap k's plane through a neighbour's base, at a vertex they
    share: the two planes then cross along that base, on the neighbour's boundary, and the
    flaps meet there without running through each other (where the tuck-angle condition
    holds, every flap at the vertex folds onto one axis)."""
    fl, wedge = flaps[k], swings[k].wedge
    if wedge is None:
        return []
    out = []
    for w in (fl[3], fl[4]):
        for j in flaps_at[w]:
            if flaps[j][0] == fl[0]:
                continue
            x = _fraction_in(wedge, _base_ray(flaps[j], P3[j], w))
            if x is not None:
                out.append(x)
    return out


def _padded(P: list[np.ndarray], width: int) -> np.ndarray:
    """(n, width, 3) the polygons' corners, each padded by repeating its last corner."""
    return np.stack([np.vstack([q, np.repeat(q[-1:], width - len(q), axis=0)]) for q in P])


def _planes(prepared: list[Prepared | None]) -> tuple[np.ndarray, np.ndarray]:
    """(n, 3) unit normals and (n,) offsets of prepared polygons (zero for degenerate ones)."""
    N = np.array([p[1] if p is not None else (0.0, 0.0, 0.0) for p in prepared], float).reshape(-1, 3)
    return N, np.array([p[2] if p is not None else 0.0 for p in prepared], float)


def _boxes(P: list[np.ndarray]) -> np.ndarray:
    """(n, 2, 3) lower and upper corners of each polygon's box."""
    return np.stack([np.array([q.min(axis=0) for q in P]), np.array([q.max(axis=0) for q in P])], axis=1)


def choose_planes(s: Surface, topo: PolyTopology, flaps: list[Flap], clearance: float, sweeps: int = 3,
                  start: dict[int, float] | None = None) -> Planes:
    """The plane of every flap (see module docstring), searched from ``start`` (edge →
    fraction; halfway for the flaps it does not name).

    A flap is weighed against every flap and face it could reach in any of its planes — not
    only those at its own two vertices: a deep tuck behind a small face of a curved surface
    runs into tucks two or three edges away."""
    fo, fv = s.face_offsets, s.face_vertices
    fractions = _fractions()
    start = start or {}
    frac = {fl[0]: start.get(fl[0], 0.5) for fl in flaps}
    if not flaps:
        return Planes(frac, {})
    swings = [_swing(s, topo, fl) for fl in flaps]
    swept = [np.vstack([sw.polygon(x) for x in (0.0, 0.5, 1.0)]) for sw in swings]
    flap_c, flap_r = _spheres(swept)
    faces3 = [s.vertices[fv[fo[f]:fo[f + 1]]] for f in range(s.n_faces)]
    face_c, face_r = _spheres(faces3)
    flap_tree, face_tree = cKDTree(flap_c), cKDTree(face_c)
    reach = flap_r + clearance
    near_flaps = flap_tree.query_ball_point(flap_c, reach + flap_r.max())
    near_faces = face_tree.query_ball_point(flap_c, reach + face_r.max())
    flaps_at: dict[int, list[int]] = {}
    for k, fl in enumerate(flaps):
        for w in (fl[3], fl[4]):
            flaps_at.setdefault(w, []).append(k)
    cur3 = [sw.polygon(frac[fl[0]]) for sw, fl in zip(swings, flaps)]
    cur = [prepare(P) for P in cur3]
    face_prep = [prepare(P) for P in faces3]
    edge_of = np.array([fl[0] for fl in flaps])
    neighbours: list[np.ndarray] = []
    faces_near: list[np.ndarray] = []
    for k, fl in enumerate(flaps):
        nb = np.asarray(near_flaps[k], dtype=np.int64)
        d = np.linalg.norm(flap_c[nb] - flap_c[k], axis=1)
        neighbours.append(nb[(edge_of[nb] != fl[0]) & (d < reach[k] + flap_r[nb])])
        fn = np.asarray(near_faces[k], dtype=np.int64)
        d = np.linalg.norm(face_c[fn] - flap_c[k], axis=1)
        fn = fn[(d < reach[k] + face_r[fn]) & ~np.isin(fn, topo.edge_faces[fl[0]])]
        faces_near.append(np.array([f for f in fn.tolist() if face_prep[f] is not None], dtype=np.int64))
    box, face_box = _boxes(cur3), _boxes(faces3)
    # every polygon's corners (padded by repeating its last) and plane, for the test of
    # which others a candidate plane can meet at all
    width = max(len(P) for P in faces3 + cur3)
    flap_C, face_C = _padded(cur3, width), _padded(faces3, width)
    flap_N, flap_D = _planes(cur)
    face_N, face_D = _planes(face_prep)
    todo = set(range(len(flaps)))
    flap_uv = np.array([(fl[3], fl[4]) for fl in flaps], dtype=np.int64)  # each flap's surface vertices
    face_ring = np.full((s.n_faces, int(np.diff(fo).max())), -1, dtype=np.int64)  # each face's, padded
    sizes = np.diff(fo)
    face_ring[np.repeat(np.arange(s.n_faces), sizes), np.arange(len(fv)) - np.repeat(fo[:-1], sizes)] = fv

    def cost_at(k: int, tight: bool = True) -> Callable[..., float]:  # (P3, P, bound=inf) -> the summed overlap
        """Flap k's summed overlap, beyond the clearance, with what it can reach as they lie
        now (and, if ``tight``, the steel it lacks from pieces sharing no vertex, at
        TIGHT_WEIGHT); the sum stops once it reaches ``bound`` (it cannot beat the best
        then), and what the flap ran into last is tried first."""
        nb = np.array([j for j in neighbours[k].tolist() if cur[j] is not None], dtype=np.int64)
        fn = faces_near[k]
        others = [cur[j] for j in nb.tolist()] + [face_prep[f] for f in fn.tolist()]
        lo = np.concatenate([box[nb, 0], face_box[fn, 0]]) - clearance
        hi = np.concatenate([box[nb, 1], face_box[fn, 1]]) + clearance
        C = np.concatenate([flap_C[nb], face_C[fn]])
        N, D = np.concatenate([flap_N[nb], face_N[fn]]), np.concatenate([flap_D[nb], face_D[fn]])
        hits: set[int] = set()
        # the others sharing no vertex with the flap, whose steel must stay apart from its own
        u, v = flap_uv[k]
        apart = ~np.concatenate([((flap_uv[nb] == u) | (flap_uv[nb] == v)).any(axis=1),
                                 ((face_ring[fn] == u) | (face_ring[fn] == v)).any(axis=1)])
        need = np.concatenate([np.full(len(nb), 2.0 * clearance), np.full(len(fn), 1.5 * clearance)])
        limit = np.where(apart, APART_MM, clearance)  # how deep each may be run into (collisions.APART_MM)
        tight = tight and bool(apart.any())

        def tight_of(P3: np.ndarray, P: Prepared, sq: np.ndarray, sp: np.ndarray) -> float:
            """The steel flap k lacks, in this plane, from the pieces sharing no vertex it
            comes near (boxes within twice the clearance, planes within the need)."""
            idx = np.flatnonzero(apart & np.all(lo - clearance <= P3.max(axis=0), axis=1)
                                 & np.all(hi + clearance >= P3.min(axis=0), axis=1)
                                 & (sq.min(axis=1) < need) & (sq.max(axis=1) > -need)
                                 & (sp.min(axis=0) < need) & (sp.max(axis=0) > -need))
            if not len(idx):
                return 0.0
            A = np.broadcast_to(_padded([P3], C.shape[1])[0], (len(idx),) + C.shape[1:])
            gaps = polygon_distances(A, C[idx], np.broadcast_to(P[1], (len(idx), 3)), N[idx])
            return float(np.maximum(need[idx] - gaps, 0.0).sum())

        def cost_of(P3: np.ndarray, P: Prepared, bound: float = np.inf) -> float:
            if not others:
                return 0.0
            sq = C @ np.array(P[1]) - P[2]  # (m, width): the others' corners against P's plane
            sp = P3 @ N.T - D  # (k, m): P's corners against the others' planes
            near = (np.all(lo <= P3.max(axis=0), axis=1) & np.all(hi >= P3.min(axis=0), axis=1)
                    & (sq.max(axis=1) > -COPLANAR_MM) & (sq.min(axis=1) < COPLANAR_MM)
                    & (sp.max(axis=0) > -COPLANAR_MM) & (sp.min(axis=0) < COPLANAR_MM))
            idx = np.flatnonzero(near)
            m = len(idx)
            total = 0.0
            if m:
                order = idx[may_run_into(np.broadcast_to(P3, (m,) + P3.shape), np.broadcast_to(P[1], (m, 3)),
                                         np.full(m, P[2]), C[idx], N[idx], D[idx], limit[idx])].tolist()
                if hits:
                    order.sort(key=lambda i: i not in hits)
                for i in order:
                    depth = penetration_prepared(P, others[i], above=limit[i]) - limit[i]
                    if depth > 0.0:
                        total += depth
                        hits.add(i)
                        if total >= bound:
                            break
            # only a plane that runs into nothing is weighed by the clearance: a tie-break
            if total == 0.0 and tight:
                total = TIGHT_WEIGHT * tight_of(P3, P, sq, sp)
            return total

        return cost_of

    # the sweeps against running in, then one more over every flap with the clearance's
    # tie-break (a flap it moves runs into nothing in its new plane, so none of the others does)
    sweep = 0
    while sweep < sweeps + (sweeps > 0):
        final = sweep == sweeps
        if final:
            todo = set(range(len(flaps)))
        changed: set[int] = set()
        for k in sorted(todo):
            fl = flaps[k]
            e = fl[0]
            best, best_P, best_P3 = frac[e], cur[k], cur3[k]
            if best_P is None:
                continue
            cost_of = cost_at(k, tight=final)
            best_cost = cost_of(best_P3, best_P)
            if best_cost == 0.0:
                continue
            # the planes through a neighbour's base first, then the wedge coarsely, then in
            # fine steps round the best so far
            tried = {frac[e]}
            for stage in (("aligned", "coarse"), ("fine",)):
                xs: list[float] = []
                if "aligned" in stage:
                    xs += _aligned(flaps, swings, k, flaps_at, cur3) + list(fractions[:len(COARSE)])
                elif TIGHT_ONLY <= best_cost < FINE_BELOW_MM:  # a near miss: a small turn may clear it
                    xs += [best + d for d in FINE_STEPS if 0.0 <= best + d <= 1.0]
                for x in xs:
                    if x in tried:
                        continue
                    tried.add(x)
                    P3 = swings[k].polygon(x)
                    P = prepare(P3)
                    if P is None:
                        continue
                    cost = cost_of(P3, P, best_cost)
                    if cost < best_cost - ZERO:
                        best, best_cost, best_P, best_P3 = x, cost, P, P3
                    if cost == 0.0:
                        break
                if best_cost == 0.0:
                    break
            if best != frac[e]:
                # the neighbours to look at again: those the flap's old or new place reaches
                was, now = box[k].copy(), np.array([best_P3.min(axis=0), best_P3.max(axis=0)])
                lo_k, hi_k = np.minimum(was[0], now[0]) - clearance, np.maximum(was[1], now[1]) + clearance
                nbk = neighbours[k]
                if len(nbk):
                    near = np.all(box[nbk, 0] <= hi_k, axis=1) & np.all(box[nbk, 1] >= lo_k, axis=1)
                    changed.update(nbk[near].tolist())
                frac[e], cur[k], cur3[k] = best, best_P, best_P3
                box[k], flap_C[k] = now, _padded([best_P3], width)[0]
                flap_N[k], flap_D[k] = best_P[1], best_P[2]
                changed.add(k)
        sweep = sweeps + 1 if final else sweeps if not changed else sweep + 1  # settled: the final sweep next
        todo = changed  # only flaps whose neighbourhood moved are looked at again
    crossing: dict[int, float] = {}
    pairs: set[tuple[int, int]] = set()
    for k, fl in enumerate(flaps):
        P = cur[k]
        if P is not None and (cost := cost_at(k, tight=False)(cur3[k], P)) > 0.0:
            crossing[fl[0]] = cost
            nb = np.array([j for j in neighbours[k].tolist() if cur[j] is not None], dtype=np.int64)
            P3, m = cur3[k], len(nb)
            meets = np.all(box[nb, 0] - clearance <= P3.max(axis=0), axis=1) & np.all(
                box[nb, 1] + clearance >= P3.min(axis=0), axis=1)
            meets &= may_run_into(np.broadcast_to(flap_C[k], (m,) + flap_C[k].shape), np.broadcast_to(P[1], (m, 3)),
                                  np.full(m, P[2]), flap_C[nb], flap_N[nb], flap_D[nb], APART_MM)
            for j in nb[meets].tolist():
                lim = clearance if {fl[3], fl[4]} & {flaps[j][3], flaps[j][4]} else APART_MM
                if penetration_prepared(P, cur[j], above=lim) > lim:
                    pairs.add((min(fl[0], flaps[j][0]), max(fl[0], flaps[j][0])))
    return Planes(frac, crossing, sorted(pairs))
