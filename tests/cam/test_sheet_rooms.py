"""Sheets packed together between a comb's teeth: the comb marks off rooms exactly a sheet's
room in size, and whatever sparrow returns is kept only where a part lies whole in a room."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from shapely.geometry import Polygon, box

from cam.placement import place
from cam.sheet_rooms import SLACK, TOOTH, comb_outline, pack_sheets
from cam.strip import Clock, separation, use_clock


@settings(max_examples=60, deadline=None)
@given(st.integers(1, 6), st.floats(50, 3000), st.floats(50, 1500), st.floats(0, 10))
def test_the_comb_leaves_rooms_a_sheet_long_and_high(count, w, h, gap):
    pts, tooth, height = comb_outline(count, (w, h), gap)
    comb = Polygon(pts)
    assert comb.is_valid and comb.exterior.is_simple
    length = (count + 1) * TOOTH + count * (w + 2 * gap)
    assert comb.bounds == pytest.approx((0.0, 0.0, length, tooth + TOOTH))
    assert comb.area == pytest.approx(length * TOOTH + (count + 1) * TOOTH * tooth, rel=1e-9)
    s = separation(gap) or 0.0
    assert height == pytest.approx(2 * s + tooth + TOOTH + SLACK)  # the comb slides along, not across
    free = box(0, 0, length, tooth).difference(comb)
    rooms = [r for r in getattr(free, "geoms", [free]) if r.area > 1.0]  # no float slivers
    assert len(rooms) == count
    for r in rooms:
        x0, y0, x1, y1 = r.bounds
        # a room plus the gap sparrow keeps to the teeth on both sides, and to the spine and
        # the strip's edge (the comb at its lowest: sparrow keeps it the separation up)
        assert x1 - x0 == pytest.approx(w + 2 * gap) and y1 - y0 == pytest.approx(tooth)
    assert s + tooth == pytest.approx(h + 2 * gap - SLACK)  # the spine, the comb at its lowest


def _stars(n, seed, size):
    rng = np.random.default_rng(seed)
    out = {}
    for i in range(n):
        k = int(rng.integers(5, 8))
        a = np.sort(rng.uniform(0, 2 * np.pi, 2 * k))
        r = np.where(np.arange(2 * k) % 2 == 0, 1.0, rng.uniform(0.6, 0.9, 2 * k)) * size * rng.uniform(0.5, 1.0)
        p = Polygon(np.stack([r * np.cos(a), r * np.sin(a)], 1)).buffer(0)
        xy = np.asarray(p.exterior.coords)[:-1]
        out[f"p{i}"] = Polygon(xy - xy.min(axis=0))
    return out


@pytest.fixture
def reproducible():
    token = use_clock(Clock(reproducible=True))
    yield
    token.var.reset(token)


@pytest.mark.parametrize("seed", [0, 1])
def test_parts_packed_together_land_whole_in_their_rooms(reproducible, seed):
    shapes = _stars(14, seed, 60.0)
    room, gap = (260.0, 180.0), 4.0
    assert sum(s.area for s in shapes.values()) > room[0] * room[1]  # more than one room holds
    rooms, left = pack_sheets(list(shapes), shapes, room, 2, gap, [0.0, 90.0, 180.0, 270.0], 2.0, seed)
    placed = [p.part for r in rooms for p in r]
    assert sorted(placed + left) == sorted(shapes)  # every part once, placed or left over
    assert len(rooms) == 2 and all(rooms) and len(left) <= 2  # both rooms in use, few left
    for r in rooms:
        polys = [place(shapes[p.part], p) for p in r]
        for p, q in zip(r, polys):
            assert q.area == pytest.approx(shapes[p.part].area)  # rigid
            assert box(0, 0, *room).buffer(1e-6).contains(q), f"{p.part} leaves its room"
        for i in range(len(polys)):
            for j in range(i + 1, len(polys)):
                assert polys[i].distance(polys[j]) >= gap - 1e-6


def test_a_part_taller_than_a_room_is_left_over(reproducible):
    """The strip is a little higher than a room (the spine, the gaps): a part that fits the
    strip but no room is placed by sparrow past the comb, and kept out of every room."""
    room, gap = (300.0, 100.0), 2.0
    shapes = {"tall": box(0, 0, 60, room[1] + 2.5), "small": box(0, 0, 40, 40)}
    rooms, left = pack_sheets(list(shapes), shapes, room, 1, gap, [0.0], 1.0, 0)
    assert left == ["tall"] and [p.part for p in rooms[0]] == ["small"]
