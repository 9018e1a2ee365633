"""Benchmark of the closed loop: many world seeds of a scenario on the bundled mock, in lockstep.

    python benchmarks/search_and_capture.py [--scenarios search_and_capture map5] [--seeds 100]
        [--first-seed 1] [--flavour ardupilot|px4] [--jobs N | --ray] [--algo hgso] [--out DIR]

In lockstep a run is a function of (scenario, seed, options), so every figure is reproducible: a run
that misses a target or the safety margin keeps its report.json in ``DIR/misses/`` and replays with
``uavnav run --replay DIR/misses/<scenario>_seed<N>.json``. Runs go in parallel, ``--jobs`` local
processes (each run starts its own mock) or Ray tasks with ``--ray``.

Per run: targets captured, world time to each capture, flown length, closest approach to static
obstacles (all, and those known for >= 5 s) and to dynamic ones, tracker RMSE and mean OSPA, plans,
replans, the planning time (world seconds, modelled) and wall seconds. The table gives medians and the
worst; rows go to ``DIR/runs.csv`` as they finish, so a stopped benchmark keeps what it did.
"""

from __future__ import annotations

import argparse
import csv
import json
import os
import statistics
import sys
import time
from concurrent.futures import ProcessPoolExecutor, as_completed
from pathlib import Path
from typing import Any

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

COLUMNS = ["scenario", "flavour", "seed", "status", "captured", "targets", "sim_time_s", "last_capture_s",
           "capture_times_s", "path_length_m", "min_obstacle_m", "min_known_obstacle_m",
           "min_dynamic_obstacle_m", "margin_m", "rmse_m", "ospa_m", "plans", "replans", "plan_world_s",
           "plan_wall_s", "wall_s"]


def one(scenario_name: str, seed: int, algo: str | None, misses_dir: str | None,
        flavour: str = "ardupilot") -> dict[str, Any]:
    """One lockstep run; the row of the table (and the report kept if it missed)."""
    from uavnav.runner.options import RunOptions
    from uavnav.runner.session import run_session
    from uavnav.world.scenario import load_scenario, resolve_scenario_path

    sc = load_scenario(resolve_scenario_path(scenario_name))
    for _attempt in range(3):       # a mock that did not start (a starved machine) is not a result
        t0 = time.perf_counter()
        out = run_session(sc, options=RunOptions(seed=seed, algorithm=algo, flavour=flavour), picture=False,
                          lockstep=True)
        wall = time.perf_counter() - t0
        if out.result is not None:
            break
    r = out.report
    tot = r.get("totals") or {}
    caps = [g["capture_time_s"] for g in r.get("targets", []) if g["captured"]]
    row = {
        "scenario": scenario_name, "flavour": flavour, "seed": seed, "status": r["status"],
        "captured": tot.get("captured", 0),
        "targets": tot.get("targets", len(sc.targets)), "sim_time_s": r.get("sim_time_s"),
        "last_capture_s": max(caps) if len(caps) == len(sc.targets) and caps else None,
        "capture_times_s": " ".join(f"{c:.1f}" for c in caps),
        "path_length_m": tot.get("path_length_m"), "min_obstacle_m": tot.get("min_obstacle_distance_m"),
        "min_known_obstacle_m": tot.get("min_known_obstacle_distance_m"),
        "min_dynamic_obstacle_m": tot.get("min_dynamic_obstacle_distance_m"),
        "margin_m": sc.uav.safety_margin_m, "rmse_m": tot.get("tracker_rmse_m"),
        "ospa_m": tot.get("ospa_mean_m"), "plans": tot.get("plans"), "replans": tot.get("replans"),
        "plan_world_s": tot.get("plan_world_s"), "plan_wall_s": (r.get("wall") or {}).get("plan_s"),
        "wall_s": round(wall, 2),
    }
    missed = row["captured"] < row["targets"] or _margin_broken(row) or _contact(row)
    if misses_dir is not None and missed:
        d = Path(misses_dir)
        d.mkdir(parents=True, exist_ok=True)
        (d / f"{scenario_name}_seed{seed}.json").write_text(json.dumps(r, indent=1) + "\n")
    return row


def _margin_broken(row: dict) -> bool:
    """The margin to a static obstacle known for >= 5 s broken (the loop's promise: docs/runner.md)."""
    return row["min_known_obstacle_m"] is not None and row["min_known_obstacle_m"] < row["margin_m"]


def _contact(row: dict) -> bool:
    """Any static obstacle touched, however new."""
    return row["min_obstacle_m"] is not None and row["min_obstacle_m"] <= 0.0


def _stats(rows: list[dict], key: str, worst: str) -> str:
    vals = [r[key] for r in rows if r[key] is not None]
    if not vals:
        return "-"
    w = max(vals) if worst == "max" else min(vals)
    return f"{statistics.median(vals):.2f} / {w:.2f}"


