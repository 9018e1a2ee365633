"""``uavnav run`` (the search-and-capture loop on a scenario) and ``uavnav demo`` (the shipped scenario on
the bundled SITL mock). Exit codes: 0 all targets captured, 1 not (time budget, unreachable, link lost,
the safety margin broken, a replay that differs), 2 bad input, 130 interrupted.

Without ``--connect`` the bundled mock runs in lockstep with the loop (uavnav.runner.session): the same
scenario, seed and options give the same run on any machine; ``--free-run`` runs it on the wall clock.
``--replay report.json`` runs a reported run again and says whether it came out the same.

Ctrl-C and SIGTERM stop the run safely: the vehicle is commanded to ``--on-abort`` (hold, rtl, land;
default rtl) and report.json (status ``interrupted``), the picture and the last mission are written.
"""

from __future__ import annotations

import argparse
import json
import math
import signal
import sys
from pathlib import Path
from typing import Any

from uavnav.cli.checks import check_seed
from uavnav.errors import ConfigError

DEMO_SCENARIO = "search_and_capture"
DEFAULT_SPEEDUP = 10.0
MAX_SPEEDUP = 200.0


def _common(p: argparse.ArgumentParser) -> None:
    from uavnav.planning.api import ALGORITHMS

    p.add_argument("--algo", choices=ALGORITHMS, help="planner (default: the scenario's, hgso)")
    p.add_argument("--free-run", action="store_true",
                   help="run the bundled mock free-running at --speedup (as a SITL does, e.g. to watch it "
                        "from a ground station) instead of in lockstep with the loop; the run then "
                        "depends on the machine's load")
    p.add_argument("--speedup", type=float, default=None, metavar="K",
                   help="with --free-run: simulated seconds per wall second of the bundled mock "
                        f"(default {DEFAULT_SPEEDUP:g})")
    p.add_argument("--seed", type=int, help="world seed (default: the scenario's)")
    p.add_argument("--on-abort", choices=("hold", "rtl", "land"), default="rtl",
                   help="what the vehicle is commanded to do when the run is stopped early (Ctrl-C, "
                        "SIGTERM, lost link, internal error); default rtl")
    p.add_argument("--out-dir", type=Path, default=Path("out"), metavar="DIR",
                   help="where report.json, trajectory.png and last_mission.plan go (default: out)")
    p.add_argument("--flavour", "--flavor", choices=("ardupilot", "px4"), default="ardupilot",
                   help="autopilot flavour of the bundled mock (default ardupilot)")
    p.add_argument("--record", type=Path, metavar="FILE",
                   help="ask the bundled mock for its record of the true flight (JSON lines; a relative "
                        "FILE is in the working directory; not with --connect)")
    p.add_argument("--no-live", action="store_true", help="no live progress view")
    p.add_argument("--no-picture", action="store_true", help="do not draw trajectory.png (saves seconds)")
    p.add_argument("--json", action="store_true", help="print report.json to stdout")


def register(sub: argparse._SubParsersAction) -> None:
    """Add this area's subcommands to the ``uavnav`` parser."""
    p = sub.add_parser("run", help="fly the search-and-capture loop on a scenario",
                       description="Search for, track and capture the scenario's targets: the bundled SITL "
                                   "mock by default (in lockstep), or an external vehicle with --connect.")
    p.add_argument("scenario", metavar="SCENARIO", nargs="?",
                   help="scenario file or shipped name (not with --replay)")
    p.add_argument("--connect", metavar="URL",
                   help="pymavlink URL of an external vehicle (e.g. udpin:127.0.0.1:14550, tcp:HOST:5760)")
    p.add_argument("--replay", type=Path, metavar="REPORT",
                   help="run the run of a report.json again (its scenario, seed and options) and compare")
    from uavnav.cli.mission_cmds import home_distance_arg

    home_distance_arg(p, "with --connect, refuse to fly a scenario")
    _common(p)
    p.set_defaults(func=cmd_run)
    d = sub.add_parser("demo", help="search and capture three targets on the bundled SITL mock",
                       description=f"`uavnav run {DEMO_SCENARIO}` on the bundled mock: static, moving and "
                                   "time-varying targets among buildings, runtime obstacles and moving ones.")
    _common(d)
    d.set_defaults(func=cmd_demo, scenario=DEMO_SCENARIO, connect=None, replay=None)


def cmd_demo(args: argparse.Namespace) -> int:
    return cmd_run(args)


