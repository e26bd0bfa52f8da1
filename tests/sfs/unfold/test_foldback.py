"""The written parts fold back onto the surface, and every kind of mistake in them shows."""

import copy
import json

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from sfs.surface import Surface
from sfs.unfold.files import part_record, write_parts_json, write_unfolding
from sfs.unfold.foldback import TOLERANCE_MM, fold_back
from sfs.unfold.options import UnfoldOptions
from sfs.unfold.unfolding import unfold
from sfs_base.errors import GeometryError
from tests.surfaces import hardware_clearance, saddle


def written(u, tmp_path):
    path = tmp_path / "parts.json"
    write_parts_json(path, u, 3.4)
    return json.loads(path.read_text())


@pytest.fixture(scope="module")
def hp(tmp_path_factory):
    s = saddle()
    u = unfold(s, UnfoldOptions(patterns=4, parts=7))
    return s, u, written(u, tmp_path_factory.mktemp("fb"))


def test_the_written_parts_fold_onto_the_surface(hp):
    s, u, data = hp
    assert data["format"] == 2
    fb = fold_back(data["parts"], s.vertices)
    assert fb.faces == s.n_faces and fb.parts == len(u.parts)
    assert fb.worst_mm < 1e-4  # the file's 6 decimals
    assert fb.hole_pairs > 100 and fb.split_tucks > 0


def _crease(data, kind):
    for part in data["parts"]:
        for f in part["folds"]:
            if f["kind"] == kind and f["between"][0]:
                return f
    raise AssertionError(kind)


@pytest.mark.parametrize("mutation", ["crease", "angle", "face", "placement", "valley"])
def test_a_mistake_in_the_file_is_caught(hp, mutation):
    s, _, data = hp
    bad = copy.deepcopy(data)
    if mutation in ("crease", "valley"):  # a crease line moved 0.5 mm across itself
        f = _crease(bad, "mountain" if mutation == "crease" else "valley")
        p0, p1 = np.array(f["points"][0]), np.array(f["points"][1])
        n = np.array([-(p1 - p0)[1], (p1 - p0)[0]]) / np.linalg.norm(p1 - p0)
        f["points"][0] = (p0 + 0.5 * n).tolist()
        f["points"][1] = (p1 + 0.5 * n).tolist()
    elif mutation == "angle":  # one fold 1 degree off
        _crease(bad, "mountain")["angle"] += 1.0
    elif mutation == "face":  # one face's flat corners moved 0.5 mm
        part = next(p for p in bad["parts"] if sum(r["kind"] == "face" for r in p["regions"]) > 1)
        r = [r for r in part["regions"] if r["kind"] == "face"][1]
        r["polygon"] = (np.array(r["polygon"]) + [0.5, 0.0]).tolist()
    else:  # one part placed 0.5 mm off in its pattern
        part = next(p for p in bad["parts"] if any(r["kind"] == "tuck" for r in p["regions"]))
        part["placement"]["translation"][0] += 0.5
    assert fold_back(bad["parts"], s.vertices).worst_mm > TOLERANCE_MM


def test_unfold_refuses_parts_that_miss_the_surface(hp, tmp_path):
    s, u, _ = hp
    v = s.vertices.copy()
    v[20] += [0.0, 0.0, 1.0]  # the surface the parts are folded onto is not theirs
    other = type(u)(Surface(v, s.face_vertices, s.face_offsets, s.face_source, 0), u.patterns, u.parts, u.report)
    with pytest.raises(GeometryError, match="fold back"):
        write_unfolding(other, tmp_path / "out", 3.4)


@settings(max_examples=4, deadline=None)
@given(st.integers(5, 9), st.floats(0.0008, 0.0025), st.integers(0, 1000))
def test_random_saddles_fold_back(n, k, seed):
    s = saddle(n, 500.0, k=k)
    u = unfold(s, UnfoldOptions(patterns=2, parts=3, max_size=(2000.0, 2000.0)))  # the fold, not the size
    records = json.loads(json.dumps([part_record(p, 3.4) for p in u.parts]))  # as parts.json holds them
    assert fold_back(records, s.vertices).worst_mm < 1e-4


def test_overlap_length_measures_how_far_polygons_run_through_each_other():
    from sfs.unfold.collisions import overlap_length

    square = np.array([[0, 0, 0], [10, 0, 0], [10, 10, 0], [0, 10, 0]], float)
    across = np.array([[5, -5, -5], [5, 15, -5], [5, 15, 5], [5, -5, 5]], float)  # cuts it in two
    assert overlap_length(square, across) == pytest.approx(10.0)
    beside = across + [20, 0, 0]
    assert overlap_length(square, beside) == 0.0
    at_a_corner = np.array([[10, 10, 0], [10, 10, 5], [15, 15, 5], [15, 15, 0]], float)  # touches at (10, 10)
    assert overlap_length(square, at_a_corner) == pytest.approx(0.0, abs=1e-9)
    half_in = across + [0, 10, 0]  # goes in from the side: 5 mm of it inside
    assert overlap_length(square, half_in) == pytest.approx(5.0)


