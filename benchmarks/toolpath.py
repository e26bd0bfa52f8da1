"""Travel of our cut order against the file order and vpype's linesort (greedy and 2-opt).

400 random closed and open paths over a 2500 × 1250 mm sheet, each its own part (so our
precedence rules have nothing to constrain and the comparison is about travel alone).
vpype runs only when given an interpreter that has it (``--vpype-python``); without one the
benchmark says so and compares nothing. Target: shorter than vpype's two-opt, and under a
second per sheet.

Run: python benchmarks/toolpath.py [--vpype-python PYTHON]
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from cam.prepare import Contour  # noqa: E402
from cam.toolpath import order_cuts, travel_length  # noqa: E402


def random_paths(n: int = 400, seed: int = 3) -> list[tuple[np.ndarray, bool]]:
    rng = np.random.default_rng(seed)
    paths = []
    for i in range(n):
        c = rng.uniform([0, 0], [2500, 1250])
        if i % 2 == 0:  # closed: a random polygon around c
            k = int(rng.integers(4, 12))
            a = np.sort(rng.uniform(0, 2 * np.pi, k))
            r = rng.uniform(10, 60, k)
            pts = c + np.stack([r * np.cos(a), r * np.sin(a)], 1)
            paths.append((np.clip(pts, 0, [2500, 1250]), True))
        else:  # open: a short random polyline
            k = int(rng.integers(2, 6))
            pts = c + np.cumsum(rng.normal(0, 20, (k, 2)), axis=0)
            paths.append((np.clip(pts, 0, [2500, 1250]), False))
    return paths


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--vpype-python", metavar="PYTHON", help="an interpreter with vpype installed")
    args = ap.parse_args()
    paths = random_paths()
    parts = [[Contour("outline" if closed else "perforate", p, closed, f"p{i}")] for i, (p, closed) in enumerate(paths)]
    t0 = time.perf_counter()
    tp = order_cuts(parts, start=paths[0][0][0])
    dt = time.perf_counter() - t0
    first = tp.contours[0].points[0]
    ours = tp.travel - float(np.linalg.norm(first - paths[0][0][0]))
    given = travel_length([c for p in parts for c in p], paths[0][0][0])
    print(f"400 paths over 2500 x 1250 mm: file order {given / 1000:.1f} m")
    print(f"  ours (NN + 2-opt, free entry on closed paths): {ours / 1000:.1f} m in {dt:.2f} s")
    if args.vpype_python:
        job = {"paths": [np.vstack([p, p[:1]]).tolist() if closed else p.tolist() for p, closed in paths]}
        r = subprocess.run([args.vpype_python, str(Path(__file__).with_name("vpype_runner.py"))],
                           input=json.dumps(job), capture_output=True, text=True, timeout=600)
        if r.returncode == 0:
            v = json.loads(r.stdout.strip().splitlines()[-1])
            print(f"  vpype file order {v['file_order']['pen_up_mm'] / 1000:.1f} m, linesort "
                  f"{v['linesort']['pen_up_mm'] / 1000:.1f} m ({v['linesort']['seconds']:.2f} s), "
                  f"linesort --two-opt {v['two_opt']['pen_up_mm'] / 1000:.1f} m ({v['two_opt']['seconds']:.2f} s)")
            print(f"  ours vs vpype two-opt: {1 - ours / v['two_opt']['pen_up_mm']:+.1%} shorter (target > 0)")
        else:
            print(f"  vpype failed: {r.stderr.strip().splitlines()[-1:]}")
    else:
        print("  vpype: not run (give --vpype-python an interpreter with vpype installed)")


if __name__ == "__main__":
    main()
