"""The ``uavnav`` command line.

Each area registers its own subcommands from its module in this package (``register(subparsers)``), so
the parts of the stack do not edit one file. A command is a function ``(args) -> int`` (the exit code).
Exit codes: 0 ok, 1 failure, 2 bad input. Errors from the uavnav tree are printed as one line, never as a
traceback (``-v`` shows it).
"""

from __future__ import annotations

import argparse
import importlib
import logging
import os
import sys
from collections.abc import Sequence

from uavnav import __version__
from uavnav.errors import UavnavError

# Order is the order in `uavnav --help`.
COMMAND_MODULES = (
    "uavnav.cli.world_cmds",     # show
    "uavnav.cli.plan_cmds",      # plan, bench
    "uavnav.cli.mission_cmds",   # upload, download, clear
    "uavnav.cli.run_cmds",       # run, demo
)

EXIT_OK, EXIT_FAILURE, EXIT_BAD_INPUT = 0, 1, 2


class _Parser(argparse.ArgumentParser):
    def error(self, message: str) -> None:  # argparse's own usage errors are bad input too: exit 2
        self.print_usage(sys.stderr)
        self.exit(EXIT_BAD_INPUT, f"{self.prog}: error: {message}\n")


def build_parser() -> argparse.ArgumentParser:
    parser = _Parser(prog="uavnav",
                     description="Plan, upload and fly UAV missions; search for and capture targets.")
    parser.add_argument("--version", action="version", version=f"uavnav {__version__}")
    parser.add_argument("-v", "--verbose", action="count", default=0, help="more log output (-vv: debug)")
    parser.add_argument("-q", "--quiet", action="store_true", help="only errors")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", parser_class=_Parser)
    for name in COMMAND_MODULES:
        importlib.import_module(name).register(sub)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    levels = (logging.WARNING, logging.INFO, logging.DEBUG)
    level = logging.ERROR if args.quiet else levels[min(args.verbose, 2)]
    logging.basicConfig(level=level, format="%(levelname)s %(name)s: %(message)s")
    if not getattr(args, "func", None):
        parser.print_help()
        return EXIT_BAD_INPUT
    try:
        return int(args.func(args))
    except UavnavError as exc:
        if args.verbose >= 2:
            logging.exception("uavnav error")
        print(f"uavnav {args.command}: error: {exc}", file=sys.stderr)
        return exc.exit_code
    except KeyboardInterrupt:
        print(f"uavnav {args.command}: interrupted", file=sys.stderr)
        return 130
    except BrokenPipeError:
        # `uavnav show --json | head`: the reader left; not our failure, and no traceback at exit.
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return EXIT_OK
