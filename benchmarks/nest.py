"""Nesting quality against the peers.

(a) The paper-sized job: 28 random star-shaped parts (3.89 m² in all, at most 760 mm) on
    2500 × 1250 sheets, 5 mm gap, 4 rotations, 20 s: sheets used against the area lower
    bound, utilisation and sheet length in use, next to OpenNest (``compas_nest``) on the
    same parts and budget when it is installed. Reference on this machine: OpenNest uses
    2 sheets with about 4,350 mm of sheet length in use; targets: never more sheets, and
    at least 8 % less length in use.
(b) ESICUP strip-packing instances (shipped in ``benchmarks/data/esicup``) through our
    nesting path with one very long sheet, density next to plain spyrrow with the same
    budget, seed, rotations (each instance's own) and worker threads (target: ≥ 98 % of
    spyrrow's density).
(d) Mixed jobs (random stars, Ls and Us, 100-700 mm), 40 parts (about 0.8 of a sheet) and
    150 (about 3.3 sheets), seeds 0-4, reproducible: our sheets against the count plain
    sparrow's strip says on the same evaluations, the last sheet's fill and our wall time
    (targets: never more sheets than the strip, wall within 10 % of the budget).
(c) Sheets against the strip's count: 60 blunt stars (6.8 m²) whose strip of every part is
    2.90 sheet lengths at 90 s (about 2.95 at 20 s); target: as many sheets as plain
    sparrow's strip says (3), on the same budget (``--strip-time 20`` for the default).

Two sets of 28 stars: "spiky" (deep notches; sparrow's strip is ~5,000 mm, so 3 sheets) and
"blunt" (shallow notches; ~4,200 mm, 2 sheets), both 3.89 m² in all.

Run: python benchmarks/nest.py [--time 20] [--stars spiky|blunt|both] [--skip-esicup]
     [--seeds N] [--strip-time 90] [--strip-seeds N] [--skip-strip-bound]
     [--mixed-time 30] [--mixed-seeds 5] [--skip-mixed] [--esicup-instances N]
OpenNest runs in another interpreter that has it (``pip install compas-nest`` in a separate
venv, then ``--opennest-python that/venv/bin/python``).
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np
from shapely.geometry import Polygon

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from cam.nesting import nest_sheets  # noqa: E402
from cam.placement import place  # noqa: E402

#: inner radius of the stars' notches, relative to the tips
DEPTHS = {"spiky": (0.45, 0.8), "blunt": (0.8, 0.95)}


def stars(n: int = 28, total_area: float = 3.89e6, max_size: float = 760.0, seed: int = 7,
          depth: tuple[float, float] = DEPTHS["spiky"]) -> dict[str, Polygon]:
    rng = np.random.default_rng(seed)
    shapes = []
    for _ in range(n):
        k = int(rng.integers(5, 9))
        a = np.sort(rng.uniform(0, 2 * np.pi, 2 * k))
        r = np.where(np.arange(2 * k) % 2 == 0, 1.0, rng.uniform(*depth)) * rng.uniform(0.8, 1.0, 2 * k)
        pts = np.stack([r * np.cos(a), r * np.sin(a)], 1) * rng.uniform(0.5, 1.0)
        shapes.append(Polygon(pts).buffer(0))
    scale = np.sqrt(total_area / sum(s.area for s in shapes))
    out = {}
    for i, s in enumerate(shapes):
        xy = np.asarray(s.exterior.coords)[:-1] * scale
        ext = np.ptp(xy, axis=0).max()
        if ext > max_size:
            xy *= max_size / ext
        xy -= xy.min(axis=0)
        out[f"star{i}"] = Polygon(xy)
    return out


def ours(shapes: dict[str, Polygon], seconds: float, seed: int) -> dict:
    t0 = time.perf_counter()
    sheets = nest_sheets(shapes, (2500.0, 1250.0), gap=5.0, margin=0.0, rotations="90", seconds=seconds, seed=seed)
    dt = time.perf_counter() - t0
    used = (len(sheets) - 1) * 2500.0 + sheets[-1].used_length
    area = sum(s.area for s in shapes.values())
    for sh in sheets:  # validity
        polys = [place(shapes[p.part], p) for p in sh.placements]
        for i in range(len(polys)):
            for j in range(i + 1, len(polys)):
                assert polys[i].distance(polys[j]) >= 5.0 - 1e-6
    return {"sheets": len(sheets), "length_in_use_mm": used, "utilisation": area / (len(sheets) * 2500 * 1250),
            "seconds": dt}


def opennest(shapes: dict[str, Polygon], seconds: float, python: str) -> dict | None:
    """OpenNest in another interpreter (``--opennest-python``), on the same parts and budget."""
    import subprocess

    job = {"parts": [np.asarray(s.exterior.coords)[:-1].tolist() for s in shapes.values()], "sheet": [2500, 1250],
           "count": 4, "gap": 5.0, "rotations": 4, "seconds": seconds}
    r = subprocess.run([python, str(Path(__file__).with_name("opennest_runner.py"))], input=json.dumps(job),
                       capture_output=True, text=True, timeout=seconds * 10 + 120)
    if r.returncode != 0:
        print(f"  OpenNest failed: {r.stderr.strip().splitlines()[-1:]}")
        return None
    return json.loads(r.stdout.strip().splitlines()[-1])


def esicup(seconds: float, limit: int | None = None) -> None:
    import spyrrow

    from cam.strip import WORKERS

    data_dir = ROOT / "benchmarks" / "data" / "esicup"
    paths = sorted(data_dir.glob("*.json"))[:limit]
    if not paths:
        raise SystemExit(f"{data_dir}: no ESICUP instances (*.json) to nest; they ship with the benchmarks, "
                         "so the checkout is incomplete (or pass --skip-esicup)")
    print(f"\nESICUP strip packing: our nesting path (one very long sheet) vs plain spyrrow, same budget, seed, "
          f"rotations and {WORKERS} worker threads")
    print(f"  {'instance':<10} {'rotations':<12} {'ours':>8} {'spyrrow':>8} {'ratio':>7}")
    for path in paths:
        inst = json.loads(path.read_text())
        h = float(inst["strip_height"])
        shapes, items = {}, []
        for k, it in enumerate(inst["items"]):
            xy = np.array(it["shape"]["data"], float)
            rots = it.get("allowed_orientations")
            for d in range(int(it.get("demand", 1))):
                shapes[f"{k}_{d}"] = Polygon(xy)
            items.append(spyrrow.Item(str(k), [tuple(p) for p in xy], demand=int(it.get("demand", 1)),
                                      allowed_orientations=rots))
        area = sum(s.area for s in shapes.values())
        rots = inst["items"][0].get("allowed_orientations")
        if any(it.get("allowed_orientations") != rots for it in inst["items"]):
            raise SystemExit(f"{path}: items with different rotations; our path takes one list for all")
        rot = "free" if rots is None else ",".join(f"{float(a):g}" for a in rots)
        sheets = nest_sheets(shapes, (1e6, h), gap=0.0, margin=0.0, rotations=rot, seconds=seconds, seed=1)
        ours_d = area / (sheets[0].used_length * h)
        cfg = spyrrow.StripPackingConfig(total_computation_time=int(seconds), seed=1, num_workers=WORKERS)
        sol = spyrrow.StripPackingInstance(path.stem, h, items).solve(cfg)
        print(f"  {path.stem:<10} {rot:<12} {ours_d:8.1%} {sol.density:8.1%} {ours_d / sol.density:7.3f}")


def paper_job(kind: str, args: argparse.Namespace) -> None:
    shapes = stars(depth=DEPTHS[kind])
    area = sum(s.area for s in shapes.values())
    print(f"(a) 28 {kind} stars, {area / 1e6:.2f} m2, largest "
          f"{max(np.ptp(np.asarray(s.exterior.coords), 0).max() for s in shapes.values()):.0f} mm, "
          f"2500 x 1250 sheets, 5 mm gap, 4 rotations, {args.time:g} s")
    r = ours(shapes, args.time, args.seed)
    lb = int(np.ceil(area / (2500 * 1250)))
    print(f"  ours:     {r['sheets']} sheets (lower bound {lb}), {r['length_in_use_mm']:.0f} mm in use, "
          f"utilisation {r['utilisation']:.1%}, {r['seconds']:.1f} s")
    if args.seeds > 1:  # sparrow's layouts vary with the seed
        runs = [ours(shapes, args.time, args.seed + k) for k in range(args.seeds)]
        print(f"  ours on seeds {args.seed}-{args.seed + args.seeds - 1}: "
              f"{sum(x['sheets'] == lb for x in runs)} of {args.seeds} on {lb} sheets; "
              f"sheets and mm in use: {', '.join(str(x['sheets']) + '/' + format(x['length_in_use_mm'], '.0f') for x in runs)}")
    on = opennest(shapes, args.time, args.opennest_python) if args.opennest_python else None
    if not on:  # a stored figure is no comparison: say so and stop there
        print("  OpenNest: not run (give --opennest-python an interpreter with compas-nest installed)")
        return
    print(f"  OpenNest: {on['sheets']} sheets, {on['length_in_use_mm']:.0f} mm in use, {on['placed']}/28 placed")
    print(f"  length in use: {1 - r['length_in_use_mm'] / on['length_in_use_mm']:+.1%} vs OpenNest, sheets "
          f"{r['sheets']} vs {on['sheets']} (target: at least 8 % shorter, never more sheets)")


def strip_bound_job(args: argparse.Namespace) -> None:
    """(c) 60 blunt stars whose strip just fits 3 sheet lengths: the sheets we use against
    the count plain sparrow's strip of every part says, both on the same budget and seed."""
    from cam.strip import solve

    shapes = stars(60, 6.8e6, depth=DEPTHS["blunt"])
    margin, gap = 10.0, 5.0
    w_use, h_use = 2500.0 - 2 * margin, 1250.0 - 2 * margin
    print(f"\n(c) 60 blunt stars, {sum(s.area for s in shapes.values()) / 1e6:.2f} m2, 2500 x 1250 sheets, "
          f"{margin:g} mm margin, {gap:g} mm gap, 4 rotations, {args.strip_time:g} s each")
    width, _ = solve(list(shapes), shapes, h_use, gap, [0.0, 90.0, 180.0, 270.0], args.strip_time, args.seed)
    bound = int(np.ceil(width / w_use))
    t0 = time.perf_counter()
    sheets = nest_sheets(shapes, (2500.0, 1250.0), gap=gap, margin=margin, rotations="90",
                         seconds=args.strip_time, seed=args.seed)
    print(f"  plain sparrow's strip: {width:.0f} mm = {width / w_use:.3f} sheet lengths, so {bound} sheets")
    print(f"  ours: {len(sheets)} sheets ({', '.join(f'{s.used_length:.0f}' for s in sheets)} mm in use), "
          f"{time.perf_counter() - t0:.0f} s (target: {bound})")
    if args.strip_seeds > 1:  # how often the bound is met: sparrow's layouts vary with the seed
        counts = [len(nest_sheets(shapes, (2500.0, 1250.0), gap=gap, margin=margin, rotations="90",
                                  seconds=args.strip_time, seed=args.seed + k)) for k in range(args.strip_seeds)]
        hits = sum(c <= bound for c in counts)
        print(f"  seeds {args.seed}-{args.seed + args.strip_seeds - 1}: {hits} of {args.strip_seeds} get {bound} sheets "
              f"(sheets per seed: {' '.join(map(str, counts))})")


