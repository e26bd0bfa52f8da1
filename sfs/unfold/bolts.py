"""Where the bolts of a tuck or a seam go.

A tuck half or a flange is a convex strip along its surface edge; its bolts sit on the
strip's middle line, each clear of the strip's ends by the hardware's radius plus a margin,
and never more than the profile's bolt spacing apart, so a long seam gets two or more bolts
and does not pivot. A strip too short to carry one bolt with its hardware gets none: it is
reported, never given a bolt that the washer would overhang.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np
import shapely

from sfs_base.tol import FLOOR, REL

if TYPE_CHECKING:
    from shapely.geometry import Polygon

    from .options import UnfoldOptions

__all__ = ["bolt_stations", "etm_bolts", "flange", "flange_bolts", "hole_problems"]


def bolt_stations(ring: np.ndarray, a: np.ndarray, b: np.ndarray, clear: float, spacing: float) -> np.ndarray:
    """Bolt stations t (n,) in [0, 1] on the segment a → b (2,) inside the convex ring (m, 2).

    Every station keeps ``clear`` from each side of the ring that crosses the line (the
    strip's ends); sides parallel to it (its creases) are the hole checks' business. The
    usable stretch [t0, t1] is cut into n = ceil(length / spacing) equal lengths with a
    bolt in the middle of each, so bolts are at most ``spacing`` apart. Empty when the
    stretch is shorter than nothing: no bolt fits with its hardware.
    """
    p = np.asarray(ring, float)
    d = np.roll(p, -1, axis=0) - p
    length = np.linalg.norm(d, axis=1)
    ok = length > FLOOR
    p, d, length = p[ok], d[ok], length[ok]
    area = 0.5 * float(np.sum(p[:, 0] * np.roll(p[:, 1], -1) - np.roll(p[:, 0], -1) * p[:, 1]))
    inward = np.stack([-d[:, 1], d[:, 0]], axis=1) / length[:, None] * (1.0 if area > 0 else -1.0)
    ab = b - a
    span = float(np.linalg.norm(ab))
    c0 = np.einsum("ij,ij->i", a[None] - p, inward)  # signed distance from each side at t = 0
    c1 = inward @ ab  # its change per unit t
    crossing = np.abs(c1) > REL * max(span, 1.0)
    lo, hi = 0.0, 1.0
    for g0, g1 in zip(c0[crossing], c1[crossing]):
        t = (clear - g0) / g1
        if g1 > 0:
            lo = max(lo, t)
        else:
            hi = min(hi, t)
    if hi < lo:
        return np.zeros(0)
    n = max(1, int(np.ceil((hi - lo) * span / spacing - REL)))
    return lo + (np.arange(n) + 0.5) * (hi - lo) / n


def etm_bolts(quad: np.ndarray, clear: float, spacing: float, half: np.ndarray | None = None
              ) -> tuple[np.ndarray, np.ndarray]:
    """The bolt pairs of an ETM (U_f, V_f, V_g, U_g) (4, 2): each (n, 2), on the lines halfway
    between the valley and each leg, mirror images across the valley, so the two halves'
    holes meet when the tuck is folded in half; ``half`` (4, 2) is its first half when its
    corners are cut back (U_f V_f q_v q_u: the holes keep clear of the cut too)."""
    U_f, V_f, V_g, U_g = quad
    Um, Vm = (U_f + U_g) / 2, (V_f + V_g) / 2
    af, bf = (U_f + Um) / 2, (V_f + Vm) / 2
    ag, bg = (U_g + Um) / 2, (V_g + Vm) / 2
    inside = np.array([U_f, V_f, Vm, Um]) if half is None else half
    t = bolt_stations(inside, af, bf, clear, spacing)[:, None]
    return af + t * (bf - af), ag + t * (bg - ag)


def flange(a: np.ndarray, b: np.ndarray, width: float) -> np.ndarray:
    """A chamfered strip (4, 2) of ``width`` on the right of a → b (outside a CCW face)."""
    d = b - a
    L = float(np.linalg.norm(d))
    dh = d / L
    r = np.array([dh[1], -dh[0]])
    c = min(width, 0.45 * L)
    return np.array([a, b, b + width * r - c * dh, a + width * r + c * dh])


def flange_bolts(a: np.ndarray, b: np.ndarray, width: float, clear: float, spacing: float) -> np.ndarray:
    """Bolt centres (n, 2) of the flange on a → b: on its middle line, stations symmetric
    about the edge's midpoint, so the flange across the seam (the same edge run b → a)
    gets the same points."""
    d = (b - a) / np.linalg.norm(b - a)
    r = np.array([d[1], -d[0]]) * (width / 2)
    t = bolt_stations(flange(a, b, width), a + r, b + r, clear, spacing)
    t = (t + 1.0 - t[::-1]) / 2  # exactly symmetric (the chamfers are)
    return (a + r) + t[:, None] * (b - a)


def hole_problems(geom: Polygon, holes: np.ndarray, creases: list[np.ndarray], opts: UnfoldOptions) -> list[str]:
    """Holes (s, 2) of a part ``geom`` that break out of the material, lack their margin to
    an edge, or sit too close to a crease (each (2, 2)); vectorised over the holes: a part
    can hold hundreds."""
    if not len(holes):
        return []
    clear = max(opts.hole, opts.washer) / 2 + opts.margin * 0.999  # the hardware must fit, not only the hole
    pts = shapely.points(holes)
    breaks = ~shapely.covers(geom, shapely.buffer(pts, opts.hole / 2, quad_segs=16))
    edge = shapely.distance(geom.boundary, pts) < clear
    crease = np.zeros(len(holes), dtype=bool)
    if creases:
        lines = shapely.multilinestrings(creases)
        crease = shapely.distance(lines, pts) < clear
    out = []
    for h, b, e, c in zip(holes, breaks, edge, crease):
        if b:
            out.append(f"screw hole at ({h[0]:.1f}, {h[1]:.1f}) breaks out of the part")
        elif e:
            out.append(f"screw hole at ({h[0]:.1f}, {h[1]:.1f}) is closer than {clear:.2f} mm to an edge")
        elif c:
            out.append(f"screw hole at ({h[0]:.1f}, {h[1]:.1f}) is closer than {clear:.2f} mm to a crease")
    return out
