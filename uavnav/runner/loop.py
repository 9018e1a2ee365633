"""The closed search-and-capture loop over the whole stack.

    connect → take off → SEARCH (lawnmower mission) → a confirmed track → PURSUE:
        intercept point of the track (tracking.prediction) → plan on the known map (hGSO default) →
        smooth → upload a mission (AUTO), or follow the path by GUIDED repositions when an upload would
        take too long → monitor → replan when the known map blocks the path (a runtime FRO, a dynamic
        obstacle) or the intercept point has moved beyond a threshold → close in by GUIDED repositions
        to the moving intercept once it is in line of sight
    → capture (the referee: a reported position within the capture radius of the true target) → next
    target, back to SEARCH when none is tracked → RTL when all are captured or the time budget is spent.

World time is the vehicle's clock (``time_boot_ms`` of its position reports, from the first report of
the run), so the world and the vehicle stay in step at any speed-up; while the runner plans, the vehicle
flies on and the world moves with it. So before every plan the vehicle is sent braking to its stop point
along a checked line, the plan starts there, and the new path is flown from the newest report through
it. The vehicle's reports, not the plan, are where the UAV is. Every wait is bounded; a dead link ends
the run with status ``link_lost`` (exit code 1).
"""

from __future__ import annotations

import copy
import dataclasses
import itertools
import logging
import math
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from uavnav.errors import LinkError, MissionError, UavnavError
from uavnav.geo import GeoOrigin
from uavnav.mission import Mission, MissionEnd, mission_from_path
from uavnav.runner.geometry import (
    clearance_m,
    margin_cells,
    planning_occupancy,
    safe_point_near,
    segment_clearance_m,
    segment_is_free,
    segments_distance_m,
)
from uavnav.runner.pathing import PathPlanner, PlannedPath, dedupe_points, path_ahead
from uavnav.runner.referee import Capture, Referee
from uavnav.runner.search import lawnmower
from uavnav.runner.vehicle import Telemetry, VehicleIO
from uavnav.tracking import Detection, Tracker, TrackSnapshot, TrackStatus, intercept_filter
from uavnav.world import Scenario, World
from uavnav.world.sensing import KnownMap, KnownUpdate, SensorModel

log = logging.getLogger(__name__)

SEARCH, PURSUE, RTL, DONE = "search", "pursue", "rtl", "done"


@dataclass(frozen=True)
class RunOptions:
    """Knobs of the loop (defaults suit the shipped scenario on the bundled mock)."""

    algorithm: str | None = None            # None: the scenario's planner.algorithm
    seed: int | None = None                 # None: the scenario's seed
    flavour: str = "ardupilot"
    tick_s: float = 0.25                    # least world time between two sense/track/decide steps
    replan_min_interval_s: float = 2.0
    intercept_shift_fraction: float = 0.2   # replan when the intercept moves > this × distance to go ...
    intercept_shift_min_m: float = 8.0      # ... and more than this
    direct_range_m: float = 45.0            # GUIDED straight at the intercept when in line of sight
    waypoint_accept_m: float = 1.0          # GUIDED path following: next waypoint when this close (a
                                            # larger radius cuts corners into the safety margin)
    mission_accept_m: float = 1.0           # NAV_WAYPOINT acceptance radius of uploaded missions
    max_plan_failures: int = 3              # per target, then it is given up as unreachable
    upload_fraction: float = 0.15           # upload only if it takes < this share of the time to go
    link_timeout_wall_s: float = 5.0
    takeoff_timeout_s: float = 60.0         # world seconds
    intercept_horizon_s: float = 300.0
    max_pursuit_s: float = 180.0            # world seconds on one track before it is dropped
    stall_s: float = 20.0                   # a sweep that gets the UAV nowhere for this long is flown anew
    upload_min_time_to_go_s: float = 15.0   # pursuit paths shorter than this are flown by GUIDED
    tracking_allowance_m: float = 1.0       # how far the vehicle may stray from a straight leg: added
                                            # to the safety margin for the planning map, band-edge
                                            # goals and mission corners (the clearance)
    carrot_h_m: float = 12.0                # GUIDED steps: at most this far ahead horizontally ...
    carrot_v_m: float = 3.0                 # ... and vertically
    ceiling_margin_m: float = 9.0           # paths stay below max(search alt, UAV, goal) + this
    brake_accel_m_s2: float = 2.5           # the deceleration the vehicle stops with (ArduCopter
                                            # WPNAV_ACCEL 2.5, PX4 MPC_ACC_HOR 3): new paths start
                                            # where it comes to rest, not where it is
    hold_range_m: float = 20.0              # a block nearer than this, plus the flight during a plan,
                                            # stops the vehicle before replanning; a farther one is
                                            # replanned round while it flies on along the old path
    corner_radius_m: float = 2.0            # an autopilot turns for the next leg this far from a
                                            # waypoint (ArduCopter WPNAV_RADIUS; PX4 the item's radius)
    corner_hold_s: float = 1.0              # so missions stop (hold) at corners nearer an obstacle than
                                            # the clearance plus that radius (ArduPilot: whole seconds)
    track_sense_spacing_m: float = 10.0     # between two steps the world is advanced and sensed along
                                            # the reported track at points this far apart


@dataclass(frozen=True)
class Progress:
    """What the live view shows after each step."""

    time_s: float
    phase: str
    uav_enu_m: np.ndarray
    captured: int
    targets: int
    tracks: int
    pursuing: int | None
    replans: int
    uploads: int
    message: str


@dataclass
class RunResult:
    """Everything the report needs (see uavnav.runner.report)."""

    status: str                   # completed | time_budget_spent | link_lost | error
    message: str
    world: World
    referee: Referee
    estimates_at_capture: dict[str, np.ndarray]
    track_at_capture: dict[str, int]
    given_up: dict[str, str]      # track id (as text) -> reason
    stats: dict[str, Any]
    true_tracks: dict[str, np.ndarray]
    est_tracks: dict[int, np.ndarray]
    last_mission: Mission | None
    events: list[tuple[float, str, str]]
    sim_time_s: float
    wall_time_s: float

    @property
    def all_captured(self) -> bool:
        return len(self.referee.captures) == len(self.world.targets)


@dataclass
class _Pursuit:
    track_id: int
    path: PlannedPath | None = None
    mode: str = "none"                     # none | auto | guided | direct
    wp_index: int = 0
    goal_enu_m: np.ndarray | None = None
    last_plan_s: float = -math.inf
    last_goto_enu_m: np.ndarray | None = None
    failures: int = 0
    started_s: float = 0.0