def mixed_parts(n: int, total_area: float, seed: int) -> dict[str, Polygon]:
    """``n`` random stars, L and U shapes (100-700 mm), ``total_area`` mm² in all."""
    rng = np.random.default_rng(seed)
    out = []
    for k in range(n):
        kind = k % 3
        w, h = rng.uniform(0.4, 1.0, 2)
        if kind == 0:  # a star
            m = int(rng.integers(5, 9))
            a = np.sort(rng.uniform(0, 2 * np.pi, 2 * m))
            r = np.where(np.arange(2 * m) % 2 == 0, 1.0, rng.uniform(0.5, 0.9, 2 * m))
            xy = np.stack([w * r * np.cos(a), h * r * np.sin(a)], 1)
        elif kind == 1:  # an L
            t = rng.uniform(0.25, 0.5)
            xy = np.array([[0, 0], [w, 0], [w, t * h], [t * w, t * h], [t * w, h], [0, h]])
        else:  # a U
            t = rng.uniform(0.2, 0.35)
            xy = np.array([[0, 0], [w, 0], [w, h], [(1 - t) * w, h], [(1 - t) * w, t * h], [t * w, t * h],
                           [t * w, h], [0, h]])
        out.append(Polygon(xy).buffer(0))
    scale = np.sqrt(total_area / sum(p.area for p in out))
    shapes = {}
    for k, p in enumerate(out):
        xy = np.asarray(p.exterior.coords)[:-1] * scale
        xy *= min(1.0, 700.0 / np.ptp(xy, axis=0).max())
        shapes[f"m{k}"] = Polygon(xy - xy.min(axis=0))
    return shapes