@pytest.fixture(scope="module")
def bridge():
    from sfs.design import DesignOptions, design
    from sfs.examples import example

    return design(example("bridge"), DesignOptions(size=620.0)).solutions[0].surface


def uncut(monkeypatch):
    """Tuck corners never cut back (sfs.unfold.corner_cuts): tucks keep their full ETMs."""
    from sfs.unfold import unfolding

    monkeypatch.setattr(unfolding, "cut_vertex_corners", lambda s, topo, layouts, opts, fractions=None: (list(layouts), 0))
    monkeypatch.setattr(unfolding, "cut_crossing_corners", lambda s, topo, layouts, part_of, opts: (list(layouts), 0, []))


def test_flap_planes_are_chosen_to_clear_each_other(bridge, monkeypatch):
    """On the bridge with uncut tucks, tucks folded halfway between their faces run through
    each other (three pairs, up to 5.6 mm); in the chosen planes none does, and the
    fold-back sees it from the written files alone."""
    uncut(monkeypatch)
    counts, by_eye = {}, {}
    for planes in ("halfway", "chosen"):
        u = unfold(bridge, UnfoldOptions(patterns=4, parts=7, flap_planes=planes, reslit_rounds=0))
        fb = fold_back(json.loads(json.dumps([part_record(p, 3.4) for p in u.parts])), bridge.vertices)
        assert fb.worst_mm < 1e-4
        counts[planes] = (fb.collision_count, max((c.depth_mm for c in fb.collisions), default=0.0))
        by_eye[planes] = sorted((c.a, c.b, round(c.depth_mm, 6)) for c in fb.halfway_collisions)
    assert counts["halfway"][0] >= 2 and counts["halfway"][1] > 2.0
    assert counts["chosen"] == (0, 0.0)
    # the fold-back's own halfway re-fold of either file finds exactly the collisions of the
    # file written halfway (the layouts are the same: only the planes differ)
    assert by_eye["chosen"] == by_eye["halfway"] and len(by_eye["halfway"]) == counts["halfway"][0]


def test_collisions_are_refused_unless_allowed(bridge, tmp_path, monkeypatch):
    uncut(monkeypatch)
    u = unfold(bridge, UnfoldOptions(patterns=4, parts=7, flap_planes="halfway", reslit_rounds=0))
    with pytest.raises(GeometryError, match="run through"):
        write_unfolding(u, tmp_path / "refused", 3.4)
    r = write_unfolding(u, tmp_path / "allowed", 3.4, allow_collisions=True)
    written = json.loads((tmp_path / "allowed" / "report.json").read_text())["fold_back"]
    assert written["collision_count"] == r.fold_back.collision_count >= 2


@pytest.fixture(scope="module")
def random_cells():
    """Random Voronoi cells at 560 mm: with uncut tucks, one deep tuck behind a 141° edge
    runs into a face in every plane behind its faces."""
    from sfs.design import DesignOptions, design
    from sfs.examples import voronoi

    return design(voronoi(3, seed=3), DesignOptions(size=560.0)).solutions[0].surface


def test_a_tuck_no_plane_clears_is_slit_into_a_seam(random_cells, monkeypatch):
    uncut(monkeypatch)  # a cut corner clears this tuck: the slit is shown on the uncut one
    s = random_cells
    kept = unfold(s, UnfoldOptions(reslit_rounds=0))  # the mutation: no re-slitting
    assert kept.report.crossing_tucks >= 1 and not kept.report.reslit_edges
    fb = fold_back(json.loads(json.dumps([part_record(p, 3.4) for p in kept.parts])), s.vertices)
    assert fb.collision_count >= 1
    u = unfold(s, UnfoldOptions())
    assert u.report.reslit_edges and u.report.crossing_tucks == 0
    fb = fold_back(json.loads(json.dumps([part_record(p, 3.4) for p in u.parts])), s.vertices)
    assert fb.collision_count == 0 and fb.worst_mm < 1e-4
    for e in u.report.reslit_edges:  # each is a seam now: a flange on either side, no tuck
        regions = {r["id"] for p in u.parts for r in part_record(p, 3.4)["regions"]}
        assert f"t{e}f" not in regions and any(r.startswith(f"s{e}:") for r in regions)


