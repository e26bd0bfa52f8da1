"""``sfs-cam queue``: the job queue on the shop PC."""

from __future__ import annotations

import argparse
import time
from pathlib import Path
from typing import TYPE_CHECKING

from sfs_base.errors import InputError

from .jobfile import check_bed, job_machine, needs_of, read_job

if TYPE_CHECKING:
    from drivers.device import JobNeeds
    from drivers.gcode_lines import Program
    from drivers.shop.queue import JobQueue, JobRecord


def register(sub: argparse._SubParsersAction) -> None:
    q = sub.add_parser("queue", help="the job queue on the shop PC",
                       description="Jobs are kept (with a copy of their G-code) in a SQLite database in the user data "
                                   "folder ($SFS_CAM_DATA overrides). One worker per port.")
    q.add_argument("action", choices=("add", "list", "show", "run", "pause", "resume", "cancel", "retry", "up", "down"))
    q.add_argument("target", nargs="?", help="a .gcode file (add) or a job id")
    q.add_argument("--port", metavar="URL", help="port of the job (add) or of the worker (run)")
    q.add_argument("--machine", default="", help="machine profile name (add)")
    q.add_argument("--profile", default="", help="material profile name (add)")
    q.add_argument("--once", action="store_true", help="run: stop after one job")
    q.add_argument("--db", metavar="FILE", help="queue database (default: the user data folder)")
    q.add_argument("--log", metavar="FILE", help="run: the shop's log (default: sfs-cam.log next to the database)")
    q.set_defaults(run=run_queue_cmd)


def run_queue_cmd(args: argparse.Namespace) -> int:
    from drivers.shop.queue import JobQueue
    from drivers.shop.worker import run_queue

    q = JobQueue(args.db)
    try:
        if args.action == "add":
            if not args.target or not args.port:
                raise InputError("queue add needs a .gcode file and --port")
            path = Path(args.target)
            machine = job_machine(path, args.machine or None)
            lines, program = read_job(path, machine)
            check_bed(program, machine, str(path))
            jid = q.add("\n".join(lines) + "\n", path.name, args.port, machine.name if machine else "",
                        args.profile, lines=len(program))
            print(f"job {jid} queued: {path.name} ({len(program)} commands) for {args.port}"
                  + (f" on {machine.name}" if machine else " (no machine profile: controller settings unchecked)"))
            if "://" not in args.port and not Path(args.port).exists():  # a laser plugged in later is fine
                print(f"  note: {args.port} is not there now; the job waits until 'sfs-cam queue run --port "
                      f"{args.port}' finds it")
        elif args.action == "list":
            _recover(q)
            rows = q.list()
            if rows:
                print(f"{'job':>4} {'state':<12} {'commands done':>13} {'port':<24} file")
            else:
                print("the queue is empty")
            for r in rows:
                done = f"{r.acked}/{r.lines}"
                print(f"{r.id:>4} {r.state:<12} {done:>13} {r.port:<24} {r.name}")
        elif args.action == "show":
            _recover(q)
            r = q.get(_job(args))
            for k, v in vars(r).items():
                if k in ("created", "updated"):  # Unix seconds in the database
                    v = time.strftime("%Y-%m-%d %H:%M:%S", time.localtime(v))
                print(f"{k:<15} {v}")
            for t, kind, detail in q.events(r.id):
                print(f"  {time.strftime('%Y-%m-%d %H:%M:%S', time.localtime(t))} {kind:<12} {detail}")
        elif args.action == "run":
            if not args.port:
                raise InputError("queue run needs --port")
            from drivers.shop.queue import default_db

            from .logfile import shop_log

            shop_log(Path(args.log) if args.log else Path(args.db or default_db()).parent / "sfs-cam.log")
            n = run_queue(q, args.port, once=args.once, on_event=print, read_job=_read_for)
            print(f"{n} job(s) run on {args.port}")
        else:
            _recover(q)
            getattr(q, args.action)(_job(args))
            print(f"job {_job(args)}: {q.get(_job(args)).state}")
    finally:
        q.close()
    return 0


def _recover(q: JobQueue) -> None:
    """A job left ``running`` by a worker that is gone is shown, and resumed, as interrupted."""
    for jid in q.recover():
        print(f"job {jid} was left running by a worker that stopped: marked interrupted")


def _read_for(rec: JobRecord, gcode_lines: list[str]) -> tuple[Program, JobNeeds | None]:
    """A queued job's program, read once for the machine profile it was queued for, and what
    it asks of the controller."""
    from drivers.gcode_lines import read_program
    from profiles import load_machine

    if not rec.machine:
        return read_program(gcode_lines, source=rec.name), None
    m = load_machine(rec.machine)
    program = read_program(gcode_lines, m.line_length, m.rx_buffer, rec.name)
    return program, needs_of(program, m)


def _job(args: argparse.Namespace) -> int:
    try:
        return int(args.target)
    except (TypeError, ValueError):
        raise InputError(f"queue {args.action} needs a job id") from None
