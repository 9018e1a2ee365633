"""What the swarm adds over its best seed, on the paper's cost (each scenario file's k1, k2, k3 and its
planner budget), on static and on changing worlds, for hGSO, hIWO and hBBO.

    python benchmarks/planner_swarm.py [--seeds 10] [--times 0,20,40,60]

The hierarchical planners seed the swarm with taut paths from an exact coarse-to-fine search; their
``PlanResult.swarm`` gives the cheapest seed's cost and the final cost, so the swarm's gain is
``(seed − final) / seed`` (the final tightening of a path the swarm changed counted in).

* **static**: the paper's maps at t = 0 (seed i builds the world from the scenario's seed + i), from the
  UAV start to the static target.
* **dynamic**: the same worlds at each time of ``--times`` (dynamic obstacles moved, FRO cubes that are
  due appeared), planned from the UAV start to every target present then (the moving target where it
  is, the time-varying one in its window) — a new plan at each time; and the loop's repair of the
  previous time's path to the changed world and goal (``replan``, start and goal given): whether the
  swarm's repair ran at all (a replan repairs with local Lazy Theta* detours first).
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from uavnav.planning import plan, replan
from uavnav.planning.api import scenario_params
from uavnav.world.scenario import load_scenario, resolve_scenario_path

MAPS = ("map1", "map2", "map3", "map4", "map5", "map5_density20", "map5_density25", "map5_density30")
PLANNERS = ("hgso", "hiwo", "hbbo")


def _gain(res) -> float:
    rep = res.swarm
    if rep is None or rep.seeds == 0 or not res.reached:
        return float("nan")
    return (rep.seed_cost - res.cost) / rep.seed_cost


def run_map(name: str, seeds: int, times: list[float]) -> list[dict]:
    sc = load_scenario(resolve_scenario_path(name))
    params = scenario_params(sc)
    start = tuple(int(v) for v in sc.uav.start_cell)
    rows = []
    for i in range(seeds):
        world = sc.build_world(sc.seed + i)
        prev: dict[tuple[str, str], tuple[np.ndarray, tuple[int, int, int]]] = {}
        now = 0.0
        for t in times:
            world.step(t - now)
            now = t
            occ = np.array(world.occupancy, dtype=bool)
            goals = []
            for st in world.target_states():
                cell = tuple(int(v) for v in world.grid.enu_to_cell(st.pos_enu_m))
                if st.present and not occ[cell] and cell != start and not occ[start]:
                    goals.append((st.id, st.kind, cell))
            if t == times[0]:
                goals = [g for g in goals if g[1] == "static"] + [g for g in goals if g[1] != "static"]
            for tid, kind, goal in goals:
                for algo in PLANNERS:
                    res = plan(occ, start, goal, algorithm=algo, seed=i, **params)
                    row = {"map": name, "seed": i, "t": t, "target": kind, "algorithm": algo,
                           "static": t == times[0] and kind == "static", "gain": _gain(res),
                           "reached": res.reached, "replan_swarm": float("nan")}
                    old = prev.get((tid, algo))
                    if old is not None and len(old[0]) > 1:
                        rep = replan(occ, old[0], start=start, goal=goal, algorithm=algo, seed=i, **params)
                        row["replan_swarm"] = float(rep.evaluations > 0)
                    if res.reached:
                        prev[(tid, algo)] = (res.path, goal)
                    rows.append(row)
    return rows


def _summary(rows: list[dict], label: str) -> str:
    g = np.array([r["gain"] for r in rows if np.isfinite(r["gain"])])
    rs = [r["replan_swarm"] for r in rows if np.isfinite(r["replan_swarm"])]
    if not len(g):
        return f"| {label} | 0 | – | – | – | – |"
    improved = np.mean(g > 1e-3)
    rep = f"{np.mean(rs):.0%} of {len(rs)}" if rs else "–"
    return (f"| {label} | {len(g)} | {100 * np.median(g):.3f} % | {100 * g.max():.2f} % | {improved:.0%} | "
            f"{rep} |")


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, default=10)
    ap.add_argument("--times", default="0,20,40,60", help="comma-separated seconds of world time")
    ap.add_argument("--maps", default=",".join(MAPS))
    args = ap.parse_args()
    times = [float(x) for x in args.times.split(",")]
    rows = []
    for name in args.maps.split(","):
        rows += run_map(name.strip(), args.seeds, times)
        print(f"  {name}: {len(rows)} plans so far", file=sys.stderr, flush=True)
    print("| planner, worlds | plans (swarm ran) | median gain over the best seed | largest gain | "
          "plans it improved by > 0.1 % | replans where the swarm's repair ran |")
    print("|---|---|---|---|---|---|")
    for algo in PLANNERS:
        mine = [r for r in rows if r["algorithm"] == algo]
        print(_summary([r for r in mine if r["static"]], f"{algo}, static (t = 0, static target)"))
        print(_summary([r for r in mine if not r["static"]],
                       f"{algo}, dynamic (t > 0 or a moving / time-varying target)"))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
