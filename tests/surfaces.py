"""Surfaces the tests unfold (a helper module, not tests)."""

import numpy as np

from sfs.surface import Surface


def saddle(n=12, size=600.0, k=0.0015, holes=()):
    """z = k (x² − y²) on a grid: a translational surface, so every quad is planar."""
    xs = np.linspace(-size / 2, size / 2, n + 1)
    X, Y = np.meshgrid(xs, xs, indexing="ij")
    V = np.stack([X.ravel(), Y.ravel(), (k * (X ** 2 - Y ** 2)).ravel()], 1)
    faces = [[i * (n + 1) + j, (i + 1) * (n + 1) + j, (i + 1) * (n + 1) + j + 1, i * (n + 1) + j + 1]
             for i in range(n) for j in range(n) if (i, j) not in set(holes)]
    return Surface(V, np.concatenate(faces), np.arange(0, 4 * len(faces) + 1, 4), np.full((len(faces), 2), -1), 0)


def hardware_clearance(records):
    """Least distance from a screw centre to a crease or its part's boundary, over the part
    records of parts.json."""
    from shapely.geometry import LineString, Point, Polygon

    least = np.inf
    for part in records:
        poly = Polygon(part["outline"], part["cutouts"])
        lines = [LineString(f["points"]) for f in part["folds"]]
        for h in part["screws"]:
            pt = Point(h)
            least = min(least, poly.boundary.distance(pt), min((ln.distance(pt) for ln in lines), default=np.inf))
    return least