def _inputs(args: argparse.Namespace) -> tuple[Any, Any, dict[str, Any] | None]:
    """(scenario, RunOptions, the report replayed or None) from the command line."""
    from uavnav.output_paths import check_output_dir, check_output_file
    from uavnav.runner.options import RunOptions
    from uavnav.runner.replay import load_replay
    from uavnav.world.scenario import load_scenario, resolve_scenario_path

    given_speedup = args.speedup is not None
    if not given_speedup:
        args.speedup = DEFAULT_SPEEDUP
    check_output_dir(args.out_dir, "--out-dir")
    check_output_file(args.record, "--record")
    check_seed(args.seed)
    if args.record is not None and args.connect is not None:
        raise ConfigError("is the bundled mock's record of the true flight", source="<args>",
                          field="--record",
                          expected="no --record with --connect (an external vehicle keeps its own logs)")
    if not (math.isfinite(args.speedup) and 0 < args.speedup <= MAX_SPEEDUP):
        raise ConfigError(f"{args.speedup}", source="<args>", field="--speedup",
                          expected=f"a number in (0, {MAX_SPEEDUP:g}]")
    if given_speedup and args.connect is None and not args.free_run and args.replay is None:
        print("uavnav run: warning: --speedup sets the free-running mock's rate and is unused in "
              "lockstep (the default: the run goes as fast as it computes); add --free-run",
              file=sys.stderr)
    if args.replay is not None:
        if args.scenario or args.seed is not None or args.algo or args.connect:
            raise ConfigError("--replay takes the scenario, seed and options from the report",
                              source="<args>", field="--replay",
                              expected="no SCENARIO, --seed, --algo or --connect with it")
        scenario, opts, original = load_replay(args.replay)
        return scenario, opts, original
    if not args.scenario:
        raise ConfigError("missing", source="<args>", field="SCENARIO",
                          expected="a scenario file or shipped name (or --replay REPORT)")
    scenario = load_scenario(resolve_scenario_path(args.scenario))
    return scenario, RunOptions(algorithm=args.algo, seed=args.seed, flavour=args.flavour,
                                on_abort=args.on_abort), None


def cmd_run(args: argparse.Namespace) -> int:
    from uavnav.runner.live import LiveView
    from uavnav.runner.replay import same_run
    from uavnav.runner.session import run_session

    scenario, opts, original = _inputs(args)
    if args.connect is not None:
        _check_home(args, scenario)
    quiet = getattr(args, "quiet", False)
    lockstep = args.connect is None and not args.free_run
    if original is not None and original.get("vehicle", {}).get("clock") != "lockstep":
        print(f"uavnav run: warning: {args.replay} is not of a lockstep run; the replay is in lockstep and "
              "need not come out the same", file=sys.stderr)
    # the mock runs in a directory of its own: a relative --record is the user's working directory's
    record = args.record.resolve() if args.record is not None else None
    # SIGTERM stops the run as Ctrl-C does: the loop makes the vehicle safe and the report is written
    previous = signal.signal(signal.SIGTERM, _terminate)
    try:
        with LiveView(f"uavnav run {scenario.name}", budget_s=scenario.time_budget_s,
                      enabled=not (args.no_live or quiet or args.json)) as view:
            outcome = run_session(scenario, connect=args.connect, speedup=args.speedup, options=opts,
                                  out_dir=args.out_dir, progress=view, record=record, lockstep=lockstep,
                                  picture=not args.no_picture)
    finally:
        signal.signal(signal.SIGTERM, previous)
    rep = outcome.report
    code = outcome.exit_code
    diff = None if original is None else same_run(original, rep)
    if args.json:
        print(json.dumps(rep, indent=2))
    elif not quiet:
        _summary(rep, args.out_dir, args.record)
    if diff is not None:
        verdict = sys.stderr if args.json else sys.stdout   # --json: stdout holds the report alone
        if diff:
            print(f"replay of {args.replay}: differs in {', '.join(diff)}", file=verdict)
            code = max(code, 1)
        else:
            print(f"replay of {args.replay}: the same run (status, targets, totals, events)", file=verdict)
    return code


def _check_home(args: argparse.Namespace, scenario: Any) -> None:
    """Before the loop takes the vehicle: is the scenario's start where the vehicle's home is? (A short
    connection of its own: the loop's link is the runner's.)"""
    from uavnav.link.vehicle import Vehicle
    from uavnav.mission.home_check import OPTION, distance_text, ground_distance_m
    from uavnav.runner.session import mock_home

    if not math.isfinite(args.max_home_distance_m) or args.connect.startswith("tcpin:"):
        return       # tcpin: the vehicle connects once; the loop must have that connection
    lat, lon, _alt = mock_home(scenario)
    with Vehicle.connect(args.connect, timeout_s=30.0, request_capabilities=False) as v:
        home = v.home(timeout_s=120.0)
    dist_m = ground_distance_m(home.lat_deg, home.lon_deg, lat, lon)
    if dist_m > args.max_home_distance_m:
        raise ConfigError(f"the scenario's start is {distance_text(dist_m)} from the vehicle's home "
                          f"({home.lat_deg:.6f}, {home.lon_deg:.6f})", source=scenario.name,
                          expected=f"a vehicle within {OPTION} {args.max_home_distance_m:g} of "
                                   f"({lat:.6f}, {lon:.6f}): start it there (--home), or pass a larger "
                                   f"{OPTION}")


