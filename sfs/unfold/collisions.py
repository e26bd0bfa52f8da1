"""Do the folded flaps run through each other? Tucks (folded in half: one double flap per
tucked edge), flanges (one pair per seam edge, back to back) and faces, as planar polygons
in 3D.

Two polygons in different planes meet along the line where the planes cross; what each
polygon covers of that line is a set of intervals (its edges crossing the other plane, in
pairs, so a non-convex face works too). Along the stretch both cover, the deepest point —
the farthest from the nearer of the two boundaries — says how far they run into each
other. Flaps that only touch (at the vertex they share, along their own edge, or in a thin
sliver where their ends cross) go in by next to nothing; deeper than the sheet thickness
is a collision — for pieces that meet at a surface vertex; two that share none have no
corner to graze at, and any crossing of theirs is one. A flap is not tested against the
faces of its own edge.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache

import numpy as np
import shapely
from shapely.geometry import Polygon
from shapely.ops import polylabel

from sfs_base.record import Record
from sfs_base.tol import EDGE_MM, FLOOR, ZERO

__all__ = ["Collision", "Prepared", "prepare", "overlap_prepared", "overlap_length", "penetration_prepared",
           "collisions", "shared_stretches", "may_run_into", "candidate_pairs"]

#: planes closer to parallel than this (sine of the angle) are one plane: their flaps
#: overlap unless each side stops short of the other's
PARALLEL_SIN = 1e-6
#: mm: how deep two pieces that share no surface vertex may run into each other (float
#: noise; pieces that meet at a vertex may graze there by the clearance)
APART_MM = 1e-3


@dataclass(frozen=True)
class Collision(Record):
    """Two folded pieces (``t<edge>`` a tuck, ``s<edge>`` a seam's flanges, ``f<face>``) run
    ``depth_mm`` through each other."""

    a: str
    b: str
    depth_mm: float


#: a polygon ready for the overlap test: its corners, unit normal and offset (n · x = d)
Prepared = tuple[list[tuple[float, float, float]], tuple[float, float, float], float]


def prepare(P: np.ndarray) -> Prepared | None:
    """Corners (as plain floats: these polygons have a handful of corners, and plain Python is
    faster than numpy on them), unit Newell normal and offset; None if degenerate."""
    pts = [(float(p[0]), float(p[1]), float(p[2])) for p in P]
    nx = ny = nz = 0.0
    for (x0, y0, z0), (x1, y1, z1) in zip(pts, pts[1:] + pts[:1]):
        nx += (y0 - y1) * (z0 + z1)
        ny += (z0 - z1) * (x0 + x1)
        nz += (x0 - x1) * (y0 + y1)
    norm = (nx * nx + ny * ny + nz * nz) ** 0.5
    if norm < FLOOR:
        return None
    n = (nx / norm, ny / norm, nz / norm)
    k = len(pts)
    c = (sum(p[0] for p in pts) / k, sum(p[1] for p in pts) / k, sum(p[2] for p in pts) / k)  # the centroid
    return pts, n, n[0] * c[0] + n[1] * c[1] + n[2] * c[2]


def _dot(a: tuple[float, ...], b: tuple[float, ...]) -> float:
    return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]


def _intervals(pts: list[tuple[float, float, float]], n: tuple[float, float, float], d: float,
               x0: tuple[float, float, float], u: tuple[float, float, float]) -> list[tuple[float, float]]:
    """What a polygon covers of the line x0 + t u, which lies in its plane and in the plane
    n · x = d: its edges cross that plane at points, taken in pairs along the line."""
    s = [_dot(p, n) - d for p in pts]
    s = [EDGE_MM if abs(v) < EDGE_MM else v for v in s]  # a corner on the plane (to a nanometre) counts on one side
    ts = []
    for i in range(len(pts)):
        j = (i + 1) % len(pts)
        if s[i] * s[j] < 0:
            f = s[i] / (s[i] - s[j])
            p, q = pts[i], pts[j]
            x = (p[0] + f * (q[0] - p[0]) - x0[0], p[1] + f * (q[1] - p[1]) - x0[1], p[2] + f * (q[2] - p[2]) - x0[2])
            ts.append(_dot(x, u))
    ts.sort()
    return [(ts[i], ts[i + 1]) for i in range(0, len(ts) - 1, 2)]


def _shared(a: Prepared, b: Prepared) -> tuple[list[tuple[float, float]], tuple[float, ...], tuple[float, ...]]:
    """The stretches of the two planes' common line both polygons cover: (intervals, x0, u)."""
    (pa, na, da), (pb, nb, db) = a, b
    sa = [_dot(p, nb) - db for p in pa]
    if min(sa) > EDGE_MM or max(sa) < -EDGE_MM:
        return [], (), ()  # a lies wholly on one side of b's plane
    u = (na[1] * nb[2] - na[2] * nb[1], na[2] * nb[0] - na[0] * nb[2], na[0] * nb[1] - na[1] * nb[0])
    un = _dot(u, u) ** 0.5
    if un < PARALLEL_SIN:  # parallel planes (coplanar overlap is not measured here)
        return [], (), ()
    u = (u[0] / un, u[1] / un, u[2] / un)
    # the point of both planes nearest the origin: x0 = α na + β nb
    c = _dot(na, nb)
    det = 1.0 - c * c
    alpha, beta = (da - c * db) / det, (db - c * da) / det
    x0 = (alpha * na[0] + beta * nb[0], alpha * na[1] + beta * nb[1], alpha * na[2] + beta * nb[2])
    ia, ib = _intervals(pa, nb, db, x0, u), _intervals(pb, na, da, x0, u)
    both = [(max(a0, b0), min(a1, b1)) for a0, a1 in ia for b0, b1 in ib if min(a1, b1) > max(a0, b0)]
    return both, x0, u


def overlap_prepared(a: Prepared, b: Prepared) -> float:
    """:func:`overlap_length` on prepared polygons."""
    both, _, _ = _shared(a, b)
    return sum(t1 - t0 for t0, t1 in both)


#: polygons whose corners all lie this close (mm) to the other's plane share that plane
COPLANAR_MM = 1e-5
#: how exactly the depth of two coplanar polygons is found (mm; far below a sheet's thickness)
COPLANAR_TOLERANCE_MM = 0.01


def _coplanar_depth(a: Prepared, b: Prepared) -> float:
    """How deep two polygons lying in one plane overlap: the radius of the largest circle
    inside both (0 if they only touch)."""
    (pa, na, _), (pb, _, _) = a, b
    helper = (1.0, 0.0, 0.0) if abs(na[0]) < 0.9 else (0.0, 1.0, 0.0)
    e1 = np.cross(na, helper)
    e1 /= np.linalg.norm(e1)
    e2 = np.cross(na, e1)
    B = np.column_stack([e1, e2])
    common = Polygon(np.asarray(pa) @ B).intersection(Polygon(np.asarray(pb) @ B))
    pieces = getattr(common, "geoms", [common])
    return max((p.exterior.distance(polylabel(p, COPLANAR_TOLERANCE_MM)) for p in pieces
                if isinstance(p, Polygon) and p.area > ZERO), default=0.0)


def penetration_prepared(a: Prepared, b: Prepared, above: float = 0.0) -> float:
    """How deep two polygons run into each other: along the stretch they share, the largest
    distance that stays inside both (a point's distance to the nearer of the two
    boundaries), exactly, however short the peak. Two flaps that only graze — a thin sliver
    where their ends cross at a vertex — go in by next to nothing even when the stretch is
    long. Two polygons in one plane (a flap folded flat onto the back of a face, and another
    there too) overlap by the largest circle inside both.

    Depths up to ``above`` may be reported as 0: a stretch's ends lie on a boundary, so no
    point of it is deeper than half its length, and shorter stretches are not looked at."""
    (pa, na, da), (pb, nb, db) = a, b
    if max(abs(_dot(p, nb) - db) for p in pa) < COPLANAR_MM and max(abs(_dot(p, na) - da) for p in pb) < COPLANAR_MM:
        return _coplanar_depth(a, b)
    both, x0, u = _shared(a, b)
    stretches = [(t0, t1) for t0, t1 in both if (t1 - t0) / 2 > above]
    if not stretches:
        return 0.0
    o, d = np.asarray(x0), np.asarray(u)
    k = len(pa)
    P = np.asarray(pa + pb)
    E = P[_next_corner(k, len(pb))] - P  # each polygon's edges, in turn
    t = _envelope_knots(o, d, P, E)
    cand = np.concatenate([np.ravel(stretches)] + [t[(t > t0) & (t < t1)] for t0, t1 in stretches])
    X = o + cand[:, None] * d
    return float(np.minimum(_to_boundaries(X, P[:k], E[:k]), _to_boundaries(X, P[k:], E[k:])).max())


@lru_cache(maxsize=None)
def _next_corner(ka: int, kb: int) -> np.ndarray:
    """The next corner of each corner of two polygons of ka and kb (maybe 0) corners listed
    in turn."""
    return np.concatenate([np.r_[1:ka, 0], ka + np.r_[1:kb, 0]]) if kb else np.r_[1:ka, 0]


@lru_cache(maxsize=None)
def _pairs_of(n: int) -> tuple[np.ndarray, np.ndarray]:
    return np.triu_indices(n, 1)


def _hulls_along(X: np.ndarray, s: np.ndarray, u: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(p,) the least and greatest t where the edges of polygons X (p, w, 3), whose corners
    lie s (p, w) from a plane, cross it along lines of direction u (p, 3); ±inf without a
    crossing. The corners snap off the plane as :func:`_intervals` does."""
    s = np.where(np.abs(s) < EDGE_MM, EDGE_MM, s)
    nxt = _next_corner(s.shape[1], 0)
    s2 = s[:, nxt]
    t = np.einsum("pwj,pj->pw", X, u)  # along the line, from any point of it: t = x · u
    t2 = t[:, nxt]
    crossing = s * s2 < 0
    with np.errstate(divide="ignore", invalid="ignore"):  # edges that do not cross: masked below
        T = t + s / (s - s2) * (t2 - t)
    return np.where(crossing, T, np.inf).min(axis=1), np.where(crossing, T, -np.inf).max(axis=1)


#: mm: how much shorter than 2 x above a common stretch's hull must be to be passed over
#: (what computing it another way may round differently)
HULL_MARGIN_MM = 1e-6


def may_run_into(A: np.ndarray, NA: np.ndarray, DA: np.ndarray, B: np.ndarray, NB: np.ndarray, DB: np.ndarray,
                 above: float | np.ndarray) -> np.ndarray:
    """(p,) False where the polygons A[i] (p, wa, 3) and B[i] (p, wb, 3), their corners padded
    by repeating the last, in the planes NA · x = DA and NB · x = DB, surely run into each
    other by no more than ``above`` (:func:`penetration_prepared` gives 0): their planes are
    parallel and apart, or the hulls of what each covers of the planes' common line overlap
    by at most 2 x ``above`` (a number, or one a pair: every shared stretch lies in that
    overlap, and no point of a stretch is deeper than half its length). Pairs in one plane are kept: one test of
    whole arrays before the exact one, pair by pair."""
    sA = np.einsum("pwj,pj->pw", A, NB) - DB[:, None]  # A's corners against B's plane
    sB = np.einsum("pwj,pj->pw", B, NA) - DA[:, None]
    coplanar = (np.abs(sA).max(axis=1) < COPLANAR_MM) & (np.abs(sB).max(axis=1) < COPLANAR_MM)
    u = np.stack([NA[:, 1] * NB[:, 2] - NA[:, 2] * NB[:, 1], NA[:, 2] * NB[:, 0] - NA[:, 0] * NB[:, 2],
                  NA[:, 0] * NB[:, 1] - NA[:, 1] * NB[:, 0]], axis=1)
    un = np.sqrt(np.einsum("pj,pj->p", u, u))
    u = u / np.where(un > 0, un, 1.0)[:, None]
    loA, hiA = _hulls_along(A, sA, u)
    loB, hiB = _hulls_along(B, sB, u)
    with np.errstate(invalid="ignore"):
        long_enough = np.minimum(hiA, hiB) - np.maximum(loA, loB) > 2 * above - HULL_MARGIN_MM
    return coplanar | ((un >= PARALLEL_SIN) & long_enough)


def _envelope_knots(o: np.ndarray, d: np.ndarray, P: np.ndarray, E: np.ndarray) -> np.ndarray:
    """Every t where the nearest boundary piece to o + t d (d a unit vector) can change:
    along the line the squared distance to an edge's corner or to its inside is a convex
    quadratic in t, the edge switching between them where the foot leaves the edge, so
    between these knots the depth (the least of them) is one convex quadratic and is deepest
    at a knot. P (n, 3) the edges' starts, E (n, 3) their vectors (both polygons').

    Returns the t (m,) of the switches and of every crossing of two of the quadratics."""
    W = o - P  # (n, 3)
    ee = np.einsum("ij,ij->i", E, E)
    ee = np.where(ee > 0, ee, 1.0)
    dW, dE, WE, WW = W @ d, E @ d, np.einsum("ij,ij->i", W, E), np.einsum("ij,ij->i", W, W)
    # q(t) = A t² + B t + C: the distance² to each edge's start, and to its inside
    A = np.concatenate([np.ones(len(P)), 1.0 - dE * dE / ee])
    B = np.concatenate([2 * dW, 2 * (dW - dE * WE / ee)])
    C = np.concatenate([WW, WW - WE * WE / ee])
    with np.errstate(divide="ignore", invalid="ignore"):
        # where the foot reaches the edge's start or end (the two quadratics touch there, so
        # these are double roots below too: named here so rounding cannot lose them)
        feet = np.concatenate([-WE / dE, (ee - WE) / dE])
        i, j = _pairs_of(len(A))
        a, b, c = A[i] - A[j], B[i] - B[j], C[i] - C[j]
        disc = np.sqrt(np.maximum(b * b - 4 * a * c, 0.0))
        q = -(b + np.copysign(disc, b)) / 2  # the two roots without cancellation
        flat = np.abs(a) < 1e-12
        roots = np.concatenate([np.where(flat, -c / b, q / a), np.where(flat, np.nan, c / q)])
    t = np.concatenate([feet, roots])
    return t[np.isfinite(t)]


def _to_boundaries(X: np.ndarray, P: np.ndarray, E: np.ndarray) -> np.ndarray:
    """(m,) distance from each point (m, 3) of a polygon to its boundary, the polygon's
    corners P (k, 3) and edges E (k, 3) from each to the next."""
    W = X[:, None, :] - P[None]  # (m, k, 3)
    ee = np.einsum("kj,kj->k", E, E)
    s = np.clip(np.einsum("mkj,kj->mk", W, E) / np.where(ee > 0, ee, 1.0), 0.0, 1.0)
    R = W - s[..., None] * E
    return np.sqrt(np.einsum("mkj,mkj->mk", R, R).min(axis=1))


def shared_stretches(A: np.ndarray, B: np.ndarray) -> np.ndarray:
    """(m, 2, 3) the end points of every stretch of the line where the planes of two planar
    polygons (k, 3) cross that both cover; none for parallel planes."""
    a, b = prepare(A), prepare(B)
    if a is None or b is None:
        return np.zeros((0, 2, 3))
    both, x0, u = _shared(a, b)
    if not both:
        return np.zeros((0, 2, 3))
    t = np.array(both, float)
    return np.asarray(x0)[None, None] + t[..., None] * np.asarray(u)[None, None]


def overlap_length(A: np.ndarray, B: np.ndarray) -> float:
    """Length of the segment(s) two planar polygons (k, 3) share (0 for parallel planes)."""
    a, b = prepare(A), prepare(B)
    return 0.0 if a is None or b is None else overlap_prepared(a, b)


def candidate_pairs(lo: np.ndarray, hi: np.ndarray, is_flap: np.ndarray, C: np.ndarray, N: np.ndarray,
                     D: np.ndarray, wanted: np.ndarray | None = None, chunk: int = 200_000) -> np.ndarray:
    """(p, 2) pairs (i, j), i a flap, j a face or a later flap, whose boxes (n, 3) overlap and
    whose corners C (n, k, 3) each reach the other's plane N · x = D; sorted. ``wanted``
    (n,) bool: only the pairs with one of these.

    The boxes' footprints go into an R-tree (GEOS's STRtree), which hands over the pairs
    whose x-y extents meet; their z extents are compared after. (A sweep along x alone meets
    every box in a slab of the whole piece: a million pairs on a 6 m lattice.)"""
    footprints = shapely.box(lo[:, 0], lo[:, 1], hi[:, 0], hi[:, 1])
    tree = shapely.STRtree(footprints)
    rows = np.arange(len(lo)) if wanted is None else np.flatnonzero(wanted)
    q, t = tree.query(footprints[rows])  # envelopes that meet: for boxes, the boxes
    i, j = rows[q], t
    # each pair once (two wanted ones are found from both sides), never a box with itself
    once = (i < j) if wanted is None else (i < j) | ~wanted[j]
    i, j = i[once], j[once]
    keep = np.all(lo[j] <= hi[i], axis=1) & np.all(hi[j] >= lo[i], axis=1) & (is_flap[i] | is_flap[j])
    i, j = i[keep], j[keep]
    swap = ~is_flap[i] | (is_flap[j] & (j < i))  # the flap first; of two flaps the lower first
    i, j = np.where(swap, j, i), np.where(swap, i, j)
    pairs = []
    for s0 in range(0, len(i), chunk):
        ii, jj = i[s0:s0 + chunk], j[s0:s0 + chunk]
        sj = np.einsum("pkj,pj->pk", C[jj], N[ii]) - D[ii][:, None]  # j's corners against i's plane
        si = np.einsum("pkj,pj->pk", C[ii], N[jj]) - D[jj][:, None]
        ok = ((sj.max(axis=1) > -COPLANAR_MM) & (sj.min(axis=1) < COPLANAR_MM)
              & (si.max(axis=1) > -COPLANAR_MM) & (si.min(axis=1) < COPLANAR_MM))
        pairs.append(np.stack([ii[ok], jj[ok]], axis=1))
    out = np.concatenate(pairs) if pairs else np.zeros((0, 2), dtype=np.int64)
    return out[np.lexsort((out[:, 1], out[:, 0]))]


def collisions(flaps: dict[str, tuple[np.ndarray, tuple[int, int]]], faces: dict[str, tuple[np.ndarray, tuple[int, ...]]],
               clearance: float, only: set[str] | None = None) -> list[Collision]:
    """Every pair of flaps, and of a flap and a face not on its edge, that run into each
    other deeper than ``clearance`` mm (:func:`penetration_prepared`), flaps before faces
    and each pair in the order of the two dicts.

    flaps : id → (polygon (k, 3), its surface edge); faces : id → (polygon (k, 3), vertex ids);
    only : if given, just the pairs with one of these ids (the rest tested before)
    """
    items = [(k, P, set(e), True) for k, (P, e) in flaps.items()] + \
            [(k, P, set(v), False) for k, (P, v) in faces.items()]
    prep = [prepare(P) for _, P, _, _ in items]
    lo = np.array([P.min(axis=0) for _, P, _, _ in items]) - clearance
    hi = np.array([P.max(axis=0) for _, P, _, _ in items]) + clearance
    # corners (padded by repeating the last) and planes, to drop pairs whose planes one of
    # them does not reach before the exact test
    width = max(len(P) for _, P, _, _ in items)
    C = np.stack([np.vstack([P, np.repeat(P[-1:], width - len(P), axis=0)]) for _, P, _, _ in items])
    N = np.array([p[1] if p is not None else (0.0, 0.0, 0.0) for p in prep], float)
    D = np.array([p[2] if p is not None else 0.0 for p in prep], float)
    is_flap = np.array([it[3] for it in items])
    wanted = None if only is None else np.array([k in only for k, _, _, _ in items])
    pairs = candidate_pairs(lo, hi, is_flap, C, N, D, wanted)
    a, b = pairs[:, 0], pairs[:, 1]
    # pieces that share no vertex may not graze at all: they have no common corner to meet at
    limit = np.array([clearance if items[i][2] & items[j][2] else APART_MM for i, j in pairs.tolist()])
    keep = may_run_into(C[a], N[a], D[a], C[b], N[b], D[b], limit) if len(pairs) else np.zeros(0, bool)
    out: list[Collision] = []
    for (i, j), lim in zip(pairs[keep].tolist(), limit[keep].tolist()):
        if not items[j][3] and items[i][2] <= items[j][2]:
            continue  # the faces of the flap's own edge
        if prep[i] is None or prep[j] is None:
            continue
        depth = penetration_prepared(prep[i], prep[j], above=lim)
        if depth > lim:
            out.append(Collision(items[i][0], items[j][0], depth))
    return out
