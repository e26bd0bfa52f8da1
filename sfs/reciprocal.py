"""The exact reciprocal form diagram of a tet complex: power centres of weighted vertices.

Give every force vertex a weight ``w``. The power centre ``c_t`` of a tet has equal power
``|c - p|² - w`` to its four vertices; two tets sharing a triangle have power centres on
the triangle's power line, which is perpendicular to it. So every form edge is
perpendicular to its force face *for any weights*, to machine precision. The signed
length ``s_f = (c_j - c_i) · n_f`` is affine in ``w``. A sparse LP can maximise the smallest
``s_f / sqrt(A_f)`` with the mean of those ratios fixed (a scale-free margin in (0, 1]):
all members of one sign is possible exactly when the tetrahedralisation is regular.

By default the weights come from a sparse least-squares fit of every ``s_f`` to a target
length (even members: what a smooth surface wants, and one sparse solve); the LP is the
fallback when that leaves a member of the other sign, or the choice with ``weights="lp"``.
The patch size sets the target of members inside a force cell against members between
cells: small values pull each cell's tets toward one node (the CFS node).
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla
from scipy.optimize import linprog

from sfs_base.errors import InputError, ReciprocalError, TopologyError
from sfs_base.record import Record
from sfs_base.tol import REL, TINY

from .complex import TetAdjacency, tet_adjacency
from .tets import TetComplex

__all__ = ["FormDiagram", "WeightsInfo", "FormChecks", "power_centres", "reciprocal", "signed_lengths", "form_checks"]


@dataclass(frozen=True)
class FormDiagram:
    """A reciprocal form diagram.

    nodes : (t, 3) float — one node per tet (its power centre, scaled and placed)
    edges : (e, 2) int — node pairs, one per interior force triangle
    edge_faces : (e, 3) int — the force triangle each edge is dual to
    signed_length : (e,) float — length along the triangle normal oriented from the
        first node's tet to the second's; positive for the majority sign
    force : (e,) float — member force: triangle area with the sign of the member
    ext_nodes : (b,) int — node of each external force edge (one per boundary triangle)
    ext_faces : (b, 3) int — the boundary triangle
    ext_dir : (b, 3) float — unit outward normal of the boundary triangle
    ext_force : (b,) float — its area
    weights : (n,) float — the power weights of the force vertices
    margin : smallest s_f / sqrt(A_f) over the mean, in (-inf, 1]; > 0: one sign
    patch : the patch-size parameter used
    """

    nodes: np.ndarray
    edges: np.ndarray
    edge_faces: np.ndarray
    signed_length: np.ndarray
    force: np.ndarray
    ext_nodes: np.ndarray
    ext_faces: np.ndarray
    ext_dir: np.ndarray
    ext_force: np.ndarray
    weights: np.ndarray
    margin: float
    patch: float

    @property
    def negative_members(self) -> np.ndarray:
        """Ids of edges whose sign differs from the majority (or that have zero length)."""
        return np.flatnonzero(self.signed_length <= 0)


@dataclass(frozen=True)
class WeightsInfo(Record):
    """How the power weights were found: seconds, ``"even"`` or ``"lp"``, and the least over
    the largest member length relative to its target."""

    setup_s: float
    weights_s: float
    weights_used: str
    evenness: float


@dataclass(frozen=True)
class FormChecks(Record):
    """Measures of a form diagram that can fail (see :func:`form_checks`)."""

    max_angle_deg: float
    equilibrium: float
    zero_length_members: int
    negative_members: int
    members: int
    external: int
    min_length: float
    max_length: float


def _tet_frames(vertices: np.ndarray, tets: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Per tet: 2 (p_k - p_0) as rows and |p_k - p_0|², so that c - p_0 = m⁻¹ (rhs - Δw)."""
    p = vertices[tets]
    q = p[:, 1:] - p[:, :1]
    return 2.0 * q, np.einsum("tij,tij->ti", q, q)


