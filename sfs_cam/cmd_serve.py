"""``sfs-cam serve``: the shop console, a web page and JSON API over the queue and the lasers."""

from __future__ import annotations

import argparse
import logging
import secrets
import threading
from types import FrameType

from sfs_base.errors import InputError


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("serve", help="the shop console in the browser: lasers, queue, STOP",
                       description="One process that owns the queue workers (one per laser) and serves a page and a "
                                   "small JSON API on 127.0.0.1. It always has a token (--token, or a new one each "
                                   "start), printed in the address to open: only that page, and scripts sending the "
                                   "token in the X-SFS-Token header, can use it; other web pages, origins and host "
                                   "names are refused.")
    p.add_argument("--host", default="127.0.0.1", help="interface to listen on (default 127.0.0.1)")
    p.add_argument("--port", type=int, default=8765, help="TCP port (default 8765)")
    p.add_argument("--machine", action="append", default=[], metavar="NAME=URL",
                   help="a laser and its port (sim:// for a simulated one); repeat for each laser")
    p.add_argument("--profile", action="append", default=[], metavar="NAME=PROFILE",
                   help="the machine profile of laser NAME (default: the one the default material is cut on, "
                        "grblhal-fibre, as 'sfs-cam run' makes its jobs for; lihuiyu-m2nano for usb://)")
    p.add_argument("--token", help="the token (default: a new random one at every start)")
    p.add_argument("--allow-host", action="append", default=[], metavar="NAME",
                   help="another host name the page is opened by (the shop PC's name on the network); repeat")
    p.add_argument("--db", help="queue database (default: the queue's, as 'sfs-cam queue')")
    p.add_argument("--log", metavar="FILE", help="the shop's log (default: sfs-cam.log next to the database; "
                   "rolls over at 1 MB, five kept)")
    p.set_defaults(run=run_serve)


def _pairs(items: list[str], what: str) -> dict[str, str]:
    out = {}
    for item in items:
        name, eq, value = item.partition("=")
        if not eq or not name or not value:
            raise InputError(f"{what} {item!r}: expected NAME=VALUE")
        if name in out:
            raise InputError(f"{what} {name!r} given twice")
        out[name] = value
    return out


def run_serve(args: argparse.Namespace) -> int:
    from pathlib import Path

    import uvicorn

    from drivers.registry import url_family
    from drivers.shop.queue import default_db

    from .console_app import console_app
    from .console_guard import allowed_hosts
    from .lasers import Laser
    from .logfile import shop_log

    machines = _pairs(args.machine, "--machine")
    if not machines:
        raise InputError("no lasers: give at least one --machine NAME=URL (e.g. --machine a=sim://)")
    profiles = _pairs(args.profile, "--profile")
    unknown = set(profiles) - set(machines)
    if unknown:
        raise InputError(f"--profile for {sorted(unknown)[0]!r}, which no --machine names")
    from profiles import load_material

    default = load_material("stainless-0.5").machine  # what 'sfs-cam run' and 'nest' make jobs for by default
    for name, url in machines.items():  # a USB laser is the M2-Nano unless told otherwise
        profiles.setdefault(name, url_family(url).default_machine or default)
    token = args.token or secrets.token_urlsafe(18)
    if not token.isascii() or not token.isprintable() or " " in token:
        raise InputError("--token: use printable ASCII without spaces (it travels in a header)")
    hosts = allowed_hosts(args.host, tuple(args.allow_host))
    db = Path(args.db) if args.db else default_db()
    log_path = Path(args.log) if args.log else db.parent / "sfs-cam.log"
    shop_log(log_path)
    refusals = logging.getLogger("sfs_cam.console")
    lasers = {}
    try:
        for name, url in machines.items():
            lasers[name] = Laser(name, url, db, profiles[name])
        closing = threading.Event()
        app = console_app(lasers, db, token, hosts, closing=closing,
                          on_refused=lambda path, why: refusals.warning("refused %s: %s", path, why))
        shown = args.host if args.host not in ("0.0.0.0", "::") else "127.0.0.1"
        where = f"http://{shown}:{args.port}/?token={token}"
        print(f"sfs-cam console on {where} ({len(lasers)} laser(s): "
              + ", ".join(f"{n}={u}" for n, u in machines.items()) + f"); log {log_path}; Ctrl-C stops it", flush=True)
        refusals.info("console on %s:%s for %s", args.host, args.port, ", ".join(machines))

        class Server(uvicorn.Server):
            def handle_exit(self, sig: int, frame: FrameType | None) -> None:
                closing.set()  # open event streams end: the server stops at once
                super().handle_exit(sig, frame)

        Server(uvicorn.Config(app, host=args.host, port=args.port, log_level="warning",
                              timeout_graceful_shutdown=3)).run()
    finally:
        for lz in lasers.values():
            lz.close()
    return 0
