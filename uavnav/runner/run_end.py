"""The run's end and its defences: the autopilot's own fence after take-off (runner.fence), and the
final command, an RTL whose way home is checked against the known map first (a higher RTL altitude,
a planned way home, or a hold). A part of :class:`uavnav.runner.loop.SearchAndCapture`.
"""

from __future__ import annotations

import numpy as np

from uavnav.errors import MissionError, UavnavError
from uavnav.mission import HomePosition, MissionBuilder, MissionEnd
from uavnav.runner.context import RunContext
from uavnav.runner.fence import plan_fence
from uavnav.runner.flight import Flight
from uavnav.runner.options import RunOptions
from uavnav.runner.search import target_heights_m
from uavnav.runner.search_phase import SearchPhase
from uavnav.runner.state import RunState
from uavnav.runner.vehicle import VehicleIO


class RunEnd:
    """The fence and the final command for :class:`~uavnav.runner.loop.SearchAndCapture`."""

    ctx: RunContext
    state: RunState
    opt: RunOptions
    flight: Flight
    search: SearchPhase
    vehicle: VehicleIO            # SearchAndCapture's (as its _ingest, which _fly_home steps with)
    _fence_ceiling_m: float | None

    def _finish(self, action: str) -> str:
        """Command the vehicle to ``action`` (hold | rtl | land); -> what was done, for the message.
        A return to launch goes at an altitude whose straight way home keeps the margin (_rtl_checked),
        or, with none, the vehicle holds."""
        note = ""
        if action == "rtl" and self.opt.monitor and self.state.origin is not None:
            try:
                action, note = self._rtl_checked()
            except UavnavError as exc:
                note = f" (its way home not checked: {exc})"
        if action == "planned":
            self.state.event("rtl", note)
            return f"; {note}"
        what = {"hold": "hold position", "rtl": "return to launch", "land": "land"}[action] + note
        try:
            {"hold": self.vehicle.hold, "rtl": self.vehicle.return_to_launch,
             "land": self.vehicle.land}[action]()
        except UavnavError as exc:          # the run's outcome stands; say that the command failed too
            self.state.event(action, f"could not command the vehicle to {what}: {exc}")
            return f"; could not command the vehicle to {what} ({exc}): its own failsafe decides"
        self.state.event(action, f"commanded the vehicle to {what}")
        return f"; commanded the vehicle to {what}"

    def _rtl_checked(self) -> tuple[str, str]:
        """The way an RTL flies, checked against the known map with the margin: straight up to the RTL
        altitude (or on at the vehicle's, if higher), straight home at it, straight down (both
        firmwares' RTL, with the cone that lowers it near home turned off). When that way is not clear,
        the lowest altitude that is, set on the vehicle first; none: hold. -> (action, note)."""
        ctx, s = self.ctx, self.state
        px4 = self.opt.flavour == "px4"
        name, unit, rtl_alt = self._rtl_alt()
        pos = s.pos.copy()
        home = ctx.grid.cell_to_enu(ctx.uav.start_cell)
        top = (ctx.grid.size_cells[2] - 1) * ctx.grid.cell_size_m - ctx.margins.clear_m
        first = max(rtl_alt, float(pos[2]))
        for alt in np.arange(first, max(top, first) + 1e-6, ctx.grid.cell_size_m / 2):
            way = np.array([pos, [pos[0], pos[1], alt], [home[0], home[1], alt], [home[0], home[1], 1.0]])
            if not ctx.margins.legs_keep_margin(way):
                continue
            if alt == first:
                return "rtl", ""
            self._fence_off("the way home at a higher altitude may pass over an obstacle fenced off")
            refused = self.vehicle.set_params([(name, alt * unit, False),
                                               ("RTL_CONE_ANG" if px4 else "RTL_CONE_SLOPE", 0.0, False)])
            if any(r.startswith(name) for r in refused):
                break
            s.event("rtl", f"the way home at {first:.0f} m is not clear; RTL at {alt:.0f} m")
            return "rtl", f" at {alt:.0f} m, where the way home keeps the margin"
        self._fence_off("the planned way home may pass over an obstacle fenced off")
        planned = self._fly_home(home)
        if planned is not None:
            return "planned", planned
        s.event("rtl", "no straight way home keeps the margin, nor a planned one; holding instead")
        return "hold", " (no way home keeps the margin, so instead of returning)"

    def _fence_off(self, why: str) -> None:
        """The run's end flies a way home of its own, checked against the known map; the fence's
        exclusion polygons stand for every altitude (ArduCopter stopped over one at 24 m: "Polygon fence
        breached"), so the fence goes off first."""
        if self._fence_ceiling_m is None:
            return
        px4 = self.opt.flavour == "px4"
        self.vehicle.set_params([("GF_ACTION", 0, True) if px4 else ("FENCE_ENABLE", 0, True)])
        self._fence_ceiling_m = None
        self.state.event("fence", f"fence off: {why}")

    def _rtl_alt(self) -> tuple[str, float, float]:
        """(parameter, its unit per metre, value in metres) of the vehicle's RTL altitude; the
        firmware's default when it does not answer."""
        px4 = self.opt.flavour == "px4"
        name, unit = ("RTL_RETURN_ALT", 1.0) if px4 else ("RTL_ALT", 100.0)
        got = self.vehicle.param(name)
        return name, unit, got / unit if got is not None else (60.0 if px4 else 15.0)

    def _fly_home(self, home: np.ndarray) -> str | None:
        """A planned way to above home, flown as a mission that ends in the vehicle's RTL (straight down
        there); -> what was done, or None when there is none or it was not cleared to start."""
        ctx, s = self.ctx, self.state
        goal = np.array([home[0], home[1], max(ctx.uav.takeoff_alt_m, 2 * ctx.margins.clear_m)])
        stop = self.flight.brake()
        occ = ctx.margins.planning_occ()
        path = self.flight.lead_in(occ, stop, self.flight.planned(ctx.planner.plan(occ, ctx.known.occupancy,
                                                                                   stop, goal)))
        if not path.reached:
            return None
        self.flight.fly_mission(path.path_enu_m, end=MissionEnd.RTL)
        deadline = s.t + 30.0
        while s.flight.pending_start and s.t < deadline:
            self.vehicle.wait_newer(s.t_boot0 + s.t, self.opt.link_timeout_wall_s)
            self._ingest()
            self.flight.try_start()
        if s.flight.pending_start or s.flight.mission_refused:
            return None
        return f"the straight way home is not clear: flying a planned one ({path.length_m:.0f} m), which " \
               "ends in the vehicle's RTL above home"

    def _install_fence(self) -> None:
        """The autopilot's own fence, for when the loop is gone (runner.fence): uploaded, verified and
        enabled; a vehicle that takes no fence or not its parameters is flown without, and told."""
        ctx, s = self.ctx, self.state
        assert s.origin is not None and s.home is not None
        heights = target_heights_m(ctx.scenario.targets, ctx.grid)
        max_alt = max(*self.search.layers_m, heights[1], ctx.uav.takeoff_alt_m) + self.opt.ceiling_margin_m
        plan = plan_fence(ctx.grid, s.origin, ctx.world.fio, max_alt_m=max_alt,
                          margin_m=ctx.uav.safety_margin_m, rtl_alt_m=self._rtl_alt()[2])
        home = HomePosition(s.home.lat_deg, s.home.lon_deg, s.home.alt_m)
        b = MissionBuilder(home, flavour=self.opt.flavour).geofence(plan.polygons)
        fence = b.build()
        try:
            refused = self.vehicle.install_fence(fence, plan.params(self.opt.flavour))
        except MissionError as exc:
            s.event("fence", f"no fence on the vehicle ({exc}); flying without")
            return
        if not refused:
            self._fence_ceiling_m = plan.ceiling_m
        what = f"fence up and verified: the grid, {plan.excluded} obstacle(s) fenced off, ceiling " \
               f"{plan.ceiling_m:.0f} m"
        s.event("fence", what + (f"; not enforced, the vehicle did not take {', '.join(refused)}"
                                 if refused else "; enforced by the autopilot (it stops on a breach)"))
