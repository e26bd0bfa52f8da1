"""What the folding simulation writes (issue 31, items 1 and 2): folding.json, a strip of
pictures per pattern, and folding.glb read back by a GLB reader written here against the
glTF 2.0 spec (and loaded by trimesh)."""

import json
import struct

import numpy as np
import pytest
from PIL import Image

from sfs.unfold.files import write_unfolding
from sfs.unfold.folding import FRAMES
from sfs.unfold.folding_files import FoldingSummary
from sfs.unfold.options import UnfoldOptions
from sfs.unfold.unfolding import unfold
from tests.surfaces import saddle

COMPONENTS = {"SCALAR": 1, "VEC3": 3}
DTYPES = {5126: np.float32, 5125: np.uint32}


@pytest.fixture(scope="module")
def written(tmp_path_factory):
    s = saddle(6, 300.0)
    u = unfold(s, UnfoldOptions(patterns=2, parts=3))
    out = tmp_path_factory.mktemp("unfold")
    report = write_unfolding(u, out, 3.4)
    return out, report


def read_glb(data):
    """(glTF JSON, accessor index → array) of a GLB file, checked against the spec's layout."""
    magic, version, length = struct.unpack_from("<III", data, 0)
    assert magic == 0x46546C67 and version == 2 and length == len(data)
    jlen, jtype = struct.unpack_from("<II", data, 12)
    assert jtype == 0x4E4F534A and jlen % 4 == 0
    doc = json.loads(data[20:20 + jlen])
    blen, btype = struct.unpack_from("<II", data, 20 + jlen)
    assert btype == 0x004E4942 and blen == doc["buffers"][0]["byteLength"]
    binary = data[28 + jlen:28 + jlen + blen]
    arrays = []
    for acc in doc["accessors"]:
        view = doc["bufferViews"][acc["bufferView"]]
        assert view["byteOffset"] % 4 == 0
        n = acc["count"] * COMPONENTS[acc["type"]]
        a = np.frombuffer(binary, DTYPES[acc["componentType"]], n, view["byteOffset"])
        a = a.reshape(acc["count"], -1) if acc["type"] != "SCALAR" else a
        if "min" in acc:
            assert np.allclose(a.reshape(acc["count"], -1).min(axis=0), acc["min"])
            assert np.allclose(a.reshape(acc["count"], -1).max(axis=0), acc["max"])
        arrays.append(a)
    return doc, arrays


def test_the_animation_runs_from_the_flat_layout_onto_the_surface(written):
    out, _ = written
    doc, arrays = read_glb((out / "folding.glb").read_bytes())
    parts = json.loads((out / "parts.json").read_text())["parts"]
    [anim] = doc["animations"]
    assert len(doc["nodes"]) == len({p["pattern"] for p in parts})
    for node_id, node in enumerate(doc["nodes"]):
        [prim] = doc["meshes"][node["mesh"]]["primitives"]
        base = arrays[prim["attributes"]["POSITION"]].astype(float)
        targets = [arrays[t["POSITION"]] for t in prim["targets"]]
        assert len(targets) == len(FRAMES) - 1
        [ch] = [c for c in anim["channels"] if c["target"]["node"] == node_id]
        sampler = anim["samplers"][ch["sampler"]]
        assert ch["target"]["path"] == "weights" and sampler["interpolation"] == "LINEAR"
        times = arrays[sampler["input"]]
        weights = arrays[sampler["output"]].reshape(len(times), len(targets))
        # the frame at each key time, as a viewer blends it
        shown = [base + sum(w * t for w, t in zip(ws, targets)) for ws in weights]
        assert np.ptp(shown[0][:, 2]) < 1e-6, "at the start the pattern lies flat"
        mine = [p for p in parts if p["pattern"] == int(doc["meshes"][node["mesh"]]["name"].split()[-1])]
        folded = np.concatenate([np.asarray(json.loads((out / "fold" / f"{p['id']}.fold").read_text())
                                            ["file_frames"][0]["vertices_coords"]) for p in mine]) / 1000.0
        assert np.abs(shown[-1] - folded).max() * 1000 < 1e-2, "at the end every part sits on the surface (mm)"
        idx = arrays[prim["indices"]]
        assert idx.max() < len(base) and len(idx) % 3 == 0


def test_trimesh_opens_the_animation(written):
    import trimesh

    scene = trimesh.load(written[0] / "folding.glb", force="scene")
    assert len(scene.geometry) == 2


def test_a_strip_of_pictures_per_pattern(written):
    out, report = written
    for p in report.patterns:
        img = Image.open(out / f"folding-{p.pattern}.png")
        assert img.width > 4 * img.height, "five frames side by side"
        # mutation guard: the frames differ (the pattern folds), they are not one picture five times
        a = np.asarray(img.convert("L"), float)
        w = img.width // len(FRAMES)
        assert np.abs(a[:, :w] - a[:, -w:]).mean() > 1.0


def test_the_summary_is_what_folding_json_says(written):
    out, report = written
    doc = json.loads((out / "folding.json").read_text())
    rep = json.loads((out / "report.json").read_text())
    s = FoldingSummary.from_json(rep["folding"])
    assert s == report.folding and s.parts == len(doc["parts"]) == 6
    assert s.together == sum(1 for p in doc["parts"] if p["contact_at"] is None and len(p["order"]) == 1)
    assert s.max_strain == max(p["strain"] for p in doc["parts"])
    sheet = (out / "assembly.html").read_text()
    assert sheet.count("folding each part") == len(report.patterns)
    assert all(p["part"] in sheet for p in doc["parts"])
