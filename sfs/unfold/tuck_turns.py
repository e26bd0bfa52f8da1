"""How far every tuck turns: the angle θ between the two copies of a tucked edge.

Hard conditions, per vertex: each fan of faces joined by tucks spans exactly 2π when it
closes (an interior vertex: Σα − Σ s·θ = 2π, α the 3D corner angles, s the side the walk
crosses) and at most 2π − gap when it is open; |θ| below the largest turn. They are
elastic: what cannot be met is paid for and reported as the vertices to cut at.

Objective, one of two. *compact* (the default): the largest width growth L |θ| least, then
material — narrow, even tucks. *paper*: the paper's (Tachi's) tuck-angle condition. A tuck
turning by θ meets its
vertex u at β_u = π/2 − θ/2 and v at β_v = π/2 + θ/2 (the base angles of its isosceles
trapezoid); at a vertex w where tucks close round a VTM one *vertex axis* a_w should make the
angle β with every edge w → x. Over-determined at a saddle (closure plus one condition per
edge end against one θ per edge and two axis angles per vertex), so the sum of
|angle(a_w, w→x) − β| is minimised: an LP in θ with the axes fixed, then the axes refitted
(:mod:`.vertex_axes`), a few rounds, keeping the best; then (``joint``) both at once by
sequential LPs, each axis stepping in its tangent plane within a trust region, the angles
linearised. Material (Σ L² |θ|) breaks ties.

The condition gives a common axis to both ends of an edge when angle(a_u, e) = angle(a_v, e),
which one axis for all (gravity's, say) meets at every edge; what is left is closure. Steep
edges then ask for large turns, so *paper* allows 120° where *compact* keeps to 60°, a turn
past 60° paying for itself in residual (:data:`SOFT_TURN`). The joint
steps reach much lower than the alternation stalls at (the coarse bridge: median residual
0.00° against 5.1°), but can curl a pattern past the sheet or open a VTM: the layout then
takes the alternation's turns before it cuts (:mod:`.layout`).
"""

from __future__ import annotations

import numpy as np
import scipy.sparse as sp
from scipy.optimize import linprog

from sfs_base.errors import GeometryError
from sfs_base.tol import FLOOR, REL, ZERO

from ..surface import Surface
from .polymesh import PolyTopology
from .vertex_axes import fit_vertex_axes, tangent_basis

__all__ = ["tuck_turns", "Fans", "SOFT_TURN", "PAST_SOFT_COST"]

#: radians: with the paper objective, turning past this (compact's limit) costs, per radian,
#: PAST_SOFT_COST of a radian of the condition's residual. Measured on the bridge, its 2 x 2
#: and 3 x 3 subdivisions, the saddle, the lattice and the trial piece: 0.1 keeps every median
#: under 2 deg (0.3 and 1 leave the bridge at 1.0 and 4.4 deg; a hard 120 deg takes the piece
#: to 10 patterns and 2.1 deg, against 7 and 1.4; a hard 60 deg leaves the lattice at 2.1 deg
#: with a collision, in 10 patterns against 13)
SOFT_TURN = np.radians(60.0)
PAST_SOFT_COST = 0.1

#: (vertex, corners of the fan, corners whose outgoing tuck the walk crosses) per fan
Fans = list[tuple[int, list[int], list[int]]]


def _fans(fv: np.ndarray, nxt: np.ndarray, corners: np.ndarray, succ: np.ndarray) -> tuple[Fans, Fans]:
    """Closed fans (around interior vertices) and open ones, walking corner to corner."""
    pred = np.full(len(fv), -1)
    has = succ[corners] >= 0
    pred[succ[corners[has]]] = corners[has]
    closed, open_ = [], []
    seen = np.zeros(len(fv), dtype=bool)
    for start in corners.tolist():
        if seen[start] or pred[start] >= 0:
            continue
        chain = [start]
        seen[start] = True
        while succ[chain[-1]] >= 0:
            chain.append(int(succ[chain[-1]]))
            seen[chain[-1]] = True
        if len(chain) > 1:
            open_.append((int(fv[start]), chain[:], chain[:-1]))
    for start in corners.tolist():  # what is left are closed cycles
        if seen[start]:
            continue
        chain = [start]
        seen[start] = True
        while not seen[succ[chain[-1]]]:
            chain.append(int(succ[chain[-1]]))
            seen[chain[-1]] = True
        closed.append((int(fv[start]), chain[:], chain[:]))
    return closed, open_


