"""From a planar-faced surface to flat, bolted parts (the paper's tuck-folding route).

``unfold`` cuts the surface into disk patterns of balanced area, flattens each with
tucking molecules (:mod:`sfs.tuck`), slitting toward any vertex whose tucks cannot close,
checks overlap and the size limit, splits every pattern into parts along face edges, and
gives every part its outline, VTM cut-outs, valley/mountain fold lines, mirrored screw-hole
pairs and labels. Seams — edges between parts, between patterns or along slits — carry a
flange on both sides with screw holes that line up when the flanges are bolted together.
"""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass, field
from typing import Callable

import numpy as np
import shapely
from shapely.geometry import Point, Polygon
from shapely.ops import unary_union

from .errors import GeometryError, InputError
from .patterns import disk_cut, partition_faces
from .polymesh import PolyTopology, check_fabricable, poly_topology
from .surface import Surface, face_corners
from .tuck import NeedsCut, PatternLayout, flatten_pattern

__all__ = ["UnfoldOptions", "Fold", "Label", "Part", "Unfolding", "unfold", "default_tuck_width",
           "fold_back_deviation", "etm_holes"]

M3_CLEARANCE = 3.4  # mm, ISO 273 medium


def default_tuck_width(thickness: float, hole: float = M3_CLEARANCE) -> float:
    """Smallest tuck that holds an M3 pair: each half holds a hole with a margin of
    max(2 thicknesses, 1 mm) to the crease and to the leg."""
    margin = max(2.0 * thickness, 1.0)
    return 4.0 * (hole / 2 + margin)


@dataclass(frozen=True)
class UnfoldOptions:
    patterns: int = 4
    parts: int = 7
    max_size: tuple[float, float] = (760.0, 700.0)
    thickness: float = 0.5
    tuck_width: float | None = None  # default: default_tuck_width(thickness)
    hole: float = M3_CLEARANCE
    max_cut_rounds: int = 200

    @property
    def min_width(self) -> float:
        return self.tuck_width if self.tuck_width is not None else default_tuck_width(self.thickness, self.hole)

    @property
    def margin(self) -> float:
        return max(2.0 * self.thickness, 1.0)


@dataclass(frozen=True)
class Fold:
    kind: str  # "valley" | "mountain"
    points: np.ndarray  # (k, 2)


@dataclass(frozen=True)
class Label:
    text: str
    at: np.ndarray  # (2,)
    height: float


