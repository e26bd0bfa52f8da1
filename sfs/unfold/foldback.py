"""Folding the written parts back, from ``parts.json`` alone (format 2).

Each part is placed by one rigid motion — its first face onto its surface face — and every
other region is reached along the part's creases by rotating about the crease line by the
written angle: the 3D faces are never copied in. Then every face corner is measured
against its surface vertex, every crease that closes a loop against the pose it should
reproduce, and every bolted hole pair (the two halves of a tuck, the two flanges of a seam,
in one part or across two) for coincidence.

The flaps are folded twice: into the planes the file prescribes, and into the plane halfway
between their two faces, where a folder guessing by eye would put them; collisions are
counted in both.
"""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from shapely import STRtree, points
from shapely.geometry import Polygon

from sfs_base.errors import InputError
from sfs_base.record import Record
from sfs_base.tol import FLOOR

from .clearances import TightPair, tight_pairs
from .collisions import Collision, collisions
from .creases import Pose, cross3, face_pose, rotation_about

__all__ = ["FoldBackReport", "fold_back", "folded_regions", "folded_polygons", "TOLERANCE_MM"]

#: what the folded parts may deviate from the surface, at most
TOLERANCE_MM = 0.1


@dataclass(frozen=True)
class FoldBackReport(Record):
    """Distances in mm after folding the written parts: face corners from their surface
    vertices, loop-closing creases from the pose they should give, bolted hole pairs apart."""

    parts: int
    faces: int
    creases: int
    max_vertex_deviation_mm: float
    mean_vertex_deviation_mm: float
    max_loop_gap_mm: float
    hole_pairs: int
    max_hole_pair_gap_mm: float
    split_tucks: int  # tucks cut by a seam between two parts of one pattern
    max_placement_gap_mm: float  # their two halves apart along the cut, in the pattern's frame
    worst_part: str
    flaps: int = 0  # folded tucks and seam flange pairs tested for collisions
    collisions: list[Collision] = field(default_factory=list)  # the first 100, deepest first
    collision_count: int = 0
    clearance_mm: float = 0.0
    unpaired_holes: int = 0  # holes whose seam's other side has no hole to meet them
    #: the same flaps each folded halfway between its two faces instead (the first 100)
    halfway_collisions: list[Collision] = field(default_factory=list)
    #: pieces sharing no vertex closer than their steel needs (doubled tucks and flange
    #: pairs: a sheet each side of the middle plane; :mod:`.clearances`), the first 100
    tight_pairs: list[TightPair] = field(default_factory=list)
    tight_pair_count: int = 0
    halfway_collision_count: int = 0

    @property
    def worst_mm(self) -> float:
        """The largest distance measured; infinite while a hole has no partner to meet."""
        if self.unpaired_holes:
            return float("inf")
        return max(self.max_vertex_deviation_mm, self.max_loop_gap_mm, self.max_hole_pair_gap_mm,
                   self.max_placement_gap_mm)


def _compose(a: Pose, p0: np.ndarray, p1: np.ndarray, angle_deg: float) -> Pose:
    """a ∘ (rotation about the flat line p0 → p1)."""
    P0 = np.array([p0[0], p0[1], 0.0])
    axis = np.array([p1[0] - p0[0], p1[1] - p0[1], 0.0])
    axis /= np.linalg.norm(axis)
    Rl = rotation_about(axis, np.radians(angle_deg))
    return a[0] @ Rl, a[0] @ (P0 - Rl @ P0) + a[1]


def _apply(pose: Pose, pts: np.ndarray) -> np.ndarray:
    """Flat points (k, 2) of the sheet's plane z = 0 moved by ``pose``: (k, 3)."""
    return pts @ pose[0][:, :2].T + pose[1]


