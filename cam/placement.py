"""Where a part lies on a sheet: rotate about the part's origin, then translate.

The one implementation of that rigid motion, for shapely shapes (:func:`place`), point
arrays (:func:`place_points`) and nested placements (:func:`compose`, a part placed in
another part's frame).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from shapely import affinity
from shapely.geometry.base import BaseGeometry

__all__ = ["Placement", "rotation_matrix", "place", "place_points", "compose"]


@dataclass(frozen=True)
class Placement:
    """Rotate part ``part`` by ``rotation`` degrees about its origin, then translate by
    ``translation`` (x, y) mm."""

    part: str
    rotation: float
    translation: tuple[float, float]


def rotation_matrix(degrees: float) -> np.ndarray:
    """(2, 2) float, counter-clockwise."""
    a = np.radians(degrees)
    c, s = np.cos(a), np.sin(a)
    return np.array([[c, -s], [s, c]])


def place(shape: BaseGeometry, pl: Placement) -> BaseGeometry:
    """``shape`` moved by ``pl``."""
    return affinity.translate(affinity.rotate(shape, pl.rotation, origin=(0, 0)), *pl.translation)


def place_points(points: np.ndarray, pl: Placement) -> np.ndarray:
    """(k, 2) float points moved by ``pl``."""
    return points @ rotation_matrix(pl.rotation).T + np.asarray(pl.translation)


def compose(host: Placement, inner: Placement) -> Placement:
    """The placement on the sheet of a part placed by ``inner`` in the frame of a part
    placed by ``host``: host ∘ inner."""
    x, y = place_points(np.asarray([inner.translation], dtype=float), host)[0]
    return Placement(inner.part, (host.rotation + inner.rotation) % 360.0, (float(x), float(y)))
