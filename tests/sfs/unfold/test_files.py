"""Part files: DXF that ezdxf reads back with layers and units, SVG layers, parts.json."""

import json
import xml.etree.ElementTree as ET

import ezdxf
import numpy as np
import pytest

from sfs.unfold.files import LAYERS, write_part_dxf, write_part_svg, write_parts_json
from sfs.unfold.options import UnfoldOptions
from sfs.unfold.unfolding import unfold
from tests.surfaces import saddle


@pytest.fixture(scope="module")
def unfolding():
    return unfold(saddle(6, 300.0), UnfoldOptions(patterns=2, parts=3))


def test_dxf_reads_back(tmp_path, unfolding):
    part = unfolding.parts[0]
    path = tmp_path / "p.dxf"
    write_part_dxf(path, part, 3.4)
    doc = ezdxf.readfile(path)
    assert doc.dxfversion == "AC1024"  # R2010
    assert doc.header["$INSUNITS"] == 4
    assert set(LAYERS) <= {layer.dxf.name for layer in doc.layers}
    msp = doc.modelspace()
    cut = msp.query('LWPOLYLINE[layer=="CUT"]')
    assert len(cut) == 1 + len(part.cutouts) and all(e.closed for e in cut)
    circles = msp.query('CIRCLE[layer=="SCREW"]')
    assert len(circles) == len(part.screws) and all(c.dxf.radius == pytest.approx(1.7) for c in circles)
    folds = len(msp.query('LWPOLYLINE[layer=="FOLD_VALLEY"]')) + len(msp.query('LWPOLYLINE[layer=="FOLD_MOUNTAIN"]'))
    assert folds == len(part.folds)
    assert len(msp.query('TEXT[layer=="LABEL"]')) == len(part.labels)
    outline = np.array([p[:2] for p in cut[0].get_points()])
    assert outline.min() >= -1e-9  # moved to the origin


def test_svg_layers(tmp_path, unfolding):
    part = unfolding.parts[1]
    path = tmp_path / "p.svg"
    write_part_svg(path, part, 3.4)
    root = ET.parse(path).getroot()
    ns = {"s": "http://www.w3.org/2000/svg"}
    groups = {g.get("id"): g for g in root.findall("s:g", ns)}
    assert set(groups) == set(LAYERS)
    for name, (_, colour) in LAYERS.items():
        assert groups[name].get("stroke") == colour and groups[name].get("fill") == "none"
    assert len(groups["SCREW"].findall("s:circle", ns)) == len(part.screws)
    assert root.get("width").endswith("mm")


def test_parts_json_format(tmp_path, unfolding):
    path = tmp_path / "parts.json"
    write_parts_json(path, unfolding, 3.4)
    data = json.loads(path.read_text())
    assert data["units"] == "mm"
    assert len(data["parts"]) == len(unfolding.parts)
    rec = data["parts"][0]
    assert {"id", "pattern", "outline", "cutouts", "folds", "screws", "labels", "faces"} <= set(rec)
    assert {f["kind"] for r in data["parts"] for f in r["folds"]} == {"valley", "mountain"}
    assert all(len(pt) == 2 for pt in rec["outline"])