def folded_regions(part: dict[str, Any], vertices: np.ndarray, source: str = "parts.json"
                   ) -> tuple[dict[str, Pose], float]:
    """Poses of every region of one part record, and the largest gap at creases that close
    a loop. Raises :class:`InputError` for a part without fold data or a region no crease
    reaches."""
    pid = part.get("id", "?")
    regions = {r["id"]: r for r in part.get("regions", [])}
    faces = [r for r in part.get("regions", []) if r["kind"] == "face"]
    creases = [f for f in part.get("folds", []) if f.get("between") and all(f["between"])]
    if not faces:
        raise InputError("has no fold data (parts.json format 2 is needed)", source=source, obj=f"part {pid}")
    root = faces[0]
    poses: dict[str, Pose] = {root["id"]: face_pose(np.asarray(root["polygon"], float),
                                                    vertices[np.asarray(root["vertices"], int)])}
    nbrs: dict[str, list[tuple[int, bool]]] = {}
    for k, c in enumerate(creases):
        a, b = c["between"]
        nbrs.setdefault(a, []).append((k, True))
        nbrs.setdefault(b, []).append((k, False))
    used: set[int] = set()
    q = deque([root["id"]])
    while q:
        rid = q.popleft()
        for k, forward in nbrs.get(rid, []):
            c = creases[k]
            other = c["between"][1] if forward else c["between"][0]
            if other in poses:
                continue
            p0, p1 = (np.asarray(x, float) for x in c["points"][:2])
            poses[other] = _compose(poses[rid], p0, p1, c["angle"] if forward else -c["angle"])
            used.add(k)
            q.append(other)
    lost = sorted(set(regions) - set(poses))
    if lost:
        raise InputError(f"regions {lost[:5]} are not reached by any crease", source=source, obj=f"part {pid}")
    gap = 0.0
    for k, c in enumerate(creases):
        if k in used:
            continue
        a, b = c["between"]
        p0, p1 = (np.asarray(x, float) for x in c["points"][:2])
        want = _compose(poses[a], p0, p1, c["angle"])
        pts = np.asarray(regions[b]["polygon"], float)
        gap = max(gap, float(np.linalg.norm(_apply(want, pts) - _apply(poses[b], pts), axis=1).max()))
    return poses, gap


def folded_polygons(parts: list[dict[str, Any]], vertices: np.ndarray) -> dict[str, list[tuple[str, np.ndarray]]]:
    """Part id → (region kind, polygon (k, 3)) of every region, folded (for pictures)."""
    out: dict[str, list[tuple[str, np.ndarray]]] = {}
    for part in parts:
        poses, _ = folded_regions(part, vertices)
        out[part["id"]] = [(r["kind"], _apply(poses[r["id"]], np.asarray(r["polygon"], float)))
                           for r in part["regions"]]
    return out


def _halfway(flaps3: dict[str, tuple[np.ndarray, tuple[int, int]]],
             faces3: dict[str, tuple[np.ndarray, tuple[int, ...]]], vertices: np.ndarray
             ) -> dict[str, tuple[np.ndarray, tuple[int, int]]]:
    """Every folded flap (k, 3) swung about its edge into the plane halfway through the
    wedge behind its two surface faces (against their normals: where the writer folds every
    flap). The wedge is found from the faces, not from the flap: a flap written flat against
    the back of a face lies on the wedge's edge, where the sign of a 1e-9 rad angle would
    otherwise pick the wedge in front."""
    sides: dict[tuple[int, int], list[tuple[np.ndarray, np.ndarray]]] = {}  # edge → (centroid, normal) per face
    for _, vs in faces3.values():
        ring = np.asarray(vs, int)
        pts = vertices[ring]
        n = np.cross(pts - pts.mean(axis=0), np.roll(pts, -1, axis=0) - pts.mean(axis=0)).sum(axis=0)  # Newell
        for a, b in zip(ring.tolist(), np.roll(ring, -1).tolist()):
            sides.setdefault((min(a, b), max(a, b)), []).append((pts.mean(axis=0), n / np.linalg.norm(n)))
    out = dict(flaps3)
    for key, (P, (u, v)) in flaps3.items():
        if key.startswith("b"):
            continue  # a tab lies against the face across its seam: nothing to guess
        two = sides.get((min(u, v), max(u, v)), [])
        if len(two) != 2:
            continue  # an edge of one face: no wedge
        X = vertices[u]
        e = vertices[v] - X
        e /= np.linalg.norm(e)
        tf, tg, dw = (_across(e, x - X) for x in (two[0][0], two[1][0], P.mean(axis=0)))
        span = _angle_about(e, tf, tg)
        back = -(two[0][1] + two[1][1])
        back = back - np.dot(back, e) * e
        if np.linalg.norm(back) > FLOOR:
            mid = _angle_about(e, tf, back / np.linalg.norm(back))
            if not (0 < mid < span or span < mid < 0):  # the back wedge is the other way round
                span -= np.copysign(2 * np.pi, span)
        at = _angle_about(e, tf, dw)
        if span > 0 and at < -_FLAT_RAD:  # the flap's angle, counted the way the wedge runs
            at += 2 * np.pi
        elif span < 0 and at > _FLAT_RAD:
            at -= 2 * np.pi
        R = rotation_about(e, span / 2 - at)
        out[key] = (X + (P - X) @ R.T, (u, v))
    return out


