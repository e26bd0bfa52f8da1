"""Parts: flattened patterns split along face edges into flat, bolted pieces.

Every part gets its outline, VTM cut-outs, valley/mountain fold lines, screw holes and
labels. A tuck split by a seam leaves a flange on each side; edges between patterns and
along slits get a flange on both sides. Holes of the two flanges of a seam, and the two
holes of an ETM, are mirror images, so they meet when the seam is folded and bolted.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import NamedTuple

import numpy as np
import shapely
from shapely.geometry import Polygon
from shapely.ops import unary_union

from sfs_base.errors import GeometryError
from sfs_base.record import Record

from ..surface import Surface, face_corners
from .bolts import etm_bolts, flange, flange_bolts, hole_problems
from .creases import Pose, crease_angle, face_pose, flap_pose
from .flanges import edge_corner, seam_flanges
from .flaps import flap_planes, flat_corners, tucked_edges
from .marks import MarkRequest, place_marks
from .options import UnfoldOptions
from .polymesh import PolyTopology
from .seam_tabs import seam_tab
from .tuck import PatternLayout, etm_halves
from .tuck_planes import Planes, wedge_direction

__all__ = ["Fold", "Label", "Region", "Seam", "Part", "PartReport", "build_parts"]

@dataclass(frozen=True)
class Fold:
    """A crease: kind "valley" | "mountain"; points (2, 2) float, directed.

    between : the ids of the regions on its two sides (a, b); angle : degrees to rotate
    about points[0] → points[1] that take region a's pose to region b's; edge : the surface
    edge (u, v) it folds along
    """

    kind: str
    points: np.ndarray
    between: tuple[str, str] = ("", "")
    angle: float = 0.0
    edge: tuple[int, int] = (-1, -1)


@dataclass(frozen=True)
class Region:
    """A flat piece of a part that stays flat when folded: a face, a tuck half or a flange.

    id : "f<face>", "t<edge>f" / "t<edge>g" (the halves of a tuck), "s<edge>:<face>" (a flange)
    polygon : (k, 2) float; face and vertices : the surface face and its vertex ids, corner
    by corner (faces only)
    """

    id: str
    kind: str
    polygon: np.ndarray
    face: int = -1
    vertices: tuple[int, ...] = ()


@dataclass(frozen=True)
class Label:
    """Engraved text centred at ``at`` (2,) float, ``height`` mm, its baseline turned by
    ``angle`` rad (along the edge or crease it names)."""

    text: str
    at: np.ndarray
    height: float
    angle: float = 0.0


@dataclass(frozen=True)
class Seam:
    """A cut between two parts along one surface edge: the id engraved on both sides
    ("S17"), the part across it, the surface edge (u, v), the bolts that close it and what
    joins it: "flanges" (back to back), "tab" (one side's, lapped on the other's face) or
    "none" (the edges just meet)."""

    id: str
    other: str
    edge: tuple[int, int]
    bolts: int
    join: str = "flanges"


@dataclass(frozen=True)
class Part:
    """One flat part, in millimetres, in its pattern's frame.

    outline : (k, 2) float — counter-clockwise ring; cutouts : clockwise rings (VTM holes)
    folds, screws (s, 2) float, labels, faces : (f,) int — surface face ids it holds
    neighbours : part id → number of seam edges shared with it
    """

    id: str
    pattern: int
    outline: np.ndarray
    cutouts: tuple[np.ndarray, ...]
    folds: tuple[Fold, ...]
    screws: np.ndarray
    labels: tuple[Label, ...]
    faces: np.ndarray
    neighbours: dict[str, int] = field(default_factory=dict)
    regions: tuple[Region, ...] = ()
    seams: tuple[Seam, ...] = ()

    @property
    def polygon(self) -> Polygon:
        return Polygon(self.outline, [c for c in self.cutouts])


@dataclass(frozen=True)
class PartReport(Record):
    id: str
    pattern: int
    faces: int
    size_mm: list[float]
    screws: int
    cutouts: int
    neighbours: dict[str, int]


def _inward(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    d = (b - a) / np.linalg.norm(b - a)
    return np.array([-d[1], d[0]])  # left of a → b: inside a counter-clockwise face


@dataclass
class _Pieces:
    """What one part collects before it is merged: polygons, creases, holes, seam marks."""

    polygons: list[Polygon] = field(default_factory=list)
    regions: list[Region] = field(default_factory=list)
    folds: list[Fold] = field(default_factory=list)
    screws: list[np.ndarray] = field(default_factory=list)
    marks: list[MarkRequest] = field(default_factory=list)
    neighbours: dict[str, int] = field(default_factory=dict)
    seams: list[Seam] = field(default_factory=list)

    def join(self, sid: int, other: str, edge: tuple[int, int], bolts: int, a: np.ndarray, b: np.ndarray,
             text_h: float, kind: str = "flanges") -> None:
        """Record a seam along a → b to part ``other`` and ask for its id to be engraved."""
        self.neighbours[other] = self.neighbours.get(other, 0) + 1
        self.seams.append(Seam(f"S{sid}", other, edge, bolts, kind))
        self.marks.append(_seam_mark(sid, other, a, b, text_h))


def _crease(kind: str, p0: np.ndarray, p1: np.ndarray, a: tuple[str, Pose], b: tuple[str, Pose],
            edge: tuple[int, int]) -> Fold:
    return Fold(kind, np.array([p0, p1]), (a[0], b[0]), crease_angle(a[1], b[1], p0, p1), edge)


def _add_tucks(pieces: list[_Pieces], s: Surface, topo: PolyTopology, layouts: list[PatternLayout],
               part_of: np.ndarray, names: list[str], poses: dict[int, Pose], dirs: dict[int, np.ndarray],
               text_h: float, seam_ids: dict[int, int], opts: UnfoldOptions) -> list[str]:
    """ETMs inside a part whole (valley between two mountains, bolt pairs across it); an ETM
    cut by a seam as two flanges along its valley, the same bolts on each. Every crease says
    which regions it joins and by what angle (the tuck folded in half, into its plane in
    ``dirs``). Returns one line per tuck too short to carry a bolt with its hardware."""
    unbolted = []
    for lay in layouts:
        for k in range(len(lay.tucks)):
            e = int(lay.tucks[k])
            f, g = (int(x) for x in lay.tuck_faces[k])
            u, v = (int(x) for x in lay.tuck_uv[k])
            pf, pg = part_of[f], part_of[g]
            U_f, V_f, V_g, U_g = lay.etm[k]
            poly_f, poly_g = etm_halves(lay, k)
            Um, Vm = poly_f[3], poly_f[2]  # the valley's ends
            hole_f, hole_g = etm_bolts(lay.etm[k], opts.bolt_clearance, opts.bolt_spacing, poly_f)
            if not len(hole_f):
                length = float(np.linalg.norm(s.vertices[u] - s.vertices[v]))
                unbolted.append(f"tuck on edge ({u}, {v}) of {names[pf]}"
                                f"{'' if pf == pg else ' / ' + names[pg]}: {length:.1f} mm, no room for a bolt")
            d = dirs[e]
            mid = (Um + Vm) / 2
            half_f = (f"t{e}f", flap_pose(U_f, V_f, mid, s.vertices[u], s.vertices[v], d))
            half_g = (f"t{e}g", flap_pose(U_g, V_g, mid, s.vertices[u], s.vertices[v], d))
            face_f, face_g = (f"f{f}", poses[f]), (f"f{g}", poses[g])
            mountain_f = _crease("mountain", U_f, V_f, face_f, half_f, (u, v))
            mountain_g = _crease("mountain", U_g, V_g, half_g, face_g, (u, v))
            if pf == pg:
                pp = pieces[pf]
                pp.polygons.append(Polygon([U_f, V_f, Vm, V_g, U_g, Um]))
                pp.regions += [Region(half_f[0], "tuck", poly_f), Region(half_g[0], "tuck", poly_g)]
                pp.folds += [_crease("valley", Um, Vm, half_f, half_g, (u, v)), mountain_f, mountain_g]
                pp.screws += [*hole_f, *hole_g]
                continue
            a, b = pieces[pf], pieces[pg]
            a.polygons.append(Polygon(poly_f))
            b.polygons.append(Polygon(poly_g))
            a.regions.append(Region(half_f[0], "tuck", poly_f))
            b.regions.append(Region(half_g[0], "tuck", poly_g))
            a.folds.append(mountain_f)
            b.folds.append(mountain_g)
            a.screws += list(hole_f)
            b.screws += list(hole_g)
            sid = seam_ids.setdefault(e, len(seam_ids) + 1)
            kind = "flanges" if len(hole_f) else "none"  # the split tuck's two flanges, if they take a bolt
            a.join(sid, names[pg], (u, v), len(hole_f), U_f, V_f, text_h, kind)
            b.join(sid, names[pf], (u, v), len(hole_g), V_g, U_g, text_h, kind)
    return unbolted


def _add_seam_flanges(pieces: list[_Pieces], s: Surface, topo: PolyTopology, flat: np.ndarray,
                      edges: list[int], part_of: np.ndarray, names: list[str], poses: dict[int, Pose],
                      dirs: dict[int, np.ndarray], text_h: float, seam_ids: dict[int, int],
                      opts: UnfoldOptions) -> None:
    """Edges between faces that are not tucked (slits and pattern seams): a flange on both
    sides, both folded into the edge's plane in ``dirs``, so the two meet back to back; its
    bolts on its middle line, symmetric about the edge's midpoint, so the two flanges' holes
    meet."""
    _, nxt, _ = face_corners(s.face_offsets)
    fo, fv = s.face_offsets, s.face_vertices
    ef = topo.edge_faces
    width = opts.min_width / 2
    for e in edges:
        d = dirs[e]
        for side in (0, 1):
            f, other = int(ef[e, side]), int(ef[e, 1 - side])
            c = edge_corner(topo, fo, f, e)
            a, b = flat[c], flat[nxt[c]]
            ua, ub = int(fv[c]), int(fv[nxt[c]])
            pp = pieces[part_of[f]]
            fl = flange(a, b, width)
            pp.polygons.append(Polygon(fl))
            flap = (f"s{e}:{f}", flap_pose(a, b, fl.mean(axis=0), s.vertices[ua], s.vertices[ub], d))
            pp.regions.append(Region(flap[0], "flange", fl))
            pp.folds.append(_crease("mountain", a, b, (f"f{f}", poses[f]), flap, (ua, ub)))
            bolts = flange_bolts(a, b, width, opts.bolt_clearance, opts.bolt_spacing)
            pp.screws += list(bolts)
            sid = seam_ids.setdefault(e, len(seam_ids) + 1)
            pp.join(sid, names[part_of[other]], (ua, ub), len(bolts), a, b, text_h)


def _add_seam_tabs(pieces: list[_Pieces], s: Surface, topo: PolyTopology, flat: np.ndarray, edges: list[int],
                   part_of: np.ndarray, names: list[str], poses: dict[int, Pose], text_h: float,
                   seam_ids: dict[int, int], opts: UnfoldOptions) -> set[int]:
    """A tab (:mod:`.seam_tabs`) on every seam edge of ``edges`` that takes one: hinged on
    the carrier's face, folded flat onto the face across, one bolt through both. Returns
    the edges so joined."""
    _, nxt, _ = face_corners(s.face_offsets)
    fo, fv = s.face_offsets, s.face_vertices
    done: set[int] = set()
    for e in edges:
        sides = [int(part_of[x]) for x in topo.edge_faces[e]]
        tab = seam_tab(s, topo, flat, e, [pieces[p].polygons for p in sides], opts)
        if tab is None:
            continue
        f, g = tab.face, tab.onto
        c, cg = edge_corner(topo, fo, f, e), edge_corner(topo, fo, g, e)
        u, v = int(fv[c]), int(fv[nxt[c]])
        p0, p1 = tab.polygon[0], tab.polygon[1]
        U, V = (s.vertices[u] + t * (s.vertices[v] - s.vertices[u]) for t in tab.hinge_t)
        ga, gb = flat[cg], flat[nxt[cg]]
        into_g = poses[g][0][:, :2] @ (_inward(ga, gb))  # into g, in its plane, across the edge
        region = (f"b{e}:{f}", flap_pose(p0, p1, tab.polygon.mean(axis=0), U, V, into_g))
        angle = crease_angle(poses[f], region[1], p0, p1)
        carrier, other = pieces[part_of[f]], pieces[part_of[g]]
        # its hinge ends lie inside the face's side, not on its corners: lapped a hair over
        # the face, or the union may leave a float's gap along the hinge (two pieces)
        lap = tab.polygon.copy()
        lap[:2] -= 1e-6 * (tab.polygon[3] - tab.polygon[0])
        carrier.polygons.append(Polygon(lap))
        carrier.regions.append(Region(region[0], "tab", tab.polygon))
        carrier.folds.append(Fold("mountain" if angle >= 0 else "valley", np.array([p0, p1]), (f"f{f}", region[0]),
                                  angle, (u, v)))
        carrier.screws.append(tab.hole)
        other.screws.append(tab.hole_onto)
        sid = seam_ids.setdefault(e, len(seam_ids) + 1)
        carrier.join(sid, names[part_of[g]], (u, v), 1, flat[c], flat[nxt[c]], text_h, "tab")
        other.join(sid, names[part_of[f]], (int(fv[cg]), int(fv[nxt[cg]])), 1, ga, gb, text_h, "tab")
        done.add(e)
    return done


class BuiltParts(NamedTuple):
    """What :func:`build_parts` gives: the parts; one line per screw hole too close to an
    edge or a crease, per mark that found no room, per tuck or seam too short to carry a
    bolt."""

    parts: list[Part]
    hole_problems: list[str]
    marks_missing: list[str]
    unbolted: list[str]


def build_parts(s: Surface, topo: PolyTopology, layouts: list[PatternLayout], part_of: np.ndarray,
                names: list[str], opts: UnfoldOptions, planes: Planes | None = None) -> BuiltParts:
    """Parts from laid-out patterns; ``part_of`` (f,) int gives every face's part; the
    tucks and flanges fold into ``planes`` (:func:`flap_planes` when not given)."""
    fo, fv = s.face_offsets, s.face_vertices
    pieces = [_Pieces() for _ in names]
    flat, pattern_of_face = flat_corners(s, layouts)
    poses: dict[int, Pose] = {}
    for f in range(s.n_faces):
        corners = flat[fo[f]:fo[f + 1]]
        pieces[part_of[f]].polygons.append(Polygon(corners))
        pieces[part_of[f]].regions.append(Region(f"f{f}", "face", corners, f, tuple(fv[fo[f]:fo[f + 1]].tolist())))
        poses[f] = face_pose(corners, s.vertices[fv[fo[f]:fo[f + 1]]])
    tucked_edge = tucked_edges(topo, layouts)
    text_h = max(3.0, min(6.0, opts.min_width / 2))
    flanged, bare = seam_flanges(s, topo, layouts, flat, tucked_edge, part_of, opts)
    if planes is None:
        planes = flap_planes(s, topo, layouts, part_of, opts)
    dirs = {e: wedge_direction(s, topo, e, x) for e, x in planes.fractions.items()}
    seam_ids: dict[int, int] = {}  # surface edge → the id engraved on both sides of its seam
    unbolted = _add_tucks(pieces, s, topo, layouts, part_of, names, poses, dirs, text_h, seam_ids, opts)
    _add_seam_flanges(pieces, s, topo, flat, flanged, part_of, names, poses, dirs, text_h, seam_ids, opts)
    tabbed = _add_seam_tabs(pieces, s, topo, flat, list(bare), part_of, names, poses, text_h, seam_ids, opts)
    _, nxt, _ = face_corners(fo)
    for e, why in bare.items():  # a seam nothing joins: the edges just meet, named on both sides
        if e in tabbed:
            continue
        f, g = (int(x) for x in topo.edge_faces[e])
        sid = seam_ids.setdefault(e, len(seam_ids) + 1)
        for a, b in ((f, g), (g, f)):
            c = edge_corner(topo, fo, a, e)
            pieces[part_of[a]].join(sid, names[part_of[b]], (int(fv[c]), int(fv[nxt[c]])), 0, flat[c], flat[nxt[c]],
                                    text_h, "none")
        u, v = (int(x) for x in topo.edges[e])
        unbolted.append(f"seam on edge ({u}, {v}) of {names[part_of[f]]} / {names[part_of[g]]}: "
                        f"{np.linalg.norm(s.vertices[u] - s.vertices[v]):.1f} mm, {why}, and no room for a tab")
    parts: list[Part] = []
    problems: list[str] = []
    marks_missing: list[str] = []
    for p, pp in enumerate(pieces):
        geom = unary_union(pp.polygons)
        if geom.geom_type != "Polygon":
            raise GeometryError(f"part {names[p]} came out in {len(getattr(geom, 'geoms', []))} pieces")
        geom = shapely.geometry.polygon.orient(geom, 1.0)
        faces_p = np.flatnonzero(part_of == p)
        # the name goes on the largest face, or the next largest where that one is full
        centres = [np.asarray(Polygon(flat[fo[f]:fo[f + 1]]).representative_point().coords[0])
                   for f in faces_p[np.argsort(-topo.areas[faces_p])]]
        holes = np.array(pp.screws) if pp.screws else np.zeros((0, 2))
        problems += [f"{names[p]}: {msg}" for msg in hole_problems(geom, holes, [f.points for f in pp.folds], opts)]
        labels, unplaced = _marks(geom, pp, holes, names[p], centres, text_h, opts)
        marks_missing += [f"{names[p]}: no room for the mark {m}" for m in unplaced]
        parts.append(Part(
            id=names[p], pattern=int(pattern_of_face[faces_p[0]]) + 1,
            outline=np.asarray(geom.exterior.coords)[:-1],
            cutouts=tuple(np.asarray(r.coords)[:-1] for r in geom.interiors),
            folds=tuple(pp.folds), screws=holes, labels=tuple(labels),
            faces=faces_p, neighbours=pp.neighbours, regions=tuple(pp.regions), seams=tuple(pp.seams)))
    return BuiltParts(parts, problems, marks_missing, unbolted)


def _seam_mark(sid: int, other: str, a: np.ndarray, b: np.ndarray, text_h: float) -> MarkRequest:
    """The seam's id (and the part across it) along the part's edge a → b, inside it."""
    d = b - a
    length = float(np.linalg.norm(d))
    return MarkRequest((f"S{sid} {other}", f"S{sid}"), (a + b) / 2, d / length, _inward(a, b), text_h,
                       slide=length / 4)


def _marks(geom: Polygon, pp: _Pieces, holes: np.ndarray, name: str, centres: list[np.ndarray], text_h: float,
           opts: UnfoldOptions) -> tuple[list[Label], list[str]]:
    """Place the part's name with its side up (on the largest face where it fits, at any
    size before "UP" is dropped), its seam ids and a V or M at every crease (:mod:`.marks`);
    returns the labels and what found no room ("UP" dropped counts)."""
    requests = [MarkRequest((f"{name} UP", name), centres[0], np.array([1.0, 0.0]), np.zeros(2), text_h,
                            slide=3 * text_h, anchors=tuple(centres[1:]), wording_first=True), *pp.marks]
    letter_h = max(2.0, 0.6 * text_h)
    for f in pp.folds:
        p0, p1 = f.points[0], f.points[-1]
        d = p1 - p0
        length = float(np.linalg.norm(d))
        requests.append(MarkRequest(("V" if f.kind == "valley" else "M",), p0 + 0.3 * d, d / length,
                                    _inward(p0, p1), letter_h, slide=0.25 * length, both_sides=True))
    placed, missing = place_marks(geom, [f.points for f in pp.folds], holes, opts.hole / 2, requests, opts.margin)
    what = [f"{requests[i].texts[-1]}" for i in missing]
    if 0 not in missing and placed[0][0] != requests[0].texts[0]:
        what.insert(0, f"UP of {name}")  # the name without its side: the folder cannot tell which is up
    return [Label(t, at, h, a) for t, at, h, a in placed], what
