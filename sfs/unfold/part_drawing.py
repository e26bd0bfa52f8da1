"""A part drawn flat for the assembly sheet, from its parts.json record: outline, cut-outs,
creases, holes, the engraved labels where and as large as they are engraved, and each
crease's kind and fold angle placed where it covers no label, angle or hole.

Coordinates are the part's own millimetres (y up); the SVG's viewBox is in millimetres too,
so the same drawing is printed to fit a figure or, given its size in mm, at 1:1.
"""

from __future__ import annotations

from dataclasses import dataclass
from html import escape
from typing import Any

import numpy as np

from sfs_base.tol import ZERO

from .label_boxes import as_polygons, circle_box, label_box, place_label, text_width
from .marks import FONT

__all__ = ["PartDrawing", "part_drawing", "crease_text", "FONT_FAMILY"]

PAD = 6.0  # mm of paper round the part
#: the engraving's font first, so an engraved label is drawn as the laser writes it; the
#: label boxes (label_boxes) are measured in it too
FONT_FAMILY = f"'{FONT}', Verdana, sans-serif"
VALLEY, MOUNTAIN, CUT, HOLE, SEAM = "#0050ff", "#00a000", "#d00", "#b000b0", "#a05000"


@dataclass(frozen=True)
class PartDrawing:
    """The drawing's SVG body (everything inside ``<svg>``), its size in mm and how many
    crease labels found no free place (drawn at their best place anyway)."""

    body: str
    width: float
    height: float
    crowded: int


def crease_text(fold: dict[str, Any]) -> str:
    """A crease's label: V (valley) or M (mountain) and its fold angle from flat."""
    return f'{"V" if fold["kind"] == "valley" else "M"} {abs(float(fold.get("angle", 0.0))):.0f}°'


def _upright(angle: float) -> float:
    """A text angle (degrees) turned by half a turn if it would read upside down."""
    angle = (angle + 180.0) % 360.0 - 180.0
    return angle - 180 if angle > 90 else angle + 180 if angle <= -90 else angle


def part_drawing(part: dict[str, Any], hole: float) -> PartDrawing:
    """The drawing of one part record (see the module docstring)."""
    outline = np.asarray(part["outline"], float)
    lo, hi = outline.min(axis=0) - PAD, outline.max(axis=0) + PAD
    w, h = hi - lo
    text_h = float(np.clip(0.022 * max(w, h), 3.0, 6.0))

    def svg_xy(p: np.ndarray) -> tuple[float, float]:  # y up in the part, down in SVG
        return float(p[0] - lo[0]), float(hi[1] - p[1])

    def pts(ring: Any) -> str:
        return " ".join("{:.2f},{:.2f}".format(*svg_xy(q)) for q in np.asarray(ring, float))

    def text(t: str, at: np.ndarray, size: float, angle: float, fill: str, cls: str, weight: str = "normal") -> str:
        x, y = svg_xy(at)
        return (f'<text class="{cls}" x="{x:.2f}" y="{y:.2f}" font-size="{size:.3f}" font-weight="{weight}" '
                f'text-anchor="middle" dominant-baseline="central" fill="{fill}" '
                f'transform="rotate({-angle:.2f} {x:.2f} {y:.2f})">{escape(t)}</text>')

    out = []
    rings = [part["outline"], *part.get("cutouts", [])]
    out.append(f'<path d="{" ".join(f"M {pts(r)} Z" for r in rings)}" fill="#f3f3f3" fill-rule="evenodd" '
               f'stroke="{CUT}" stroke-width="0.5"/>')
    folds = part.get("folds", [])
    for f in folds:
        out.append(f'<polyline points="{pts(f["points"])}" fill="none" stroke="{VALLEY if f["kind"] == "valley" else MOUNTAIN}" '
                   f'stroke-width="0.45" stroke-dasharray="2,1"/>')
    obstacles: list[np.ndarray] = []
    for c in np.asarray(part.get("screws", []), float).reshape(-1, 2):
        x, y = svg_xy(c)
        out.append(f'<circle class="hole" cx="{x:.2f}" cy="{y:.2f}" r="{hole / 2:.2f}" fill="#fff" stroke="{HOLE}" '
                   f'stroke-width="0.4"/>')
        obstacles.append(circle_box(c, hole / 2 + 0.3))
    # the engraved labels stay where the laser puts them, at their own height
    for k, lb in enumerate(part.get("labels", [])):
        at, size, ang = np.asarray(lb["at"], float), float(lb.get("height", text_h)), float(lb.get("angle", 0.0))
        name = k == 0 and not lb["text"].startswith("S")
        out.append(text(lb["text"], at, size, ang, "#000" if name else SEAM, "engraved"))  # regular, as engraved
        obstacles.append(label_box(at, ang, text_width(lb["text"], size), 1.2 * size, pad=0.1 * size))
    centre = outline.mean(axis=0)
    stack = as_polygons(obstacles)
    within = np.array([lo, hi]) + np.array([[0.5, 0.5], [-0.5, -0.5]])
    crowded = 0
    for f in folds:
        p = np.asarray(f["points"], float)
        a, b = p[0], p[-1]
        d = (b - a) / max(float(np.linalg.norm(b - a)), ZERO)
        n = np.array([-d[1], d[0]])
        n = n if np.dot((a + b) / 2 - centre, n) >= 0 else -n  # first beside it away from the middle
        ang = _upright(float(np.degrees(np.arctan2(d[1], d[0]))))
        t = crease_text(f)
        # candidates: large text first, then nearer the crease, then nearer its middle, either side
        sizes = np.array([1.0, 0.75, 0.55, 0.4]) * text_h
        grid = np.array([(size, off, s, side) for size in sizes for off in (0.75, 1.5, 2.4, 3.5)
                         for s in (0.5, 0.35, 0.65, 0.2, 0.8, 0.1, 0.9) for side in (1.0, -1.0)])
        size_c = grid[:, 0]
        at = a + grid[:, 2:3] * (b - a) + (grid[:, 3] * grid[:, 1] * size_c)[:, None] * n
        cands = label_box(at, ang, np.array([text_width(t, 1.0)]) * size_c, 1.2 * size_c, 0.1 * size_c)
        k = place_label(cands, stack, within)
        if k < 0:
            crowded += 1
            k = 3 * len(cands) // 4  # the smallest size, beside the crease's middle
        stack = np.concatenate([stack, as_polygons([cands[k]])])
        m, size = at[k], float(size_c[k])
        out.append(text(t, m, size, ang, "#000", "crease"))
    return PartDrawing("".join(out), float(w), float(h), crowded)
