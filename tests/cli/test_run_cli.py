"""``sfs-cam run``: the whole pipeline on the built-in example, every stage checked on its files."""

import json
import subprocess
import sys


def test_run_pipeline(tmp_path):
    out = tmp_path / "bridge"
    r = subprocess.run([sys.executable, "-m", "sfs_cam", "run", "--example", "bridge", "--time", "2",
                        "-o", str(out)], capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    design = json.loads((out / "design" / "report.json").read_text())["solutions"][0]
    assert design["surface"]["manifold"] and design["reciprocal"]["max_angle_deg"] < 1e-6
    unfold = json.loads((out / "unfold" / "report.json").read_text())
    assert len(unfold["patterns"]) == 4 and len(unfold["parts"]) == 28
    assert all(p["fits"] for p in unfold["patterns"]) and unfold["fold_back_max_deviation_mm"] < 1e-6
    parts = json.loads((out / "unfold" / "parts.json").read_text())["parts"]
    nest = json.loads((out / "nest" / "summary.json").read_text())
    assert nest["parts"] == len(parts) == 28
    placed = sorted(p for s in nest["per_sheet"] for p in s["parts"])
    assert placed == sorted(p["id"] for p in parts)
    stream = json.loads((out / "stream" / "result.json").read_text())
    assert all(s["ok"] for s in stream["sheets"]) and len(stream["sheets"]) == nest["sheets"]
    assert "stream:" in r.stdout


def test_run_report_is_self_contained(tmp_path):
    from html.parser import HTMLParser

    out = tmp_path / "b"
    r = subprocess.run([sys.executable, "-m", "sfs_cam", "run", "--example", "bridge", "--time", "1",
                        "-o", str(out)], capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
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


def test_report_renders_in_headless_chromium(tmp_path):
    import os
    import shutil

    import pytest

    browser = shutil.which("chromium") or shutil.which("chromium-browser")
    if browser is None:
        if os.environ.get("CI"):
            raise AssertionError("CI must install Debian's chromium (see .ci/run)")
        pytest.skip("chromium is not installed here (apt-get install chromium)")
    out = tmp_path / "b"
    r = subprocess.run([sys.executable, "-m", "sfs_cam", "run", "--example", "bridge", "--time", "1",
                        "-o", str(out)], capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    flags = ["--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
             "--disable-background-networking", "--disable-component-update", "--disable-sync",
             f"--user-data-dir={tmp_path / 'profile'}"]
    url = (out / "report.html").as_uri()
    dom = subprocess.run([browser, *flags, "--dump-dom", url], capture_output=True, text=True, timeout=120)
    assert "4. Streaming" in dom.stdout and dom.stdout.count("<img") >= 6
    shot = tmp_path / "shot.png"
    subprocess.run([browser, *flags, "--window-size=1200,1800", f"--screenshot={shot}", url],
                   capture_output=True, timeout=120)
    import matplotlib.image as mpimg

    pixels = mpimg.imread(shot)
    assert pixels.shape[0] >= 1000 and pixels[..., :3].std() > 0.05  # a page with pictures, not a blank


def test_run_interrupted_mid_stream_then_resumed(tmp_path):
    import re

    out = tmp_path / "b"
    url = "sim://?time_scale=0.0002&baud=2000000&status_mask=3&rx_size=1024&alarm_after=3000"
    r = subprocess.run([sys.executable, "-m", "sfs_cam", "run", "--example", "bridge", "--time", "1",
                        "--port", url, "--yes", "-o", str(out)], capture_output=True, text=True)
    assert r.returncode == 1 and "ALARM:1" in r.stderr
    line = int(re.search(r"--resume-line (\d+)", r.stderr).group(1))
    assert line > 0
    r2 = subprocess.run([sys.executable, "-m", "sfs_cam", "send", str(out / "nest" / "sheet-01.gcode"),
                         "--port", "sim://?time_scale=0.0002&baud=2000000&rx_size=1024", "--yes",
                         "--resume-line", str(line)], capture_output=True, text=True)
    assert r2.returncode == 0, r2.stderr
    assert "done:" in r2.stdout
