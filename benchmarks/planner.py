"""Planner benchmark: the paper's Experiments 1 and 2, the length target, scaling, and repair time.

    python benchmarks/planner.py --seeds 10 --workers 2 --out bench-out

writes CSVs (one row per run, and the summaries) into ``--out`` and prints Markdown tables (the ones
in README "Planning"). Everything goes through the same tasks as ``uavnav bench``
(:mod:`uavnav.bench.experiments`). Times are wall-clock medians on a shared machine: compare them
with the A* times measured in the same run, not across machines.

Parts (``--parts``, default all):

* ``paper``   — Experiment 1 (Map1–Map5) and 2 (Map 5 at 30/25/20 %): six planners + A*, with the
  scenario files' cost constants (k1 per metre, k2 per radian of turning, k3 per metre left).
* ``length``  — hGSO and A* with the length-oriented weights of ``plan()``'s defaults (k2 = 0.5 per
  radian in cell units), the setting of the "length ≤ 1.10 × A*" target.
* ``scaling`` — hGSO and A* on Map 5 (and Map 5 at 20 %) at 64³, 128³ and 256³ (every cell position
  and obstacle size scaled); time ratios against the cell ratio.
* ``repair``  — plan with hGSO, drop a 3×3×3 block on the middle of the longest leg, time ``replan``.
"""

from __future__ import annotations

import argparse
import csv
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from uavnav.bench.experiments import (  # noqa: E402
    EXPERIMENTS,
    SWARM,
    Task,
    repair_task,
    run_all,
    summarize,
    tasks_for,
)

LENGTH_WEIGHTS = (("k1", 1.0), ("k2", 0.5), ("k3", 2.0))


def write_csv(path: Path, rows: list[dict[str, Any]]) -> None:
    if rows:
        with path.open("w", newline="") as f:
            w = csv.DictWriter(f, fieldnames=list(rows[0]))
            w.writeheader()
            w.writerows(rows)


def progress(total: int, label: str):
    done = {"n": 0, "t0": time.perf_counter()}

    def tick(_row: dict[str, Any]) -> None:
        done["n"] += 1
        if done["n"] % 10 == 0 or done["n"] == total:
            print(f"  {label}: {done['n']}/{total} ({time.perf_counter() - done['t0']:.0f} s)",
                  file=sys.stderr, flush=True)

    return tick


def md_table(summary: list[dict[str, Any]], scenarios: tuple[str, ...]) -> str:
    head = ("| map | planner | success | time [s] (IQR) | expanded nodes | evaluations | cost (IQR) | "
            "length / A* (max) | turns |")
    lines = [head, "|" + "---|" * 9]
    for s in summary:
        if s["scenario"] not in scenarios:
            continue
        ratio = "-" if np.isnan(s["length_vs_astar"]) else (
            f"{s['length_vs_astar']:.3f} ({s['length_vs_astar_max']:.3f})")
        turns = "-" if np.isnan(s["turns"]) else f"{s['turns']:.0f}"
        lines.append(f"| {s['scenario']} | {s['algorithm']} | {s['success']:.0%} | {s['time_s']:.3f} "
                     f"({s['time_iqr_s']:.3f}) | {s['expanded_nodes']:.0f} | {s['evaluations']:.0f} | "
                     f"{s['cost']:.1f} ({s['cost_iqr']:.1f}) | {ratio} | {turns} |")
    return "\n".join(lines)


def part_paper(args: argparse.Namespace, out: Path) -> None:
    tasks = tasks_for(("exp1", "exp2"), (*SWARM, "astar"), args.seeds)
    rows = run_all(tasks, workers=args.workers, progress=progress(len(tasks), "paper"))
    write_csv(out / "paper_runs.csv", rows)
    summary = summarize(rows)
    write_csv(out / "paper_summary.csv", summary)
    print("\n### Experiment 1 (Map1–Map5)\n")
    print(md_table(summary, EXPERIMENTS["exp1"]))
    print("\n### Experiment 2 (Map 5 at 30 / 25 / 20 %)\n")
    print(md_table(summary, EXPERIMENTS["exp2"]))
    # Which planner has the lowest median cost on each map (the paper's claim: hGSO in most cases).
    print("\nLowest median cost per map:")
    for m in (*EXPERIMENTS["exp1"], *EXPERIMENTS["exp2"]):
        ss = [s for s in summary if s["scenario"] == m and s["algorithm"] in SWARM and s["success"] > 0]
        best = min(ss, key=lambda s: s["cost"])
        hgso = next(s["cost"] for s in ss if s["algorithm"] == "hgso")
        print(f"  {m}: {best['algorithm']} ({best['cost']:.1f}); hgso {hgso:.1f}")


