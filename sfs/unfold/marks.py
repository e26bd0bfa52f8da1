"""What is engraved on a part for the folder: the id of every seam along its edge (the same
id on both sides of the cut), a letter at every crease saying which way it folds (V valley,
M mountain, seen from the engraved side), and the part's name with "UP" on the engraved side.

Each mark is a box of its text's real extent (the font the laser engraves,
:mod:`cam.prepare`), tried at a few places, sizes and wordings until it lies inside the part
and clear of every crease, hole and mark already placed; what finds no room is reported.
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass
from functools import lru_cache
from typing import TYPE_CHECKING, Iterator

import numpy as np
import shapely
from shapely.geometry import LineString, Polygon

from sfs_base.tol import ZERO

if TYPE_CHECKING:
    from matplotlib.ft2font import FT2Font

__all__ = ["MarkRequest", "text_extent", "place_marks", "mark_box", "FONT"]

#: the font of the engraved text (cam.prepare draws the same glyphs)
FONT = "DejaVu Sans"


def _extent_by_path(text: str) -> tuple[float, float]:
    """The extent of the glyph outlines' vertices, from matplotlib's TextPath."""
    from matplotlib.font_manager import FontProperties
    from matplotlib.textpath import TextPath

    path = TextPath((0, 0), text, size=1.0, prop=FontProperties(family=FONT))
    v = path.vertices
    if len(v) == 0:
        return 0.0, 0.0
    return float(np.ptp(v[:, 0])), float(np.ptp(v[:, 1]))


_GLYPH_BOXES: dict[int, tuple[float, float, float, float] | None] = {}


#: characters whose layout in the font is pairwise: each glyph sits where the one before
#: it plus their advance and kerning put it (no ligatures or contextual shaping among them),
#: so a string of them is laid out from cached pairs (test_marks holds this to TextPath's)
PAIRWISE = frozenset("0123456789ABCDEFGHIJKLMNOPQRSTUVWXYZ -.")


def _font() -> "FT2Font":
    """The engraving font, at TextPath's size (set on every call: the font object is shared
    with whatever else draws text in it)."""
    from matplotlib.font_manager import FontProperties
    from matplotlib.textpath import text_to_path

    return text_to_path._get_font(FontProperties(family=FONT))  # type: ignore[attr-defined]  # private; guarded


def _glyph_box(font: "FT2Font", index: int) -> tuple[float, float, float, float] | None:
    if index not in _GLYPH_BOXES:
        from matplotlib.ft2font import LoadFlags

        font.load_glyph(index, flags=LoadFlags.NO_HINTING)  # type: ignore[arg-type]  # a glyph index
        verts, _ = font.get_path()
        _GLYPH_BOXES[index] = ((float(verts[:, 0].min()), float(verts[:, 1].min()), float(verts[:, 0].max()),
                                float(verts[:, 1].max())) if len(verts) else None)
    return _GLYPH_BOXES[index]


@lru_cache(maxsize=None)
def _laid_out(text: str) -> tuple[tuple[float, float, int], ...] | None:
    """(x, y, glyph index) of every glyph of ``text`` as the font's shaper lays it out; None
    where a glyph comes from a fallback font. Strings of :data:`PAIRWISE` characters are
    put together from their pairs' layouts (shaping a string costs a quarter millisecond)."""
    from matplotlib.ft2font import LoadFlags

    if len(text) > 2 and PAIRWISE.issuperset(text):
        pairs = [_laid_out(a + b) for a, b in zip(text, text[1:])]
        if all(pair is not None and len(pair) == 2 for pair in pairs):
            out = list(pairs[0])  # type: ignore[arg-type]
            for (xa, ya, _), (xb, yb, g) in pairs[1:]:  # type: ignore[misc]
                out.append((out[-1][0] + (xb - xa), out[-1][1] + (yb - ya), g))
            return tuple(out)
    font = _font()
    items = list(font._layout(text, LoadFlags.NO_HINTING))
    if any(item.ft_object is not font for item in items):
        return None  # a glyph from a fallback font
    return tuple((float(item.x), float(item.y), int(item.glyph_index)) for item in items)


