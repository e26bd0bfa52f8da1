"""A bar-and-hinge model of crease patterns (Schenk & Guest; Ghassaei et al.'s Origami
Simulator), built from FOLD objects and solved for all of them at once.

Every FOLD face is triangulated; every triangle side is a *bar* that resists stretching,
every side two triangles share a *hinge* whose dihedral angle is pulled toward a target: a
crease (``M``/``V``) toward its share of the written fold angle, a panel's inner diagonal
or an ``F`` edge toward flat. The bars are stiff (``BAR_STIFFNESS``), the panels' diagonals
stiff (``PANEL_STIFFNESS``), the creases soft (``CREASE_STIFFNESS``): where the pattern can
fold rigidly toward its targets the bars stay unstretched and the creases lag instead;
where it cannot, the steel strains, and the strain says by how much.

Equilibrium is found by a damped Gauss–Newton on the weighted residuals (bar strains,
hinge angle errors) of every part together: one sparse system, a part's first triangle
held in place, each part damped as its own steps ask.

The hinge angle follows FOLD's sign: positive for a valley (the far triangle rising toward
the viewer of the crease pattern, +z), in radians here.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
import scipy.sparse as sp
import shapely
from scipy.sparse.linalg import splu

from sfs_base.errors import InputError

__all__ = ["BarHinge", "bar_hinge", "hinge_angles", "hinge_gradients", "bar_strains", "equilibrium",
           "BAR_STIFFNESS", "PANEL_STIFFNESS", "CREASE_STIFFNESS"]

#: weights of the squared residuals per unit length: a bar's strain, a panel's bend and a
#: crease's lag (rad). A strain of 1e-3 costs what 0.1 rad of crease lag does.
BAR_STIFFNESS = 1e4
PANEL_STIFFNESS = 30.0
CREASE_STIFFNESS = 1.0


@dataclass(frozen=True)
class BarHinge:
    """The model of one or more crease patterns, their vertices numbered in turn.

    flat (n, 3) the crease patterns' vertices (z = 0); folded (n, 3) their written folded
    form (NaN where a file has none); part (n,) which pattern a vertex is of; bars (b, 2)
    and rest (b,) their flat lengths; hinges (h, 4) vertex ids (a, b, c, d): the side a → b
    with the triangle (a, b, c) on its left and (b, a, d) on its right; target (h,) the
    written fold angle (rad; 0 for a panel's); crease (h,) True for M/V creases; unit (h,)
    what each crease folds (a tuck "t12", a flange "s7", or "faces"; "" for a panel's); length (h,) the side's flat length; faces:
    per FOLD face its vertex ids; corners (f, w) the same padded by repeating the last;
    face_part (f,); face_name (f,) region names; pinned (p,) vertices held in place (a
    triangle of each part); surface (n,) the surface vertex each vertex lies on (the FOLD
    field ``vertices_sfs:surfaceVertex``; −1 for none or unknown).
    """

    flat: np.ndarray
    folded: np.ndarray
    part: np.ndarray
    bars: np.ndarray
    rest: np.ndarray
    hinges: np.ndarray
    target: np.ndarray
    crease: np.ndarray
    unit: list[str]
    length: np.ndarray
    faces: list[np.ndarray]
    corners: np.ndarray
    face_part: np.ndarray
    face_name: list[str]
    pinned: np.ndarray
    surface: np.ndarray


def _triangles(ring: np.ndarray) -> np.ndarray:
    """(t, 3) indices into ring (k, 2), a simple counterclockwise polygon, of a constrained
    Delaunay triangulation that uses every corner (a corner on a straight side included)."""
    if len(ring) == 3:
        return np.array([[0, 1, 2]])
    tris = shapely.get_parts(shapely.constrained_delaunay_triangles(shapely.Polygon(ring)))
    P = shapely.get_coordinates(tris).reshape(len(tris), 4, 2)[:, :3]
    d = np.linalg.norm(P[:, :, None, :] - ring[None, None], axis=3)  # (t, 3, k)
    T = d.argmin(axis=2)
    x, y = ring[T, 0], ring[T, 1]
    ccw = (x[:, 1] - x[:, 0]) * (y[:, 2] - y[:, 0]) - (x[:, 2] - x[:, 0]) * (y[:, 1] - y[:, 0]) > 0
    T[~ccw] = T[~ccw][:, [0, 2, 1]]
    return T


def _unit(names: list[str]) -> str:
    """What a crease between regions of these names folds: its tuck ("t12" of "t12f"), its
    seam's flange ("s7" of "s7:31"), or else "faces"."""
    for n in names:
        if n.startswith("t") and n[-1:] in ("f", "g"):
            return n[:-1]
        if n.startswith("s") and ":" in n:
            return n.partition(":")[0]
    return "faces"


def bar_hinge(folds: list[dict[str, Any]], source: str = "FOLD") -> BarHinge:
    """The model of FOLD objects (a ``creasePattern`` frame with ``edges_foldAngle``, in
    degrees). Raises :class:`InputError` for a file without the fields or a face that is
    not a simple polygon."""
    flat, folded, part, faces, face_part, names, surface = [], [], [], [], [], [], []
    bars: dict[tuple[int, int], int] = {}
    sides: dict[tuple[int, int], list[tuple[int, int, int]]] = {}  # (lo, hi) → (a, b, wing) per triangle
    angle: dict[tuple[int, int], float] = {}
    unit: dict[tuple[int, int], str] = {}
    pinned: list[int] = []
    at = 0
    for p, doc in enumerate(folds):
        try:
            V = np.asarray(doc["vertices_coords"], float)[:, :2]
            F = doc["faces_vertices"]
            E, A, R = doc["edges_vertices"], doc["edges_assignment"], doc["edges_foldAngle"]
        except (KeyError, IndexError, TypeError, ValueError) as e:
            raise InputError(f"is not a FOLD crease pattern with fold angles ({e})", source=source,
                             obj=str(doc.get("file_title", p))) from None
        region = doc.get("faces_sfs:region", [f"face {i}" for i in range(len(F))])
        frame = (doc.get("file_frames") or [{}])[0].get("vertices_coords")
        flat.append(np.column_stack([V, np.zeros(len(V))]))
        folded.append(np.asarray(frame, float) if frame is not None else np.full((len(V), 3), np.nan))
        part.append(np.full(len(V), p))
        surface.append(np.asarray(doc.get("vertices_sfs:surfaceVertex", [-1] * len(V)), np.int64).reshape(len(V)))
        face_of_side: dict[tuple[int, int], list[int]] = {}
        for fi, f in enumerate(F):
            ring = np.asarray(f, int)
            for a, b in zip(ring.tolist(), np.roll(ring, -1).tolist()):
                face_of_side.setdefault((min(a, b), max(a, b)), []).append(fi)
            try:
                T = ring[_triangles(V[ring])]
            except (ValueError, shapely.errors.GEOSException) as e:
                raise InputError(f"face {fi} is not a simple polygon ({e})", source=source,
                                 obj=str(doc.get("file_title", p))) from None
            for t in T.tolist():
                if not pinned or len(pinned) < 3 * (p + 1):
                    pinned += [at + v for v in t]
                for a, b, c in ((t[0], t[1], t[2]), (t[1], t[2], t[0]), (t[2], t[0], t[1])):
                    key = (at + min(a, b), at + max(a, b))
                    bars.setdefault(key, len(bars))
                    sides.setdefault(key, []).append((at + a, at + b, at + c))
            faces.append(ring + at)
            face_part.append(p)
            names.append(str(region[fi]))
        for (a, b), kind, rho in zip(E, A, R):
            key = (at + min(a, b), at + max(a, b))
            if kind in ("M", "V"):
                angle[key] = np.radians(float(rho))
                unit[key] = _unit([names[len(names) - len(F) + fi] for fi in face_of_side.get((min(a, b), max(a, b)), [])])
        at += len(V)
    X = np.concatenate(flat)
    B = np.array(list(bars), dtype=np.int64).reshape(-1, 2)
    H, tgt, cr, units = [], [], [], []
    for key, tri in sides.items():
        if len(tri) != 2:
            continue
        (a, b, c), (a2, b2, d) = tri
        if (a2, b2) != (b, a):  # both triangles counterclockwise: the shared side runs both ways
            raise InputError("two faces overlap along a side (not counterclockwise)", source=source,
                             obj=f"vertices {a}, {b}")
        H.append((a, b, c, d))
        tgt.append(angle.get(key, 0.0))
        cr.append(key in angle)
        units.append(unit.get(key, ""))
    Hn = np.array(H, dtype=np.int64).reshape(-1, 4)
    return BarHinge(flat=X, folded=np.concatenate(folded), part=np.concatenate(part), bars=B,
                    rest=np.linalg.norm(X[B[:, 1]] - X[B[:, 0]], axis=1), hinges=Hn, target=np.array(tgt, float),
                    crease=np.array(cr, bool), unit=units,
                    length=np.linalg.norm(X[Hn[:, 1]] - X[Hn[:, 0]], axis=1), faces=faces, corners=_padded(faces),
                    face_part=np.array(face_part, np.int64), face_name=names, pinned=np.array(pinned, np.int64),
                    surface=np.concatenate(surface) if surface else np.zeros(0, np.int64))


def _padded(faces: list[np.ndarray]) -> np.ndarray:
    """(f, w) the faces' vertex ids, each padded to the longest by repeating its last."""
    w = max((len(f) for f in faces), default=0)
    return np.array([np.concatenate([f, np.repeat(f[-1:], w - len(f))]) for f in faces], np.int64).reshape(-1, w)


def _normals(X: np.ndarray, H: np.ndarray) -> tuple[np.ndarray, ...]:
    a, b, c, d = (X[H[:, i]] for i in range(4))
    e = b - a
    n1 = np.cross(e, c - a)  # (a, b, c), counterclockwise: +z when flat
    n2 = np.cross(a - b, d - b)  # (b, a, d)
    return e, n1, n2, a, c, d


def hinge_angles(X: np.ndarray, H: np.ndarray) -> np.ndarray:
    """(h,) fold angle of every hinge (rad, valley positive, in (−π, π]) of vertices X (n, 3)."""
    e, n1, n2, *_ = _normals(X, H)
    L = np.linalg.norm(e, axis=1)
    sin = np.einsum("ij,ij->i", np.cross(n2, n1), e) / L
    return np.arctan2(sin, np.einsum("ij,ij->i", n1, n2))


def hinge_gradients(X: np.ndarray, H: np.ndarray) -> np.ndarray:
    """(h, 4, 3) the gradient of each hinge's angle with respect to its vertices a, b, c, d:
    a wing moves the angle by its displacement along its triangle's normal over its height;
    the edge's ends carry the rest (translations and turns leave the angle as it is)."""
    e, n1, n2, a, c, d = _normals(X, H)
    ee = np.einsum("ij,ij->i", e, e)
    L = np.sqrt(ee)
    A1, A2 = np.einsum("ij,ij->i", n1, n1), np.einsum("ij,ij->i", n2, n2)  # (2 × area)²
    gc = n1 * (L / A1)[:, None]  # n̂ / h = n L / |n|²
    gd = n2 * (L / A2)[:, None]
    tc = np.einsum("ij,ij->i", c - a, e) / ee  # where each wing's foot lies along the edge
    td = np.einsum("ij,ij->i", d - a, e) / ee
    ga = -(1 - tc)[:, None] * gc - (1 - td)[:, None] * gd
    gb = -tc[:, None] * gc - td[:, None] * gd
    return np.stack([ga, gb, gc, gd], axis=1)


def bar_strains(X: np.ndarray, model: BarHinge) -> np.ndarray:
    """(b,) (length − rest) / rest of every bar."""
    B = model.bars
    return np.linalg.norm(X[B[:, 1]] - X[B[:, 0]], axis=1) / model.rest - 1.0


def _wrap(t: np.ndarray) -> np.ndarray:
    return (t + np.pi) % (2 * np.pi) - np.pi


def _residuals(model: BarHinge, X: np.ndarray, target: np.ndarray, previous: np.ndarray, wb: np.ndarray,
               wh: np.ndarray, on_b: np.ndarray | slice = slice(None), on_h: np.ndarray | slice = slice(None)
               ) -> tuple[np.ndarray, np.ndarray]:
    """(weighted residuals of the bars ``on_b`` and then the hinges ``on_h``, their hinge
    angles followed on from ``previous`` (h,))."""
    B, H = model.bars[on_b], model.hinges[on_h]
    theta = previous[on_h] + _wrap(hinge_angles(X, H) - previous[on_h])
    ln = np.linalg.norm(X[B[:, 1]] - X[B[:, 0]], axis=1)
    return np.concatenate([wb[on_b] * (ln - model.rest[on_b]), wh[on_h] * (theta - target[on_h])]), theta


def equilibrium(model: BarHinge, X: np.ndarray, target: np.ndarray, previous: np.ndarray,
                iterations: int = 16, tolerance_mm: float = 1e-2, held: np.ndarray | None = None
                ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Damped Gauss–Newton from X (n, 3) toward the least weighted residuals with hinge
    targets (h,) rad; ``previous`` (h,) the hinge angles last seen, to follow angles past
    ±π. Each part is damped on its own: plain Gauss–Newton converges from a flat start,
    where its first steps stretch the bars, but oscillates where a loop of creases cannot
    follow its targets, so a part whose steps stop shrinking is damped ten times harder
    (Marquardt's scaling) and one whose steps shrink ten times less; a part whose step is
    within ``tolerance_mm`` rests, and the system shrinks to the parts still moving.
    ``held`` (parts,) True: parts left where X has them (placed otherwise).

    Returns (X, the hinge angles, per part (parts,) its last step in mm if it is still
    moving after ``iterations``, else 0: a part whose last step is over ``tolerance_mm``
    has not settled, and its X is no equilibrium)."""
    n = len(X)
    B, H = model.bars, model.hinges
    parts = int(model.part.max()) + 1 if n else 0
    bar_part, hinge_part = model.part[B[:, 0]], model.part[H[:, 0]]
    dof_part = np.repeat(model.part, 3)
    pinned = np.zeros(3 * n, bool)
    pinned[(3 * model.pinned[:, None] + np.arange(3)).ravel()] = True
    wb = np.sqrt(BAR_STIFFNESS * model.rest / model.rest.mean()) / model.rest
    kh = np.where(model.crease, CREASE_STIFFNESS, PANEL_STIFFNESS)
    wh = np.sqrt(kh * model.length / model.length.mean())
    cols_b = 3 * B[:, [0, 0, 0, 1, 1, 1]] + np.tile(np.arange(3), 2)  # (b, 6) the dofs of a bar's row
    cols_h = 3 * np.repeat(H, 3, axis=1) + np.tile(np.arange(3), 4)  # (h, 12)
    X = np.array(X, float)
    flat = X.reshape(-1)  # a view: a step moves X
    r, theta = _residuals(model, X, target, previous, wb, wh)
    damping = np.full(parts, 1e-9)
    last = np.full(parts, np.inf)
    moving = np.ones(parts, bool) if held is None else ~held
    for _ in range(iterations):
        # the system of the parts still moving only, numbered afresh: the others rest
        bi, hi = np.flatnonzero(moving[bar_part]), np.flatnonzero(moving[hinge_part])
        dofs = np.flatnonzero(moving[dof_part] & ~pinned)
        if not len(dofs):
            break
        col = np.full(3 * n, -1)
        col[dofs] = np.arange(len(dofs))
        D = X[B[bi, 1]] - X[B[bi, 0]]
        u = D / np.linalg.norm(D, axis=1)[:, None]
        vals = np.concatenate([(np.concatenate([-u, u], axis=1) * wb[bi, None]).ravel(),
                               (hinge_gradients(X, H[hi]).reshape(-1, 12) * wh[hi, None]).ravel()])
        rows = np.concatenate([np.repeat(np.arange(len(bi)), 6), len(bi) + np.repeat(np.arange(len(hi)), 12)])
        cols = col[np.concatenate([cols_b[bi].ravel(), cols_h[hi].ravel()])]
        on = cols >= 0  # a pinned vertex's dofs are no unknowns
        J = sp.csr_matrix((vals[on], (rows[on], cols[on])), shape=(len(bi) + len(hi), len(dofs)))
        JtJ = (J.T @ J).tocsc()
        diag = JtJ.diagonal()
        lu = splu(JtJ + sp.diags(damping[dof_part[dofs]] * diag + 1e-12 * diag.mean(), format="csc"),
                  permc_spec="COLAMD", diag_pivot_thresh=0.0, options={"SymmetricMode": True})
        dx = -lu.solve(J.T @ np.concatenate([r[bi], r[len(B) + hi]]))
        flat[dofs] += dx
        rb_rh, theta[hi] = _residuals(model, X, target, theta, wb, wh, bi, hi)
        r[bi], r[len(B) + hi] = rb_rh[:len(bi)], rb_rh[len(bi):]
        part_step = np.zeros(parts)
        np.maximum.at(part_step, dof_part[dofs], np.abs(dx))
        # a part whose steps stop shrinking is oscillating: damp it harder, else let it go
        shrinking = part_step < 0.7 * last
        moving &= ~(shrinking & (part_step < tolerance_mm) & (damping < 1e-3))
        damping = np.where(shrinking, np.maximum(damping / 10.0, 1e-9), np.minimum(damping * 10.0, 1e6))
        last = np.where(moving, part_step, last)
    return X, theta, np.where(moving, last, 0.0)
