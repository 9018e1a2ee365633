"""The paper's experiments as sweeps of independent tasks, run locally or on Ray.

Experiment 1: the six swarm planners (and A* as the reference) on Map1–Map5. Experiment 2: the same on
Map 5 at 30 / 25 / 20 % obstacle density. Seed ``i`` builds the world from ``scenario.seed + i`` (so the
FRO cubes, the density fill and the dynamic obstacles differ) and runs the planner with seed ``i``.
A task is plain data in and a plain dict out, so it can go to a local process pool or a Ray cluster.

The world is planned at t = 0 (fixed obstacles, the FRO present from the start and the dynamic
obstacles' current cells), from the UAV start to the scenario's goal target — the paper's setting.
"""

from __future__ import annotations

import dataclasses
import time
from collections.abc import Callable, Iterable, Iterator, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from uavnav.planning.api import ALGORITHMS, plan, scenario_params
from uavnav.planning.traversal import path_is_free

EXPERIMENTS: dict[str, tuple[str, ...]] = {
    "exp1": ("map1", "map2", "map3", "map4", "map5"),
    "exp2": ("map5_density30", "map5_density25", "map5_density20"),
}
SWARM = ("gso", "hgso", "iwo", "hiwo", "bbo", "hbbo")


@dataclass(frozen=True)
class Task:
    """One planner run: which map (scenario name or file), algorithm and seed; ``scale`` multiplies the
    grid (2 -> 128³ from a 64³ map) for the scaling measurement."""

    scenario: str
    algorithm: str
    seed: int
    scale: int = 1
    params: tuple[tuple[str, Any], ...] = ()


def scaled_scenario(scenario: Any, scale: int) -> Any:
    """The same map at ``scale`` times the cells per axis: every cell position and size times ``scale``."""
    if scale == 1:
        return scenario
    from uavnav.world.obstacles import CuboidSpec

    def cell(c: Sequence[int]) -> tuple[int, int, int]:
        return tuple(int(v) * scale for v in c)  # type: ignore[return-value]

    g = scenario.grid
    grid = dataclasses.replace(g, size_cells=cell(g.size_cells), cell_size_m=g.cell_size_m / scale)
    obs = scenario.obstacles
    fio = tuple(CuboidSpec(cell(f.min_cell), cell(f.size_cells)) for f in obs.fio)
    obstacles = dataclasses.replace(obs, fio=fio)
    if obs.density is not None:
        lo, hi = obs.density.block_size_cells
        obstacles = dataclasses.replace(obstacles, density=dataclasses.replace(
            obs.density, block_size_cells=(lo * scale, hi * scale)))
    if obs.fro is not None:
        lo, hi = obs.fro.size_cells
        obstacles = dataclasses.replace(obstacles, fro=dataclasses.replace(
            obs.fro, size_cells=(lo * scale, hi * scale)))
    uav = dataclasses.replace(scenario.uav, start_cell=cell(scenario.uav.start_cell))
    targets = tuple(dataclasses.replace(t, cell=cell(t.cell)) for t in scenario.targets
                    if t.kind == "static")
    return dataclasses.replace(scenario, grid=grid, obstacles=obstacles, uav=uav, targets=targets,
                               name=f"{scenario.name}@{g.size_cells[0] * scale}")


def load_task_world(task: Task) -> tuple[Any, np.ndarray, tuple[int, int, int], tuple[int, int, int]]:
    from uavnav.world.scenario import load_scenario, resolve_scenario_path

    scenario = scaled_scenario(load_scenario(resolve_scenario_path(task.scenario)), task.scale)
    world = scenario.build_world(scenario.seed + task.seed)
    occ = np.array(world.occupancy, dtype=bool)
    return scenario, occ, tuple(scenario.uav.start_cell), tuple(scenario.goal_cell)


def run_task(task: Task) -> dict[str, Any]:
    """Build the task's world, plan, and report the paper's columns plus ours (a flat dict)."""
    scenario, occ, start, goal = load_task_world(task)
    params = {**scenario_params(scenario), **dict(task.params)}
    if task.algorithm in ("astar", "theta"):    # the exact searches take the cost weights only
        params = {k: v for k, v in params.items() if k in ("k1", "k2", "k3")}
    t0 = time.perf_counter()
    res = plan(occ, start, goal, algorithm=task.algorithm, seed=task.seed, **params)
    wall = time.perf_counter() - t0
    return {
        "scenario": scenario.name, "algorithm": task.algorithm, "seed": task.seed,
        "cells": int(occ.size), "occupied": float(occ.mean()),
        "reached": bool(res.reached), "collision_free": bool(path_is_free(occ, res.path)),
        "elapsed_s": res.elapsed_s, "wall_s": wall, "expanded_nodes": res.expanded_nodes,
        "evaluations": res.evaluations, "cost": res.cost, "length": res.length, "turns": res.turns,
        "cell_size_m": float(scenario.cell_size_m),
    }


def repair_task(task: Task) -> dict[str, Any]:
    """Plan, drop a 3×3×3 block on the middle of the longest leg, and time the repair (``replan``)."""
    from uavnav.planning import replan

    scenario, occ, start, goal = load_task_world(task)
    params = {**scenario_params(scenario), **dict(task.params)}
    first = plan(occ, start, goal, algorithm=task.algorithm, seed=task.seed, **params)
    legs = np.linalg.norm(np.diff(first.path, axis=0), axis=1)
    k = int(np.argmax(legs))
    mid = np.round(0.5 * (first.path[k] + first.path[k + 1])).astype(int)
    changed = occ.copy()
    changed[tuple(slice(max(0, c - 1), c + 2) for c in mid)] = True
    changed[start] = changed[goal] = False
    res = replan(changed, first.path, algorithm=task.algorithm, seed=task.seed, **params)
    return {
        "scenario": scenario.name, "algorithm": task.algorithm, "seed": task.seed,
        "first_reached": first.reached, "first_s": first.elapsed_s,
        "reached": res.reached, "collision_free": bool(path_is_free(changed, res.path)),
        "repair_s": res.elapsed_s, "repaired_legs": res.repaired_legs, "evaluations": res.evaluations,
        "length_before": first.length, "length_after": res.length, "message": res.message,
    }


