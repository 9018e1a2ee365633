"""The closed loop on the real firmware: ``uavnav run SCENARIO --connect`` against ArduCopter SITL and PX4
SITL (SIH), each started by tests/autopilots.py in its own network namespace at speed-up 10.

    UAVNAV_ARDUPILOT_SITL=.../arducopter UAVNAV_PX4_SITL=.../start.sh \\
        python benchmarks/real_loop.py [--firmware px4 ardupilot] [--scenario search_and_capture]
                                       [--runs 1 | --seeds S ...] [--speedup 10] [--reports-dir DIR]

Per run: status, targets captured, minimum distance of the vehicle's reported track to obstacles known
for >= 5 s and to every static obstacle (against the safety margin), world time, wall time of the run
(vehicle start to report) and of the loop, plans and their wall time, uploads. One firmware at a time
(the machine has 2 cores), stopped by PID after each run.
"""

from __future__ import annotations

import argparse
import json
import statistics
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from rich.console import Console
from rich.table import Table

from tests import autopilots
from uavnav.runner.options import RunOptions
from uavnav.runner.session import run_session
from uavnav.world.scenario import load_scenario, resolve_scenario_path


def one(kind: str, scenario, speedup: float, reports_dir: Path | None, run: int,
        seed: int | None = None) -> dict:
    t0 = time.perf_counter()
    if kind == "px4":
        path = autopilots.px4_start_script()
        ap = autopilots.px4(path, speedup=speedup) if path else None
    else:
        path = autopilots.ardupilot_binary()
        ap = autopilots.ardupilot(path, speedup=speedup) if path else None
    if ap is None:
        env = autopilots.PX4_ENV if kind == "px4" else autopilots.ARDUPILOT_ENV
        raise SystemExit(f"{env} is not set: {autopilots.skip_reason(env)}")
    with autopilots.started(ap):
        out = ap.call(run_session, scenario, connect=ap.url, picture=False, options=RunOptions(seed=seed),
                      out_dir=None if reports_dir is None else reports_dir / f"{kind}_{run}")
    wall = time.perf_counter() - t0
    r = out.report
    tot = r.get("totals", {})
    return {
        "firmware": kind, "run": run, "seed": r.get("seed"), "status": r["status"],
        "captured": tot.get("captured", 0),
        "targets": tot.get("targets", len(scenario.targets)),
        "min_known_obstacle_m": tot.get("min_known_obstacle_distance_m"),
        "min_obstacle_m": tot.get("min_obstacle_distance_m"), "sim_time_s": r.get("sim_time_s"),
        "wall_s": round(wall, 1), "loop_wall_s": r.get("wall_time_s"), "plans": tot.get("plans"),
        "plan_world_s": tot.get("plan_world_s"), "uploads": tot.get("uploads"),
        "reports": tot.get("reports"), "message": r.get("message"),
    }


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--firmware", nargs="+", choices=("px4", "ardupilot"), default=["px4", "ardupilot"])
    ap.add_argument("--scenario", default="search_and_capture")
    ap.add_argument("--runs", type=int, default=1)
    ap.add_argument("--seeds", type=int, nargs="+", help="one run per world seed (instead of --runs runs "
                    "of the scenario's own seed)")
    ap.add_argument("--speedup", type=float, default=10.0)
    ap.add_argument("--reports-dir", type=Path, help="keep each run's report.json and last mission here")
    ap.add_argument("--json", type=Path, help="write the rows here")
    args = ap.parse_args()
    sc = load_scenario(resolve_scenario_path(args.scenario))
    con = Console()
    rows = []
    for kind in args.firmware:
        for run, seed in enumerate(args.seeds or [None] * args.runs):
            row = one(kind, sc, args.speedup, args.reports_dir, run, seed)
            rows.append(row)
            con.print(row)
    if args.json:
        args.json.write_text(json.dumps(rows, indent=1))
    margin = sc.uav.safety_margin_m
    t = Table(title=f"{sc.name} on the real firmware, speed-up {args.speedup:g}")
    for col in ("firmware", "runs", "all captured", "captured", "min known obstacle [m]",
                "min any obstacle [m]", "world s", "wall s (median / max)"):
        t.add_column(col)
    for kind in args.firmware:
        rs = [r for r in rows if r["firmware"] == kind]
        known = [r["min_known_obstacle_m"] for r in rs if r["min_known_obstacle_m"] is not None]
        anyo = [r["min_obstacle_m"] for r in rs if r["min_obstacle_m"] is not None]
        walls = [r["wall_s"] for r in rs]
        t.add_row(kind, str(len(rs)), f"{sum(r['captured'] == r['targets'] for r in rs)}/{len(rs)}",
                  f"{sum(r['captured'] for r in rs)}/{sum(r['targets'] for r in rs)}",
                  f"{min(known):.2f} (>= {margin}: {sum(k >= margin for k in known)}/{len(known)})"
                  if known else "-",
                  f"{min(anyo):.2f}" if anyo else "-",
                  f"{statistics.median(r['sim_time_s'] or 0 for r in rs):.0f}",
                  f"{statistics.median(walls):.0f} / {max(walls):.0f}")
    con.print(t)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
