"""Flying a path as an uploaded mission, under the safety monitor: corner holds, the upload, the
judged start (at once, with every corner held, or once at rest; runner.safety), the in-flight check of
the mission being flown, and its end. A part of :class:`uavnav.runner.flight.Flight`.
"""

from __future__ import annotations

import threading

import numpy as np

from uavnav.mission import MissionEnd, mission_from_path
from uavnav.runner.context import RunContext
from uavnav.runner.geometry import segments_distance_m
from uavnav.runner.kinematics import corner_holds, densify_climbs
from uavnav.runner.options import FlightMode
from uavnav.runner.pathing import path_ahead
from uavnav.runner.safety import Verdict
from uavnav.runner.state import RunState


class MissionFlight:
    """Missions for :class:`~uavnav.runner.flight.Flight`, whose own methods (``newest``, ``brake``,
    ``command_lag_s``, ``enu``, ``_monitor_event``) these use."""

    ctx: RunContext
    s: RunState
    command_lock: threading.RLock


    def corner_holds(self, path_enu_m: np.ndarray) -> np.ndarray:
        opt = self.ctx.opt
        return corner_holds(path_enu_m, self.ctx.known.occupancy, self.ctx.grid, self.ctx.margins.clear_m,
                            opt.corner_radius_m, opt.corner_hold_s, opt.corner_turn_deg)

    def wants_upload(self, path_enu_m: np.ndarray) -> bool:
        """A pursuit path is uploaded when it is long and the upload short against the time to go."""
        opt = self.ctx.opt
        est_upload_s = (len(path_enu_m) + 3) * self.s.flight.upload_s_per_item
        time_to_go = float(np.linalg.norm(np.diff(path_enu_m, axis=0), axis=1).sum()) / self.ctx.uav.speed_m_s
        return time_to_go >= opt.upload_min_time_to_go_s and est_upload_s <= opt.upload_fraction * time_to_go

    def fly_mission(self, path_enu_m: np.ndarray, *, end: MissionEnd = MissionEnd.LOITER) -> FlightMode:
        """Upload and start a mission along the path (climbs split, holds at tight corners)."""
        with self.command_lock:
            return self._fly_mission(path_enu_m, end)

    def _fly_mission(self, path_enu_m: np.ndarray, end: MissionEnd) -> FlightMode:
        ctx, s = self.ctx, self.s
        assert s.origin is not None
        flown = densify_climbs(path_enu_m, ctx.opt.carrot_v_m)
        holds = self.corner_holds(flown)
        self._upload(flown, holds, end)
        s.flight.mission_end_enu_m = np.asarray(path_enu_m[-1], dtype=float)
        s.flight.mission_refused = False
        if not ctx.opt.monitor:
            self._start_mission()
            return FlightMode.AUTO
        # Judged from where the vehicle is once the items are out: flown as uploaded, or with every
        # corner held, from here or once at rest (docs/runner.md, "The safety monitor")
        all_held = self.all_corner_holds(flown)
        here, vel = self.newest()
        rest = self._rest_point(here, vel)
        for variant, from_rest in ((holds, False), (all_held, False), (holds, True), (all_held, True)):
            p0, v0 = (rest, np.zeros(3)) if from_rest else (here, vel)
            verdict = ctx.monitor.judge(p0, v0, flown[1:], 0.0 if from_rest else self.command_lag_s(),
                                        holds=variant > 0, origin_enu_m=self._first_leg_origin(p0))
            if not verdict.ok:
                continue
            if variant is not holds:
                self._upload(flown, variant, end)
            if from_rest:
                s.stats.monitor_waits += 1
                self._monitor_event(f"mission held back until the vehicle is at rest (from here it is "
                                    f"{self._start_verdict().describe()})")
                if s.flight.guided_enu_m is None:
                    self.brake()
                s.flight.pending_start = True
            else:
                self._start_mission()
            return FlightMode.AUTO
        s.stats.monitor_rejects += 1
        self._monitor_event(f"mission not started: even from rest it is {verdict.describe()}")
        if s.flight.guided_enu_m is None:
            self.brake()
        s.flight.mission_refused = True
        return FlightMode.AUTO

    def _upload(self, flown: np.ndarray, holds: np.ndarray, end: MissionEnd) -> None:
        ctx, s = self.ctx, self.s
        assert s.origin is not None
        # The mission's takeoff item (the vehicle is already flying) is at the altitude the vehicle comes
        # to rest at (its brake's or hand-over's GUIDED target), or the first waypoint's if that is
        # lower: ArduCopter never descends for a takeoff but climbs to it where it is (at the first
        # point's altitude it climbed a descending vehicle back up by 1 m under a cube it had braked
        # beside), and the mock begins the first leg at the takeoff's altitude (at the plan's start,
        # 1.8 m below a vehicle still climbing into its brake, it pulled it up 3 m past its first
        # waypoint toward a cube); the monitor models that leg's origin (_first_leg_origin).
        g = s.flight.guided_enu_m
        rest_z = float(self.newest()[0][2] if g is None else g[2])
        takeoff_alt_m = float(min(rest_z, flown[min(1, len(flown) - 1)][2]))
        s.flight.takeoff_alt_m = takeoff_alt_m
        mission = mission_from_path(flown, s.origin, flavour=ctx.opt.flavour, home=s.home,
                                    takeoff_alt_m=takeoff_alt_m,
                                    speed_m_s=ctx.uav.speed_m_s, acceptance_radius_m=ctx.opt.mission_accept_m,
                                    hold_time_s=holds, end=end)
        st = ctx.vehicle.upload_mission(mission)
        if ctx.vehicle.lockstep:        # the vehicle flies on (brakes, holds) while the items go out
            dt = ctx.opt.latency.upload_s(st.items)
            ctx.vehicle.spend(dt)
        else:
            dt = st.wall_s * max(ctx.vehicle.speedup, 1.0)
        s.stats.uploads += 1
        s.stats.upload_items += st.items
        s.stats.upload_wall_s += st.wall_s
        s.stats.upload_world_s += dt
        s.flight.upload_s_per_item = 0.5 * s.flight.upload_s_per_item + 0.5 * dt / max(st.items, 1)
        s.last_mission = mission
        s.flight.flown_enu_m, s.flight.flown_holds = flown, np.asarray(holds, dtype=float) > 0
        s.flight.pending_start = False

    def _first_leg_origin(self, start_enu_m: np.ndarray) -> np.ndarray:
        """Where the mission's first leg begins when it is started at ``start``: the takeoff item's
        point, at its altitude (the mock's ArduPilot flavour begins the leg there; a vehicle above it
        is pulled back toward that line while it flies the leg)."""
        return np.array([start_enu_m[0], start_enu_m[1], self.s.flight.takeoff_alt_m])

    def all_corner_holds(self, flown: np.ndarray) -> np.ndarray:
        """A hold on every corner that turns (and the monitor's fallback: a vehicle that stops on each
        corner flies the checked straight legs)."""
        opt = self.ctx.opt
        return corner_holds(flown, None, self.ctx.grid, 0.0, 0.0, opt.corner_hold_s, opt.corner_turn_deg)

    def _rest_point(self, here: np.ndarray, vel: np.ndarray) -> np.ndarray:
        """Where the vehicle comes to rest: its GUIDED target (a brake, a hand-over start), or its stop."""
        g = self.s.flight.guided_enu_m
        if g is not None:
            return g.copy()
        return self.ctx.monitor.safe_stop(here, vel, self.command_lag_s())[0]

    def _start_verdict(self, *, ahead_only: bool = False, horizon_s: float = 30.0) -> Verdict:
        """The uploaded mission judged from the newest report (``ahead_only``: from where the vehicle is
        along it, for a mission already flown)."""
        f = self.s.flight
        assert f.flown_enu_m is not None and f.flown_holds is not None
        here, vel = self.newest()
        pts, holds = f.flown_enu_m[1:], f.flown_holds
        origin = None if ahead_only else self._first_leg_origin(here)
        if ahead_only:
            k = len(f.flown_enu_m) - len(path_ahead(f.flown_enu_m, here))   # vertices passed, less one
            pts, holds = f.flown_enu_m[k + 1:], f.flown_holds[k:]
        return self.ctx.monitor.judge(here, vel, pts, self.command_lag_s(), holds=holds, horizon_s=horizon_s,
                                      origin_enu_m=origin)

    def try_start(self) -> None:
        """A mission waiting for the monitor (fly_mission): start it once its track from the newest
        report keeps the margin, or the vehicle is at rest; at rest and still not clear, it is refused
        and the phase plans again."""
        f = self.s.flight
        if not f.pending_start:
            return
        with self.command_lock:
            if self._start_verdict().ok:
                self._start_mission()
                return
            if float(np.linalg.norm(self.s.vel)) < self.ctx.opt.rest_speed_m_s:
                f.pending_start, f.mission_refused = False, True
                self.s.stats.monitor_rejects += 1
                self._monitor_event("mission not started: at rest, its track is "
                                    f"{self._start_verdict().describe()}")

    def flying_mission_unsafe(self, new_cells: np.ndarray | None) -> bool:
        """Is the mission being flown still clear, its track predicted from where the vehicle is now?
        Judged when cells are learnt near it (a cube learnt inside a mission's clearance, beside a
        corner it swings: the replan test's reach is the margin, the swing's is not), and once every
        ``monitor_recheck_s`` anyway: a vehicle off its line swings differently from what was
        predicted when it was on it (the PX4 flavour flew into a cube learnt 3.5 s before its check
        said so)."""
        f, opt = self.s.flight, self.ctx.opt
        if not opt.monitor or f.flown_enu_m is None or f.guided_enu_m is not None or f.pending_start or \
                f.mission_refused:
            return False
        due = self.s.t - f.rechecked_s >= opt.monitor_recheck_s
        if not due:
            if new_cells is None or len(new_cells) == 0:
                return False
            ahead = path_ahead(f.flown_enu_m, self.s.pos)
            centres = self.ctx.grid.cell_to_enu(new_cells)
            reach = self.ctx.monitor.reach_m(opt.tracking_allowance_m + opt.corner_radius_m)
            if not bool((segments_distance_m(ahead, centres) <= reach).any()):
                return False
        f.rechecked_s = self.s.t
        verdict = self._start_verdict(ahead_only=True)
        if verdict.ok:
            return False
        self.s.stats.monitor_replans += 1
        self._monitor_event(f"the mission flown is now {verdict.describe()}; replanning")
        return True

    def _start_mission(self) -> None:
        ctx, s = self.ctx, self.s
        ctx.vehicle.start_mission()
        # the stall watchdog counts from the start: planning and the upload took time that the vehicle
        # spent holding at its stop point (70 s of world time at speed-up 10 on a busy machine), and the
        # reports of it are not in yet
        now = ctx.vehicle.latest()
        s.moved_from, s.moved_t = self.enu(now), now.time_boot_s - s.t_boot0
        s.flight.guided_enu_m = None
        s.flight.pending_start = False
        s.flight.mission_started_s = s.moved_t     # checked against the known map just now (watchdog)

    def mission_finished(self) -> bool:
        """The uploaded mission is on its last item (the loiter) and the UAV is at that point."""
        cur, total = self.ctx.vehicle.mission_current()
        end = self.s.flight.mission_end_enu_m
        near = max(2 * self.ctx.opt.waypoint_accept_m, self.ctx.opt.mission_end_m)
        return total > 0 and cur >= total - 1 and end is not None and \
            float(np.linalg.norm(end - self.s.pos)) < near
