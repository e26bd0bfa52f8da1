"""Turning a part into laser contours with a material profile.

- **Kerf**: the outline is offset out and cut-outs and holes in by half a kerf (mitre
  joins); fold lines are never offset.
- **Holes**: screw centres become circles of the profile's diameter.
- **Perforation** (the paper's dash-line folds): slots of (1 − ρ)·p and bridges of ρ·p
  along every fold, a bridge at both ends, no slot within the clearance of a cut contour;
  slots under twice the kerf wide are one pass (as wide as the kerf), wider ones closed
  contours traced round.
- **Engraving**: labels as glyph outlines (matplotlib's text paths).
Features the profile cannot make (a hole or slot below the minimum feature, a bridge
shorter than the kerf, a cut-out that vanishes under the kerf) are rejected by name.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np
import shapely
from shapely.geometry import LineString, Point, Polygon
from shapely.ops import unary_union

from profiles import MaterialProfile, Operation, Perforation
from sfs_base.errors import InputError

from .parts import CamPart

__all__ = ["Contour", "PreparedPart", "prepare_part", "perforate", "hole_contour", "with_tabs", "OPS", "KIND_ORDER", "STAGE"]

#: operations, in cutting order within a part
OPS = ("engrave", "hole", "perforate", "cutout", "outline")
KIND_ORDER = {k: i for i, k in enumerate(OPS)}
#: the stages a part is cut in: engraving while nothing can move it yet, then every inner
#: feature (holes, perforations, cut-outs) in one route, then the outline that frees it
STAGE = {"engrave": 0, "hole": 1, "perforate": 1, "cutout": 1, "outline": 2}


@dataclass(frozen=True)
class Contour:
    """One laser path: ``kind`` in :data:`OPS`; closed rings do not repeat their first point."""

    kind: str
    points: np.ndarray  # (k, 2)
    closed: bool
    part: str
    # (k,) closed or (k-1,) open, bool: segment k is moved with the laser off (bridges, tabs)
    segments_off: np.ndarray | None = None
    lead_in: np.ndarray | None = None  # (2,): pierce here and cut to points[0] first
    overcut: float = 0.0  # mm cut again past the start of a closed ring, so it surely closes
    fold: str = ""  # a perforation's fold: "valley" | "mountain"
    circle: tuple[float, float, float] | None = None  # a hole's exact circle (cx, cy, r) as cut
    setting: Operation | None = None  # its own laser settings (a calibration coupon's), else its op's

    @property
    def op(self) -> str:
        return {"engrave": "engrave", "perforate": "perforate"}.get(self.kind, "cut")

    @property
    def start(self) -> np.ndarray:
        """Where the beam goes on."""
        return self.points[0] if self.lead_in is None else self.lead_in

    def path(self) -> tuple[np.ndarray, np.ndarray]:
        """The polyline the head follows, (m, 2), and per segment whether the laser is off,
        (m − 1,): the lead-in, the contour (a ring back to its start), then the overcut."""
        pts = np.vstack([self.points, self.points[:1]]) if self.closed else self.points
        off = (self.segments_off if self.segments_off is not None
               else np.zeros(len(pts) - 1, dtype=bool)).astype(bool)
        if self.closed and self.overcut > 0 and len(pts) > 2:
            seg = np.linalg.norm(np.diff(pts, axis=0), axis=1)
            cum = np.concatenate([[0.0], np.cumsum(seg)])
            reach = min(self.overcut, 0.5 * cum[-1])
            k = int(np.searchsorted(cum, reach, side="left"))  # the ring's points before the end
            extra = list(pts[1:k])
            end = np.array([np.interp(reach, cum, pts[:, 0]), np.interp(reach, cum, pts[:, 1])])
            extra.append(end)
            pts = np.vstack([pts, np.array(extra)])
            off = np.concatenate([off, off[:len(extra)]])  # retrace with the ring's own tabs
        if self.lead_in is not None:
            pts = np.vstack([self.lead_in, pts])
            off = np.concatenate([[False], off])
        return pts, off

    def circle_entry(self) -> tuple[np.ndarray, float, bool]:
        """A contour cut as its ``circle``: the point it is entered at on the circle (2,)
        (towards its first vertex), that point's angle about the centre (rad), and whether
        the ring runs clockwise (G2)."""
        cx, cy, r = self.circle  # type: ignore[misc]
        p = self.points
        u = (p[0] - (cx, cy)) / np.linalg.norm(p[0] - (cx, cy))
        area = float(np.sum(p[:, 0] * np.roll(p[:, 1], -1) - np.roll(p[:, 0], -1) * p[:, 1]))
        return np.array([cx + r * u[0], cy + r * u[1]]), float(np.arctan2(u[1], u[0])), area < 0

    def length(self, lit_only: bool = True) -> float:
        pts, off = self.path()
        seg = np.linalg.norm(np.diff(pts, axis=0), axis=1)
        return float(seg[~off].sum() if lit_only else seg.sum())


@dataclass(frozen=True)
class PreparedPart:
    """A part with the profile applied: its kerfed outline for nesting and every laser
    contour in cutting order (part-local mm); ``area`` is the material's in mm²."""

    id: str
    nest_shape: Polygon  # the kerfed outline (no holes), what nesting places
    contours: tuple[Contour, ...]
    area: float

    @property
    def cutouts(self) -> list[Polygon]:
        """The cut-outs as cut (kerf taken off): scrap once cut, room for part-in-part."""
        return [Polygon(c.points) for c in self.contours if c.kind == "cutout"]

    @property
    def material(self) -> Polygon:
        """The part as it leaves the sheet: the kerfed outline less its cut-outs and holes."""
        return Polygon(self.nest_shape.exterior, [c.points for c in self.contours if c.kind in ("cutout", "hole")])