def part_length(args: argparse.Namespace, out: Path) -> None:
    tasks = [Task(m, a, s, 1, LENGTH_WEIGHTS) for m in (*EXPERIMENTS["exp1"], *EXPERIMENTS["exp2"])
             for a in ("hgso", "astar") for s in range(args.seeds)]
    rows = run_all(tasks, workers=args.workers, progress=progress(len(tasks), "length"))
    write_csv(out / "length_runs.csv", rows)
    summary = summarize(rows)
    write_csv(out / "length_summary.csv", summary)
    print("\n### Length target (plan() default weights)\n")
    print(md_table(summary, (*EXPERIMENTS["exp1"], *EXPERIMENTS["exp2"])))


def part_scaling(args: argparse.Namespace, out: Path) -> None:
    rows = []
    for scale in (1, 2, 4):
        seeds = args.seeds if scale < 4 else max(2, args.seeds // 3)
        for m in ("map5", "map5_density20"):
            tasks = [Task(m, "hgso", s, scale) for s in range(seeds)]
            tasks += [Task(m, "astar", s, scale) for s in range(min(seeds, 2 if scale == 4 else seeds))]
            tick = progress(len(tasks), f"scaling x{scale} {m}")
            rows += run_all(tasks, workers=args.workers, progress=tick)
    write_csv(out / "scaling_runs.csv", rows)
    summary = summarize(rows)
    write_csv(out / "scaling_summary.csv", summary)
    print("\n### Scaling (hGSO and A*, time medians)\n")
    print("| map | cells | hGSO time [s] | ratio vs 64³ | cells ratio | A* time [s] | hGSO success | "
          "hGSO length / A* |")
    print("|---|---|---|---|---|---|---|---|")
    base: dict[str, float] = {}
    for s in summary:
        if s["algorithm"] != "hgso":
            continue
        m, _, size = s["scenario"].partition("@")
        size = size or "64"
        cells = int(size) ** 3
        base.setdefault(m, s["time_s"]) if size == "64" else None
        a = next((x for x in summary if x["scenario"] == s["scenario"] and x["algorithm"] == "astar"), None)
        ratio = s["time_s"] / base[m] if m in base else float("nan")
        print(f"| {m} | {size}³ | {s['time_s']:.3f} | {ratio:.1f} | {cells / 64**3:.0f} | "
              f"{a['time_s'] if a else float('nan'):.2f} | {s['success']:.0%} | {s['length_vs_astar']:.3f} |")


def part_repair(args: argparse.Namespace, out: Path) -> None:
    maps = (*EXPERIMENTS["exp1"], *EXPERIMENTS["exp2"])
    tasks = [Task(m, "hgso", s) for m in maps for s in range(args.seeds)]
    rows = run_all(tasks, workers=args.workers, fn=repair_task, progress=progress(len(tasks), "repair"))
    write_csv(out / "repair_runs.csv", rows)
    print("\n### Repair after one new obstacle on the path (hGSO)\n")
    print("| map | success | repair time median [s] | max [s] | evaluations | first plan [s] |")
    print("|---|---|---|---|---|---|")
    for m in maps:
        rs = [r for r in rows if r["scenario"] == m]
        ok = np.mean([r["reached"] and r["collision_free"] for r in rs])
        t = [r["repair_s"] for r in rs]
        evals = np.median([r["evaluations"] for r in rs])
        first = np.median([r["first_s"] for r in rs])
        print(f"| {m} | {ok:.0%} | {np.median(t):.4f} | {np.max(t):.4f} | {evals:.0f} | {first:.3f} |")
    allt = [r["repair_s"] for r in rows]
    print(f"\nall maps: median {np.median(allt):.4f} s, 90th percentile {np.quantile(allt, 0.9):.4f} s, "
          f"max {np.max(allt):.4f} s")


PARTS = {"paper": part_paper, "length": part_length, "scaling": part_scaling, "repair": part_repair}


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, default=10)
    ap.add_argument("--workers", type=int, default=1)
    ap.add_argument("--parts", default=",".join(PARTS))
    ap.add_argument("--out", default="bench-out", help="directory for the CSVs (not committed)")
    args = ap.parse_args()
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    for name in args.parts.split(","):
        PARTS[name.strip()](args, out)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
