"""Speed and material of the unfolding: a 3,000-face SFS into 4 patterns × 7 parts.

The SFS is the design core's surface of a block lattice (9 × 8 × 8 blocks: 3,308 faces),
6 m across, its faces planar as designed. The size limit is relaxed: this measures time
per stage and the material overhead (ETM area / face area), the target being under 60 s
on this machine; then the fold-back from the parts.json records (target under 10 s), and
the folding simulation of every part from its FOLD file (target under 60 s).

Run: python benchmarks/unfold.py [--faces N]
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from sfs import examples  # noqa: E402
from sfs.labyrinth import labyrinths  # noqa: E402
from sfs.reciprocal import reciprocal  # noqa: E402
from sfs.surface import shellular_surface  # noqa: E402
from sfs.tets import tetrahedralise  # noqa: E402
from sfs.unfold.files import part_record  # noqa: E402
from sfs.unfold.fold_files import part_fold  # noqa: E402
from sfs.unfold.foldback import fold_back  # noqa: E402
from sfs.unfold.folding import folding_paths  # noqa: E402
from sfs.unfold.options import UnfoldOptions  # noqa: E402
from sfs.unfold.unfolding import unfold  # noqa: E402


def sfs_with_faces(target: int, size_mm: float):
    """The smallest block lattice's SFS with at least ``target`` faces, lattices growing a
    layer at a time (9 × 8 × 7 blocks give 2,914 faces, 9 × 8 × 8 give 3,308)."""
    n, extra = 2, 0
    while True:
        lab = labyrinths(tetrahedralise(examples.lattice(n + 2, n + 1, n + extra)), split=0)
        form, _ = reciprocal(lab.complex, size=size_mm)
        s = shellular_surface(lab.complex, lab.colours, form)
        if s.n_faces >= target or n > 12:
            return s
        n, extra = (n, 1) if extra == 0 else (n + 1, 0)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--faces", type=int, default=3000)
    ap.add_argument("--reslit-rounds", type=int, default=UnfoldOptions.reslit_rounds,
                    help="rounds of slitting tucks no plane clears (0: leave them, and count them)")
    args = ap.parse_args()
    t0 = time.perf_counter()
    s = sfs_with_faces(args.faces, size_mm=6000.0)
    print(f"surface: {s.n_faces} faces ({time.perf_counter() - t0:.1f} s to design)")
    stages: dict[str, float] = {}
    last = [time.perf_counter(), None]

    def progress(name: str) -> None:
        now = time.perf_counter()
        if last[1] is not None:
            stages[last[1]] = stages.get(last[1], 0.0) + now - last[0]
        last[0], last[1] = now, name.split(" pattern")[0].split(" (")[0]

    t1 = time.perf_counter()
    u = unfold(s, UnfoldOptions(patterns=4, parts=7, max_size=(1e6, 1e6), reslit_rounds=args.reslit_rounds),
               progress=progress)
    progress("end")
    total = time.perf_counter() - t1
    for name, dt in stages.items():
        print(f"  {name:<10} {dt:7.2f} s")
    r = u.report
    print(f"unfold total {total:.2f} s (target < 60 s): {len(r.patterns)} patterns "
          f"(4 asked), {len(r.parts)} parts; {len(r.reslit_edges)} tucks slit into seams because no plane cleared "
          f"them, {r.crossing_tucks} still crossing")
    # the fold-back, as unfold runs it: on the parts.json records, through JSON
    records = json.loads(json.dumps([part_record(p, 3.4) for p in u.parts]))
    t2 = time.perf_counter()
    fb = fold_back(records, s.vertices)
    print(f"fold-back from the parts.json records: {time.perf_counter() - t2:.2f} s (target < 10 s); faces within "
          f"{fb.max_vertex_deviation_mm:.1e} mm, {fb.hole_pairs} hole pairs within {fb.max_hole_pair_gap_mm:.1e} mm, "
          f"{fb.collision_count} of {fb.flaps} flaps colliding; folded halfway instead, "
          f"{fb.halfway_collision_count} pairs ({r.cut_corners} tuck corners cut back)")
    print(f"material overhead {r.material_overhead:.1%}, closure residual {r.closure_residual_max:.1e} rad")
    docs = json.loads(json.dumps([part_fold(rec, s.vertices) for rec in records]))  # as the .fold files hold them
    t3 = time.perf_counter()
    paths, _ = folding_paths(docs)
    clear = [p for p in paths if p.contact_at is None]
    print(f"folding simulation of {len(paths)} parts ({sum(len(d['faces_vertices']) for d in docs)} panels): "
          f"{time.perf_counter() - t3:.1f} s (target < 60 s); {len(clear)} fold clear "
          f"({sum(1 for p in clear if len(p.order) > 1)} in an order of their own), largest strain "
          f"{max(p.strain for p in paths):.1e}, ends within {max(p.end_mm for p in paths):.1e} mm of the written form")


if __name__ == "__main__":
    main()
