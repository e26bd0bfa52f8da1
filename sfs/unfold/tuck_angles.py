"""The paper's tuck-angle condition, measured on the laid-out tucks.

At a surface vertex w every tucked edge (w, x) has an ETM whose corner at w makes a *tuck
angle* β between its leg (the edge's copy, toward x) and its base (the VTM's side, toward
the other copy). Tachi's condition asks for one *vertex axis* a per vertex such that the
angle between a and every edge w → x equals that edge's β: then the tucks fold into the
vertex exactly as the goal mesh's curvature asks. With more edges than the axis has
freedom it cannot hold in general; the residual (RMS over the edges, degrees) of the best
axis is what this module reports, vertex by vertex.
"""

from __future__ import annotations

import numpy as np

from ..surface import Surface
from .tuck import PatternLayout
from .vertex_axes import fit_vertex_axes

__all__ = ["tuck_angles_at", "tuck_angle_residuals"]


def _angle(a: np.ndarray, b: np.ndarray) -> float:
    return float(np.arctan2(np.linalg.norm(np.cross(np.append(a, 0) if len(a) == 2 else a,
                                                    np.append(b, 0) if len(b) == 2 else b)), np.dot(a, b)))


def tuck_angles_at(layouts: list[PatternLayout]) -> dict[int, list[tuple[int, float]]]:
    """Vertex id → (the edge's other vertex, tuck angle in radians) for every ETM corner."""
    out: dict[int, list[tuple[int, float]]] = {}
    for lay in layouts:
        for k in range(len(lay.tucks)):
            u, v = (int(x) for x in lay.tuck_uv[k])
            U_f, V_f, V_g, U_g = lay.etm[k]
            out.setdefault(u, []).append((v, _angle(V_f - U_f, U_g - U_f)))  # corner U_f: leg, base
            out.setdefault(v, []).append((u, _angle(U_f - V_f, V_g - V_f)))  # corner V_f
    return out


def tuck_angle_residuals(s: Surface, layouts: list[PatternLayout]) -> dict[int, float]:
    """Vertex id → RMS residual (degrees) of the best vertex axis at every vertex the tucks
    close round (a VTM),
    measured on the laid-out ETMs (:func:`sfs.unfold.vertex_axes.fit_vertex_axes`)."""
    closed = {w for lay in layouts for w in lay.vtms}
    at = {w: items for w, items in tuck_angles_at(layouts).items() if w in closed}
    if not at:
        return {}
    ws = list(at)
    k = max(len(at[w]) for w in ws)
    dirs = np.zeros((len(ws), k, 3))
    beta = np.zeros((len(ws), k))
    mask = np.zeros((len(ws), k), dtype=bool)
    for i, w in enumerate(ws):
        for j, (x, bt) in enumerate(at[w]):
            d = s.vertices[x] - s.vertices[w]
            dirs[i, j], beta[i, j], mask[i, j] = d / np.linalg.norm(d), bt, True
    _, rms = fit_vertex_axes(dirs, beta, mask)
    return {w: float(x) for w, x in zip(ws, np.degrees(rms))}
