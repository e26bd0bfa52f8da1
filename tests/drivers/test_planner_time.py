"""GRBL's planner, as the simulator times blocks and the estimate times a program: a
block's rate and acceleration are the largest along it that keep each axis within its own
limits (planner.c: limit_value_by_axis_maximum), a junction's acceleration is limited
along the change of direction, and in laser mode with M4 rapids join cuts at junction
speed (no stop between G0 and G1). The vectorised estimate and the simulator's block by
block look-ahead must agree on any program."""

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from cam.gcode import motion_time
from drivers.gcode_lines import Move
from drivers.grbl.sim.motion import Block, Segment, block_time, planned_block

A, RAPID, JD = 500.0, 6000.0, 0.01  # mm/s², mm/min, mm ($120 = $121, $110 = $111, $11)


def _blocks(moves: list[Move]) -> list[Block]:
    """The planner blocks the simulator makes of ``moves`` (its own planned_block)."""
    return [planned_block(m.start, Segment(m.end, m.feed, m.rapid, m.power), 0, RAPID, (RAPID, RAPID), (A, A))
            for m in moves]


def _sim_time(moves: list[Move]) -> float:
    """Every block queued at once (the planner holds them all), timed as the simulator does."""
    chain, v, total = _blocks(moves), 0.0, 0.0
    for i in range(len(chain)):
        t, v = block_time(chain[i:], chain[i], v, (A, A), JD, 1.0)
        total += t
    return total


def test_a_diagonal_goes_faster_by_the_axes_reach():
    """A 100 mm rapid at 45°: each axis runs at its own 6000 mm/min and 500 mm/s², so the
    path goes √2 faster and accelerates √2 harder: L / (√2 v) + v / a, not L / v + v / a.
    Mutation: path-limited rates give the slower time, which this tells apart."""
    L, v = 100.0, RAPID / 60.0
    d = L / math.sqrt(2)
    diagonal = [Move((0.0, 0.0), (d, d), True, RAPID, 0.0)]
    along_x = [Move((0.0, 0.0), (L, 0.0), True, RAPID, 0.0)]
    fast = L / (math.sqrt(2) * v) + v / A
    assert motion_time(diagonal, A, RAPID, JD) == pytest.approx(fast, rel=1e-9)
    assert _sim_time(diagonal) == pytest.approx(fast, rel=1e-9)
    assert motion_time(along_x, A, RAPID, JD) == pytest.approx(L / v + v / A, rel=1e-9)
    assert abs(fast - (L / v + v / A)) > 0.1


def test_a_rapid_runs_on_into_a_cut_without_stopping():
    """G0 X50 then G1 X100 at the same speed, in line: one 100 mm move's time (M4 plans
    through the change). Mutation: a stop between them adds v / a."""
    v = RAPID / 60.0
    moves = [Move((0.0, 0.0), (50.0, 0.0), True, RAPID, 0.0), Move((50.0, 0.0), (100.0, 0.0), False, RAPID, 800.0)]
    one = 100.0 / v + v / A
    assert motion_time(moves, A, RAPID, JD) == pytest.approx(one, rel=1e-9)
    assert _sim_time(moves) == pytest.approx(one, rel=1e-9)


@settings(max_examples=60, deadline=None)
@given(seed=st.integers(0, 10_000), n=st.integers(2, 14))
def test_the_estimate_is_the_simulators_planner(seed, n):
    """Random polylines of rapids and cuts at random feeds and angles: the estimate and the
    simulator's look-ahead give the same time (to rounding)."""
    rng = np.random.default_rng(seed)
    pts = np.cumsum(rng.uniform(-30, 30, (n + 1, 2)) * rng.choice([0.0, 1.0], (n + 1, 2), p=[0.2, 0.8]), axis=0)
    moves = []
    for k in range(n):
        if np.allclose(pts[k], pts[k + 1]):
            continue
        rapid = bool(rng.random() < 0.3)
        moves.append(Move(tuple(pts[k]), tuple(pts[k + 1]), rapid, RAPID if rapid else float(rng.uniform(300, 5000)),
                          0.0 if rapid else 500.0))
    if not moves:
        return
    for a, b in zip(moves, moves[1:]):
        assert a.end == b.start
    assert motion_time(moves, A, RAPID, JD) == pytest.approx(_sim_time(moves), rel=1e-9, abs=1e-12)