@dataclass(frozen=True)
class Part:
    """One flat part, in millimetres, in its pattern's frame.

    outline : (k, 2) counter-clockwise ring; cutouts : clockwise rings (VTM holes)
    folds, screws (s, 2), labels, faces : surface face ids it holds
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

    @property
    def polygon(self) -> Polygon:
        return Polygon(self.outline, [c for c in self.cutouts])


@dataclass(frozen=True)
class Unfolding:
    surface: Surface
    patterns: tuple[PatternLayout, ...]
    parts: tuple[Part, ...]
    report: dict


def _pattern_boundary_distance(topo: PolyTopology, s: Surface, faces: np.ndarray, tucked: np.ndarray
                               ) -> tuple[dict[int, int], dict[int, list[tuple[int, int]]]]:
    """BFS distance of every vertex of a pattern to its boundary over tucked edges."""
    nv = len(s.vertices)
    face, _, _ = face_corners(s.face_offsets)
    fv = s.face_vertices
    in_pat = np.zeros(len(topo.areas), dtype=bool)
    in_pat[faces] = True
    tk = np.zeros(len(topo.edges), dtype=bool)
    tk[tucked] = True
    corners_at = np.bincount(fv, minlength=nv)
    pat = np.bincount(fv, weights=in_pat[face], minlength=nv)
    side = np.bincount(fv, weights=tk[topo.corner_edge] & in_pat[face], minlength=nv)
    bnd = np.zeros(nv, dtype=bool)
    bnd[topo.edges[topo.edge_faces[:, 1] < 0].ravel()] = True
    interior = (pat == corners_at) & (side == corners_at) & ~bnd
    adj: dict[int, list[tuple[int, int]]] = {}
    for e in tucked.tolist():
        a, b = topo.edges[e].tolist()
        adj.setdefault(a, []).append((b, e))
        adj.setdefault(b, []).append((a, e))
    dist = {int(v): 0 for v in np.unique(fv[in_pat[face]]) if not interior[v]}
    q = deque(dist)
    while q:
        a = q.popleft()
        for b, _ in adj.get(a, []):
            if b not in dist:
                dist[b] = dist[a] + 1
                q.append(b)
    return dist, adj


def _components(topo: PolyTopology, faces: np.ndarray, tucked: np.ndarray) -> list[np.ndarray]:
    """Faces of a region grouped by connection through tucked edges."""
    where = {int(f): i for i, f in enumerate(faces.tolist())}
    parent = list(range(len(faces)))

    def find(i: int) -> int:
        while parent[i] != i:
            parent[i] = parent[parent[i]]
            i = parent[i]
        return i

    for e in tucked.tolist():
        a, b = (where[int(x)] for x in topo.edge_faces[e])
        parent[find(a)] = find(b)
    roots = np.array([find(i) for i in range(len(faces))])
    return [faces[roots == r] for r in np.unique(roots)]


def _layout_with_cuts(s: Surface, topo: PolyTopology, faces: np.ndarray, opts: UnfoldOptions,
                      tucked: np.ndarray | None = None, slits: np.ndarray | None = None
                      ) -> list[tuple[PatternLayout, np.ndarray, np.ndarray, int]]:
    """Flatten one region, cutting where it cannot lie flat, until every piece lies flat
    without overlap. A vertex whose fan of faces cannot close is slit to the boundary; a
    boundary vertex whose fan spans too much gets one of its tucks cut. Cuts that split
    the region give separate patterns."""
    if tucked is None:
        tucked, slits = disk_cut(topo, faces)
    assert slits is not None
    rounds = 0
    while True:
        try:
            layout = flatten_pattern(s, topo, faces, tucked, opts.min_width)
            bad = _overlapping_vertices(s, topo, layout)
            if not bad:
                if len(faces) > 1 and not _layout_fits(s, layout, opts):
                    return _halves(s, topo, faces, tucked, opts)
                return [(layout, tucked, slits, rounds)]
            raise NeedsCut("the flattened pattern overlaps itself", bad)
        except NeedsCut as exc:
            rounds += 1
            if rounds > opts.max_cut_rounds or not exc.vertices:
                raise GeometryError(f"{exc} (faces {faces[:12].tolist()}{' ...' if len(faces) > 12 else ''})") from None
            dist, _ = _pattern_boundary_distance(topo, s, faces, tucked)
            if len(faces) > 1 and not any(dist.get(int(w), 0) > 0 for w in exc.vertices):
                # only boundary vertices fail: the region is too curved to lie flat in one
                # piece, so halve it (balanced, compact) rather than peel faces off
                return _halves(s, topo, faces, tucked, opts)
            cut = _cuts_for(topo, s, faces, tucked, exc.vertices)
            if not cut:
                raise GeometryError(f"{exc}; no tucked edge left to cut (faces {faces[:12].tolist()})") from None
            keep = ~np.isin(tucked, list(cut))
            slits = np.union1d(slits, tucked[~keep])
            tucked = tucked[keep]
            pieces = _components(topo, faces, tucked)
            if len(pieces) > 1:
                out = []
                for piece in pieces:
                    inside = np.isin(topo.edge_faces[tucked], piece).all(axis=1)
                    out += _layout_with_cuts(s, topo, piece, opts, tucked[inside],
                                             slits[np.isin(topo.edge_faces[slits], piece).any(axis=1)])
                return out


def _halves(s: Surface, topo: PolyTopology, faces: np.ndarray, tucked: np.ndarray, opts: UnfoldOptions
            ) -> list[tuple[PatternLayout, np.ndarray, np.ndarray, int]]:
    """Split a region into two balanced, compact halves along its tucked edges and lay out each."""
    allowed = np.zeros(len(topo.edges), dtype=bool)
    allowed[tucked] = True
    halves = partition_faces(topo, 2, faces=faces, allowed_edges=allowed)
    out = []
    for h in range(2):
        out += _layout_with_cuts(s, topo, np.flatnonzero(halves == h), opts)
    return out


def _layout_fits(s: Surface, layout: PatternLayout, opts: UnfoldOptions) -> bool:
    """Whether the laid-out faces and tucks, with room for seam flanges, fit ``max_size``."""
    polys = [Polygon(layout.face_polygon(s, f)) for f in layout.faces.tolist()]
    polys += [Polygon(q) for q in layout.etm]
    return _fit(unary_union(polys).buffer(opts.min_width / 2), opts.max_size)[2]


def _cuts_for(topo: PolyTopology, s: Surface, faces: np.ndarray, tucked: np.ndarray, vertices: list[int]) -> set[int]:
    """Edges to cut so the given vertices stop failing: a path to the boundary from each
    interior one; one tuck (preferably toward an interior vertex) at each boundary one."""
    dist, adj = _pattern_boundary_distance(topo, s, faces, tucked)
    cut: set[int] = set()
    inner = [w for w in vertices if dist.get(int(w), 0) > 0]
    for w in inner or vertices:  # slits from interior vertices first: they keep the pattern whole
        cur = int(w)
        if cur not in adj:
            continue
        if dist.get(cur, 0) > 0:
            while dist.get(cur, 0) > 0:  # walk down to the boundary, cutting as we go
                nxt_v, e = min(adj[cur], key=lambda be: dist.get(be[0], 1 << 30))
                cut.add(e)
                cur = nxt_v
        else:
            options = [be for be in adj[cur] if be[1] not in cut]
            if options:
                # a tuck toward an interior vertex only slits; toward the boundary it splits
                x, e = max(options, key=lambda be: (dist.get(be[0], 0), -be[1]))
                cut.add(e)
    return cut


def _overlapping_vertices(s: Surface, topo: PolyTopology, layout: PatternLayout) -> list[int]:
    """Vertices of faces/ETMs that overlap (a little slack for shared boundaries)."""
    polys, owners = [], []
    for f in layout.faces.tolist():
        polys.append(Polygon(layout.face_polygon(s, f)))
        owners.append(("f", f))
    for k, q in enumerate(layout.etm):
        polys.append(Polygon(q))
        owners.append(("e", k))
    total = sum(p.area for p in polys)
    union = unary_union(polys).area
    if total - union <= 1e-7 * total:
        return []
    tree = shapely.STRtree(polys)
    left, right = tree.query(polys, predicate="overlaps")
    verts: set[int] = set()
    fo, fv = s.face_offsets, s.face_vertices
    for i, j in zip(left.tolist(), right.tolist()):
        if i >= j or polys[i].intersection(polys[j]).area <= 1e-9 * max(polys[i].area, polys[j].area):
            continue
        for kind, ref in (owners[i], owners[j]):
            if kind == "f":
                verts.update(fv[fo[ref]:fo[ref + 1]].tolist())
            else:
                verts.update(layout.tuck_uv[ref].tolist())
    return sorted(verts)


def _fit(poly, limit: tuple[float, float]) -> tuple[float, float, bool]:
    rect = poly.minimum_rotated_rectangle
    xy = np.asarray(rect.exterior.coords)[:4]
    a, b = np.linalg.norm(xy[1] - xy[0]), np.linalg.norm(xy[2] - xy[1])
    w, h = max(a, b), min(a, b)
    lw, lh = max(limit), min(limit)
    return float(w), float(h), bool(w <= lw + 1e-9 and h <= lh + 1e-9)


def unfold(s: Surface, opts: UnfoldOptions = UnfoldOptions(), source: str | None = None,
           progress: Callable[[str], None] | None = None) -> Unfolding:
    """Cut, flatten and split a planar-faced surface into parts (see module docstring)."""
    if opts.patterns < 1 or opts.parts < 1:
        raise InputError("patterns and parts must be at least 1")
    try:
        topo = poly_topology(s)
    except InputError as exc:
        raise InputError(exc.reason, source=source, obj=exc.obj) from None
    check_fabricable(s, topo, source=source)
    for f in range(s.n_faces):
        pts = s.vertices[s.face_vertices[s.face_offsets[f]:s.face_offsets[f + 1]]]
        loc = topo.local[s.face_offsets[f]:s.face_offsets[f + 1]]
        w, h, ok = _fit(Polygon(loc).buffer(opts.min_width / 2), opts.max_size)
        if not ok:
            raise InputError(f"face needs {w:.0f} x {h:.0f} mm with its tucks, more than the "
                             f"{opts.max_size[0]:g} x {opts.max_size[1]:g} mm limit", source=source, obj=f"face {f}")
        del pts
    edge_len = np.linalg.norm(s.vertices[topo.edges[:, 1]] - s.vertices[topo.edges[:, 0]], axis=1)
    if np.median(edge_len) < opts.min_width:
        raise InputError(f"the median edge is {np.median(edge_len):.3g} long but tucks are {opts.min_width:.3g} mm "
                         "wide: is the surface in millimetres? (scale it)", source=source)
    if progress:
        progress("patterns")
    labels = partition_faces(topo, opts.patterns)
    layouts, tucked_all, slits_all, cut_rounds = [], [], [], []
    report_patterns = []
    for k in range(opts.patterns):
        faces = np.flatnonzero(labels == k)
        if progress:
            progress(f"flatten pattern {k + 1}")
        for layout, tucked, slits, rounds in _layout_with_cuts(s, topo, faces, opts):
            layouts.append(layout)
            tucked_all.append(tucked)
            slits_all.append(slits)
            cut_rounds.append(rounds)
    if progress:
        progress("parts")
    part_of = np.full(s.n_faces, -1)
    part_names: list[str] = []
    for k, (layout, tucked) in enumerate(zip(layouts, tucked_all)):
        allowed = np.zeros(len(topo.edges), dtype=bool)
        allowed[tucked] = True
        sub = partition_faces(topo, min(opts.parts, len(layout.faces)), faces=layout.faces, allowed_edges=allowed)
        for j in range(sub.max() + 1):
            part_of[sub == j] = len(part_names)
            part_names.append(f"P{k + 1}-{j + 1}")
    parts, hole_problems = _build_parts(s, topo, layouts, part_of, part_names, opts)
    # size limit, per pattern (as laid out) and per part
    for k, layout in enumerate(layouts):
        pat = unary_union([p.polygon for p in parts if p.pattern == k + 1])
        w, h, ok = _fit(pat, opts.max_size)
        report_patterns.append({
            "pattern": k + 1, "faces": int(len(layout.faces)), "tucks": int(len(layout.tucks)),
            "slits": int(len(slits_all[k])), "cut_rounds": cut_rounds[k],
            "interior_vertices": len(layout.vtms), "size_mm": [round(w, 1), round(h, 1)], "fits": ok,
            "face_area_mm2": float(topo.areas[layout.faces].sum()),
            "max_turn_deg": float(np.degrees(np.abs(layout.theta)).max(initial=0.0)),
            "closure_residual": float(max((abs(a - b) for a, b in layout.vertex_defect.values()), default=0.0)),
            "width_range_mm": [float(layout.widths.min()), float(layout.widths.max())] if len(layout.tucks) else None,
        })
        if not ok:
            raise GeometryError(
                f"pattern {k + 1} needs {w:.0f} x {h:.0f} mm, more than the {opts.max_size[0]:g} x "
                f"{opts.max_size[1]:g} mm limit (faces {layout.faces[:12].tolist()} ...); use more --patterns")
    face_area = float(topo.areas.sum())
    part_area = float(sum(p.polygon.area for p in parts))
    dev = fold_back_deviation(s, topo, layouts)
    report = {
        "faces": int(s.n_faces),
        "patterns": report_patterns,
        "parts": [{"id": p.id, "pattern": p.pattern, "faces": int(len(p.faces)),
                   "size_mm": [round(v, 1) for v in _fit(p.polygon, opts.max_size)[:2]],
                   "screws": int(len(p.screws)), "cutouts": len(p.cutouts),
                   "neighbours": p.neighbours} for p in parts],
        "tuck_width_mm": opts.min_width,
        "hole_mm": opts.hole,
        "material_overhead": (part_area - face_area) / face_area,
        "sheet_area_mm2": part_area,
        "face_area_mm2": face_area,
        "fold_back_max_deviation_mm": dev,
        "closure_residual_max": max((r["closure_residual"] for r in report_patterns), default=0.0),
        "patterns_requested": opts.patterns,
        "parts_requested": opts.parts,
        "max_size_mm": list(opts.max_size),
        "hole_problems": hole_problems[:100],
    }
    return Unfolding(s, tuple(layouts), tuple(parts), report)


def etm_holes(quad: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The screw-hole pair of an ETM (U_f, V_f, V_g, U_g): at the middle of the edge,
    halfway between the valley crease and each leg — mirror images across the valley."""
    U_f, V_f, V_g, U_g = quad
    Um, Vm = (U_f + U_g) / 2, (V_f + V_g) / 2
    mid = (Um + Vm) / 2
    leg_f, leg_g = (U_f + V_f) / 2, (U_g + V_g) / 2
    return (mid + leg_f) / 2, (mid + leg_g) / 2


