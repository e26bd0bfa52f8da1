"""``sfs-cam sim`` (the simulated laser on a pseudo-terminal) and ``sfs-cam ports``."""

from __future__ import annotations

import argparse
import time

from sfs_base.errors import InputError


def register(sub: argparse._SubParsersAction) -> None:
    s = sub.add_parser("sim", help="run a simulated GRBL laser on a pseudo-terminal",
                       description="Start the simulated controller on a pseudo-terminal and print its device path, "
                                   "so any sender can connect to it. Ctrl-C stops it.")
    s.add_argument("--time-scale", type=float, default=1.0, help="motion time factor (0.01: a hundred times faster)")
    s.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                   help="any simulator option (rx_size, planner, error_line, alarm_after, door_after, latency_ms, ...)")
    s.set_defaults(run=run_sim)

    o = sub.add_parser("ports", help="list serial ports and USB lasers (Lihuiyu M2-Nano) found")
    o.set_defaults(run=run_ports)


def run_sim(args: argparse.Namespace) -> int:
    from drivers.grbl.sim.config import config_from_url
    from drivers.grbl.sim.pty import PtySim

    query = "&".join([f"time_scale={args.time_scale}"] + args.set)
    try:
        cfg = config_from_url(f"sim://?{query}")
    except ValueError as exc:
        raise InputError(str(exc)) from None
    import signal

    def stop(*_: object) -> None:
        raise KeyboardInterrupt

    signal.signal(signal.SIGTERM, stop)  # a service manager's stop ends it as cleanly as Ctrl-C
    sim = PtySim(cfg)
    print(f"simulated GRBL laser on {sim.device} (time scale {cfg.time_scale:g}); Ctrl-C to stop", flush=True)
    try:
        while True:
            time.sleep(0.5)
    except KeyboardInterrupt:
        pass
    finally:
        segs = len(sim.sim.laser)
        sim.close()
        print(f"stopped: {sim.sim.lines_received} lines received, {sim.sim.dropped} bytes dropped, "
              f"{segs} laser segments cut")
    return 0


def run_ports(args: argparse.Namespace) -> int:
    from drivers.grbl.connection import list_serial_ports
    from drivers.lihuiyu.usb import list_usb_lasers
    from sfs_base.errors import ConnectionFailed

    ports = list_serial_ports()
    if not ports:
        print("no serial ports found (the simulator is always there: --port sim://)")
    if ports:
        print(f"{'serial port':<20} {'usb id':<10} description")
    for p in ports:
        ids = f"{p['vid']}:{p['pid']}" if p["vid"] else "-"
        print(f"{p['device']:<20} {ids:<10} {p['description']}")
    try:
        lasers = list_usb_lasers()
    except ConnectionFailed as exc:
        print(f"USB lasers cannot be listed: {exc}")
        return 0
    if not lasers:
        print("no USB lasers (Lihuiyu M2-Nano, 1a86:5512) found")
    if lasers:
        print(f"{'usb laser (--port)':<28} {'usb id':<10} description")
    for u in lasers:
        print(f"{u['url']:<28} 1a86:5512  Lihuiyu M2-Nano (CH341), bus {u['bus']} address {u['address']}"
              + (f", serial {u['serial']}" if u["serial"] else ""))
    return 0
