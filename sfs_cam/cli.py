"""``sfs-cam`` entry point. Each subcommand lives in its own module and registers itself."""

from __future__ import annotations

import argparse
import sys
from typing import Sequence

from sfs import __version__
from sfs.errors import SfsCamError

from . import cmd_design, cmd_nest, cmd_queue, cmd_run, cmd_send, cmd_sim, cmd_unfold

COMMANDS = (cmd_run, cmd_design, cmd_unfold, cmd_nest, cmd_send, cmd_sim, cmd_queue)


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="sfs-cam",
        description="Design shellular funicular structures with 3D graphic statics and make them from flat sheet.",
    )
    parser.add_argument("--version", action="version", version=f"sfs-cam {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    sub.required = True
    for cmd in COMMANDS:
        cmd.register(sub)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    args.argv = list(sys.argv[1:] if argv is None else argv)  # the reports record the command line
    try:
        return int(args.run(args) or 0)
    except SfsCamError as exc:
        print(f"sfs-cam {args.command}: error: {exc}", file=sys.stderr)
        return 1
    except KeyboardInterrupt:
        print(f"sfs-cam {args.command}: interrupted", file=sys.stderr)
        return 130
    except BrokenPipeError:  # the reader went away (| head): what it read is all it wanted
        import os

        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())  # so the exit flush is quiet too
        return 0
