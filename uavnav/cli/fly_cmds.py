"""``uavnav fly``: upload a mission file (optional), arm, fly it in AUTO and follow it to the end.

Exit codes: 0 the mission completed (and, when it ends in RTL or LAND, the vehicle is down and disarmed),
1 it did not (time limit, link lost, a refused command), 2 bad input, 130 interrupted: on Ctrl-C or
SIGTERM the vehicle is commanded to ``--on-abort`` (RTL by default) and the command says so.
"""

from __future__ import annotations

import argparse
import math
import signal
import sys
import time
from collections.abc import Callable
from typing import Any

from pymavlink.dialects.v20 import common as mavlink

from uavnav.errors import ConfigError, LinkTimeout, UavnavError

ABORT_ACTIONS = ("rtl", "hold", "land")
_ENDS_ON_GROUND = (mavlink.MAV_CMD_NAV_RETURN_TO_LAUNCH, mavlink.MAV_CMD_NAV_LAND)


def register(sub: argparse._SubParsersAction) -> None:
    """Add ``uavnav fly`` to the ``uavnav`` parser."""
    from uavnav.cli.mission_cmds import _link_args, _positive, home_distance_arg

    p = sub.add_parser("fly", help="fly a mission: upload FILE (optional), arm, AUTO, follow it to the end",
                       description="Upload FILE (verified) if given, wait until the vehicle is ready to arm, "
                                   "start the mission and follow it item by item until it completes (and, "
                                   "for an RTL or LAND end, until the vehicle has landed and disarmed).")
    p.add_argument("file", metavar="FILE", nargs="?",
                   help=".plan or .waypoints mission to upload first (default: fly what the vehicle holds)")
    _link_args(p, backend=False)
    p.add_argument("--wait-ready", type=_positive, default=60.0, metavar="S",
                   help="wait this long for a GPS fix, home and the pre-arm checks (default 60)")
    p.add_argument("--max-time", type=_positive, default=900.0, metavar="S",
                   help="give up after this many wall seconds of flight and command --on-abort (900)")
    p.add_argument("--on-abort", choices=ABORT_ACTIONS, default="rtl",
                   help="what the vehicle is told on Ctrl-C, SIGTERM or --max-time (default rtl)")
    home_distance_arg(p, "refuse to fly")
    p.set_defaults(func=cmd_fly)


def _abort(vehicle: Any, action: str) -> str:
    """Command the safe state; returns what was done, for the one line the user reads."""
    try:
        if action == "rtl":
            vehicle.return_to_launch()
        elif action == "land":
            vehicle.land()
        else:
            vehicle.set_mode("HOLD")     # LOITER on ArduPilot, AUTO.LOITER on PX4 (link.vehicle aliases)
    except UavnavError as exc:
        return f"commanding {action.upper()} FAILED ({exc}): take control of the vehicle"
    return f"commanded {action.upper()}"


# no HEARTBEAT for this long: the link is lost (ArduPilot's own GCS failsafe waits 5 s too); the flight
# ends in a verdict, not in a wait for --max-time (a TCP reset once left fly silent for 6 minutes)
LINK_LOST_S = 5.0
REPLACED_AFTER_S = 1.5   # a count unlike ours for this long is no MISSION_CURRENT sent before the upload
NO_MISSION_TOTAL = (0, 65535)   # MISSION_CURRENT.total: 0 not supported, UINT16_MAX no mission


def _follow(vehicle: Any, last_seq: int, ends_on_ground: bool, max_time_s: float,
            show: Callable[[int, int, Any], None] | None, n_items: int) -> str:
    """Wait until the mission is done; returns how it ended ("completed" or why not). ``n_items``: the
    mission's items (without ArduPilot's home slot), what MISSION_CURRENT.total reports while the
    vehicle holds it: another count means another ground station replaced it."""
    t0 = time.monotonic()
    other_since: float | None = None
    while time.monotonic() - t0 < max_time_s:
        p = vehicle.mission_progress()
        tel = vehicle.telemetry
        if show is not None:
            show(max(p.current_seq, 0), last_seq, tel.position)
        if vehicle.conn.closed:
            return "the link closed"
        heard = tel.last_heartbeat_s
        if heard is not None and time.monotonic() - heard > LINK_LOST_S:
            return f"lost: no HEARTBEAT from the vehicle for {time.monotonic() - heard:.0f} s"
        if p.total is not None and p.total not in NO_MISSION_TOTAL and p.total != n_items:
            other_since = other_since or time.monotonic()
            if time.monotonic() - other_since >= REPLACED_AFTER_S:
                return (f"replaced: the vehicle now holds {p.total} mission items, not the {n_items} "
                        "flown (another ground station uploaded a mission?)")
        else:
            other_since = None
        done = (p.last_reached_seq is not None and p.last_reached_seq >= last_seq) or \
            p.state == mavlink.MISSION_STATE_COMPLETE
        if done and (not ends_on_ground or not vehicle.armed):
            return "completed"
        time.sleep(0.2)
    return f"not completed within --max-time {max_time_s:g} s"


