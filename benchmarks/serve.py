"""Four lasers streaming at once through one console server: each keeps its motion-bound speed.

Starts ``sfs-cam serve``'s app in this process with four simulated GRBL lasers, each on its
own pseudo-terminal at 115200 baud in real time, uploads the paper's dash-line job to every
one over HTTP while a client follows the event stream (an open page), and prints each
job's streaming time against its pure motion time (GRBL's planner model). Target: ≥ 0.98
of the motion-bound speed on every laser.

Run: python benchmarks/serve.py [--lasers 4] [--lines 600]
"""

from __future__ import annotations

import argparse
import re
import sys
import tempfile
import threading
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

import httpx  # noqa: E402
import uvicorn  # noqa: E402

from cam.gcode import motion_time  # noqa: E402
from drivers.gcode_lines import moves  # noqa: E402
from sfs_cam.console_app import console_app  # noqa: E402
from sfs_cam.lasers import Laser  # noqa: E402

sys.path.insert(0, str(Path(__file__).resolve().parent))
from stream import perforation_job  # noqa: E402


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--lasers", type=int, default=4)
    ap.add_argument("--lines", type=int, default=600, help="dash segments per job")
    args = ap.parse_args()
    lines = perforation_job(args.lines, 1500.0)
    with tempfile.TemporaryDirectory() as tmp:
        db = Path(tmp) / "q.db"
        lasers = {f"l{k}": Laser(f"l{k}", "sim://?baud=115200&status_mask=3", db) for k in range(args.lasers)}
        profile = next(iter(lasers.values())).profile
        pure = motion_time(moves(lines), profile.acceleration, profile.rapid)
        server = uvicorn.Server(uvicorn.Config(console_app(lasers, db), host="127.0.0.1", port=0, log_level="warning"))
        th = threading.Thread(target=server.run, daemon=True)
        th.start()
        while not server.started:
            time.sleep(0.02)
        base = f"http://127.0.0.1:{server.servers[0].sockets[0].getsockname()[1]}"
        events = [0]
        done = threading.Event()

        def follow() -> None:  # an open page
            with httpx.stream("GET", f"{base}/api/events", timeout=None) as r:
                for ln in r.iter_lines():
                    events[0] += ln.startswith("data:")
                    if done.is_set():
                        return

        threading.Thread(target=follow, daemon=True).start()
        text = ("\n".join(lines) + "\n").encode()
        ids = {}
        for name in lasers:
            r = httpx.post(f"{base}/api/jobs", data={"laser": name}, files=[("files", ("dash.gcode", text))],
                           timeout=30)
            ids[name] = r.json()["added"][0]
        print(f"{args.lasers} lasers at 115200 baud through one server, {len(lines)} lines each, pure motion time "
              f"{pure:.1f} s")
        while True:
            jobs = {j["id"]: j for j in httpx.get(f"{base}/api/state", timeout=30).json()["history"]}
            if all(jid in jobs for jid in ids.values()):
                break
            time.sleep(0.5)
        done.set()
        worst = 1.0
        for name, jid in ids.items():
            j = jobs[jid]
            m = re.search(r"done in ([\d.]+) s", j["message"])
            wall = float(m.group(1)) if m else float("nan")
            worst = min(worst, pure / wall)
            print(f"  {name}: {j['state']}, streamed in {wall:6.1f} s, motion-bound speed {pure / wall:5.3f}")
        print(f"  worst {worst:.3f} (target >= 0.98); {events[0]} event-stream updates followed meanwhile")
        server.should_exit = True
        th.join(10)
        for lz in lasers.values():
            lz.close()


if __name__ == "__main__":
    main()