def mixed_jobs(args: argparse.Namespace) -> None:
    """(d) 40 and 150 mixed parts, reproducible (a count of evaluations per second of budget):
    our sheets against the count plain sparrow's strip of every part says on the same
    evaluations, the last sheet's fill, and our wall time against the budget."""
    from cam.strip import Clock, evaluations, solve, use_clock

    margin, gap = 10.0, 5.0
    w_use, h_use = 2500.0 - 2 * margin, 1250.0 - 2 * margin
    for n, area in ((40, 2.05e6), (150, 9.6e6))[:args.mixed_jobs]:
        print(f"\n(d) {n} mixed stars, Ls and Us, {area / 1e6:.2f} m2, reproducible, {args.mixed_time:g} s "
              f"({evaluations(args.mixed_time, n) / 1e6:.1f} M evaluations for the strip), 4 rotations")
        print(f"  {'seed':>4} {'strip (sheets)':>16} {'ours':>5} {'last sheet':>11} {'wall s':>7}")
        for seed in range(args.mixed_seeds):
            shapes = mixed_parts(n, area, seed)
            token = use_clock(Clock(reproducible=True))
            try:
                width, _ = solve(list(shapes), shapes, h_use, gap, [0.0, 90.0, 180.0, 270.0], args.mixed_time, seed)
            finally:
                token.var.reset(token)
            bound = int(np.ceil(width / w_use))
            t0 = time.perf_counter()
            sheets = nest_sheets(shapes, (2500.0, 1250.0), gap=gap, margin=margin, rotations="90",
                                 seconds=args.mixed_time, seed=seed, reproducible=True)
            dt = time.perf_counter() - t0
            last = sum(shapes[p.part].area for p in sheets[-1].placements) / (2500 * 1250)
            flag = "" if len(sheets) <= bound else "  MORE than the strip"
            print(f"  {seed:>4} {width:9.0f} ({bound}) {len(sheets):>5} {last:>10.1%} {dt:7.1f}{flag}")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--time", type=float, default=20.0)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--skip-esicup", action="store_true")
    ap.add_argument("--stars", choices=("spiky", "blunt", "both"), default="both",
                    help="the paper-sized job's parts: deep-notched stars, shallow ones, or both (default)")
    ap.add_argument("--opennest-python", metavar="PYTHON", help="an interpreter with compas_nest installed")
    ap.add_argument("--strip-time", type=float, default=90.0,
                    help="budget of (c), the job whose strip just fits 3 sheets (default 90 s)")
    ap.add_argument("--seeds", type=int, default=1, metavar="N",
                    help="also run (a) on N seeds from --seed and count those on the lower bound")
    ap.add_argument("--strip-seeds", type=int, default=1, metavar="N",
                    help="run (c) on N seeds from --seed and count those that meet the strip's count")
    ap.add_argument("--skip-strip-bound", action="store_true")
    ap.add_argument("--mixed-time", type=float, default=30.0, help="(d)'s budget per job (default 30 s)")
    ap.add_argument("--mixed-seeds", type=int, default=5, metavar="N", help="(d) on seeds 0..N-1 (default 5)")
    ap.add_argument("--skip-mixed", action="store_true")
    ap.add_argument("--mixed-jobs", type=int, default=2, choices=(1, 2), help="(d): the 40-part job alone (1) or both")
    ap.add_argument("--esicup-instances", type=int, metavar="N", help="(b) on the first N instances only (default all)")
    args = ap.parse_args()
    for kind in (["spiky", "blunt"] if args.stars == "both" else [args.stars]):
        paper_job(kind, args)
    if not args.skip_strip_bound:
        strip_bound_job(args)
    if not args.skip_mixed:
        mixed_jobs(args)
    if not args.skip_esicup:
        esicup(args.time, args.esicup_instances)


if __name__ == "__main__":
    main()
