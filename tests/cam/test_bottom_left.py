"""Bottom-left fit: whatever it returns lies wholly inside the free region."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from shapely import affinity
from shapely.geometry import Point, Polygon, box

from cam.bottom_left import bottom_left_fit


def _placed(shape, found):
    ang, x, y = found
    return affinity.translate(affinity.rotate(shape, ang, origin=(0, 0)), x, y)


def test_empty_sheet_takes_the_corner():
    shape = Polygon([(0, 0), (40, 0), (40, 20), (0, 20)])
    found = bottom_left_fit(box(0, 0, 100, 50), shape, [0.0], step=1.0)
    assert found == pytest.approx((0.0, 0.0, 0.0))
    assert bottom_left_fit(box(0, 0, 30, 30), shape, [0.0], step=1.0) is None  # too long
    found = bottom_left_fit(box(0, 0, 30, 50), shape, [0.0, 90.0], step=1.0)  # fits only turned
    assert found is not None and found[0] == 90.0 and box(0, 0, 30, 50).contains(_placed(shape, found))


@settings(max_examples=40, deadline=None)
@given(st.integers(0, 10_000), st.integers(3, 9))
def test_fit_is_inside_the_free_region(seed, k):
    rng = np.random.default_rng(seed)
    free = box(0, 0, 300, 200)
    for _ in range(int(rng.integers(0, 6))):
        free = free.difference(Point(rng.uniform(0, 300, 2)).buffer(rng.uniform(10, 60)))
    a = np.sort(rng.uniform(0, 2 * np.pi, k))
    shape = Polygon(np.stack([np.cos(a), np.sin(a)], 1) * rng.uniform(10, 50))
    if not shape.is_valid or shape.area < 1:
        return
    found = bottom_left_fit(free, shape, [0.0, 90.0, 180.0, 270.0], step=2.0)
    if found is not None:
        assert free.buffer(1e-9).contains(_placed(shape, found))
