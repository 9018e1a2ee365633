"""``uavnav plan`` (one scenario -> plan.json / plan.png) and ``uavnav bench`` (the paper's experiments)."""

from __future__ import annotations

import argparse
import json
from pathlib import Path
from typing import Any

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
    p.add_argument("--out", metavar="JSON", help="write the plan here")
    p.add_argument("--png", metavar="PNG", help="draw the world with the smoothed path here")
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
    from uavnav.output_paths import check_output_file
    from uavnav.planner_limits import check_planner_params

    check_output_file(args.out, "--out")
    check_output_file(args.png, "--png")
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


def cmd_plan(args: argparse.Namespace) -> int:
    from uavnav.planning.api import plan_scenario
    from uavnav.world.scenario import load_scenario, resolve_scenario_path

    params = _checked_args(args)
    scenario = load_scenario(resolve_scenario_path(args.scenario))
    world = scenario.build_world(args.seed)
    sp = plan_scenario(scenario, world=world, algorithm=args.algo, seed=args.seed, **params)
    doc = plan_document(sp)
    if args.out:
        Path(args.out).write_text(json.dumps(doc, indent=1))
    if args.png:
        from uavnav.viz import save_world_png

        paths = {f"{sp.result.algorithm} (raw)": sp.result.path * sp.cell_size_m}
        if sp.smooth is not None:
            paths["smoothed"] = sp.smooth.curve_enu_m
        save_world_png(world, args.png, paths=paths,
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
    return 0 if r.reached else 1
