"""Folded views for the assembly sheet, as SVG: the parts folded from parts.json, projected
orthographically and painted far to near, each part in its overview colour, its name on
top where no other name is.

Vector, so they print sharp; one per building step (the part added highlighted, the parts
already built grey) costs a projection and a sort, not a 3D plot.
"""

from __future__ import annotations

from html import escape

import numpy as np

from .label_boxes import as_polygons, label_box, place_label, text_width
from .part_drawing import FONT_FAMILY

__all__ = ["VIEW", "view_basis", "folded_view_svg", "BUILT_GREY"]

VIEW = (38.0, -58.0)  # (elevation, azimuth) in degrees, as the PNG previews
BUILT_GREY = "#e4e4e4"  # parts already built, in a step's view


def view_basis(elev: float, azim: float) -> np.ndarray:
    """(3, 3) rows: screen right, screen up, and towards the viewer, for a camera at
    ``elev`` degrees above the xy plane and ``azim`` degrees round z."""
    e, a = np.radians(elev), np.radians(azim)
    toward = np.array([np.cos(e) * np.cos(a), np.cos(e) * np.sin(a), np.sin(e)])
    right = np.array([-np.sin(a), np.cos(a), 0.0])
    return np.array([right, np.cross(toward, right), toward])


def _shade(hex_colour: str, factor: float) -> str:
    rgb = np.array([int(hex_colour[i:i + 2], 16) for i in (1, 3, 5)], float) * factor
    return "#" + "".join(f"{int(round(c)):02x}" for c in np.clip(rgb, 0, 255))


def folded_view_svg(polys: dict[str, list[tuple[str, np.ndarray]]], colours: dict[str, str], names: dict[str, str],
                    shown: list[str] | None = None, highlight: str | None = None, frame: list[str] | None = None,
                    caption: str = "", name_size: float = 0.035) -> str:
    """An ``<svg>`` of the parts ``shown`` (default all) of ``polys`` (part id → (kind, (k, 3))
    polygons), framed on the parts ``frame`` (default all) so that every step of a pattern
    has the same frame. With ``highlight``, that part is in its colour and the others grey;
    otherwise each is in its own. Every shown part's name is drawn on top, moved off the
    others' where they would overlap, at ``name_size`` of the frame's span."""
    basis = view_basis(*VIEW)
    shown = list(polys) if shown is None else shown
    frame_pts = np.vstack([P for pid in (frame or list(polys)) for _, P in polys[pid]]) @ basis.T
    lo, hi = frame_pts[:, :2].min(axis=0), frame_pts[:, :2].max(axis=0)
    span = float((hi - lo).max()) or 1.0
    pad = 0.04 * span
    lo, hi = lo - pad, hi + pad
    w, h = hi - lo
    items = []
    for pid in shown:
        base = colours[pid] if highlight in (None, pid) else BUILT_GREY
        for kind, P in polys[pid]:
            q = P @ basis.T
            n = np.cross(P[1] - P[0], P[2] - P[0]) if len(P) >= 3 else np.zeros(3)
            nn = float(np.linalg.norm(n))
            lit = 0.72 + 0.28 * (abs(float(n @ basis[2])) / nn if nn > 0 else 1.0)
            fill = _shade(base, lit * (1.0 if kind == "face" else 0.72))
            items.append((float(q[:, 2].mean()), q[:, :2], fill))
    items.sort(key=lambda t: t[0])  # far first: the painter's order
    out = [f'<svg class="folded" viewBox="0 0 {w:.2f} {h:.2f}" xmlns="http://www.w3.org/2000/svg" '
           f'font-family="{FONT_FAMILY}">']
    if caption:
        out.append(f"<title>{escape(caption)}</title>")
    stroke = 0.0015 * span
    for _, xy, fill in items:
        pts = " ".join(f"{x - lo[0]:.2f},{hi[1] - y:.2f}" for x, y in xy)
        out.append(f'<polygon points="{pts}" fill="{fill}" stroke="#333" stroke-width="{stroke:.2f}" '
                   f'stroke-linejoin="round"/>')
    size = name_size * span
    placed: list[np.ndarray] = []
    for pid in shown:
        faces = [P for kind, P in polys[pid] if kind == "face"] or [P for _, P in polys[pid]]
        c = (np.vstack(faces) @ basis.T)[:, :2].mean(axis=0)
        c = np.array([c[0] - lo[0], hi[1] - c[1]])  # SVG coordinates, y down
        text = names[pid]
        bold = pid == highlight or highlight is None
        bw, bh = text_width(text, size) * (1.1 if bold else 1.0), 1.25 * size
        steps = np.vstack([np.zeros(2)] + [r * np.array([np.cos(t), np.sin(t)]) for r in (1.0, 2.0, 3.0)
                                           for t in np.arange(8) * np.pi / 4])
        boxes = label_box(c + steps * bh, 0.0, np.full(len(steps), bw), np.full(len(steps), bh), 0.1 * size)
        k = place_label(boxes, as_polygons(placed), within=np.array([[0.0, 0.0], [w, h]]))
        k = max(k, 0)
        placed.append(boxes[k])
        at = c + steps[k] * bh
        weight = "bold" if bold else "normal"
        out.append(f'<text class="name" x="{at[0]:.2f}" y="{at[1]:.2f}" font-size="{size:.2f}" font-weight="{weight}" '
                   f'text-anchor="middle" dominant-baseline="central" fill="#000" stroke="#fff" '
                   f'stroke-width="{0.18 * size:.2f}" paint-order="stroke">{escape(text)}</text>')
    out.append("</svg>")
    return "".join(out)
