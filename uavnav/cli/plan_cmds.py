"""``uavnav plan`` (one scenario -> plan.json / plan.png) and ``uavnav bench`` (the paper's experiments)."""

from __future__ import annotations

import argparse
import json
from pathlib import Path
from typing import Any

from uavnav.cli.checks import check_seed
from uavnav.errors import ConfigError
from uavnav.planning.api import ALGORITHMS, ScenarioPlan


def register(sub: argparse._SubParsersAction) -> None:
    """Add this area's subcommands to the ``uavnav`` parser."""
    p = sub.add_parser("plan", help="plan a path on a scenario's world and smooth it",
                       description="Plan from the UAV start to the scenario's goal target, smooth the path "
                                   "(centripetal Catmull-Rom) and thin it into mission waypoints.")
    p.add_argument("scenario", metavar="SCENARIO", help="scenario file or shipped name (map1 .. map5, ...)")
    p.add_argument("--algo", choices=ALGORITHMS, help="planner (default: the scenario's)")
    p.add_argument("--seed", type=int, help="planner and world seed (default: the scenario's)")
    p.add_argument("--param", action="append", default=[], metavar="NAME=VALUE",
                   help="planner parameter, e.g. max_evals=6000 (repeatable)")
    p.add_argument("--out", metavar="JSON",
                   help="write the plan (raw path, smoothed curve, waypoints) as JSON")
    p.add_argument("--mission", metavar="FILE",
                   help="write the smoothed path as a mission to fly: FILE.plan (QGroundControl) or "
                        "FILE.waypoints (QGC WPL 110), then `uavnav upload FILE --connect URL`")
    p.add_argument("--flavour", "--flavor", choices=("ardupilot", "px4"), default="ardupilot",
                   help="mission numbering for --mission (ArduPilot reserves seq 0 for home; default "
                        "ardupilot; uploads convert to the vehicle's own)")
    p.add_argument("--end", choices=("rtl", "land", "loiter"), default="rtl",
                   help="what the --mission does after the last waypoint (default rtl)")
    p.add_argument("--png", metavar="PNG",
                   help="draw the world with the raw path, smoothed path and waypoints")
    p.add_argument("--json", action="store_true", help="print the plan summary as JSON")
    p.set_defaults(func=cmd_plan)

    from uavnav.bench.cli import register_bench

    register_bench(sub)


def parse_params(items: list[str]) -> dict[str, Any]:
    """``NAME=VALUE`` strings -> dict; values are read as JSON where possible (numbers, true/false)."""
    out: dict[str, Any] = {}
    for item in items:
        name, sep, value = item.partition("=")
        if not sep or not name.strip():
            raise ConfigError(f"{item!r}", source="<args>", field="--param", expected="NAME=VALUE")
        try:
            out[name.strip()] = json.loads(value)
        except json.JSONDecodeError:
            out[name.strip()] = value
    return out


def _checked_args(args: argparse.Namespace) -> dict[str, Any]:
    """Before any work: the output paths can be written, the --param values are in range
    (docs/limits.md); returns the checked parameters."""
    from uavnav.output_paths import check_output_file, check_picture_file
    from uavnav.planner_limits import check_planner_params

    check_output_file(args.out, "--out")
    check_picture_file(args.png, "--png")
    check_output_file(args.mission, "--mission")
    return check_planner_params(parse_params(args.param), source="<args>", prefix="--param")


def plan_document(sp: ScenarioPlan) -> dict[str, Any]:
    """The JSON written by ``uavnav plan --out``: raw path (cells), smoothed curve and waypoints (ENU m)."""
    r = sp.result
    doc: dict[str, Any] = {
        "scenario": sp.scenario, "algorithm": r.algorithm, "seed": r.seed, "reached": r.reached,
        "message": r.message, "start_cell": list(sp.start_cell), "goal_cell": list(sp.goal_cell),
        "cell_size_m": sp.cell_size_m, "length_cells": r.length, "length_m": r.length * sp.cell_size_m,
        "turns": r.turns, "cost": r.cost,
        "cost_terms": {"length": r.cost_terms.length, "turns_rad": r.cost_terms.turns_rad,
                       "left": r.cost_terms.left, "collision": r.cost_terms.collision},
        "expanded_nodes": r.expanded_nodes, "evaluations": r.evaluations, "elapsed_s": r.elapsed_s,
        "levels": list(r.levels), "path_cells": r.path.round(6).tolist(),
    }
    if sp.smooth is not None:
        doc["smooth"] = {
            "collision_free": sp.smooth.collision_free, "length_m": sp.smooth.length_m,
            "waypoints_enu_m": sp.smooth.waypoints_enu_m.round(4).tolist(),
            "waypoints_cells": sp.smooth.waypoints_cells.round(6).tolist(),
            "curve_enu_m": sp.smooth.curve_enu_m.round(4).tolist(),
        }
    return doc