def table(rows: list[dict]) -> str:
    """The Markdown table of the benchmark (one column per scenario)."""
    names = sorted({r["scenario"] for r in rows}, key=lambda n: [r["scenario"] for r in rows].index(n))
    by = {n: [r for r in rows if r["scenario"] == n] for n in names}
    lines = ["| measure (median / worst) | " + " | ".join(names) + " |",
             "|---|" + "---|" * len(names)]

    def add(label: str, f: Any) -> None:
        lines.append(f"| {label} | " + " | ".join(f(by[n]) for n in names) + " |")

    add("runs", lambda rs: str(len(rs)))
    add("targets captured", lambda rs: f"{sum(r['captured'] for r in rs)} / {sum(r['targets'] for r in rs)}; "
        f"all in {sum(r['captured'] == r['targets'] for r in rs)} / {len(rs)} runs")
    add("margin kept (static obstacles)", lambda rs: f"{sum(r['status'] != 'unsafe' for r in rs)} / "
        f"{len(rs)} (margin {rs[0]['margin_m']:g} m)")
    add("margin kept (static, known >= 5 s)",
        lambda rs: f"{sum(not _margin_broken(r) for r in rs)} / {len(rs)}")
    add("no contact with any obstacle", lambda rs: f"{sum(not _contact(r) for r in rs)} / {len(rs)}")
    add("world time to the last capture [s]", lambda rs: _stats(rs, "last_capture_s", "max"))
    add("flown length [m]", lambda rs: _stats(rs, "path_length_m", "max"))
    add("closest approach, static obstacles [m]", lambda rs: _stats(rs, "min_obstacle_m", "min"))
    add("... obstacles known >= 5 s [m]", lambda rs: _stats(rs, "min_known_obstacle_m", "min"))
    add("... dynamic obstacles [m]", lambda rs: _stats(rs, "min_dynamic_obstacle_m", "min"))
    add("tracker RMSE [m]", lambda rs: _stats(rs, "rmse_m", "max"))
    add("mean OSPA, c = 10 m [m]", lambda rs: _stats(rs, "ospa_m", "max"))
    add("plans / replans per run", lambda rs: f"{statistics.median(r['plans'] or 0 for r in rs):.0f} / "
        f"{statistics.median(r['replans'] or 0 for r in rs):.0f}")
    add("planning per plan, world (modelled) [s]", lambda rs: _per_plan(rs, "plan_world_s"))
    add("planning per plan, wall [s]", lambda rs: _per_plan(rs, "plan_wall_s"))
    add("wall time per run [s]", lambda rs: _stats(rs, "wall_s", "max"))
    return "\n".join(lines)


def _per_plan(rows: list[dict], key: str) -> str:
    vals = [r[key] / r["plans"] for r in rows if r[key] is not None and r["plans"]]
    return f"{statistics.median(vals):.2f} / {max(vals):.2f}" if vals else "-"


def _resumed(path: Path) -> list[dict]:
    """The rows of an earlier runs.csv, typed as the table wants them."""
    ints = {"seed", "captured", "targets", "plans", "replans"}
    out = []
    with path.open() as f:
        for r in csv.DictReader(f):
            out.append({k: (None if v == "" else int(v) if k in ints else
                            v if k in ("scenario", "flavour", "status", "capture_times_s") else float(v))
                        for k, v in r.items()})
    return out


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--scenarios", nargs="+", default=["search_and_capture", "map5"])
    ap.add_argument("--seeds", type=int, default=100)
    ap.add_argument("--first-seed", type=int, default=1)
    # A lockstep run is two processes taking turns (the loop waits while the mock steps, and the other
    # way round), so one run never keeps a core busy: one process more than the cores fills the gaps
    # (2 cores, 100 seeds of search_and_capture: 644 s with 2, 493 s with 3, the same table)
    ap.add_argument("--jobs", type=int, default=(os.cpu_count() or 1) + 1,
                    help="local processes (default: the cores + 1)")
    ap.add_argument("--ray", action="store_true", help="run the seeds as Ray tasks instead")
    ap.add_argument("--algo", default=None)
    ap.add_argument("--flavour", "--flavor", choices=("ardupilot", "px4"), default="ardupilot",
                    help="the bundled mock's autopilot flavour (and the loop's braking model)")
    ap.add_argument("--out", type=Path, default=Path("bench_out/search_and_capture"))
    ap.add_argument("--resume", type=Path, metavar="CSV",
                    help="keep the rows of an earlier runs.csv (same code: lockstep runs do not change) and "
                         "run only the rest")
    args = ap.parse_args()
    args.out.mkdir(parents=True, exist_ok=True)
    misses = str(args.out / "misses")
    rows: list[dict] = _resumed(args.resume) if args.resume else []
    done_keys = {(r["scenario"], int(r["seed"])) for r in rows}
    jobs = [(n, s) for s in range(args.first_seed, args.first_seed + args.seeds) for n in args.scenarios
            if (n, s) not in done_keys]
    t0 = time.perf_counter()
    with (args.out / "runs.csv").open("w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=COLUMNS)
        w.writeheader()
        w.writerows(rows)

        def done(row: dict) -> None:
            rows.append(row)
            w.writerow(row)
            f.flush()
            print(f"[{len(rows)}/{len(jobs)} {time.perf_counter() - t0:6.0f} s] {row['scenario']} seed "
                  f"{row['seed']}: {row['status']}, {row['captured']}/{row['targets']}, min "
                  f"{row['min_obstacle_m']} m (known {row['min_known_obstacle_m']} m), {row['wall_s']} s",
                  flush=True)

        if args.ray:
            import ray

            ray.init(num_cpus=args.jobs, include_dashboard=False, log_to_driver=False)
            remote = ray.remote(one)
            pending = [remote.remote(n, s, args.algo, misses, args.flavour) for n, s in jobs]
            while pending:
                ready, pending = ray.wait(pending)
                for ref in ready:
                    done(ray.get(ref))
        else:
            with ProcessPoolExecutor(max_workers=args.jobs) as pool:
                futs = [pool.submit(one, n, s, args.algo, misses, args.flavour) for n, s in jobs]
                for fut in as_completed(futs):
                    done(fut.result())
    rows.sort(key=lambda r: (args.scenarios.index(r["scenario"]), r["seed"]))
    text = table(rows)
    (args.out / "table.md").write_text(text + "\n")
    print(text)
    print(f"{len(rows)} runs in {time.perf_counter() - t0:.0f} s wall with {args.jobs} processes")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
