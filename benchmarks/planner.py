"""Planner benchmark: every planner against Lazy Theta* and A* on the paper's map kinds; the paper's
Experiments 1 and 2, the length target, scaling and repair time.

    python benchmarks/planner.py            # the any-angle comparison (part "anyangle"), 10 seeds
    python benchmarks/planner.py --quick    # the same, 3 seeds (1 on 256³): a few minutes
    python benchmarks/planner.py --parts paper,length,scaling,repair --seeds 10 --workers 2

writes CSVs (one row per run, and the summaries) into ``--out`` and prints Markdown tables. Times are
medians on a shared machine: compare them with Lazy Theta* and A* measured in the same run, not across
machines. The any-angle table gives wall and CPU time (every planner is single-threaded; on a loaded
machine the CPU time is the steadier of the two), each the fastest of ``--repeats`` calls (default 3).

``anyangle`` (default): the worlds of ``uavnav bench`` (seed i builds the scenario's world from its seed
+ i, start = the UAV start, goal = the static target, t = 0) for the kinds empty (map1), FIO (map2),
FIO+FRO (map3), 20/25/30 % density (map5_density20/25/30) at 64³ and FIO+FRO at 256³ (map3 ×4). Every
planner runs with ``plan()``'s defaults (length-oriented weights k1 = 1, k2 = 0.5/rad, k3 = 2), and beside
them the plain numba Lazy Theta* and A* of ``benchmarks/planner_reference.py`` (the yardstick). Each
returned path is re-checked by an independent test (slab test of every leg against the closed cube of
every occupied cell near it). Length is given as a ratio to the shortest collision-free path known for
that world: Lazy Theta*'s path pulled taut (many tightening passes), or any planner's path if shorter —
an upper bound on the any-angle optimum, so the true ratios are at least these. Then ``replan`` after a
3×3×3 block dropped on the middle of the longest leg of hGSO's path (the ``repair`` part's change).

Other parts (``--parts``):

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
import itertools
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from planner_reference import astar_plain, lazy_theta_plain  # noqa: E402 (this script's folder)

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
ANYANGLE_KINDS = (("empty", "map1", 1), ("FIO", "map2", 1), ("FIO+FRO", "map3", 1),
                  ("20 %", "map5_density20", 1), ("25 %", "map5_density25", 1),
                  ("30 %", "map5_density30", 1), ("256³ FIO+FRO", "map3", 4))
ANYANGLE_PLANNERS = ("hgso", "hiwo", "hbbo", "gso", "iwo", "bbo", "astar", "theta")
PLAIN = {"plain theta": lazy_theta_plain, "plain astar": astar_plain}  # the yardstick, benchmarks/


def independent_free(occ: np.ndarray, path: np.ndarray) -> bool:
    """Strict collision check that shares no code with the planner: for every leg, the slab test
    against the closed cube [c − ½, c + ½]³ of every occupied cell in the leg's bounding box (± 1), and
    the grid's bounds (outside counts as occupied)."""
    path = np.asarray(path, dtype=float)
    hi_grid = np.asarray(occ.shape) - 0.5
    if np.any(path < -0.5) or np.any(path > hi_grid):
        return False
    if len(path) == 1:
        path = np.vstack([path, path])
    for a, b in itertools.pairwise(path):
        lo = np.maximum(np.floor(np.minimum(a, b)).astype(int) - 1, 0)
        hi = np.minimum(np.ceil(np.maximum(a, b)).astype(int) + 2, occ.shape)
        cells = np.argwhere(occ[lo[0]:hi[0], lo[1]:hi[1], lo[2]:hi[2]]) + lo
        if not len(cells):
            continue
        d = b - a
        t0 = np.zeros(len(cells))
        t1 = np.ones(len(cells))
        ok = np.ones(len(cells), dtype=bool)
        for ax in range(3):
            cmin, cmax = cells[:, ax] - 0.5, cells[:, ax] + 0.5
            if abs(d[ax]) < 1e-15:
                ok &= (a[ax] >= cmin) & (a[ax] <= cmax)
                continue
            ta, tb = (cmin - a[ax]) / d[ax], (cmax - a[ax]) / d[ax]
            t0 = np.maximum(t0, np.minimum(ta, tb))
            t1 = np.minimum(t1, np.maximum(ta, tb))
        if np.any(ok & (t0 <= t1)):
            return False
    return True


def block_on_longest_leg(occ: np.ndarray, path: np.ndarray, start: tuple[int, int, int],
                         goal: tuple[int, int, int]) -> np.ndarray:
    """A copy of ``occ`` with a 3×3×3 block dropped on the middle of the path's longest leg (the
    ``repair`` part's change; start and goal kept free)."""
    k = int(np.argmax(np.linalg.norm(np.diff(path, axis=0), axis=1)))
    mid = np.round(0.5 * (path[k] + path[k + 1])).astype(int)
    changed = occ.copy()
    changed[tuple(slice(max(0, c - 1), c + 2) for c in mid)] = True
    changed[start] = changed[goal] = False
    return changed