def _ends(s: Surface, fv: np.ndarray, nxt: np.ndarray, cf: np.ndarray, closed: np.ndarray
          ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Tuck ends at the ``closed`` vertices (those with a VTM): (vertex rows, tuck, sign c
    with β = π/2 − c θ/2, unit direction w → x), and the vertex of each row."""
    m = len(cf)
    u, v = fv[cf], fv[nxt[cf]]
    w = np.concatenate([u, v])
    k = np.concatenate([np.arange(m), np.arange(m)])
    c = np.concatenate([np.ones(m), -np.ones(m)])
    d = s.vertices[np.concatenate([v, u])] - s.vertices[w]
    d /= np.linalg.norm(d, axis=1)[:, None]
    keep = np.isin(w, closed)
    w, k, c, d = w[keep], k[keep], c[keep], d[keep]
    verts, row = np.unique(w, return_inverse=True)
    return row, k, c, d, verts


def _padded(row: np.ndarray, nrows: int, *cols: np.ndarray) -> tuple[np.ndarray, list[np.ndarray]]:
    """Scatter per-end arrays into (rows, slots) padded arrays, and the mask."""
    order = np.argsort(row, kind="stable")
    counts = np.bincount(row, minlength=nrows)
    slot = np.empty(len(row), dtype=np.int64)
    slot[order] = np.arange(len(row)) - np.repeat(np.cumsum(counts) - counts, counts)
    width = int(counts.max(initial=1))
    mask = np.zeros((nrows, width), dtype=bool)
    mask[row, slot] = True
    out = []
    for a in cols:
        P = np.zeros((nrows, width) + a.shape[1:])
        P[row, slot] = a
        out.append(P)
    return mask, out


def tuck_turns(s: Surface, topo: PolyTopology, face: np.ndarray, nxt: np.ndarray, in_pat: np.ndarray,
               tucks: np.ndarray, cf: np.ndarray, cg: np.ndarray, length: np.ndarray, max_turn: float,
               fan_gap: float, objective: str = "compact", joint: bool = True,
               rounds: int = 30) -> tuple[np.ndarray, list[int]]:
    """θ (m,) of every tuck (see module docstring) and the vertices whose fans cannot be met.

    objective : "compact" — the largest width growth L |θ| least, then material (narrow,
    even tucks; the default) — or "paper" — the tuck-angle condition's residual least,
    material breaking ties.

    cf, cg : (m,) the corner starting each tucked edge in its face f (u → v) and g (v → u);
    length : (m,) the edges' lengths.
    """
    fv = s.face_vertices
    m = len(tucks)
    pos = np.full(len(topo.edges), -1)
    pos[tucks] = np.arange(m)
    p = s.vertices
    prv = np.empty_like(nxt)
    prv[nxt] = np.arange(len(nxt))
    e1, e0 = p[fv[nxt]] - p[fv], p[fv[prv]] - p[fv]
    # interior corner angle in (0, 2π): reflex corners of non-convex faces count as such
    turn = np.einsum("ij,ij->i", np.cross(e1, e0), topo.normals[face])
    alpha = np.mod(np.arctan2(turn, np.einsum("ij,ij->i", e0, e1)), 2 * np.pi)
    corners = np.flatnonzero(in_pat[face])
    succ = np.full(len(fv), -1)
    out_k = pos[topo.corner_edge[corners]]
    c, k = corners[out_k >= 0], out_k[out_k >= 0]
    succ[c] = np.where(cf[k] == c, nxt[cg[k]], nxt[cf[k]])
    rows_eq, rows_ub = _fans(fv, nxt, corners, succ)
    n_eq, n_ub = len(rows_eq), len(rows_ub)
    if n_eq + n_ub == 0:
        return np.zeros(m), []
    if objective == "paper":
        row, end_k, end_c, end_d, verts = _ends(s, fv, nxt, cf, np.array([r[0] for r in rows_eq], dtype=np.int64))
    else:
        row = end_k = end_c = np.zeros(0, dtype=np.int64)
        end_d, verts = np.zeros((0, 3)), np.zeros(0, dtype=np.int64)
    n_end, n_ax = len(end_k), len(verts)

    # variables: θ+ (m), θ- (m), slack_eq± (2 n_eq), slack_ub (n_ub), ρ ≥ |residual| (n_end),
    # τ ≥ the largest width growth L |θ|, the axes' steps in their tangent planes (2 n_ax),
    # and x± ≥ θ± − SOFT_TURN, what each turn goes past it (2 n_soft)
    n_slack = 2 * n_eq + n_ub
    c_rho = 2 * m + n_slack
    c_step = c_rho + n_end + 1
    # past the compact limit a turn costs (paper): steep edges may turn far, where it pays
    n_soft = m if (objective == "paper" and SOFT_TURN < max_turn) else 0
    c_soft = c_step + 2 * n_ax
    nvar = c_soft + 2 * n_soft
    area = length ** 2  # a tuck turning by θ grows by about L θ over its length L: L² θ / 2 of material
    mean_area = float(area.mean())
    big = 1e6 * mean_area * m
    if objective == "paper":  # the condition first, material to break ties
        cost = np.concatenate([1e-2 * area, 1e-2 * area, np.full(n_slack, big), np.full(n_end, mean_area), [0.0],
                               np.zeros(2 * n_ax), np.full(2 * n_soft, PAST_SOFT_COST * mean_area)])
    else:  # the largest width growth first (so turning spreads), then material
        cost = np.concatenate([area, area, np.full(n_slack, big), np.zeros(n_end),
                               [1e2 * float(area.sum()) / float(length.sum())]])

    def fan_rows(fans: Fans, slack_col: int, slack_signs: tuple[float, ...]) -> tuple[sp.csr_matrix, np.ndarray]:
        """Σα − Σ s θ (θ = θ+ − θ-) and the fans' slacks, a row per fan; b = 2π − Σα."""
        n = len(fans)
        cross = np.array([c for _, _, cr in fans for c in cr], dtype=np.int64)
        r_cross = np.repeat(np.arange(n), [len(cr) for _, _, cr in fans])
        chain = np.array([c for _, ch, _ in fans for c in ch], dtype=np.int64)
        r_chain = np.repeat(np.arange(n), [len(ch) for _, ch, _ in fans])
        ks = pos[topo.corner_edge[cross]]
        sg = np.where(cf[ks] == cross, 1.0, -1.0)
        rows = np.concatenate([r_cross, r_cross] + [np.arange(n)] * len(slack_signs))
        cols = np.concatenate([ks, m + ks] + [slack_col + j * n + np.arange(n) for j in range(len(slack_signs))])
        vals = np.concatenate([-sg, sg] + [np.full(n, sign) for sign in slack_signs])
        b = 2 * np.pi - np.bincount(r_chain, weights=alpha[chain], minlength=n)
        return sp.csr_matrix((vals, (rows, cols)), shape=(n, nvar)), b

    A_eq, b_eq = fan_rows(rows_eq, 2 * m, (1.0, -1.0))
    A_fan, b_fan = fan_rows(rows_ub, 2 * m + 2 * n_eq, (-1.0,))
    b_fan = b_fan - fan_gap
    # L (θ+ + θ-) − τ ≤ 0 for every tuck
    mr = np.arange(m)
    A_tau = sp.csr_matrix((np.concatenate([length, length, -np.ones(m)]),
                           (np.tile(mr, 3), np.concatenate([mr, m + mr, np.full(m, c_step - 1)]))), shape=(m, nvar))
    if n_soft:  # θ± − x± ≤ the soft limit: turning past it costs x±
        rr = np.arange(2 * m)
        A_soft = sp.csr_matrix((np.concatenate([np.ones(2 * m), -np.ones(2 * m)]),
                                (np.tile(rr, 2), np.concatenate([rr, c_soft + rr]))), shape=(2 * m, nvar))
    mask, (dirs, ks_pad, cs_pad) = _padded(row, len(verts), end_d, end_k.astype(float), end_c)
    ks_pad = ks_pad.astype(np.int64)
    er = np.arange(n_end)

    def fit(theta: np.ndarray, axes: np.ndarray | None) -> tuple[np.ndarray, np.ndarray]:
        return fit_vertex_axes(dirs, np.pi / 2 - cs_pad * theta[ks_pad] / 2, mask, start=axes)

    def solve(axes: np.ndarray, trust: float) -> np.ndarray:
        """The LP linearised at ``axes``, each axis free to step ``trust`` (radians) in its
        tangent plane: ±(γ + J δ − π/2 + c θ / 2) ≤ ρ for every tuck end."""
        cos = np.clip(np.einsum("ej,ej->e", end_d, axes[row]), -1.0, 1.0)
        gamma = np.arccos(cos) - np.pi / 2
        t1, t2 = tangent_basis(axes)
        sin = np.maximum(np.sqrt(1.0 - cos * cos), ZERO)
        J = -np.stack([np.einsum("ej,ej->e", end_d, t1[row]), np.einsum("ej,ej->e", end_d, t2[row])], axis=1) / sin[:, None]
        cols = np.concatenate([end_k, m + end_k, c_rho + er, c_step + 2 * row, c_step + 2 * row + 1])

        def end_rows(sign: float) -> sp.csr_matrix:
            vals = np.concatenate([sign * end_c / 2, -sign * end_c / 2, -np.ones(n_end), sign * J[:, 0], sign * J[:, 1]])
            return sp.csr_matrix((vals, (np.tile(er, 5), cols)), shape=(n_end, nvar))

        A_ub = sp.vstack([A_fan, end_rows(1.0), end_rows(-1.0), A_tau] + ([A_soft] if n_soft else []), format="csr")
        bounds = ([(0.0, max_turn * 0.999)] * (2 * m) + [(0.0, None)] * (n_slack + n_end + 1)
                  + [(-trust, trust)] * (2 * n_ax) + [(0.0, None)] * (2 * n_soft))
        b_ub = np.concatenate([b_fan, -gamma, gamma, np.zeros(m), np.full(2 * n_soft, SOFT_TURN)])
        res = linprog(cost, A_ub=A_ub, b_ub=b_ub,
                      A_eq=A_eq if n_eq else None, b_eq=b_eq if n_eq else None, bounds=bounds, method="highs")
        if res.status != 0:
            raise GeometryError(f"tuck angle LP failed: {res.message}")
        return res.x

    def stepped(axes: np.ndarray, x: np.ndarray) -> np.ndarray:
        t1, t2 = tangent_basis(axes)
        d = x[c_step:c_soft].reshape(-1, 2)
        a = axes + d[:, :1] * t1 + d[:, 1:] * t2
        return a / np.linalg.norm(a, axis=1)[:, None]

    def score(x: np.ndarray, axes: np.ndarray) -> float:
        """The LP's objective with the true residuals at ``axes`` in place of ρ."""
        theta = x[:m] - x[m:2 * m]
        r = np.arccos(np.clip(np.einsum("ej,ej->e", end_d, axes[row]), -1.0, 1.0)) - np.pi / 2 + end_c * theta[end_k] / 2
        return float(cost[:c_rho] @ x[:c_rho]) + float(cost[c_soft:] @ x[c_soft:]) + mean_area * float(np.abs(r).sum())

    # to start: the axes that suit rectangular tucks (β = π/2); none without the condition
    axes = fit(np.zeros(m), None)[0] if n_end else np.zeros((0, 3))
    x = solve(axes, 0.0)
    if n_end:
        best = np.inf
        for _ in range(8):  # refit the axes to the turns, re-solve the turns, while it improves
            axes, rms = fit(x[:m] - x[m:2 * m], axes)
            fitted = float(x[2 * m:c_rho].sum()) * big + float((rms ** 2).sum())
            if fitted >= best - FLOOR:
                break
            best, kept, kept_axes = fitted, x, axes
            x = solve(axes, 0.0)
        x, axes = kept, kept_axes
    if n_end and joint:
        # then the turns and the axes together, by sequential LPs in a trust region: joint
        # steps reach well below where the alternation stalls
        best, trust = score(x, axes), 0.2
        for _ in range(rounds):
            x_new = solve(axes, trust)
            a_new = stepped(axes, x_new)
            s_new = score(x_new, a_new)
            if s_new < best - REL * max(best, 1.0):
                x, axes, best, trust = x_new, a_new, s_new, min(2.0 * trust, 0.5)
            else:
                trust *= 0.25
                if trust < 1e-3:
                    break
    theta = x[:m] - x[m:2 * m]
    slack_eq = x[2 * m:2 * m + n_eq] + x[2 * m + n_eq:2 * m + 2 * n_eq]
    slack_ub = x[2 * m + 2 * n_eq:2 * m + 2 * n_eq + n_ub]
    tol = ZERO
    violated = sorted({rows_eq[i][0] for i in np.flatnonzero(slack_eq > tol)}
                      | {rows_ub[i][0] for i in np.flatnonzero(slack_ub > tol)})
    return theta, violated
