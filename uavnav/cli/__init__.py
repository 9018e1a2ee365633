"""The ``uavnav`` command line.

Each area registers its own subcommands from its module in this package (``register(subparsers)``), so
the parts of the stack do not edit one file. A command is a function ``(args) -> int`` (the exit code).
Exit codes: 0 ok, 1 failure, 2 bad input. Errors from the uavnav tree are printed as one line, never as a
traceback (``-v`` shows it).
"""

from __future__ import annotations

import argparse
import importlib
import os
import sys
from collections.abc import Sequence

from uavnav import __version__
from uavnav.cli.json_out import print_json_error

# Every command, in the order of `uavnav --help`: (name, module that registers it, its one-line help).
# Only the module of the command being run is imported (the others pull in numpy, scipy, pymavlink...),
# so `uavnav --version` / `--help` start in a fraction of the time; the other commands are listed with
# this help line. tests/test_packaging.py checks the table against what each module registers.
COMMANDS = (
    ("show", "uavnav.cli.world_cmds", "draw a scenario's world in 3D (PNG) and summarise it"),
    ("plan", "uavnav.cli.plan_cmds", "plan a path on a scenario's world and smooth it"),
    ("bench", "uavnav.cli.plan_cmds", "run the paper's planner experiments (tables, CSV)"),
    ("upload", "uavnav.cli.mission_cmds", "upload a .plan or .waypoints mission to a vehicle and verify it"),
    ("download", "uavnav.cli.mission_cmds", "download the vehicle's mission into a .plan or .waypoints file"),
    ("clear", "uavnav.cli.mission_cmds", "clear the vehicle's mission (or fence / rally points)"),
    ("fly", "uavnav.cli.fly_cmds", "fly a mission: upload FILE (optional), arm, AUTO, follow it to the end"),
    ("run", "uavnav.cli.run_cmds", "fly the search-and-capture loop on a scenario"),
    ("demo", "uavnav.cli.run_cmds", "search and capture three targets on the bundled SITL mock"),
)
COMMAND_MODULES = tuple(dict.fromkeys(module for _, module, _ in COMMANDS))

EXIT_OK, EXIT_FAILURE, EXIT_BAD_INPUT = 0, 1, 2


class _Parser(argparse.ArgumentParser):
    def error(self, message: str) -> None:  # argparse's own usage errors are bad input too: exit 2
        self.print_usage(sys.stderr)
        if "--json" in _ARGV:
            print_json_error(self.prog.removeprefix("uavnav ").split(" ")[0], f"{self.prog}: {message}",
                             "UsageError", EXIT_BAD_INPUT)
        self.exit(EXIT_BAD_INPUT, f"{self.prog}: error: {message}\n")


_ARGV: list[str] = []   # what main() parses (also when called with a list, as the tests do)


def _command_in(argv: Sequence[str]) -> str | None:
    """The command named in ``argv`` (the first argument that is not an option: the global options
    take no values)."""
    for arg in argv:
        if arg == "--":
            return None
        if not arg.startswith("-"):
            return arg
    return None


def build_parser(argv: Sequence[str] | None = None) -> argparse.ArgumentParser:
    """The parser, with the named command's module registered in full (all modules if ``argv`` is None)
    and every other command as a placeholder carrying its help line."""
    parser = _Parser(prog="uavnav",
                     description="Plan, upload and fly UAV missions; search for and capture targets.")
    parser.add_argument("--version", action="version", version=f"uavnav {__version__}")
    parser.add_argument("-v", "--verbose", action="count", default=0, help="more log output (-vv: debug)")
    parser.add_argument("-q", "--quiet", action="store_true", help="only errors")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", parser_class=_Parser)
    wanted = _command_in(argv) if argv is not None else None
    modules = {m for name, m, _ in COMMANDS if argv is None or name == wanted}
    for module in COMMAND_MODULES:
        if module in modules:
            importlib.import_module(module).register(sub)
        else:
            for name, _, help_text in (c for c in COMMANDS if c[1] == module):
                sub.add_parser(name, help=help_text, add_help=False)
    for name in (c for c, m, _ in COMMANDS if m in modules):
        # `uavnav plan map5 -q` as well as `uavnav -q plan map5`; unset unless given after the command
        p = sub.choices[name]
        p.add_argument("-v", "--verbose", action="count", default=argparse.SUPPRESS, help=argparse.SUPPRESS)
        p.add_argument("-q", "--quiet", action="store_true", default=argparse.SUPPRESS,
                       help=argparse.SUPPRESS)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else list(argv)
    _ARGV[:] = argv
    parser = build_parser(argv)
    args = parser.parse_args(argv)
    import logging  # not before: `--version` / `--help` end inside parse_args, and logging is ~30 modules

    from uavnav.errors import UavnavError

    levels = (logging.WARNING, logging.INFO, logging.DEBUG)
    level = logging.ERROR if args.quiet else levels[min(args.verbose, 2)]
    from uavnav.cli.logs import StderrNow

    handler = StderrNow()
    handler.setFormatter(logging.Formatter("%(levelname)s %(name)s: %(message)s"))
    logging.basicConfig(level=level, handlers=[handler])
    if not getattr(args, "func", None):
        parser.print_help()
        return EXIT_BAD_INPUT
    # --json: one JSON document on stdout whatever happens; the commands print their own on success
    as_json = bool(getattr(args, "json", False))
    try:
        return int(args.func(args))
    except UavnavError as exc:
        if args.verbose >= 2:
            logging.exception("uavnav error")
        print(f"uavnav {args.command}: error: {exc}", file=sys.stderr)
        if as_json:
            print_json_error(args.command, str(exc), type(exc).__name__, exc.exit_code)
        return exc.exit_code
    except KeyboardInterrupt:
        print(f"uavnav {args.command}: interrupted", file=sys.stderr)
        if as_json:
            print_json_error(args.command, "interrupted", "KeyboardInterrupt", 130)
        return 130
    except BrokenPipeError:
        # `uavnav show --json | head`: the reader left; not our failure, and no traceback at exit.
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return EXIT_OK
    except OSError as exc:
        if exc.filename is None:
            raise
        # a path the user gave that cannot be made or written (--out-dir /proc/x, a read-only --out)
        if args.verbose >= 2:
            logging.exception("uavnav error")
        text = f"{exc.filename}: {exc.strerror or exc} (expected a path this user can write)"
        print(f"uavnav {args.command}: error: {text}", file=sys.stderr)
        if as_json:
            print_json_error(args.command, text, type(exc).__name__, EXIT_BAD_INPUT)
        return EXIT_BAD_INPUT
