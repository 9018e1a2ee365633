"""The fleet's search geometry alone: how long N vehicles take to sweep a scenario's whole target band,
shared out by uavnav.fleet.partition or in the baseline's fixed stripes, flown straight at cruise
speed (no obstacles, no chases, no take-off: a lower bound of the search part of a run).

    python benchmarks/fleet_sweep.py [--scenario search_and_capture_fleet] [--lose-at 0.5]

Per N: the fleet's time (its slowest vehicle's transit to its first lane and sweep), the scaling
efficiency T1 / (N · TN), and with ``--lose-at f``: vehicle 0 lost at f of the coordinated sweep's
time, the rest re-shared from the shared coverage (what every sensor saw on the way, sensed every
``--sense-m`` metres), against the baseline, whose lost stripe stays unswept.

Last, one vehicle's layers beside the runner's own (uavnav.runner.search.search_layers_m, every layer's
lawnmower flown once): the lane length, and how far the farthest of 3,000 random points of the area and
the targets' heights is from the nearest lane (the sensor reaches R; the margin below R is what the
lanes' overlap leaves for seeing a target on several scans).
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from uavnav.fleet.baseline import stripe_sweeps
from uavnav.fleet.coverage import CoverageMap, chunks_to_do
from uavnav.fleet.partition import Searcher, plan_sweeps, scenario_sweep_plan
from uavnav.runner.geometry import segments_distance_m
from uavnav.runner.search import lawnmower, search_layers_m, target_heights_m
from uavnav.world import load_scenario
from uavnav.world.sensing import SensorModel


def route(start: np.ndarray, sweep: np.ndarray) -> np.ndarray:
    return np.vstack([start, sweep]) if len(sweep) else start[None]


def length_m(path: np.ndarray) -> float:
    return float(np.linalg.norm(np.diff(path, axis=0), axis=1).sum())


def cut_at(path: np.ndarray, dist_m: float, step_m: float) -> tuple[np.ndarray, np.ndarray]:
    """(the points flown within ``dist_m``, sampled every ``step_m``; where the vehicle is then)."""
    seg = np.linalg.norm(np.diff(path, axis=0), axis=1)
    cum = np.concatenate([[0.0], np.cumsum(seg)])
    s = np.append(np.arange(0.0, min(dist_m, cum[-1]), step_m), min(dist_m, cum[-1]))
    pts = np.column_stack([np.interp(s, cum, path[:, k]) for k in range(3)])
    return pts, pts[-1]


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scenario", default="search_and_capture_fleet")
    ap.add_argument("--lose-at", type=float, default=0.5)
    ap.add_argument("--sense-m", type=float, default=4.0)
    a = ap.parse_args()
    s = load_scenario(a.scenario)
    plan = scenario_sweep_plan(s)
    u = s.uav
    speed = min(v.speed_m_s for v in s.uavs)
    starts_all = []
    for v in s.uavs:                                  # above the start's ground point at take-off height
        p = s.grid.cell_to_enu(np.array(v.start_cell))
        p[2] = u.takeoff_alt_m
        starts_all.append(p)
    print(f"{s.name}: layers at {', '.join(f'{h:.1f}' for h in plan.layers.alts_m)} m, swath half width "
          f"{plan.layers.half_width_m:.1f} m, {len(plan.chunks)} chunks")
    print("N  coordinated_s  efficiency  baseline_s  | vehicle 0 lost: coordinated_s  baseline")
    t1 = None
    sensor = SensorModel(min(v.sensor_radius_m for v in s.uavs))
    for n in (1, 2, 4):
        starts = {i: starts_all[i % len(starts_all)].copy() for i in range(n)}
        cov = CoverageMap(s.grid)
        t0 = time.perf_counter()
        coord = plan_sweeps(plan, cov, None, [Searcher(i, p, speed) for i, p in starts.items()])
        plan_ms = (time.perf_counter() - t0) * 1e3
        routes = {i: route(starts[i], coord[i]) for i in starts}
        tn = max(length_m(r) for r in routes.values()) / speed
        t1 = tn if n == 1 else t1
        base = stripe_sweeps(plan, starts)
        tb = max(length_m(route(starts[i], base[i])) for i in starts) / speed
        lost = ""
        if n > 1:
            t_loss = a.lose_at * tn
            here = {}
            for i, r in routes.items():
                pts, here[i] = cut_at(r, t_loss * speed, a.sense_m)
                for p in pts:
                    cov.add_view(sensor, p, 0.0)
            left = chunks_to_do(plan, cov)
            rest = plan_sweeps(plan, cov, None, [Searcher(i, here[i], speed) for i in starts if i != 0])
            t_rest = max(length_m(route(here[i], rest[i])) for i in rest) / speed
            lost = f"{t_loss + t_rest:13.0f}  stripe 0 never swept ({left.sum()} chunks left at the loss)"
        eff = t1 / (n * tn)
        print(f"{n}  {tn:13.0f}  {eff:10.2f}  {tb:10.0f}  | {lost}   (partition {plan_ms:.0f} ms)")
    compare_with_runner(s, plan, starts_all[0])
    return 0


def farthest_m(points: np.ndarray, sweeps: list[np.ndarray]) -> float:
    """The largest distance from a point to the nearest lane (a leg between two lane points)."""
    d = np.full(len(points), np.inf)
    for w in sweeps:
        for a in range(0, len(w) - 1, 2):
            d = np.minimum(d, segments_distance_m(w[a:a + 2], points))
    return float(d.max())


def compare_with_runner(s, plan, start: np.ndarray) -> None:
    u, g = s.uav, s.grid
    band = target_heights_m(s.targets, g)
    top = (g.size_cells[2] - 1) * g.cell_size_m - u.safety_margin_m
    alts = search_layers_m(u.takeoff_alt_m, u.sensor_radius_m, band, top)
    # as runner.search_phase flies them: the lowest layer's lanes spaced for the ground
    runner = [lawnmower(g, h, u.sensor_radius_m, ground=k == 0) for k, h in enumerate(alts)]
    fleet = plan_sweeps(plan, CoverageMap(g), None, [Searcher(0, start)])[0]
    rng = np.random.default_rng(0)
    half = g.cell_size_m / 2
    pts = np.column_stack([rng.uniform(-half, g.extent_m[0] - half, 3000),
                           rng.uniform(-half, g.extent_m[1] - half, 3000), rng.uniform(*band, 3000)])
    print(f"one vehicle, targets at {band[0]:.0f}-{band[1]:.0f} m, sensor {u.sensor_radius_m:.0f} m:")
    print(f"  runner layers {', '.join(f'{w[0, 2]:.1f}' for w in runner)} m: lanes "
          f"{sum(length_m(w) for w in runner):.0f} m, farthest point {farthest_m(pts, runner):.1f} m")
    alts = ", ".join(f"{h:.1f}" for h in plan.layers.alts_m)
    print(f"  fleet layers  {alts} m: sweep {length_m(fleet):.0f} m (with the climbs), farthest point "
          f"{farthest_m(pts, [fleet]):.1f} m")


if __name__ == "__main__":
    raise SystemExit(main())
