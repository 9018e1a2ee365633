"""``uavnav show``: load a scenario, build its world, draw it and/or summarise it."""

from __future__ import annotations

import argparse
import json
import math
from typing import Any

from uavnav.cli.checks import check_seed
from uavnav.errors import ConfigError
from uavnav.world.scenario import load_scenario, resolve_scenario_path
from uavnav.world.state import World


def register(sub: argparse._SubParsersAction) -> None:
    """Add this area's subcommands to the ``uavnav`` parser."""
    p = sub.add_parser("show", help="draw a scenario's world in 3D (PNG) and summarise it",
                       description="Load SCENARIO (a .toml file, or the name of a shipped one such as "
                                   "map5), build its world from the seed and draw it as in the paper.")
    p.add_argument("scenario", metavar="SCENARIO", help="scenario file or shipped name (map1 .. map5, ...)")
    p.add_argument("--out", metavar="PNG", help="write the picture here (without it: summary only)")
    p.add_argument("--seed", type=int, help="world seed (default: the scenario's)")
    p.add_argument("--time", dest="time_s", type=float, default=0.0, metavar="S",
                   help="draw the world as it is after S seconds (default 0)")
    p.add_argument("--all-fro", action="store_true", help="also draw FRO cubes that appear later")
    p.add_argument("--json", action="store_true", help="print the summary as JSON")
    p.set_defaults(func=cmd_show)


def summary(world: World) -> dict[str, Any]:
    """Machine-readable description of a built world (what ``show --json`` prints)."""
    s = world.scenario
    g = world.grid
    targets = []
    for t in world.target_states():
        lat, lon, alt = world.enu_to_lla(t.pos_enu_m)
        targets.append({"id": t.id, "kind": t.kind, "present": t.present,
                        "pos_enu_m": [round(float(v), 3) for v in t.pos_enu_m],
                        "lat_deg": float(lat), "lon_deg": float(lon), "alt_m": round(float(alt), 3)})
    return {
        "name": s.name, "source": s.source, "seed": world.seed, "time_s": world.time_s,
        "size_cells": list(g.size_cells), "cell_size_m": g.cell_size_m,
        "origin": {"lat_deg": g.origin.lat_deg, "lon_deg": g.origin.lon_deg, "alt_m": g.origin.alt_m},
        "uav": {"start_cell": list(s.uav.start_cell), "speed_m_s": s.uav.speed_m_s,
                "sensor_radius_m": s.uav.sensor_radius_m, "capture_radius_m": s.uav.capture_radius_m},
        "vehicles": [{"start_cell": list(u.start_cell), "flavour": u.flavour, "speed_m_s": u.speed_m_s,
                      "sensor_radius_m": u.sensor_radius_m} for u in s.uavs],
        "min_separation_m": s.fleet.min_separation_m,
        "planner": {"algorithm": s.planner.algorithm, "params": s.planner.params,
                    "k1": s.planner.k1, "k2": s.planner.k2, "k3": s.planner.k3},
        "obstacles": {
            "fio": len(world.fio), "fill_blocks": len(world.fill_blocks), "fro_cubes": len(world.fro),
            "fro_appeared": len(world.fro_appeared), "dynamic": len(world.dynamic),
            "fro_fraction": round(world.fro_fraction(), 5),
            "static_fraction_all": round(float(world.static_all.mean()), 5),
            "occupied_fraction_now": round(float(world.occupancy.mean()), 5),
        },
        "pyramid_levels": [list(lv.shape) for lv in world.pyramid.levels],
        "targets": targets,
    }


def cmd_show(args: argparse.Namespace) -> int:
    from uavnav.output_paths import check_picture_file

    check_picture_file(args.out, "--out")
    check_seed(args.seed)
    if not math.isfinite(args.time_s) or args.time_s < 0:
        raise ConfigError(f"{args.time_s!r}", source="<args>", field="--time", expected="a time >= 0 s")
    scenario = load_scenario(resolve_scenario_path(args.scenario))
    if args.time_s > scenario.time_budget_s:
        raise ConfigError(f"{args.time_s} s is beyond the scenario's time budget", source="<args>",
                          field="--time", expected=f"0 <= S <= time_budget_s = {scenario.time_budget_s}")
    world = scenario.build_world(args.seed)
    if args.time_s > 0:
        world.step(args.time_s)
    info = summary(world)
    if args.out:
        from uavnav.viz import save_world_png

        info["png"] = str(save_world_png(world, args.out, show_future_fro=args.all_fro))
    if args.json:
        print(json.dumps(info, indent=2))
    elif not args.quiet:
        o = info["obstacles"]
        print(f"{info['name']}: {'x'.join(map(str, info['size_cells']))} cells of {info['cell_size_m']} m, "
              f"seed {info['seed']}, t = {info['time_s']:.1f} s")
        print(f"  obstacles: {o['fio']} FIO, {o['fill_blocks']} random blocks, {o['fro_cubes']} FRO cubes "
              f"({o['fro_fraction']:.1%} of nodes, {o['fro_appeared']} present), {o['dynamic']} dynamic; "
              f"static {o['static_fraction_all']:.1%}, occupied now {o['occupied_fraction_now']:.1%}")
        for t in info["targets"]:
            print(f"  target {t['id']} ({t['kind']}{'' if t['present'] else ', absent now'}): "
                  f"ENU {t['pos_enu_m']} m")
        if "png" in info:
            print(f"  picture: {info['png']}")
    return 0
