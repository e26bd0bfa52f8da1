"""Whether the parts fold back: issue 10's table, read off the files `sfs-cam unfold` writes.

For each surface (the built-in bridge, its 2 x 2 and 3 x 3 anticlastic subdivisions, a
12 x 12 triangulated saddle of 620 x 620 x 310 mm, a 3 x 3 x 1 lattice piece with a 2 x 2
subdivision, the trial piece) and each option set, the surface is written as OBJ, unfolded
through the command line, and its report.json read: patterns, the tuck-angle residual
(median and worst, degrees), collisions folded into the written planes and folded halfway,
pieces sharing no vertex closer than their doubled steel needs (tight), the fold-back deviation from parts.json, the material overhead, and the folding simulation
(folding.json): parts that fold from flat clear (at once or in an order of their own) of
all, and the largest strain on the way (in the settled states; how many part steps the
solver left unsettled, snapping through, in brackets). Targets: median at most 2 deg, no collision,
deviation at most 0.1 mm, every part folding clear.

Run: python benchmarks/fold.py [--surfaces bridge,saddle] [--modes default,paper,halfway]
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from sfs.design import DesignOptions, design  # noqa: E402
from sfs.examples import example, example_design  # noqa: E402
from sfs.io import write_obj  # noqa: E402
from sfs.surface import Surface  # noqa: E402

#: the 3 x 3 bridge's edges are shorter than an M3 tuck: it takes M2 hardware
M2 = ["--hole", "2.4", "--washer", "5"]
MODES = {"default": [], "paper": ["--tuck-angles", "paper"],
         "halfway": ["--tuck-angles", "paper", "--flap-planes", "halfway"]}


def _designed(name: str, subdivide: tuple[int, int] | None, size: float, across: float | None = None) -> Surface:
    s = design(example(name), DesignOptions(size=size, subdivide=subdivide)).solutions[0].surface
    if across is None:
        return s
    wide = float(np.ptp(s.vertices[:, :2], axis=0).max())  # scaled so its plan is ``across`` wide
    return design(example(name), DesignOptions(size=size * across / wide, subdivide=subdivide)).solutions[0].surface


def triangulated_saddle(n: int = 12, size: float = 620.0, height: float = 310.0) -> Surface:
    """z = k (x² − y²) on an n × n grid, every quad split along a diagonal."""
    xs = np.linspace(-size / 2, size / 2, n + 1)
    X, Y = np.meshgrid(xs, xs, indexing="ij")
    k = height / (2 * (size / 2) ** 2)
    V = np.stack([X.ravel(), Y.ravel(), (k * (X ** 2 - Y ** 2)).ravel()], 1)
    q = np.array([[i * (n + 1) + j, (i + 1) * (n + 1) + j, (i + 1) * (n + 1) + j + 1, i * (n + 1) + j + 1]
                  for i in range(n) for j in range(n)])
    tri = np.concatenate([q[:, [0, 1, 2]], q[:, [0, 2, 3]]]).ravel()
    return Surface(V, tri, np.arange(0, len(tri) + 1, 3), np.full((len(tri) // 3, 2), -1), 0)


SURFACES = {
    "bridge": (lambda: _designed("bridge", None, 620.0), []),
    "bridge-2x2": (lambda: _designed("bridge", (2, 2), 620.0), []),
    "bridge-3x3": (lambda: _designed("bridge", (3, 3), 620.0), M2),
    "saddle": (triangulated_saddle, []),
    "lattice": (lambda: _designed("lattice:3x3x1", (2, 2), 620.0, across=620.0), []),
    "piece": (lambda: _designed("piece", example_design("piece")[1], example_design("piece")[0]), []),
}


def unfolded(obj: Path, out: Path, args: list[str]) -> tuple[dict | None, str]:
    """report.json of ``sfs-cam unfold`` (collisions allowed, so they are counted), or None
    and the error it printed."""
    r = subprocess.run([sys.executable, "-m", "sfs_cam", "unfold", str(obj), "-o", str(out), "--allow-collisions",
                        *args], capture_output=True, text=True, cwd=ROOT)
    if r.returncode != 0:
        return None, (r.stderr.strip().splitlines() or ["?"])[-1]
    return json.loads((out / "report.json").read_text()), ""


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--surfaces", default=",".join(SURFACES), help="comma-separated, of " + ", ".join(SURFACES))
    ap.add_argument("--modes", default=",".join(MODES), help="comma-separated, of " + ", ".join(MODES))
    args = ap.parse_args()
    names, modes = args.surfaces.split(","), args.modes.split(",")
    print(f"{'surface':<11} {'options':<8} patterns  median  worst  collisions  halfway  tight  deviation  overhead"
          "  fold clear (ordered)  strain (unsettled)  time")
    failed = 0
    with tempfile.TemporaryDirectory() as tmp:
        for name in names:
            build, extra = SURFACES[name]
            obj = Path(tmp) / f"{name}.obj"
            write_obj(obj, build())
            for mode in modes:
                t0 = time.perf_counter()
                r, err = unfolded(obj, Path(tmp) / f"{name}-{mode}", MODES[mode] + extra)
                dt = time.perf_counter() - t0
                if r is None:
                    print(f"{name:<11} {mode:<8} refused: {err}")
                    continue
                fb, fo = r["fold_back"], r["folding"]
                clear = fo["parts"] - len(fo["in_contact"])
                ok = (r["tuck_angle_residual_median_deg"] <= 2.0 and fb["collision_count"] == 0
                      and fb["halfway_collision_count"] == 0 and fb["max_vertex_deviation_mm"] <= 0.1
                      and not fo["in_contact"])
                failed += not ok
                print(f"{name:<11} {mode:<8} {len(r['patterns']):>8}  {r['tuck_angle_residual_median_deg']:5.2f}°"
                      f" {r['tuck_angle_residual_max_deg']:5.1f}°  {fb['collision_count']:>10}  "
                      f"{fb['halfway_collision_count']:>7}  {fb.get('tight_pair_count', 0):>5}  "
                      f"{fb['max_vertex_deviation_mm']:9.1e}  "
                      f"{r['material_overhead']:7.0%}  {clear:>5}/{fo['parts']:<4} ({len(fo['reordered']):>3})    "
                      f"{fo['max_strain']:7.1e} ({fo.get('unsettled', 0):>4})  {dt:6.0f} s"
                      f"{'' if ok else '  (misses a target)'}")
    print(f"{failed} row(s) miss a target (median <= 2 deg, no collision either way, deviation <= 0.1 mm, "
          "every part folding clear in the simulation)")


if __name__ == "__main__":
    main()
