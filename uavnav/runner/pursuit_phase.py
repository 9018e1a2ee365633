"""The pursuit phase: chase one confirmed track to its capture.

Intercept point of the track (tracking.prediction) → plan on the planning map → fly it as a mission
(AUTO) or by GUIDED repositions when an upload would take too long → replan when a newly seen obstacle
blocks the path, the line of sight is lost, the intercept moved beyond a threshold or the path is flown
→ close in by short GUIDED steps once the intercept is near and in line of sight. A track is given up
when it is deleted, diverged out of the world, reached without a capture, chased too long, lost, or
unreachable; the search resumes then and after a capture.
"""

from __future__ import annotations

import copy
import math

import numpy as np

from uavnav.runner.context import RunContext
from uavnav.runner.flight import Flight, fmt_enu
from uavnav.runner.kinematics import carrot
from uavnav.runner.options import FlightMode, Phase
from uavnav.runner.referee import Capture
from uavnav.runner.search_phase import SearchPhase
from uavnav.runner.state import Pursuit, RunState
from uavnav.tracking import TrackSnapshot, TrackStatus, intercept_filter


class PursuitPhase:
    def __init__(self, ctx: RunContext, state: RunState, flight: Flight, search: SearchPhase) -> None:
        self.ctx, self.s, self.flight, self.search = ctx, state, flight, search

    # -- which track ---------------------------------------------------------------------------------
    def choose_target(self, conf: tuple[TrackSnapshot, ...]) -> TrackSnapshot | None:
        """The confirmed track to chase: soonest reached, tracks that may be a captured target last."""
        s = self.s
        best, best_key = None, (True, math.inf)
        for x in conf:
            if x.status is not TrackStatus.CONFIRMED or x.track_id in s.captured_tracks:
                continue
            if x.track_id in s.banned:
                continue
            if not self.flight.in_world(x.pos_enu_m):
                continue                       # a diverged filter: no target is out there
            dropped_at = s.dropped.get(x.track_id)
            if dropped_at is not None and x.hits < dropped_at + self.ctx.tracker.initiator.m:
                continue                       # dropped as lost: only again once clearly re-acquired
            key = (self.maybe_captured(x), float(np.linalg.norm(x.pos_enu_m - s.pos)))
            if key < best_key:
                best, best_key = x, key
        return best

    def maybe_captured(self, x: TrackSnapshot) -> bool:
        """Could this track be a target already captured? Inside the chi² gate of a captured target's
        last filter predicted to now, or at a place where a capture happened (static targets)."""
        s = self.s
        near_m = self.ctx.opt.captured_place_radii * self.ctx.uav.capture_radius_m
        if any(np.linalg.norm(x.pos_enu_m - p) < near_m for p in s.captured_places):
            return True
        from scipy.stats import chi2

        gamma = chi2.ppf(self.ctx.opt.captured_gate_p, 3)
        for f in s.captured_filters.values():
            pos, _, cov = f.forecast(max(s.t, f.time_s))
            d = x.pos_enu_m - pos
            if float(d @ np.linalg.solve(cov + x.pos_cov_m2, d)) <= gamma:
                return True
        return False

    # -- the chase -----------------------------------------------------------------------------------
    def begin(self, x: TrackSnapshot) -> None:
        s = self.s
        s.phase = Phase.PURSUE
        s.pursuit = Pursuit(x.track_id, started_s=s.t)
        s.search.active = False
        s.event("pursue", f"pursuing track {x.track_id} at {fmt_enu(x.pos_enu_m)}")
        self.step(None, force=True)

    def step(self, new_occupied: np.ndarray | None, *, force: bool = False) -> None:
        ctx, s, opt = self.ctx, self.s, self.ctx.opt
        pu = s.pursuit
        assert pu is not None
        snap = next((x for x in ctx.tracker.tracks() if x.track_id == pu.track_id), None)
        if snap is None:
            self.give_up(pu.track_id, "track deleted (target not seen again)")
            return
        if not self.flight.in_world(snap.pos_enu_m):
            # on the real ArduCopter a diverged track at (784, -76, -576) m took the vehicle 114 m
            # up, among the cubes, chasing an intercept clipped to the grid's edge
            self.give_up(pu.track_id, f"track estimated outside the world at {fmt_enu(snap.pos_enu_m)}",
                         ban=True)
            return
        filt = ctx.tracker.filter_of(pu.track_id)
        if np.linalg.norm(snap.pos_enu_m - s.pos) < opt.reached_fraction * ctx.uav.capture_radius_m:
            self.give_up(pu.track_id, "reached it without a new capture (already captured or false)",
                         ban=True)
            return
        if s.t - pu.started_s > opt.max_pursuit_s:
            self.give_up(pu.track_id, f"not reached within {opt.max_pursuit_s:.0f} s")
            return
        if snap.status is TrackStatus.LOST:
            # Coasting: go where it should be; if we are there and it is not, stop chasing a ghost.
            pred = filt.forecast(s.t)[0]
            if np.linalg.norm(pred - s.pos) < max(opt.lost_search_radii * ctx.uav.capture_radius_m,
                                                  opt.lost_search_m):
                self.give_up(pu.track_id, "target not where its track predicts (lost)")
                return
        icpt = intercept_filter(filt, s.pos, ctx.uav.speed_m_s, s.t, horizon_s=opt.intercept_horizon_s)
        goal = self.flight.clip(icpt.point_enu_m)
        dist = float(np.linalg.norm(goal - s.pos))
        # Close in directly once the intercept is near and in line of sight.
        aim = ctx.margins.aim_point(goal, opt.aim_radius_fraction * ctx.uav.capture_radius_m)
        if aim is not None and dist <= opt.direct_range_m and self.line_of_sight(aim):
            c = carrot(s.pos, aim, opt.carrot_h_m, opt.carrot_v_m)
            if pu.mode != FlightMode.DIRECT or pu.last_goto_enu_m is None or \
                    np.linalg.norm(c - pu.last_goto_enu_m) > opt.goto_resend_m:
                if not self.flight.goto(c):       # refused by the monitor: braked; plan next
                    pu.path, pu.mode, pu.last_goto_enu_m = None, FlightMode.NONE, None
                    return
                pu.last_goto_enu_m = c
            pu.mode = FlightMode.DIRECT
            pu.goal_enu_m = goal
            return
        reason = self._replan_reason(pu, goal, dist, new_occupied, force)
        # a blocked path and a lost line of sight are flown no further: replan (braking first) at once
        urgent = reason is not None and (reason.startswith("path blocked") or reason == "left line of sight")
        if reason is not None and (force or urgent or s.t - pu.last_plan_s >= opt.replan_min_interval_s):
            self.plan(goal, reason, first=force, new_cells=new_occupied)
        elif pu.mode == FlightMode.GUIDED:
            self.follow_guided()

    def _replan_reason(self, pu: Pursuit, goal: np.ndarray, dist: float, new_occupied: np.ndarray | None,
                       force: bool) -> str | None:
        opt = self.ctx.opt
        if force or pu.path is None:
            return "new target" if force else "no path"
        if self.s.flight.mission_refused and pu.mode == FlightMode.AUTO:
            self.s.flight.mission_refused = False
            return "mission refused by the safety monitor"
        if pu.mode == FlightMode.DIRECT:
            return "left line of sight"
        if self.ctx.margins.blocks_ahead(pu.path.path_enu_m, self.s.pos, new_occupied):
            return "path blocked by a newly seen obstacle"
        if pu.mode == FlightMode.AUTO and self.flight.flying_mission_unsafe(new_occupied):
            return "path blocked: the monitor judged the mission unsafe"
        if pu.goal_enu_m is not None and np.linalg.norm(goal - pu.goal_enu_m) > max(
                opt.intercept_shift_min_m, opt.intercept_shift_fraction * dist):
            return "intercept moved"
        if pu.mode == FlightMode.AUTO and self.flight.mission_finished():
            return "path flown, target not reached"
        return None

    def resume(self) -> None:
        """After a brake the loop did not command (runner.watchdog): the path is gone; the next step
        plans anew (after the replan interval) or closes in again."""
        pu = self.s.pursuit
        assert pu is not None
        pu.path, pu.mode, pu.last_goto_enu_m = None, FlightMode.NONE, None

    def line_of_sight(self, aim: np.ndarray) -> bool:
        """Straight flight to the aim point is safe (margins.Margins.straight_flight_is_clear), judged
        with the line the UAV would brake along from the next step on.

        An aim point beside an obstacle (with less than the clearance) is approached along a planned
        path instead: re-aimed GUIDED steps turn the vehicle at speed, the autopilot spends its
        acceleration limit on the turn before the braking, and it overshoots into the margin band;
        at a path's fixed end it brakes straight along the last leg.
        """
        stop = self.flight.stop_point(lag_s=self.s.step_s + self.s.report_dt_s, physical=True)
        return self.ctx.margins.straight_flight_is_clear(self.s.pos, stop, aim)

    def ceiling_m(self, goal: np.ndarray) -> float:
        return max(self.ctx.uav.takeoff_alt_m, float(goal[2]), float(self.s.pos[2])) + \
            self.ctx.opt.ceiling_margin_m

    def plan(self, goal: np.ndarray, reason: str, *, first: bool,
             new_cells: np.ndarray | None = None) -> None:
        ctx, s = self.ctx, self.s
        pu = s.pursuit
        assert pu is not None
        if not first:
            s.stats.replan(reason)
        blocked = reason.startswith("path blocked")
        if pu.path is not None and pu.mode in (FlightMode.AUTO, FlightMode.GUIDED) and \
                (blocked or reason.startswith(("intercept moved", "path flown"))):
            start = self.flight.start_point(pu.path.path_enu_m, new_cells if blocked else None)
        else:
            start = self.flight.brake()
        occ = ctx.margins.planning_occ(self.ceiling_m(goal))
        if blocked and pu.path is not None:
            old = np.vstack([pu.path.path_enu_m[:-1], goal])
            path = ctx.planner.repair(occ, ctx.known.occupancy, start, old)
        else:
            path = ctx.planner.plan(occ, ctx.known.occupancy, start, goal)
        path = self.flight.lead_in(occ, start, self.flight.planned(path))
        self.flight.count_plan(path)
        pu.last_plan_s = s.t
        if not path.reached:
            pu.failures += 1
            s.event("plan", f"no path to track {pu.track_id} ({path.message}); "
                    f"failure {pu.failures}/{ctx.opt.max_plan_failures}; holding")
            # braking to the stop point, not flying on along a path a new obstacle may block; plan
            # again (reason "no path") after the replan interval
            pu.path, pu.mode = None, FlightMode.NONE
            if pu.failures >= ctx.opt.max_plan_failures:
                self.give_up(pu.track_id, f"unreachable: {path.message}", ban=True)
            return
        pu.path, pu.goal_enu_m = path, goal
        if self.flight.wants_upload(path.path_enu_m):
            pu.mode = self.flight.fly_mission(path.path_enu_m)
        else:
            pu.mode = FlightMode.GUIDED
            pu.last_goto_enu_m = None
            pu.wp_index = 1
            self.follow_guided()
        pu.wp_index = 1
        s.event("plan", f"{reason}: {path.algorithm} path of {path.length_m:.0f} m, "
                f"{len(path.path_enu_m)} waypoints, flown by {pu.mode}")

    def follow_guided(self) -> None:
        """Fly the path by GUIDED repositions: the next waypoint once this one is reached, in carrots."""
        opt, s = self.ctx.opt, self.s
        pu = s.pursuit
        assert pu is not None and pu.path is not None
        pts = pu.path.path_enu_m
        while pu.wp_index < len(pts) - 1 and np.linalg.norm(pts[pu.wp_index] - s.pos) < opt.waypoint_accept_m:
            pu.wp_index += 1
        wp = carrot(s.pos, pts[min(pu.wp_index, len(pts) - 1)], opt.carrot_h_m, opt.carrot_v_m)
        if pu.last_goto_enu_m is None or np.linalg.norm(wp - pu.last_goto_enu_m) > opt.goto_resend_m:
            if not self.flight.goto(wp):          # refused by the monitor: braked; plan next
                pu.path, pu.mode, pu.last_goto_enu_m = None, FlightMode.NONE, None
                return
            pu.last_goto_enu_m = wp

    # -- endings -------------------------------------------------------------------------------------
    def give_up(self, track_id: int, reason: str, *, ban: bool = False) -> None:
        s = self.s
        s.given_up[track_id] = reason
        if ban:
            s.banned.add(track_id)
        else:
            snap = next((x for x in self.ctx.tracker.tracks() if x.track_id == track_id), None)
            s.dropped[track_id] = snap.hits if snap is not None else 0
        s.event("pursue", f"track {track_id} given up: {reason}")
        s.pursuit = None
        self.search.start()

    def on_capture(self, cap: Capture) -> None:
        """A capture (judged by the referee): note which track it was; the next search starts from here."""
        ctx, s = self.ctx, self.s
        # Which track was it? The live track nearest the capture point (what the payload would report).
        best, best_d = None, math.inf
        for x in ctx.tracker.confirmed():
            d = float(np.linalg.norm(x.pos_enu_m - cap.uav_pos_enu_m))
            if d < best_d:
                best, best_d = x, d
        s.event("capture", f"{cap.target_id} captured at t = {cap.time_s:.1f} s "
                f"({cap.distance_m:.1f} m from the UAV)")
        opt = ctx.opt
        gate_m = (opt.capture_match_radii * ctx.uav.capture_radius_m
                  + opt.capture_match_sigmas * ctx.sensor.noise_sigma_m + opt.capture_match_slack_m)
        if best is not None and best_d < gate_m:
            s.captured_tracks[best.track_id] = cap.target_id
            s.captured_filters[cap.target_id] = copy.deepcopy(ctx.tracker.filter_of(best.track_id))
            s.estimates_at_capture[cap.target_id] = best.pos_enu_m.copy()
            s.track_at_capture[cap.target_id] = best.track_id
            # A caught target is out of play: the sensor never reports it again, so all its track
            # could still take is another target's detections (map5 seed 81: T3's coasting track took
            # T1's, 70 m away, and T1 was never chased, being "captured").
            ctx.tracker.drop(best.track_id)
        s.captured_places.append(cap.uav_pos_enu_m.copy())
        if s.pursuit is not None and (best is None or best.track_id == s.pursuit.track_id):
            s.pursuit = None
            if len(ctx.referee.captures) < len(ctx.world.targets):
                self.search.start()
            else:
                s.phase = Phase.DONE
