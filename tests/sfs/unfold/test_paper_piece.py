"""The paper's split on paper-sized pieces: 4 patterns within 760 x 700 mm, 7 parts each."""

import json

import numpy as np
import pytest
from shapely.affinity import translate
from shapely.geometry import Polygon
from shapely.ops import unary_union

from sfs import examples as ex
from sfs.design import DesignOptions, design
from sfs.unfold import layout
from sfs.unfold.boxes import fit
from sfs.unfold.files import write_parts_json
from sfs.unfold.options import UnfoldOptions
from sfs.unfold.unfolding import unfold
from tests.surfaces import hardware_clearance


def _at_620(force):
    """The surface of ``force`` (2 x 2 anticlastic subdivision) scaled to be 620 mm across."""
    first = design(force, DesignOptions(subdivide=(2, 2), size=620.0)).solutions[0].surface
    wide = float(np.ptp(first.vertices[:, :2], axis=0).max())
    return design(force, DesignOptions(subdivide=(2, 2), size=620.0 * 620.0 / wide)).solutions[0].surface


def _patterns(u, tmp_path):
    """Pattern → (long, short, fits 760 x 700) from the written parts.json, and the records."""
    write_parts_json(tmp_path / "parts.json", u, 3.4)
    parts = json.loads((tmp_path / "parts.json").read_text())["parts"]
    out = {}
    for k in sorted({p["pattern"] for p in parts}):
        polys = [translate(Polygon(p["outline"]), *p["placement"]["translation"]) for p in parts if p["pattern"] == k]
        out[k] = fit(unary_union(polys), (760.0, 700.0))
    return out, parts


def test_the_example_piece_is_the_papers_size():
    s = design(ex.piece(), DesignOptions(subdivide=(2, 2), size=ex.example_design("piece")[0])).solutions[0].surface
    w, d, h = np.ptp(s.vertices, axis=0)
    assert abs(w - 620) < 3 and abs(d - 620) < 3 and 295 < h < 320 and s.n_faces == 126


# held out: other depths and a sagging bay, none of them tuned for
HELD_OUT = {"depth 1.6": ex.piece(depth=1.6), "depth 2.0": ex.piece(depth=2.0),
            "sagging bay": ex.bridge(2, 2, 1, span=2.0, width=2.0, depth=1.8, sag=0.3)}


@pytest.mark.parametrize("name", list(HELD_OUT))
def test_held_out_pieces_take_the_papers_4_x_7(name, tmp_path):
    s = _at_620(HELD_OUT[name])
    w, d, h = np.ptp(s.vertices, axis=0)
    assert max(w, d) == pytest.approx(620.0, abs=1.0) and 250 < h < 360
    u = unfold(s, UnfoldOptions())
    boxes, parts = _patterns(u, tmp_path)
    assert len(boxes) == 4 and all(ok for _, _, ok in boxes.values()), boxes
    assert len(parts) == 28 and all(sum(p["pattern"] == k for p in parts) == 7 for k in boxes)
    assert hardware_clearance(parts) >= 4.5 - 1e-5


def test_without_moving_faces_the_piece_needs_more_patterns(monkeypatch):
    """Mutation: partitions by surface area alone (no faces moved to the pattern with room)
    leave a pattern too long for 760 mm: more patterns than 4 (a partition into more
    regions that fit, or halves)."""
    monkeypatch.setattr(layout, "fitted_partition", lambda s, topo, labels, opts: labels)
    u = unfold(_at_620(HELD_OUT["depth 1.6"]), UnfoldOptions(partition_tries=1))
    assert len(u.patterns) > 4


@pytest.mark.slow
def test_a_piece_that_cannot_take_four_patterns_takes_the_fewest_that_fit(monkeypatch):
    """The held-out lattice piece (3 x 3 x 1 blocks, 2 x 2 subdivision, 620 mm across): its
    4-region partition halves regions into 8 patterns; the default lays out partitions into
    more regions and keeps 5, the area bound (mutation: without that search, 8)."""
    s = _at_620(ex.example("lattice:3x3x1"))
    u = unfold(s, UnfoldOptions())
    bound = u.report.pattern_area_bound
    assert len(u.patterns) == 5 and bound == 5 and all(p.fits for p in u.report.patterns)
    # the bound, from the parts: their area over 760 x 700 filled as the best pattern fills it
    area = sum(p.polygon.area for p in u.parts)
    best = max(p.fill for p in u.report.patterns)
    assert bound == int(np.ceil(area / (760 * 700 * best) - 1e-9))
    monkeypatch.setattr(layout, "_best_partition", _only_the_asked(layout._best_partition))
    assert len(unfold(s, UnfoldOptions()).patterns) == 8


def _only_the_asked(search):
    def first(s, topo, opts, regions, progress, cache, beat=None):
        if regions != opts.patterns:
            return None, 0, None
        return search(s, topo, opts, regions, progress, cache, beat)
    return first
