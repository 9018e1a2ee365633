"""One planning step of the runner: known map → planning map (safety margin) → plan → smooth → ENU path.

The planner is uavnav.planning.plan (hGSO by default, any algorithm by name) on the dilated known map;
the Catmull-Rom smoother of uavnav.planning turns the cell path into the ENU waypoints a mission or a
sequence of GUIDED repositions flies. Start and goal are snapped to the nearest free cell of the
planning map (the UAV may be inside the margin band of a newly seen obstacle; a target may sit close to
a wall), and the exact start and goal points are kept at the ends when the segments to them are clear of
known obstacles.
"""

from __future__ import annotations

import dataclasses
import time
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from uavnav.runner.geometry import (
    free_cell_near,
    path_is_free,
    safe_point_near,
    segment_clearance_m,
    segment_is_free,
)
from uavnav.world.grid import GridSpec


@dataclass(frozen=True)
class PlannedPath:
    """A path to fly, in ENU metres, with what the planner said about it."""

    path_enu_m: np.ndarray
    reached: bool
    algorithm: str
    length_m: float
    turns: int
    elapsed_s: float
    goal_enu_m: np.ndarray
    message: str = ""
    evaluations: int = 0          # the planner's objective evaluations (A*: nodes generated), all legs


@dataclass
class PathPlanner:
    """Plans legs on a planning occupancy with a fixed algorithm, seed stream and parameters."""

    grid: GridSpec
    algorithm: str = "hgso"
    seed: int = 0
    params: dict[str, Any] = field(default_factory=dict)
    margin_m: float = 0.0            # the clearance: the exact goal is kept only outside this band ...
    min_margin_m: float | None = None  # ... or, failing that, outside this narrower one (the safety margin)
    goal_shift_m: float = 0.0        # how far a goal inside the band may move to the band's edge
    calls: int = 0

    def plan(self, plan_occ: np.ndarray, known_occ: np.ndarray, start_enu_m: np.ndarray,
             goal_enu_m: np.ndarray) -> PlannedPath:
        """Plan from the UAV's position to a goal point (both ENU metres)."""
        from uavnav.planning import plan as plan_cells

        t0 = time.perf_counter()
        grid = self.grid
        start_enu_m = np.asarray(start_enu_m, dtype=float)
        goal_enu_m = np.asarray(goal_enu_m, dtype=float)
        start = free_cell_near(plan_occ, grid.enu_to_cell(start_enu_m))
        goal = free_cell_near(plan_occ, grid.enu_to_cell(goal_enu_m))
        if start is None or goal is None:
            which = "start" if start is None else "goal"
            return self._failed(goal_enu_m, t0, f"no free cell near the {which} in the planning map")
        self.calls += 1
        evaluations = 0
        if np.array_equal(start, goal):
            cells = np.array([start, goal], dtype=float)
        else:
            res = plan_cells(plan_occ, tuple(int(v) for v in start), tuple(int(v) for v in goal),
                             algorithm=self.algorithm, seed=self.seed + self.calls, **self.params)
            evaluations = _evaluations(res)
            if not res.reached:
                return self._failed(goal_enu_m, t0, f"{self.algorithm} did not reach the goal", evaluations)
            cells = np.asarray(res.path, dtype=float)
        return self._finish(plan_occ, known_occ, cells, start_enu_m, goal_enu_m, t0, evaluations)

    def _finish(self, plan_occ: np.ndarray, known_occ: np.ndarray, cells: np.ndarray,
                start_enu_m: np.ndarray, goal_enu_m: np.ndarray, t0: float, evaluations: int) -> PlannedPath:
        grid = self.grid
        pts = smooth_cells(plan_occ, cells, grid)
        # keep the exact end points where the short hop to them is clear of known obstacles
        if segment_is_free(known_occ, grid, start_enu_m, pts[0]):
            pts = np.vstack([start_enu_m, pts])
        end = self._safe_end(known_occ, pts[-1], goal_enu_m)
        if end is not None:
            pts = np.vstack([pts, end])
        pts = dedupe_points(pts)
        length = float(np.linalg.norm(np.diff(pts, axis=0), axis=1).sum())
        from uavnav.runner.geometry import count_turns

        return PlannedPath(pts, True, self.algorithm, length,
                           count_turns(pts, grid.cell_size_m) if len(pts) > 2 else 0,
                           time.perf_counter() - t0, goal_enu_m, evaluations=evaluations)

    def _safe_end(self, known_occ: np.ndarray, last_enu_m: np.ndarray,
                  goal_enu_m: np.ndarray) -> np.ndarray | None:
        """The goal, or the nearest point to it outside the band (within ``goal_shift_m``), if the hop to
        it from the path's last point keeps the band's width; the clearance band first, then the safety
        margin's; else None (the path ends at the free cell the planner reached)."""
        grid = self.grid
        if self.margin_m <= 0.0:
            return goal_enu_m if segment_is_free(known_occ, grid, last_enu_m, goal_enu_m) else None
        margins = [self.margin_m]
        if self.min_margin_m is not None and self.min_margin_m < self.margin_m:
            margins.append(self.min_margin_m)
        for m in margins:
            end = safe_point_near(known_occ, grid, goal_enu_m, m, self.goal_shift_m)
            if end is not None and segment_clearance_m(known_occ, grid, last_enu_m, end, m + 1.0) >= m:
                return end
        return None

    def repair(self, plan_occ: np.ndarray, known_occ: np.ndarray, start_enu_m: np.ndarray,
               path_enu_m: np.ndarray) -> PlannedPath:
        """Repair a path that the map change blocked: uavnav.planning.replan keeps the free parts and
        replans only the blocked stretch (A* has no local repair: it plans the whole way again)."""
        from uavnav.planning import replan

        goal_enu_m = np.asarray(path_enu_m[-1], dtype=float)
        if self.algorithm == "astar":
            return self.plan(plan_occ, known_occ, start_enu_m, goal_enu_m)
        t0 = time.perf_counter()
        grid = self.grid
        start = free_cell_near(plan_occ, grid.enu_to_cell(start_enu_m))
        goal = free_cell_near(plan_occ, grid.enu_to_cell(goal_enu_m))
        if start is None or goal is None:
            return self._failed(goal_enu_m, t0, "no free cell near the start or goal in the planning map")
        ahead = path_ahead(np.asarray(path_enu_m, dtype=float), np.asarray(start_enu_m, dtype=float))
        prev = grid.enu_to_fcell(ahead)
        prev[0], prev[-1] = start, goal
        self.calls += 1
        res = replan(plan_occ, prev, start=tuple(int(v) for v in start), goal=tuple(int(v) for v in goal),
                     algorithm=self.algorithm, seed=self.seed + self.calls, **self.params)
        if not res.reached:
            again = self.plan(plan_occ, known_occ, start_enu_m, goal_enu_m)
            return dataclasses.replace(again, evaluations=again.evaluations + _evaluations(res))
        return self._finish(plan_occ, known_occ, np.asarray(res.path, dtype=float), start_enu_m,
                            goal_enu_m, t0, _evaluations(res))

    def plan_through(self, plan_occ: np.ndarray, known_occ: np.ndarray, start_enu_m: np.ndarray,
                     points_enu_m: np.ndarray) -> PlannedPath:
        """A path from the start through each point in order (legs that fail are skipped)."""
        t0 = time.perf_counter()
        pieces = [np.asarray(start_enu_m, dtype=float)[None]]
        cur = np.asarray(start_enu_m, dtype=float)
        skipped = evaluations = 0
        for p in np.asarray(points_enu_m, dtype=float):
            if segment_is_free(plan_occ, self.grid, cur, p):     # a clear straight leg needs no planner
                pieces.append(p[None])
                cur = p
                continue
            leg = self.plan(plan_occ, known_occ, cur, p)
            evaluations += leg.evaluations
            if not leg.reached:
                skipped += 1
                continue
            pieces.append(leg.path_enu_m[1:])
            cur = leg.path_enu_m[-1]
        pts = drop_spurs(dedupe_points(np.vstack(pieces)))
        length = float(np.linalg.norm(np.diff(pts, axis=0), axis=1).sum())
        return PlannedPath(pts, len(pts) > 1, self.algorithm, length, 0, time.perf_counter() - t0,
                           pts[-1], f"{skipped} legs skipped" if skipped else "", evaluations)

    def _failed(self, goal: np.ndarray, t0: float, msg: str, evaluations: int = 0) -> PlannedPath:
        return PlannedPath(np.zeros((0, 3)), False, self.algorithm, 0.0, 0, time.perf_counter() - t0, goal,
                           msg, evaluations)