def cmd_fly(args: argparse.Namespace) -> int:
    from uavnav.cli.listing import mission_summary
    from uavnav.cli.mission_cmds import _config
    from uavnav.link.vehicle import Vehicle
    from uavnav.mission import HomePosition, convert_flavour, load_mission
    from uavnav.mission.home_check import check_home_distance

    mission = None
    if args.file:
        mission = load_mission(args.file)
        if not mission.nav_items:
            raise ConfigError("the mission is empty", source=args.file, expected="a mission with items")
    say = (lambda text: None) if args.quiet else (lambda text: print(text, file=sys.stderr))
    vehicle = Vehicle.connect(args.connect, timeout_s=args.connect_timeout, signing_key=args.signing_key,
                              baud=args.baud, config=_config(args))
    stop: list[str] = []

    def on_term(signum: int, frame: Any) -> None:
        raise KeyboardInterrupt

    previous = signal.signal(signal.SIGTERM, on_term)
    started = False
    try:
        if mission is not None:
            # before anything is sent: a mission from another continent is refused, not uploaded
            check_home_distance(mission, vehicle.home(timeout_s=args.wait_ready), args.max_home_distance_m,
                                args.file)
            report = vehicle.upload_mission(mission, verify=True, wait_ready_s=args.wait_ready)
            say(f"uploaded {mission_summary(mission)} (verified)")
            # what the vehicle holds, as it numbers it (the read-back just compared equal)
            held = convert_flavour(mission, report.flavour, default_home=HomePosition(0.0, 0.0, 0.0))
        else:
            held = vehicle.download_mission()
        if not held.nav_items:
            raise ConfigError("the vehicle holds no mission", field="FILE",
                              expected="a mission file to upload, or `uavnav upload FILE` first")
        last_seq = held.items[-1].seq
        ends_on_ground = held.items[-1].command in _ENDS_ON_GROUND
        vehicle.wait_ready(args.wait_ready)
        check_home_distance(held, vehicle.home(), args.max_home_distance_m,
                            args.file or "the vehicle's mission")
        # from the first item: after a flown mission the vehicle's current item is its last one, and
        # ArduCopter refuses AUTO on the ground unless the current item is a takeoff
        vehicle.set_current(held.nav_items[0].seq)
        vehicle.start_mission()
        started = True
        say(f"flying {mission_summary(held)} on {args.connect}")
        with _bar(args, held.nav_items[0].seq, len(held.nav_items)) as show:
            how = _follow(vehicle, last_seq, ends_on_ground, args.max_time, show, len(held.nav_items))
        if how.startswith("replaced"):
            # not ours to fight over: the vehicle flies what the other station sent
            say(f"uavnav fly: mission {how}; nothing commanded: take control if that is not intended")
            return _done(args, 1, "replaced", vehicle, items=len(held.nav_items), error=how)
        if how != "completed":
            stop.append(_abort(vehicle, args.on_abort))
            say(f"uavnav fly: mission {how}; {stop[-1]}")
            return _done(args, 1, how, vehicle, items=len(held.nav_items), abort=stop[-1])
        say("mission completed" + (", landed and disarmed" if ends_on_ground else ""))
        return _done(args, 0, "completed", vehicle, items=len(held.nav_items),
                     landed=ends_on_ground and not vehicle.armed)
    except KeyboardInterrupt:
        if started:
            stop.append(_abort(vehicle, args.on_abort))
            say(f"uavnav fly: interrupted; {stop[-1]}")
        else:
            say("uavnav fly: interrupted before the mission started; nothing commanded")
        return _done(args, 130, "interrupted", vehicle, abort=stop[-1] if stop else None)
    except LinkTimeout as exc:
        if started:
            raise LinkTimeout(f"{exc}; {_abort(vehicle, args.on_abort)}") from exc
        raise
    finally:
        signal.signal(signal.SIGTERM, previous)
        vehicle.close()


def _done(args: argparse.Namespace, code: int, outcome: str, vehicle: Any, **extra: Any) -> int:
    """The exit code; with --json, the one JSON document of the flight on stdout."""
    if args.json:
        import json

        print(json.dumps({"ok": code == 0, "command": "fly", "connect": args.connect, "file": args.file,
                          "outcome": outcome, "exit_code": code, "flavour": str(vehicle.flavour),
                          **extra}, sort_keys=True))
    return code


def item_number(seq: int, first_seq: int, n_items: int) -> int:
    """Which of the ``n_items`` mission items (1-based) seq is: PX4 numbers them from 0, ArduPilot from 1
    (seq 0 is its home), and "item 102 of 101" is what seq of last seq read on PX4."""
    return max(0, min(n_items, seq - first_seq + 1))


class _bar:
    """A one-line progress bar on stderr (item n of N, height); nothing without a terminal or with -q."""

    def __init__(self, args: argparse.Namespace, first_seq: int, n_items: int) -> None:
        self.enabled = not args.quiet and not args.json and sys.stderr.isatty()
        self.first_seq, self.n_items = first_seq, n_items

    def __enter__(self) -> Callable[[int, int, Any], None] | None:
        if not self.enabled:
            return None
        from rich.console import Console
        from rich.progress import BarColumn, Progress, TextColumn, TimeElapsedColumn

        self._progress = Progress(TextColumn("mission item {task.completed:>3.0f} of {task.total:.0f}"),
                                  BarColumn(), TextColumn("{task.fields[alt]}"), TimeElapsedColumn(),
                                  console=Console(stderr=True))
        self._progress.__enter__()
        task = self._progress.add_task("fly", total=self.n_items, alt="")

        def show(seq: int, last: int, position: Any) -> None:
            alt = "" if position is None or not math.isfinite(position.rel_alt_m) \
                else f"{position.rel_alt_m:5.1f} m above home"
            self._progress.update(task, completed=item_number(seq, self.first_seq, self.n_items), alt=alt)
        return show

    def __exit__(self, *exc: object) -> None:
        if self.enabled:
            self._progress.__exit__(None, None, None)
