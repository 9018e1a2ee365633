"""``uavnav run`` (the search-and-capture loop on a scenario) and ``uavnav demo`` (the shipped scenario on
the bundled SITL mock). Exit codes: 0 all targets captured, 1 not (time budget, unreachable, link lost),
2 bad input.

Without ``--connect`` the bundled mock runs in lockstep with the loop (uavnav.runner.session): the same
scenario, seed and options give the same run on any machine; ``--free-run`` runs it on the wall clock.
"""

from __future__ import annotations

import argparse
import json
import math
from pathlib import Path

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
    p.add_argument("--speedup", type=float, default=DEFAULT_SPEEDUP, metavar="K",
                   help="with --free-run: simulated seconds per wall second of the bundled mock "
                        f"(default {DEFAULT_SPEEDUP:g})")
    p.add_argument("--seed", type=int, help="world seed (default: the scenario's)")
    p.add_argument("--out-dir", type=Path, default=Path("out"), metavar="DIR",
                   help="where report.json, trajectory.png and last_mission.plan go (default: out)")
    p.add_argument("--flavour", "--flavor", choices=("ardupilot", "px4"), default="ardupilot",
                   help="autopilot flavour of the bundled mock (default ardupilot)")
    p.add_argument("--record", type=Path, metavar="FILE",
                   help="ask the bundled mock for its record of the true flight (JSON lines)")
    p.add_argument("--no-live", action="store_true", help="no live progress view")
    p.add_argument("--json", action="store_true", help="print report.json to stdout")


def register(sub: argparse._SubParsersAction) -> None:
    """Add this area's subcommands to the ``uavnav`` parser."""
    p = sub.add_parser("run", help="fly the search-and-capture loop on a scenario",
                       description="Search for, track and capture the scenario's targets: the bundled SITL "
                                   "mock by default, or an external vehicle with --connect.")
    p.add_argument("scenario", metavar="SCENARIO", help="scenario file or shipped name")
    p.add_argument("--connect", metavar="URL",
                   help="pymavlink URL of an external vehicle (e.g. udpin:127.0.0.1:14550, tcp:HOST:5760)")
    _common(p)
    p.set_defaults(func=cmd_run)
    d = sub.add_parser("demo", help="search and capture three targets on the bundled SITL mock",
                       description=f"`uavnav run {DEMO_SCENARIO}` on the bundled mock: static, moving and "
                                   "time-varying targets among buildings, runtime obstacles and moving ones.")
    _common(d)
    d.set_defaults(func=cmd_demo, scenario=DEMO_SCENARIO, connect=None)


def cmd_demo(args: argparse.Namespace) -> int:
    return cmd_run(args)


def cmd_run(args: argparse.Namespace) -> int:
    from uavnav.output_paths import check_output_dir, check_output_file
    from uavnav.runner.live import LiveView
    from uavnav.runner.loop import RunOptions
    from uavnav.runner.session import run_session
    from uavnav.world.scenario import load_scenario, resolve_scenario_path

    check_output_dir(args.out_dir, "--out-dir")
    check_output_file(args.record, "--record")
    if not (math.isfinite(args.speedup) and 0 < args.speedup <= MAX_SPEEDUP):
        raise ConfigError(f"{args.speedup}", source="<args>", field="--speedup",
                          expected=f"a number in (0, {MAX_SPEEDUP:g}]")
    scenario = load_scenario(resolve_scenario_path(args.scenario))
    opts = RunOptions(algorithm=args.algo, seed=args.seed, flavour=args.flavour)
    quiet = getattr(args, "quiet", False)
    with LiveView(f"uavnav run {scenario.name}", enabled=not (args.no_live or quiet or args.json)) as view:
        outcome = run_session(scenario, connect=args.connect, speedup=args.speedup, options=opts,
                              out_dir=args.out_dir, progress=view, record=args.record,
                              lockstep=args.connect is None and not args.free_run)
    rep = outcome.report
    if args.json:
        print(json.dumps(rep, indent=2))
    elif not quiet:
        _summary(rep, args.out_dir)
    return outcome.exit_code


def _summary(rep: dict, out_dir: Path) -> None:
    from rich.console import Console
    from rich.table import Table

    con = Console()
    tot = rep.get("totals", {})
    t = Table(title=f"{rep.get('scenario')}: {rep['status']}")
    for col in ("target", "kind", "captured", "t [s]", "error at capture [m]"):
        t.add_column(col)
    for g in rep.get("targets", []):
        err = ""
        if g["true_position_enu_m"] and g["estimated_position_enu_m"]:
            err = f"{math.dist(g['true_position_enu_m'], g['estimated_position_enu_m']):.2f}"
        t.add_row(g["id"], g["kind"], "yes" if g["captured"] else "no",
                  f"{g['capture_time_s']:.1f}" if g["capture_time_s"] is not None else "-", err)
    con.print(t)
    con.print(rep["message"])
    if tot:
        con.print(f"flown {tot['path_length_m']:.0f} m, {tot['replans']} replans, {tot['uploads']} uploads, "
                  f"min obstacle distance {tot['min_obstacle_distance_m']} m "
                  f"(margin {tot['safety_margin_m']} m), "
                  f"tracker RMSE {tot['tracker_rmse_m']} m, OSPA {tot['ospa_mean_m']} m; "
                  f"wall {rep.get('wall_time_s')} s")
    con.print(f"outputs in {out_dir}/")
