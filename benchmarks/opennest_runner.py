"""Run OpenNest (compas_nest) on parts given as JSON on stdin; print its result as JSON.

Used by benchmarks/nest.py in a Python that has compas_nest installed:
    {"parts": [[[x, y], ...], ...], "sheet": [w, h], "count": n, "gap": g, "rotations": k, "seconds": s}
"""

import json
import sys

from compas.geometry import Polyline


def main() -> None:
    import compas_nest

    job = json.load(sys.stdin)
    w, h = job["sheet"]
    sheets = compas_nest.nest_sheets([{"outline": Polyline([[0, 0, 0], [w, 0, 0], [w, h, 0], [0, h, 0], [0, 0, 0]]),
                                       "holes": []} for _ in range(job["count"])])
    parts = compas_nest.nest_geo([{"outline": Polyline([[x, y, 0] for x, y in p] + [[p[0][0], p[0][1], 0]]),
                                   "holes": [], "copies": 1} for p in job["parts"]])
    engine = compas_nest.opennest(rotations=job["rotations"], spacing=job["gap"], time_budget_secs=job["seconds"],
                                  seed=job.get("seed", 30), verbose=False)
    res = engine.solve(parts, sheets)
    import math

    used = {}
    for pl in res.placements:
        if pl["sheet_id"] < 0:
            continue
        pts = job["parts"][pl["part_index"]]
        c, s = math.cos(pl["angle"]), math.sin(pl["angle"])
        xs = [c * x - s * y + pl["tx"] for x, y in pts]
        used[pl["sheet_id"]] = max(used.get(pl["sheet_id"], 0.0), max(xs))
    placed = sum(1 for pl in res.placements if pl["sheet_id"] >= 0)
    n = len(used)
    length = (n - 1) * w + used[max(used)] if used else 0.0
    print(json.dumps({"sheets": n, "placed": placed, "length_in_use_mm": length}))


if __name__ == "__main__":
    main()
