"""Bolts: clear of their strip's ends, at most the spacing apart, on both sides of every seam."""

import json

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from shapely.geometry import LineString, Point, Polygon

from sfs.unfold.bolts import bolt_stations, etm_bolts, flange, flange_bolts
from sfs.unfold.files import write_parts_json
from sfs.unfold.options import UnfoldOptions
from sfs.unfold.unfolding import unfold
from tests.surfaces import hardware_clearance, saddle


@settings(max_examples=60, deadline=None)
@given(length=st.floats(5.0, 200.0), width=st.floats(9.5, 30.0), slant_a=st.floats(-0.6, 0.6),
       slant_b=st.floats(-0.6, 0.6), spacing=st.floats(10.0, 60.0))
def test_stations_keep_clear_of_the_ends_and_within_the_spacing(length, width, slant_a, slant_b, spacing):
    """A tuck half of any slant: every bolt keeps its clearance from both ends, neighbours are
    at most ``spacing`` apart, and no fewer bolts would do."""
    clear = 4.5
    U, V = np.array([0.0, 0.0]), np.array([length, 0.0])
    Vm, Um = V + [width * np.tan(slant_b), width], U + [width * np.tan(slant_a), width]
    ring = np.array([U, V, Vm, Um])
    a, b = (U + Um) / 2, (V + Vm) / 2
    t = bolt_stations(ring, a, b, clear, spacing)
    pts = a + t[:, None] * (b - a)
    ends = [LineString([U, Um]), LineString([V, Vm])]
    usable = LineString([a, b]).intersection(Polygon(ring).buffer(-clear + 1e-9, join_style=2))
    if usable.is_empty or usable.length < 1e-6:
        assert len(t) <= 1  # at most the one point where the usable stretch shrinks to nothing
        return
    assert len(t) >= 1
    for p in pts:
        assert min(e.distance(Point(p)) for e in ends) >= clear - 1e-6
    if len(t) > 1:
        assert np.diff(t).max() * np.linalg.norm(b - a) <= spacing + 1e-6
    assert len(t) == max(1, int(np.ceil(usable.length / spacing - 1e-9)))


def test_a_strip_too_short_gets_no_bolt():
    """A 0.2 mm edge (the needle flanges of the issue): no bolt, not one the washer overhangs."""
    assert len(flange_bolts(np.zeros(2), np.array([0.2, 0.0]), 9.0, 4.5, 40.0)) == 0
    f, g = etm_bolts(np.array([[0, 0], [0.2, 0], [0.2, 18.0], [0, 18.0]]), 4.5, 40.0)
    assert len(f) == len(g) == 0


def test_the_two_flanges_of_a_seam_get_the_same_points():
    """The flange across the seam runs the same edge the other way, on the other side; its
    bolts must land on the same points of the edge when the two are folded back to back."""
    a, b = np.array([3.0, 1.0]), np.array([90.0, 40.0])
    mine = flange_bolts(a, b, 9.0, 4.5, 30.0)
    theirs = flange_bolts(b, a, 9.0, 4.5, 30.0)
    assert len(mine) == len(theirs) >= 3
    mid = (a + b) / 2
    # across the edge's line the two sets are mirror images (the flanges lie on either side)
    d = (b - a) / np.linalg.norm(b - a)
    along = np.sort((mine - mid) @ d)
    along_theirs = np.sort((theirs - mid) @ d)
    assert np.allclose(along, along_theirs, atol=1e-9)
    assert Polygon(flange(a, b, 9.0)).contains(Point(mine[0]))


def _flap_holes(parts):
    """(crease length, holes sorted along the crease) of every tuck half and flange written."""
    out = []
    for part in parts:
        holes = np.asarray(part["screws"], float).reshape(-1, 2)
        for r in part["regions"]:
            if r["kind"] == "face":
                continue
            ring = np.asarray(r["polygon"], float)
            poly = Polygon(ring).buffer(1e-6)
            inside = holes[[poly.contains(Point(h)) for h in holes]]
            p0, p1 = ring[0], ring[1]  # the mountain crease: U_f → V_f, or the flange's edge
            if r["id"].endswith("g"):
                p0, p1 = ring[3], ring[2]
            d = (p1 - p0) / np.linalg.norm(p1 - p0)
            out.append((float(np.linalg.norm(p1 - p0)), np.sort((inside - p0) @ d)))
    return out