def _evaluations(res: object) -> int:
    """The objective evaluations a planning result reports (0 if its API does not say)."""
    return int(getattr(res, "evaluations", 0) or 0)


def path_ahead(path_enu_m: np.ndarray, pos_enu_m: np.ndarray) -> np.ndarray:
    """The part of a polyline still ahead of a point: the point, then the vertices after the segment
    nearest to it."""
    pts = np.asarray(path_enu_m, dtype=float)
    if len(pts) < 2:
        return np.vstack([pos_enu_m, pts[-1:]])
    a, b = pts[:-1], pts[1:]
    ab = b - a
    u = np.clip(((pos_enu_m - a) * ab).sum(1) / np.maximum((ab**2).sum(1), 1e-12), 0.0, 1.0)
    k = int(np.argmin(np.linalg.norm(a + u[:, None] * ab - pos_enu_m, axis=1)))
    return np.vstack([pos_enu_m, pts[k + 1:]])


def smooth_cells(plan_occ: np.ndarray, cells: np.ndarray, grid: GridSpec) -> np.ndarray:
    """Cell path → smoothed, collision-checked, thinned waypoints in ENU metres (uavnav.planning)."""
    from uavnav.planning.smoothing import smooth_path

    sp = smooth_path(plan_occ, cells, cell_size_m=grid.cell_size_m)
    pts = np.asarray(sp.waypoints_enu_m, dtype=float)
    if not path_is_free(plan_occ, grid, pts):   # the smoother guarantees it; the runner checks anyway
        pts = grid.cell_to_enu(cells)
    return pts


