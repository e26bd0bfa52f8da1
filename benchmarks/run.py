"""The main job stage by stage: a baseline commit's code and this tree's, side by side.

Runs ``sfs-cam run`` (the README's main job: the trial piece, the default budget, streamed
to the built-in simulated laser) once from a baseline commit (default f895c04, the code
before issue 33's work) and once from this tree, one after the other on the same machine
and interpreter, and prints each stage's wall time from the runs' own progress lines, the
whole run's wall time, and what both must agree on, read from the files each wrote:
patterns and parts (unfold/parts.json), sheets, G-code lines and travel (nest/summary.json),
the stream's wall time (stream/result.json) against the sheet's motion time over the time
scale. Targets: the whole job under 30 s; the same patterns, parts and sheets; G-code
length within 0.1 % (counted by kind of contour from the file's comments: the lines that
cut; the engraving may differ, as where the baseline dropped "UP" from four names and this
tree engraves it); travel no longer than the baseline's; the stream within twice the
motion time over the time scale.

Run: python benchmarks/run.py [--baseline REV] [--example NAME] [-- more run options]
"""

from __future__ import annotations

import argparse
import io
import json
import re
import subprocess
import sys
import tarfile
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
STAGE = re.compile(r"^run: (.+?) (\d+\.\d+) s$")
CONTOUR = re.compile(r"^; contour \d+ (\w+) ")


def baseline_tree(rev: str, into: Path) -> Path:
    """The files of commit ``rev`` of this repository, unpacked under ``into``."""
    blob = subprocess.run(["git", "-C", str(ROOT), "archive", "--format=tar", rev], capture_output=True, check=True).stdout
    with tarfile.open(fileobj=io.BytesIO(blob)) as tar:
        tar.extractall(into, filter="data")
    return into


def run_job(tree: Path, out: Path, args: list[str]) -> dict:
    """``sfs-cam run`` from the code in ``tree``: its stages, wall time and written numbers."""
    t0 = time.perf_counter()
    r = subprocess.run([sys.executable, "-m", "sfs_cam", "run", "-o", str(out), *args], cwd=tree,
                       capture_output=True, text=True, env={"PYTHONPATH": str(tree), "PATH": "/usr/bin:/bin"})
    wall = time.perf_counter() - t0
    if r.returncode != 0:
        raise SystemExit(f"run from {tree} failed: {r.stderr.strip().splitlines()[-1:]}")
    stages: dict[str, float] = {}
    for line in r.stderr.splitlines():
        m = STAGE.match(line.strip())
        if m:
            name = re.sub(r"^packing .*", "packing", m.group(1))  # its name says how many parts, sheets
            stages[name] = stages.get(name, 0.0) + float(m.group(2))
    parts = json.loads((out / "unfold" / "parts.json").read_text())
    summary = json.loads((out / "nest" / "summary.json").read_text())
    stream_file = out / "stream" / "result.json"
    stream = json.loads(stream_file.read_text()) if stream_file.exists() else None
    kinds: dict[str, int] = {}  # G-code lines by what they cut, from the contour comments
    kind = "header"
    for sheet in sorted((out / "nest").glob("sheet-*.gcode")):
        for line in sheet.read_text().splitlines():
            m = CONTOUR.match(line)
            kind = m.group(1) if m else kind
            kinds[kind] = kinds.get(kind, 0) + 1
    return {"wall": wall, "stages": stages, "kinds": kinds,
            "patterns": len({p["pattern"] for p in parts["parts"]}), "parts": len(parts["parts"]),
            "sheets": summary["sheets"], "lines": sum(s["gcode_lines"] for s in summary["per_sheet"]),
            "travel": summary["travel_mm"], "estimate": summary["estimated_seconds"], "stream": stream}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--baseline", default="f895c04", help="the commit to compare with (default f895c04)")
    ap.add_argument("--example", default="piece", help="the built-in example (default piece, the main job)")
    ap.add_argument("rest", nargs="*", help="more options for both runs, after --")
    a = ap.parse_args()
    args = ["--example", a.example, *a.rest]
    with tempfile.TemporaryDirectory() as tmp:
        base = run_job(baseline_tree(a.baseline, Path(tmp) / "base"), Path(tmp) / "out-base", args)
        new = run_job(ROOT, Path(tmp) / "out-new", args)
    names = list(dict.fromkeys([*base["stages"], *new["stages"]]))
    print(f"sfs-cam run {' '.join(args)}: baseline {a.baseline} against this tree (wall s)")
    print(f"  {'stage':<44} {'baseline':>9} {'now':>9}")
    for n in names:
        b, w = base["stages"].get(n), new["stages"].get(n)
        if max(b or 0, w or 0) >= 0.05:
            print(f"  {n:<44} {'' if b is None else f'{b:9.2f}':>9} {'' if w is None else f'{w:9.2f}':>9}")
    print(f"  {'whole run (wall)':<44} {base['wall']:9.2f} {new['wall']:9.2f}   target < 30 s: "
          f"{'met' if new['wall'] < 30 else 'NOT met'}")
    for key in ("patterns", "parts", "sheets"):
        print(f"  {key:<44} {base[key]:9d} {new[key]:9d}   {'same' if base[key] == new[key] else 'DIFFERENT'}")
    dl = new["lines"] / base["lines"] - 1
    print(f"  {'G-code lines':<44} {base['lines']:9d} {new['lines']:9d}   {dl:+.2%} "
          f"({'within' if abs(dl) <= 0.001 else 'NOT within'} 0.1 %)")
    for kind in dict.fromkeys([*base["kinds"], *new["kinds"]]):
        b, w = base["kinds"].get(kind, 0), new["kinds"].get(kind, 0)
        print(f"  {'  of which ' + kind:<44} {b:9d} {w:9d}   {'same' if b == w else f'{w - b:+d}'}")
    cut = [sum(v for k, v in r["kinds"].items() if k != "engrave") for r in (base, new)]
    dc = cut[1] / cut[0] - 1
    print(f"  {'G-code lines that cut (all but engraving)':<44} {cut[0]:9d} {cut[1]:9d}   {dc:+.2%} "
          f"({'within' if abs(dc) <= 0.001 else 'NOT within'} 0.1 %; the engraved marks may differ "
          "where the baseline lost a mark)")
    print(f"  {'travel (m)':<44} {base['travel'] / 1000:9.2f} {new['travel'] / 1000:9.2f}   "
          f"{'no longer' if new['travel'] <= base['travel'] + 1e-6 else 'LONGER'}")
    for name, r in (("baseline", base), ("now", new)):
        s = r["stream"]
        if s:
            bound = r["estimate"] * s["time_scale"] if "time_scale" in s else None
            wall = sum(x["wall_s"] for x in s["sheets"])
            print(f"  stream ({name}): {wall:.1f} s wall" + (f" for {bound:.1f} s of motion at 1/"
                  f"{1 / s['time_scale']:g} of real time: {wall / bound:.1f}x (target <= 2)" if bound else ""))


if __name__ == "__main__":
    main()
