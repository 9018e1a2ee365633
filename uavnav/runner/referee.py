"""The referee: judges the run against ground truth, which the runner's decisions never see.

It is fed every position the vehicle reported (not the plan) and the tracker's estimates, and keeps:
- captures: a target is captured the first time a reported UAV position is within the capture radius of
  the target's true position at that report's time while the target is present;
- safety: the minimum distance from a reported position to any static obstacle present at that time
  (FIO, density fill and the FRO cubes that have appeared: the ground truth, a superset of the known
  map); the same to the static obstacles the runner had known for at least ``react_s`` (an FRO cube
  that pops up closer than the braking distance cannot be avoided: the first number shows those, the
  second judges the runner); and to the dynamic obstacles;
- tracking quality: OSPA per scan between the tracks and the present, uncaptured targets inside the
  sensor's range,
  and the position error of each converged track paired with its target (for RMSE per target).
"""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass, field

import numpy as np
from scipy.optimize import linear_sum_assignment

from uavnav.runner.geometry import distance_to_occupied_m
from uavnav.tracking import TrackingScore, TrackSnapshot, rmse
from uavnav.world import World


@dataclass(frozen=True)
class Capture:
    """A target reached: when, where the target truly was, how close the UAV got at that report."""

    target_id: str
    time_s: float
    true_pos_enu_m: np.ndarray
    uav_pos_enu_m: np.ndarray
    distance_m: float


