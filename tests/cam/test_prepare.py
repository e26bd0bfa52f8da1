"""Perforation, kerf and holes: the CAM oracles."""

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st
from shapely.geometry import LineString, Point, Polygon

from cam.prepare import perforate, prepare_part
from profiles import Perforation, load_material
from sfs_base.errors import InputError


@given(st.floats(10, 400), st.floats(0.8, 4.0), st.floats(0.1, 0.9))
def test_perforation_fraction_period_and_end_bridges(length, period, density):
    perf = Perforation(period=period, density=density, dash_width=0.05, clearance=1.0)
    kerf = 0.05
    if perf.bridge < kerf or perf.slot <= kerf:
        return
    (c,) = perforate(np.array([[0.0, 0.0], [length, 0.0]]), None, perf, kerf, "p") or [None]
    if c is None:
        assert length < perf.bridge + period + 1e-9
        return
    x = c.points[:, 0]
    # slots as the beam cuts them (half a kerf longer at each end)
    starts, ends = x[0::2] - kerf / 2, x[1::2] + kerf / 2
    assert starts[0] >= perf.bridge - 1e-9 and length - ends[-1] >= perf.bridge - 1e-9  # bridges at both ends
    assert np.allclose(ends - starts, perf.slot)
    assert np.allclose(np.diff(starts), period)
    uncut = length - np.sum(ends - starts)
    assert abs(uncut / length - density) <= (period + kerf) / length
    assert np.all(c.segments_off[1::2]) and not np.any(c.segments_off[0::2])


def test_slots_keep_clear_of_cuts():
    perf = Perforation(period=1.5, density=0.4, dash_width=0.05, clearance=1.0)
    hole = Point(50, 0).buffer(5)
    contours = perforate(np.array([[0.0, 0.0], [100.0, 0.0]]), hole.buffer(1.0), perf, 0.05, "p")
    for c in contours:
        for a, b in zip(c.points[0::2], c.points[1::2]):
            assert LineString([a, b]).distance(hole.exterior) >= 1.0 - 1e-9


def test_kerf_by_area(parts):
    m = load_material("stainless-0.5")
    k = m.kerf
    for part in parts:
        pp = prepare_part(part, m)
        outline = Polygon(next(c.points for c in pp.contours if c.kind == "outline"))
        ext = Polygon(part.polygon.exterior)
        assert outline.area == pytest.approx(ext.area + ext.length * k / 2, rel=2e-3)
        cut = Polygon(next(c.points for c in pp.contours if c.kind == "cutout"))
        orig = Polygon(part.polygon.interiors[0])
        assert cut.area == pytest.approx(orig.area - orig.length * k / 2, rel=2e-3)
        holes = [Polygon(c.points) for c in pp.contours if c.kind == "hole"]
        assert len(holes) == len(part.screws)
        r = (m.hole_diameter - k) / 2
        assert all(h.area == pytest.approx(np.pi * r * r, rel=2e-3) for h in holes)


def test_features_too_small_are_named(parts):
    m = load_material("stainless-0.5")
    from dataclasses import replace

    tiny = replace(m, hole_diameter=0.5, min_feature=0.6)
    with pytest.raises(InputError, match="minimum feature") as exc:
        prepare_part(parts[0], tiny)
    assert "T0" in str(exc.value)
    short = replace(m, valley=replace(m.valley, density=0.02))
    with pytest.raises(InputError, match="bridges"):
        prepare_part(parts[0], short)


@given(st.integers(3, 12), st.integers(1, 6), st.floats(0.2, 3.0), st.integers(0, 10_000))
def test_tabs_leave_exactly_n_uncut_bridges(k, n, width, seed):
    from cam.prepare import with_tabs

    rng = np.random.default_rng(seed)
    a = np.sort(rng.uniform(0, 2 * np.pi, k))
    ring = np.stack([np.cos(a), np.sin(a)], 1) * rng.uniform(60, 200)
    perimeter = np.linalg.norm(np.diff(np.vstack([ring, ring[:1]]), axis=0), axis=1).sum()
    if n * width * 2 > perimeter:
        return
    pts, off = with_tabs(ring, n, width)
    closed = np.vstack([pts, pts[:1]])
    seg = np.linalg.norm(np.diff(closed, axis=0), axis=1)
    assert seg.sum() == pytest.approx(perimeter)  # the same ring, only split
    assert seg[off].sum() == pytest.approx(n * width, rel=1e-6)
    runs = int(np.sum(off & ~np.roll(off, 1)))  # uncut runs, cyclically
    assert runs == n
    ring_line = LineString(np.vstack([ring, ring[:1]]))
    assert max(ring_line.distance(Point(p)) for p in pts) < 1e-6


def test_perforations_stay_on_their_part(parts):
    """A crease drawn past the outline (the fixture's folds overshoot several stars) is
    perforated only where it crosses the part: the laser never dashes a neighbour's steel."""
    m = load_material("stainless-0.5")
    overshoot = 0
    for part in parts:
        pp = prepare_part(part, m)
        inside = part.polygon.buffer(1e-6)
        overshoot += sum(not LineString(f.points).within(part.polygon) for f in part.folds)
        for c in pp.contours:
            if c.kind == "perforate":
                assert inside.contains(LineString(c.path()[0])), f"part {part.id}: a perforation leaves the part"
    assert overshoot  # the fixture draws creases past the outline, or this checks nothing


def test_a_perforation_clipped_to_its_part_ends_a_bridge_short_of_the_edge():
    perf = Perforation(period=1.5, density=0.4, dash_width=0.05, clearance=1.0)
    square = Polygon([(0, -10), (40, -10), (40, 10), (0, 10)])
    (c,) = perforate(np.array([[-30.0, 0.0], [70.0, 0.0]]), None, perf, 0.05, "p", square)
    assert c.points[:, 0].min() >= perf.bridge - 1e-9 and c.points[:, 0].max() <= 40 - perf.bridge + 1e-9


@pytest.mark.parametrize("kerf, closed", [(0.05, False), (0.04, False), (0.026, False), (0.025, True), (0.02, True)])
def test_a_dash_is_traced_round_only_when_it_is_twice_the_kerf(kerf, closed):
    """A 0.05 mm dash with a 0.04 mm kerf (a profile copied and its kerf tuned) is one pass,
    not a loop 0.01 mm wide round each dash: the crease stays one contour (issue 32)."""
    perf = Perforation(period=1.5, density=0.4, dash_width=0.05, clearance=1.0)
    contours = perforate(np.array([[0.0, 0.0], [100.0, 0.0]]), None, perf, kerf, "p")
    if closed:
        assert len(contours) == 66 and all(c.closed for c in contours)
        assert all(Polygon(c.points).area == pytest.approx((0.05 - kerf) * (perf.slot - kerf), rel=1e-6)
                   for c in contours)
    else:
        assert len(contours) == 1 and not contours[0].closed and len(contours[0].points) == 2 * 66