@pytest.fixture(scope="module")
def long_seams(tmp_path_factory):
    """A saddle of 100 mm edges, unfolded twice: with the profile's 40 mm spacing, and with a
    spacing so long that every seam gets one bolt (the mutation)."""
    s = saddle(6, 600.0, k=0.001)
    out = {}
    for name, spacing in (("spaced", 40.0), ("one bolt", 1e6)):
        u = unfold(s, UnfoldOptions(patterns=1, parts=3, max_size=(3000, 3000), bolt_spacing=spacing))
        path = tmp_path_factory.mktemp("bolts") / "parts.json"
        write_parts_json(path, u, 3.4)
        out[name] = json.loads(path.read_text())["parts"]
    return out


def _long_seams_hold(parts, spacing=40.0, width=9.0):
    """Every strip longer than the spacing plus its two chamfers has two or more bolts, and
    no two neighbouring bolts are more than the spacing apart."""
    flaps = _flap_holes(parts)
    long = [h for L, h in flaps if L > spacing + 2 * width]
    return bool(long) and all(len(h) >= 2 for h in long) and all(
        len(h) < 2 or np.diff(h).max() <= spacing + 1e-6 for _, h in flaps)


def test_long_seams_get_two_or_more_bolts_in_the_written_parts(long_seams):
    parts = long_seams["spaced"]
    assert _long_seams_hold(parts)
    assert hardware_clearance(parts) >= 4.5 - 1e-5
    assert max(len(h) for _, h in _flap_holes(parts)) >= 3  # 100 mm edges: three bolts


def test_the_check_catches_one_bolt_per_seam(long_seams):
    """Mutation: one bolt per seam, whatever its length; the pivoting flanges show."""
    assert not _long_seams_hold(long_seams["one bolt"])


def _two_faces_laid_apart(gap):
    """Two unit-ish triangles sharing a seam edge, both in one part, laid out flat with
    their copies of the seam facing each other ``gap`` mm apart (a notch in the outline)."""
    from sfs.surface import Surface
    from sfs.unfold.polymesh import poly_topology

    v = np.array([[0.0, 0.0, 0.0], [60.0, 0.0, 0.0], [30.0, 40.0, 0.0], [30.0, -40.0, 0.0]])
    fv = np.array([0, 1, 2, 1, 0, 3])  # the seam 0-1: run 0 → 1 by the first, 1 → 0 by the second
    s = Surface(v, fv, np.array([0, 3, 6]), np.zeros(2, dtype=np.int64), 0)
    topo = poly_topology(s)
    # first face as it is (seam along y = 0, the face above); the second turned over and
    # moved so its seam runs along y = -gap with the face below
    flat = np.array([[0.0, 0.0], [60.0, 0.0], [30.0, 40.0], [60.0, -gap], [0.0, -gap], [30.0, -gap - 40.0]])
    return s, topo, flat


@pytest.mark.parametrize("gap,bare", [(10.0, True), (30.0, False)])
def test_flanges_that_would_lie_on_each_other_are_left_off(gap, bare):
    """Two flanges reaching into a 10 mm notch would share steel: the seam stays bare (and
    is reported). At 30 mm they have room (the check is not blind)."""
    from sfs.unfold.flanges import seam_flanges

    s, topo, flat = _two_faces_laid_apart(gap)
    flanged, why = seam_flanges(s, topo, [], flat, np.zeros(len(topo.edges), dtype=bool), np.zeros(2, dtype=np.int64),
                                UnfoldOptions())
    seam = int(np.flatnonzero(topo.edge_faces[:, 1] >= 0)[0])
    assert (seam in why) == bare and (seam in flanged) != bare
    if bare:
        assert "other steel" in why[seam]