@dataclass
class _Stats:
    plans: int = 0
    plan_failures: int = 0
    replans: int = 0
    uploads: int = 0
    upload_items: int = 0
    upload_wall_s: float = 0.0
    repositions: int = 0
    planned_length_m: float = 0.0
    fro_appeared: int = 0
    planned_turns: int = 0
    plan_wall_s: float = 0.0
    replan_reasons: dict[str, int] = field(default_factory=dict)


class SearchAndCapture:
    """One run of the loop on ``vehicle`` for ``scenario`` (see the module docstring)."""

    def __init__(self, scenario: Scenario, vehicle: VehicleIO, options: RunOptions | None = None, *,
                 progress: Callable[[Progress], None] | None = None) -> None:
        self.sc = scenario
        self.vehicle = vehicle
        self.opt = options or RunOptions()
        self.progress = progress
        seed = scenario.seed if self.opt.seed is None else self.opt.seed
        self.seed = seed
        self.world = scenario.build_world(seed)
        self.grid = self.world.grid
        uav = scenario.uav
        self.uav = uav
        self.known = KnownMap.from_world(self.world)
        self.sensor = SensorModel.from_uav(uav)
        self.rng = np.random.default_rng([seed, 1])
        self.tracker = Tracker.default(max(uav.sensor_noise_sigma_m, 0.05))
        self.referee = Referee(self.world, uav.capture_radius_m, uav.sensor_radius_m,
                               prior=self.known.prior.copy())
        algo = self.opt.algorithm or scenario.planner.algorithm
        from uavnav.planning.api import scenario_params

        params = scenario_params(scenario)
        self.planner = PathPlanner(self.grid, algo, seed, params, margin_m=self._clear_m,
                                   min_margin_m=uav.safety_margin_m,
                                   goal_shift_m=max(0.8 * uav.capture_radius_m, self.grid.cell_size_m))
        self.stats = _Stats()
        self.events: list[tuple[float, str, str]] = []
        self.phase = SEARCH
        self.pursuit: _Pursuit | None = None
        self.captured_tracks: dict[int, str] = {}          # track id -> target id
        self.given_up: dict[int, str] = {}                 # track id -> reason
        self.banned: set[int] = set()                      # never chased again (reached, unreachable)
        self.dropped: dict[int, int] = {}                  # lost tracks -> their hits when dropped
        self.captured_filters: dict[str, Any] = {}         # target id -> copy of its track's filter
        self.captured_places: list[np.ndarray] = []
        self.estimates_at_capture: dict[str, np.ndarray] = {}
        self.track_at_capture: dict[str, int] = {}
        self.est_tracks: dict[int, list[np.ndarray]] = {}
        self.last_mission: Mission | None = None
        self.t = 0.0
        self.pos = np.zeros(3)
        self.vel = np.zeros(3)
        self._t_boot0 = 0.0
        self._plan_occ: np.ndarray | None = None
        self._guided_enu_m: np.ndarray | None = None     # the last GUIDED target, while it is flown
        self._handover: tuple[np.ndarray, np.ndarray, float] | None = None   # see _start_point
        self._moved_from, self._moved_t = np.zeros(3), 0.0   # where and when the UAV last got 3 m on
        self._step_s = self.opt.tick_s                    # world seconds between steps (measured)
        self._report_dt_s = 0.1                           # ... and between position reports
        self._pending_new: list[np.ndarray] = []       # newly occupied cells not yet checked against paths
        self._unsensed: list[tuple[float, np.ndarray]] = []   # reports since the last sensing (t, ENU)
        self._sensed_at_enu_m: np.ndarray | None = None       # where the sensor looked last
        self._plan_wall_ema_s = 0.5                    # wall seconds a plan takes (measured as we go)
        self._ceiling_cache: dict[int, np.ndarray] = {}
        self._search_points = np.zeros((0, 3))
        self._sweeps = 0                                 # full sweeps flown
        self._search_next = 0
        self._search_active = False
        self._search_retry_s = math.inf
        self._search_path: np.ndarray | None = None
        self._mission_end_enu_m: np.ndarray | None = None
        self._upload_s_per_item = 0.02                   # wall; refined by every upload
        self._wall0 = time.perf_counter()

    # ================================================================================== entry point
    def run(self) -> RunResult:
        status, message = "error", ""
        try:
            status, message = self._run()
        except LinkError as exc:
            status, message = "link_lost", f"link to the vehicle lost: {exc}"
            self._event("link", message)
        except MissionError as exc:
            status, message = "error", f"mission transfer failed: {exc}"
            self._event("error", message)
        if status != "link_lost":
            try:
                self.vehicle.return_to_launch()
                self._event("rtl", "return to launch")
            except UavnavError as exc:          # the run's outcome stands; say that RTL failed too
                message += f"; RTL failed: {exc}"
        return self._result(status, message)

    def _run(self) -> tuple[str, str]:
        first = self.vehicle.wait_newer(-1.0, self.opt.link_timeout_wall_s)
        self._t_boot0 = first.time_boot_s
        self._event("takeoff", f"arming and taking off to {self.uav.takeoff_alt_m:.1f} m")
        self.vehicle.arm_and_takeoff(self.uav.takeoff_alt_m)
        # anchored once the vehicle is ready: before its EKF has an origin, ArduCopter reports 0°, 0°
        # (the scenario was anchored in the Gulf of Guinea, 4,700 km from its home); and it sets home
        # again where it arms. The reports from before are on the ground and not judged.
        self.vehicle.drain()
        self._anchor(self.vehicle.latest())
        self._ingest()
        self._wait_altitude(self.uav.takeoff_alt_m * 0.9)
        self._search_points = self._lawnmower()
        self._start_search()
        budget = self.sc.time_budget_s
        last_step = -math.inf
        while True:
            self._ingest()
            if self.t - last_step < self.opt.tick_s:
                self.vehicle.wait_newer(self._t_boot0 + self.t, self._wall_timeout())
                continue
            if last_step > -math.inf:
                self._step_s = 0.8 * self._step_s + 0.2 * (self.t - last_step)
            last_step = self.t
            self._step()
            if self.referee.captures.keys() >= {g.id for g in self.world.targets}:
                return "completed", f"all {len(self.world.targets)} targets captured at t = {self.t:.1f} s"
            if self.t >= budget:
                missing = sorted({g.id for g in self.world.targets} - self.referee.captures.keys())
                return "time_budget_spent", (f"time budget of {budget:.0f} s spent with "
                                             f"{len(missing)} target(s) not captured: {', '.join(missing)}")

    # ================================================================================== sensing
    def _ingest(self) -> None:
        """Take in every report since the last call: referee (captures, safety) and the UAV's position."""
        reports = list(self.vehicle.drain())
        for rep in reports:
            t = rep.time_boot_s - self._t_boot0
            if t < self.t - 1e-6:                 # stale or duplicated report
                continue
            pos = self._enu(rep)
            if t > self.t:
                self._report_dt_s = 0.9 * self._report_dt_s + 0.1 * min(t - self.t, 2.0)
            self.t, self.pos = t, pos
            self.vel = np.asarray(rep.vel_enu_m_s, dtype=float)
            self._unsensed.append((t, pos))
            # after the state is this report's: a capture starts the next search from here
            for cap in self.referee.observe_uav(t, pos, airborne=rep.relative_alt_m > 1.0):
                self._on_capture(cap)

    def _sense(self) -> tuple[Any, Any]:
        """Bring the world to the vehicle's time, sense from where the vehicle is, update the known map.

        The world and the sensor follow the vehicle's reports, not the loop's steps: a plan and an upload
        on a busy machine hold the loop for seconds of wall time (on the mock at speed-up 10, 25-130 s
        of flight between two steps were measured), and stepped once from the step's position the world
        let run-time cubes appear where the vehicle had meanwhile flown, and the sensor never saw what
        it passed (it flew through a cube, came back and planned through it again). So between two
        steps the world is advanced to, and sensed from, points of the reported track
        ``track_sense_spacing_m`` apart (well inside the sensor's range, so its view sweeps the whole
        corridor), and last from the newest report. What was seen on the way is known from now on, the
        step's time. The returned observation is the newest one (the tracker's scan).
        """
        track, self._unsensed = self._unsensed, []
        if not track or track[-1][0] < self.t:
            track.append((self.t, self.pos))
        spacing = self.opt.track_sense_spacing_m
        last_p = self._sensed_at_enu_m
        new_occ: list[np.ndarray] = []
        cleared: list[np.ndarray] = []
        obs = None
        for i, (t, p) in enumerate(track):
            if i < len(track) - 1 and last_p is not None and float(np.linalg.norm(p - last_p)) < spacing:
                continue
            last_p = p
            dt = t - self.world.time_s
            change = self.world.step(dt, p) if dt > 0 else None
            if change is not None and change.appeared:
                self.stats.fro_appeared += len(change.appeared)
            obs = self.sensor.sense(self.world, p, self.rng)
            upd = self.known.integrate(obs)
            if len(upd.new_occupied):
                new_occ.append(upd.new_occupied)
            if len(upd.cleared):
                cleared.append(upd.cleared)
        self._sensed_at_enu_m = last_p
        # the net change (a moving obstacle's cell can be seen taken at one point and free at the next)
        known = self.known.occupancy
        occ_new = _net_cells(new_occ, known, True)
        occ_cleared = _net_cells(cleared, known, False)
        if len(occ_new) or len(occ_cleared):
            self._plan_occ = None
            self._pending_new.append(occ_new)
            self.referee.note_known_change(self.t, occ_new, occ_cleared)
        return obs, KnownUpdate(occ_new, occ_cleared)

    def _step(self) -> None:
        t, pos = self.t, self.pos
        obs, _ = self._sense()
        new = np.vstack(self._pending_new) if self._pending_new else None
        self._pending_new = []
        # A captured target is out of play (caught): the sensor no longer reports it. This is the world's
        # rule, applied to the sensor's output; the tracker and the runner's choices never see identities.
        dets = [Detection(t, d.pos_enu_m) for d, tid in zip(obs.detections, obs.truth_ids, strict=True)
                if tid not in self.referee.captures]
        r2 = self.sensor.radius_m ** 2
        tracks = self.tracker.step(t, dets, in_view=lambda p: float(((p - pos) ** 2).sum()) <= r2)
        conf = tuple(s for s in tracks if s.status in (TrackStatus.CONFIRMED, TrackStatus.LOST))
        self.referee.observe_tracks(t, pos, conf)
        for s in conf:
            self.est_tracks.setdefault(s.track_id, []).append(np.r_[t, s.pos_enu_m])
        if np.linalg.norm(pos - self._moved_from) > 3.0 or self.phase != SEARCH:
            self._moved_from, self._moved_t = pos.copy(), t
        if self.phase == SEARCH:
            self._search_step(conf, new)
        elif self.phase == PURSUE and self.pursuit is not None:
            self._pursue_step(conf, new)
        self._report_progress()

    # ================================================================================== search
    def _lawnmower(self) -> np.ndarray:
        return lawnmower(self.grid, self._sweep_alt_m(), self.sensor.radius_m)

    def _sweep_alt_m(self) -> float:
        """The search altitude: the take-off altitude, and on every second repeat sweep a higher one
        (h + R/2, below 0.9 R), which a moving target that has climbed out of the first band is seen
        from (the sensor is a sphere: from height h it sees heights h ± √(R² − r²))."""
        h, r = self.uav.takeoff_alt_m, self.sensor.radius_m
        high = min(h + r / 2.0, 0.9 * r)
        return high if self._sweeps % 2 == 1 and high > h + 1.0 else h

    def _start_search(self) -> None:
        """(Re)start the sweep from the nearest remaining lane point (wrapping around the pattern)."""
        self.phase = SEARCH
        if self._search_next >= len(self._search_points):
            # a full sweep done: the next at the other altitude, flown the other way (its lanes begin
            # at the end where the last sweep ended)
            self._sweeps += 1
            self._search_points = self._lawnmower()
            if self._sweeps % 2 == 1:
                self._search_points = self._search_points[::-1].copy()
            self._search_next = 0
        pts = self._search_points
        rest = pts[self._search_next:]
        # resume at the next lane point, or the one after it if that is nearer (a lane half flown)
        k = int(np.argmin(np.linalg.norm(rest[:2] - self.pos, axis=1)))
        self._search_next += k
        rest = pts[self._search_next:]
        stop = self._brake()
        occ = self._planning_occ(self._search_ceiling_m())
        path = self._lead_in(occ, stop, self.planner.plan_through(occ, self.known.occupancy, stop, rest))
        self._count_plan(path)
        if not path.reached:
            self._event("search", f"no search path from here ({path.message}); holding, retrying")
            self._search_path = None
            self._search_active = False
            self._search_retry_s = self.t + 5.0
            # skip the lane point that could not be reached so the next try goes on with the pattern
            self._search_next += 1
            return
        self._search_path = path.path_enu_m
        self._fly_path(path.path_enu_m, prefer_upload=True)
        self._search_active = True
        self._event("search", f"sweeping {len(rest)} lane points ({path.length_m:.0f} m)")

    def _search_step(self, conf: tuple[TrackSnapshot, ...], new_occupied: np.ndarray | None) -> None:
        # lane points passed
        pts = self._search_points
        while self._search_next < len(pts) and \
                np.linalg.norm(pts[self._search_next] - self.pos) < 6.0:
            self._search_next += 1
        target = self._choose_target(conf)
        if target is not None:
            self._begin_pursuit(target)
            return
        if self._search_next >= len(pts):
            self._event("search", "sweep finished without a target in hand; sweeping again")
            self._start_search()
            return
        if self._search_path is not None and self._blocks_ahead(self._search_path, new_occupied):
            self._replan_reason("search path blocked")
            start = self._start_point(self._search_path, new_occupied)   # brakes first if it must
            occ = self._planning_occ(self._search_ceiling_m())
            path = self._lead_in(occ, start, self.planner.repair(occ, self.known.occupancy, start,
                                                                 self._search_path))
            self._count_plan(path)
            if path.reached:
                self._search_path = path.path_enu_m
                self._fly_path(path.path_enu_m, prefer_upload=True)
            else:
                self._start_search()
            return
        if (self._search_active and self._mission_finished()) or \
                (not self._search_active and self.t >= self._search_retry_s):
            self._start_search()
            return
        if self._search_active and self.t - self._moved_t > self.opt.stall_s:
            # a mission that does not get the vehicle anywhere (not started, lost, held): fly anew
            self._event("search", f"no progress for {self.opt.stall_s:.0f} s; replanning the sweep")
            self._moved_t = self.t
            self._start_search()

    # ================================================================================== pursuit
    def _choose_target(self, conf: tuple[TrackSnapshot, ...]) -> TrackSnapshot | None:
        """The confirmed track to chase: soonest reached, tracks that may be a captured target last."""
        best, best_key = None, (True, math.inf)
        for s in conf:
            if s.status is not TrackStatus.CONFIRMED or s.track_id in self.captured_tracks:
                continue
            if s.track_id in self.banned:
                continue
            if not self._in_world(s.pos_enu_m):
                continue                       # a diverged filter: no target is out there
            dropped_at = self.dropped.get(s.track_id)
            if dropped_at is not None and s.hits < dropped_at + self.tracker.initiator.m:
                continue                       # dropped as lost: only again once clearly re-acquired
            key = (self._maybe_captured(s), float(np.linalg.norm(s.pos_enu_m - self.pos)))
            if key < best_key:
                best, best_key = s, key
        return best

    def _maybe_captured(self, s: TrackSnapshot) -> bool:
        """Could this track be a target already captured? Inside the 99.9 % gate of a captured target's
        last filter predicted to now, or at a place where a capture happened (static targets)."""
        if any(np.linalg.norm(s.pos_enu_m - p) < 2 * self.uav.capture_radius_m
               for p in self.captured_places):
            return True
        from scipy.stats import chi2

        gamma = chi2.ppf(0.999, 3)
        for f in self.captured_filters.values():
            pos, _, cov = f.forecast(max(self.t, f.time_s))
            d = s.pos_enu_m - pos
            if float(d @ np.linalg.solve(cov + s.pos_cov_m2, d)) <= gamma:
                return True
        return False

    def _begin_pursuit(self, s: TrackSnapshot) -> None:
        self.phase = PURSUE
        self.pursuit = _Pursuit(s.track_id, started_s=self.t)
        self._search_active = False
        self._event("pursue", f"pursuing track {s.track_id} at {_fmt(s.pos_enu_m)}")
        self._pursue_step((s,), None, force=True)

    def _pursue_step(self, conf: tuple[TrackSnapshot, ...], new_occupied: np.ndarray | None, *,
                     force: bool = False) -> None:
        pu = self.pursuit
        assert pu is not None
        snap = next((s for s in self.tracker.tracks() if s.track_id == pu.track_id), None)
        if snap is None:
            self._give_up(pu.track_id, "track deleted (target not seen again)")
            return
        if not self._in_world(snap.pos_enu_m):
            # on the real ArduCopter a diverged track at (784, -76, -576) m took the vehicle 114 m
            # up, among the cubes, chasing an intercept clipped to the grid's edge
            self._give_up(pu.track_id, f"track estimated outside the world at {_fmt(snap.pos_enu_m)}",
                          ban=True)
            return
        filt = self.tracker.filter_of(pu.track_id)
        if np.linalg.norm(snap.pos_enu_m - self.pos) < 0.75 * self.uav.capture_radius_m:
            # at the track and no capture: a target captured before (re-detected) or a false track
            self._give_up(pu.track_id, "reached it without a new capture (already captured or false)",
                          ban=True)
            return
        if self.t - pu.started_s > self.opt.max_pursuit_s:
            self._give_up(pu.track_id, f"not reached within {self.opt.max_pursuit_s:.0f} s")
            return
        if snap.status is TrackStatus.LOST:
            # Coasting: go where it should be; if we are there and it is not, stop chasing a ghost.
            pred = filt.forecast(self.t)[0]
            if np.linalg.norm(pred - self.pos) < max(3 * self.uav.capture_radius_m, 10.0):
                self._give_up(pu.track_id, "target not where its track predicts (lost)")
                return
        icpt = intercept_filter(filt, self.pos, self.uav.speed_m_s, self.t,
                                horizon_s=self.opt.intercept_horizon_s)
        goal = self._clip_goal(icpt.point_enu_m)
        dist = float(np.linalg.norm(goal - self.pos))
        # Close in directly once the intercept is near and in line of sight.
        aim = self._aim_point(goal)
        if aim is not None and dist <= self.opt.direct_range_m and self._line_of_sight(aim):
            carrot = self._carrot(aim)
            if pu.mode != "direct" or pu.last_goto_enu_m is None or \
                    np.linalg.norm(carrot - pu.last_goto_enu_m) > 0.5:
                self._goto(carrot)
                pu.last_goto_enu_m = carrot
            pu.mode = "direct"
            pu.goal_enu_m = goal
            return
        reason = None
        if force or pu.path is None:
            reason = "new target" if force else "no path"
        elif pu.mode == "direct":
            reason = "left line of sight"
        elif self._blocks_ahead(pu.path.path_enu_m, new_occupied):
            reason = "path blocked by a newly seen obstacle"
        elif pu.goal_enu_m is not None and np.linalg.norm(goal - pu.goal_enu_m) > max(
                self.opt.intercept_shift_min_m, self.opt.intercept_shift_fraction * dist):
            reason = "intercept moved"
        elif pu.mode == "auto" and self._mission_finished():
            reason = "path flown, target not reached"
        # a blocked path and a lost line of sight are flown no further: replan (braking first) at once
        urgent = reason is not None and (reason.startswith("path blocked") or reason == "left line of sight")
        if reason is not None and (force or urgent or
                                   self.t - pu.last_plan_s >= self.opt.replan_min_interval_s):
            self._plan_pursuit(goal, reason, first=force, new_cells=new_occupied)
        elif pu.mode == "guided":
            self._follow_guided()

    def _plan_pursuit(self, goal: np.ndarray, reason: str, *, first: bool,
                      new_cells: np.ndarray | None = None) -> None:
        pu = self.pursuit
        assert pu is not None
        if not first:
            self._replan_reason(reason)
        blocked = reason.startswith("path blocked")
        if pu.path is not None and pu.mode in ("auto", "guided") and \
                (blocked or reason.startswith(("intercept moved", "path flown"))):
            start = self._start_point(pu.path.path_enu_m, new_cells if blocked else None)
        else:
            start = self._brake()
        occ = self._planning_occ(self._pursuit_ceiling_m(goal))
        if blocked and pu.path is not None:
            old = np.vstack([pu.path.path_enu_m[:-1], goal])
            path = self.planner.repair(occ, self.known.occupancy, start, old)
        else:
            path = self.planner.plan(occ, self.known.occupancy, start, goal)
        path = self._lead_in(occ, start, path)
        self._count_plan(path)
        pu.last_plan_s = self.t
        if not path.reached:
            pu.failures += 1
            self._event("plan", f"no path to track {pu.track_id} ({path.message}); "
                        f"failure {pu.failures}/{self.opt.max_plan_failures}; holding")
            # braking to the stop point, not flying on along a path a new obstacle may block; plan
            # again (reason "no path") after the replan interval
            pu.path, pu.mode = None, "none"
            if pu.failures >= self.opt.max_plan_failures:
                self._give_up(pu.track_id, f"unreachable: {path.message}", ban=True)
            return
        pu.path, pu.goal_enu_m = path, goal
        pu.mode = self._fly_path(path.path_enu_m, prefer_upload=False)
        pu.wp_index = 1
        self._event("plan", f"{reason}: {path.algorithm} path of {path.length_m:.0f} m, "
                    f"{len(path.path_enu_m)} waypoints, flown by {pu.mode}")

    def _follow_guided(self) -> None:
        pu = self.pursuit
        assert pu is not None and pu.path is not None
        pts = pu.path.path_enu_m
        while pu.wp_index < len(pts) - 1 and np.linalg.norm(pts[pu.wp_index] - self.pos) < \
                self.opt.waypoint_accept_m:
            pu.wp_index += 1
        wp = self._carrot(pts[min(pu.wp_index, len(pts) - 1)])
        if pu.last_goto_enu_m is None or np.linalg.norm(wp - pu.last_goto_enu_m) > 0.5:
            self._goto(wp)
            pu.last_goto_enu_m = wp

    def _carrot(self, target: np.ndarray) -> np.ndarray:
        """A point on the straight line to ``target``, at most ``carrot_h_m`` ahead horizontally and
        ``carrot_v_m`` vertically. An autopilot flies a far GUIDED target with its horizontal and vertical
        speeds limited apart, so the flown track bends away from the straight (checked) line; re-issued
        short steps keep it on the line."""
        d = np.asarray(target, dtype=float) - self.pos
        dh, dz = float(np.linalg.norm(d[:2])), abs(float(d[2]))
        f = min(1.0, self.opt.carrot_h_m / dh if dh > 1e-9 else 1.0,
                self.opt.carrot_v_m / dz if dz > 1e-9 else 1.0)
        return self.pos + f * d

    def _give_up(self, track_id: int, reason: str, *, ban: bool = False) -> None:
        self.given_up[track_id] = reason
        if ban:
            self.banned.add(track_id)
        else:
            snap = next((s for s in self.tracker.tracks() if s.track_id == track_id), None)
            self.dropped[track_id] = snap.hits if snap is not None else 0
        self._event("pursue", f"track {track_id} given up: {reason}")
        self.pursuit = None
        self._start_search()

    def _on_capture(self, cap: Capture) -> None:
        # Which track was it? The live track nearest the capture point (what the payload would report).
        best, best_d = None, math.inf
        for s in self.tracker.confirmed():
            d = float(np.linalg.norm(s.pos_enu_m - cap.uav_pos_enu_m))
            if d < best_d:
                best, best_d = s, d
        self._event("capture", f"{cap.target_id} captured at t = {cap.time_s:.1f} s "
                    f"({cap.distance_m:.1f} m from the UAV)")
        if best is not None and best_d < 3 * self.uav.capture_radius_m + 3 * self.sensor.noise_sigma_m + 5:
            self.captured_tracks[best.track_id] = cap.target_id
            self.captured_filters[cap.target_id] = copy.deepcopy(self.tracker.filter_of(best.track_id))
            self.estimates_at_capture[cap.target_id] = best.pos_enu_m.copy()
            self.track_at_capture[cap.target_id] = best.track_id
        self.captured_places.append(cap.uav_pos_enu_m.copy())
        if self.pursuit is not None and (best is None or best.track_id == self.pursuit.track_id):
            self.pursuit = None
            if len(self.referee.captures) < len(self.world.targets):
                self._start_search()
            else:
                self.phase = DONE

    # ================================================================================== flying
    def _fly_path(self, path_enu_m: np.ndarray, *, prefer_upload: bool) -> str:
        """Upload and start a mission along the path, or follow it by GUIDED repositions; -> mode."""
        n_items = len(path_enu_m) + 3
        est_upload_s = n_items * self._upload_s_per_item * max(self.vehicle.speedup, 1.0)
        length = float(np.linalg.norm(np.diff(path_enu_m, axis=0), axis=1).sum())
        time_to_go = length / self.uav.speed_m_s
        if prefer_upload or (time_to_go >= self.opt.upload_min_time_to_go_s and
                             est_upload_s <= self.opt.upload_fraction * time_to_go):
            flown = densify_climbs(path_enu_m, self.opt.carrot_v_m)
            mission = mission_from_path(flown, self.origin, flavour=self.opt.flavour, home=self.home,
                                        speed_m_s=self.uav.speed_m_s,
                                        acceptance_radius_m=self.opt.mission_accept_m,
                                        hold_time_s=self._corner_holds(flown), end=MissionEnd.LOITER)
            st = self.vehicle.upload_mission(mission)
            self.stats.uploads += 1
            self.stats.upload_items += st.items
            self.stats.upload_wall_s += st.wall_s
            self._upload_s_per_item = 0.5 * self._upload_s_per_item + 0.5 * st.wall_s / max(st.items, 1)
            self.last_mission = mission
            self.vehicle.start_mission()
            # the stall watchdog counts from the start: planning and the upload took wall time that
            # the vehicle spent holding at its stop point (70 s of world time at speed-up 10 on a busy
            # machine), and the reports of it are not in yet
            now = self.vehicle.latest()
            self._moved_from, self._moved_t = self._enu(now), now.time_boot_s - self._t_boot0
            self._guided_enu_m = None
            self._mission_end_enu_m = np.asarray(path_enu_m[-1], dtype=float)
            return "auto"
        if self.pursuit is not None:
            self.pursuit.last_goto_enu_m = None
            self.pursuit.wp_index = 1
            self.pursuit.path = PlannedPath(path_enu_m, True, self.planner.algorithm, length, 0, 0.0,
                                            path_enu_m[-1])
            self._follow_guided()
        return "guided"

    def _corner_holds(self, path_enu_m: np.ndarray) -> np.ndarray:
        """Hold time per waypoint (the path's points after the first).

        An autopilot passing a waypoint turns for the next leg within its waypoint radius, cutting the
        corner by up to that radius; where the corner is nearer a known obstacle than the clearance plus
        that radius, the mission holds there instead, so the vehicle stops on the corner and turns in
        place. Straight-on points (turn < 20°) never hold.
        """
        pts = np.asarray(path_enu_m, dtype=float)
        holds = np.zeros(max(len(pts) - 1, 0))
        if len(pts) < 3:
            return holds
        a, b = pts[1:-1] - pts[:-2], pts[2:] - pts[1:-1]
        na, nb = np.linalg.norm(a, axis=1), np.linalg.norm(b, axis=1)
        cos = (a * b).sum(1) / np.maximum(na * nb, 1e-12)
        need = self._clear_m + self.opt.corner_radius_m
        near = clearance_m(self.known.occupancy, self.grid, pts[1:-1], need + 1.0) < need
        holds[:-1][(cos < math.cos(math.radians(20.0))) & near] = self.opt.corner_hold_s
        return holds

    def _goto(self, enu: np.ndarray) -> None:
        self._guided_enu_m = np.asarray(enu, dtype=float).copy()
        lat, lon, _ = self.origin.to_geodetic(np.asarray(enu, dtype=float))
        self.vehicle.goto(float(lat), float(lon), float(enu[2]))
        self.stats.repositions += 1

    def _mission_finished(self) -> bool:
        """The uploaded mission is on its last item (the loiter) and the UAV is at that point."""
        cur, total = self.vehicle.mission_current()
        end = self._mission_end_enu_m
        return total > 0 and cur >= total - 1 and end is not None and \
            float(np.linalg.norm(end - self.pos)) < max(2 * self.opt.waypoint_accept_m, 5.0)

    # ================================================================================== helpers
    def _planning_occ(self, ceiling_m: float | None = None) -> np.ndarray:
        """The known map grown by the safety margin, and the ground's layer closed; with ``ceiling_m``
        also everything above it closed.

        The ceiling keeps paths in the band where the sensor sees the ground: an optimizer left free in
        3D happily climbs over a building, and from 100 m up a 45 m sensor sees nothing.
        """
        if self._plan_occ is None:
            clear = self.uav.safety_margin_m + self.opt.tracking_allowance_m
            self._plan_occ = planning_occupancy(self.known.occupancy, clear, self.grid.cell_size_m)
            # the ground is an obstacle too: the lowest layer's cells are centred on it, and a path
            # through them flies at 0 m (the real PX4 touched down there mid-mission)
            self._plan_occ[:, :, :max(1, margin_cells(clear, self.grid.cell_size_m))] = True
            self._ceiling_cache = {}
        if ceiling_m is None:
            return self._plan_occ
        kz = int(np.clip(np.floor(ceiling_m / self.grid.cell_size_m + 0.5) + 1, 1, self.grid.size_cells[2]))
        occ = self._ceiling_cache.get(kz)
        if occ is None:
            occ = self._plan_occ.copy()
            occ[:, :, kz:] = True
            self._ceiling_cache = {kz: occ}
        return occ

    def _search_ceiling_m(self) -> float:
        return max(self._sweep_alt_m(), float(self.pos[2])) + self.opt.ceiling_margin_m

    def _pursuit_ceiling_m(self, goal: np.ndarray) -> float:
        return max(self.uav.takeoff_alt_m, float(goal[2]), float(self.pos[2])) + self.opt.ceiling_margin_m

    def _blocks_ahead(self, path_enu_m: np.ndarray, new_cells: np.ndarray | None) -> bool:
        """Does any newly occupied cell lie within the safety margin (plus half a cell diagonal) of the
        part of the path still ahead? Cells that were never near the path do not trigger a replan."""
        if new_cells is None or len(new_cells) == 0:
            return False
        ahead = path_ahead(path_enu_m, self.pos)
        reach = self.uav.safety_margin_m + self.grid.cell_size_m * math.sqrt(3) / 2
        centres = self.grid.cell_to_enu(new_cells)
        return bool((segments_distance_m(ahead, centres) <= reach).any())

    @property
    def _clear_m(self) -> float:
        """The clearance paths keep from known obstacles: the safety margin plus the tracking allowance."""
        return self.uav.safety_margin_m + self.opt.tracking_allowance_m

    def _aim_point(self, goal: np.ndarray) -> np.ndarray | None:
        """Where to fly to catch a target at ``goal``: the goal itself when it lies outside the safety band,
        else the nearest point at the band's edge if that is well inside the capture radius (a target next
        to a wall is caught from the open side without entering the margin); None if there is none."""
        m = self.uav.safety_margin_m
        for clear in (self._clear_m, 0.5 * (self._clear_m + m), m):   # with the allowance if it can be
            aim = safe_point_near(self.known.occupancy, self.grid, goal, clear,
                                  0.8 * self.uav.capture_radius_m)
            if aim is not None:
                return aim
        return None

    def _line_of_sight(self, aim: np.ndarray) -> bool:
        """Straight flight to the aim point is safe: it keeps the clearance from known obstacles, and so
        do the line to it from the UAV, the line the UAV would brake along (from the next step on: it
        cannot turn at once) and the line from that stop point to the aim point.

        An aim point beside an obstacle (with less than the clearance) is approached along a planned
        path instead: re-aimed GUIDED steps turn the vehicle at speed, the autopilot spends its
        acceleration limit on the turn before the braking, and it overshoots into the margin band;
        at a path's fixed end it brakes straight along the last leg.
        """
        known = self.known.occupancy
        clear = self._clear_m
        if clearance_m(known, self.grid, aim, clear)[0] < clear:
            return False
        stop = self._stop_point(lag_s=self._step_s + self._report_dt_s, physical=True)
        return all(segment_clearance_m(known, self.grid, a, b, clear + 1.0, step_m=0.5) >= clear
                   for a, b in ((self.pos, aim), (self.pos, stop), (stop, aim)))

    def _stop_point(self, lag_s: float | None = None, *, physical: bool = False,
                    state: tuple[np.ndarray, np.ndarray] | None = None) -> np.ndarray:
        """Where the vehicle comes to rest if it brakes ``lag_s`` after the last report (default: one
        report interval, the age of a report plus the command's way back), along its velocity.

        A vehicle at speed cannot turn onto a path that starts where it is: it overshoots by up to its
        braking distance, off every line that was checked. So paths are planned from here, and flown
        from the UAV's position through this point: v·lag + v·|v| / (2·a), a = ``brake_accel_m_s2``.
        With ``physical`` it is that point even behind a known obstacle (for checks of the line); else a
        plan starts where the vehicle is then. When it is flying GUIDED straight (within 5°) at a target
        it can stop at, it stops there (that
        command is under way: no lag); not when the target is off its heading, since the autopilot then
        spends part of its acceleration limit on turning (the mock, like a position controller, serves
        the cross-track part first).
        """
        if lag_s is None:
            lag_s = self._report_dt_s
        pos, v = (self.pos, self.vel) if state is None else state
        speed = float(np.linalg.norm(v))
        if speed < 0.3:
            return pos.copy()
        reach = speed * lag_s + speed**2 / (2.0 * self.opt.brake_accel_m_s2)
        g = self._guided_enu_m
        if g is not None:
            d = g - pos
            dist = float(np.linalg.norm(d))
            if dist < 0.05 or (float(d @ v) >= math.cos(math.radians(5.0)) * dist * speed and
                               dist >= 0.9 * speed**2 / (2.0 * self.opt.brake_accel_m_s2)):
                return g.copy()
        stop = self._clip_goal(pos + v / speed * reach)
        if not physical and not segment_is_free(self.known.occupancy, self.grid, pos, stop):
            return pos.copy()     # it will fly that far anyway; a plan from here is all that is left
        return stop

    def _brake(self) -> np.ndarray:
        """Before planning: brake (GUIDED) to the stop point; -> that point, where the new path starts.

        The planner and the upload take wall time while the vehicle flies on (2-5 s of flight at speed-up
        10). Left on its old mission it could be anywhere along it when the new one takes over (past the
        new obstacle that made the replan, on a path it blocks), and the new first leg from there would
        be checked by nothing. Braking puts it on the line to the stop point, or at rest at its end; no
        other command stops it sooner. (ArduCopter pauses a mission the same way, at its stopping point
        along the velocity.)
        """
        # from the newest report, not the step's: sensing and tracking since took wall time the
        # vehicle flew on (1 s on a busy machine is 10 s of flight at speed-up 10: the real PX4 was
        # braked back to where it had been, through the obstacle it had just flown into)
        now = self.vehicle.latest()
        stop = self._stop_point(state=(self._enu(now), np.asarray(now.vel_enu_m_s, dtype=float)))
        self._goto(stop)
        self._handover = None
        return stop

    def _start_point(self, old_path_enu_m: np.ndarray, new_cells: np.ndarray | None) -> np.ndarray:
        """Where a replan of a path the vehicle is flying starts; -> that point.

        Far from a block (or with none: the intercept moved), the vehicle flies on along the old path,
        which is still clear there, while the planner and the upload work; the new path starts where it
        is expected by then (plus its stopping distance) and is handed over to along the old path (see
        :meth:`_lead_in`). A block nearer than the hold range plus that flight, an old path that ends
        sooner, or a vehicle at rest, and it brakes first (:meth:`_brake`): at speed-up 10 a plan
        takes 2-5 s of flight, and braking before every replan cost whole sweeps where moving
        obstacles kept brushing the path.
        """
        speed = float(np.linalg.norm(self.vel))
        if speed < 0.5:
            return self._brake()
        ahead = path_ahead(np.asarray(old_path_enu_m, dtype=float), self.pos)
        cum = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(ahead, axis=0), axis=1))])
        latency_s = (self._plan_wall_ema_s + (len(ahead) + 3) * self._upload_s_per_item) * \
            max(self.vehicle.speedup, 1.0)
        d = speed * latency_s + speed**2 / (2.0 * self.opt.brake_accel_m_s2) + 2.0
        if d >= cum[-1] - 1.0:
            return self._brake()
        if new_cells is not None and len(new_cells):
            near = _arc_points(ahead, cum, 0.0, min(d + self.opt.hold_range_m, cum[-1]))
            reach = self.uav.safety_margin_m + self.grid.cell_size_m * math.sqrt(3) / 2
            if (segments_distance_m(near, self.grid.cell_to_enu(new_cells)) <= reach).any():
                return self._brake()
        self._handover = (ahead, cum, d)
        return _arc_points(ahead, cum, d, d)[-1]

    def _lead_in(self, occ: np.ndarray, stop: np.ndarray, path: PlannedPath,
                 here: np.ndarray | None = None) -> PlannedPath:
        """A path planned from the stop point, flown from where the braking vehicle is now:
        [here, stop, path...].

        ``here`` defaults to the newest report. The stop vertex is dropped when the next point lies
        straight on (within 10°) and the line to it is clear of the margin band: the vehicle keeps going
        instead of stopping to go on the same way.
        """
        if not path.reached:
            return path
        if here is None:
            here = self._enu(self.vehicle.latest())
        if self._handover is not None:
            # along the old path from where the vehicle is now to the start, forward or (if it got
            # further than expected) back: every leg of it was checked when the old path was planned
            ahead, cum, d = self._handover
            self._handover = None
            seg = ahead[1:] - ahead[:-1]
            u = np.clip(((here - ahead[:-1]) * seg).sum(1) / np.maximum((seg**2).sum(1), 1e-12), 0, 1)
            k = int(np.argmin(np.linalg.norm(ahead[:-1] + u[:, None] * seg - here, axis=1)))
            s_here = cum[k] + u[k] * (cum[k + 1] - cum[k])
            pts = dedupe_points(np.vstack([here, _arc_points(ahead, cum, s_here, d), path.path_enu_m]))
            length = float(np.linalg.norm(np.diff(pts, axis=0), axis=1).sum())
            return dataclasses.replace(path, path_enu_m=pts, length_m=length)
        pts = dedupe_points(np.vstack([here, stop, path.path_enu_m]))
        if len(pts) > 2 and float(np.linalg.norm(stop - here)) > 0.05:
            w, d = pts[1] - pts[0], pts[2] - pts[0]
            straight_on = float(w @ d) >= math.cos(math.radians(10.0)) * float(np.linalg.norm(w) *
                                                                                np.linalg.norm(d))
            if straight_on and segment_is_free(occ, self.grid, pts[0], pts[2]):
                pts = np.delete(pts, 1, axis=0)
        length = float(np.linalg.norm(np.diff(pts, axis=0), axis=1).sum())
        return dataclasses.replace(path, path_enu_m=pts, length_m=length)

    def _in_world(self, p: np.ndarray, slack_cells: float = 2.0) -> bool:
        """Inside the grid, give or take ``slack_cells`` (a track's noise near the edge)."""
        slack = slack_cells * self.grid.cell_size_m
        q = np.asarray(p, dtype=float)
        return bool(np.all(q >= -slack) and np.all(q <= self.grid.extent_m + slack))

    def _clip_goal(self, p: np.ndarray) -> np.ndarray:
        half = self.grid.cell_size_m / 2
        hi = self.grid.extent_m - half - 0.01
        g = np.clip(np.asarray(p, dtype=float), -half + 0.01, hi)
        g[2] = max(g[2], 1.0)          # never aim below 1 m above the ground
        return g

    def _count_plan(self, path: PlannedPath) -> None:
        self.stats.plans += 1
        self._plan_wall_ema_s = 0.7 * self._plan_wall_ema_s + 0.3 * path.elapsed_s
        self.stats.plan_wall_s += path.elapsed_s
        if path.reached:
            self.stats.planned_length_m += path.length_m
            self.stats.planned_turns += path.turns
        else:
            self.stats.plan_failures += 1

    def _replan_reason(self, reason: str) -> None:
        self.stats.replans += 1
        self.stats.replan_reasons[reason] = self.stats.replan_reasons.get(reason, 0) + 1

    def _anchor(self, tel: Telemetry) -> None:
        """Tie the scenario's ENU frame to the vehicle: home is the start cell's ground point.

        With the bundled mock the home is set there; an external vehicle's home re-anchors the geodetic
        origin so that its home is the start cell (the world keeps its ENU geometry).
        """
        o = self.grid.origin
        start = self.grid.cell_to_enu(self.uav.start_cell)
        ground = np.array([start[0], start[1], 0.0])
        home_amsl = float(tel.alt_amsl_m - tel.relative_alt_m)
        got = o.to_enu(np.array([tel.lat_deg, tel.lon_deg, o.alt_m]))
        offset_m = float(np.linalg.norm(got[:2] - ground[:2]))
        lat0, lon0 = o.lat_deg, o.lon_deg
        if offset_m > 5.0:
            import pymap3d

            lat0, lon0, _ = pymap3d.enu2geodetic(-ground[0], -ground[1], 0.0, tel.lat_deg, tel.lon_deg,
                                                 o.alt_m)
            self._event("anchor", f"vehicle home is {offset_m:.0f} m from the scenario's start cell; the "
                        "scenario is re-anchored on the vehicle's home")
        # ENU up is height above home (the vehicle's relative altitude), so the origin takes home's AMSL
        self.origin = GeoOrigin(float(lat0), float(lon0), home_amsl)
        lat_h, lon_h, _ = self.origin.to_geodetic(ground)
        self.home = GeoOrigin(float(lat_h), float(lon_h), home_amsl)

    def _enu(self, tel: Telemetry) -> np.ndarray:
        e, n, _ = self.origin.to_enu(np.array([tel.lat_deg, tel.lon_deg, self.origin.alt_m]))
        return np.array([float(e), float(n), tel.relative_alt_m])

    def _wait_altitude(self, alt_m: float) -> None:
        deadline = self.t + self.opt.takeoff_timeout_s
        while self.pos[2] < alt_m:
            if self.t > deadline:
                raise LinkError(f"the vehicle did not climb to {alt_m:.1f} m within "
                                f"{self.opt.takeoff_timeout_s:.0f} s of takeoff")
            self.vehicle.wait_newer(self._t_boot0 + self.t, self._wall_timeout())
            self._ingest()
            self._sense()

    def _wall_timeout(self) -> float:
        return self.opt.link_timeout_wall_s

    def _event(self, kind: str, text: str) -> None:
        self.events.append((round(self.t, 2), kind, text))
        log.info("t=%.1f %s: %s", self.t, kind, text)

    def _report_progress(self) -> None:
        if self.progress is None:
            return
        msg = self.events[-1][2] if self.events else ""
        self.progress(Progress(self.t, self.phase, self.pos.copy(), len(self.referee.captures),
                               len(self.world.targets), len(self.tracker.confirmed()),
                               self.pursuit.track_id if self.pursuit else None, self.stats.replans,
                               self.stats.uploads, msg))

    def _result(self, status: str, message: str) -> RunResult:
        true_tracks: dict[str, np.ndarray] = {}
        ts = np.array([t for t, _ in self.referee.flown]) if self.referee.flown else np.zeros(1)
        tt = np.linspace(0.0, float(ts.max()), 200)
        for g in self.world.targets:
            pts = [np.r_[t, g.position_enu_m(t)] for t in tt if g.present(t)]
            true_tracks[g.id] = np.array(pts).reshape(-1, 4)
        return RunResult(status, message, self.world, self.referee, self.estimates_at_capture,
                         self.track_at_capture, {str(k): v for k, v in self.given_up.items()},
                         vars(self.stats), true_tracks,
                         {k: np.array(v) for k, v in self.est_tracks.items()}, self.last_mission,
                         self.events, self.t, time.perf_counter() - self._wall0)


