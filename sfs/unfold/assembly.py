"""The assembly plan, read from the written parts: who joins whom, in what order, with what.

Within a pattern the parts are added one at a time, starting from the part with the most
seams; each next part is the one sharing the most seams with what is already built (ties
by id), and every seam between it and the built parts is bolted in that step. So each
seam is bolted exactly once, in the step its second part arrives, while that part still
hangs free on all its other edges: the flange pairs of the step are reached from the new
part's open side. Then the patterns are joined the same way, pattern by pattern.

The bill of materials counts the bolts of the seams (each bolt one nut and two washers)
and sizes the bolt for the grip of two sheets, two washers and the nut.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

from sfs_base.record import Record
from sfs_base.tol import EDGE_MM

__all__ = ["AssemblyStep", "PatternAssembly", "UnboltedSeam", "Bill", "Assembly", "assembly_plan", "bolt_length"]

#: ISO 4762 / ISO 7045 stock lengths of M3 screws, mm
SCREW_LENGTHS = (4, 5, 6, 8, 10, 12, 16, 20, 25, 30)


@dataclass(frozen=True)
class AssemblyStep(Record):
    """Add ``part`` (or a whole pattern): bolt ``seams`` (their ids) to ``joins``. Before,
    fold the part and bolt what closes within it: its tucks (``tuck_bolts``) and the seams
    whose two sides are both on it (``closes``, with ``closing_bolts``)."""

    part: str
    joins: list[str]
    seams: list[str]
    bolts: int
    tuck_bolts: int = 0
    closes: list[str] = field(default_factory=list)
    closing_bolts: int = 0


@dataclass(frozen=True)
class PatternAssembly(Record):
    """A pattern's parts in building order; ``bolts``: all that close it, those of the tucks
    folded within a part included."""

    pattern: int
    parts: list[str]
    bolts: int
    steps: list[AssemblyStep]


@dataclass(frozen=True)
class UnboltedSeam(Record):
    """A seam no bolt closes (too short for one, or its flange would lie on other steel):
    its id, the two parts it joins and the surface edge (u, v) it runs along."""

    seam: str
    parts: list[str]
    edge: list[int]


@dataclass(frozen=True)
class Bill(Record):
    """What a shop orders: parts, and per bolt one nut and two washers."""

    parts: int
    fastener: str
    bolt_length_mm: int
    bolts: int
    nuts: int
    washers: int
    unbolted_seams: int  # seams nothing joins: the edges just meet
    unbolted: list[UnboltedSeam] = field(default_factory=list)  # which, by id
    tab_seams: list[str] = field(default_factory=list)  # seams closed by a tab lapped onto a face


@dataclass(frozen=True)
class Assembly(Record):
    patterns: list[PatternAssembly]
    joining: list[AssemblyStep]  # the patterns joined, "pattern K" as the part
    bill: Bill


def bolt_length(thickness: float, washer_thickness: float = 0.5, nut_height: float = 2.4,
                protrusion: float = 1.0) -> int:
    """The shortest stock screw through two sheets, two washers and a nut, with ``protrusion``
    of thread left over (ISO 7089 washer 0.5 mm, ISO 4032 M3 nut 2.4 mm)."""
    need = 2 * thickness + 2 * washer_thickness + nut_height + protrusion
    return next((L for L in SCREW_LENGTHS if L >= need - EDGE_MM), SCREW_LENGTHS[-1])


def _order(members: list[str], seams: dict[frozenset[str], list[tuple[str, int]]]
           ) -> list[tuple[str, list[str], list[tuple[str, int]]]]:
    """(member, the placed ones it joins, its seams to them) in building order."""
    def links(a: str, placed: set[str]) -> list[str]:
        return [b for b in placed if frozenset((a, b)) in seams]

    def count(a: str, others: set[str]) -> int:
        return sum(len(seams[frozenset((a, b))]) for b in links(a, others))

    left = set(members)
    start = max(sorted(members), key=lambda a: count(a, left - {a}))
    placed = {start}
    out: list[tuple[str, list[str], list[tuple[str, int]]]] = [(start, [], [])]
    left.discard(start)
    while left:
        touching = [a for a in sorted(left) if links(a, placed)]
        nxt = max(touching, key=lambda a: count(a, placed)) if touching else sorted(left)[0]
        joins = sorted(links(nxt, placed))
        out.append((nxt, joins, sorted({s for b in joins for s in seams[frozenset((nxt, b))]})))
        placed.add(nxt)
        left.discard(nxt)
    return out


def _within(part: dict[str, Any]) -> tuple[int, list[str], int]:
    """(bolts through the part's own tucks, its seams with itself, their bolts): a tuck's
    pair of holes is one bolt; a seam with itself lists its bolts on each side."""
    own = [sm for sm in part.get("seams", []) if sm["with"] == part["id"]]
    closing = sum(int(sm["bolts"]) for sm in own) // 2 if own else 0
    others = sum(int(sm["bolts"]) for sm in part.get("seams", []) if sm["with"] != part["id"])
    tucks = (len(part.get("screws", [])) - others - 2 * closing) // 2
    return max(tucks, 0), sorted({sm["id"] for sm in own}), closing


def assembly_plan(parts: list[dict[str, Any]], thickness: float = 0.5, fastener: str = "M3") -> Assembly:
    """The plan for the part records of ``parts.json`` (see module docstring)."""
    pattern_of = {p["id"]: int(p.get("pattern", 1)) for p in parts}
    seams: dict[frozenset[str], set[tuple[str, int]]] = {}
    for p in parts:
        for sm in p.get("seams", []):
            if sm["with"] != p["id"]:  # a slit inside one part closes as the part is folded
                seams.setdefault(frozenset((p["id"], sm["with"])), set()).add((sm["id"], int(sm["bolts"])))
    frozen = {k: sorted(v) for k, v in seams.items()}
    inside = {k: v for k, v in frozen.items() if len({pattern_of[x] for x in k}) == 1}
    holes = {p["id"]: len(p.get("screws", [])) for p in parts}
    across = {p["id"]: sum(int(sm["bolts"]) for sm in p.get("seams", []) if pattern_of.get(sm["with"]) != pattern_of[p["id"]])
              for p in parts}
    patterns = []
    for k in sorted(set(pattern_of.values())):
        members = [pid for pid, q in pattern_of.items() if q == k]
        by_id = {p["id"]: p for p in parts}
        steps = [AssemblyStep(a, joins, [s for s, _ in ss], sum(b for _, b in ss), *_within(by_id[a]))
                 for a, joins, ss in _order(members, inside)]
        patterns.append(PatternAssembly(k, members, sum(holes[m] - across[m] for m in members) // 2, steps))
    # patterns as members: the seams between their parts
    between: dict[frozenset[str], list[tuple[str, int]]] = {}
    for key, v in frozen.items():
        a, b = sorted(key)
        if pattern_of[a] != pattern_of[b]:
            between.setdefault(frozenset((f"pattern {pattern_of[a]}", f"pattern {pattern_of[b]}")), []).extend(v)
    names = [f"pattern {k}" for k in sorted(set(pattern_of.values()))]
    joining = [AssemblyStep(a, joins, [s for s, _ in ss], sum(b for _, b in ss))
               for a, joins, ss in _order(names, {k: sorted(set(v)) for k, v in between.items()})]
    bolts = sum(holes.values()) // 2  # every hole meets one other
    loose: dict[str, UnboltedSeam] = {}
    for p in parts:
        for sm in p.get("seams", []):
            if int(sm["bolts"]) == 0 and sm["with"] != p["id"] and sm["id"] not in loose:
                loose[sm["id"]] = UnboltedSeam(sm["id"], sorted((p["id"], sm["with"])), [int(x) for x in sm["edge"]])
    unbolted = sorted(loose.values(), key=lambda u: (len(u.seam), u.seam))
    tabs = sorted({sm["id"] for p in parts for sm in p.get("seams", []) if sm.get("join") == "tab"},
                  key=lambda t: (len(t), t))
    bill = Bill(parts=len(parts), fastener=fastener, bolt_length_mm=bolt_length(thickness), bolts=bolts, nuts=bolts,
                washers=2 * bolts, unbolted_seams=len(unbolted), unbolted=unbolted, tab_seams=tabs)
    return Assembly(patterns, joining, bill)
