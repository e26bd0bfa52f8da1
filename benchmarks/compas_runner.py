"""Run compas's Catmull–Clark on a mesh given as JSON on stdin; print its time as JSON.

Used by benchmarks/design.py in a Python that has compas installed:
    {"vertices": [[x, y, z], ...], "faces": [[i, j, k, ...], ...], "k": levels}
"""

import json
import sys
import time


def main() -> None:
    from compas.datastructures import Mesh

    job = json.load(sys.stdin)
    mesh = Mesh.from_vertices_and_faces(job["vertices"], job["faces"])
    t0 = time.perf_counter()
    out = mesh.subdivided("catmullclark", k=job["k"])
    dt = time.perf_counter() - t0
    import compas

    print(json.dumps({"seconds": dt, "faces": out.number_of_faces(), "version": compas.__version__}))


if __name__ == "__main__":
    main()
