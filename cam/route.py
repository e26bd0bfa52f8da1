"""A route of contours improved in place of its order: 2-opt and Or-opt over where each
contour is entered and left (open contours may be run either way, closed ones are entered
and left at one vertex), then each closed contour re-entered at its best vertex."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
from scipy.spatial.distance import cdist

from .prepare import Contour

__all__ = ["improved_route", "exit_point", "OR_OPT_MAX"]


def exit_point(c: Contour) -> np.ndarray:
    """Where the head is when ``c`` is cut (past the start by the overcut, if any)."""
    if c.closed and c.overcut > 0:
        return c.path()[0][-1]
    return c.points[0] if c.closed else c.points[-1]


def _reversed(c: Contour) -> Contour:
    """An open contour run the other way (a closed one is entered and left at one point)."""
    if c.closed:
        return c
    off = None if c.segments_off is None else c.segments_off[::-1].copy()
    return replace(c, points=c.points[::-1].copy(), segments_off=off)


OR_OPT_MAX = 1500


def improved_route(route: list[Contour], start: np.ndarray, max_rounds: int = 8) -> list[Contour]:
    """2-opt and Or-opt on a route of contours from ``start``, its end free, until neither
    finds a gain (or ``max_rounds`` of each): reversing a stretch of the route runs its
    open contours the other way; Or-opt moves a run of one to three contours elsewhere,
    either way round."""
    n = len(route)
    if n < 3:
        return route
    E = np.array([c.points[0] for c in route])  # where each is entered
    X = np.array([exit_point(c) for c in route])  # and left
    order, flip = np.arange(n), np.zeros(n, dtype=bool)
    for _ in range(max_rounds):
        _two_opt_route(E, X, order, flip, start, max_rounds)
        # Or-opt weighs (n + 1) x n moves a step: past OR_OPT_MAX contours in one stage of
        # one part (never on the paper's parts) 2-opt alone keeps the order quick
        if n > OR_OPT_MAX or not _or_opt_route(E, X, order, flip, start):
            break
    out = [_reversed(route[o]) if f else route[o] for o, f in zip(order.tolist(), flip.tolist())]
    return _reentered(out, start)


def _two_opt_route(E: np.ndarray, X: np.ndarray, order: np.ndarray, flip: np.ndarray, start: np.ndarray,
                   max_rounds: int) -> None:
    """2-opt in place on a route's entry and exit points E, X (n, 2), its contours' order
    and flips (n,). For each first cut every second cut is weighed at once; the best gain
    is taken."""
    n = len(E)
    # link[j]: the travel from contour j to j + 1 (none after the last)
    link = np.append(np.hypot(*(X[:-1] - E[1:]).T), 0.0)
    for _ in range(max_rounds):
        improved = False
        for i in range(n - 1):
            px, py = start if i == 0 else X[i - 1]
            # reverse the stretch i..j: enter it at X[j], leave it at E[i] for E[j + 1]
            old = np.hypot(E[i, 0] - px, E[i, 1] - py) + link[i + 1:]
            new = np.hypot(X[i + 1:, 0] - px, X[i + 1:, 1] - py)
            new[:-1] += np.hypot(E[i + 2:, 0] - E[i, 0], E[i + 2:, 1] - E[i, 1])
            gain = old - new
            k = int(np.argmax(gain))
            if gain[k] > 1e-6:
                b = i + 2 + k
                E[i:b], X[i:b] = X[i:b][::-1].copy(), E[i:b][::-1].copy()
                order[i:b], flip[i:b] = order[i:b][::-1].copy(), ~flip[i:b][::-1]
                lo, hi = max(i - 1, 0), min(b, n - 1)  # the links inside the stretch and at its two ends
                link[lo:hi] = np.hypot(*(X[lo:hi] - E[lo + 1:hi + 1]).T)
                improved = True
        if not improved:
            return


def _or_opt_route(E: np.ndarray, X: np.ndarray, order: np.ndarray, flip: np.ndarray, start: np.ndarray) -> bool:
    """Or-opt in place (see :func:`_two_opt_route`): every run of 1-3 contours is weighed
    at every other place in the route, both ways round, all at once from four distance
    matrices; the best gain is taken until none is left. Whether anything moved."""
    n = len(E)
    moved = False
    for _ in range(4 * n):
        A = np.vstack([start[None], X])  # slot q puts a run after A[q] and before E[q] (none after the last)
        link = np.append(np.hypot(*(A[:n] - E).T), 0.0)  # (n + 1,): the link a slot breaks
        dAE, dAX = cdist(A, E), cdist(A, X)  # (n + 1, n)
        dEX = np.vstack([cdist(E, X), np.zeros((1, n))])  # to the next entry; nothing after the last
        dEE = np.vstack([cdist(E, E), np.zeros((1, n))])
        best, move = 1e-6, None
        for length in (1, 2, 3):
            if length >= n:
                break
            i = np.arange(n - length + 1)
            j = i + length  # each run is i..j-1
            nxt = np.minimum(j, n - 1)
            tail = np.where(j < n, dEX[nxt, j - 1] - dAE[i, nxt], 0.0)  # the link the run leaves behind
            saved = dAE[i, i] + tail  # A[i] is the contour before the run (or the start)
            fwd = dAE[:, i] + dEX[:, j - 1] - link[:, None]  # (n + 1, runs)
            rev = dAX[:, j - 1] + dEE[:, i] - link[:, None]
            q = np.arange(n + 1)[:, None]
            own = (q >= i) & (q <= j)  # its own place and the links it leaves (2-opt reverses it there)
            fwd[own] = rev[own] = np.inf
            for back, cost in ((False, fwd), (True, rev)):
                g = saved[None, :] - cost
                k = int(np.argmax(g))
                if g.flat[k] > best:
                    best, move = float(g.flat[k]), (int(i[k % len(i)]), length, k // len(i), back)
            # or reversed where it is (a single open contour too, which 2-opt never flips)
            g = dAE[i, i] - dAX[i, j - 1] + np.where(j < n, dEX[nxt, j - 1] - dEE[nxt, i], 0.0)
            k = int(np.argmax(g))
            if g[k] > best:
                best, move = float(g[k]), (int(i[k]), length, -1, True)
        if move is None:
            return moved
        i0, length, q0, back = move
        j0 = i0 + length
        run = np.arange(j0 - 1, i0 - 1, -1) if back else np.arange(i0, j0)
        if q0 < 0:
            at = np.r_[0:i0, run, j0:n]
        elif q0 > j0:
            at = np.r_[0:i0, j0:q0, run, q0:n]
        else:
            at = np.r_[0:q0, run, q0:i0, j0:n]
        in_run = np.isin(at, run)
        e, x = (X[run], E[run]) if back else (E[run], X[run])
        E[:], X[:] = E[at], X[at]
        E[in_run], X[in_run] = e, x
        flip[:] = flip[at] ^ (in_run & back)
        order[:] = order[at]
        moved = True
    return moved


def _dist(a: np.ndarray, b: np.ndarray) -> float:
    return float(np.hypot(a[0] - b[0], a[1] - b[1]))


def _reentered(route: list[Contour], start: np.ndarray) -> list[Contour]:
    """Each closed contour entered (and so left) at the vertex nearest the way from the one
    before to the one after: d(previous exit, v) + d(v, next entry) least."""
    at = start
    for k, c in enumerate(route):
        if c.closed and c.lead_in is None and len(c.points) > 1:
            nxt = route[k + 1].points[0] if k + 1 < len(route) else None
            cost = np.linalg.norm(c.points - at, axis=1)
            if nxt is not None:
                cost = cost + np.linalg.norm(c.points - nxt, axis=1)
            j = int(np.argmin(cost))
            if j:
                off = None if c.segments_off is None else np.roll(c.segments_off, -j)
                c = route[k] = replace(c, points=np.roll(c.points, -j, axis=0), segments_off=off)
        at = exit_point(c)
    return route