def drop_spurs(pts: np.ndarray, tol_m: float = 0.05) -> np.ndarray:
    """The points without out-and-back spurs A -> B -> A (within ``tol_m``): B and the second A go.

    A leg to a point inside the clearance band ends at that point moved to the band's edge, and the next
    leg starts back at the free cell the planner reached: a spur of 0.7-2 m at a sharp turn, which a
    vehicle arriving at speed overruns towards the obstacle it was moved away from (map5 seed 93,
    search_and_capture seed 90). The free cell is within a cell of the point, so a sweep still passes it.
    """
    out = list(np.asarray(pts, dtype=float))
    i = 1
    while i + 1 < len(out) and len(out) > 3:      # (a path of one spur stays: it is all there is)
        if float(np.linalg.norm(out[i + 1] - out[i - 1])) <= tol_m:
            del out[i:i + 2]
            i = max(i - 1, 1)
        else:
            i += 1
    return np.array(out).reshape(-1, 3)


def dedupe_points(pts: np.ndarray, tol_m: float = 0.05) -> np.ndarray:
    """The points without those within ``tol_m`` of the one kept before them."""
    keep = [0]
    for i in range(1, len(pts)):
        if np.linalg.norm(pts[i] - pts[keep[-1]]) > tol_m:
            keep.append(i)
    return pts[keep]
