"""Where every folded flap goes: the plane, through its edge and behind its two faces, that
a tuck (folded in half) or a seam's flange pair is folded into — chosen so that flaps do
not run through each other.

Around its edge a flap may swing through the back wedge between its two faces: fraction
0 lies against the back of the first face, 1 against the second, 0.5 halfway (where a
folder would put it). Every flap starts halfway; then, flap by flap, the fraction that
overlaps its neighbours (the flaps and faces at its two vertices) least is kept, nearest
halfway on ties, for a few sweeps.
"""

from __future__ import annotations

import numpy as np

from ..surface import Surface
from .collisions import penetration_prepared, prepare
from .creases import flap_pose, rotation_about, tuck_plane
from .polymesh import PolyTopology

__all__ = ["Flap", "wedge_direction", "choose_planes", "FRACTIONS"]

#: fractions of the back wedge tried for every flap, halfway first
FRACTIONS = (0.5, 0.35, 0.65, 0.2, 0.8)

#: a flap to place: edge id, flat leg (a, b) on the edge's 3D vertices (u, v), a flat point
#: inside it, and its flat polygon (k, 2)
Flap = tuple[int, np.ndarray, np.ndarray, int, int, np.ndarray, np.ndarray]


def wedge_direction(s: Surface, topo: PolyTopology, edge: int, fraction: float) -> np.ndarray:
    """(3,) unit direction, perpendicular to the edge, ``fraction`` of the way through the
    back wedge from the first face of the edge to the second."""
    a, b = topo.edges[edge]
    e = s.vertices[b] - s.vertices[a]
    e /= np.linalg.norm(e)
    f, g = topo.edge_faces[edge]
    back = tuck_plane(s, topo, edge)
    if g < 0:
        return back

    def inward(face: int) -> np.ndarray:
        t = np.cross(topo.normals[face], e)
        return t if np.dot(t, topo.centroids[face] - s.vertices[a]) > 0 else -t

    tf, tg = inward(f), inward(g)

    def angle(x: np.ndarray) -> float:
        return float(np.arctan2(np.dot(np.cross(tf, x), e), np.dot(tf, x)))

    span, mid = angle(tg), angle(back)
    if not (0 < mid < span or span < mid < 0):  # the back wedge is the other way round
        span -= np.copysign(2 * np.pi, span)
    return rotation_about(e, fraction * span) @ tf


def _fractions() -> tuple[float, ...]:
    return FRACTIONS  # read at call time, so a caller may narrow the search


def _polygon3(s: Surface, topo: PolyTopology, flap: Flap, fraction: float) -> np.ndarray:
    e, a, b, u, v, inside, poly = flap
    R, t = flap_pose(a, b, inside, s.vertices[u], s.vertices[v], wedge_direction(s, topo, e, fraction))
    return np.column_stack([poly, np.zeros(len(poly))]) @ R.T + t


def choose_planes(s: Surface, topo: PolyTopology, flaps: list[Flap], clearance: float, sweeps: int = 3
                  ) -> dict[int, float]:
    """The back-wedge fraction of every flap's edge (see module docstring)."""
    fo, fv = s.face_offsets, s.face_vertices
    faces_at: dict[int, list[int]] = {}
    for f in range(s.n_faces):
        for w in fv[fo[f]:fo[f + 1]].tolist():
            faces_at.setdefault(w, []).append(f)
    flaps_at: dict[int, list[int]] = {}
    for k, fl in enumerate(flaps):
        for w in (fl[3], fl[4]):
            flaps_at.setdefault(w, []).append(k)
    frac = {fl[0]: 0.5 for fl in flaps}
    cur = [prepare(_polygon3(s, topo, fl, 0.5)) for fl in flaps]
    face_prep = [prepare(s.vertices[fv[fo[f]:fo[f + 1]]]) for f in range(s.n_faces)]
    todo = set(range(len(flaps)))
    for _ in range(sweeps):
        changed: set[int] = set()
        for k in sorted(todo):
            fl = flaps[k]
            e, _, _, u, v = fl[:5]
            own = set(topo.edge_faces[e].tolist())
            near = [j for j in {*flaps_at[u], *flaps_at[v]} if flaps[j][0] != e]
            others = [cur[j] for j in near] + [face_prep[f] for f in {*faces_at[u], *faces_at[v]} if f not in own]
            others = [q for q in others if q is not None]

            def cost_of(P: object) -> float:
                return sum(max(0.0, penetration_prepared(P, Q) - clearance) for Q in others)  # type: ignore[arg-type]

            best, best_P = frac[e], cur[k]
            best_cost = cost_of(best_P) if best_P is not None else 0.0
            if best_cost == 0.0:
                continue
            for x in _fractions():
                if x == frac[e]:
                    continue
                P = prepare(_polygon3(s, topo, fl, x))
                if P is None:
                    continue
                cost = cost_of(P)
                if cost < best_cost - 1e-9:
                    best, best_cost, best_P = x, cost, P
                if cost == 0.0:
                    break
            if best != frac[e]:
                frac[e], cur[k] = best, best_P
                changed.update(near)
                changed.add(k)
        if not changed:
            break
        todo = changed  # only flaps whose neighbourhood moved are looked at again
    return frac
