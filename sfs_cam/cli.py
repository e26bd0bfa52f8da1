"""``sfs-cam`` entry point. Each subcommand lives in its own module and registers itself."""

from __future__ import annotations

import argparse
import difflib
import re
import sys
from typing import NoReturn, Sequence

from sfs import __version__
from sfs_base.errors import SfsCamError

from . import (
    cmd_coupon,
    cmd_design,
    cmd_machine,
    cmd_nest,
    cmd_queue,
    cmd_run,
    cmd_send,
    cmd_serve,
    cmd_sim,
    cmd_unfold,
)

COMMANDS = (cmd_run, cmd_design, cmd_unfold, cmd_nest, cmd_send, cmd_machine, cmd_queue, cmd_serve, cmd_sim, cmd_coupon)


class OneLineParser(argparse.ArgumentParser):
    """Usage errors as one line — the usage of a command with forty options buries the
    reason — with the nearest command or option when the word looks like a typo."""

    def error(self, message: str) -> NoReturn:
        self.exit(2, f"{self.prog}: error: {message}{_did_you_mean(self, message)} (see {self.prog} --help)\n")


def _did_you_mean(parser: argparse.ArgumentParser, message: str) -> str:
    """"; did you mean ...?" for an unknown command or option close to a known one."""
    m = re.search(r"invalid choice: '([^']*)' \(choose from (.*)\)", message)
    if m:
        word, known = m.group(1), re.findall(r"'([^']*)'", m.group(2))
    else:
        m = re.search(r"unrecognized arguments: (\S+)", message)
        if not m:
            return ""
        word, known = m.group(1).split("=")[0], list(parser._option_string_actions)
    close = difflib.get_close_matches(word, known, n=1, cutoff=0.6)
    return f"; did you mean {close[0]}?" if close else ""


def build_parser() -> argparse.ArgumentParser:
    parser = OneLineParser(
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
    args, extra = parser.parse_known_args(argv)
    if extra:  # reported by the command's own parser, which knows the options it has
        commands = next(a for a in parser._actions if isinstance(a, argparse._SubParsersAction)).choices
        commands[args.command].error(f"unrecognized arguments: {' '.join(extra)}")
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