def _flange(a: np.ndarray, b: np.ndarray, width: float) -> np.ndarray:
    """A chamfered strip of ``width`` on the right of a → b (outside a CCW face)."""
    d = b - a
    L = float(np.linalg.norm(d))
    dh = d / L
    r = np.array([dh[1], -dh[0]])
    c = min(width, 0.45 * L)
    return np.array([a, b, b + width * r - c * dh, a + width * r + c * dh])


def _build_parts(s: Surface, topo: PolyTopology, layouts: list[PatternLayout], part_of: np.ndarray,
                 names: list[str], opts: UnfoldOptions) -> tuple[list[Part], list[str]]:
    face, nxt, _ = face_corners(s.face_offsets)
    fo, fv = s.face_offsets, s.face_vertices
    n_parts = len(names)
    pieces: list[list[Polygon]] = [[] for _ in range(n_parts)]
    folds: list[list[Fold]] = [[] for _ in range(n_parts)]
    screws: list[list[np.ndarray]] = [[] for _ in range(n_parts)]
    seam_labels: list[list[Label]] = [[] for _ in range(n_parts)]
    neighbours: list[dict[str, int]] = [{} for _ in range(n_parts)]
    flat_of = np.zeros((len(fv), 2))
    pattern_of_face = np.full(s.n_faces, -1)
    for k, lay in enumerate(layouts):
        pattern_of_face[lay.faces] = k
        rows = np.flatnonzero(np.isin(face, lay.faces))
        flat_of[rows] = lay.flat[rows]
    for f in range(s.n_faces):
        pieces[part_of[f]].append(Polygon(flat_of[fo[f]:fo[f + 1]]))
    tucked_edge = np.zeros(len(topo.edges), dtype=bool)
    offset = opts.min_width / 4  # hole centre: midway between crease and leg of a half tuck
    text_h = max(3.0, min(6.0, opts.min_width / 2))
    for lay in layouts:
        tucked_edge[lay.tucks] = True
        for k in range(len(lay.tucks)):
            f, g = lay.tuck_faces[k]
            pf, pg = part_of[f], part_of[g]
            U_f, V_f, V_g, U_g = lay.etm[k]
            Um, Vm = (U_f + U_g) / 2, (V_f + V_g) / 2
            hole_f, hole_g = etm_holes(lay.etm[k])
            if pf == pg:
                pieces[pf].append(Polygon([U_f, V_f, V_g, U_g]))
                folds[pf] += [Fold("valley", np.array([Um, Vm])), Fold("mountain", np.array([U_f, V_f])),
                              Fold("mountain", np.array([U_g, V_g]))]
                screws[pf] += [hole_f, hole_g]
            else:  # split along the valley: a flange on each side, holes mirror images
                pieces[pf].append(Polygon([U_f, V_f, Vm, Um]))
                pieces[pg].append(Polygon([Um, Vm, V_g, U_g]))
                folds[pf].append(Fold("mountain", np.array([U_f, V_f])))
                folds[pg].append(Fold("mountain", np.array([U_g, V_g])))
                screws[pf].append(hole_f)
                screws[pg].append(hole_g)
                for a, b in ((pf, pg), (pg, pf)):
                    neighbours[a][names[b]] = neighbours[a].get(names[b], 0) + 1
                seam_labels[pf].append(Label(names[pg], (U_f + V_f) / 2 + _inward(U_f, V_f) * text_h, text_h))
                seam_labels[pg].append(Label(names[pf], (U_g + V_g) / 2 + _inward(V_g, U_g) * text_h, text_h))
    # edges between faces that are not tucked (slits and pattern seams): flanges on both sides
    ef = topo.edge_faces
    for e in np.flatnonzero((ef[:, 1] >= 0) & ~tucked_edge).tolist():
        for side in (0, 1):
            f = int(ef[e, side])
            other = int(ef[e, 1 - side])
            c = next(c for c in range(fo[f], fo[f + 1]) if topo.corner_edge[c] == e)
            a, b = flat_of[c], flat_of[nxt[c]]
            fl = _flange(a, b, opts.min_width / 2)
            p = part_of[f]
            pieces[p].append(Polygon(fl))
            folds[p].append(Fold("mountain", np.array([a, b])))
            d = (b - a) / np.linalg.norm(b - a)
            r = np.array([d[1], -d[0]])
            # the hole sits a quarter tuck out from the fold, measured from the edge's midpoint,
            # so both flanges' holes meet when they are folded back to back
            screws[p].append((a + b) / 2 + r * offset)
            neighbours[p][names[part_of[other]]] = neighbours[p].get(names[part_of[other]], 0) + 1
            seam_labels[p].append(Label(names[part_of[other]], (a + b) / 2 - r * text_h, text_h))
    parts = []
    hole_problems: list[str] = []
    for p in range(n_parts):
        geom = unary_union(pieces[p])
        if geom.geom_type != "Polygon":
            raise GeometryError(f"part {names[p]} came out in {len(getattr(geom, 'geoms', []))} pieces")
        geom = shapely.geometry.polygon.orient(geom, 1.0)
        faces_p = np.flatnonzero(part_of == p)
        big = faces_p[np.argmax(topo.areas[faces_p])]
        centre = np.asarray(Polygon(flat_of[fo[big]:fo[big + 1]]).representative_point().coords[0])
        labels = (Label(names[p], centre, text_h),) + tuple(seam_labels[p])
        pts = np.array(screws[p]) if screws[p] else np.zeros((0, 2))
        for problem in _hole_problems(geom, pts, folds[p], opts):
            hole_problems.append(f"{names[p]}: {problem}")
        parts.append(Part(
            id=names[p], pattern=int(pattern_of_face[faces_p[0]]) + 1,
            outline=np.asarray(geom.exterior.coords)[:-1],
            cutouts=tuple(np.asarray(r.coords)[:-1] for r in geom.interiors),
            folds=tuple(folds[p]), screws=pts, labels=labels, faces=faces_p, neighbours=neighbours[p]))
    return parts, hole_problems