def densify_climbs(path_enu_m: np.ndarray, max_dz_m: float) -> np.ndarray:
    """Split every leg that climbs or descends more than ``max_dz_m`` into equal parts that do not: the
    vehicle stops at each waypoint, so short climbing legs keep its track close to the straight line."""
    out = [path_enu_m[0]]
    for a, b in itertools.pairwise(np.asarray(path_enu_m, dtype=float)):
        n = max(1, math.ceil(abs(b[2] - a[2]) / max_dz_m))
        out.extend(a + (b - a) * k / n for k in range(1, n + 1))
    return np.array(out)


def _net_cells(parts: list[np.ndarray], known: np.ndarray, occupied: bool) -> np.ndarray:
    """The distinct cells of ``parts`` whose known state is ``occupied`` now; (N, 3)."""
    if not parts:
        return np.zeros((0, 3), dtype=int)
    c = np.unique(np.vstack(parts), axis=0)
    return c[known[c[:, 0], c[:, 1], c[:, 2]] == occupied]


def _fmt(p: np.ndarray) -> str:
    return "(" + ", ".join(f"{v:.0f}" for v in p) + ") m"


def _arc_points(poly: np.ndarray, cum: np.ndarray, s0: float, s1: float) -> np.ndarray:
    """The polyline's points from arc length ``s0`` to ``s1`` (backwards if s1 < s0): the point at s0,
    the vertices passed, the point at s1."""
    def at(s: float) -> np.ndarray:
        k = int(np.clip(np.searchsorted(cum, s, side="right") - 1, 0, len(cum) - 2))
        f = (s - cum[k]) / max(cum[k + 1] - cum[k], 1e-12)
        return poly[k] + min(max(f, 0.0), 1.0) * (poly[k + 1] - poly[k])

    inner = np.nonzero((cum > min(s0, s1)) & (cum < max(s0, s1)))[0]
    if s1 < s0:
        inner = inner[::-1]
    return np.vstack([at(s0), poly[inner].reshape(-1, 3), at(s1)])

