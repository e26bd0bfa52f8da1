"""``sfs-cam send``, ``sfs-cam sim``, ``sfs-cam ports`` and ``sfs-cam queue``."""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

from sfs.errors import InputError


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("send", help="stream a G-code job to a laser over a serial link",
                       description="Stream a job to a GRBL-family controller with character counting. The port is "
                                   "a URL: /dev/ttyUSB0, COM3, socket://host:port, rfc2217://host:port, loop:// or "
                                   "sim:// (the built-in simulated laser, e.g. sim://?time_scale=0.01).")
    p.add_argument("job", metavar="JOB.gcode")
    p.add_argument("--port", required=True, metavar="URL", help="serial port or URL")
    p.add_argument("--baud", type=int, default=115200, help="baud rate (default 115200)")
    p.add_argument("--machine", help="machine profile, for the bed check and the time estimate")
    p.add_argument("--check", action="store_true", help="dry run in GRBL check mode ($C): parse, do not move")
    p.add_argument("--frame", action="store_true", help="trace the job's bounding box with the laser off first")
    p.add_argument("--yes", action="store_true", help="do not ask for confirmation")
    p.add_argument("--resume-line", type=int, default=0, metavar="N",
                   help="start from command N of the job (comments not counted), as printed by a run that stopped; the modal state is re-sent first")
    p.set_defaults(run=run_send)

    s = sub.add_parser("sim", help="run a simulated GRBL laser on a pseudo-terminal",
                       description="Start the simulated controller on a pseudo-terminal and print its device path, "
                                   "so any sender can connect to it. Ctrl-C stops it.")
    s.add_argument("--time-scale", type=float, default=1.0, help="motion time factor (0.01: a hundred times faster)")
    s.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                   help="any simulator option (rx_size, planner, error_line, alarm_after, door_after, latency_ms, ...)")
    s.set_defaults(run=run_sim)

    o = sub.add_parser("ports", help="list serial ports with their USB vendor/product ids")
    o.set_defaults(run=run_ports)

    q = sub.add_parser("queue", help="the job queue on the shop PC",
                       description="Jobs are kept (with a copy of their G-code) in a SQLite database in the user data "
                                   "folder ($SFS_CAM_DATA overrides). One worker per port.")
    q.add_argument("action", choices=("add", "list", "show", "run", "pause", "resume", "cancel", "retry"))
    q.add_argument("target", nargs="?", help="a .gcode file (add) or a job id")
    q.add_argument("--port", metavar="URL", help="port of the job (add) or of the worker (run)")
    q.add_argument("--machine", default="", help="machine profile name (add)")
    q.add_argument("--profile", default="", help="material profile name (add)")
    q.add_argument("--once", action="store_true", help="run: stop after one job")
    q.add_argument("--db", metavar="FILE", help="queue database (default: the user data folder)")
    q.set_defaults(run=run_queue_cmd)


def _bar(done: int, total: int, width: int = 30) -> str:
    f = done / total if total else 1.0
    return "[" + "#" * int(f * width) + "-" * (width - int(f * width)) + f"] {f:6.1%}"