def power_centres(vertices: np.ndarray, tets: np.ndarray, weights: np.ndarray | None = None) -> np.ndarray:
    """Power centres of tets.

    vertices : (n, 3) float; tets : (t, 4) int; weights : (n,) float or None (circumcentres)
    returns : (t, 3) float
    """
    m, rhs = _tet_frames(vertices, tets)
    if weights is not None:
        w = weights[tets]
        rhs = rhs - (w[:, 1:] - w[:, :1])
    return vertices[tets[:, 0]] + np.linalg.solve(m, rhs[..., None])[..., 0]


def _normals(vertices: np.ndarray, tets: np.ndarray, adj: TetAdjacency, fids: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Unit normals of triangles oriented away from their first tet, and areas."""
    tri = vertices[adj.faces[fids]]
    nrm = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    area2 = np.linalg.norm(nrm, axis=1)
    nrm = nrm / area2[:, None]
    t0 = adj.face_tets[fids, 0]
    inner = vertices[tets[t0]].mean(axis=1)
    flip = np.einsum("ij,ij->i", inner - tri[:, 0], nrm) > 0
    nrm[flip] *= -1
    return nrm, 0.5 * area2


def signed_lengths(centres: np.ndarray, adj: TetAdjacency, fids: np.ndarray, normals: np.ndarray) -> np.ndarray:
    """s_f = (c_j - c_i) · n_f for interior triangles ``fids``."""
    i, j = adj.face_tets[fids, 0], adj.face_tets[fids, 1]
    return np.einsum("ij,ij->i", centres[j] - centres[i], normals)


def _length_operator(vertices: np.ndarray, tets: np.ndarray, adj: TetAdjacency,
                     fids: np.ndarray, normals: np.ndarray) -> tuple[np.ndarray, sp.csr_matrix]:
    """s = s0 + G w as a sparse (len(fids), n) matrix."""
    m, rhs = _tet_frames(vertices, tets)
    minv = np.linalg.inv(m)  # (t, 3, 3)
    c0 = vertices[tets[:, 0]] + np.einsum("tij,tj->ti", minv, rhs)
    # dc_t/dw_{v_k}: -minv @ D, D = [[-1,1,0,0],[-1,0,1,0],[-1,0,0,1]]
    d = np.array([[-1.0, 1, 0, 0], [-1, 0, 1, 0], [-1, 0, 0, 1]])
    jac = -np.einsum("tij,jk->tik", minv, d)  # (t, 3, 4)
    i, j = adj.face_tets[fids, 0], adj.face_tets[fids, 1]
    gj = np.einsum("fk,fkl->fl", normals, jac[j])  # (f, 4)
    gi = -np.einsum("fk,fkl->fl", normals, jac[i])
    rows = np.repeat(np.arange(len(fids)), 8)
    cols = np.concatenate([tets[j], tets[i]], axis=1).ravel()
    vals = np.concatenate([gj, gi], axis=1).ravel()
    g = sp.csr_matrix((vals, (rows, cols)), shape=(len(fids), len(vertices)))
    s0 = np.einsum("ij,ij->i", c0[j] - c0[i], normals)
    return s0, g


def _even_weights(s0: np.ndarray, g: sp.csr_matrix, target: np.ndarray) -> np.ndarray:
    """Least-squares weights making every s_f as close as possible to ``target_f``.

    The normal equations (GᵀG, the size of the vertex count) by conjugate gradients with a
    Jacobi preconditioner: a direct solve fills in like n^2 on a 3D complex (14 s of a 30³
    lattice), CG stays near-linear (0.75 s there, and closer to the least-squares optimum).
    The weights' null space (affine functions of position move no centre) is harmless: the
    right-hand side has no part in it and CG starts at 0. A direct solve is the fallback.
    """
    a = sp.diags(1.0 / target) @ g
    b = 1.0 - s0 / target
    normal = (a.T @ a).tocsr()
    rhs = a.T @ b
    diag = normal.diagonal()
    w, info = spla.cg(normal, rhs, M=sp.diags(1.0 / np.where(diag > 0, diag, 1.0)), rtol=1e-12,
                      maxiter=max(1000, 20 * int(np.sqrt(normal.shape[0]))))
    if info == 0:
        return np.asarray(w)
    lam = 1e-10 * float(diag.mean() or 1.0)  # a tiny Tikhonov term fixes the null space
    return np.asarray(spla.spsolve((normal + lam * sp.identity(normal.shape[0])).tocsc(), rhs)).ravel()


def _max_margin(s0: np.ndarray, g: sp.csr_matrix, target: np.ndarray, bound: float = 1.0) -> np.ndarray:
    """Weights maximising t with s_f >= t·target_f, mean(s_f / target_f) = 1, |w| <= bound."""
    n = g.shape[1]
    rn = np.sqrt(np.asarray(g.multiply(g).sum(axis=1)).ravel() + target ** 2)  # row scaling
    dinv = sp.diags(1.0 / rn)
    a_ub = sp.hstack([-(dinv @ g), sp.csr_matrix((target / rn)[:, None])], format="csr")
    b_ub = s0 / rn
    norm_row = (sp.diags(1.0 / target) @ g).mean(axis=0)
    a_eq = sp.hstack([sp.csr_matrix(norm_row), sp.csr_matrix([[0.0]])], format="csr")
    b_eq = np.array([1.0 - float(np.mean(s0 / target))])
    c = np.zeros(n + 1)
    c[-1] = -1.0
    bounds = [(-bound, bound)] * n + [(None, None)]
    last = ""
    for method in ("highs-ipm", "highs-ds"):
        res = linprog(c, A_ub=a_ub, b_ub=b_ub, A_eq=a_eq, b_eq=b_eq, bounds=bounds, method=method)
        if res.status == 0:
            return res.x[:n]
        last = res.message
    raise ReciprocalError(f"weight LP failed: {last}")


WEIGHTS = ("even", "lp")


def reciprocal(tc: TetComplex, patch: float = 1.0, size: float | None = None,
               weights: str = "even", adj: TetAdjacency | None = None) -> tuple[FormDiagram, WeightsInfo]:
    """The exact reciprocal form diagram of a geometric tet complex.

    patch : in (0, 1], target length of members inside a force cell (the anticlastic
        patch) relative to members between cells (the CFS struts); 1 spreads the tet
        nodes evenly, small values pull each patch toward its CFS node
    size : bounding-box diagonal of the form diagram (default: the force diagram's);
        the form is centred on the force diagram's centre
    weights : ``"even"`` — sparse least squares toward the target lengths, falling back
        to the LP when a member would change sign; ``"lp"`` — the sparse LP that
        maximises the smallest member length relative to its target
    returns : the form diagram and timings / measures (``weights_used`` says which)
    """
    if tc.periodic:
        raise TopologyError("a periodic complex has no geometric reciprocal here")
    if not 0.0 < patch <= 1.0:
        raise InputError(f"patch size must be within (0, 1], got {patch}")
    if weights not in WEIGHTS:
        raise InputError(f"unknown weights {weights!r}; choose one of {', '.join(WEIGHTS)}")
    t0 = time.perf_counter()
    verts = tc.vertices
    # work in a normalised frame: centred, unit diagonal
    centre = 0.5 * (verts.min(axis=0) + verts.max(axis=0))
    diag = float(np.linalg.norm(np.ptp(verts, axis=0)))
    x = (verts - centre) / diag
    tets = tc.tets
    if adj is None:
        adj = tet_adjacency(tets)
    fint = adj.interior_faces
    if len(fint) == 0:
        raise TopologyError("no two tetrahedra share a face, so the form diagram would have no members: a force "
                            "diagram of one tetrahedral cell has no structure (give it more cells)")
    normals, areas = _normals(x, tets, adj, fint)
    scale = np.sqrt(areas)
    same_cell = tc.tet_cell[adj.face_tets[fint, 0]] == tc.tet_cell[adj.face_tets[fint, 1]]
    target = scale * np.where(same_cell, patch, 1.0)
    s0, g = _length_operator(x, tets, adj, fint, normals)
    t1 = time.perf_counter()

    def margin_of(w: np.ndarray) -> float:
        r = (s0 + g @ w) / scale
        return float(r.min() / r.mean())

    used = weights
    if weights == "even":
        w = _even_weights(s0, g, target)
        if margin_of(w) <= 0:
            try:
                w_lp = _max_margin(s0, g, target)
            except ReciprocalError:
                w_lp = None
            if w_lp is not None and margin_of(w_lp) > margin_of(w):
                w, used = w_lp, "lp (least squares left members of the other sign)"
    else:
        w = _max_margin(s0, g, target)
    t2 = time.perf_counter()
    c = power_centres(x, tets, w)
    s = signed_lengths(c, adj, fint, normals)
    margin = float(np.min(s / scale) / np.mean(s / scale))
    # place: centre on the force diagram's centre, scale to the requested diagonal
    target_size = diag if size is None else float(size)
    cmid = 0.5 * (c.min(axis=0) + c.max(axis=0))
    cdiag = float(np.linalg.norm(np.ptp(c, axis=0))) or 1.0
    k = target_size / cdiag
    nodes = centre + k * (c - cmid)
    bf = adj.boundary_faces
    bn, barea = _normals(verts, tets, adj, bf)
    _, iarea = _normals(verts, tets, adj, fint)
    sign = np.sign(s)
    form = FormDiagram(
        nodes=nodes,
        edges=adj.face_tets[fint].copy(),
        edge_faces=adj.faces[fint].copy(),
        signed_length=s * k,
        force=iarea * np.where(sign == 0, 1.0, sign),
        ext_nodes=adj.face_tets[bf, 0].copy(),
        ext_faces=adj.faces[bf].copy(),
        ext_dir=bn,
        ext_force=barea,
        weights=w * diag * diag * k,
        margin=margin,
        patch=patch,
    )
    ratio = s / target
    return form, WeightsInfo(setup_s=t1 - t0, weights_s=t2 - t1, weights_used=used,
                             evenness=float(ratio.min() / ratio.max()) if ratio.max() > 0 else 0.0)


def form_checks(form: FormDiagram, tc: TetComplex) -> FormChecks:
    """Measures that can fail: angle to the face normal, equilibrium, signs.

    max_angle_deg : largest angle between a form edge and its triangle normal, as
        min(θ, 180° − θ)
    equilibrium : largest |Σ A_f σ_f ê_f| at a node over Σ A_f at that node, using the
        actual edge directions ê_f (external edges along their drawn direction)
    """
    verts = tc.vertices
    tri = verts[form.edge_faces]
    n = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    n /= np.linalg.norm(n, axis=1)[:, None]
    e = form.nodes[form.edges[:, 1]] - form.nodes[form.edges[:, 0]]
    length = np.linalg.norm(e, axis=1)
    # a member shorter than this has no meaningful direction in floating point
    ok = length > REL * float(np.linalg.norm(np.ptp(form.nodes, axis=0)))
    cosang = np.abs(np.einsum("ij,ij->i", e[ok], n[ok])) / length[ok]
    sinang = np.linalg.norm(np.cross(e[ok], n[ok]), axis=1) / length[ok]
    ang = np.degrees(np.arctan2(sinang, cosang))
    # equilibrium with actual directions: member force vector at node i toward j
    unit = np.zeros_like(e)
    unit[ok] = e[ok] / length[ok][:, None]
    sgn = np.sign(form.signed_length)
    fvec = (np.abs(form.force) * sgn)[:, None] * unit  # = A n̂ when exact
    t = len(form.nodes)
    total = np.zeros((t, 3))
    np.add.at(total, form.edges[:, 0], fvec)
    np.add.at(total, form.edges[:, 1], -fvec)
    np.add.at(total, form.ext_nodes, form.ext_force[:, None] * form.ext_dir)
    asum = np.zeros(t)
    np.add.at(asum, form.edges[:, 0], np.abs(form.force))
    np.add.at(asum, form.edges[:, 1], np.abs(form.force))
    np.add.at(asum, form.ext_nodes, form.ext_force)
    eq = np.linalg.norm(total, axis=1) / np.maximum(asum, TINY)
    return FormChecks(
        max_angle_deg=float(ang.max(initial=0.0)),
        equilibrium=float(eq.max(initial=0.0)),
        zero_length_members=int((~ok).sum()),
        negative_members=int((form.signed_length <= 0).sum()),
        members=int(len(form.edges)),
        external=int(len(form.ext_nodes)),
        min_length=float(length.min(initial=np.inf)) if len(length) else 0.0,
        max_length=float(length.max(initial=0.0)),
    )