MISSION_SUFFIXES = (".plan", ".waypoints", ".txt", ".mission")


def _check_outputs(args: argparse.Namespace) -> None:
    """Before planning (which takes seconds): --out is JSON, --mission a mission file."""
    if args.out and Path(args.out).suffix.lower() in MISSION_SUFFIXES:
        raise ConfigError(f"{args.out!r} is a mission file name, but --out writes uavnav's plan JSON",
                          source="<args>", field="--out", expected=f"--mission {args.out} for a mission to "
                          "upload, or --out NAME.json")
    if args.mission and Path(args.mission).suffix.lower() not in MISSION_SUFFIXES:
        raise ConfigError(f"{args.mission!r}", source="<args>", field="--mission",
                          expected="a .plan or .waypoints file name (the suffix picks the format)")


def write_plan_mission(scenario: Any, sp: ScenarioPlan, out: str | Path, *, flavour: str = "ardupilot",
                       end: str = "rtl") -> Any:
    """The smoothed path of ``sp`` as a mission file, with the builder the runner uses: takeoff over the
    start, the scenario's speed, one waypoint per smoothed waypoint, then ``end``. The planned home is
    the ground below the start cell. Returns the Mission written."""
    from uavnav.geo import GeoOrigin
    from uavnav.mission import write_path_mission

    if sp.smooth is None or not sp.result.reached:
        raise ConfigError(f"no path to the goal ({sp.result.message})", source=scenario.source,
                          field="--mission", expected="a plan that reaches the goal")
    origin = scenario.origin
    start = scenario.grid.cell_to_enu(scenario.uav.start_cell)
    lat, lon, _ = origin.to_geodetic([start[0], start[1], 0.0])
    home = GeoOrigin(float(lat), float(lon), origin.alt_m)
    waypoints = sp.smooth.waypoints_enu_m
    takeoff = None if waypoints[0][2] >= 1.0 else scenario.uav.takeoff_alt_m
    return write_path_mission(waypoints, origin, out, flavour=flavour, home=home, takeoff_alt_m=takeoff,
                              speed_m_s=scenario.uav.speed_m_s, end=end)


def cmd_plan(args: argparse.Namespace) -> int:
    from uavnav.planning.api import plan_scenario
    from uavnav.world.scenario import load_scenario, resolve_scenario_path

    _check_outputs(args)
    check_seed(args.seed)
    params = _checked_args(args)
    scenario = load_scenario(resolve_scenario_path(args.scenario))
    world = scenario.build_world(args.seed)
    sp = plan_scenario(scenario, world=world, algorithm=args.algo, seed=args.seed, **params)
    doc = plan_document(sp)
    if args.out:
        Path(args.out).write_text(json.dumps(doc, indent=1))
    mission = None
    if args.mission:
        mission = write_plan_mission(scenario, sp, args.mission, flavour=args.flavour, end=args.end)
    if args.png:
        from uavnav.viz import save_world_png

        raw = f"raw {sp.result.algorithm} path (grid cells)"
        paths = {raw: sp.result.path * sp.cell_size_m}
        styles = {raw: {"lw": 1.2, "ls": ":", "marker": ".", "ms": 4, "zorder": 7}}  # over the smoothed
        points = {}
        if sp.smooth is not None:
            paths["smoothed path (Catmull-Rom)"] = sp.smooth.curve_enu_m
            points["mission waypoints"] = sp.smooth.waypoints_enu_m
        save_world_png(world, args.png, paths=paths, points=points, styles=styles,
                       title=f"{scenario.name}: {sp.result.algorithm}, {sp.result.message}")
    r = sp.result
    if args.json:
        summary = {k: v for k, v in doc.items() if k not in ("path_cells", "smooth")}
        print(json.dumps(summary, indent=2))
    elif not args.quiet:
        print(f"{scenario.name}: {r.algorithm} {r.message}; length {r.length * sp.cell_size_m:.1f} m, "
              f"{r.turns} turns, cost {r.cost:.1f}, {r.expanded_nodes} expanded nodes, "
              f"{r.evaluations} evaluations, {r.elapsed_s:.3f} s")
        if sp.smooth is not None:
            print(f"  smoothed: {len(sp.smooth.waypoints_enu_m)} mission waypoints, "
                  f"{sp.smooth.length_m:.1f} m, collision-free: {sp.smooth.collision_free}")
        if mission is not None:
            from uavnav.cli.listing import mission_summary

            print(f"  mission: {args.mission}, {mission_summary(mission)}; fly it with "
                  f"`uavnav upload {args.mission} --connect URL`")
    return 0 if r.reached else 1
