"""How the flat parts fold: the 3D pose of every flat region and the angle of every crease.

A *pose* maps flat coordinates (x, y, 0) to 3D: ``p ↦ R p + t`` with R a proper rotation.
A face's pose puts it on its surface face. A tuck is folded in half along its valley, the
two halves back to back, and the double flap hangs off its edge into the plane halfway
between the two faces on their back side (the side away from the faces' normals) — where
a folder would put it. A seam flange goes into the same plane, so the two flanges of a
seam meet back to back and their holes line up. A crease's angle is the rotation about
the crease line (directed as written) that takes the pose of the region on its one side to
the pose of the region on its other: composing them from one face rebuilds the part.
"""

from __future__ import annotations

import numpy as np

from sfs_base.tol import FLOOR

from ..surface import Surface
from .polymesh import PolyTopology

__all__ = ["Pose", "face_pose", "flap_pose", "tuck_plane", "crease_angle", "rotation_about", "cross3"]

#: (R (3, 3), t (3,)): flat (x, y, 0) → 3D
Pose = tuple[np.ndarray, np.ndarray]


def cross3(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """a × b for two 3-vectors (np.cross costs ten times the product on one pair)."""
    return np.array([a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]])


def _frame(p0: np.ndarray, p1: np.ndarray, into: np.ndarray) -> np.ndarray:
    """(3, 3) columns x, y, z of a frame with x along p0 → p1 and y toward ``into`` (in 3D
    or in the flat plane z = 0, both given as 3-vectors)."""
    x = (p1 - p0) / np.linalg.norm(p1 - p0)
    y = into - np.dot(into, x) * x
    y /= np.linalg.norm(y)
    return np.column_stack([x, y, cross3(x, y)])


def _flat3(p: np.ndarray) -> np.ndarray:
    return np.array([p[0], p[1], 0.0])


def face_pose(flat: np.ndarray, points: np.ndarray) -> Pose:
    """The proper rigid motion taking a flat face (k, 2) onto its 3D corners (k, 3)."""
    P = np.column_stack([flat, np.zeros(len(flat))])
    Pc, Qc = P - P.mean(axis=0), points - points.mean(axis=0)
    U, _, Vt = np.linalg.svd(Pc.T @ Qc)
    d = np.sign(np.linalg.det(Vt.T @ U.T)) or 1.0
    R = Vt.T @ np.diag([1.0, 1.0, d]) @ U.T
    return R, points.mean(axis=0) - R @ P.mean(axis=0)


def tuck_plane(s: Surface, topo: PolyTopology, edge: int) -> np.ndarray:
    """(3,) unit direction, across the edge, into which a tuck or flange on ``edge`` hangs:
    in the plane halfway between its two faces, behind them."""
    a, b = topo.edges[edge]
    e = s.vertices[b] - s.vertices[a]
    e /= np.linalg.norm(e)
    f, g = topo.edge_faces[edge]
    n = topo.normals[f] + (topo.normals[g] if g >= 0 else topo.normals[f])
    d = -(n - np.dot(n, e) * e)
    norm = np.linalg.norm(d)
    if norm < FLOOR:  # the faces fold flat onto each other: behind the first one
        d = -cross3(e, cross3(topo.normals[f], e))
        norm = np.linalg.norm(d)
    return d / norm


def flap_pose(leg0: np.ndarray, leg1: np.ndarray, inward: np.ndarray, u: np.ndarray, v: np.ndarray,
              d: np.ndarray) -> Pose:
    """The pose of a flap (a tuck half or a flange) whose flat leg0 → leg1 (2,) lies on the
    3D edge u → v (3,) with the flap body (toward flat ``inward``, a point inside it) along d."""
    F = _frame(_flat3(leg0), _flat3(leg1), _flat3(inward) - _flat3(leg0))
    G = _frame(u, v, d)
    R = G @ F.T  # both frames right-handed: a proper rotation (the far half of a tuck comes out flipped)
    return R, u - R @ _flat3(leg0)


def rotation_about(axis: np.ndarray, angle: float) -> np.ndarray:
    """(3, 3) rotation by ``angle`` radians about the unit ``axis`` (right hand)."""
    x, y, z = axis
    K = np.array([[0, -z, y], [z, 0, -x], [-y, x, 0]])
    return np.eye(3) + np.sin(angle) * K + (1 - np.cos(angle)) * K @ K


def crease_angle(a: Pose, b: Pose, p0: np.ndarray, p1: np.ndarray) -> float:
    """Degrees to rotate about the flat crease p0 → p1 so that pose ``a`` becomes pose ``b``
    (b = a ∘ rotation); both poses must agree on the crease line."""
    rel = a[0].T @ b[0]
    axis = _flat3(p1 - p0) / np.linalg.norm(p1 - p0)
    z = np.array([0.0, 0.0, 1.0])
    rz = rel @ z
    return float(np.degrees(np.arctan2(np.dot(rz, cross3(axis, z)), np.dot(rz, z))))
