"""Streaming throughput: character counting against send-response on a perforation-heavy job.

Streams a sheet-like job of many short perforation segments to the simulator at 115200
baud with realistic feed and acceleration, through pyserial, and prints the job's wall
time over its pure motion time (GRBL's planner model with full look-ahead) for our
character-counting streamer and for a send-response streamer, with the planner's fill.
Target: ≥ 0.98 of the motion-bound speed for ours, where send-response falls behind.

Run: python benchmarks/stream.py [--lines 3000] [--latency-ms 4]
"""

from __future__ import annotations

import argparse
import sys
import threading
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from cam.gcode import motion_time, parse_gcode  # noqa: E402
from drivers.connection import open_port  # noqa: E402
from drivers.grbl import GrblStreamer, prepare_lines  # noqa: E402


def perforation_job(n: int, feed: float) -> list[str]:
    out = ["G21 G90", "M4 S0", f"G1 F{feed:g}"]
    x, y, row = 0.0, 10.0, 0
    for k in range(n):
        step = 0.9 if k % 2 == 0 else 0.6  # slot, then bridge with S0
        x += step
        if x > 400:
            x, row = 0.0, row + 1
            y = 10.0 + 5 * row
            out.append(f"G0 X0 Y{y:.3f}")
        out.append(f"G1 X{x:.3f} Y{y:.3f} S{800 if k % 2 == 0 else 0}")
    return out + ["M5"]


def run(url: str, lines: list[str], send_response: bool) -> tuple[float, float, float]:
    send, contour = prepare_lines(lines)
    port = open_port(url)
    st = GrblStreamer(port)
    st.connect()
    sim = port.sim
    fill: list[int] = []
    stop = threading.Event()

    def sample() -> None:
        while not stop.is_set():
            fill.append(len(sim.planner))
            time.sleep(0.01)

    th = threading.Thread(target=sample, daemon=True)
    th.start()
    t0 = time.monotonic()
    if send_response:
        for ln in send:
            st.command(ln, wait=10)
        while st.query_status().state != "Idle":
            time.sleep(0.01)
    else:
        st.stream(send, contour)
    wall = time.monotonic() - t0
    stop.set()
    th.join()
    machine = sim.machine_time
    port.close()
    busy = [f for f in fill if f > 0]
    return wall, machine, (sum(busy) / len(busy)) if busy else 0.0


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--lines", type=int, default=3000)
    ap.add_argument("--feed", type=float, default=3000.0, help="mm/min")
    ap.add_argument("--accel", type=float, default=1000.0, help="mm/s²")
    ap.add_argument("--latency-ms", type=float, default=4.0, help="per-response latency of the USB link")
    args = ap.parse_args()
    lines = perforation_job(args.lines, args.feed)
    pure = motion_time(parse_gcode(lines), args.accel, 6000.0)
    url = (f"sim://?baud=115200&accel={args.accel}&latency_ms={args.latency_ms}&status_mask=3"
           f"&max_feed={max(args.feed, 6000.0)}")
    print(f"{args.lines} short segments at {args.feed:g} mm/min, {args.accel:g} mm/s², 115200 baud, "
          f"{args.latency_ms:g} ms link latency; pure motion time {pure:.1f} s")
    for name, sr in (("character counting", False), ("send-response", True)):
        wall, machine, fill = run(url, lines, sr)
        print(f"  {name:<19} wall {wall:6.1f} s   motion-bound speed {pure / wall:5.3f}   "
              f"mean planner fill {fill:4.1f} of 15")


if __name__ == "__main__":
    main()
