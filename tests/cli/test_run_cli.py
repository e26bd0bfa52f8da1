"""``sfs-cam run``: the whole pipeline on the built-in example, every stage checked on its files."""

import json
import subprocess
import sys

import pytest

from tests.cli.pipeline_checks import check_pipeline


def _run(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "sfs_cam", "run", *args], capture_output=True, text=True)


@pytest.fixture(scope="module")
def bridge(tmp_path_factory):
    """One run of the README's main job (the default: the paper's trial piece), shared by the
    tests that read its files."""
    out = tmp_path_factory.mktemp("run") / "piece"
    r = _run("--time", "2", "--time-scale", "0.0002", "-o", str(out))
    assert r.returncode == 0, r.stderr
    return out, r


def _pattern_boxes(parts):
    """(long, short) side of every pattern's best-turned bounding box, from the parts as
    written: their outlines moved by their placements in the pattern."""
    from shapely.affinity import translate
    from shapely.geometry import Polygon
    from shapely.ops import unary_union

    from sfs.unfold.boxes import fit

    out = {}
    for k in sorted({p["pattern"] for p in parts}):
        polys = [translate(Polygon(p["outline"]), *p["placement"]["translation"]) for p in parts if p["pattern"] == k]
        assert all(p["placement"]["rotation"] == 0.0 for p in parts)
        out[k] = fit(unary_union(polys), (760.0, 700.0))
    return out


@pytest.mark.slow
def test_run_pipeline(bridge, tmp_path):
    out, r = bridge
    sol, unfold, nest = check_pipeline(out)
    surface = json.loads((out / "design" / "report.json").read_text())["solutions"][0]["surface"]
    assert surface["F"] == 126 and surface["manifold"]
    parts = json.loads((out / "unfold" / "parts.json").read_text())["parts"]
    boxes = _pattern_boxes(parts)
    # the paper's trial piece: 4 patterns, each within 760 x 700 mm, 7 parts each
    assert len(boxes) == 4 and len(parts) == 28 and all(ok for _, _, ok in boxes.values())
    assert all(sum(p["pattern"] == k for p in parts) == 7 for k in boxes)
    assert nest.sheets <= 2
    assert "stream:" in r.stdout
    # not a terminal: one plain line per stage, with its time
    assert "run: writing unfold/ " in r.stderr and r.stderr.count("\nrun: ") >= 10
    # any later stage re-runs alone on the files of the one before
    from sfs_cam.cli import main

    assert main(["unfold", str(out / "design" / "surface.obj"), "-o", str(tmp_path / "unfold2")]) == 0
    again = json.loads((tmp_path / "unfold2" / "report.json").read_text())
    assert len(again["parts"]) == len(unfold.parts)
    assert main(["nest", str(out / "unfold" / "parts.json"), "--sheet", "2000x1000", "--time", "1",
                 "-o", str(tmp_path / "nest2")]) == 0
    assert json.loads((tmp_path / "nest2" / "summary.json").read_text())["parts"] == 28
    assert "piece" in (out / "report.html").read_text()


@pytest.mark.slow
def test_run_report_is_self_contained(bridge):
    from html.parser import HTMLParser

    out, _ = bridge
    html = (out / "report.html").read_text()

    class Collect(HTMLParser):
        def __init__(self):
            super().__init__()
            self.srcs, self.links, self.scripts = [], [], 0

        def handle_starttag(self, tag, attrs):
            a = dict(attrs)
            if tag == "img":
                self.srcs.append(a.get("src", ""))
            if tag in ("link", "a") and a.get("href"):
                self.links.append(a["href"])
            if tag == "script":
                self.scripts += 1

    c = Collect()
    c.feed(html)
    assert len(c.srcs) >= 6 and all(s.startswith("data:image/png;base64,") for s in c.srcs)
    assert not c.links and c.scripts == 0  # nothing to fetch, nothing to run
    for heading in ("1. Design", "2. Patterns and parts", "3. Nested sheets", "4. Streaming"):
        assert heading in html
    assert "every line acknowledged" in html
    # what a shop needs to know of the run: version, date, the command, the bill of materials,
    # one picture per pattern
    assert "<th>command</th><td>sfs-cam run --time 2" in html and "<th>made</th><td>20" in html
    bill = json.loads((out / "unfold" / "assembly.json").read_text())["plan"]["bill"]
    assert f"<th>M3 × 6 screws</th><td>{bill['bolts']}</td>" in html and bill["washers"] == 2 * bill["bolts"]
    assert all(f'alt="pattern {k}"' in html for k in range(1, 5))


@pytest.mark.browser
def test_report_renders_in_headless_chromium(bridge, tmp_path):
    from tests.browser import chromium, flags

    out, _ = bridge
    url = (out / "report.html").as_uri()
    run = [chromium(), *flags(tmp_path / "profile")]
    dom = subprocess.run([*run, "--dump-dom", url], capture_output=True, text=True, timeout=120)
    assert "4. Streaming" in dom.stdout and dom.stdout.count("<img") >= 6
    shot = tmp_path / "shot.png"
    subprocess.run([*run, "--window-size=1200,1800", f"--screenshot={shot}", url], capture_output=True, timeout=120)
    import matplotlib.image as mpimg

    pixels = mpimg.imread(shot)
    assert pixels.shape[0] >= 1000 and pixels[..., :3].std() > 0.05  # a page with pictures, not a blank
