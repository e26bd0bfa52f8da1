"""Tabs for the seams no flange can close: a square of steel on one side of the seam, hinged
on its edge and folded flat against the back of the face across it, bolted through that
face (a lap joint, one bolt).

A seam stays bare of flanges when it is too short for a flange's mitred strip to carry a
bolt, or when a flange would lie on other steel of its part. A tab needs less: the square
is 2 × the bolt clearance on a side (the bolt in its middle keeps the hardware's clearance
from the crease and from its three cut sides), anywhere along the edge, and it lies whole on
the face across the seam (so the hole there is as clear of that face's sides) and off the
carrier's other steel. Either part may carry it; the first place found along the edge, from
its middle out, is taken. A seam that takes neither flanges nor a tab is joined by nothing, and said so.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from shapely.geometry import Polygon
from shapely.ops import unary_union

from ..surface import Surface, face_corners
from .flanges import edge_corner
from .options import UnfoldOptions
from .polymesh import PolyTopology

__all__ = ["SeamTab", "seam_tab"]

#: where along the edge a tab is tried (its middle's fraction of the free stretch), middle first
STATIONS = (0.5, 0.35, 0.65, 0.2, 0.8, 0.05, 0.95)


@dataclass(frozen=True)
class SeamTab:
    """A tab on surface edge ``edge``, carried by ``face`` and folded onto ``onto``.

    polygon : (4, 2) in the carrier's flat frame, hinge corners first (on the edge, running
    as the carrier's face runs it); hole : (2,) its bolt there; hole_onto : (2,) the same
    bolt in the flat frame of ``onto``'s part; hinge_t : (2,) where the hinge's ends lie on
    the edge, as fractions from the carrier's first corner of it
    """

    edge: int
    face: int
    onto: int
    polygon: np.ndarray
    hole: np.ndarray
    hole_onto: np.ndarray
    hinge_t: tuple[float, float]


def _onto_frame(ga: np.ndarray, gb: np.ndarray, a: np.ndarray, b: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(R (2, 2), t (2,)): the rigid motion x ↦ R x + t taking the flat segment ga → gb onto
    a → b (equal lengths: both are the one surface edge)."""
    u, w = gb - ga, b - a
    ang = np.arctan2(w[1], w[0]) - np.arctan2(u[1], u[0])
    c, s = np.cos(ang), np.sin(ang)
    R = np.array([[c, -s], [s, c]])
    return R, a - R @ ga


def seam_tab(s: Surface, topo: PolyTopology, flat: np.ndarray, e: int, steel: list[Polygon],
             opts: UnfoldOptions) -> SeamTab | None:
    """The tab that closes seam edge ``e``, or None where neither side takes one.

    flat : (Σ k, 2) every corner where its pattern put it; steel : per side of the edge (its
    first face's part, then its second's), that part's flat steel so far
    """
    _, nxt, _ = face_corners(s.face_offsets)
    fo = s.face_offsets
    clear = opts.bolt_clearance
    side_len = 2.0 * clear
    for side in (0, 1):
        f, g = int(topo.edge_faces[e, side]), int(topo.edge_faces[e, 1 - side])
        c, cg = edge_corner(topo, fo, f, e), edge_corner(topo, fo, g, e)
        a, b = flat[c], flat[nxt[c]]
        # g runs the edge the other way: its corner cg is b's vertex, the next one a's
        R, t = _onto_frame(flat[cg], flat[nxt[cg]], b, a)
        g_here = Polygon(flat[fo[g]:fo[g + 1]] @ R.T + t)  # g unfolded across the edge, beside f
        length = float(np.linalg.norm(b - a))
        free = length - side_len
        if free < 0:
            continue
        d = (b - a) / length
        out = np.array([d[1], -d[0]])  # the right of a → b: away from f, onto g
        mine = unary_union(steel[side]) if steel[side] else Polygon()
        for x in STATIONS:
            t0 = (x * free) / length
            t1 = t0 + side_len / length
            p0, p1 = a + t0 * (b - a), a + t1 * (b - a)
            square = np.array([p0, p1, p1 + side_len * out, p0 + side_len * out])
            sq = Polygon(square)
            hole = (p0 + p1) / 2 + clear * out
            # on g whole, so the hole in its middle keeps the clearance from g's sides too
            if not g_here.buffer(1e-6).covers(sq):
                continue
            if not mine.is_empty and mine.intersection(sq).area > 1e-6 * sq.area:
                continue
            return SeamTab(e, f, g, square, hole, R.T @ (hole - t), (float(t0), float(t1)))
    return None
