"""Part-in-part: guests wholly inside a cut-out with the gap, one level, cut before their host."""

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st
from shapely.geometry import Polygon

from cam.job import make_job
from cam.part_in_part import fill_cutouts
from cam.parts import parts_from_data
from cam.placement import Placement, compose, place
from cam.prepare import prepare_part
from profiles import load_machine, load_material
from tests.cam.conftest import star


def frame(i, w=300.0, h=260.0, t=40.0):
    """A part that is mostly cut-out (like a ring of faces round a large VTM)."""
    return {"id": f"F{i}", "pattern": 1, "outline": [[0, 0], [w, 0], [w, h], [0, h]],
            "cutouts": [[[t, t], [t, h - t], [w - t, h - t], [w - t, t]]], "folds": [],
            "screws": [[t / 2, t / 2]], "labels": [], "faces": [i]}


def small(i):
    o = star(5, 45.0, 25.0, seed=i)
    return {"id": f"S{i}", "pattern": 2, "outline": o.tolist(), "cutouts": [], "folds": [],
            "screws": [o.mean(axis=0).tolist()], "labels": [], "faces": [100 + i]}


@pytest.fixture(scope="module")
def material():
    return load_material("stainless-0.5")


@pytest.fixture(scope="module")
def parts():
    return parts_from_data({"parts": [frame(i) for i in range(3)] + [small(i) for i in range(12)]})


def test_fill_cutouts_places_guests_inside_with_the_gap(parts, material):
    prepared = {p.id: prepare_part(p, material) for p in parts}
    gap = material.sheet.gap
    inlays = fill_cutouts(prepared, gap, [0.0, 90.0, 180.0, 270.0])
    assert len(inlays) >= 9  # 4 stars of 90 mm fit a 220 x 180 mm cut-out
    guests = [i.guest for i in inlays]
    assert len(set(guests)) == len(guests)
    assert not set(guests) & {i.host for i in inlays}  # one level: a guest hosts nothing
    by_host: dict[str, list[Polygon]] = {}
    for inl in inlays:
        shape = place(prepared[inl.guest].nest_shape, inl.placement)
        assert shape.area == pytest.approx(prepared[inl.guest].nest_shape.area)  # rigid
        assert inl.placement.rotation % 90 == pytest.approx(0.0)
        hole = prepared[inl.host].cutouts[0]
        assert hole.exterior.distance(shape) >= gap - 1e-6 and hole.contains(shape)
        for other in by_host.get(inl.host, []):
            assert other.distance(shape) >= gap - 1e-6
        by_host.setdefault(inl.host, []).append(shape)


@given(st.floats(-360, 360), st.floats(-500, 500), st.floats(-500, 500),
       st.floats(-360, 360), st.floats(-500, 500), st.floats(-500, 500))
def test_compose_is_placing_twice(a, x, y, b, u, v):
    shape = Polygon([(0, 0), (30, 0), (30, 10), (5, 20)])
    host, inner = Placement("h", a, (x, y)), Placement("g", b, (u, v))
    once = np.asarray(place(shape, compose(host, inner)).exterior.coords)
    twice = np.asarray(place(place(shape, inner), host).exterior.coords)
    assert np.abs(once - twice).max() < 1e-6


def test_job_with_part_in_part(parts, material):
    machine = load_machine(material.machine)
    job = make_job(parts, material, machine, sheet=(1200.0, 600.0), seconds=1, seed=2, reproducible=True)
    inside = {r.part: r.inside for r in job.summary.part_in_part}
    assert len(inside) >= 9
    gap = material.sheet.gap
    [sj] = job.sheets
    assert sorted(p.part for p in sj.sheet.placements) == sorted(p.id for p in parts)
    solid = {pl.part: place(job.parts[pl.part].material, pl) for pl in sj.sheet.placements}
    ids = sorted(solid)
    for i, a in enumerate(ids):
        for b in ids[i + 1:]:
            assert solid[a].distance(solid[b]) >= gap - 1e-6, (a, b)
    for g, h in inside.items():  # the guest lies in its host's cut-out on the sheet too
        hole = Polygon(place(job.parts[h].material, next(p for p in sj.sheet.placements if p.part == h)).interiors[0])
        assert hole.contains(solid[g])
    # cut order: every guest is finished before its host's first contour
    order = [c.part for c in sj.toolpath.contours]
    for g, h in inside.items():
        assert max(k for k, p in enumerate(order) if p == g) < order.index(h)
    assert sj.toolpath.travel <= sj.file_order_travel + 1e-6
    off = make_job(parts, material, machine, sheet=(1200.0, 600.0), seconds=1, seed=2, part_in_part=False, reproducible=True)
    assert not off.summary.part_in_part
    assert job.summary.sheet_length_in_use_mm < off.summary.sheet_length_in_use_mm


def test_with_tabs_a_hosting_cut_out_keeps_its_slug(parts, material):
    from dataclasses import replace

    m = replace(material, tabs=2, tab_width=0.8)
    job = make_job(parts, m, load_machine(m.machine), sheet=(1200.0, 600.0), seconds=1, seed=2, reproducible=True)
    hosts = {r.inside for r in job.summary.part_in_part}
    assert hosts
    for h in hosts:
        [cut] = [c for c in job.parts[h].contours if c.kind == "cutout"]
        assert cut.segments_off is not None and int(np.sum(cut.segments_off & ~np.roll(cut.segments_off, 1))) == 2