def tasks_for(experiments: Iterable[str], algorithms: Sequence[str], seeds: int,
              scale: int = 1) -> list[Task]:
    """Every (map, algorithm, seed) of the named experiments (or scenario names/files)."""
    out = []
    for exp in experiments:
        maps = EXPERIMENTS.get(exp, (exp,))
        for m in maps:
            for algo in algorithms:
                out.extend(Task(m, algo, s, scale) for s in range(seeds))
    return out


def run_all(tasks: Sequence[Task], *, workers: int = 1, ray_address: str | None = None,
            fn: Callable[[Task], dict[str, Any]] = run_task,
            progress: Callable[[dict[str, Any]], None] | None = None) -> list[dict[str, Any]]:
    """Run tasks in this process, on ``workers`` local processes, or on Ray (``ray_address``: "auto",
    "local" to start one here, or a cluster address). Results come back in task order."""
    results: list[dict[str, Any] | None] = [None] * len(tasks)
    for i, row in _iterate(tasks, workers, ray_address, fn):
        results[i] = row
        if progress:
            progress(row)
    return [r for r in results if r is not None]


def _iterate(tasks: Sequence[Task], workers: int, ray_address: str | None,
             fn: Callable[[Task], dict[str, Any]]) -> Iterator[tuple[int, dict[str, Any]]]:
    if ray_address:
        yield from _iterate_ray(tasks, ray_address, fn)
    elif workers > 1:
        from concurrent.futures import ProcessPoolExecutor, as_completed

        with ProcessPoolExecutor(max_workers=workers) as pool:
            futures = {pool.submit(fn, t): i for i, t in enumerate(tasks)}
            for fut in as_completed(futures):
                yield futures[fut], fut.result()
    else:
        for i, t in enumerate(tasks):
            yield i, fn(t)


def _iterate_ray(tasks: Sequence[Task], address: str,
                 fn: Callable[[Task], dict[str, Any]]) -> Iterator[tuple[int, dict[str, Any]]]:
    from uavnav.errors import ConfigError

    try:
        import ray
    except ImportError as exc:
        raise ConfigError("Ray is not installed", source="<args>", field="--ray",
                          expected="pip install 'uavnav[ray]'") from exc
    started = False
    if not ray.is_initialized():
        try:
            ray.init(address=None if address == "local" else address, include_dashboard=False,
                     log_to_driver=False)
        except (ConnectionError, RuntimeError, ValueError) as exc:
            raise ConfigError(f"cannot start or reach Ray at {address!r}: {exc}", source="<args>",
                              field="--ray", expected="'local', 'auto' with a running cluster, or "
                              "a reachable cluster address") from exc
        started = True
    try:
        remote = ray.remote(fn)
        refs = {remote.remote(t): i for i, t in enumerate(tasks)}
        pending = list(refs)
        while pending:
            done, pending = ray.wait(pending, num_returns=1)
            for ref in done:
                yield refs[ref], ray.get(ref)
    finally:
        if started:
            ray.shutdown()


def _q(values: Sequence[float], q: float) -> float:
    return float(np.quantile(np.asarray(values, dtype=float), q)) if len(values) else float("nan")


def summarize(rows: Sequence[dict[str, Any]]) -> list[dict[str, Any]]:
    """Per (scenario, algorithm): success rate, medians of the paper's columns, length / A* length
    (paired by seed), turns, and the spread over seeds (inter-quartile range of cost and time)."""
    astar = {(r["scenario"], r["seed"]): r["length"] for r in rows
             if r["algorithm"] == "astar" and r["reached"]}
    groups: dict[tuple[str, str], list[dict[str, Any]]] = {}
    for r in rows:
        groups.setdefault((r["scenario"], r["algorithm"]), []).append(r)
    order = {a: i for i, a in enumerate(ALGORITHMS)}
    out = []
    for (scen, algo), rs in sorted(groups.items(), key=lambda kv: (kv[0][0], order.get(kv[0][1], 99))):
        ok = [r for r in rs if r["reached"] and r["collision_free"]]
        ratio = [r["length"] / astar[(scen, r["seed"])] for r in ok if (scen, r["seed"]) in astar]
        out.append({
            "scenario": scen, "algorithm": algo, "runs": len(rs),
            "success": len(ok) / len(rs),
            "time_s": _q([r["elapsed_s"] for r in rs], 0.5),
            "time_iqr_s": _q([r["elapsed_s"] for r in rs], 0.75) - _q([r["elapsed_s"] for r in rs], 0.25),
            "expanded_nodes": _q([r["expanded_nodes"] for r in rs], 0.5),
            "evaluations": _q([r["evaluations"] for r in rs], 0.5),
            "cost": _q([r["cost"] for r in rs], 0.5),
            "cost_iqr": _q([r["cost"] for r in rs], 0.75) - _q([r["cost"] for r in rs], 0.25),
            "length_vs_astar": _q(ratio, 0.5),
            "length_vs_astar_max": max(ratio) if ratio else float("nan"),
            "turns": _q([r["turns"] for r in ok], 0.5) if ok else float("nan"),
        })
    return out