@dataclass
class Referee:
    """Ground-truth bookkeeping of one run (see the module docstring)."""

    world: World
    capture_radius_m: float
    sensor_radius_m: float
    converged_hits: int = 10          # a track counts for RMSE once it has this many updates
    ospa_c_m: float = 10.0
    ospa_p: float = 2.0
    captures: dict[str, Capture] = field(default_factory=dict)
    flown: list[tuple[float, np.ndarray]] = field(default_factory=list)
    min_obstacle_m: float = float("inf")
    min_obstacle_at: tuple[float, np.ndarray] | None = None
    min_dynamic_m: float = float("inf")
    react_s: float = 5.0              # an obstacle counts as known once it has been known this long
    min_known_obstacle_m: float = float("inf")
    min_known_obstacle_at: tuple[float, np.ndarray] | None = None
    score: TrackingScore = field(init=False)
    known_since_s: np.ndarray = field(init=False, repr=False)
    prior: np.ndarray | None = None   # obstacles known before the run (the FIO)
    errors_by_target: dict[str, list[np.ndarray]] = field(default_factory=dict)
    _static_anchor: tuple[np.ndarray, float, int] | None = field(default=None, init=False, repr=False)
    _known_anchor: tuple[np.ndarray, float, int, float] | None = field(default=None, init=False, repr=False)
    _dynamic_anchor: tuple[float, np.ndarray, float] | None = field(default=None, init=False, repr=False)
    _dynamic_speed_m_s: float = field(default=0.0, init=False, repr=False)
    _known_later: deque[float] = field(default_factory=deque, init=False, repr=False)

    def __post_init__(self) -> None:
        self.score = TrackingScore(self.ospa_c_m, self.ospa_p)
        self.known_since_s = np.full(self.world.grid.size_cells, np.inf)
        if self.prior is not None:
            self.known_since_s[self.prior] = -np.inf
        self._dynamic_speed_m_s = max((d.speed_m_s for d in self.world.dynamic), default=0.0)

    def note_known_change(self, t_s: float, new_occupied: np.ndarray, cleared: np.ndarray) -> None:
        """The runner's known map changed at ``t_s`` (for the known-obstacle distance)."""
        self._known_anchor = None
        if len(new_occupied):
            self._known_later.append(t_s + self.react_s)     # when these count as known
            c = new_occupied
            self.known_since_s[c[:, 0], c[:, 1], c[:, 2]] = t_s
        if len(cleared):
            c = cleared
            self.known_since_s[c[:, 0], c[:, 1], c[:, 2]] = np.inf

    # -- vehicle reports ---------------------------------------------------------------------------
    def observe_uav(self, t_s: float, pos_enu_m: np.ndarray, *, airborne: bool = True) -> list[Capture]:
        """One reported position; returns the captures it made."""
        pos = np.asarray(pos_enu_m, dtype=float)
        self.flown.append((t_s, pos))
        if airborne:
            self._observe_obstacles(t_s, pos)
        new = []
        for g in self.world.targets:
            if g.id in self.captures or not g.present(t_s):
                continue
            true = g.position_enu_m(t_s)
            dist = float(np.linalg.norm(true - pos))
            if dist <= self.capture_radius_m:
                cap = Capture(g.id, t_s, true, pos, dist)
                self.captures[g.id] = cap
                new.append(cap)
        return new

    def _observe_obstacles(self, t_s: float, pos: np.ndarray) -> None:
        """The safety minima for one airborne report.

        Every distance is 1-Lipschitz in the UAV's position (the dynamic one also in time, at the
        obstacles' top speed), so an exact one is skipped while a lower bound from the last exact one
        shows that no new minimum is possible. The result is the same; at 10 reports per simulated
        second and speed-up 10 the exact distances took a third of the loop's time on a busy machine.
        An anchor holds while its obstacles do: cubes appear at run time and cells become known
        (``react_s`` after :meth:`note_known_change`).
        """
        occ = self.world.static_occupancy
        n_occ = len(self.world.fro_appeared)     # the only way static obstacles change
        reach = 4.0 * self.world.cell_size_m
        a = self._static_anchor
        low = -np.inf if a is None or a[2] != n_occ else a[1] - float(np.linalg.norm(pos - a[0]))
        if low < self.min_obstacle_m:
            low = distance_to_occupied_m(occ, self.world.grid, pos, reach)
            self._static_anchor = (pos, low, n_occ)
            if low < self.min_obstacle_m:
                self.min_obstacle_m, self.min_obstacle_at = low, (t_s, pos)
        k = self._known_anchor       # the known obstacles are a subset of all: never nearer
        if k is not None and k[2] == n_occ and t_s < k[3]:
            low = max(low, k[1] - float(np.linalg.norm(pos - k[0])))
        if low < self.min_known_obstacle_m:
            cutoff = t_s - self.react_s
            known = (self.known_since_s <= cutoff) & occ
            dk = distance_to_occupied_m(known, self.world.grid, pos, reach)
            while self._known_later and self._known_later[0] <= cutoff + self.react_s:
                self._known_later.popleft()
            until = self._known_later[0] if self._known_later else np.inf
            self._known_anchor = (pos, dk, n_occ, until)
            if dk < self.min_known_obstacle_m:
                self.min_known_obstacle_m, self.min_known_obstacle_at = dk, (t_s, pos)
        if not self.world.dynamic:
            return
        b = self._dynamic_anchor
        low = -np.inf if b is None or t_s < b[0] else \
            b[2] - float(np.linalg.norm(pos - b[1])) - self._dynamic_speed_m_s * (t_s - b[0])
        if low < self.min_dynamic_m:
            d = float(np.linalg.norm(self.world.dynamic_positions_enu_m(t_s) - pos, axis=1).min())
            self._dynamic_anchor = (t_s, pos, d)
            self.min_dynamic_m = min(self.min_dynamic_m, d)

    # -- tracker output ----------------------------------------------------------------------------
    def observe_tracks(self, t_s: float, uav_pos_enu_m: np.ndarray,
                       tracks: tuple[TrackSnapshot, ...]) -> float:
        """Score one scan; returns its OSPA (metres)."""
        r = self.sensor_radius_m
        uav = np.asarray(uav_pos_enu_m, dtype=float)
        # (a captured target is out of play: the sensor no longer reports it and the tracker drops its
        # track, so it is no longer a target the tracks are scored against)
        truths = [(g.id, g.position_enu_m(t_s)) for g in self.world.targets
                  if g.present(t_s) and g.id not in self.captures]
        truths = [(i, p) for i, p in truths if np.linalg.norm(p - uav) <= r]
        est = [s for s in tracks if np.linalg.norm(s.pos_enu_m - uav) <= r]
        value = self.score.add([s.pos_enu_m for s in est], [p for _, p in truths], count_error=False)
        # RMSE: tracks that have converged and were updated in this scan (not coasting on prediction)
        conv = [s for s in est if s.hits >= self.converged_hits and s.last_update_s >= t_s - 1e-9]
        if conv and truths:
            e = np.array([s.pos_enu_m for s in conv])
            tp = np.array([p for _, p in truths])
            dist = np.linalg.norm(e[:, None] - tp[None], axis=-1)
            rows, cols = linear_sum_assignment(np.minimum(dist, self.ospa_c_m))
            for ri, ci in zip(rows, cols, strict=True):
                if dist[ri, ci] < self.ospa_c_m:
                    self.errors_by_target.setdefault(truths[ci][0], []).append(e[ri] - tp[ci])
        return value

    # -- summaries ---------------------------------------------------------------------------------
    def flown_track(self) -> np.ndarray:
        return np.array([p for _, p in self.flown]).reshape(-1, 3)

    def rmse_by_target(self) -> dict[str, float]:
        return {k: rmse(np.array(v)) for k, v in self.errors_by_target.items()}

    def rmse_all(self) -> float:
        allv = [e for v in self.errors_by_target.values() for e in v]
        return rmse(np.array(allv)) if allv else float("nan")
