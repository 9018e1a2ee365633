"""``uavnav bench``: run the paper's experiments and print/write the tables."""

from __future__ import annotations

import argparse
import csv
import json
import math
import sys
from pathlib import Path
from typing import Any

from uavnav.errors import ConfigError

COLUMNS = (
    ("success", "success", "{:.0%}"), ("time_s", "time [s]", "{:.3f}"),
    ("time_iqr_s", "time IQR", "{:.3f}"), ("expanded_nodes", "expanded", "{:.0f}"),
    ("evaluations", "evals", "{:.0f}"), ("cost", "cost", "{:.1f}"), ("cost_iqr", "cost IQR", "{:.1f}"),
    ("length_vs_astar", "len/A*", "{:.3f}"), ("length_vs_astar_max", "len/A* max", "{:.3f}"),
    ("turns", "turns", "{:.0f}"),
)


def register_bench(sub: argparse._SubParsersAction) -> None:
    from uavnav.bench.experiments import EXPERIMENTS, SWARM

    p = sub.add_parser("bench", help="run the paper's planner experiments (tables, CSV)",
                       description="Experiment 1 (exp1: Map1-Map5) and 2 (exp2: Map 5 at 30/25/20 %) over "
                                   "N seeds for each planner, with A* as the reference for length.")
    p.add_argument("experiments", nargs="*", default=["exp1", "exp2"], metavar="EXP",
                   help=f"{', '.join(EXPERIMENTS)} or scenario names/files (default: both experiments)")
    p.add_argument("--algos", default=",".join((*SWARM, "astar")),
                   help="comma-separated planners (default: all six and astar)")
    p.add_argument("--seeds", type=int, default=5, help="seeds per map and planner (default 5)")
    p.add_argument("--scale", type=int, default=1, help="grid scale factor: 2 -> 128³, 4 -> 256³")
    p.add_argument("--workers", type=int, default=1, help="local worker processes (default 1)")
    p.add_argument("--ray", metavar="ADDRESS", help="run on Ray: 'auto', 'local' or a cluster address")
    p.add_argument("--repair", action="store_true", help="measure repair after a new obstacle instead")
    p.add_argument("--csv", metavar="FILE", help="write one row per run here")
    p.add_argument("--summary-csv", metavar="FILE", help="write the summary table here")
    p.add_argument("--json", action="store_true", help="print the summary as JSON")
    p.set_defaults(func=cmd_bench)


def _check(args: argparse.Namespace) -> list[str]:
    from uavnav.planning.api import ALGORITHMS

    algos = [a.strip() for a in args.algos.split(",") if a.strip()]
    bad = [a for a in algos if a not in ALGORITHMS]
    if bad or not algos:
        raise ConfigError(f"unknown planner(s) {', '.join(bad) or '(none)'}", source="<args>",
                          field="--algos", expected=f"some of {', '.join(ALGORITHMS)}")
    for name, value, lo in (("--seeds", args.seeds, 1), ("--workers", args.workers, 1),
                            ("--scale", args.scale, 1)):
        if value < lo:
            raise ConfigError(f"{value}", source="<args>", field=name, expected=f"an integer >= {lo}")
    if args.repair and "astar" in algos:
        algos.remove("astar")
    return algos


def _fmt(v: Any, spec: str) -> str:
    return "-" if isinstance(v, float) and math.isnan(v) else spec.format(v)


def _write_csv(path: str, rows: list[dict[str, Any]]) -> None:
    if not rows:
        return
    with Path(path).open("w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=list(rows[0]))
        w.writeheader()
        w.writerows(rows)


def cmd_bench(args: argparse.Namespace) -> int:
    from rich.console import Console
    from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn
    from rich.table import Table

    from uavnav.bench.experiments import repair_task, run_all, run_task, summarize, tasks_for

    algos = _check(args)
    tasks = tasks_for(args.experiments, algos, args.seeds, args.scale)
    console = Console(stderr=True, quiet=args.quiet)
    with Progress(TextColumn("{task.description}"), BarColumn(), MofNCompleteColumn(), TimeElapsedColumn(),
                  console=console, transient=True) as bar:
        job = bar.add_task("planning" if not args.repair else "repairing", total=len(tasks))
        rows = run_all(tasks, workers=args.workers, ray_address=args.ray,
                       fn=repair_task if args.repair else run_task,
                       progress=lambda _row: bar.advance(job))
    if args.csv:
        _write_csv(args.csv, rows)
    if args.repair:
        summary = _repair_summary(rows)
        cols = (("success", "success", "{:.0%}"), ("repair_s", "repair [s]", "{:.4f}"),
                ("repair_max_s", "max [s]", "{:.4f}"), ("evaluations", "evals", "{:.0f}"))
    else:
        summary = summarize(rows)
        cols = COLUMNS
    if args.summary_csv:
        _write_csv(args.summary_csv, summary)
    if args.json:
        print(json.dumps(summary, indent=2))
        return 0
    table = Table(title="uavnav bench" + (" (repair after one new obstacle)" if args.repair else ""))
    table.add_column("map")
    table.add_column("planner")
    for _, head, _ in cols:
        table.add_column(head, justify="right")
    for s in summary:
        table.add_row(s["scenario"], s["algorithm"], *(_fmt(s[k], spec) for k, _, spec in cols))
    Console(quiet=args.quiet, width=None if sys.stdout.isatty() else 200).print(table)
    return 0


def _repair_summary(rows: list[dict[str, Any]]) -> list[dict[str, Any]]:
    import numpy as np

    groups: dict[tuple[str, str], list[dict[str, Any]]] = {}
    for r in rows:
        groups.setdefault((r["scenario"], r["algorithm"]), []).append(r)
    out = []
    for (scen, algo), rs in groups.items():
        t = [r["repair_s"] for r in rs]
        out.append({"scenario": scen, "algorithm": algo, "runs": len(rs),
                    "success": float(np.mean([r["reached"] and r["collision_free"] for r in rs])),
                    "repair_s": float(np.median(t)), "repair_max_s": float(np.max(t)),
                    "evaluations": float(np.median([r["evaluations"] for r in rs]))})
    return out
