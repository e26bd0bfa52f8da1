"""The flaps of laid-out patterns — every tuck (folded in half) and every seam's flange
pair — and the planes they fold into (:mod:`.tuck_planes`)."""

from __future__ import annotations

import numpy as np

from ..surface import Surface, face_corners
from .bolts import flange
from .flanges import edge_corner, seam_flanges
from .options import UnfoldOptions
from .polymesh import PolyTopology
from .tuck import PatternLayout, etm_halves
from .tuck_planes import Flap, Planes, choose_planes

__all__ = ["flat_corners", "tucked_edges", "pattern_flaps", "flap_planes"]


def flat_corners(s: Surface, layouts: list[PatternLayout]) -> tuple[np.ndarray, np.ndarray]:
    """(Σ k, 2) every corner where its pattern put it; (f,) the pattern of every face."""
    face, _, _ = face_corners(s.face_offsets)
    flat = np.zeros((len(s.face_vertices), 2))
    pattern_of_face = np.full(s.n_faces, -1)
    for k, lay in enumerate(layouts):
        pattern_of_face[lay.faces] = k
        rows = np.flatnonzero(np.isin(face, lay.faces))
        flat[rows] = lay.flat[rows]
    return flat, pattern_of_face


def tucked_edges(topo: PolyTopology, layouts: list[PatternLayout]) -> np.ndarray:
    """(e,) bool: the surface edges some pattern tucks."""
    tucked_edge = np.zeros(len(topo.edges), dtype=bool)
    for lay in layouts:
        tucked_edge[lay.tucks] = True
    return tucked_edge


def pattern_flaps(s: Surface, topo: PolyTopology, layouts: list[PatternLayout], flat: np.ndarray,
                  flanged: list[int], width: float) -> list[Flap]:
    """Every tuck of the layouts (its first half: the fold puts the second onto it) and one
    flange of every ``flanged`` seam edge, ``width`` deep; ``flat`` (Σ k, 2) the corners."""
    _, nxt, _ = face_corners(s.face_offsets)
    fo, fv = s.face_offsets, s.face_vertices
    flaps: list[Flap] = []
    for lay in layouts:
        for k in range(len(lay.tucks)):
            half, _ = etm_halves(lay, k)
            u, v = (int(x) for x in lay.tuck_uv[k])
            flaps.append((int(lay.tucks[k]), half[0], half[1], u, v, (half[2] + half[3]) / 2, half))
    for e in flanged:
        c = edge_corner(topo, fo, int(topo.edge_faces[e, 0]), e)
        fl = flange(flat[c], flat[nxt[c]], width)
        flaps.append((e, flat[c], flat[nxt[c]], int(fv[c]), int(fv[nxt[c]]), fl.mean(axis=0), fl))
    return flaps


def flap_planes(s: Surface, topo: PolyTopology, layouts: list[PatternLayout], part_of: np.ndarray,
                opts: UnfoldOptions, start: dict[int, float] | None = None) -> Planes:
    """The plane every tuck and seam flange pair of the laid-out patterns folds into, searched
    from ``start`` (edge → fraction; halfway elsewhere), and those that still run into other
    steel; ``part_of`` (f,) int gives every face's part. With ``opts.flap_planes`` "halfway"
    nothing is searched, but what crosses there is still found."""
    flat, _ = flat_corners(s, layouts)
    flanged, _ = seam_flanges(s, topo, layouts, flat, tucked_edges(topo, layouts), part_of, opts)
    flaps = pattern_flaps(s, topo, layouts, flat, flanged, opts.min_width / 2)
    if opts.flap_planes != "chosen":
        return choose_planes(s, topo, flaps, opts.thickness, sweeps=0)
    return choose_planes(s, topo, flaps, opts.thickness, start=start)