def _inward(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    d = (b - a) / np.linalg.norm(b - a)
    return np.array([-d[1], d[0]])  # left of a → b: inside a counter-clockwise face


def _hole_problems(geom: Polygon, holes: np.ndarray, folds: list[Fold], opts: UnfoldOptions) -> list[str]:
    """Holes that are not inside the material with their margin, or too close to a crease."""
    r = opts.hole / 2
    clear = r + opts.margin * 0.999
    lines = shapely.linestrings([f.points for f in folds]) if folds else None
    out = []
    for h in holes:
        pt = Point(h)
        if not geom.contains(pt) or geom.exterior.distance(pt) < clear or any(
                ring.distance(pt) < clear for ring in geom.interiors):
            out.append(f"screw hole at ({h[0]:.1f}, {h[1]:.1f}) is closer than {clear:.2f} mm to an edge")
        elif lines is not None and float(shapely.distance(lines, pt).min()) < clear:
            out.append(f"screw hole at ({h[0]:.1f}, {h[1]:.1f}) is closer than {clear:.2f} mm to a crease")
    return out


def fold_back_deviation(s: Surface, topo: PolyTopology, layouts: list[PatternLayout]) -> float:
    """Fold the flat layout back: largest distance of a face vertex from its 3D position
    after the best rigid motion (det +1) per face, and of an ETM's folded halves from each
    other (both halves must land in the plane through their edge)."""
    fo, fv = s.face_offsets, s.face_vertices
    worst = 0.0
    for lay in layouts:
        for f in lay.faces.tolist():
            P = np.column_stack([lay.flat[fo[f]:fo[f + 1]], np.zeros(fo[f + 1] - fo[f])])
            Q = s.vertices[fv[fo[f]:fo[f + 1]]]
            Pc, Qc = P - P.mean(axis=0), Q - Q.mean(axis=0)
            U, _, Vt = np.linalg.svd(Pc.T @ Qc)
            dfix = np.sign(np.linalg.det(Vt.T @ U.T))
            Rm = Vt.T @ np.diag([1.0, 1.0, dfix]) @ U.T
            # planar point sets leave the third axis free: Rm is the proper rotation (det +1);
            # a mirrored layout shows as the flat normal landing on the back of the face
            normal_flat = Rm @ np.array([0.0, 0.0, 1.0])
            if np.dot(normal_flat, topo.normals[f]) < 0:
                worst = max(worst, float(np.linalg.norm(Qc, axis=1).max()))
            worst = max(worst, float(np.linalg.norm(Pc @ Rm.T - Qc, axis=1).max()))
        # ETM halves: folded about the axis, the two legs coincide (mirror images)
        q = lay.etm
        Um, Vm = (q[:, 0] + q[:, 3]) / 2, (q[:, 1] + q[:, 2]) / 2
        ax = (Vm - Um) / np.linalg.norm(Vm - Um, axis=1)[:, None]

        def mirror(p: np.ndarray) -> np.ndarray:
            rel = p - Um
            along = np.einsum("ij,ij->i", rel, ax)[:, None] * ax
            return Um + 2 * along - rel

        worst = max(worst, float(np.linalg.norm(mirror(q[:, 0]) - q[:, 3], axis=1).max(initial=0.0)),
                    float(np.linalg.norm(mirror(q[:, 1]) - q[:, 2], axis=1).max(initial=0.0)))
    return worst
