"""One strip packed by sparrow (``spyrrow``), on a time budget or, for reproducible runs,
an evaluation budget with a virtual clock (the same layout on any machine)."""

from __future__ import annotations

import os
import re
import time
from contextvars import ContextVar, Token
from dataclasses import dataclass

import spyrrow
from shapely.geometry import Polygon

from sfs_base.errors import InputError

from .placement import Placement

__all__ = ["Clock", "use_clock", "now", "solve", "solve_from", "edge_slack", "separation", "sparrow_config", "wall_seconds",
           "evaluations", "WORKERS", "EVALUATIONS_PER_SECOND", "ITEMS_AT_HALF_RATE"]

#: sparrow's collision-detection threads: the machine's cores, up to four
WORKERS = max(1, min(4, os.cpu_count() or 1))
#: a second of budget in a reproducible run: sparrow evaluations, as one thread of the
#: reference machine (2 cores, this project's CI) does them: EVALUATIONS_PER_SECOND for a
#: handful of parts, falling as 1 / (1 + n / ITEMS_AT_HALF_RATE) with n parts (an evaluation
#: weighs a move against more neighbours). Measured on 10-150 random stars, Ls and Us
#: (benchmarks/nest.py (d)): 170-270 k/s up to 40 parts, 130-160 k at 80, 110-125 k at 150
EVALUATIONS_PER_SECOND = 300_000
ITEMS_AT_HALF_RATE = 90


def evaluations(seconds: float, n_items: int) -> int:
    """The sparrow evaluations a reproducible run spends for ``seconds`` of budget on
    ``n_items`` parts."""
    return max(1000, int(EVALUATIONS_PER_SECOND * seconds / (1.0 + n_items / ITEMS_AT_HALF_RATE)))


def edge_slack(gap: float) -> float:
    """How much smaller than a strip across a part must be to fit it (mm): the hair more than
    ``gap`` that sparrow is asked to keep, on both sides, and 0.1 mm for sparrow's rounding
    and the play of the comb that marks sheets off in a strip (:mod:`cam.sheet_rooms`)."""
    return 2 * (0.01 * gap + 0.02) + 0.1 if gap > 0 else 0.1


@dataclass
class Clock:
    """Wall-clock time, or for reproducible runs a virtual clock that advances by exactly the
    budget each sparrow call is given (the call then stops at an evaluation count, not a time)."""

    reproducible: bool = False
    virtual: float = 0.0

    def now(self) -> float:
        return self.virtual if self.reproducible else time.monotonic()


_CLOCK: ContextVar[Clock] = ContextVar("nesting_clock", default=Clock())


def now() -> float:
    """The nesting clock's time (virtual in a reproducible run)."""
    return _CLOCK.get().now()


def wall_seconds(seconds: float) -> float | None:
    """How long a solve given ``seconds`` of budget should take on the wall clock (sparrow
    takes its limit to the whole second); None on a reproducible clock, which counts
    evaluations instead."""
    return None if _CLOCK.get().reproducible else float(max(1, int(seconds + 0.5)))


def use_clock(clock: Clock) -> Token[Clock]:
    """Make ``clock`` the nesting clock of this context; ``token.var.reset(token)`` undoes it."""
    return _CLOCK.set(clock)


def separation(gap: float) -> float | None:
    """The separation sparrow is asked for to keep ``gap`` (None: none): a hair more, since
    sparrow measures it on slightly simplified shapes."""
    return gap * 1.01 + 0.02 if gap > 0 else None


def sparrow_config(seconds: float, seed: int, sep: float | None, n_items: int) -> "spyrrow.StripPackingConfig":
    """sparrow's settings for a ``seconds`` budget on the nesting clock, which it advances,
    to pack ``n_items`` parts."""
    clock = _CLOCK.get()
    if clock.reproducible:  # a count of evaluations on one thread: the same layout on any machine
        clock.virtual += seconds
        return spyrrow.StripPackingConfig(early_termination=True, total_computation_time=3600,
                                          max_evaluations=evaluations(seconds, n_items),
                                          min_items_separation=sep, seed=seed, num_workers=1)
    # whole seconds, the nearest: sparrow takes its limit to the second
    return spyrrow.StripPackingConfig(early_termination=True, total_computation_time=max(1, int(seconds + 0.5)),
                                      min_items_separation=sep, seed=seed, num_workers=WORKERS)


def solve(ids: list[str], shapes: dict[str, Polygon], height: float, gap: float, rotations: list[float] | None,
           seconds: float, seed: int) -> tuple[float, list[Placement]]:
    width, placed, _ = solve_from(ids, shapes, height, gap, rotations, seconds, seed)
    return width, placed


def solve_from(ids: list[str], shapes: dict[str, Polygon], height: float, gap: float, rotations: list[float] | None,
                seconds: float, seed: int, start: "spyrrow.StripPackingSolution | None" = None
                ) -> tuple[float, list[Placement], "spyrrow.StripPackingSolution"]:
    """sparrow on ``ids`` in a strip of ``height``; ``start``, a solution of the same items,
    warm-starts it (the strip then only shrinks from there). Returns the strip's length and
    the placements in the strip's frame, both up to its edges: sparrow keeps items its
    separation away from the strip's edges too, so it is given a strip that much larger all
    round and the layout is moved back (a sheet's margin is then what the user asked for).
    A part fits when it is :func:`edge_slack` smaller than the strip across."""
    items = [spyrrow.Item(i, list(shapes[i].exterior.coords)[:-1], demand=1, allowed_orientations=rotations)
             for i in ids]
    edge = max(gap, 0.0)  # the least real distance sparrow leaves to the strip's edges
    inst = spyrrow.StripPackingInstance("sheet", float(height) + 2 * edge, items)
    cfg = sparrow_config(seconds, seed, separation(gap), len(items))
    try:
        sol = inst.solve(cfg, initial_solution=start) if start is not None else inst.solve(cfg)
    except RuntimeError as exc:  # sparrow's own words for a part it cannot place at all
        m = re.search(r"item (\d+)", str(exc))
        who = f"part {ids[int(m.group(1))]}" if m and int(m.group(1)) < len(ids) else "a part"
        raise InputError(f"{who} cannot be placed on a {height:g} mm wide strip of the sheet ({exc}): split the "
                         "parts smaller (--parts) or take a larger sheet") from None
    placed = [Placement(p.id, float(p.rotation), (float(p.translation[0]) - edge, float(p.translation[1]) - edge))
              for p in sol.placed_items]
    return max(0.0, float(sol.width) - 2 * edge), placed, sol
