"""Speed and exactness of the design step.

1. The whole design step (tetrahedralise, colour, reciprocal, surface, Catmull–Clark ×2)
   on block lattices of 10³, 20³ and 30³ cubes (6,000, 48,000 and 162,000 tets): time and
   peak memory per stage, and the time per 1,000 tets. Targets: 20³ end to end under 15 s
   and 2 GiB, 30³ under 20 s, growth linear.
2. The exact reciprocal on 2³…6³ lattices: time and the largest angle between a member
   and its face normal. Target: ≤ 1e-6°. (compas_3gs's iterative reciprocal is not run
   here: it is not installable next to compas 2; it is not compared.)
3. Three levels of Catmull–Clark on the closed 2,562-face dual of an icosphere, next to
   compas's own (``Mesh.subdivided("catmullclark")``) when ``--compas-python`` names an
   interpreter that has compas. Target: under 1 s.

Run: python benchmarks/design.py [--quick] [--compas-python PYTHON]
"""

from __future__ import annotations

import argparse
import json
import resource
import subprocess
import sys
import time
import tracemalloc
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from sfs import examples  # noqa: E402
from sfs.complex import tet_adjacency  # noqa: E402
from sfs.labyrinth import labyrinths  # noqa: E402
from sfs.reciprocal import form_checks, reciprocal  # noqa: E402
from sfs.subdivision import catmull_clark  # noqa: E402
from sfs.surface import Surface, shellular_surface, surface_report  # noqa: E402
from sfs.tets import tetrahedralise  # noqa: E402


def stage(name: str, fn, rows: list):
    """Time a stage untraced, then measure its peak allocation in a second, traced run."""
    t0 = time.perf_counter()
    out = fn()
    dt = time.perf_counter() - t0
    tracemalloc.start()
    fn()
    _, peak = tracemalloc.get_traced_memory()
    tracemalloc.stop()
    rows.append((name, dt, peak / 2 ** 20))
    return out


def lattice_pipeline(n: int) -> tuple[int, float]:
    force = examples.lattice(n, n, n)
    rows: list = []
    tc = stage("tetrahedralise", lambda: tetrahedralise(force), rows)
    lab = stage("labyrinths", lambda: labyrinths(tc, split=1), rows)
    adj = tet_adjacency(lab.complex.tets)
    form, info = stage("reciprocal", lambda: reciprocal(lab.complex, adj=adj), rows)
    surf = stage("surface", lambda: shellular_surface(lab.complex, lab.colours, form, adj=adj), rows)
    smooth, _ = stage("catmull-clark x2", lambda: catmull_clark(surf, 2), rows)
    chk = form_checks(form, lab.complex)
    total = sum(r[1] for r in rows)
    print(f"\nlattice {n}^3: {tc.n_tets} tets, surface {surf.n_faces} faces -> {smooth.n_faces} after CC x2")
    for name, dt, mb in rows:
        print(f"  {name:<18} {dt:8.3f} s   peak {mb:8.1f} MiB")
    print(f"  {'total':<18} {total:8.3f} s   process peak RSS {resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024:.0f} MiB"
          "   (target 20^3 < 15 s, < 2048 MiB)")
    print(f"  reciprocal: margin {form.margin:.4f}, max angle {chk.max_angle_deg:.2e} deg, "
          f"equilibrium {chk.equilibrium:.1e}, weights by {info.weights_used}")
    return tc.n_tets, total


def reciprocal_scaling(sizes: list[int]) -> None:
    print("\nexact reciprocal (compas_3gs's volmesh_reciprocate is not run: see the docstring)")
    print("  n^3   tets   ours [s]  max angle [deg]   compas_3gs")
    for n in sizes:
        tc = tetrahedralise(examples.lattice(n, n, n))
        lab = labyrinths(tc)
        t0 = time.perf_counter()
        form, _ = reciprocal(lab.complex)
        dt = time.perf_counter() - t0
        ang = form_checks(form, lab.complex).max_angle_deg
        print(f"  {n}^3 {tc.n_tets:6d}   {dt:8.4f}  {ang:14.2e}    not run")


def icosphere_dual() -> Surface:
    import trimesh

    ico = trimesh.creation.icosphere(subdivisions=4)
    centres = ico.vertices[ico.faces].mean(axis=1)
    centres /= np.linalg.norm(centres, axis=1)[:, None]
    faces = []
    vf = [[] for _ in range(len(ico.vertices))]
    for fi, f in enumerate(ico.faces):
        for v in f:
            vf[v].append(fi)
    for v, fs in enumerate(vf):
        p = ico.vertices[v]
        u = np.cross(p, [0.3, 0.5, 0.8])
        u /= np.linalg.norm(u)
        w = np.cross(p, u)
        d = centres[fs] - p
        ang = np.arctan2(d @ w, d @ u)
        faces.append([fs[i] for i in np.argsort(ang)])
    fo = np.concatenate(([0], np.cumsum([len(f) for f in faces])))
    return Surface(centres, np.concatenate(faces), fo, np.zeros((len(faces), 2), int), 0)


def catmull_clark_sphere(compas_python: str | None) -> None:
    s = icosphere_dual()
    t0 = time.perf_counter()
    c, _ = catmull_clark(s, 3)
    dt = time.perf_counter() - t0
    r = surface_report(c)
    print(f"\nCatmull-Clark x3 on the {s.n_faces}-face icosphere dual: {dt:.3f} s -> {c.n_faces} quads, "
          f"chi {r.chi} (target < 1 s)")
    if not compas_python:
        print("  compas: not run (give --compas-python an interpreter with compas installed)")
        return
    faces = [s.face_vertices[s.face_offsets[f]:s.face_offsets[f + 1]].tolist() for f in range(s.n_faces)]
    job = {"vertices": s.vertices.tolist(), "faces": faces, "k": 3}
    run = subprocess.run([compas_python, str(Path(__file__).with_name("compas_runner.py"))], input=json.dumps(job),
                         capture_output=True, text=True, timeout=900)
    if run.returncode != 0:
        print(f"  compas failed: {run.stderr.strip().splitlines()[-1:]}")
        return
    v = json.loads(run.stdout.strip().splitlines()[-1])
    print(f"  compas {v['version']}: {v['seconds']:.3f} s -> {v['faces']} quads ({v['seconds'] / dt:.0f}x ours)")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--quick", action="store_true", help="10^3 only")
    ap.add_argument("--sizes", default="10,20,30", help="lattice sizes n of the n^3 pipeline runs (default 10,20,30)")
    ap.add_argument("--compas-python", metavar="PYTHON", help="an interpreter with compas installed")
    args = ap.parse_args()
    totals = [(n, *lattice_pipeline(n)) for n in ([10] if args.quick else [int(x) for x in args.sizes.split(",")])]
    print("\ngrowth (linear when the time per 1,000 tets stays flat; target 30^3 under 20 s):")
    for n, tets, total in totals:
        print(f"  {n}^3: {tets} tets, {total:.2f} s, {1000 * total / tets:.3f} s per 1,000 tets")
    reciprocal_scaling([2, 3, 4, 5, 6])
    catmull_clark_sphere(args.compas_python)


if __name__ == "__main__":
    main()
