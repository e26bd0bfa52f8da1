"""Streaming throughput: character counting against send-response, over a link with latency.

Streams two jobs to the simulator at 115200 baud with a reply latency like a USB-serial
adapter's (default 4 ms), through pyserial, and prints each job's wall time over its pure
motion time (GRBL's planner model with full look-ahead) for our character-counting
streamer and for a send-response one, with the planner's mean fill: the paper's dash-line
perforation (segments of 17-34 ms: both keep up) and engraved glyphs (0.15 mm chords at
3000 mm/min, 3 ms a segment: one round trip per line starves the planner). Target: ≥ 0.98
of the motion-bound speed for ours on both.

The USB path: the same jobs encoded for a K40's Lihuiyu M2-Nano and streamed through pyusb
to the emulated board in real time, with a round trip per status read like full-speed
USB's (default 1 ms): wall time against the board's own motion time, and how often its
buffer ran dry with the beam on (where a real board would burn a spot).

Run: python benchmarks/stream.py [--lines 1500] [--latency-ms 4] [--usb-latency-ms 1]
"""

from __future__ import annotations

import argparse
import math
import sys
import threading
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from cam.gcode import motion_time  # noqa: E402
from drivers.gcode_lines import moves, read_program  # noqa: E402
from drivers.grbl.connection import open_port  # noqa: E402
from drivers.grbl.streamer import GrblStreamer  # noqa: E402
from profiles import load_machine  # noqa: E402


def perforation_job(n: int, feed: float) -> list[str]:
    """The paper's dash lines: 0.85 mm slots and 0.65 mm bridges (S0), rows of 400 mm."""
    out = ["G21 G90", "M4 S0", f"G1 F{feed:g}"]
    x, y, row = 0.0, 10.0, 0
    for k in range(n):
        step = 0.85 if k % 2 == 0 else 0.65  # slot, then bridge with S0
        x += step
        if x > 400:
            x, row = 0.0, row + 1
            y = 10.0 + 5 * row
            out.append(f"G0 X0 Y{y:.3f} S0")
        out.append(f"G1 X{x:.3f} Y{y:.3f} S{800 if k % 2 == 0 else 0}")
    return out + ["M5"]


def engraving_job(n: int, feed: float, chord: float = 0.15) -> list[str]:
    """Engraved glyphs: curves in ``chord`` mm chords, the beam on (loops of 3 mm radius)."""
    out = ["G21 G90", "M4 S0", f"G1 F{feed:g}"]
    r = 3.0
    for k in range(n):
        a = k * chord / r
        cx = 10.0 + 8.0 * (k // int(2 * math.pi * r / chord))
        out.append(f"G1 X{cx + r * math.cos(a):.3f} Y{20.0 + r * math.sin(a):.3f} S300")
    return out + ["M5"]


def run(url: str, lines: list[str], send_response: bool) -> tuple[float, float, float]:
    program = read_program(lines)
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
    if send_response:  # one line, wait for its ok, the next
        for ln in program.commands:
            st.link.command(ln, wait=10)
        while st.link.query_status().state != "Idle":
            time.sleep(0.01)
    else:
        st.stream(program)
    wall = time.monotonic() - t0
    stop.set()
    th.join()
    machine = sim.machine_time
    port.close()
    busy = [f for f in fill if f > 0]
    return wall, machine, (sum(busy) / len(busy)) if busy else 0.0


def run_usb(lines: list[str], latency_ms: float) -> tuple[float, float, int, int]:
    """Wall and board motion time (s), dry buffers with the beam on, packets."""
    from drivers.device import job_needs
    from drivers.lihuiyu.emulator.backend import EmulatedBackend, EmulatorConfig
    from drivers.lihuiyu.emulator.board import BoardConfig
    from drivers.registry import open_device

    be = EmulatedBackend(EmulatorConfig(latency_ms=latency_ms), BoardConfig(time_scale=1.0))
    program = read_program(lines, 79, 512)
    needs = job_needs(program, load_machine("lihuiyu-m2nano"))
    res = open_device("usb://lihuiyu", needs, backend=be).run(lines, program=program)  # returns once the board has finished
    wall = res.seconds  # from the first packet (after encoding, as the serial figures are after reading)
    board = be.boards[0]
    return wall, board.machine_time, board.starved_lit, board.accepted


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--lines", type=int, default=1500, help="segments per job")
    ap.add_argument("--accel", type=float, default=1000.0, help="mm/s²")
    ap.add_argument("--latency-ms", type=float, default=4.0,
                    help="latency of every reply on the link (a USB-serial adapter: 1-16 ms)")
    ap.add_argument("--usb-latency-ms", type=float, default=1.0, help="round trip of a USB status read")
    args = ap.parse_args()
    jobs = {"perforation (1.5 mm dash period, 1500 mm/min)": perforation_job(args.lines, 1500.0),
            "engraving (0.15 mm chords, 3000 mm/min)": engraving_job(2 * args.lines, 3000.0)}
    url = f"sim://?baud=115200&accel={args.accel}&latency_ms={args.latency_ms}&status_mask=3&max_feed=6000"
    print(f"115200 baud, {args.accel:g} mm/s², {args.latency_ms:g} ms link latency")
    for title, lines in jobs.items():
        pure = motion_time(moves(lines), args.accel, 6000.0)
        print(f"{title}: {len(lines)} lines, pure motion time {pure:.1f} s")
        for name, sr in (("character counting", False), ("send-response", True)):
            wall, machine, fill = run(url, lines, sr)
            print(f"  {name:<19} wall {wall:6.1f} s   motion-bound speed {pure / wall:5.3f}   "
                  f"mean planner fill {fill:4.1f} of 15")
        wall, board, dry, packets = run_usb(lines, args.usb_latency_ms)
        print(f"  {'USB, M2-Nano':<19} wall {wall:6.1f} s   motion-bound speed {board / wall:5.3f}   "
              f"{packets} packets, buffer dry with the beam on {dry} times ({args.usb_latency_ms:g} ms round trip)")


if __name__ == "__main__":
    main()
