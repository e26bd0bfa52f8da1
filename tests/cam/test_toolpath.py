"""Cut order's route improvement (cam.route) and the travel lower bound, against brute force."""

from itertools import permutations, product

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import minimum_spanning_tree
from scipy.spatial.distance import cdist

from cam.prepare import Contour
from cam.route import improved_route
from cam.toolpath import travel_length, travel_lower_bound


def _contours(seed: int, n: int, grid: bool) -> list[Contour]:
    """Random closed rings and open polylines; on a coarse grid, points repeat and line up
    (the cases a triangulation drops or refuses)."""
    rng = np.random.default_rng(seed)
    out = []
    for i in range(n):
        k = int(rng.integers(2, 6))
        pts = rng.integers(0, 4, (k, 2)).astype(float) * 10 if grid else rng.uniform(0, 100, (k, 2))
        closed = bool(rng.integers(0, 2)) and k >= 3
        out.append(Contour("hole" if closed else "perforate", pts, closed, f"p{i}"))
    return out


def _brute_bound(contours: list[Contour], start: np.ndarray) -> float:
    """The same two bounds from every pair of entry points (no triangulation)."""
    groups = [start[None]] + [c.points if c.closed else c.points[[0, -1]] for c in contours]
    n = len(groups)
    d = np.array([[cdist(a, b).min() if i != j else 0.0 for j, b in enumerate(groups)]
                  for i, a in enumerate(groups)])
    near = sum(float(np.delete(d[i], i).min()) for i in range(1, n))
    i, j = np.triu_indices(n, 1)
    tree = float(minimum_spanning_tree(coo_matrix((np.maximum(d[i, j], 1e-300), (i, j)), shape=(n, n))).sum())
    return max(near, tree)


@settings(max_examples=60, deadline=None)
@given(seed=st.integers(0, 10_000), n=st.integers(1, 14), grid=st.booleans())
def test_the_bound_is_the_brute_force_bound(seed, n, grid):
    """The Delaunay edges hold every shortest link between groups: the bound equals the one
    from all pairs, with repeated and collinear points too (mutation: the edges of
    points Qhull leaves out dropped, or one triangle side, makes it larger)."""
    cs = _contours(seed, n, grid)
    start = np.array([5.0, 5.0])
    assert abs(travel_lower_bound(cs, start) - _brute_bound(cs, start)) < 1e-6


def test_the_bound_is_below_every_order():
    """No order of a few open paths, each cut either way, travels less than the bound, and
    the bound is not a trivial one."""
    rng = np.random.default_rng(5)
    ends = [np.vstack([p, p + rng.uniform(-20, 20, 2)]) for p in rng.uniform(0, 100, (6, 2))]
    lb = travel_lower_bound([Contour("perforate", e, False, f"p{i}") for i, e in enumerate(ends)])
    best = np.inf
    for order in permutations(range(len(ends))):
        for flips in product((0, 1), repeat=len(ends)):
            at, total = np.zeros(2), 0.0
            for i, f in zip(order, flips):
                a, b = ends[i][f], ends[i][1 - f]
                total += float(np.linalg.norm(a - at))
                at = b
            best = min(best, total)
    assert 0 < lb <= best + 1e-9
    assert lb > 0.5 * best


def _reversal_gain(route: list[Contour], start: np.ndarray) -> float:
    """The most any one reversal of a stretch of ``route`` would shorten it (brute force)."""
    base = travel_length(route, start)
    best = 0.0
    for i in range(len(route)):
        for j in range(i + 1, len(route)):
            mid = [Contour(c.kind, c.points[::-1].copy(), c.closed, c.part) if not c.closed else c
                   for c in route[i:j + 1][::-1]]
            best = max(best, base - travel_length(route[:i] + mid + route[j + 1:], start))
    return best


def _move_gain(route: list[Contour], start: np.ndarray) -> float:
    """The most moving one run of 1-3 contours elsewhere, either way round, would shorten
    ``route`` (brute force)."""
    base = travel_length(route, start)
    best = 0.0
    for i in range(len(route)):
        for length in (1, 2, 3):
            run, rest = route[i:i + length], route[:i] + route[i + length:]
            if len(run) < length:
                break
            back = [Contour(c.kind, c.points[::-1].copy(), c.closed, c.part) for c in run[::-1]]
            for q in range(len(rest) + 1):
                for r in (run, back):
                    best = max(best, base - travel_length(rest[:q] + r + rest[q:], start))
    return best


@settings(max_examples=40, deadline=None)
@given(seed=st.integers(0, 10_000), n=st.integers(3, 16))
def test_the_route_is_shorter_and_no_reversal_or_move_shortens_it(seed, n):
    """The improved route is never longer, and once it stops no reversal of a stretch and no
    move of a run of 1-3 contours would shorten it further (mutations: the links at a
    reversed stretch's ends left stale; a run moved after its slot's contour, not before)."""
    rng = np.random.default_rng(seed)
    route = [Contour("perforate", rng.uniform(0, 100, (2, 2)), False, f"p{i}") for i in range(n)]
    start = np.zeros(2)
    out = improved_route(list(route), start, max_rounds=10_000)
    # open contours only: re-entering closed ones would move them off the 2-opt's own points
    assert sorted(c.part for c in out) == sorted(c.part for c in route)
    assert travel_length(out, start) <= travel_length(route, start) + 1e-9
    assert _reversal_gain(out, start) < 1e-5
    assert _move_gain(out, start) < 1e-5
