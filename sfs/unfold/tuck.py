"""Flattening a disk pattern with tucking molecules (Tachi's Origamizer layout).

Every face of a pattern is placed by a planar rigid motion of its isometric frame
(rotation φ_f, translation t_f). Across every tucked edge (u, v) between faces f and g the
two copies of the edge must be mirror images: then the strip between them is an isosceles
trapezoid — the edge-tucking molecule (ETM) — whose valley crease on the mirror axis brings
the copies together when folded. Two linear steps solve it exactly:

1. **Angles.** With θ_e the angle from f's copy to g's copy, φ_g − φ_f = θ_e + a_f − a_g
   (a = the edge's angle in each frame). Going around an interior vertex the rotations
   must close, which is one linear equation per interior vertex: Σ ±θ = 2π − Σα up to
   sign (the angle defect). :mod:`.tuck_turns` chooses θ by a sparse LP meeting them.
2. **Widths.** With the rotations fixed, the mirror condition (U_g − U_f) · m = 0 (m the
   bisector of the copies) is linear in the translations, and so are the widths of the
   ETM at both ends. A sparse LP minimises the ETM area Σ L (w_u + w_v) / 2 subject to
   both widths ≥ the minimum tuck width (room for the screw holes), or ≥ the edge's own
   least width where one is given (the member forces' widths, :mod:`.member_forces`).

The polygon left at an interior vertex — the vertex-tucking molecule (VTM) — is closed by
construction; it must be simple and convex, and nothing may overlap: both are checked.
"""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp
from scipy.optimize import linprog

from sfs_base.errors import GeometryError, NeedsCut
from sfs_base.tol import REL

from ..surface import Surface, face_corners
from .polymesh import PolyTopology
from .tuck_turns import tuck_turns

__all__ = ["PatternLayout", "etm_halves", "flatten_pattern", "rot"]


def rot(phi: np.ndarray) -> np.ndarray:
    """(n, 2, 2) rotation matrices."""
    c, s = np.cos(phi), np.sin(phi)
    return np.stack([np.stack([c, -s], -1), np.stack([s, c], -1)], -2)


@dataclass(frozen=True)
class PatternLayout:
    """A flattened pattern.

    faces : (f,) int — surface face ids
    phi : (f,) float, t : (f, 2) float — pose of each face frame
    flat : (Σ k, 2) float — every corner of the surface placed (rows of other faces unused)
    tucks : (m,) int — tucked edge ids; tuck_faces (m, 2) the faces f, g; tuck_uv (m, 2)
        the edge's vertices as f traverses it
    etm : (m, 4, 2) float — U_f, V_f, V_g, U_g
    theta : (m,) float — signed angle between the copies at u; around an interior vertex
        the signed sum is the angle defect 2π − Σα
    widths : (m, 2) float — ETM width at u and at v
    vtms : interior vertex id → (k, 2) polygon
    vertex_defect : interior vertex id → (signed Σθ around it, 2π − Σα)
    valley : (m, 2, 2) float or None — each valley's ends (at u, at v): on the mid-line
        U_m → V_m, short of its ends where a tuck corner is cut back (sfs.unfold.corner_cuts)
    """

    faces: np.ndarray
    phi: np.ndarray
    t: np.ndarray
    flat: np.ndarray
    tucks: np.ndarray
    tuck_faces: np.ndarray
    tuck_uv: np.ndarray
    etm: np.ndarray
    theta: np.ndarray
    widths: np.ndarray
    vtms: dict[int, np.ndarray]
    vertex_defect: dict[int, tuple[float, float]]
    valley: np.ndarray | None = None

    def face_polygon(self, surface: Surface, f: int) -> np.ndarray:
        a, b = surface.face_offsets[f], surface.face_offsets[f + 1]
        return self.flat[a:b]