#: rad: a flap this close to a face's plane lies flat against it (the writer's fraction 0 or 1)
_FLAT_RAD = 1e-6


def _across(e: np.ndarray, d: np.ndarray) -> np.ndarray:
    """(3,) unit part of d perpendicular to the unit edge direction e."""
    d = d - np.dot(d, e) * e
    return d / np.linalg.norm(d)


def _angle_about(e: np.ndarray, x: np.ndarray, y: np.ndarray) -> float:
    """Signed angle from x to y about the unit axis e."""
    return float(np.arctan2(np.dot(cross3(x, y), e), np.dot(x, y)))


def _seam_side(region: str) -> tuple[str, str]:
    """(seam, side) of a flap region: "t12f" → ("t12", "f"), "s7:31" → ("s7", "31")."""
    if region.startswith("t"):
        return region[:-1], region[-1]
    seam, _, face = region.partition(":")
    return seam, face


def _holes_on_flaps(part: dict[str, Any]) -> list[tuple[dict[str, Any], np.ndarray]]:
    """(flap region, hole centre (2,)) for every screw hole of a part that lies on a tuck
    half or a flange (its edge included), the first such region in the record's order."""
    flaps = [r for r in part["regions"] if r["kind"] in ("tuck", "flange", "tab")]
    H = np.asarray(part.get("screws", []), float).reshape(-1, 2)
    if not flaps or not len(H):
        return []
    tree = STRtree([Polygon(r["polygon"]) for r in flaps])
    hole, flap = tree.query(points(H), predicate="intersects")
    order = np.lexsort((flap, hole))  # per hole, the first flap in the record's order
    hole, flap = hole[order], flap[order]
    first = np.ones(len(hole), dtype=bool)
    first[1:] = hole[1:] != hole[:-1]
    return [(flaps[j], H[i]) for i, j in zip(hole[first].tolist(), flap[first].tolist())]


def _holes_on_faces(part: dict[str, Any], on_flaps: int) -> list[tuple[dict[str, Any], np.ndarray]]:
    """(face region, hole centre (2,)) for every screw hole on no flap (where a tab from
    across a seam laps onto the face); ``on_flaps``: how many holes lie on flaps."""
    H = np.asarray(part.get("screws", []), float).reshape(-1, 2)
    if len(H) == on_flaps:
        return []
    flaps = [Polygon(r["polygon"]) for r in part["regions"] if r["kind"] != "face"]
    faces = [r for r in part["regions"] if r["kind"] == "face"]
    pts = points(H)
    free = np.ones(len(H), dtype=bool)
    if flaps:
        free[np.unique(STRtree(flaps).query(pts, predicate="intersects")[0])] = False
    hole, face = STRtree([Polygon(r["polygon"]) for r in faces]).query(pts[free], predicate="intersects")
    first = np.unique(hole, return_index=True)[1]
    idx = np.flatnonzero(free)
    return [(faces[j], H[idx[i]]) for i, j in zip(hole[first].tolist(), face[first].tolist())]


def _hole_pairs(holes: dict[str, dict[str, list[np.ndarray]]]) -> tuple[int, float, int]:
    """(bolted pairs, the widest gap between partners, holes without a partner): every hole
    on one side of a seam is paired with the nearest on the other; a seam whose sides hold
    different numbers of holes, or holes on one side only, leaves bolts without partners."""
    pairs, gap, lone = 0, 0.0, 0
    for sides in holes.values():
        pts = [np.array(v) for v in sides.values()]
        if len(pts) != 2 or len(pts[0]) != len(pts[1]):
            lone += sum(len(p) for p in pts)
            continue
        d = np.linalg.norm(pts[0][:, None] - pts[1][None], axis=2)
        pairs += len(pts[0])
        gap = max(gap, float(d.min(axis=1).max()), float(d.min(axis=0).max()))
    return pairs, gap, lone