def test_the_wedge_fraction_inverts_the_wedge_direction(bridge):
    from sfs.unfold.polymesh import poly_topology
    from sfs.unfold.tuck_planes import wedge_direction, wedge_fraction

    topo = poly_topology(bridge)
    rng = np.random.default_rng(3)
    inner = np.flatnonzero(topo.edge_faces[:, 1] >= 0)
    for e in rng.choice(inner, 20):
        x = float(rng.uniform(0, 1))
        assert wedge_fraction(bridge, topo, int(e), wedge_direction(bridge, topo, int(e), x)) == pytest.approx(x)
        # in front of the faces (along both normals) is no plane behind them
        front = topo.normals[topo.edge_faces[e, 0]] + topo.normals[topo.edge_faces[e, 1]]
        assert wedge_fraction(bridge, topo, int(e), front) is None


def test_flaps_lying_flat_on_each_other_collide():
    """Two flaps folded flat into one plane overlap however the line-crossing test sees
    them: the depth is the largest circle inside both; a sheet's thickness apart they
    do not touch."""
    from sfs.unfold.collisions import penetration_prepared, prepare

    a = np.array([[0, 0, 0], [20, 0, 0], [20, 10, 0], [0, 10, 0]], float)
    b = a + [10, 4, 0]  # overlap 10 x 6: the circle inside has radius 3
    assert penetration_prepared(prepare(a), prepare(b)) == pytest.approx(3.0, abs=0.01)
    assert penetration_prepared(prepare(a), prepare(b + [0, 0, 0.6])) == 0.0
    assert penetration_prepared(prepare(a), prepare(b + [25, 0, 0])) == 0.0


def test_the_tuck_angle_residual_is_zero_where_the_condition_can_hold():
    """On a flat grid every ETM is a rectangle (β = 90°) and the face normal is an exact
    vertex axis: residual 0. A saddle cannot satisfy it: the residual shows."""
    flat = saddle(8, 400.0, k=0.0)
    u = unfold(flat, UnfoldOptions(patterns=1, parts=2, max_size=(2000.0, 2000.0)))
    assert u.report.tuck_angle_residual_max_deg < 1e-3
    curved = unfold(saddle(8, 400.0, k=0.002), UnfoldOptions(patterns=1, parts=2, max_size=(2000.0, 2000.0)))
    assert curved.report.tuck_angle_residual_median_deg > 0.5


def test_m3_hardware_fits_by_default(hp):
    """An ISO 7089 washer (7 mm) round every hole keeps a 1 mm margin from creases and edges,
    measured on the written parts; the old 10.8 mm tucks left 2.7 mm."""
    _, _, data = hp
    assert hardware_clearance(data["parts"]) >= 3.5 + 1.0 - 1e-6
    # the old width: the washers would overhang the creases, so nothing is made
    with pytest.raises(GeometryError, match=r"screw holes leave.*P1-\d: screw hole at .* closer than 4.50 mm to a "
                                            r"crease.*--tuck-width"):
        unfold(saddle(6, 300.0), UnfoldOptions(patterns=1, parts=2, tuck_width=10.8, max_size=(2000, 2000)))


def test_a_flap_flat_against_a_face_is_folded_halfway_behind_it(bridge):
    """The halfway check swings every flap into the bisector of the wedge behind its faces.
    A flap written flat against the back of a face (fraction 0 or 1) lies on the wedge's edge;
    1e-9 rad either side of it, it is still behind the faces, and halfway is the back
    bisector — never the one in front, where it would hit nothing (issue 31)."""
    from sfs.unfold.creases import rotation_about
    from sfs.unfold.foldback import _halfway
    from sfs.unfold.polymesh import poly_topology
    from sfs.unfold.tuck_planes import wedge_direction

    topo = poly_topology(bridge)
    V = bridge.vertices
    inner = np.flatnonzero(topo.edge_faces[:, 1] >= 0)
    fo, fv = bridge.face_offsets, bridge.face_vertices
    for edge in np.random.default_rng(5).choice(inner, 12).tolist():
        a, b = (int(x) for x in topo.edges[edge])
        e = (V[b] - V[a]) / np.linalg.norm(V[b] - V[a])
        faces3 = {f"f{f}": (V[fv[fo[f]:fo[f + 1]]], tuple(fv[fo[f]:fo[f + 1]].tolist()))
                  for f in topo.edge_faces[edge].tolist()}
        half = wedge_direction(bridge, topo, edge, 0.5)
        for x, tilt in ((0.0, 1e-9), (0.0, -1e-9), (1.0, 1e-9), (1.0, -1e-9), (0.3, 0.0)):
            d = rotation_about(e, tilt) @ wedge_direction(bridge, topo, edge, x)
            P = np.array([V[a], V[b], V[b] + 5 * d, V[a] + 5 * d])
            out = _halfway({"t": (P, (a, b))}, faces3, V)["t"][0]
            got = out.mean(axis=0) - (V[a] + V[b]) / 2
            got = got - np.dot(got, e) * e
            assert got / np.linalg.norm(got) == pytest.approx(half, abs=1e-6), (edge, x, tilt)