def _terminate(signum: int, frame: object) -> None:
    raise KeyboardInterrupt(f"signal {signum}")


def _fmt(x: Any, nd: int = 1, unit: str = "") -> str:
    if x is None:
        return "n/a" if unit else "-"     # no value, and no unit after it
    return f"{x:.{nd}f}{unit}"


def summary_lines(rep: dict[str, Any], out_dir: Path, record: Path | None = None
                  ) -> tuple[list[list[str]], list[str]]:
    """The console summary: (rows of the targets table with its header first, the lines after it)."""
    rows = [["target", "kind", "captured", "time [s]", "capture distance [m]", "tracker error [m]"]]
    for g in rep.get("targets", []):
        err = None
        if g["true_position_enu_m"] and g["estimated_position_enu_m"]:
            err = math.dist(g["true_position_enu_m"], g["estimated_position_enu_m"])
        rows.append([g["id"], g["kind"], "yes" if g["captured"] else "no", _fmt(g["capture_time_s"]),
                     _fmt(g["capture_distance_m"], 2), _fmt(err, 2)])
    clock = (rep.get("vehicle") or {}).get("clock")
    known = [f"seed {rep['seed']}" if rep.get("seed") is not None else None, rep.get("algorithm"),
             f"{clock} clock" if clock else None]          # a run that never got going has none of them
    detail = ", ".join(k for k in known if k)
    lines = [f"{rep.get('scenario')}: {rep['status']}" + (f" ({detail})" if detail else ""), rep["message"]]
    tot = rep.get("totals") or {}
    if tot:
        margin = tot["safety_margin_m"]
        brakes = tot.get("watchdog_brakes") or 0
        lines.append(f"flown {_fmt(tot['path_length_m'], 0, ' m')}, {tot['plans']} plans, "
                     f"{tot['replans']} replans, {tot['uploads']} uploads"
                     + (f", {brakes} watchdog brakes" if brakes else ""))
        near = {k: _fmt(tot[f"min_{k}obstacle_distance_m"], 2, " m") for k in ("", "known_", "dynamic_")}
        lines.append(f"closest approach {near['']} to a static obstacle, {near['known_']} to one known >= "
                     f"{tot['known_react_s']:g} s, {near['dynamic_']} to a moving one "
                     f"(safety margin {margin:g} m)")
        lines.append(f"tracker RMSE {_fmt(tot['tracker_rmse_m'], 2, ' m')}, "
                     f"OSPA {_fmt(tot['ospa_mean_m'], 2, ' m')} (sensor sigma {tot['sensor_sigma_m']:g} m)")
    if rep.get("sim_time_s") is not None and rep.get("wall_time_s"):
        lines.append(f"world time {_fmt(rep['sim_time_s'])} s in {_fmt(rep['wall_time_s'])} s of wall time "
                     f"({_fmt(rep.get('speedup'))}x)")
    files = [f for f in (rep.get("files") or {}).values() if f]
    lines.append(f"outputs in {out_dir}/" + (f": {', '.join(files)}" if files else "")
                 + (f"; the mock's record of the flight in {record}" if record is not None else ""))
    return rows, lines


def _summary(rep: dict[str, Any], out_dir: Path, record: Path | None = None, console: Any = None) -> None:
    from rich.console import Console
    from rich.table import Table
    from rich.text import Text

    rows, lines = summary_lines(rep, out_dir, record)
    con = console or Console()
    if con.is_terminal:
        t = Table(title=Text(lines[0]))
        for i, col in enumerate(rows[0]):
            # Text: "[s]" and "[m]" are rich markup (strike-through, ...) and vanished as such
            t.add_column(Text(col), justify="right" if i >= 3 else "left", no_wrap=True)
        for r in rows[1:]:
            t.add_row(*map(Text, r))
        con.print(t)
        for line in lines[1:]:
            con.print(line, soft_wrap=True, highlight=False, markup=False)
        return
    # piped: plain aligned text, one line per item, never wrapped mid-value
    widths = [max(len(r[i]) for r in rows) for i in range(len(rows[0]))]
    out = [lines[0]] + ["  ".join(c.ljust(w) for c, w in zip(r, widths, strict=True)).rstrip() for r in rows]
    print("\n".join(out + lines[1:]))
