"""``sfs-cam send``: stream a G-code job to a laser, checked before anything moves."""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

from sfs_base.errors import InputError

from .argtypes import positive
from .jobfile import check_bed, cut_bounds, job_machine, needs_of, read_job


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("send", help="stream a G-code job to a laser (serial, or a K40's M2-Nano over USB)",
                       description="Stream a job to a GRBL-family controller with character counting. The port is "
                                   "a URL: /dev/ttyUSB0, COM3, socket://host:port, rfc2217://host:port, loop:// or "
                                   "sim:// (the built-in simulated laser, e.g. sim://?time_scale=0.01), or usb://lihuiyu[?index=N] for a "
                                   "K40 with a Lihuiyu M2-Nano board (the job's moves in the board's own commands). The job's "
                                   "machine comes from --machine or the job's sidecar JSON (written by 'sfs-cam "
                                   "nest'); the controller's settings are compared with it before anything moves.")
    p.add_argument("job", metavar="JOB.gcode")
    p.add_argument("--port", required=True, metavar="URL", help="serial port or URL")
    p.add_argument("--baud", type=int, default=None, help="baud rate (default: the machine profile's, else 115200)")
    p.add_argument("--machine", help="machine profile (default: the one the job's sidecar names)")
    p.add_argument("--check", action="store_true", help="dry run in GRBL check mode ($C): parse, do not move")
    p.add_argument("--frame", action="store_true",
                   help="first trace the box around the parts with the laser off, then ask before cutting")
    p.add_argument("--yes", action="store_true", help="do not ask for confirmation")
    p.add_argument("--resume-line", type=int, default=1, metavar="N",
                   help="start from line N of the job file (as printed by a run that stopped: the first line of the "
                        "contour in progress); the modal state and a travel there with the beam off are sent first")
    p.add_argument("--stall-timeout", type=positive, default=30.0, metavar="S",
                   help="stop the job when the machine has not moved for S seconds while lines wait (default 30)")
    p.set_defaults(run=run_send)


def _ask(question: str) -> bool:
    if not sys.stdin.isatty():
        raise InputError("not a terminal: pass --yes to send without confirmation")
    return input(f"{question} [y/N] ").strip().lower() in ("y", "yes")


def _bar(done: int, total: int, width: int = 30) -> str:
    f = done / total if total else 1.0
    return "[" + "#" * int(f * width) + "-" * (width - int(f * width)) + f"] {f:6.1%}"


def run_send(args: argparse.Namespace) -> int:
    from cam.gcode import motion_time
    from drivers.device import StreamOptions
    from drivers.grbl.streamer import describe_stop
    from drivers.registry import open_device, url_family
    from sfs_base.errors import StreamError

    path = Path(args.job)
    if args.check and not url_family(args.port).console:
        raise InputError("--check is GRBL's check mode ($C); the M2-Nano has none", source=str(path))
    if args.check and args.frame:
        raise InputError("--frame moves the machine and --check moves nothing: use one at a time", source=str(path))
    machine = job_machine(path, args.machine)
    lines, program = read_job(path, machine)
    ms = list(program.moves)
    box = cut_bounds(program)
    check_bed(program, machine, str(path))
    est = motion_time(ms, machine.acceleration if machine else 500.0, machine.rapid if machine else 6000.0)
    where = (f"parts X {box[0][0]:.1f}..{box[1][0]:.1f} Y {box[0][1]:.1f}..{box[1][1]:.1f} mm" if box
             else "no cuts")
    print(f"{path.name}: {len(program)} commands, {where}, estimated {est / 60:.1f} min"
          + (f" on {machine.name}" if machine else " (no machine profile: bed and controller settings unchecked)")
          + (" (check mode: nothing moves)" if args.check else ""))
    if not args.yes and not args.check and not _ask(f"send to {args.port}?"):  # check mode moves nothing
        print("not sent")
        return 1
    baud = args.baud or (machine.baud if machine else 115200)
    if args.frame and box is not None:
        (x0, y0), (x1, y1) = box
        frame = ["G21G90", "M5S0"] + [f"G0X{x:.3f}Y{y:.3f}" for x, y in ((x0, y0), (x1, y0), (x1, y1), (x0, y1),
                                                                       (x0, y0))]
        open_device(args.port, needs_of(program, machine), baud=baud).run(frame, StreamOptions(source="frame"))
        print(f"framed the parts with the laser off: X {x0:.1f}..{x1:.1f} Y {y0:.1f}..{y1:.1f} mm")
        if not args.yes and not _ask("cut the job now?"):
            print("not sent")
            return 1
    needs = needs_of(program, machine)
    if needs is None and url_family(args.port).default_machine:
        raise InputError(f"{args.port} is a USB laser: pass --machine (e.g. {url_family(args.port).default_machine})",
                         source=str(path))
    device = open_device(args.port, needs, baud=baud, line_length=machine.line_length if machine else 79,
                         rx_buffer=machine.rx_buffer if machine else 128)
    on_panel = None
    steps = device.panel_steps(program, lines, args.resume_line, str(path))
    if steps:
        from drivers.device import panel_text

        from .board import panel_asker

        print(f"set the laser's panel to {panel_text(steps)}" + (" (sfs-cam stops and asks at each change)"
                                                                if len(steps) > 1 else ""))
        on_panel = None if args.yes else panel_asker()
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
        if tty:
            print(f"\r{_bar(p.acked, p.total)} {p.acked}/{p.total} commands, {left:5.0f} s left, {p.state}",
                  end="", file=sys.stderr, flush=True)

    try:
        res = device.run(lines, StreamOptions(start_line=args.resume_line, check=args.check, source=str(path),
                                              stall=args.stall_timeout, on_progress=progress, on_panel=on_panel),
                         program=program)
    except StreamError as exc:
        raise StreamError(describe_stop(exc), exc.progress, exc.kind) from None
    finally:
        if tty:
            print(file=sys.stderr)
    for w in res.warnings:
        print(f"warning: {w}")
    at = res.progress.origin
    origin = f", work origin X{at[0]:.3f} Y{at[1]:.3f} machine mm" if at is not None and (at[0] or at[1]) else ""
    print(f"done: {res.progress.acked} commands acknowledged in {res.seconds:.1f} s{origin}; controller "
          f"{res.info.welcome}")
    return 0