def _best_of(repeats: int, fn, *args, **kwargs) -> tuple[Any, float, float]:
    """``fn``'s result and its fastest wall and CPU time over ``repeats`` calls (the same result each time:
    every planner is deterministic). On a shared machine the fastest run is the one least disturbed by
    other jobs and by the order the planners run in."""
    best_t = best_cpu = float("inf")
    for _ in range(repeats):
        cpu0, t0 = time.process_time(), time.perf_counter()
        out = fn(*args, **kwargs)
        best_t = min(best_t, time.perf_counter() - t0)
        best_cpu = min(best_cpu, time.process_time() - cpu0)
    return out, best_t, best_cpu


def anyangle_world(kind: str, scenario: str, scale: int, seed: int, repeats: int = 1) -> list[dict[str, Any]]:
    """Every planner on one world, the reference length, and hGSO's replan after a new obstacle."""
    from uavnav.bench.experiments import load_task_world
    from uavnav.planning import plan, replan
    from uavnav.planning.shortcut import tighten
    from uavnav.planning.traversal import path_is_free

    _, occ, start, goal = load_task_world(Task(scenario, "theta", seed, scale))
    rows = []
    for algo in ANYANGLE_PLANNERS:
        res, wall, cpu = _best_of(repeats, plan, occ, start, goal, algorithm=algo, seed=seed)
        free = independent_free(occ, res.path)
        swarm = getattr(res, "swarm", None)
        rows.append({"kind": kind, "seed": seed, "algorithm": algo, "reached": bool(res.reached),
                     "free": free, "length": res.length, "time_s": wall, "cpu_s": cpu,
                     "cost": res.cost,
                     "evaluations": res.evaluations,
                     "seed_cost": getattr(swarm, "seed_cost", float("nan")),
                     "swarm_cost": getattr(swarm, "swarm_cost", float("nan")),
                     "swarm_evals": getattr(swarm, "evaluations", float("nan")), "_path": res.path})
    for name, search in PLAIN.items():
        (path, expanded), t, cpu = _best_of(repeats, search, occ, start, goal)
        ok = path is not None
        length = float(np.linalg.norm(np.diff(path, axis=0), axis=1).sum()) if ok else float("inf")
        rows.append({"kind": kind, "seed": seed, "algorithm": name, "reached": ok,
                     "free": ok and independent_free(occ, path), "length": length, "time_s": t, "cpu_s": cpu,
                     "cost": float("nan"), "evaluations": expanded, "seed_cost": float("nan"),
                     "swarm_cost": float("nan"), "swarm_evals": float("nan"),
                     "_path": path if ok else np.empty((0, 3))})
    theta = next(r for r in rows if r["algorithm"] == "theta")
    taut = tighten(occ, theta["_path"], passes=60) if theta["reached"] else None
    best = float(np.linalg.norm(np.diff(taut, axis=0), axis=1).sum()) if taut is not None and \
        path_is_free(occ, taut) else np.inf
    for r in rows:
        if r["reached"] and r["free"]:
            best = min(best, r["length"])
    hg = next(r for r in rows if r["algorithm"] == "hgso")
    rep_s, rep_cpu, rep_ok = float("nan"), float("nan"), False
    if hg["reached"] and len(hg["_path"]) > 1:
        path = hg["_path"]
        changed = block_on_longest_leg(occ, path, start, goal)
        rep, rep_s, rep_cpu = _best_of(repeats, replan, changed, path, algorithm="hgso", seed=seed)
        rep_ok = bool(rep.reached and independent_free(changed, rep.path))
    for r in rows:
        r["ratio"] = r["length"] / best if r["reached"] and r["free"] else float("nan")
        r["replan_s"], r["replan_cpu_s"], r["replan_ok"] = (rep_s, rep_cpu, rep_ok) if r is hg else (
            float("nan"), float("nan"), False)
        del r["_path"]
    return rows


def _warm_up() -> None:
    """Compile the numba kernels and fill caches before anything is timed."""
    from uavnav.planning import plan

    occ = np.zeros((64, 64, 64), dtype=bool)
    occ[30, :50, :] = True  # big enough for the hierarchical planners' coarse level
    for algo in ANYANGLE_PLANNERS:
        plan(occ, (1, 1, 1), (60, 2, 3), algorithm=algo, seed=0)
        plan(occ, (1, 1, 1), (20, 2, 3), algorithm=algo, seed=0)  # a free straight line
    for search in PLAIN.values():
        search(occ, (1, 1, 1), (60, 2, 3))