def run_send(args: argparse.Namespace) -> int:
    from cam.gcode import motion_time, parse_gcode
    from drivers.grbl import prepare_lines
    from drivers.worker import run_gcode

    path = Path(args.job)
    if not path.is_file():
        raise InputError("no such file", source=str(path))
    text = path.read_text(encoding="ascii", errors="replace").splitlines()
    lines, _ = prepare_lines(text, source=str(path))  # refuse bad input before anything is opened
    moves = parse_gcode(lines)
    accel, rapid = 500.0, 6000.0
    if args.machine:
        from cam.profiles import load_machine

        m = load_machine(args.machine)
        accel, rapid = m.acceleration, m.rapid
        pts = [mv.end for mv in moves]
        if pts and (min(min(p) for p in pts) < 0 or max(p[0] for p in pts) > m.bed_width
                    or max(p[1] for p in pts) > m.bed_height):
            raise InputError(f"the job leaves the {m.bed_width:g} x {m.bed_height:g} mm bed of {m.name}",
                             source=str(path))
    est = motion_time(moves, accel, rapid)
    xs = [mv.end for mv in moves] or [(0.0, 0.0)]
    lo = (min(p[0] for p in xs), min(p[1] for p in xs))
    hi = (max(p[0] for p in xs), max(p[1] for p in xs))
    print(f"{path.name}: {len(lines)} lines, bounds X {lo[0]:.1f}..{hi[0]:.1f} Y {lo[1]:.1f}..{hi[1]:.1f} mm, "
          f"estimated {est / 60:.1f} min" + (" (check mode: nothing moves)" if args.check else ""))
    if not args.yes:
        if not sys.stdin.isatty():
            raise InputError("not a terminal: pass --yes to send without confirmation")
        if input(f"send to {args.port}? [y/N] ").strip().lower() not in ("y", "yes"):
            print("not sent")
            return 1
    if args.frame:
        frame = ["G21 G90", "M5", f"G0 X{lo[0]:.3f} Y{lo[1]:.3f}", f"G0 X{hi[0]:.3f} Y{lo[1]:.3f}",
                 f"G0 X{hi[0]:.3f} Y{hi[1]:.3f}", f"G0 X{lo[0]:.3f} Y{hi[1]:.3f}", f"G0 X{lo[0]:.3f} Y{lo[1]:.3f}"]
        run_gcode(args.port, frame, baud=args.baud, source="frame")
        print("framed the job's bounding box with the laser off")
    tty = sys.stderr.isatty()
    t0 = time.monotonic()
    last = [0.0]

    def progress(p) -> None:
        now = time.monotonic()
        if now - last[0] < 0.25 and p.acked < p.total:
            return
        last[0] = now
        el = now - t0
        left = el / p.acked * (p.total - p.acked) if p.acked else 0.0
        msg = f"{_bar(p.acked, p.total)} {p.acked}/{p.total} lines, {left:5.0f} s left, {p.state}"
        if tty:
            print("\r" + msg, end="", file=sys.stderr, flush=True)

    from drivers.grbl import StreamError, describe_stop

    try:
        res = run_gcode(args.port, text, check=args.check, start_line=args.resume_line, on_progress=progress,
                        baud=args.baud, source=str(path))
    except StreamError as exc:
        raise StreamError(describe_stop(exc), exc.progress, exc.kind) from None
    finally:
        if tty:
            print(file=sys.stderr)
    for w in res.connect.get("warnings", []):
        print(f"warning: {w}")
    print(f"done: {res.progress.acked} lines acknowledged in {res.seconds:.1f} s; controller {res.connect['welcome']}")
    return 0


def run_sim(args: argparse.Namespace) -> int:
    from drivers.protocol_sim import config_from_url
    from drivers.pty_sim import PtySim

    query = "&".join([f"time_scale={args.time_scale}"] + args.set)
    cfg = config_from_url(f"sim://?{query}")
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
    from drivers.connection import list_serial_ports

    ports = list_serial_ports()
    if not ports:
        print("no serial ports found (the simulator is always there: --port sim://)")
    for p in ports:
        ids = f"{p['vid']}:{p['pid']}" if p["vid"] else "-"
        print(f"{p['device']:<20} {ids:<10} {p['description']}")
    return 0


def run_queue_cmd(args: argparse.Namespace) -> int:
    from drivers.jobqueue import JobQueue
    from drivers.worker import run_queue

    q = JobQueue(args.db)
    try:
        if args.action == "add":
            if not args.target or not args.port:
                raise InputError("queue add needs a .gcode file and --port")
            path = Path(args.target)
            if not path.is_file():
                raise InputError("no such file", source=str(path))
            from drivers.grbl import prepare_lines

            text = path.read_text(encoding="ascii", errors="replace")
            lines, _ = prepare_lines(text.splitlines(), source=str(path))
            jid = q.add(text, path.name, args.port, args.machine, args.profile, lines=len(lines))
            print(f"job {jid} queued: {path.name} ({len(lines)} lines) for {args.port}")
        elif args.action == "list":
            for r in q.list():
                print(f"{r.id:>4} {r.state:<12} {r.acked:>6}/{r.lines:<6} {r.port:<24} {r.name}")
        elif args.action == "show":
            r = q.get(_job(args))
            for k, v in vars(r).items():
                print(f"{k:<15} {v}")
            for t, kind, detail in q.events(r.id):
                print(f"  {time.strftime('%Y-%m-%d %H:%M:%S', time.localtime(t))} {kind:<12} {detail}")
        elif args.action == "run":
            if not args.port:
                raise InputError("queue run needs --port")
            n = run_queue(q, args.port, once=args.once, on_event=print)
            print(f"{n} job(s) run on {args.port}")
        else:
            getattr(q, args.action)(_job(args))
            print(f"job {_job(args)}: {q.get(_job(args)).state}")
    finally:
        q.close()
    return 0


def _job(args: argparse.Namespace) -> int:
    try:
        return int(args.target)
    except (TypeError, ValueError):
        raise InputError(f"queue {args.action} needs a job id") from None