def _extent_by_glyphs(text: str) -> tuple[float, float] | None:
    """The same extent from the laid-out glyphs' boxes, each glyph's outline read once
    (TextPath builds every string's whole path: five times slower); None where the layout
    is not the one font's alone or this matplotlib has no glyph layout to ask."""
    from matplotlib.textpath import text_to_path

    glyphs = _laid_out(text)
    if glyphs is None:
        return None
    font = _font()
    lo, hi = [np.inf, np.inf], [-np.inf, -np.inf]
    for x, y, index in glyphs:
        box = _glyph_box(font, index)
        if box is not None:
            lo = [min(lo[0], x + box[0]), min(lo[1], y + box[1])]
            hi = [max(hi[0], x + box[2]), max(hi[1], y + box[3])]
    if lo[0] == np.inf:
        return 0.0, 0.0
    scale = 1.0 / text_to_path.FONT_SCALE  # scaled before the extent is taken, as TextPath does
    return hi[0] * scale - lo[0] * scale, hi[1] * scale - lo[1] * scale


@lru_cache(maxsize=65536)
def _extent_at_1mm(text: str) -> tuple[float, float]:
    if "$" not in text:  # no mathtext
        try:
            fast = _extent_by_glyphs(text)
        except (AttributeError, TypeError):  # an older matplotlib: no glyph layout to ask
            fast = None
        if fast is not None:
            return fast
    return _extent_by_path(text)


def text_extent(text: str, height: float) -> tuple[float, float]:
    """Width and height in mm of the engraved glyphs of ``text`` at font size ``height``."""
    w, h = _extent_at_1mm(text)
    return w * height, h * height


def mark_box(text: str, at: np.ndarray, height: float, angle: float, pad: float = 0.0) -> Polygon:
    """The rectangle the glyphs of ``text`` fill, centred at ``at``, turned by ``angle`` rad."""
    w, h = text_extent(text, height)
    d = np.array([np.cos(angle), np.sin(angle)])
    n = np.array([-d[1], d[0]])
    a, b = w / 2 + pad, h / 2 + pad
    return Polygon([at - a * d - b * n, at + a * d - b * n, at + a * d + b * n, at - a * d + b * n])


def _mark_boxes(marks: list[tuple[str, np.ndarray, float]], angle: float) -> np.ndarray:
    """(c,) object array: :func:`mark_box` of each (text, centre, height), at one turn,
    corner for corner the same, made in one call."""
    ext = np.array([text_extent(text, h) for text, _, h in marks])
    d = np.array([np.cos(angle), np.sin(angle)])
    n = np.array([-d[1], d[0]])
    a, b = ext[:, :1] / 2, ext[:, 1:] / 2
    at = np.array([c for _, c, _ in marks], float)
    corners = np.stack([at - a * d - b * n, at + a * d - b * n, at + a * d + b * n, at - a * d + b * n], axis=1)
    return shapely.polygons(corners)


@dataclass(frozen=True)
class MarkRequest:
    """A mark to place: its wordings (best first), the point and direction of the line it
    runs along (2,), the side it goes (unit normal (2,); zero: centred on the point), its
    font size, and how far along the line it may slide (mm either way); optionally more
    points to try, and whether a wording is worth more than a size (a name's "UP" is)."""

    texts: tuple[str, ...]
    anchor: np.ndarray
    direction: np.ndarray
    normal: np.ndarray
    height: float
    slide: float = 0.0
    both_sides: bool = False
    anchors: tuple[np.ndarray, ...] = ()  # more points (2,) to try, after ``anchor``
    wording_first: bool = False  # every size of the fullest wording before a shorter one


def _upright(d: np.ndarray) -> np.ndarray:
    """The direction, or its reverse, whose text does not read upside down."""
    return -d if d[0] < -ZERO or (abs(d[0]) <= ZERO and d[1] < 0) else d