def _ring(geom) -> np.ndarray:
    return np.asarray(geom.coords)[:-1]


def _circle(c: np.ndarray, r: float, tol: float = 0.005) -> np.ndarray:
    """A polygon with chords within ``tol`` of the circle and the circle's exact area."""
    n = max(16, int(np.ceil(np.pi / np.arccos(max(1 - tol / r, -1.0)))))
    a = np.linspace(0, 2 * np.pi, n, endpoint=False)
    k = np.sqrt((2 * np.pi / n) / np.sin(2 * np.pi / n))
    return c + r * k * np.stack([np.cos(a), np.sin(a)], axis=1)


def hole_contour(centre: np.ndarray, diameter: float, kerf: float, part: str, overcut: float = 0.0) -> Contour:
    """A hole of ``diameter`` at ``centre`` (2,): the beam's path half a kerf inside it,
    clockwise, with its exact circle for the arcs and the CIRCLE entities."""
    r = diameter / 2 - kerf / 2
    return Contour("hole", _circle(centre, r)[::-1], True, part, overcut=overcut,
                   circle=(float(centre[0]), float(centre[1]), float(r)))


def with_tabs(ring: np.ndarray, n: int, width: float) -> tuple[np.ndarray, np.ndarray]:
    """A closed ring (k, 2) with ``n`` uncut tabs of ``width`` spread evenly along it, kept
    off the corners where possible: (points (k', 2), segments_off (k',))."""
    closed = np.vstack([ring, ring[:1]])
    seg = np.linalg.norm(np.diff(closed, axis=0), axis=1)
    cum = np.concatenate([[0.0], np.cumsum(seg)])
    total = cum[-1]
    if n * width * 2 > total:
        raise InputError(f"{n} tabs of {width} mm do not fit a {total:.1f} mm outline")
    spacing = total / n
    # the phase that keeps the tabs farthest from any corner
    phases = np.linspace(0.0, spacing, 64, endpoint=False)
    centres = phases[:, None] + spacing * np.arange(n)[None, :]
    d = np.abs(centres[:, :, None] - cum[None, None, :]).min(axis=2).min(axis=1)
    mids = phases[int(np.argmax(d))] + spacing * np.arange(n)
    cuts = np.sort(np.concatenate([mids - width / 2, mids + width / 2]) % total)
    at = np.unique(np.concatenate([cum[:-1], cuts]))
    pts = np.stack([np.interp(at, cum, closed[:, 0]), np.interp(at, cum, closed[:, 1])], axis=1)
    nxt = np.append(at[1:], total)
    mid = (at + nxt) / 2
    off = (np.abs((mid[:, None] - mids[None, :] + total / 2) % total - total / 2) < width / 2).any(axis=1)
    return pts, off


def perforate(line: np.ndarray, keep_out, perf: Perforation, kerf: float, part: str,
              within: Polygon | None = None) -> list[Contour]:
    """Dash-line contours along a fold polyline, clear of ``keep_out`` (a shapely area) and,
    given ``within`` (the part), only where the line crosses it: a crease never perforates
    the sheet beyond its part's outline."""
    free = LineString(line) if within is None else LineString(line).intersection(within)
    free = free.difference(keep_out) if keep_out is not None else free
    pieces = [g for g in shapely.get_parts(free) if g.geom_type == "LineString" and not g.is_empty]
    out: list[Contour] = []
    s, b, p = perf.slot, perf.bridge, perf.period
    for piece in pieces:
        L = piece.length
        n = int(np.floor((L - b) / p))
        if n < 1:
            continue
        end = (L - n * p + b) / 2  # end bridges, each at least one bridge long
        starts = end + np.arange(n) * p
        # the beam adds half a kerf at both ends of a slot: program it shorter
        a0, a1 = starts + kerf / 2, starts + s - kerf / 2
        # a slot is traced round only when its two sides can be a kerf apart: narrower, the
        # loop would run back over its own cut (a 0.05 mm dash with a 0.04 mm kerf is a loop
        # 0.01 mm wide, four times the path): one pass, the slot the kerf wide
        if perf.dash_width < 2 * kerf:
            dists = np.ravel(np.column_stack([a0, a1]))
            pts = np.array([piece.interpolate(d).coords[0] for d in dists])
            off = np.zeros(len(pts) - 1, dtype=bool)
            off[1::2] = True  # bridges between slots: head keeps moving with the laser off
            out.append(Contour("perforate", pts, False, part, off))
        else:
            for d0, d1 in zip(a0, a1):
                seg = LineString([piece.interpolate(d0), piece.interpolate(d1)])
                slot = seg.buffer((perf.dash_width - kerf) / 2, cap_style="flat", join_style="mitre")
                if not slot.is_empty:
                    out.append(Contour("perforate", _ring(slot.exterior), True, part))
    return out


