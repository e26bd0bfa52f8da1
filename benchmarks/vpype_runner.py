"""Run vpype linesort on paths given as JSON on stdin; print pen-up lengths as JSON.

Used by benchmarks/toolpath.py in a Python that has vpype installed:
    {"paths": [[[x, y], ...], ...]}  (closed paths repeat their first point)
"""

import json
import sys
import time

import numpy as np


def main() -> None:
    import vpype as vp
    import vpype_cli

    job = json.load(sys.stdin)
    out = {}
    for name, cmd in (("linesort", "linesort"), ("two_opt", "linesort --two-opt")):
        lc = vp.LineCollection()
        for p in job["paths"]:
            a = np.asarray(p, float)
            lc.append(a[:, 0] + 1j * a[:, 1])
        doc = vp.Document(lc)
        t0 = time.perf_counter()
        doc = vpype_cli.execute(cmd, doc)
        dt = time.perf_counter() - t0
        layer = next(iter(doc.layers.values()))
        out[name] = {"pen_up_mm": float(np.ravel(layer.pen_up_length())[0]), "seconds": dt}
    lc = vp.LineCollection()
    for p in job["paths"]:
        a = np.asarray(p, float)
        lc.append(a[:, 0] + 1j * a[:, 1])
    out["file_order"] = {"pen_up_mm": float(np.ravel(lc.pen_up_length())[0])}
    print(json.dumps(out))


if __name__ == "__main__":
    main()
