"""The search phase: the lawnmower sweep (uavnav.runner.search) flown as one uploaded mission from the
nearest remaining lane point; repaired when a newly seen obstacle blocks it, flown anew when it is done
or gets the vehicle nowhere. Each sweep flies the next of the search layers, up and down again (see
:meth:`SearchPhase.sweep_alt_m`).
"""

from __future__ import annotations

import numpy as np

from uavnav.runner.context import RunContext
from uavnav.runner.flight import Flight
from uavnav.runner.options import Phase
from uavnav.runner.search import lawnmower, search_layers_m, target_heights_m
from uavnav.runner.state import RunState


class SearchPhase:
    def __init__(self, ctx: RunContext, state: RunState, flight: Flight) -> None:
        self.ctx, self.s, self.flight = ctx, state, flight
        grid = ctx.grid
        top_m = (grid.size_cells[2] - 1) * grid.cell_size_m - ctx.margins.clear_m
        self.layers_m = search_layers_m(ctx.uav.takeoff_alt_m, ctx.sensor.radius_m,
                                        target_heights_m(ctx.scenario.targets, grid), top_m)

    def lawnmower(self) -> np.ndarray:
        alt = self.sweep_alt_m()
        return lawnmower(self.ctx.grid, alt, self.ctx.sensor.radius_m, ground=alt == self.layers_m[0])

    def sweep_alt_m(self) -> float:
        """The altitude of the sweep being flown: the search layers in turn, up and back down
        (0, 1, ..., n-1, n-2, ..., 1, 0, 1, ...; runner.search.search_layers_m)."""
        n = len(self.layers_m)
        if n == 1:
            return self.layers_m[0]
        k = self.s.search.sweeps % (2 * n - 2)
        return self.layers_m[k if k < n else 2 * n - 2 - k]

    def ceiling_m(self) -> float:
        return max(self.sweep_alt_m(), float(self.s.pos[2])) + self.ctx.opt.ceiling_margin_m

    def start(self) -> None:
        """(Re)start the sweep from the nearest remaining lane point (wrapping around the pattern)."""
        ctx, s, sw = self.ctx, self.s, self.s.search
        s.phase = Phase.SEARCH
        if sw.next >= len(sw.points):
            # a full sweep done: the next at the other altitude, flown the other way (its lanes begin
            # at the end where the last sweep ended)
            sw.sweeps += 1
            sw.points = self.lawnmower()
            if sw.sweeps % 2 == 1:
                sw.points = sw.points[::-1].copy()
            sw.next = 0
        rest = sw.points[sw.next:]
        # resume at the next lane point, or the one after it if that is nearer (a lane half flown)
        sw.next += int(np.argmin(np.linalg.norm(rest[:2] - s.pos, axis=1)))
        rest = sw.points[sw.next:]
        stop = self.flight.brake()
        occ = ctx.margins.planning_occ(self.ceiling_m())
        path = self.flight.planned(ctx.planner.plan_through(occ, ctx.known.occupancy, stop, rest))
        path = self.flight.lead_in(occ, stop, path)
        self.flight.count_plan(path)
        if not path.reached:
            s.event("search", f"no search path from here ({path.message}); holding, retrying")
            sw.path = None
            sw.active = False
            sw.retry_s = s.t + ctx.opt.search_retry_s
            # skip the lane point that could not be reached so the next try goes on with the pattern
            sw.next += 1
            return
        sw.path = path.path_enu_m
        self.flight.fly_mission(path.path_enu_m)
        if s.flight.mission_refused:
            self._hold_and_retry()
            return
        sw.active = True
        s.event("search", f"sweeping {len(rest)} lane points ({path.length_m:.0f} m)")

    def _hold_and_retry(self) -> None:
        """The safety monitor refused the sweep (runner.safety): hold where it stops, try again later
        from the lane point after the next, as after a sweep with no path (the same sweep from the same
        place would be refused again: map5 on the PX4 flavour held 57 times in one run)."""
        s, sw = self.s, self.s.search
        s.flight.mission_refused = False
        sw.active = False
        sw.retry_s = s.t + self.ctx.opt.search_retry_s
        sw.next += 1

    def pass_lanes(self) -> None:
        """Count the lane points the UAV has passed."""
        sw = self.s.search
        while sw.next < len(sw.points) and \
                np.linalg.norm(sw.points[sw.next] - self.s.pos) < self.ctx.opt.lane_pass_m:
            sw.next += 1

    def step(self, new_occupied: np.ndarray | None) -> None:
        """One step of the sweep (no target to chase): restart, repair, or fly on."""
        ctx, s, sw = self.ctx, self.s, self.s.search
        if sw.next >= len(sw.points):
            s.event("search", "sweep finished without a target in hand; sweeping again")
            self.start()
            return
        if s.flight.mission_refused:
            self._hold_and_retry()
            return
        if sw.path is not None and (ctx.margins.blocks_ahead(sw.path, s.pos, new_occupied) or
                                    self.flight.flying_mission_unsafe(new_occupied)):
            s.stats.replan("search path blocked")
            start = self.flight.start_point(sw.path, new_occupied)   # brakes first if it must
            occ = ctx.margins.planning_occ(self.ceiling_m())
            path = self.flight.planned(ctx.planner.repair(occ, ctx.known.occupancy, start, sw.path))
            path = self.flight.lead_in(occ, start, path)
            self.flight.count_plan(path)
            if path.reached:
                sw.path = path.path_enu_m
                self.flight.fly_mission(path.path_enu_m)
            else:
                self.start()
            return
        if (sw.active and self.flight.mission_finished()) or (not sw.active and s.t >= sw.retry_s):
            self.start()
            return
        if sw.active and s.t - s.moved_t > ctx.opt.stall_s:
            # a mission that does not get the vehicle anywhere (not started, lost, held): fly anew
            s.event("search", f"no progress for {ctx.opt.stall_s:.0f} s; replanning the sweep")
            s.moved_t = s.t
            self.start()
