"""Tuck corners cut back so that tucks folded halfway between their faces (where a folder
puts them by eye) do not run through each other.

Two tucks at one surface vertex, each folded into the plane halfway between its two faces,
can only meet along the line where their planes cross. Near the vertex each tuck half is a
wedge between its edge and its side (the leg running to the valley); if that line runs
inside both wedges, they cut into each other from the vertex outwards. Cutting one tuck's
corner back, so that its side runs just short of that line, clears them: the valley's end
moves along the valley, both halves lose the same mirror-image corner (they are folded onto
each other), and the vertex's cut-out grows by that notch. Of the two tucks, the one that
loses less steel is cut.

Tucks whose planes lie within STACKED_DEG of each other (opposite edges of a vertex, or a
fan of flat ones) are cut as if they lay in one plane: each side stops short of the other's.
Folded, such a pair may clear each other stacked, one wedge over the other — but on the
way from flat they swing in toward each other edge first, and wedges that overlap then
run through each other (the folding simulation, :mod:`.folding`, meets them there).

Tucks that meet away from a vertex — deep tucks behind one narrow face, or a tuck and a
face — cover a stretch of that line together. There the cheapest of the tucks' four
corners (or two, against a face or a flange) whose cut takes the whole stretch away is cut,
so long as some valley is left and the tuck keeps a bolt.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from sfs_base.tol import EDGE_MM, FLOOR, ZERO

from ..surface import Surface
from .bolts import etm_bolts
from .collisions import PARALLEL_SIN, Collision, collisions, shared_stretches
from .creases import cross3
from .flanges import seam_flanges
from .flaps import flat_corners, pattern_flaps, tucked_edges
from .options import UnfoldOptions
from .polymesh import PolyTopology
from .tuck import PatternLayout
from .tuck_planes import flap_pose_at, wedge_direction

__all__ = ["cut_vertex_corners", "cut_crossing_corners", "STACKED_DEG"]

#: degrees: tucks at a vertex whose planes lie closer than this are cut as if in one plane.
#: Measured by the folding simulation with the default options: 30 degrees (or 45) clears
#: 30 of the lattice piece's 35 parts (2 cut in the crossing line alone), 45 clears 27 of
#: the trial piece's 28 (15, of which 2 in an order of their own), 60 clears fewer
STACKED_DEG = 45.0
#: rays across a wedge at which it is seen from another's plane
WEDGE_SAMPLES = 17


def _cross_line(a: np.ndarray, d: np.ndarray, p: np.ndarray, q: np.ndarray) -> float:
    """Parameter t of p + t (q − p) where the flat ray a + s d (s > 0) meets that line."""
    M = np.column_stack([d, p - q])
    if abs(np.linalg.det(M)) < FLOOR * max(1.0, float(np.dot(p - q, p - q))):
        return float("nan")  # parallel: the ray never meets the valley
    return float(np.linalg.solve(M, p - a)[1])


class _Ends:
    """Every tuck's two ends (k, end), end 0 at u, 1 at v: the 3D frame of its flap (halfway, or at its fraction)
    and the flat wedge of its first half there, with the valley's end as it is cut back."""

    def __init__(self, s: Surface, topo: PolyTopology, layouts: list[PatternLayout],
                 fractions: dict[int, float] | None = None) -> None:
        self.keys: list[tuple[int, int]] = []  # (layout, tuck)
        vert, base3, dir3, flat_leg, flat_in, valley = [], [], [], [], [], []
        for li, lay in enumerate(layouts):
            for k in range(len(lay.tucks)):
                u, v = (int(x) for x in lay.tuck_uv[k])
                d = wedge_direction(s, topo, int(lay.tucks[k]), (fractions or {}).get(int(lay.tucks[k]), 0.5))
                U_f, V_f, V_g, U_g = lay.etm[k]
                Um, Vm = (U_f + U_g) / 2, (V_f + V_g) / 2
                self.keys.append((li, k))
                vert.append((u, v))
                b = s.vertices[v] - s.vertices[u]
                base3.append(b / np.linalg.norm(b))
                dir3.append(d)
                flat_leg.append((U_f, V_f))
                flat_in.append(((Um + Vm) / 2))
                valley.append([Um, Vm])
        self.vert = np.array(vert, int).reshape(-1, 2)
        self.base3 = np.array(base3).reshape(-1, 3)
        self.dir3 = np.array(dir3).reshape(-1, 3)
        self.leg = np.array(flat_leg).reshape(-1, 2, 2)
        self.inside = np.array(flat_in).reshape(-1, 2)
        self.mid = np.array(valley).reshape(-1, 2, 2).copy()  # the mid-line U_m, V_m
        self.t = np.tile([0.0, 1.0], (len(self.keys), 1))  # valley ends, as fractions along U_m → V_m
        for i, (li, k) in enumerate(self.keys):
            ends = layouts[li].valley
            if ends is not None:
                m0, m1 = self.mid[i]
                self.t[i] = (ends[k] - m0) @ (m1 - m0) / np.dot(m1 - m0, m1 - m0)

    def layouts(self, layouts: list[PatternLayout]) -> list[PatternLayout]:
        """``layouts`` with the valley ends as cut now."""
        out = []
        for li, lay in enumerate(layouts):
            rows = [i for i, (l2, _) in enumerate(self.keys) if l2 == li]
            valley = np.stack([np.stack([self.valley_point(i, self.t[i, 0]), self.valley_point(i, self.t[i, 1])])
                               for i in rows]) if rows else np.zeros((0, 2, 2))
            out.append(replace(lay, valley=valley))
        return out

    def frame3(self, i: int, end: int) -> tuple[np.ndarray, np.ndarray]:
        """(base direction from the end's vertex along the edge, flap direction) in 3D."""
        b = self.base3[i] if end == 0 else -self.base3[i]
        return b, self.dir3[i]

    def flat_frame(self, i: int, end: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(the end's leg corner, unit direction along the leg, unit normal into the half), flat."""
        a, o = (self.leg[i, 0], self.leg[i, 1]) if end == 0 else (self.leg[i, 1], self.leg[i, 0])
        b = (o - a) / np.linalg.norm(o - a)
        n = np.array([-b[1], b[0]])
        if np.dot(self.inside[i] - a, n) < 0:
            n = -n
        return a, b, n

    def valley_point(self, i: int, t: float) -> np.ndarray:
        return self.mid[i, 0] + t * (self.mid[i, 1] - self.mid[i, 0])

    def side_angle(self, i: int, end: int) -> float:
        """Angle at the end between the edge and the side, as the corner is cut now."""
        a, b, n = self.flat_frame(i, end)
        s = self.valley_point(i, self.t[i, end]) - a
        return float(np.arctan2(np.dot(s, n), np.dot(s, b)))

    def cut(self, i: int, end: int, angle: float) -> tuple[float, float] | None:
        """(new valley-end fraction, steel lost in mm² over both halves) if the side at this
        end is turned to ``angle`` from the edge; None if the valley would vanish."""
        a, b, n = self.flat_frame(i, end)
        t = _cross_line(a, np.cos(angle) * b + np.sin(angle) * n, self.mid[i, 0], self.mid[i, 1])
        lo, hi = (self.t[i, 0], self.t[i, 1]) if end == 0 else (self.t[i, 1], self.t[i, 0])
        if not (min(lo, hi) - ZERO <= t <= max(lo, hi) + ZERO) or abs(t - self.t[i, 1 - end]) < 0.05:
            return None  # the cut would not land on the valley, or would leave next to none of it
        old, new = self.valley_point(i, self.t[i, end]) - a, self.valley_point(i, t) - a
        return t, abs(old[0] * new[1] - old[1] * new[0])  # two halves of half a cross product


def cut_vertex_corners(s: Surface, topo: PolyTopology, layouts: list[PatternLayout], opts: UnfoldOptions,
                       fractions: dict[int, float] | None = None) -> tuple[list[PatternLayout], int]:
    """The layouts with tuck corners cut back (``PatternLayout.valley``) wherever two tucks
    at a vertex, folded halfway between their faces (or at ``fractions`` of their back
    wedges, edge → fraction), would cut into each other (or, lying
    within STACKED_DEG, overlap and meet on the way from flat); and how many
    corners were cut. The side of the tuck that is cut runs clear of the other tuck's plane
    by the sheet's thickness at the valley, and no tuck loses its last bolt to a cut."""
    ends = _Ends(s, topo, layouts, fractions)
    at: dict[int, list[tuple[int, int]]] = {}
    for i, (u, v) in enumerate(ends.vert.tolist()):
        at.setdefault(u, []).append((i, 0))
        at.setdefault(v, []).append((i, 1))
    cuts = 0
    for w in sorted(at):
        here = at[w]
        for x in range(len(here)):
            for y in range(x + 1, len(here)):
                cuts += _clear_pair(ends, here[x], here[y], opts)
    return (ends.layouts(layouts) if cuts else list(layouts)), cuts


def cut_crossing_corners(s: Surface, topo: PolyTopology, layouts: list[PatternLayout], part_of: np.ndarray,
                         opts: UnfoldOptions, rounds: int = 3
                         ) -> tuple[list[PatternLayout], int, list[Collision]]:
    """The layouts with tuck corners cut back wherever tucks folded halfway between their
    faces still run into another tuck, a flange or a face deeper than the sheet is thick;
    how many corners were cut; and the collisions no cut cleared (``t<edge>`` tucks,
    ``s<edge>`` flanges, ``f<face>`` faces). ``part_of`` (f,) int gives every face's part
    (the seams' flanges depend on it)."""
    ends = _Ends(s, topo, layouts)
    fo, fv = s.face_offsets, s.face_vertices
    faces3 = {f"f{f}": (s.vertices[fv[fo[f]:fo[f + 1]]], tuple(fv[fo[f]:fo[f + 1]].tolist()))
              for f in range(s.n_faces)}
    n_tucks, cuts = len(ends.keys), 0
    left: list[Collision] = []
    before: dict[str, tuple[np.ndarray, tuple[int, int]]] | None = None  # the last round's flaps
    pose_of: dict[tuple, tuple[np.ndarray, np.ndarray]] = {}
    for round_ in range(rounds + 1):
        lays = ends.layouts(layouts)
        flat, _ = flat_corners(s, lays)
        flanged, _ = seam_flanges(s, topo, lays, flat, tucked_edges(topo, lays), part_of, opts)
        flaps = pattern_flaps(s, topo, lays, flat, flanged, opts.min_width / 2)
        poses = []
        for fl in flaps:  # a pose is worked out again only where a cut moved the flap
            pose_key = (fl[0], fl[1].tobytes(), fl[2].tobytes(), fl[3], fl[4], fl[5].tobytes())
            if pose_key not in pose_of:
                pose_of[pose_key] = flap_pose_at(s, topo, fl, 0.5)
            poses.append(pose_of[pose_key])
        flaps3, row = {}, {}
        for i, (fl, (R, t)) in enumerate(zip(flaps, poses)):
            key = f"{'t' if i < n_tucks else 's'}{fl[0]}"
            flaps3[key] = (np.column_stack([fl[6], np.zeros(len(fl[6]))]) @ R.T + t, (fl[3], fl[4]))
            row[key] = i
        polys = {**{k: v[0] for k, v in flaps3.items()}, **{k: v[0] for k, v in faces3.items()}}
        if before is None:
            left = collisions(flaps3, faces3, opts.thickness)
        else:  # only the flaps a cut moved can meet anything new, or stop meeting it
            moved = {k for k, v in flaps3.items() if k not in before or not np.array_equal(v[0], before[k][0])}
            rank = {k: i for i, k in enumerate([*flaps3, *faces3])}
            left = sorted([c for c in left if c.a not in moved and c.b not in moved]
                          + collisions(flaps3, faces3, opts.thickness, only=moved), key=lambda c: (rank[c.a], rank[c.b]))
        before = flaps3
        if round_ == rounds:
            break
        done = 0
        for c in left:
            stretch = shared_stretches(polys[c.a], polys[c.b]).reshape(-1, 3)
            tucks = [row[k] for k in (c.a, c.b) if k in row and row[k] < n_tucks]
            done += _cut_away(ends, tucks, poses, stretch, opts)
        if not done:
            break
        cuts += done
    return (ends.layouts(layouts) if cuts else list(layouts)), cuts, left


def _cut_away(ends: _Ends, tucks: list[int], poses: list[tuple[np.ndarray, np.ndarray]], stretch: np.ndarray,
              opts: UnfoldOptions) -> int:
    """Cut the cheapest corner of the given tucks that takes every point of ``stretch``
    (m, 3) off the tuck; 1 if one was cut."""
    if not len(stretch) or not tucks:
        return 0
    options = []
    for i in tucks:
        R, t = poses[i]
        q = ((stretch - t) @ R)[:, :2]  # the stretch in the tuck's flat frame
        for end in (0, 1):
            a, b, n = ends.flat_frame(i, end)
            rel = q - a
            dist = np.linalg.norm(rel, axis=1)
            if dist.min() < EDGE_MM:
                continue  # the stretch reaches this corner's vertex: cut_vertex_corners' case
            phi = np.arctan2(rel @ n, rel @ b) - np.arctan2(opts.thickness, dist)
            got = ends.cut(i, end, float(phi.min()))
            if got is None or not _keeps_a_bolt(ends, i, end, got[0], opts):
                continue
            options.append((got[1], i, end, got[0]))
    if not options:
        return 0
    _, i, end, t_new = min(options)
    ends.t[i, end] = t_new
    return 1


def _keeps_a_bolt(ends: _Ends, i: int, end: int, t_new: float, opts: UnfoldOptions) -> bool:
    """Whether tuck i still carries a bolt with its valley end moved to ``t_new`` (or had none)."""
    a, b = ends.leg[i]
    m0, m1 = ends.mid[i]
    quad = np.array([a, b, 2 * m1 - b, 2 * m0 - a])  # U_f, V_f, V_g, U_g
    t = ends.t[i].copy()
    before = len(etm_bolts(quad, opts.bolt_clearance, opts.bolt_spacing,
                           np.array([a, b, ends.valley_point(i, t[1]), ends.valley_point(i, t[0])]))[0])
    t[end] = t_new
    after = len(etm_bolts(quad, opts.bolt_clearance, opts.bolt_spacing,
                          np.array([a, b, ends.valley_point(i, t[1]), ends.valley_point(i, t[0])]))[0])
    return after >= min(before, 1)


def _crossing_inside(r: np.ndarray, norm: float, ba: np.ndarray, da: np.ndarray, bb: np.ndarray, db: np.ndarray,
                     alpha_a: float, alpha_b: float) -> tuple[float, float] | None:
    """Where the two planes' crossing line ``r`` (3,) (not unit; ``norm`` its length) leaves
    the vertex, as an angle in each tuck's wedge from its edge, if it runs inside both."""
    if norm < PARALLEL_SIN:
        return None
    r = r / norm
    if np.dot(r, da) < 0:
        r = -r
    if np.dot(r, db) <= 0:
        return None  # the line leaves the vertex into one flap's half-plane only
    phi_a = float(np.arctan2(np.dot(r, da), np.dot(r, ba)))
    phi_b = float(np.arctan2(np.dot(r, db), np.dot(r, bb)))
    return None if phi_a >= alpha_a or phi_b >= alpha_b else (phi_a, phi_b)


def _overlapping(norm: float, ba: np.ndarray, da: np.ndarray, bb: np.ndarray, db: np.ndarray, alpha_a: float,
                 alpha_b: float) -> tuple[float, float] | None:
    """For planes within STACKED_DEG (as if one plane): where each tuck's wedge, seen across
    the other's plane, first enters the other's wedge, as an angle from that one's edge
    (its side must stop short of it), if the wedges overlap so."""
    if norm >= np.sin(np.radians(STACKED_DEG)) or np.dot(da, db) <= 0:
        return None
    x = np.linspace(0.0, 1.0, WEDGE_SAMPLES)[:, None]

    def entry(b: np.ndarray, d: np.ndarray, alpha: float, b2: np.ndarray, d2: np.ndarray, alpha2: float) -> float:
        """The least angle, in the wedge (b, d, alpha), at which the wedge (b2, d2, alpha2) lies."""
        rays = np.cos(x * alpha2) * b2 + np.sin(x * alpha2) * d2  # (k, 3) across the second wedge
        seen = np.arctan2(rays @ d, rays @ b)
        inside = seen[(seen > 0.0) & (seen < alpha)]
        return float(inside.min()) if len(inside) else np.inf

    phi_a, phi_b = entry(ba, da, alpha_a, bb, db, alpha_b), entry(bb, db, alpha_b, ba, da, alpha_a)
    return (phi_a, phi_b) if np.isfinite(phi_a) and np.isfinite(phi_b) else None


def _clear_pair(ends: _Ends, A: tuple[int, int], B: tuple[int, int], opts: UnfoldOptions) -> int:
    """Cut back one of two tuck ends at a shared vertex if their halfway planes' crossing
    line runs inside both (or, for planes within STACKED_DEG, if their wedges overlap seen
    across them); 1 if a corner was cut."""
    (i, ea), (j, eb) = A, B
    ba, da = ends.frame3(i, ea)
    bb, db = ends.frame3(j, eb)
    alpha_a, alpha_b = ends.side_angle(i, ea), ends.side_angle(j, eb)
    r = cross3(cross3(ba, da), cross3(bb, db))
    norm = float(np.linalg.norm(r))
    meets = [m for m in (_crossing_inside(r, norm, ba, da, bb, db, alpha_a, alpha_b),
                         _overlapping(norm, ba, da, bb, db, alpha_a, alpha_b)) if m is not None]
    if len(meets) == 2:  # a cut that clears both first; else one that clears the crossing
        meets.insert(0, (min(meets[0][0], meets[1][0]), min(meets[0][1], meets[1][1])))
    options = []
    for phi_a, phi_b in meets:
        for k, end, phi in ((i, ea, phi_a), (j, eb, phi_b)):
            a, _, n = ends.flat_frame(k, end)
            depth = abs(np.dot(ends.valley_point(k, ends.t[k, end]) - a, n))
            got = ends.cut(k, end, phi - np.arctan2(opts.thickness, max(depth, opts.thickness)))
            if got is not None and _keeps_a_bolt(ends, k, end, got[0], opts):
                options.append((got[1], k, end, got[0]))
        if options:
            break
    if not options:
        return 0
    _, k, end, t = min(options)
    ends.t[k, end] = t
    return 1
