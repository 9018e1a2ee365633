"""The fleet's coordinator blocks in a kinematic loop: N point vehicles flying straight at cruise speed
(no planner, no autopilot, obstacles ignored: idealised), each sensing the scenario's world
(uavnav.world.sensing), against the baseline in the same run.

    python benchmarks/fleet_kinematic.py [--scenario search_and_capture_fleet] [--seeds 3] [--n 1 2 4]

- coordinated: one tracker fed by every sensor (``Tracker.fuse``), one coverage map, the search shared
  out and re-shared (``uavnav.fleet.coordinator.coordinate``), targets assigned by time to intercept;
- baseline: each vehicle its own tracker, its fixed stripe (swept again when done), the nearest
  confirmed track it knows of chased (uavnav.fleet.baseline).

Both keep the separation with ``separation_check``: in id order, a vehicle told to stop first tries to
climb (or descend) out of the way, else brakes; velocities change by at most the braking model's
deceleration per second. Per run: world time to the last capture (the budget if
not all), targets captured, the closest pair (uavnav.fleet.referee over the flown tracks), stops.
This is the coordination's logic alone; the fleet benchmark of issue 25 flies the real loop.
"""

from __future__ import annotations

import argparse
import statistics
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from uavnav.fleet.baseline import nearest_track, stripe_sweeps
from uavnav.fleet.coordinator import FleetVehicle, coordinate
from uavnav.fleet.deconfliction import BrakeModel, separation_check
from uavnav.fleet.partition import scenario_sweep_plan
from uavnav.fleet.referee import closest_pair
from uavnav.fleet.search import SharedSearch
from uavnav.tracking import Detection, SensorScan, Tracker, TrackStatus, solve_intercept_cv
from uavnav.world import load_scenario
from uavnav.world.sensing import SensorModel

BRAKE = BrakeModel(lag_s=0.3, accel_m_s2=2.5)
PASS_M = 2.0                     # a route point is passed this near


