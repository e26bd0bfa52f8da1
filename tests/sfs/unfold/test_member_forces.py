"""ETM widths from the member forces, measured on the written parts."""

import json

import numpy as np
import pytest

from sfs import examples as ex
from sfs.design import DesignOptions, design
from sfs.design_files import form_json
from sfs.unfold.files import write_parts_json
from sfs.unfold.member_forces import edge_forces, force_widths, with_force_widths
from sfs.unfold.options import UnfoldOptions
from sfs.unfold.polymesh import poly_topology
from sfs.unfold.unfolding import unfold
from sfs_base.errors import InputError
from sfs_base.files import read_json, write_json


@pytest.fixture(scope="module")
def piece(tmp_path_factory):
    sol = design(ex.piece(), DesignOptions(subdivide=(2, 2), size=ex.example_design("piece")[0])).solutions[0]
    path = tmp_path_factory.mktemp("forces") / "form.json"
    write_json(path, form_json(sol))  # through the file a user has
    return sol.surface, read_json(path)


def _narrow_widths(parts):
    """Surface edge id → the ETM's width at its narrower end, from the tuck halves written
    (twice a half's distance from its mountain crease to the valley)."""
    out = {}
    for p in parts:
        for r in p["regions"]:
            if r["kind"] != "tuck":
                continue
            ring = np.asarray(r["polygon"], float)
            crease, valley = (ring[[0, 1]], ring[[3, 2]]) if r["id"].endswith("f") else (ring[[3, 2]], ring[[0, 1]])
            d = (valley[1] - valley[0]) / np.linalg.norm(valley[1] - valley[0])
            gap = [abs(d[0] * (c - valley[0])[1] - d[1] * (c - valley[0])[0]) for c in crease]
            out[int(r["id"][1:-1])] = 2 * min(gap)
    return out


def _widths_follow_forces(parts, wanted, tol=1e-4):
    """Every ETM at least as wide as its force asks, and a good share exactly that wide at
    its narrower end (the rest are held wider by their neighbours round a VTM)."""
    got = _narrow_widths(parts)
    ratio = np.array([got[e] / wanted[e] for e in got])
    return bool(ratio.min() >= 1 - tol and np.mean(np.abs(ratio - 1) < 1e-3) > 0.2)


def test_surface_edges_carry_the_forms_member_forces(piece):
    s, form = piece
    topo = poly_topology(s)
    f = edge_forces(s, topo, form)
    members = {tuple(sorted(e["nodes"])): abs(e["force"]) for e in form["edges"]}
    ids = {tuple(e): k for k, e in enumerate(np.sort(topo.edges, axis=1).tolist())}
    hits = [k for key, k in ids.items() if key in members]
    assert len(hits) == 160 and all(f[k] == members[tuple(np.sort(topo.edges[k]).tolist())] for k in hits)
    assert np.isfinite(f).sum() == 160 + len(form["external"])
    w = force_widths(f, 18.0)
    assert w.min() == pytest.approx(18.0) and w.max() > 40.0  # forces from 0.25 to 0.64


def test_etms_are_as_wide_as_their_forces_ask(piece, tmp_path):
    s, form = piece
    opts = with_force_widths(s, form, UnfoldOptions())
    u = unfold(s, opts)
    write_parts_json(tmp_path / "parts.json", u, 3.4)
    parts = json.loads((tmp_path / "parts.json").read_text())["parts"]
    wanted = dict(enumerate(opts.edge_widths))
    assert _widths_follow_forces(parts, wanted)
    rep = u.report
    assert rep.tuck_widths == "force" and rep.uniform_overhead is not None
    assert rep.material_overhead > rep.uniform_overhead  # constant stress costs steel here: reported
    # mutation: the uniform widths fail the same check
    uniform = unfold(s, UnfoldOptions())
    write_parts_json(tmp_path / "uniform.json", uniform, 3.4)
    assert not _widths_follow_forces(json.loads((tmp_path / "uniform.json").read_text())["parts"], wanted)


def test_a_form_of_another_design_is_refused(piece):
    s, _ = piece
    other = form_json(design(ex.bridge(), DesignOptions(size=620.0)).solutions[0])
    with pytest.raises(InputError, match="form.json.*nodes are not the surface's first vertices"):
        with_force_widths(s, json.loads(json.dumps(other, default=lambda a: a.tolist())), UnfoldOptions())
