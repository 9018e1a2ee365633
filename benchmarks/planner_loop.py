"""The closed loop's planning calls, timed: plan and replan with the search_and_capture scenario's own
planner settings (its algorithm, k1..k3, population and iterations), as the runner calls them.

    python benchmarks/planner_loop.py [--seeds 10] [--scenario search_and_capture]

Seed i builds the scenario's world from its seed + i and plans from the UAV start to each target's
cell; then a 3×3×3 block is dropped on the middle of the longest leg and ``replan`` repairs the path,
called as the runner's repair calls it (``start`` and ``goal`` given: uavnav/runner/pathing.py). The free
straight line: ``plan`` from the start to the end of the path's first leg (in line of sight), and
``replan`` of a path the change left free. Times are CPU time (the planner is single-threaded; steadier
than wall time on a shared machine), with the wall time's median beside it. Run it with ``PYTHONPATH``
pointing at another checkout to time that one the same way.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from planner import block_on_longest_leg  # benchmarks/planner.py, this script's folder

from uavnav.planning import plan, replan
from uavnav.planning.api import scenario_params
from uavnav.planning.traversal import path_is_free
from uavnav.world.scenario import load_scenario, resolve_scenario_path


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, default=10)
    ap.add_argument("--scenario", default="search_and_capture")
    args = ap.parse_args()
    sc = load_scenario(resolve_scenario_path(args.scenario))
    params = scenario_params(sc)
    algo = sc.planner.algorithm
    occ0 = np.zeros((64, 64, 64), dtype=bool)
    occ0[30, :50] = True
    plan(occ0, (1, 1, 1), (60, 2, 3), algorithm=algo, **params)  # compile / warm up before timing
    plan(occ0, (1, 1, 1), (20, 2, 3), algorithm=algo, **params)
    times: dict[str, list[tuple[float, float]]] = {k: [] for k in ("plan", "replan", "line", "unchanged")}
    ok = []

    def timed(kind: str, fn, *a, **kw):
        t0, w0 = time.process_time(), time.perf_counter()
        out = fn(*a, **kw)
        times[kind].append((time.process_time() - t0, time.perf_counter() - w0))
        return out

    for i in range(args.seeds):
        world = sc.build_world(sc.seed + i)
        occ = np.array(world.occupancy, dtype=bool)
        start = tuple(int(v) for v in sc.uav.start_cell)
        for target in sc.targets:
            goal = tuple(int(v) for v in target.cell)
            if occ[goal] or occ[start] or goal == start:
                continue
            res = timed("plan", plan, occ, start, goal, algorithm=algo, seed=i, **params)
            if not res.reached or len(res.path) < 2:
                ok.append(False)
                continue
            changed = block_on_longest_leg(occ, res.path, start, goal)
            rep = timed("replan", replan, changed, res.path, start=start, goal=goal, algorithm=algo, seed=i,
                        **params)
            ok.append(bool(rep.reached and path_is_free(changed, rep.path)))
            leg_end = tuple(int(v) for v in np.round(res.path[1]))
            if leg_end != start and path_is_free(occ, np.array([start, leg_end], dtype=float)):
                timed("line", plan, occ, start, leg_end, algorithm=algo, seed=i, **params)
            timed("unchanged", replan, occ, res.path, start=start, goal=goal, algorithm=algo, seed=i,
                  **params)
    labels = {"plan": "plan", "replan": "replan after a new obstacle on the path",
              "line": "plan, free straight line", "unchanged": "replan, path still free"}
    print(f"{args.scenario} ({algo}, {len(times['plan'])} plans; {np.mean(ok):.0%} of the repairs reached "
          "and free)\n")
    print("| call | n | CPU median [ms] | 90 % | max | wall median [ms] |")
    print("|---|---|---|---|---|---|")
    for kind, label in labels.items():
        cpu = 1e3 * np.array([c for c, _ in times[kind]])
        wall = 1e3 * np.array([w for _, w in times[kind]])
        print(f"| {label} | {len(cpu)} | {np.median(cpu):.2f} | {np.quantile(cpu, 0.9):.2f} | "
              f"{cpu.max():.2f} | {np.median(wall):.2f} |")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