def part_anyangle(args: argparse.Namespace, out: Path) -> None:
    _warm_up()
    rows: list[dict[str, Any]] = []
    t0 = time.perf_counter()
    for kind, scenario, scale in ANYANGLE_KINDS:
        seeds = args.seeds if scale == 1 else max(1, args.seeds // 3)
        for seed in range(seeds):
            rows += anyangle_world(kind, scenario, scale, seed, args.repeats)
        print(f"  {kind}: {seeds} worlds ({time.perf_counter() - t0:.0f} s)", file=sys.stderr, flush=True)
    write_csv(out / "anyangle_runs.csv", rows)
    kinds = [k for k, _, _ in ANYANGLE_KINDS]
    print("\n### Length / any-angle reference (median, worst); median wall / CPU time; plan() defaults\n")
    print("| planner | " + " | ".join(kinds) + " | all 64³ | success |")
    print("|---|" + "---|" * (len(kinds) + 2))
    for algo in (*ANYANGLE_PLANNERS, *PLAIN):
        cells = []
        mine = [r for r in rows if r["algorithm"] == algo]
        for kind in kinds:
            rs = [r for r in mine if r["kind"] == kind]
            ratios = [r["ratio"] for r in rs if np.isfinite(r["ratio"])]
            t_ms = 1e3 * float(np.median([r["time_s"] for r in rs]))
            c_ms = 1e3 * float(np.median([r["cpu_s"] for r in rs]))
            ratio = f"{np.median(ratios):.3f} ({max(ratios):.3f})" if ratios else "–"
            cells.append(f"{ratio}, {t_ms:.1f} / {c_ms:.1f} ms")
        small = [r for r in mine if r["kind"] != "256³ FIO+FRO"]
        cells.append(f"{1e3 * np.median([r['time_s'] for r in small]):.1f} / "
                     f"{1e3 * np.median([r['cpu_s'] for r in small]):.1f} ms")
        ok = np.mean([r["reached"] and r["free"] for r in mine])
        bad = sum(r["reached"] and not r["free"] for r in mine)
        print(f"| {algo} | " + " | ".join(cells) + f" | {ok:.0%}{f', {bad} NOT FREE' if bad else ''} |")
    print("\n### The swarm's own contribution (hierarchical planners; medians)\n")
    print("| planner | kind | cost of the best seed | cost after the swarm | final cost | "
          "swarm evaluations |")
    print("|---|---|---|---|---|---|")
    for algo in ("hgso", "hiwo", "hbbo"):
        for kind in kinds:
            rs = [r for r in rows if r["algorithm"] == algo and r["kind"] == kind]
            med = {k: float(np.nanmedian([r[k] for r in rs])) if any(np.isfinite(r[k]) for r in rs)
                   else float("nan") for k in ("seed_cost", "swarm_cost", "cost", "swarm_evals")}
            print(f"| {algo} | {kind} | {med['seed_cost']:.2f} | {med['swarm_cost']:.2f} | "
                  f"{med['cost']:.2f} | {med['swarm_evals']:.0f} |")
    rep = [r for r in rows if r["algorithm"] == "hgso" and np.isfinite(r["replan_s"])]
    for kind in kinds:
        rs = [r for r in rep if r["kind"] == kind]
        if rs:
            t_ms = [1e3 * r["replan_s"] for r in rs]
            c_ms = [1e3 * r["replan_cpu_s"] for r in rs]
            print(f"replan after a new obstacle, {kind}: median {np.median(t_ms):.2f} ms wall, "
                  f"{np.median(c_ms):.2f} ms CPU, max {max(t_ms):.2f} ms wall, "
                  f"{np.mean([r['replan_ok'] for r in rs]):.0%} reached and free")
    allr = [r for r in rep if r["kind"] != "256³ FIO+FRO"]
    if allr:
        print(f"replan, all 64³ kinds: median {1e3 * np.median([r['replan_s'] for r in allr]):.2f} ms wall, "
              f"{1e3 * np.median([r['replan_cpu_s'] for r in allr]):.2f} ms CPU")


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


PARTS = {"anyangle": part_anyangle, "paper": part_paper, "length": part_length, "scaling": part_scaling,
         "repair": part_repair}


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, default=10)
    ap.add_argument("--quick", action="store_true", help="3 seeds (1 on 256³)")
    ap.add_argument("--workers", type=int, default=1)
    ap.add_argument("--repeats", type=int, default=3, help="anyangle: calls timed per planner, fastest kept")
    ap.add_argument("--parts", default="anyangle", help=f"comma-separated, of {', '.join(PARTS)}")
    ap.add_argument("--out", default="bench-out", help="directory for the CSVs (not committed)")
    args = ap.parse_args()
    if args.quick:
        args.seeds = 3
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    for name in args.parts.split(","):
        PARTS[name.strip()](args, out)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
