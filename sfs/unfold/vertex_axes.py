"""The vertex axis of Tachi's tuck-angle condition, fitted to many vertices at once.

At a vertex w with edges toward x₁ … x_k (unit directions d_j) whose tucks meet w at the
angles β_j, the condition asks for one axis a with angle(a, d_j) = β_j for every j. With
three or more edges it holds only approximately: the axis of least Σ (angle − β)² is found
by Levenberg–Marquardt steps on the unit sphere (the axis moved in its own tangent plane
and normalised), all vertices at once on padded arrays.
"""

from __future__ import annotations

import numpy as np

from sfs_base.tol import ZERO

__all__ = ["fit_vertex_axes", "axis_residuals", "tangent_basis"]


def axis_residuals(axes: np.ndarray, dirs: np.ndarray, beta: np.ndarray, mask: np.ndarray) -> np.ndarray:
    """(v, k) angle(axis, d) − β, 0 where ``mask`` is False.

    axes : (v, 3) unit; dirs : (v, k, 3) unit; beta, mask : (v, k)
    """
    c = np.einsum("vkj,vj->vk", dirs, axes)
    return np.where(mask, np.arccos(np.clip(c, -1.0, 1.0)) - beta, 0.0)


def _cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Row-wise a × b for (v, 3) arrays (np.cross costs more than the product on small arrays)."""
    return np.stack([a[:, 1] * b[:, 2] - a[:, 2] * b[:, 1], a[:, 2] * b[:, 0] - a[:, 0] * b[:, 2],
                     a[:, 0] * b[:, 1] - a[:, 1] * b[:, 0]], axis=1)


def tangent_basis(a: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Two unit vectors (v, 3) completing each unit axis (v, 3) to an orthonormal frame."""
    helper = np.where(np.abs(a[:, :1]) < 0.9, np.array([[1.0, 0.0, 0.0]]), np.array([[0.0, 1.0, 0.0]]))
    e1 = _cross(a, helper)
    e1 /= np.linalg.norm(e1, axis=1)[:, None]
    return e1, _cross(a, e1)


def _refine(a: np.ndarray, dirs: np.ndarray, beta: np.ndarray, mask: np.ndarray, iterations: int) -> np.ndarray:
    lam = np.full(len(a), 1e-3)
    r = axis_residuals(a, dirs, beta, mask)
    cost = (r ** 2).sum(axis=1)
    for _ in range(iterations):
        e1, e2 = tangent_basis(a)
        c = np.clip(np.einsum("vkj,vj->vk", dirs, a), -1.0, 1.0)
        sin = np.maximum(np.sqrt(1.0 - c * c), ZERO)
        # d angle(a, d) / d(a + x e1 + y e2) = −(d · e) / sin(angle)
        J = -np.stack([np.einsum("vkj,vj->vk", dirs, e1), np.einsum("vkj,vj->vk", dirs, e2)], axis=2) / sin[..., None]
        J *= mask[..., None]
        A = np.einsum("vki,vkj->vij", J, J) + lam[:, None, None] * np.eye(2)
        g = np.einsum("vki,vk->vi", J, r)
        x = np.linalg.solve(A, -g[..., None])[..., 0]
        new = a + x[:, :1] * e1 + x[:, 1:] * e2
        new /= np.linalg.norm(new, axis=1)[:, None]
        r_new = axis_residuals(new, dirs, beta, mask)
        cost_new = (r_new ** 2).sum(axis=1)
        better = cost_new < cost
        a = np.where(better[:, None], new, a)
        r = np.where(better[:, None], r_new, r)
        cost = np.where(better, cost_new, cost)
        lam = np.where(better, lam * 0.3, lam * 10.0)
    return a


def fit_vertex_axes(dirs: np.ndarray, beta: np.ndarray, mask: np.ndarray, start: np.ndarray | None = None,
                    iterations: int = 25) -> tuple[np.ndarray, np.ndarray]:
    """The best axis of every vertex and its RMS residual (radians).

    dirs : (v, k, 3) unit edge directions, padded; beta : (v, k) tuck angles; mask : (v, k)
    which entries are real; start : optional (v, 3) axes to start from as well (a previous
    fit).

    Returns axes (v, 3) unit and rms (v,).
    """
    mean = (dirs * mask[..., None]).sum(axis=1)
    norm = np.linalg.norm(mean, axis=1)
    mean = np.where(norm[:, None] > ZERO, mean / np.maximum(norm, ZERO)[:, None], np.array([[0.0, 0.0, 1.0]]))
    # the fit has local minima: start from ± the mean edge, the six coordinate directions
    # and the given axes, keep the best
    eye = np.eye(3)
    starts = [-mean, mean] + [np.broadcast_to(sg * eye[i], mean.shape) for i in range(3) for sg in (1.0, -1.0)]
    starts += [start] if start is not None else []
    # every start refined at once: the rows are independent, so one batch of s·v rows
    n, m = len(dirs), len(starts)
    D, B, M = (np.concatenate([x] * m) for x in (dirs, beta, mask))
    a = _refine(np.concatenate(starts), D, B, M, iterations)
    cost = (axis_residuals(a, D, B, M) ** 2).sum(axis=1).reshape(m, n)
    pick = np.argmin(cost, axis=0)  # the first start of the least cost, as one by one
    best_a = a.reshape(m, n, 3)[pick, np.arange(n)]
    best = cost[pick, np.arange(n)]
    return best_a, np.sqrt(best / np.maximum(mask.sum(axis=1), 1))
