"""The closed loop's planning calls, timed: plan and replan with the search_and_capture scenario's own
planner settings (its algorithm, k1..k3, population and iterations), as the runner calls them.

    python benchmarks/planner_loop.py [--seeds 10] [--scenario search_and_capture]

Seed i builds the scenario's world from its seed + i and plans from the UAV start to each target's
cell; then a 3×3×3 block is dropped on the middle of the longest leg and ``replan`` repairs the path.
Times are CPU time (the planner is single-threaded; steadier than wall time on a shared machine). Run
it with ``PYTHONPATH`` pointing at another checkout to time that one the same way.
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
    plans, replans, ok = [], [], []
    for i in range(args.seeds):
        world = sc.build_world(sc.seed + i)
        occ = np.array(world.occupancy, dtype=bool)
        start = tuple(int(v) for v in sc.uav.start_cell)
        for target in sc.targets:
            goal = tuple(int(v) for v in target.cell)
            if occ[goal] or occ[start] or goal == start:
                continue
            t0 = time.process_time()
            res = plan(occ, start, goal, algorithm=algo, seed=i, **params)
            plans.append(time.process_time() - t0)
            if not res.reached or len(res.path) < 2:
                ok.append(False)
                continue
            changed = block_on_longest_leg(occ, res.path, start, goal)
            t0 = time.process_time()
            rep = replan(changed, res.path, algorithm=algo, seed=i, **params)
            replans.append(time.process_time() - t0)
            ok.append(bool(rep.reached and path_is_free(changed, rep.path)))
    p, r = 1e3 * np.array(plans), 1e3 * np.array(replans)
    print(f"{args.scenario} ({algo}, {len(plans)} plans, CPU time): plan median {np.median(p):.1f} ms "
          f"(90 % {np.quantile(p, 0.9):.1f}, max {p.max():.1f}); replan after a new obstacle median "
          f"{np.median(r):.2f} ms (90 % {np.quantile(r, 0.9):.2f}, max {r.max():.2f}); "
          f"{np.mean(ok):.0%} reached and free")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
