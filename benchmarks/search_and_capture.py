"""Benchmark of the closed loop: ``uavnav demo``'s scenario over many world seeds on the bundled mock.

    python benchmarks/search_and_capture.py --seeds 20 [--speedup 10] [--algo hgso] [--csv out.csv]
                                            [--reports-dir DIR]

Per seed: targets captured, world time to the last capture, wall time of the whole run (mock start to
report), minimum distance of the reported track to static obstacles (all, and those known for >= 5 s)
against the safety margin, tracker RMSE per target kind against the sensor sigma, mean OSPA. With
``--reports-dir`` the report.json of every run that did not capture everything or broke the margin is
kept there (events, given-up tracks, where the least distance was), to trace it. Runs are
sequential: the wall time is what one `uavnav demo` takes on this machine (2 cores shared with other
work, so it is noisy — medians are reported).
"""

from __future__ import annotations

import argparse
import csv
import json
import statistics
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from rich.console import Console
from rich.table import Table

from uavnav.runner.loop import RunOptions
from uavnav.runner.session import run_session
from uavnav.world.scenario import load_scenario, resolve_scenario_path


def one(scenario, seed: int, speedup: float, algo: str | None, reports_dir: Path | None = None) -> dict:
    t0 = time.perf_counter()
    out = run_session(scenario, speedup=speedup, options=RunOptions(seed=seed, algorithm=algo), picture=False)
    wall = time.perf_counter() - t0
    r = out.report
    tot = r.get("totals", {})
    kept = tot.get("min_known_obstacle_distance_m")
    if reports_dir is not None and (r["status"] != "completed" or
                                    (kept is not None and kept < scenario.uav.safety_margin_m)):
        reports_dir.mkdir(parents=True, exist_ok=True)
        (reports_dir / f"seed_{seed}.json").write_text(json.dumps(r, indent=1, default=str))
    kinds = tot.get("tracker_rmse_by_kind_m", {})
    return {
        "seed": seed, "status": r["status"], "captured": tot.get("captured", 0),
        "targets": tot.get("targets", 0),
        "sim_time_s": r.get("sim_time_s"), "wall_s": round(wall, 2),
        "min_obstacle_m": tot.get("min_obstacle_distance_m"),
        "min_known_obstacle_m": tot.get("min_known_obstacle_distance_m"),
        "rmse_static_m": kinds.get("static"), "rmse_moving_m": kinds.get("moving"),
        "rmse_time_varying_m": kinds.get("time_varying"), "rmse_all_m": tot.get("tracker_rmse_m"),
        "ospa_m": tot.get("ospa_mean_m"), "replans": tot.get("replans"), "uploads": tot.get("uploads"),
        "path_length_m": tot.get("path_length_m"),
        # the referee is blind between two reports: a long silence makes a kept margin less certain
        "max_report_gap_s": tot.get("max_report_gap_s"), "plan_world_s": tot.get("plan_world_s"),
    }


def _med(rows: list[dict], key: str) -> float | None:
    vals = [r[key] for r in rows if r[key] is not None]
    return statistics.median(vals) if vals else None


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--scenario", default="search_and_capture")
    ap.add_argument("--seeds", type=int, default=20)
    ap.add_argument("--first-seed", type=int, default=1)
    ap.add_argument("--speedup", type=float, default=10.0)
    ap.add_argument("--algo", default=None)
    ap.add_argument("--csv", type=Path)
    ap.add_argument("--reports-dir", type=Path)
    args = ap.parse_args()
    sc = load_scenario(resolve_scenario_path(args.scenario))
    con = Console()
    rows = []
    for seed in range(args.first_seed, args.first_seed + args.seeds):
        row = one(sc, seed, args.speedup, args.algo, args.reports_dir)
        rows.append(row)
        con.print(row)
    if args.csv:
        with args.csv.open("w", newline="") as f:
            w = csv.DictWriter(f, fieldnames=list(rows[0]))
            w.writeheader()
            w.writerows(rows)
    margin, sigma = sc.uav.safety_margin_m, sc.uav.sensor_noise_sigma_m
    n_t = sum(r["targets"] for r in rows)
    n_c = sum(r["captured"] for r in rows)
    algo = args.algo or sc.planner.algorithm
    t = Table(title=f"{sc.name}: {len(rows)} seeds, speed-up {args.speedup:g}, {algo}")
    t.add_column("measure")
    t.add_column("value")
    t.add_column("target")
    t.add_row("targets captured", f"{n_c}/{n_t} ({100 * n_c / max(n_t, 1):.0f} %); runs with all: "
              f"{sum(r['status'] == 'completed' for r in rows)}/{len(rows)}", "100 %")
    mins = [r["min_obstacle_m"] for r in rows if r["min_obstacle_m"] is not None]
    kmins = [r["min_known_obstacle_m"] for r in rows if r["min_known_obstacle_m"] is not None]
    t.add_row("min distance to static obstacles (median / worst)",
              f"{statistics.median(mins):.2f} / {min(mins):.2f} m; runs >= margin: "
              f"{sum(m >= margin for m in mins)}/{len(mins)}", f">= {margin} m")
    t.add_row("... to obstacles known >= 5 s (median / worst)",
              f"{statistics.median(kmins):.2f} / {min(kmins):.2f} m; runs >= margin: "
              f"{sum(m >= margin for m in kmins)}/{len(kmins)}", f">= {margin} m")
    for k in ("static", "moving", "time_varying"):
        med = _med(rows, f"rmse_{k}_m")
        t.add_row(f"tracker RMSE, {k} (median)",
                  "-" if med is None else f"{med:.2f} m = {med / sigma:.2f} sigma",
                  "<= 0.5 sigma (CV targets)" if k == "static" else "")
    t.add_row("OSPA c=10 m p=2 (median of run means)", f"{_med(rows, 'ospa_m'):.2f} m", "reported")
    walls = [r["wall_s"] for r in rows]
    t.add_row("wall time per run (median / max)", f"{statistics.median(walls):.1f} / {max(walls):.1f} s",
              "<= 60 s")
    t.add_row("world time to finish (median)", f"{_med(rows, 'sim_time_s'):.0f} s", "")
    con.print(t)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
