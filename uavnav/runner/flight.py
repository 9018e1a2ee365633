"""Commanding the vehicle: tying the scenario's frame to it, GUIDED repositions, braking to the stop
point before a plan, where a replan starts, leading a new path in from where the vehicle is, and flying
a path as an uploaded mission or by repositions.

The planner and the upload take time while the vehicle flies on, so no new path starts where the
vehicle was: either it brakes first (:meth:`Flight.brake`) and the path starts at its stop point, or
it flies on along the old path, still clear there, and the new one starts where it is expected by
then (:meth:`Flight.start_point`); :meth:`Flight.lead_in` joins the new path to the newest report.
"""

from __future__ import annotations

import dataclasses
import threading

import numpy as np

from uavnav.geo import GeoOrigin
from uavnav.runner.context import RunContext
from uavnav.runner.geometry import segment_is_free
from uavnav.runner.kinematics import (
    arc_points,
    braking_distance_m,
    braking_stop,
    clip_to_grid,
    cumulative_length_m,
    rest_at_target,
    stop_lead_in,
    swing_m,
)
from uavnav.runner.missions import MissionFlight
from uavnav.runner.pathing import PlannedPath, path_ahead
from uavnav.runner.state import RunState
from uavnav.runner.vehicle import Telemetry


class Flight(MissionFlight):
    """The vehicle's side of the loop (see the module docstring)."""

    def __init__(self, ctx: RunContext, state: RunState) -> None:
        self.ctx, self.s = ctx, state
        # held while the loop commands the vehicle, so the watchdog's brake (runner.watchdog) never
        # lands between an upload and its start, or between two parts of a reposition
        self.command_lock = threading.RLock()

    # -- the frame ---------------------------------------------------------------------------------
    def anchor(self, tel: Telemetry) -> None:
        """Tie the scenario's ENU frame to the vehicle: home is the start cell's ground point.

        With the bundled mock the home is set there; an external vehicle's home re-anchors the geodetic
        origin so that its home is the start cell (the world keeps its ENU geometry).
        """
        grid = self.ctx.grid
        o = grid.origin
        start = grid.cell_to_enu(self.ctx.uav.start_cell)
        ground = np.array([start[0], start[1], 0.0])
        home_amsl = float(tel.alt_amsl_m - tel.relative_alt_m)
        got = o.to_enu(np.array([tel.lat_deg, tel.lon_deg, o.alt_m]))
        offset_m = float(np.linalg.norm(got[:2] - ground[:2]))
        lat0, lon0 = o.lat_deg, o.lon_deg
        if offset_m > 5.0:
            import pymap3d

            lat0, lon0, _ = pymap3d.enu2geodetic(-ground[0], -ground[1], 0.0, tel.lat_deg, tel.lon_deg,
                                                 o.alt_m)
            self.s.event("anchor", f"vehicle home is {offset_m:.0f} m from the scenario's start cell; the "
                         "scenario is re-anchored on the vehicle's home")
        # ENU up is height above home (the vehicle's relative altitude), so the origin takes home's AMSL
        self.s.origin = GeoOrigin(float(lat0), float(lon0), home_amsl)
        lat_h, lon_h, _ = self.s.origin.to_geodetic(ground)
        self.s.home = GeoOrigin(float(lat_h), float(lon_h), home_amsl)

    def enu(self, tel: Telemetry) -> np.ndarray:
        o = self.s.origin
        assert o is not None, "anchor() first"
        e, n, _ = o.to_enu(np.array([tel.lat_deg, tel.lon_deg, o.alt_m]))
        return np.array([float(e), float(n), tel.relative_alt_m])

    def newest(self) -> tuple[np.ndarray, np.ndarray]:
        """(position, velocity) of the newest report (sensing and tracking since the step took time)."""
        now = self.ctx.vehicle.latest()
        return self.enu(now), np.asarray(now.vel_enu_m_s, dtype=float)

    def clip(self, p: np.ndarray) -> np.ndarray:
        return clip_to_grid(p, self.ctx.grid, self.ctx.opt.min_goal_alt_m)

    def in_world(self, p: np.ndarray) -> bool:
        """Inside the grid, give or take ``world_slack_cells`` (a track's noise near the edge)."""
        slack = self.ctx.opt.world_slack_cells * self.ctx.grid.cell_size_m
        q = np.asarray(p, dtype=float)
        return bool(np.all(q >= -slack) and np.all(q <= self.ctx.grid.extent_m + slack))

    # -- GUIDED and braking --------------------------------------------------------------------------
    def goto(self, enu: np.ndarray, *, learn_lag: bool = True, judged: bool = False) -> bool:
        """Reposition (GUIDED) to ``enu``; ``learn_lag``: from the loop's own step (not the watchdog's
        brake, whose step is as old as the loop's silence). The safety monitor judges the track it makes
        first (``judged``: already done): a refused target is not sent, the vehicle is braked to its
        safe stop instead. -> whether ``enu`` was sent. Any reposition ends a mission waiting to start."""
        assert self.s.origin is not None
        vehicle = self.ctx.vehicle
        with self.command_lock:
            target, sent_as_asked = np.asarray(enu, dtype=float).copy(), True
            if self.ctx.opt.monitor and not judged:
                here, vel = self.newest()
                verdict = self.ctx.monitor.judge(here, vel, target[None], self.command_lag_s())
                if not verdict.ok:
                    sent_as_asked = False
                    self.s.stats.monitor_refusals += 1
                    self._monitor_event(f"GUIDED target {fmt_enu(target)} refused, "
                                        f"{verdict.describe()}; braking to a safe stop")
                    target = self.safe_stop(here, vel)
            self.s.flight.pending_start = False
            decided_s = self.s.t
            self.s.flight.guided_enu_m = target
            lat, lon, _ = self.s.origin.to_geodetic(target)
            vehicle.goto(float(lat), float(lon), float(target[2]))
            self.s.stats.repositions += 1
            if learn_lag and not vehicle.lockstep:
                self._learn_command_lag(vehicle.latest().time_boot_s - self.s.t_boot0 - decided_s)
            return sent_as_asked

    def command_lag_s(self) -> float:
        """World seconds from the newest report until a command sent now acts: the report's age and
        the command's own way to the vehicle."""
        return self.s.report_dt_s + self.s.flight.command_lag_s

    def safe_stop(self, here: np.ndarray, vel: np.ndarray) -> np.ndarray:
        """Where to brake to (runner.safety.SafetyMonitor.safe_stop); flying straight at a GUIDED target
        whose track keeps the margin, that target (it is braking to it already)."""
        opt, g = self.ctx.opt, self.s.flight.guided_enu_m
        lag = self.command_lag_s()
        straight_at_g = g is not None and rest_at_target(
            here, vel, g, opt.brake_a_m_s2, opt.guided_straight_deg, lag_s=lag) is not None
        if straight_at_g and self.ctx.monitor.judge(here, vel, g[None], lag).ok:
            return g.copy()
        stop, verdict = self.ctx.monitor.safe_stop(here, vel, lag)
        if not verdict.ok:
            self._monitor_event(f"no stop keeps the margin from here; the best is {verdict.describe()}")
        return stop

    def _monitor_event(self, text: str) -> None:
        if self.s.t - self.s.flight.refused_event_s >= 2.0:
            self.s.flight.refused_event_s = self.s.t
            self.s.event("monitor", text)

    def _learn_command_lag(self, lag_s: float) -> None:
        """The world time a reposition took from its report to the vehicle: on the vehicle's clock the
        vehicle flies on meanwhile, by the loop's work and the link's round trip times the speed-up.
        At speed-up 10 on a loaded machine the real PX4 came to rest 3 m past a stop point that had
        counted one report interval (0.1 s) for it; 0.2-0.7 s were measured. A second reposition in the
        same step counts the plan between them too (on the safe side). A longer lag counts at once, a
        shorter one slowly (a loaded machine's lag comes back)."""
        f = self.s.flight
        lag = min(max(lag_s, 0.0), 2.0)
        f.command_lag_s = lag if lag > f.command_lag_s else 0.8 * f.command_lag_s + 0.2 * lag

    def stop_point(self, lag_s: float | None = None, *, physical: bool = False,
                   state: tuple[np.ndarray, np.ndarray] | None = None) -> np.ndarray:
        """Where the vehicle comes to rest if it brakes ``lag_s`` after the last report (default: one
        report interval, the age of a report plus the command's way back), along its velocity; or, flying
        straight at its GUIDED target, on that target or just past it (kinematics.rest_at_target).

        With ``physical`` it is that point even behind a known obstacle (for checks of the line); else
        a plan starts where the vehicle is then (it will fly that far anyway).
        """
        opt = self.ctx.opt
        cmd_lag = self.s.flight.command_lag_s
        lag = (self.s.report_dt_s if lag_s is None else lag_s) + cmd_lag
        pos, v = (self.s.pos, self.s.vel) if state is None else state
        if float(np.linalg.norm(v)) < opt.rest_speed_m_s:
            return pos.copy()
        g = self.s.flight.guided_enu_m
        # (an explicit lag asks where a brake that late ends: the command judged would replace the
        # GUIDED target, so resting on it says nothing; search_and_capture seeds 15 and 88 passed their
        # line-of-sight checks that way half a second too long and came within 1 m of a cube)
        rest = None if g is None or lag_s is not None else rest_at_target(
            pos, v, g, opt.brake_a_m_s2, opt.guided_straight_deg, lag_s=cmd_lag)
        if rest is not None:
            return rest
        stop = braking_stop(pos, v, lag, opt.brake_a_m_s2, self.ctx.grid, opt.min_goal_alt_m)
        if not physical and not segment_is_free(self.ctx.known.occupancy, self.ctx.grid, pos, stop):
            return pos.copy()
        return stop

    def brake(self, *, learn_lag: bool = True) -> np.ndarray:
        """Before planning: brake (GUIDED) to the stop point; -> that point, where the new path starts.

        The planner and the upload take time while the vehicle flies on. Left on its old mission it
        could be anywhere along it when the new one takes over (past the new obstacle that made the
        replan, on a path it blocks), and the new first leg from there would be checked by nothing.
        Braking puts it on the line to the stop point, or at rest at its end; no other command stops it
        sooner. (ArduCopter pauses a mission the same way, at its stopping point along the velocity.)
        The stop point is from the newest report, not the step's: at speed-up 10 on a busy machine the
        real PX4 was braked back to where it had been, through the obstacle it had just flown into.
        """
        here, vel = self.newest()
        stop = self.safe_stop(here, vel) if self.ctx.opt.monitor else self.stop_point(state=(here, vel))
        self.goto(stop, learn_lag=learn_lag, judged=True)
        self.s.flight.handover = False
        return stop

    def expected_plan_latency_s(self, items: int) -> float:
        """World seconds a plan and an upload of ``items`` are expected to take (runner.latency)."""
        f = self.s.flight
        return f.plan_s_ema + items * f.upload_s_per_item

    def planned(self, path: PlannedPath) -> PlannedPath:
        """A plan is done: the world time it took passes (lockstep: the modelled time, flown now, so
        the lead-in starts where the vehicle has got to meanwhile; else what the machine took × the
        speed-up, flown already) and is learnt for the next hand-over. -> the path."""
        vehicle = self.ctx.vehicle
        if vehicle.lockstep:
            dt = self.ctx.opt.latency.plan_s(path.evaluations)
            vehicle.spend(dt)
        else:
            dt = path.elapsed_s * max(vehicle.speedup, 1.0)
        self.s.flight.plan_s_ema = 0.7 * self.s.flight.plan_s_ema + 0.3 * dt
        self.s.stats.plan_world_s += dt
        return path

    def start_point(self, old_path_enu_m: np.ndarray, new_cells: np.ndarray | None) -> np.ndarray:
        """Where a replan of a path the vehicle is flying starts; -> that point.

        Far from a block (or with none: the intercept moved), the vehicle flies on along the old path,
        which is still clear there, while the planner and the upload work; the new path starts where it
        is expected by then (plus its stopping distance) and is handed over to along the old path (see
        :meth:`lead_in`). A block nearer than the hold range plus that flight, an old path that ends
        sooner, or a vehicle at rest, and it brakes first (:meth:`brake`): braking before every replan
        cost whole sweeps where moving obstacles kept brushing the path.
        """
        opt = self.ctx.opt
        speed = float(np.linalg.norm(self.s.vel))
        if speed < opt.handover_min_speed_m_s:
            return self.brake()
        ahead = path_ahead(np.asarray(old_path_enu_m, dtype=float), self.s.pos)
        cum = cumulative_length_m(ahead)
        lag = self.expected_plan_latency_s(len(ahead) + 3) + self.s.flight.command_lag_s
        d = braking_distance_m(speed, lag, opt.brake_a_m_s2) + opt.handover_slack_m
        if d >= cum[-1] - 1.0:
            return self.brake()
        if new_cells is not None and len(new_cells):
            near = arc_points(ahead, cum, 0.0, min(d + opt.hold_range_m, cum[-1]))
            if self.ctx.margins.near_new_cells(near, new_cells):
                return self.brake()
        # It flies on to the start and stops there: a plan that takes longer than expected leaves it
        # waiting at the start, not flying on blind into what made the replan (the real ArduCopter,
        # planning 3x slower than its estimate on a loaded machine, flew into the new cube). The
        # straight line there keeps the margin, or it goes only to the end of the leg it is on.
        # The line is not all it flies: sent across its velocity, the vehicle swings off the line, at
        # its widest near the start, and carries the swing on into the new path (map5 seed 40: at
        # 5.6 m/s due west, sent SSW to a start 8.7 m away, it swung 5 m off the line and into a cube
        # that had just appeared beyond the start). A swing wider than the tracking allowance, which
        # the margins count on, is not flown: it brakes instead.
        here, vel = self.newest()

        def clear(start: np.ndarray) -> bool:
            return swing_m(here, vel, start, opt.brake_a_m_s2) <= opt.tracking_allowance_m and \
                self.ctx.margins.legs_keep_margin(np.vstack([here, start]))

        start = arc_points(ahead, cum, d, d)[-1]
        if not clear(start):
            d = min(d, float(cum[1]))
            start = arc_points(ahead, cum, d, d)[-1]
            if not clear(start):
                return self.brake()
        if not self.goto(start):            # refused: braked to a safe stop instead
            self.s.flight.handover = False
            assert self.s.flight.guided_enu_m is not None
            return self.s.flight.guided_enu_m.copy()
        self.s.flight.handover = True
        return start

    def lead_in(self, occ: np.ndarray, stop: np.ndarray, path: PlannedPath,
                here: np.ndarray | None = None) -> PlannedPath:
        """The new path flown from ``here`` (default: the newest report) through the stop point, or after
        a hand-over through the start it flies to (kinematics.stop_lead_in)."""
        if not path.reached:
            return path
        if here is None:
            here = self.newest()[0]
        handover, self.s.flight.handover = self.s.flight.handover, False
        led = stop_lead_in(occ, self.ctx.grid, here, stop, path, self.ctx.opt.lead_in_straight_deg)
        if not handover:
            return led
        # After a hand-over the vehicle flies GUIDED straight to the start (start_point checked that
        # line), so the mission goes on from there: led back along the old path's corners instead, it
        # turned sharply at speed for a vertex within its braking distance and overshot it into the
        # margin (map5 seed 4: 0.45 m). Where it is off that line (it flew something else while the
        # plan took long: the real PX4 was 70 m off once, and a lead-in cut the corner of a known
        # building), the legs from here to the new path are checked, and if they do not keep the
        # margin it brakes and the caller plans again.
        n_lead = len(led.path_enu_m) - len(path.path_enu_m) + 1
        if n_lead >= 2 and not self.ctx.margins.legs_keep_margin(led.path_enu_m[:n_lead + 1]):
            self.brake()
            return dataclasses.replace(path, reached=False,
                                       message="the vehicle is off the line to the start and the way to "
                                               "the new path is not clear; braking")
        return led

    def count_plan(self, path: PlannedPath) -> None:
        st = self.s.stats
        st.plans += 1
        st.plan_wall_s += path.elapsed_s
        if path.reached:
            st.planned_length_m += path.length_m
            st.planned_turns += path.turns
        else:
            st.plan_failures += 1


def fmt_enu(p: np.ndarray) -> str:
    return "(" + ", ".join(f"{v:.0f}" for v in p) + ") m"