def _candidates(rq: MarkRequest, d: np.ndarray, clearance: float, min_height: float
                ) -> Iterator[tuple[str, np.ndarray, float]]:
    """(text, centre, height) to try for one request, the best first: full size before
    smaller, the fullest wording before shorter (or, ``wording_first``, every size of it
    first), the anchor before the others and before sliding along."""
    heights = [h for h in sorted({rq.height, 0.8 * rq.height, 0.65 * rq.height, min_height}, reverse=True)
               if h >= min_height]
    order = ([(text, h) for text in rq.texts for h in heights] if rq.wording_first
             else [(text, h) for h in heights for text in rq.texts])
    for text, height in order:
        th = text_extent(text, height)[1]
        away = [th / 2 + 1.5 * clearance, th / 2 + 3 * clearance] if rq.normal.any() else [0.0]
        for anchor in (rq.anchor, *rq.anchors):
            for t in [0.0] + [s * f * rq.slide for f in (0.5, 1.0) for s in (1.0, -1.0)]:
                for off in away:
                    for side in ((1.0, -1.0) if rq.both_sides else (1.0,)):
                        yield text, anchor + t * d + side * off * rq.normal, height


def place_marks(outline: Polygon, creases: list[np.ndarray], holes: np.ndarray, hole_radius: float,
                requests: list[MarkRequest], clearance: float, min_height: float = 2.0
                ) -> tuple[list[tuple[str, np.ndarray, float, float]], list[int]]:
    """Place every request (see module docstring), in order.

    outline : the part; creases : (k, 2) polylines; holes : (s, 2) centres.
    Returns the placed marks (text, centre, height, angle in rad) and the indices of the
    requests that found no room.
    """
    # what marks keep clear of, as a tree of separate shapes: a union of hundreds costs more
    # than every query against them
    keep_out = np.concatenate([
        shapely.buffer(np.array([LineString(c) for c in creases], dtype=object), clearance),
        shapely.buffer(shapely.points(np.asarray(holes, float).reshape(-1, 2)), hole_radius + clearance, quad_segs=16)])
    tree = shapely.STRtree(keep_out)
    inside = outline.buffer(-clearance)
    shapely.prepare(inside)
    placed: list[Polygon] = []
    bounds = np.zeros((len(requests), 4))  # of the placed marks: a cheap first test before shapely's
    out: list[tuple[str, np.ndarray, float, float]] = []
    missing: list[int] = []
    for i, rq in enumerate(requests):
        d = _upright(rq.direction / np.linalg.norm(rq.direction))
        angle = float(np.arctan2(d[1], d[0]))
        hit = _first_free(_candidates(rq, d, clearance, min_height), angle, inside, tree, placed,
                          bounds[:len(placed)])
        if hit is None:
            missing.append(i)
            continue
        text, at, h, box = hit
        placed.append(box.buffer(clearance / 2))
        bounds[len(placed) - 1] = placed[-1].bounds
        out.append((text, at, h, angle))
    return out, missing


def _first_free(candidates: Iterator[tuple[str, np.ndarray, float]], angle: float, inside: Polygon,
                tree: shapely.STRtree, placed: list[Polygon], bounds: np.ndarray
                ) -> tuple[str, np.ndarray, float, Polygon] | None:
    """The first candidate whose box lies ``inside``, meets nothing in ``tree`` and no
    ``placed`` mark (``bounds`` (p, 4) theirs), with its box; tested a growing chunk at a
    time, in one array call per test (one by one, shapely's calls cost more than the tests)."""
    size = 4
    while True:
        chunk = list(itertools.islice(candidates, size))
        if not chunk:
            return None
        boxes = _mark_boxes(chunk, angle)
        ok = shapely.contains(inside, boxes)
        q, _ = tree.query(boxes, predicate="intersects")
        ok[q] = False
        if len(placed) and ok.any():
            lo, hi = shapely.bounds(boxes).reshape(-1, 2, 2).transpose(1, 0, 2)
            c, j = np.nonzero((bounds[None, :, 0] <= hi[:, None, 0]) & (bounds[None, :, 2] >= lo[:, None, 0])
                              & (bounds[None, :, 1] <= hi[:, None, 1]) & (bounds[None, :, 3] >= lo[:, None, 1])
                              & ok[:, None])
            if len(c):
                meets = shapely.intersects(boxes[c], np.array(placed, dtype=object)[j])
                ok[c[meets]] = False
        first = np.flatnonzero(ok)
        if len(first):
            text, at, h = chunk[int(first[0])]
            return text, at, h, boxes[int(first[0])]
        size *= 2