def fold_back(parts: list[dict[str, Any]], vertices: np.ndarray, source: str = "parts.json",
              thickness: float = 0.5) -> FoldBackReport:
    """Fold every part record of ``parts.json`` (format 2) onto surface ``vertices`` (n, 3);
    flaps and faces that run through each other by more than ``thickness`` are collisions."""
    flaps3: dict[str, tuple[np.ndarray, tuple[int, int]]] = {}
    faces3: dict[str, tuple[np.ndarray, tuple[int, ...]]] = {}
    devs: list[np.ndarray] = []
    worst, worst_part = -1.0, ""
    loop_gap = 0.0
    holes: dict[str, dict[str, list[np.ndarray]]] = {}  # seam → its two sides → 3D hole centres
    cuts: dict[tuple[int, str], list[np.ndarray]] = {}  # (pattern, tuck) → its valley in the pattern frame
    n_faces = n_creases = 0
    for part in parts:
        poses, gap = folded_regions(part, vertices, source)
        loop_gap = max(loop_gap, gap)
        n_creases += sum(1 for f in part.get("folds", []) if f.get("between"))
        part_worst = gap
        edge_of = {b: tuple(c["edge"]) for c in part.get("folds", []) if c.get("between")
                   for b in c["between"] if not b.startswith("f")}
        for r in part["regions"]:
            P3 = _apply(poses[r["id"]], np.asarray(r["polygon"], float))
            if r["kind"] == "face":
                faces3[r["id"]] = (P3, tuple(r["vertices"]))
            else:  # one folded flap per tuck, one per seam (its two flanges lie back to back)
                key = r["id"][:-1] if r["kind"] == "tuck" else r["id"].split(":")[0]
                flaps3.setdefault(key, (P3, edge_of.get(r["id"], (-1, -1))))
            if r["kind"] != "face":
                continue
            n_faces += 1
            d = np.linalg.norm(P3 - vertices[np.asarray(r["vertices"], int)], axis=1)
            devs.append(d)
            part_worst = max(part_worst, float(d.max()))
        shift = np.asarray(part.get("placement", {}).get("translation", (0.0, 0.0)), float)
        for r in part["regions"]:
            if r["kind"] == "tuck":  # the valley: corners 2, 3 of an f half, 0, 1 of a g half
                poly = np.asarray(r["polygon"], float)
                valley = poly[[3, 2]] if r["id"].endswith("f") else poly[[0, 1]]
                cuts.setdefault((part.get("pattern", 0), r["id"][:-1]), []).append(valley + shift)
        on_flaps = _holes_on_flaps(part)
        for r, h in on_flaps:
            # a tab's hole meets one through the face it laps onto: all such pairs by nearness
            key, side = ("laps", "tab") if r["kind"] == "tab" else _seam_side(r["id"])
            holes.setdefault(key, {}).setdefault(side, []).append(_apply(poses[r["id"]], h[None])[0])
        for r, h in _holes_on_faces(part, len(on_flaps)):
            holes.setdefault("laps", {}).setdefault("face", []).append(_apply(poses[r["id"]], h[None])[0])
        if part_worst > worst:
            worst, worst_part = part_worst, part.get("id", "?")
    pairs, pair_gap, lone = _hole_pairs(holes)
    split = [v for v in cuts.values() if len(v) == 2]
    placement_gap = max((float(np.linalg.norm(a - b, axis=1).max()) for a, b in split), default=0.0)
    alld = np.concatenate(devs) if devs else np.zeros(1)
    hits = sorted(collisions(flaps3, faces3, thickness), key=lambda c: -c.depth_mm)
    halfway = sorted(collisions(_halfway(flaps3, faces3, vertices), faces3, thickness), key=lambda c: -c.depth_mm)
    tight = tight_pairs(flaps3, faces3, thickness)
    return FoldBackReport(parts=len(parts), faces=n_faces, creases=n_creases,
                          max_vertex_deviation_mm=float(alld.max()), mean_vertex_deviation_mm=float(alld.mean()),
                          max_loop_gap_mm=loop_gap, hole_pairs=pairs, max_hole_pair_gap_mm=pair_gap, unpaired_holes=lone,
                          split_tucks=len(split), max_placement_gap_mm=placement_gap, worst_part=worst_part,
                          flaps=len(flaps3), collisions=hits[:100], collision_count=len(hits), clearance_mm=thickness,
                          halfway_collisions=halfway[:100], halfway_collision_count=len(halfway),
                          tight_pairs=tight[:100], tight_pair_count=len(tight))