class Sim:
    """The world, the vehicles' positions and routes, the truth of captures."""

    def __init__(self, scenario, n: int, seed: int, dt_s: float) -> None:
        self.s, self.n, self.dt = scenario, n, dt_s
        self.world = scenario.build_world(seed)
        self.rng = np.random.default_rng(seed)
        u = scenario.uav
        self.sensor = SensorModel.from_uav(u)
        self.speed, self.cap_r, self.alt = u.speed_m_s, u.capture_radius_m, u.takeoff_alt_m
        self.sep = scenario.fleet.min_separation_m
        starts = [scenario.grid.cell_to_enu(np.array(v.start_cell)) for v in scenario.uavs]
        self.pos = {}
        for i in range(n):                      # above its pad at take-off height; more vehicles than
            p = starts[i % len(starts)].copy()  # pads: stacked above the pads, the separation apart
            p[2] = self.alt + (i // len(starts)) * 2 * self.sep
            self.pos[i] = p
        self.vel = {i: np.zeros(3) for i in range(n)}
        self.route: dict[int, list[np.ndarray]] = {i: [] for i in range(n)}
        self.captured: dict[str, float] = {}
        self.flown = {i: [np.r_[0.0, self.pos[i]]] for i in range(n)}
        self.stops = 0
        self.top = (scenario.grid.size_cells[2] - 1) * scenario.grid.cell_size_m

    def sense(self, i: int) -> tuple[SensorScan, list[Detection]]:
        obs = self.sensor.sense(self.world, self.pos[i], self.rng)
        dets = [Detection(obs.time_s, d.pos_enu_m, sensor_pos_enu_m=self.pos[i])
                for d, tid in zip(obs.detections, obs.truth_ids, strict=True) if tid not in self.captured]
        return SensorScan(obs.time_s, self.pos[i], tuple(dets), self.sensor.radius_m), obs

    def captures(self) -> dict[int, np.ndarray]:
        """Targets reached this step: vehicle -> where the target was."""
        t, out = self.world.time_s, {}
        for g in self.world.targets:
            if g.id in self.captured or not g.present(t):
                continue
            p = g.position_enu_m(t)
            for i in range(self.n):
                if np.linalg.norm(self.pos[i] - p) <= self.cap_r:
                    self.captured[g.id] = t
                    out[i] = p
                    break
        return out

    def reachable(self, i: int, v: np.ndarray) -> np.ndarray:
        """The velocity vehicle i can have after a step wanting ``v``: the change at most the braking
        deceleration's (no lag: a point vehicle, kinder than the check's braking model)."""
        dv = np.asarray(v, dtype=float) - self.vel[i]
        return self.vel[i] + dv * min(1.0, BRAKE.accel_m_s2 * self.dt / max(float(np.linalg.norm(dv)), 1e-9))

    def move(self) -> None:
        """Each vehicle one step towards its route's head, after the separation check (in id order; the
        later ones check against what the earlier decided)."""
        decided: dict[int, np.ndarray] = {}
        for i in range(self.n):
            want = np.zeros(3)
            while self.route[i] and np.linalg.norm(self.route[i][0] - self.pos[i]) < PASS_M:
                self.route[i].pop(0)
            if self.route[i]:
                d = self.route[i][0] - self.pos[i]
                dist = float(np.linalg.norm(d))
                # slow down to stop on the point (v² = 2 a d), as a position controller does
                want = d / max(dist, 1e-9) * min(self.speed, np.sqrt(2 * BRAKE.accel_m_s2 * dist),
                                                 dist / self.dt)
            others = {k: (self.pos[k], decided.get(k, self.vel[k])) for k in range(self.n) if k != i}
            v = self.reachable(i, want)
            if separation_check(self.pos[i], self.vel[i], others, BRAKE, self.sep, self.dt,
                                next_vel_enu_m_s=v).must_stop:
                self.stops += 1
                dodge = self.reachable(i, np.array([0.0, 0.0, 2.0 if self.pos[i][2] < self.top - 2 * self.sep
                                                    else -2.0]))
                ok = not separation_check(self.pos[i], self.vel[i], others, BRAKE, self.sep, self.dt,
                                          next_vel_enu_m_s=dodge).must_stop
                v = dodge if ok else self.reachable(i, np.zeros(3))
            decided[i] = v
        for i, v in decided.items():
            self.pos[i] = self.pos[i] + (self.vel[i] + v) / 2 * self.dt
            self.pos[i][2] = max(self.pos[i][2], 0.5)     # (a point vehicle overshooting a ground target)
            self.vel[i] = v
            self.flown[i].append(np.r_[self.world.time_s, self.pos[i]])

    def result(self, t_end: float) -> dict:
        n_t = len(self.world.targets)
        last = max(self.captured.values()) if len(self.captured) == n_t else t_end
        tracks = {i: np.array(f) for i, f in self.flown.items()}
        cp = closest_pair(tracks, dt_s=self.dt) if self.n > 1 else None
        return {"t_last_s": last, "captured": len(self.captured), "targets": n_t,
                "closest_m": cp.distance_m if cp else float("inf"), "stops": self.stops}


def aim(pos: np.ndarray, speed: float, x, grid) -> np.ndarray:
    """The intercept point, inside the grid and at least 2 m up."""
    p = solve_intercept_cv(pos, speed, x.pos_enu_m, x.vel_enu_m_s, x.time_s).point_enu_m
    return np.clip(p, [0.0, 0.0, 2.0], grid.extent_m - grid.cell_size_m)


def chaseable(tracks, grid) -> list:
    return [x for x in tracks if x.status is TrackStatus.CONFIRMED and bool(grid.enu_in_bounds(x.pos_enu_m))]


def drop_near(tracker: Tracker, p: np.ndarray, radius_m: float) -> None:
    for x in tracker.tracks():
        if np.linalg.norm(x.pos_enu_m - p) < radius_m:
            tracker.drop(x.track_id)


def run_coordinated(scenario, n: int, seed: int, dt_s: float) -> dict:
    sim = Sim(scenario, n, seed, dt_s)
    search = SharedSearch(scenario.grid, scenario_sweep_plan(scenario))
    tracker = Tracker.default(max(scenario.uav.sensor_noise_sigma_m, 0.5))
    prev = None
    idle: set[int] = set()
    sweep: dict[int, list[np.ndarray]] = {i: [] for i in range(n)}     # each vehicle's sweep still to fly
    while sim.world.time_s < scenario.time_budget_s and len(sim.captured) < len(sim.world.targets):
        sim.world.step(dt_s, sim.pos[0])
        scans = []
        for i in range(n):
            scan, obs = sim.sense(i)
            search.observe(obs)
            scans.append(scan)
        tracker.fuse(scans)
        for _i, p in sim.captures().items():
            drop_near(tracker, p, 3 * sim.cap_r)
        t = sim.world.time_s
        vs = [FleetVehicle(i, sim.pos[i], sim.speed) for i in range(n)]
        for i in range(n):
            while sweep[i] and np.linalg.norm(sweep[i][0] - sim.pos[i]) < PASS_M:
                sweep[i].pop(0)
        # a vehicle that has just finished its share asks for a new one, once (an empty share waits
        # for the next change: another finishing, a chase, the next round)
        done = {i for i in range(n) if not sweep[i] and (prev is None or i not in prev.pairs)}
        step = coordinate(t, vs, chaseable(tracker.tracks(), scenario.grid), search, prev,
                          force_reshare=bool(done - idle))
        idle = done
        prev = step.assignment
        for i, w in step.sweeps.items():
            sweep[i] = [p.copy() for p in w]
        for i in range(n):
            k = step.assignment.pairs.get(i)
            if k is None:
                sim.route[i] = sweep[i]             # on with its sweep (after a chase: where it left it)
            else:
                x = next(x for x in tracker.tracks() if x.track_id == k)
                sim.route[i] = [aim(sim.pos[i], sim.speed, x, scenario.grid)]
        sim.move()
    return sim.result(scenario.time_budget_s)


def run_baseline(scenario, n: int, seed: int, dt_s: float) -> dict:
    sim = Sim(scenario, n, seed, dt_s)
    plan = scenario_sweep_plan(scenario)
    stripes = stripe_sweeps(plan, dict(sim.pos))
    trackers = [Tracker.default(max(scenario.uav.sensor_noise_sigma_m, 0.5)) for _ in range(n)]
    left = {i: [p.copy() for p in stripes[i]] for i in range(n)}       # its stripe still to sweep
    while sim.world.time_s < scenario.time_budget_s and len(sim.captured) < len(sim.world.targets):
        sim.world.step(dt_s, sim.pos[0])
        for i in range(n):
            scan, _ = sim.sense(i)
            trackers[i].fuse([scan])
        for i, p in sim.captures().items():
            drop_near(trackers[i], p, 3 * sim.cap_r)
        for i in range(n):
            tracks = chaseable(trackers[i].tracks(), scenario.grid)
            k = nearest_track(sim.pos[i], tracks)
            if k is not None:
                x = next(x for x in tracks if x.track_id == k)
                sim.route[i] = [aim(sim.pos[i], sim.speed, x, scenario.grid)]
                continue
            # searching: on along what is left of its stripe, the whole stripe again once done
            while left[i] and np.linalg.norm(left[i][0] - sim.pos[i]) < PASS_M:
                left[i].pop(0)
            if not left[i]:
                left[i] = [p.copy() for p in stripes[i]]
            sim.route[i] = left[i]
        sim.move()
    return sim.result(scenario.time_budget_s)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scenario", default="search_and_capture_fleet")
    ap.add_argument("--seeds", type=int, default=3)
    ap.add_argument("--n", type=int, nargs="+", default=[1, 2, 4])
    ap.add_argument("--dt", type=float, default=1.0)
    a = ap.parse_args()
    s = load_scenario(a.scenario)
    print(f"{s.name}: {len(s.targets)} targets, budget {s.time_budget_s:.0f} s, dt {a.dt} s, "
          f"seeds 1..{a.seeds}; median (min-max) over seeds")
    print("N  strategy     t_last_s            all_captured  closest_m        stops  wall_s")
    medians = {}
    for n in a.n:
        for name, fn in (("coordinated", run_coordinated), ("baseline", run_baseline)):
            t0 = time.perf_counter()
            rs = [fn(s, n, seed, a.dt) for seed in range(1, a.seeds + 1)]
            wall = time.perf_counter() - t0
            ts = [r["t_last_s"] for r in rs]
            medians[(n, name)] = statistics.median(ts)
            allc = sum(r["captured"] == r["targets"] for r in rs)
            cl = min(r["closest_m"] for r in rs)
            print(f"{n}  {name:11s}  {statistics.median(ts):6.0f} ({min(ts):4.0f}-{max(ts):4.0f})  "
                  f"{allc:3d}/{len(rs):<3d}       {cl:8.2f}  {sum(r['stops'] for r in rs):9d}  {wall:6.1f}")
    t1 = medians.get((1, "coordinated"))
    if t1:
        for n in a.n:
            if n > 1:
                print(f"scaling efficiency T1 / (N TN), coordinated, N = {n}: "
                      f"{t1 / (n * medians[(n, 'coordinated')]):.2f}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
