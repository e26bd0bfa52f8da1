"""Lasers streaming at once through one console server while clients poll it: each keeps its
motion-bound speed.

Starts ``sfs-cam serve``'s app in this process with simulated GRBL lasers, each on its own
pseudo-terminal at 115200 baud in real time, uploads the paper's dash-line job to every one
over HTTP while a client follows the event stream (an open page) and ``--pollers`` clients
fetch every job's details and the state as fast as they are answered (ten open pages, or a
foreign page's ``<img>`` tags, before the console cached a job's drawing), samples each
laser's state every second, and prints each job's streaming time against its pure motion
time (GRBL's planner model). Target: ≥ 0.98 of the motion-bound speed on every laser, and
every sample in Run.

Run: python benchmarks/serve.py [--lasers 4] [--lines 600] [--pollers 10]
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
    ap.add_argument("--pollers", type=int, default=10, help="clients polling the jobs' details meanwhile")
    ap.add_argument("--big", type=int, default=40000,
                    help="lines of a sheet-sized job queued behind the first, whose details are polled too")
    args = ap.parse_args()
    lines = perforation_job(args.lines, 1500.0)
    with tempfile.TemporaryDirectory() as tmp:
        db = Path(tmp) / "q.db"
        lasers = {f"l{k}": Laser(f"l{k}", "sim://?baud=115200&status_mask=3", db) for k in range(args.lasers)}
        profile = next(iter(lasers.values())).profile
        pure = motion_time(moves(lines), profile.acceleration, profile.rapid)
        token = "bench"
        auth = {"X-SFS-Token": token}
        server = uvicorn.Server(uvicorn.Config(console_app(lasers, db, token), host="127.0.0.1", port=0,
                                               log_level="warning"))
        th = threading.Thread(target=server.run, daemon=True)
        th.start()
        while not server.started:
            time.sleep(0.02)
        base = f"http://127.0.0.1:{server.servers[0].sockets[0].getsockname()[1]}"
        events = [0]
        done = threading.Event()

        def follow() -> None:  # an open page
            with httpx.stream("GET", f"{base}/api/events?token={token}", timeout=None) as r:
                for ln in r.iter_lines():
                    events[0] += ln.startswith("data:")
                    if done.is_set():
                        return

        threading.Thread(target=follow, daemon=True).start()
        text = ("\n".join(lines) + "\n").encode()
        ids = {}
        for name in lasers:
            r = httpx.post(f"{base}/api/jobs", data={"laser": name, "start": "1"}, files=[("files", ("dash.gcode", text))],
                           timeout=60, headers=auth)
            ids[name] = r.json()["added"][0]
        t = time.monotonic()
        big_text = ("\n".join(perforation_job(args.big, 1500.0)) + "\n").encode()
        r = httpx.post(f"{base}/api/jobs", data={"laser": "l0", "start": "1"}, files=[("files", ("sheet.gcode", big_text))],
                       timeout=300, headers=auth)
        big = r.json()["added"][0]
        print(f"a {args.big + 4}-line sheet queued behind on l0 (checked, drawn and stored in "
              f"{time.monotonic() - t:.1f} s)")
        polled = [*ids.values(), big]
        polls = [0]

        def poll() -> None:  # a page (or a foreign <img>) asking for every job's drawing, again and again
            with httpx.Client(headers=auth, timeout=60) as c:
                while not done.is_set():
                    for jid in polled:
                        c.get(f"{base}/api/jobs/{jid}")
                        polls[0] += 1
                    c.get(f"{base}/api/state")

        pollers = [threading.Thread(target=poll, daemon=True) for _ in range(args.pollers)]
        for t in pollers:
            t.start()
        print(f"{args.lasers} lasers at 115200 baud through one server, {len(lines)} lines each, pure motion time "
              f"{pure:.1f} s; {args.pollers} clients polling the jobs meanwhile")
        samples = run = 0
        while True:
            state = httpx.get(f"{base}/api/state", timeout=30, headers=auth).json()
            jobs = {j["id"]: j for j in state["history"]}
            if all(jid in jobs for jid in ids.values()):
                break
            busy = [m for m in state["machines"] if m["job"] is not None and m["acked"] > 0]
            samples += len(busy)
            run += sum(m["state"] == "Run" for m in busy)
            time.sleep(1.0)
        done.set()
        for t in pollers:  # before the server goes
            t.join(60)
        worst = 1.0
        for name, jid in ids.items():
            j = jobs[jid]
            m = re.search(r"done in ([\d.]+) s", j["message"])
            wall = float(m.group(1)) if m else float("nan")
            worst = min(worst, pure / wall)
            print(f"  {name}: {j['state']}, streamed in {wall:6.1f} s, motion-bound speed {pure / wall:5.3f}")
        print(f"  worst {worst:.3f} (target >= 0.98); {events[0]} event-stream updates followed and {polls[0]} "
              f"job details served meanwhile; {run} of {samples} one-second samples in Run")
        server.should_exit = True
        th.join(10)
        for lz in lasers.values():
            lz.close()


if __name__ == "__main__":
    main()