def _glyphs(text: str, at: np.ndarray, height: float, part: str, angle_deg: float = 0.0) -> list[Contour]:
    from matplotlib.font_manager import FontProperties
    from matplotlib.textpath import TextPath

    path = TextPath((0, 0), text, size=height, prop=FontProperties(family="DejaVu Sans"))
    polys = [q for q in map(np.asarray, path.to_polygons(closed_only=True)) if len(q) >= 4]
    if not polys:
        return []
    allp = np.vstack(polys)
    centre = (allp.min(axis=0) + allp.max(axis=0)) / 2
    c, s = np.cos(np.radians(angle_deg)), np.sin(np.radians(angle_deg))
    R = np.array([[c, -s], [s, c]])
    return [Contour("engrave", (q[:-1] - centre) @ R.T + at, True, part) for q in polys]


def prepare_part(part: CamPart, profile: MaterialProfile) -> PreparedPart:
    """Contours of one part (see module docstring)."""
    kerf = profile.kerf
    half = kerf / 2
    name = f"part {part.id}"
    poly = part.polygon
    contours: list[Contour] = []
    outer = Polygon(poly.exterior).buffer(half, join_style="mitre")
    ring = _ring(shapely.geometry.polygon.orient(outer, 1.0).exterior)
    if profile.tabs:
        ring, off = with_tabs(ring, profile.tabs, profile.tab_width)
        contours.append(Contour("outline", ring, True, part.id, segments_off=off, overcut=profile.overcut))
    else:
        contours.append(Contour("outline", ring, True, part.id, overcut=profile.overcut))
    cut_lines = [poly.exterior]
    for i, ring in enumerate(poly.interiors):
        inner = Polygon(ring).buffer(-half, join_style="mitre")
        if inner.is_empty or inner.geom_type != "Polygon" or min(
                inner.bounds[2] - inner.bounds[0], inner.bounds[3] - inner.bounds[1]) < profile.min_feature:
            raise InputError(f"cut-out {i} is smaller than the {profile.min_feature} mm minimum feature "
                             f"once the kerf is taken off", obj=name)
        contours.append(Contour("cutout", _ring(shapely.geometry.polygon.orient(inner, -1.0).exterior), True, part.id,
                                overcut=profile.overcut))
        cut_lines.append(ring)
    r = profile.hole_diameter / 2
    if profile.hole_diameter - kerf < profile.min_feature:
        raise InputError(f"screw holes of {profile.hole_diameter} mm are below the minimum feature with a "
                         f"{kerf} mm kerf", obj=name)
    for c in part.screws:
        if not poly.contains(Point(c)):
            raise InputError(f"screw hole at ({c[0]:.1f}, {c[1]:.1f}) is outside the part", obj=name)
        contours.append(hole_contour(c, profile.hole_diameter, kerf, part.id, profile.overcut))
        cut_lines.append(Point(c).buffer(r, 32).exterior)
    for perf in (profile.valley, profile.mountain):
        if perf.bridge < kerf:
            raise InputError(f"perforation bridges of {perf.bridge:.3f} mm are shorter than the {kerf} mm kerf",
                             obj=f"profile {profile.name}")
        if perf.slot <= kerf:
            raise InputError(f"perforation slots of {perf.slot:.3f} mm vanish under the {kerf} mm kerf",
                             obj=f"profile {profile.name}")
    for kind, perf in (("valley", profile.valley), ("mountain", profile.mountain)):
        keep_out = unary_union([g.buffer(perf.clearance + half) for g in cut_lines])
        for f in part.folds:
            if f.kind == kind:
                contours += [replace(c, fold=kind) for c in perforate(f.points, keep_out, perf, kerf, part.id, poly)]
    for lb in part.labels:
        contours += _glyphs(lb.text, lb.at, lb.height, part.id, lb.angle)
    return PreparedPart(part.id, outer, tuple(contours), float(poly.area))
