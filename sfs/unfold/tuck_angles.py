"""The paper's tuck-angle condition, measured (not yet imposed).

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


def tuck_angle_residuals(s: Surface, layouts: list[PatternLayout], iterations: int = 30) -> dict[int, float]:
    """Vertex id → RMS residual (degrees) of the best vertex axis (vertices with 3+ tucks).

    All vertices at once: the axis as two angles, Levenberg–Marquardt steps on the padded
    (vertex, edge) residuals, from the direction opposite the mean edge and from two tilts
    of it, keeping the best.
    """
    at = {w: items for w, items in tuck_angles_at(layouts).items() if len(items) >= 3}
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

    def axis(p: np.ndarray) -> np.ndarray:
        th, ph = p[:, 0], p[:, 1]
        return np.stack([np.sin(th) * np.cos(ph), np.sin(th) * np.sin(ph), np.cos(th)], axis=1)

    def resid(p: np.ndarray) -> np.ndarray:
        c = np.einsum("vkj,vj->vk", dirs, axis(p))
        return np.where(mask, np.arccos(np.clip(c, -1.0, 1.0)) - beta, 0.0)

    start = -(dirs * mask[..., None]).sum(axis=1)
    start /= np.maximum(np.linalg.norm(start, axis=1), 1e-12)[:, None]
    p0 = np.stack([np.arccos(np.clip(start[:, 2], -1, 1)), np.arctan2(start[:, 1], start[:, 0])], axis=1)
    best = np.full(len(ws), np.inf)
    for tilt in (0.0, 0.3, -0.3):
        p = p0 + np.array([tilt, 0.0])
        lam = np.full(len(ws), 1e-2)
        for _ in range(iterations):
            r = resid(p)
            h = 1e-6
            J = np.stack([(resid(p + np.array([h, 0.0])) - r) / h, (resid(p + np.array([0.0, h])) - r) / h], axis=2)
            A = np.einsum("vki,vkj->vij", J, J) + lam[:, None, None] * np.eye(2)
            g = np.einsum("vki,vk->vi", J, r)
            step = np.linalg.solve(A, -g[..., None])[..., 0]
            new = p + step
            better = (resid(new) ** 2).sum(axis=1) < (r ** 2).sum(axis=1)
            p = np.where(better[:, None], new, p)
            lam = np.where(better, lam * 0.3, lam * 10.0)
        best = np.minimum(best, (resid(p) ** 2).sum(axis=1))
    rms = np.degrees(np.sqrt(best / mask.sum(axis=1)))
    return {w: float(x) for w, x in zip(ws, rms)}