def etm_halves(lay: PatternLayout, k: int) -> tuple[np.ndarray, np.ndarray]:
    """The two halves (4, 2) of tuck k, U_f V_f q_v q_u and q_u q_v V_g U_g, where q_u → q_v
    is the valley (the mid-line U_m → V_m unless a corner is cut back); the ETM is their
    union, U_f V_f q_v V_g U_g q_u."""
    U_f, V_f, V_g, U_g = lay.etm[k]
    if lay.valley is None:
        q_u, q_v = (U_f + U_g) / 2, (V_f + V_g) / 2
    else:
        q_u, q_v = lay.valley[k]
    return np.array([U_f, V_f, q_v, q_u]), np.array([q_u, q_v, V_g, U_g])


def _edge_corners(topo: PolyTopology, s: Surface, tucks: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """For each tucked edge: the corner starting it in face f (u → v) and in face g (v → u)."""
    ce = topo.corner_edge
    fv = s.face_vertices
    e0 = topo.edges[tucks, 0]
    order = np.argsort(ce, kind="stable")
    starts = np.searchsorted(ce[order], tucks)
    c1, c2 = order[starts], order[starts + 1]
    # f is the face traversing the edge from its lower vertex
    first_is_f = fv[c1] == e0
    cf = np.where(first_is_f, c1, c2)
    cg = np.where(first_is_f, c2, c1)
    return cf, cg


def flatten_pattern(s: Surface, topo: PolyTopology, faces: np.ndarray, tucks: np.ndarray,
                    min_width: float, max_turn: float = np.radians(60),
                    fan_gap: float = np.radians(10), tuck_angles: str = "compact",
                    widths: np.ndarray | None = None, joint_axes: bool = True) -> PatternLayout:
    """Lay a disk pattern flat with ETMs of at least ``min_width`` (see module docstring;
    ``tuck_angles`` is the objective of :func:`.tuck_turns.tuck_turns`); ``widths`` (e,)
    raises the least width of single edges (by surface edge id; ETM widths from forces).

    Raises :class:`NeedsCut` (naming the vertices) when a VTM comes out non-convex or a
    tuck would need to turn by ``max_turn`` or more: the pattern needs more cuts there.
    """
    face, nxt, _ = face_corners(s.face_offsets)
    fv = s.face_vertices
    loc = topo.local
    nf_all = len(topo.areas)
    idx = np.full(nf_all, -1)
    idx[faces] = np.arange(len(faces))
    m = len(tucks)
    cf, cg = _edge_corners(topo, s, tucks)
    ff, gg = face[cf], face[cg]
    u, v = fv[cf], fv[nxt[cf]]
    pf_u, pf_v = loc[cf], loc[nxt[cf]]
    pg_v, pg_u = loc[cg], loc[nxt[cg]]
    af = np.arctan2(*(pf_v - pf_u)[:, ::-1].T)
    ag = np.arctan2(*(pg_v - pg_u)[:, ::-1].T)
    delta = af - ag
    length = np.linalg.norm(pf_v - pf_u, axis=1)

    # interior vertices: every face and edge around them is in the pattern and tucked
    tucked = np.zeros(len(topo.edges), dtype=bool)
    tucked[tucks] = True
    in_pat = np.zeros(nf_all, dtype=bool)
    in_pat[faces] = True
    nv = len(s.vertices)
    corners_at = np.bincount(fv, minlength=nv)
    pat_corners = np.bincount(fv, weights=in_pat[face], minlength=nv)
    side_tucked = np.bincount(fv, weights=tucked[topo.corner_edge] & in_pat[face], minlength=nv)
    boundary_v = np.zeros(nv, dtype=bool)
    be = topo.edges[topo.edge_faces[:, 1] < 0]
    boundary_v[be.ravel()] = True
    interior = (corners_at > 0) & (pat_corners == corners_at) & (side_tucked == corners_at) & ~boundary_v
    iv = np.flatnonzero(interior)

    # step 1: angles, by an LP over the fans of faces around every vertex
    theta, violated = tuck_turns(s, topo, face, nxt, in_pat, tucks, cf, cg, length, max_turn, fan_gap,
                                  tuck_angles, joint_axes)
    pos = np.full(len(topo.edges), -1)
    pos[tucks] = np.arange(m)
    cw = np.flatnonzero(interior[fv] & in_pat[face])
    if violated:
        raise NeedsCut(f"the faces around vertices {violated[:8]} cannot close or open flat with tucks "
                       f"under {np.degrees(max_turn):.0f} degrees: the pattern needs more cuts there", violated)

    # rotations along a spanning tree of tucked edges
    phi = np.full(len(faces), np.nan)
    nb: list[list[tuple[int, int, float]]] = [[] for _ in faces]
    for k in range(m):
        a, c = idx[ff[k]], idx[gg[k]]
        step = theta[k] + delta[k]
        nb[a].append((c, k, step))
        nb[c].append((a, k, -step))
    phi[0] = 0.0
    q = deque([0])
    while q:
        a = q.popleft()
        for c, _, step in nb[a]:
            if np.isnan(phi[c]):
                phi[c] = phi[a] + step
                q.append(c)
    if np.isnan(phi).any():
        raise GeometryError("pattern is not connected through its tucks")
    R = rot(phi)
    Rf, Rg = R[idx[ff]], R[idx[gg]]
    df = np.einsum("kij,kj->ki", Rf, pf_v - pf_u)
    dg = np.einsum("kij,kj->ki", Rg, pg_v - pg_u)
    mdir = df / np.linalg.norm(df, axis=1)[:, None] + dg / np.linalg.norm(dg, axis=1)[:, None]
    mdir /= np.linalg.norm(mdir, axis=1)[:, None]
    ndir = np.stack([mdir[:, 1], -mdir[:, 0]], axis=1)
    right_f = np.stack([df[:, 1], -df[:, 0]], axis=1)
    ndir *= np.sign(np.einsum("ij,ij->i", ndir, right_f))[:, None]

    # step 2: translations by LP. x = t flattened (2 per face); face 0 fixed at the origin
    F = len(faces)
    ru = np.einsum("kij,kj->ki", Rg, pg_u) - np.einsum("kij,kj->ki", Rf, pf_u)
    rv = np.einsum("kij,kj->ki", Rg, pg_v) - np.einsum("kij,kj->ki", Rf, pf_v)

    def diff_rows(direction: np.ndarray) -> sp.csr_matrix:
        rows = np.repeat(np.arange(m), 4)
        cols = np.stack([2 * idx[gg], 2 * idx[gg] + 1, 2 * idx[ff], 2 * idx[ff] + 1], axis=1).ravel()
        vals = np.stack([direction[:, 0], direction[:, 1], -direction[:, 0], -direction[:, 1]], axis=1).ravel()
        return sp.csr_matrix((vals, (rows, cols)), shape=(m, 2 * F))

    Gm = diff_rows(mdir)
    Gn = diff_rows(ndir)
    cu = np.einsum("ij,ij->i", ru, ndir)
    cv = np.einsum("ij,ij->i", rv, ndir)
    a_eq = Gm
    b_eq = -np.einsum("ij,ij->i", ru, mdir)
    a_ub = sp.vstack([-Gn, -Gn], format="csr")
    least = min_width if widths is None else np.maximum(min_width, np.asarray(widths, float)[tucks])
    b_ub = np.concatenate([cu - least, cv - least])
    cost = np.asarray(Gn.T @ length).ravel()
    bounds = [(0.0, 0.0), (0.0, 0.0)] + [(None, None)] * (2 * F - 2)
    for method in ("highs-ds", "highs-ipm"):
        res = linprog(cost, A_ub=a_ub, b_ub=b_ub, A_eq=a_eq, b_eq=b_eq, bounds=bounds, method=method)
        if res.status == 0:
            break
    else:
        raise NeedsCut(f"no tuck widths satisfy the pattern ({res.message})",
                       sorted({int(x) for x in topo.edges[tucks].ravel()}))
    t = res.x.reshape(F, 2)
    # place every corner of the pattern's faces
    flat = np.zeros((len(fv), 2))
    pc = np.flatnonzero(in_pat[face])
    fi = idx[face[pc]]
    flat[pc] = np.einsum("kij,kj->ki", R[fi], loc[pc]) + t[fi]
    U_f, V_f = flat[cf], flat[nxt[cf]]
    V_g, U_g = flat[cg], flat[nxt[cg]]
    etm = np.stack([U_f, V_f, V_g, U_g], axis=1)
    wu = np.einsum("ij,ij->i", U_g - U_f, ndir)
    wv = np.einsum("ij,ij->i", V_g - V_f, ndir)

    vtms: dict[int, np.ndarray] = {}
    defects: dict[int, tuple[float, float]] = {}
    # corner angles of the 3D faces
    p = s.vertices
    e1 = p[fv[nxt]] - p[fv]
    prv = np.empty_like(nxt)
    prv[nxt] = np.arange(len(nxt))
    e0 = p[fv[prv]] - p[fv]
    ang = np.mod(np.arctan2(np.einsum("ij,ij->i", np.cross(e1, e0), topo.normals[face]),
                            np.einsum("ij,ij->i", e0, e1)), 2 * np.pi)
    bad_vtm = []
    by_vertex = cw[np.argsort(fv[cw], kind="stable")]  # the corners at each vertex, together
    starts = np.searchsorted(fv[by_vertex], iv)
    ends = np.searchsorted(fv[by_vertex], iv, side="right")
    for w, a, b in zip(iv.tolist(), starts.tolist(), ends.tolist()):
        cs = by_vertex[a:b]
        # walk around w: from corner c cross its outgoing edge into the other face
        order = [int(cs[0])]
        by_face = {int(face[c]): int(c) for c in cs}
        for _ in range(len(cs) - 1):
            k = pos[topo.corner_edge[order[-1]]]
            other = gg[k] if cf[k] == order[-1] else ff[k]
            order.append(by_face[int(other)])
        poly = flat[order]
        vtms[w] = poly
        ks = pos[topo.corner_edge[order]]
        sgn = np.where(cf[ks] == np.array(order), 1.0, -1.0)
        defects[w] = (float((sgn * theta[ks]).sum()), float(2 * np.pi - ang[cs].sum()))
        if not _convex(poly):
            bad_vtm.append(w)
    if bad_vtm:
        raise NeedsCut(f"vertex-tucking molecules at vertices {bad_vtm[:8]} are not convex: "
                       "the pattern needs more cuts there", bad_vtm)
    # report θ with the sign of the closure formula Σθ = 2π − Σα
    return PatternLayout(faces, phi, t, flat, tucks, np.stack([ff, gg], axis=1), np.stack([u, v], axis=1),
                         etm, -theta, np.stack([wu, wv], axis=1), vtms,
                         {w: (-a, b) for w, (a, b) in defects.items()})


def _convex(poly: np.ndarray) -> bool:
    """Strictly convex simple polygon (either orientation); degenerate sides tolerated."""
    d = np.roll(poly, -1, axis=0) - poly
    cross = d[:, 0] * np.roll(d, -1, axis=0)[:, 1] - d[:, 1] * np.roll(d, -1, axis=0)[:, 0]
    scale = float(np.abs(cross).max(initial=0.0)) or 1.0
    nz = cross[np.abs(cross) > REL * scale]
    if len(nz) == 0:
        return True
    same = np.all(nz > 0) or np.all(nz < 0)
    turning = np.arctan2(cross, np.einsum("ij,ij->i", d, np.roll(d, -1, axis=0))).sum()
    return bool(same and abs(abs(turning) - 2 * np.pi) < 1e-6)
