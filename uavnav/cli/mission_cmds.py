"""``uavnav upload`` / ``download`` / ``clear``: missions to and from a vehicle over MAVLink.

Exit codes: 0 only when the vehicle holds exactly the mission sent (verified by read-back, or on PX4 by
its plan id, unless ``--no-verify``), 1 on a rejection, timeout or read-back difference, 2 on a bad file
or bad arguments.
The message always names what failed (the vehicle's MAV_MISSION_RESULT and seq, the URL that timed out,
the first differences).
"""

from __future__ import annotations

import argparse
import contextlib
import json
import sys
import time
from collections.abc import Iterator
from pathlib import Path
from typing import Any

from uavnav.errors import ConfigError, UavnavError

BACKENDS = ("pymavlink", "mavsdk")
TYPE_CHOICES = ("mission", "fence", "rally", "all")


def _positive(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number of seconds, got {text!r}") from None
    if not value > 0:
        raise argparse.ArgumentTypeError(f"expected > 0 seconds, got {text}")
    return value


def _retries(text: str) -> int:
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a whole number, got {text!r}") from None
    if value < 0:
        raise argparse.ArgumentTypeError(f"expected >= 0, got {value}")
    return value


def _link_args(p: argparse.ArgumentParser, *, backend: bool = True) -> None:
    p.add_argument("--connect", required=True, metavar="URL",
                   help="where the vehicle is, in pymavlink or MAVSDK spelling: udpin:0.0.0.0:14540 = "
                        "udpin://0.0.0.0:14540 (PX4 SITL), tcp:127.0.0.1:5760 (ArduPilot SITL), "
                        "udpout:HOST:PORT, tcpin:HOST:PORT, /dev/ttyUSB0,57600 = serial:///dev/ttyUSB0:57600")
    p.add_argument("--baud", type=int, default=57600, help="serial baud rate (default 57600)")
    if backend:
        p.add_argument("--backend", choices=BACKENDS, default="pymavlink",
                       help="mission transfer implementation (default pymavlink; mavsdk = MAVSDK MissionRaw)")
    p.add_argument("--timeout", type=_positive, default=1.5, metavar="S",
                   help="wait for a first answer, in seconds (MAVLink default 1.5); per-item waits scale "
                        "with it (0.25 s at the default): raise both for slow radios")
    p.add_argument("--retries", type=_retries, default=5, metavar="N", help="resends before giving up (5)")
    p.add_argument("--connect-timeout", type=_positive, default=10.0, metavar="S",
                   help="wait this long for the vehicle's HEARTBEAT (default 10)")
    p.add_argument("--signing-key", metavar="KEY", help="MAVLink 2 signing: 64 hex digits or a passphrase")
    p.add_argument("--json", action="store_true", help="print the result as one JSON object on stdout")


def home_distance_arg(p: argparse.ArgumentParser, verb: str) -> None:
    """``--max-home-distance-m``, shared by fly, run and upload."""
    from uavnav.mission.home_check import DEFAULT_MAX_HOME_DISTANCE_M, OPTION

    p.add_argument(OPTION, type=_positive, default=DEFAULT_MAX_HOME_DISTANCE_M, metavar="M",
                   help=f"{verb} a mission whose first position is farther than M metres from the "
                        f"vehicle's home (default {DEFAULT_MAX_HOME_DISTANCE_M:g}; inf: no check)")


def register(sub: argparse._SubParsersAction) -> None:
    """Add this area's subcommands to the ``uavnav`` parser."""
    p = sub.add_parser("upload", help="upload a .plan or .waypoints mission to a vehicle and verify it",
                       description="Upload FILE (QGroundControl .plan, or QGC WPL 110 .waypoints) to the "
                                   "vehicle at --connect, then read it back and compare. Exit 0 only when "
                                   "the vehicle holds exactly the mission sent.")
    p.add_argument("file", metavar="FILE", help=".plan or .waypoints / .txt mission file")
    _link_args(p)
    p.add_argument("--mission-type", choices=TYPE_CHOICES, default="all",
                   help="which lists of FILE to upload (default all it has: mission, and fence / rally)")
    p.add_argument("--no-verify", action="store_true", help="skip the read-back comparison")
    p.add_argument("--read-back", action="store_true",
                   help="always verify by reading the mission back, also on a PX4 whose plan id "
                        "(a CRC-32 of the items it received) already proves the upload")
    p.add_argument("--allow-implausible", action="store_true",
                   help="accept altitudes, hold times, radii and speeds beyond the plausibility limits "
                        "(docs/limits.md); wire types and MAVLink meaning are always checked")
    p.add_argument("--wait-ready", type=_positive, nargs="?", const=30.0, default=0.0, metavar="S",
                   help="if the vehicle has no home yet, keep trying for S seconds (default 30)")
    p.add_argument("--skip-unchanged", action="store_true",
                   help="skip a list the vehicle's plan id shows it already holds (same process only)")
    home_distance_arg(p, "warn about")
    p.set_defaults(func=cmd_upload)

    p = sub.add_parser("download", help="download the vehicle's mission into a .plan or .waypoints file",
                       description="Read the mission (and fence and rally points) from the vehicle at "
                                   "--connect and write them to --out (format from its suffix).")
    _link_args(p)
    p.add_argument("--out", required=True, metavar="FILE",
                   help=".plan or .waypoints file to write; - = stdout: a table on a terminal (like "
                        "MAVProxy's wp list), QGC WPL 110 text when piped")
    p.add_argument("--mission-type", choices=TYPE_CHOICES, default="all",
                   help="which lists to download (default all; .waypoints holds the mission only)")
    p.set_defaults(func=cmd_download)

    p = sub.add_parser("clear", help="clear the vehicle's mission (or fence / rally points)",
                       description="MISSION_CLEAR_ALL on the vehicle at --connect, then check it is empty.")
    _link_args(p)
    p.add_argument("--mission-type", choices=TYPE_CHOICES, default="mission",
                   help="what to clear (default mission; all = mission, fence and rally)")
    p.add_argument("--no-verify", action="store_true", help="do not read back to check it is empty")
    p.set_defaults(func=cmd_clear)


# ------------------------------------------------------------------------------------------ helpers
def _types(choice: str) -> list[int]:
    from uavnav.link.wire import MISSION_TYPES

    return [0, 1, 2] if choice == "all" else [MISSION_TYPES[choice]]


def _config(args: argparse.Namespace) -> Any:
    from uavnav.link.machine import TransferConfig

    factor = args.timeout / 1.5
    return TransferConfig(timeout_s=args.timeout, item_timeout_s=0.25 * factor, retries=args.retries,
                          command_timeout_s=args.timeout)


@contextlib.contextmanager
def _progress(args: argparse.Namespace) -> Iterator[Any]:
    """A rich progress bar on stderr (none with --json, -q or when stderr is not a terminal)."""
    if args.json or getattr(args, "quiet", False) or not sys.stderr.isatty():
        yield None
        return
    from rich.console import Console
    from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn

    tasks: dict[str, Any] = {}
    columns = (TextColumn("{task.description:<16}"), BarColumn(), MofNCompleteColumn(), TimeElapsedColumn())
    with Progress(*columns, console=Console(stderr=True), transient=False) as bar:
        def update(phase: str, done: int, total: int) -> None:
            if phase not in tasks:
                tasks[phase] = bar.add_task(phase, total=max(total, 1))
            bar.update(tasks[phase], completed=done if total else 1, total=max(total, 1),
                       description=phase if total else f"{phase} (none)")
        yield update


@contextlib.contextmanager
def _open(args: argparse.Namespace) -> Iterator[Any]:
    """A Vehicle (pymavlink) or MavsdkMissions for --connect; closed afterwards."""
    if getattr(args, "backend", "pymavlink") == "mavsdk":
        if args.signing_key:
            raise ConfigError("MAVSDK's MissionRaw backend here does not do MAVLink signing",
                              field="--signing-key", expected="--backend pymavlink for a signed link")
        from uavnav.link.mavsdk_backend import MavsdkMissions

        target = MavsdkMissions.connect(args.connect, timeout_s=args.connect_timeout)
    else:
        from uavnav.link.vehicle import Vehicle

        target = Vehicle.connect(args.connect, timeout_s=args.connect_timeout, signing_key=args.signing_key,
                                 baud=args.baud, config=_config(args), request_capabilities=False)
    try:
        yield target
    finally:
        target.close()


def _emit(args: argparse.Namespace, payload: dict[str, Any], text: str) -> None:
    if args.json:
        print(json.dumps(payload, sort_keys=True))
    elif not getattr(args, "quiet", False):
        print(text)


def _failure(args: argparse.Namespace, exc: UavnavError) -> int:
    """With --json, errors are JSON on stdout too (and the exit code still says what kind)."""
    if not args.json:
        raise exc
    from uavnav.cli.json_out import print_json_error

    extra = {name: getattr(exc, name) for name in ("result", "seq") if hasattr(exc, name)}
    print_json_error(args.command, str(exc), type(exc).__name__, exc.exit_code, **extra)
    return exc.exit_code


# ------------------------------------------------------------------------------------------ commands
def cmd_upload(args: argparse.Namespace) -> int:
    from uavnav.link.wire import MISSION_TYPE_NAMES
    from uavnav.mission import load_mission

    try:
        path = Path(args.file)
        if not path.is_file():
            raise ConfigError("no such file", source=args.file, expected="a .plan or .waypoints file")
        mission = load_mission(path, allow_implausible=args.allow_implausible)
        wanted = _types(args.mission_type)
        if args.mission_type not in ("all", "mission") and not mission.items_of(wanted[0]):
            raise ConfigError(f"the file has no {args.mission_type} items", source=args.file,
                              field="--mission-type", expected="--mission-type mission or all, or a .plan "
                              f"file with a {'geoFence' if wanted[0] == 1 else 'rallyPoints'} section")
        types = [t for t in wanted if t == 0 or mission.items_of(t)]
        t0 = time.monotonic()
        with _open(args) as target, _progress(args) as progress:
            kw: dict[str, Any] = {"verify": not args.no_verify, "progress": progress, "mission_types": types}
            if args.backend == "pymavlink":
                kw.update(wait_ready_s=args.wait_ready, skip_unchanged=args.skip_unchanged,
                          read_back=args.read_back)
            report = target.upload_mission(mission, **kw)
            warnings = _home_warnings(target, mission, args)
        elapsed = time.monotonic() - t0
    except UavnavError as exc:
        return _failure(args, exc)
    counts = {MISSION_TYPE_NAMES[t]: n for t, n in report.counts.items()}
    if not report.verified:
        check = "NOT verified (--no-verify)"
    elif report.by_plan_id and len(report.by_plan_id) == len(report.counts) - len(report.skipped):
        check = "verified by the vehicle's plan id"
    elif report.by_plan_id:
        check = (f"verified ({', '.join(MISSION_TYPE_NAMES[t] for t in report.by_plan_id)} by the "
                 "vehicle's plan id, the rest by read-back)")
    else:
        check = "verified by read-back"
    what = _what(report.counts, report.flavour)
    _emit(args, {"ok": True, "command": "upload", "file": args.file, "connect": args.connect,
                 "backend": args.backend, "counts": counts, "verified": report.verified,
                 "verified_by_plan_id": [MISSION_TYPE_NAMES[t] for t in report.by_plan_id],
                 "home_slot": _home_slot(report.flavour, counts),
                 "flavour": report.flavour, "rounds": report.rounds, "elapsed_s": round(elapsed, 3),
                 "opaque_ids": {MISSION_TYPE_NAMES[t]: i for t, i in report.opaque_ids.items()},
                 "skipped": [MISSION_TYPE_NAMES[t] for t in report.skipped], "warnings": warnings},
          f"uploaded {what} to {args.connect} ({report.flavour}), {check}, in {elapsed:.2f} s")
    return 0


def _home_warnings(target: Any, mission: Any, args: argparse.Namespace) -> list[str]:
    """A mission that starts far from the vehicle's home (when it has reported one): warned about on
    stderr, not refused (``fly`` and ``run`` refuse it)."""
    from uavnav.errors import LinkTimeout
    from uavnav.mission.home_check import OPTION, far_from_home

    if not hasattr(target, "home"):                     # MAVSDK's MissionRaw backend: no telemetry here
        return []
    try:    # a vehicle with a home answers the telemetry thread's request at once; one without, never
        home = target.home(timeout_s=1.0)
    except LinkTimeout:
        return []
    text = None if home is None else far_from_home(mission, home, args.max_home_distance_m, args.file)
    if text is None:
        return []
    text += f"; `uavnav fly` will refuse it (more than {OPTION} {args.max_home_distance_m:g})"
    if not getattr(args, "quiet", False):
        print(f"uavnav upload: warning: {text}", file=sys.stderr)
    return [text]


def _counts(mission: Any, types: list[int]) -> dict[str, int]:
    """Items per list as on the wire (ArduPilot's mission list includes its home slot)."""
    from uavnav.link.wire import MISSION_TYPE_NAMES

    return {MISSION_TYPE_NAMES[t]: len(mission.items_of(t)) for t in types}


def _home_slot(flavour: Any, counts: dict[str, int]) -> bool:
    """Whether ``counts["mission"]`` (wire items) includes ArduPilot's seq-0 home slot."""
    from uavnav.mission.mission import Flavour

    return Flavour(flavour).reserves_home and counts.get("mission", 0) > 0


def _what(counts: dict[int, int], flavour: Any) -> str:
    """``19 mission items (+ home slot 0), 5 fence items``: what the file holds, not the wire count."""
    from uavnav.cli.listing import count_text

    parts = []
    for t, n in counts.items():
        if t == 0:
            home = _home_slot(flavour, {"mission": n})
            text = count_text(n - 1 if home else n, "mission item")
            parts.append(text + " (+ home slot 0)" if home else text)
        else:
            parts.append(count_text(n, "fence item" if t == 1 else "rally point"))
    return ", ".join(parts)


def cmd_download(args: argparse.Namespace) -> int:
    from uavnav.cli.listing import mission_summary, mission_table
    from uavnav.mission import save_mission
    from uavnav.mission.formats.wpl import mission_to_wpl_text
    from uavnav.output_paths import check_output_file

    to_stdout = args.out == "-"
    try:
        out = Path(args.out) if to_stdout else check_output_file(args.out, "--out")
        if not to_stdout:
            from uavnav.mission.formats import mission_format

            mission_format(out)          # an unknown suffix before connecting, not after the download
        types = _types(args.mission_type)
        table = to_stdout and sys.stdout.isatty()
        if to_stdout and args.json:
            raise ConfigError("--out - prints the mission on stdout, and so does --json", field="--out",
                              expected="--out FILE with --json")
        if not table and (to_stdout or out.suffix.lower() != ".plan") and types != [0]:
            types = [0]  # WPL holds the mission only
        if not to_stdout and out.parent and not out.parent.exists():
            raise ConfigError("directory does not exist", source=str(out.parent), field="--out")
        t0 = time.monotonic()
        with _open(args) as target, _progress(args) as progress:
            mission = target.download_mission(mission_types=types, progress=progress)
        if not to_stdout:
            save_mission(mission, out)
        elapsed = time.monotonic() - t0
    except UavnavError as exc:
        return _failure(args, exc)
    if table:
        from rich.console import Console

        Console().print(mission_table(mission, f"{args.connect}: {mission_summary(mission)}"))
        return 0
    if to_stdout:
        sys.stdout.write(mission_to_wpl_text(mission))
        sys.stdout.flush()
    where = "stdout" if to_stdout else str(out)
    counts = _counts(mission, types)
    text = f"downloaded {mission_summary(mission)} from {args.connect} into {where} in {elapsed:.2f} s"
    if to_stdout:  # stdout holds the mission: the report goes to stderr
        if not args.quiet:
            print(text, file=sys.stderr)
        return 0
    _emit(args, {"ok": True, "command": "download", "out": where, "connect": args.connect,
                 "backend": args.backend, "counts": counts, "flavour": str(mission.flavour),
                 "home_slot": _home_slot(mission.flavour, counts),
                 "elapsed_s": round(elapsed, 3)}, text)
    return 0


def cmd_clear(args: argparse.Namespace) -> int:
    from uavnav.errors import MissionVerifyError
    from uavnav.link.wire import MISSION_TYPE_NAMES

    try:
        types = _types(args.mission_type)
        with _open(args) as target:
            for t in types:
                if hasattr(target, "clear_mission"):
                    target.clear_mission(t)
                else:
                    target.clear(t)
            if not args.no_verify:
                left = target.download_mission(mission_types=types)
                counts = {t: len(left.nav_items) if t == 0 else len(left.items_of(t)) for t in types}
                if any(counts.values()):
                    raise MissionVerifyError(
                        "vehicle still holds " + ", ".join(f"{n} {MISSION_TYPE_NAMES[t]} items"
                                                           for t, n in counts.items() if n) + " after clear")
    except UavnavError as exc:
        return _failure(args, exc)
    names = [MISSION_TYPE_NAMES[t] for t in types]
    _emit(args, {"ok": True, "command": "clear", "connect": args.connect, "cleared": names,
                 "verified": not args.no_verify},
          f"cleared {', '.join(names)} on {args.connect}" + ("" if args.no_verify else " (checked empty)"))
    return 0
