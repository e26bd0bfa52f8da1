"""``sfs-cam machine``: the operator's commands to a GRBL laser at the terminal.

status (every field of the report explained), home (``$H``), unlock (``$X``, only when
asked, naming the alarm it clears), jog (``$J=`` with a step and a feed; Ctrl-C cancels
it with the jog-cancel byte), origin (the work origin jobs are cut from, at the sheet's
corner: ``G10 L2``, kept by the controller), and an interactive console: one line at a time, each reply
shown, and the lines ``?``, ``!``, ``~`` and Ctrl-X as GRBL's real-time keys. Every motion
is checked as ``sfs-cam send`` checks a job (see :mod:`drivers.grbl.session`).
"""

from __future__ import annotations

import argparse
import sys

from .argtypes import positive

CONSOLE_HELP = ("one line at a time to the controller; '?' status, '!' feed hold, '~' resume, Ctrl-X (then Enter) "
                "or 'reset' soft reset once at rest; 'quit' or Ctrl-D leaves")


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("machine", help="the laser at the terminal: status, home, unlock, jog, console",
                       description="Commands to a GRBL laser for the operator. Motion is refused in Alarm, while the "
                                   "machine runs, off the machine profile's bed (with --machine) and, for a line that "
                                   "fires, with laser mode off.")
    p.add_argument("action", choices=("status", "home", "unlock", "jog", "origin", "console"))
    p.add_argument("--port", required=True, metavar="URL", help="serial port or URL (as for 'sfs-cam send')")
    p.add_argument("--baud", type=int, default=None, help="baud rate (default: the machine profile's, else 115200)")
    p.add_argument("--machine", help="machine profile: its bed bounds every motion")
    p.add_argument("--x", type=float, default=None, metavar="MM",
                   help="jog: step in X (mm, signed); origin: the origin's machine X (default: where the head is)")
    p.add_argument("--y", type=float, default=None, metavar="MM",
                   help="jog: step in Y (mm, signed); origin: the origin's machine Y (default: where the head is)")
    p.add_argument("--feed", type=positive, default=1000.0, metavar="MM/MIN", help="jog feed (default 1000)")
    p.add_argument("--yes", action="store_true", help="unlock or set the origin without asking")
    p.set_defaults(run=run_machine)


def run_machine(args: argparse.Namespace) -> int:
    from drivers.grbl.session import Bed, Machine, describe_report
    from drivers.registry import url_family
    from profiles import load_machine
    from sfs_base.errors import InputError

    if not url_family(args.port).console:
        raise InputError("the M2-Nano takes no console commands: 'sfs-cam machine' speaks GRBL (serial ports)")
    profile = load_machine(args.machine) if args.machine else None
    bed = Bed(profile.name, profile.bed_width, profile.bed_height) if profile else None
    baud = args.baud or (profile.baud if profile else 115200)
    with Machine(args.port, baud, bed) as m:
        if args.action == "status":
            st, raw = m.status()
            for k, v in describe_report(raw or f"<{st.state}>"):
                print(f"{k:<14} {v}")
            if m.link.alarms:
                from drivers.grbl.codes import alarm_text

                print(f"{'last alarm':<14} {alarm_text(m.link.alarms[-1])}")
        elif args.action == "home":
            st = m.home()
            print(f"homed: {st.state} at X{st.pos[0]:.3f} Y{st.pos[1]:.3f}")
        elif args.action == "unlock":
            st, _ = m.status()
            if st.state.startswith("Alarm") and not args.yes:
                if not sys.stdin.isatty():
                    raise InputError("not a terminal: pass --yes to unlock without confirmation")
                if input("unlock the alarm without homing ($X)? the position may be wrong [y/N] ").strip().lower() \
                        not in ("y", "yes"):
                    print("not unlocked")
                    return 1
            print(m.unlock())
        elif args.action == "origin":
            return _origin(m, args)
        elif args.action == "jog":
            if not (args.x or args.y):
                raise InputError("jog needs a step: --x MM and/or --y MM")
            m.jog(args.x or 0.0, args.y or 0.0, args.feed)
            try:
                st = m.wait_idle()
            except KeyboardInterrupt:
                m.jog_cancel()
                st = m.wait_idle(5.0)
                print(f"jog cancelled at X{st.pos[0]:.3f} Y{st.pos[1]:.3f}")
                return 1
            print(f"jogged to X{st.pos[0]:.3f} Y{st.pos[1]:.3f} ({st.state})")
        else:
            return _console(m)
    return 0


def _origin(m, args: argparse.Namespace) -> int:  # noqa: ANN001 - a drivers.grbl.session.Machine
    """Put the work origin at the head (or at --x/--y, machine mm), asking first."""
    from drivers.program_state import origin_text
    from sfs_base.errors import InputError

    here = m.parser_state(m.status()[0])
    x = here.pos[0] if args.x is None else args.x
    y = here.pos[1] if args.y is None else args.y
    ask = (f"put the work origin of G{54 + here.wcs} at X{x:.3f} Y{y:.3f} machine mm (now: {origin_text(here)}); "
           "every job is cut from there")
    if not args.yes:
        if not sys.stdin.isatty():
            raise InputError("not a terminal: pass --yes to set the origin without confirmation")
        if input(f"{ask}? [y/N] ").strip().lower() not in ("y", "yes"):
            print("origin not changed")
            return 1
    print(f"{origin_text(m.set_origin(x, y))}")
    return 0


def _console(m) -> int:  # noqa: ANN001 - a drivers.grbl.session.Machine
    from drivers.grbl.session import NeedsConfirmation
    from sfs_base.errors import ControllerError

    print(f"{m.info.welcome or 'GRBL'} on {m.url}: {CONSOLE_HELP}", flush=True)
    while True:
        try:
            line = input("> ")
        except EOFError:
            print()
            return 0
        key = line.strip()
        if key in ("quit", "exit"):
            return 0
        try:
            if key in ("?", "!", "~", "\x18", "reset", "^X"):
                print(m.realtime("\x18" if key in ("reset", "^X") else key), flush=True)
                continue
            try:
                replies = m.console_line(line)
            except NeedsConfirmation as exc:  # what moves, fires, unlocks or changes settings: asked first
                answer = input(f"{str(exc).removesuffix(': it needs confirmation')}. Send it? [y/N] ")
                if answer.strip().lower() not in ("y", "yes"):
                    print("not sent", flush=True)
                    continue
                replies = m.console_line(line, confirmed=True)
            for reply in replies:
                print(reply, flush=True)
        except ControllerError as exc:
            print(f"refused: {exc}", flush=True)
