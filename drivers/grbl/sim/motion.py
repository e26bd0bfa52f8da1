"""Motion of the simulated GRBL: planner blocks, their trapezoid timing with GRBL's
look-ahead (junction speeds from the junction deviation; the last queued block must stop),
and a feed hold shedding speed along the planned path.

As GRBL's planner does (planner.c, ``limit_value_by_axis_maximum``), a block's rate and
acceleration are the largest along its direction that keep every axis within its own
$110/$111 and $120/$121, and a junction's acceleration is limited along the change of
direction; rapids and cuts join at junction speed like any two blocks, since in laser mode
with M4 (the power dynamic) GRBL does not stop between G0 and G1."""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass, field

from sfs_base.tol import FLOOR, ZERO

__all__ = ["Block", "Segment", "axis_limited", "block_time", "decelerate", "planned_block"]


@dataclass
class Segment:
    """One planner block to queue: a straight move (or a dwell of ``dwell`` s)."""

    end: tuple[float, float]
    feed: float  # mm/min
    rapid: bool
    power: float
    jog: bool = False
    dwell: float = 0.0


@dataclass
class Block:
    """One planner block: a straight move start → end (mm) or a dwell of ``dwell`` s."""

    start: tuple[float, float]
    end: tuple[float, float]
    feed: float  # mm/min
    rapid: bool
    power: float
    line: int
    jog: bool = False
    dwell: float = 0.0
    accel: float = 0.0  # mm/s², along the block (axis_limited): set when it is planned
    duration: float = 0.0
    elapsed: float = 0.0
    length: float = field(init=False)  # mm, once: the look-ahead reads it up to a planner's length of times

    def __post_init__(self) -> None:
        self.length = math.dist(self.start, self.end)


def decelerate(planner: deque[Block], speed: float, accel: float, budget: float
               ) -> tuple[float, float, tuple[float, float] | None]:
    """Advance a hold by up to ``budget`` s: the head, at ``speed`` mm/s, slows at ``accel``
    along the planned blocks (``planner`` is updated in place).

    returns : (speed left, seconds used, end of the last block passed or None)
    """
    t = min(budget, speed / accel)
    dist = speed * t - 0.5 * accel * t * t
    speed = max(0.0, speed - accel * t)
    passed = None
    while dist > 0 and planner:
        b = planner[0]
        L = math.dist(b.start, b.end)
        if b.dwell or L <= dist:
            dist -= L
            planner.popleft()
            passed = b.end
            continue
        f = dist / L
        p = (b.start[0] + f * (b.end[0] - b.start[0]), b.start[1] + f * (b.end[1] - b.start[1]))
        planner[0] = Block(p, b.end, b.feed, b.rapid, b.power, b.line, b.jog, b.dwell, b.accel)
        dist = 0.0
    if speed <= ZERO or not planner:
        speed = 0.0
    return speed, t, passed


def axis_limited(limits: tuple[float, float], dx: float, dy: float) -> float:
    """The largest value along (dx, dy) — a rate or an acceleration — that keeps each axis
    within its own limit (X, Y); infinite for no direction."""
    n = math.hypot(dx, dy)
    out = math.inf
    if dx:
        out = limits[0] * n / abs(dx)
    if dy:
        out = min(out, limits[1] * n / abs(dy))
    return out


def planned_block(start: tuple[float, float], seg: Segment, line: int, rapid: float, rates: tuple[float, float],
                  accels: tuple[float, float]) -> Block:
    """The planner block of a move from ``start``: its rate capped by the axes' ``rates``
    ($110, $111 mm/min) along it, a rapid at ``rapid`` (mm/min, along an axis) scaled the
    same way, and its acceleration the axes' ``accels`` ($120, $121) along it."""
    dx, dy = seg.end[0] - start[0], seg.end[1] - start[1]
    top = axis_limited(rates, dx, dy)  # GRBL's rapid rate along the block
    feed = min(rapid / min(rates) * top if seg.rapid else seg.feed, top)
    return Block(start, seg.end, feed, seg.rapid, seg.power, line, seg.jog, seg.dwell, axis_limited(accels, dx, dy))


def block_time(chain: list[Block], b: Block, v_in: float, accel: tuple[float, float], jd: float, ovr: float,
               junctions: dict[tuple[int, int], tuple[Block, Block, tuple[float, float], float, float, float]]
               | None = None) -> tuple[float, float]:
    """Seconds block ``b`` (the first of ``chain``, the planner) takes when it is entered at
    ``v_in`` mm/s, with junction deviation ``jd`` and feed override ``ovr``, each block at its
    own acceleration and a junction at the axes' ``accel`` (X, Y mm/s²) along its change of
    direction; and the speed it leaves at. ``junctions`` keeps the junction speeds worked out
    (each pair of blocks is looked ahead over up to a planner's length of times), keyed by
    the blocks' ids and holding the blocks, so an id is never reused while it is kept."""
    L = b.length
    v = b.feed / 60.0 * ovr
    a = b.accel

    def junction(p: Block, q: Block) -> float:
        if p.dwell or q.dwell:
            return 0.0
        L1, L2 = p.length, q.length
        if L1 <= 0 or L2 <= 0:
            return 0.0
        ux, uy = (p.end[0] - p.start[0]) / L1, (p.end[1] - p.start[1]) / L1
        wx, wy = (q.end[0] - q.start[0]) / L2, (q.end[1] - q.start[1]) / L2
        cos_t = -(ux * wx + uy * wy)
        vmax = min(p.feed, q.feed) / 60.0 * ovr
        if cos_t < -1 + FLOOR:  # straight on
            return vmax
        if cos_t > 1 - FLOOR:  # straight back
            return 0.0
        sin_half = math.sqrt(max(0.0, 0.5 * (1 - cos_t)))
        a_j = axis_limited(accel, wx - ux, wy - uy)
        return min(vmax, math.sqrt(a_j * jd * sin_half / (1 - sin_half)))

    def cached(p: Block, q: Block) -> float:
        if junctions is None:
            return junction(p, q)
        key = (id(p), id(q))
        hit = junctions.get(key)
        if hit is not None and hit[0] is p and hit[1] is q and hit[2] == accel and hit[3] == jd and hit[4] == ovr:
            return hit[5]
        v = junction(p, q)
        if len(junctions) > 256:  # a planner holds 15 pairs: what is gone is dropped now and then
            junctions.clear()
        junctions[key] = (p, q, accel, jd, ovr, v)
        return v

    exit_max = 0.0
    for k in range(len(chain) - 1, 0, -1):  # full look-ahead over the queued blocks
        exit_max = min(cached(chain[k - 1], chain[k]),
                       math.sqrt(exit_max * exit_max + 2 * chain[k].accel * chain[k].length))
    v_out = exit_max if len(chain) > 1 else 0.0
    v_out = min(v_out, math.sqrt(v_in ** 2 + 2 * a * L))
    v_in = min(v_in, math.sqrt(v_out ** 2 + 2 * a * L))
    acc_d = (v * v - v_in * v_in) / (2 * a)
    dec_d = (v * v - v_out * v_out) / (2 * a)
    if acc_d + dec_d <= L:
        t = (v - v_in) / a + (v - v_out) / a + (L - acc_d - dec_d) / v
    else:
        vp = math.sqrt(max((2 * a * L + v_in ** 2 + v_out ** 2) / 2, 0.0))
        t = (vp - v_in) / a + (vp - v_out) / a
    return t, v_out
