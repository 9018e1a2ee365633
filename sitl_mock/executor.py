"""The mission executor: runs the stored mission item by item in AUTO, commanding the flight model.

Takeoff, waypoints (acceptance radius, hold time in param1), loiter time and unlimited,
DO_CHANGE_SPEED, DO_JUMP with repeat counters, CONDITION_DELAY, RTL and LAND. An item is *reached*
(MISSION_ITEM_REACHED) when it completes, i.e. after its hold or loiter time, as both firmwares report
it; the hold starts on entering the acceptance radius (PX4) or once at rest on the waypoint
(ArduPilot). DO_JUMP is control flow and is never reported as reached.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

from pymavlink.dialects.v20 import ardupilotmega as mavlink

from .flavors import PX4_AUTO, PX4_AUTO_LOITER, Behaviour, px4_mode
from .items import WireItem

if TYPE_CHECKING:
    from .vehicle import Vehicle

ARRIVED_SPEED_M_S = 0.1  # ArduPilot flavour: "at rest on the waypoint", when a hold may start
MISSION_STATE_NO_MISSION, MISSION_STATE_NOT_STARTED, MISSION_STATE_ACTIVE = 1, 2, 3
MISSION_STATE_PAUSED, MISSION_STATE_COMPLETE = 4, 5

# the items PX4 flies through at speed when one follows a waypoint (any other stops it first)
_PASSABLE_NAV = (mavlink.MAV_CMD_NAV_WAYPOINT, mavlink.MAV_CMD_NAV_LOITER_TIME,
                 mavlink.MAV_CMD_NAV_LOITER_UNLIM)


class MissionExecutor:
    """The mission state of vehicle ``v`` (items, current seq, phase, jump counters) and its steps."""

    def __init__(self, v: Vehicle) -> None:
        self.v = v
        self.items: list[WireItem] = []
        self.seq = 0
        self.item_phase = "start"
        self.hold_until_s = 0.0
        self.jump_counts: dict[int, int] = {}
        self.mission_started = False
        self.mission_complete = False
        self.item_target: tuple[float, float, float] | None = None
        self.leg_origin: tuple[float, float, float] | None = None  # start of the current waypoint leg
        self.last_nav_point: tuple[float, float, float] | None = None  # the last waypoint reached
        self.reset_mission_position()

    def on_auto(self) -> None:
        """The vehicle entered AUTO: the mission (re)starts at its current item."""
        self.mission_started = True
        self.last_nav_point = None  # a resumed mission flies its leg from where the vehicle is
        self.item_phase = "start"

    @property
    def first_seq(self) -> int:
        return 1 if self.v.flavor.home_at_seq0 else 0

    def load_mission(self, items: list[WireItem]) -> None:
        keep = self.seq if self.v.flavor.upload_keeps_index else -1
        self.items = list(items)
        self.jump_counts = {}
        self.mission_complete = False
        self.mission_started = False
        self.reset_mission_position()
        if self.first_seq < keep < len(self.items):
            self._set_seq(keep)

    def reset_mission_position(self) -> None:
        self._set_seq(self.first_seq if len(self.items) > self.first_seq else 0)
        self.item_phase = "start"
        self.last_nav_point = None

    def _set_seq(self, seq: int) -> None:
        changed = seq != self.seq
        self.seq = seq
        self.item_phase = "start"
        if changed:
            self.v.events("current_changed", seq=seq)

    def set_current(self, seq: int, reset_jumps: bool = False) -> bool:
        if not 0 <= seq < max(len(self.items), 1) or not self.items:
            return False
        if self.v.flavor.home_at_seq0 and seq == 0:
            seq = 1 if len(self.items) > 1 else 0  # ArduPilot: item 0 is home; start at 1
        if reset_jumps:
            self.jump_counts = {}
        self.mission_complete = False
        self.last_nav_point = None
        self.seq = -1  # force the change notification even for the same seq
        self._set_seq(seq)
        return True

    def mission_state(self) -> int:
        n_real = len(self.items) - self.first_seq
        if n_real <= 0:
            return MISSION_STATE_NO_MISSION
        if self.mission_complete:
            return MISSION_STATE_COMPLETE
        if not self.mission_started:
            return MISSION_STATE_NOT_STARTED
        return MISSION_STATE_ACTIVE if self.v.behaviour is Behaviour.AUTO else MISSION_STATE_PAUSED

    def _complete_mission(self) -> None:
        if not self.mission_complete:
            self.mission_complete = True
            self.v.events("text", severity=mavlink.MAV_SEVERITY_INFO, text="Mission: complete")
            self.v.events("mission_complete")
        if self.v.flavor.is_px4 and not self.v.landed:
            self.v.set_mode(px4_mode(PX4_AUTO, PX4_AUTO_LOITER))
        else:
            self.v.target, self.v.target_origin = (self.v.e, self.v.n, self.v.u), None

    def _item_reached(self, seq: int) -> None:
        self.v.events("item_reached", seq=seq)

    def _advance(self) -> None:
        nxt = self.seq + 1
        if nxt >= len(self.items):
            self._complete_mission()
            return
        self._set_seq(nxt)

    def step(self, dt: float) -> None:
        if self.mission_complete or not self.items or self.seq >= len(self.items):
            self.mission_complete = bool(self.items) or self.mission_complete
            self.v.hold_here(dt)
            return
        for _ in range(32):  # a chain of immediate items is run in one step; DO_JUMP loops stop here
            it = self.items[self.seq]
            if not self._run_item(it, dt):
                return
            if self.mission_complete or self.v.behaviour is not Behaviour.AUTO:
                return

    def _run_item(self, it: WireItem, dt: float) -> bool:
        """Run the current item for one step. True if it finished and the next may start now."""
        cmd = it.command
        C = mavlink
        if self.item_phase == "start":
            self.item_phase = "go"
            self.item_target = self.leg_origin = None
            if it.is_global and cmd in (
                C.MAV_CMD_NAV_WAYPOINT,
                C.MAV_CMD_NAV_LOITER_TIME,
                C.MAV_CMD_NAV_LOITER_UNLIM,
                C.MAV_CMD_NAV_LAND,
            ):
                lat, lon = it.lat_lon_deg()
                z = it.z if cmd != C.MAV_CMD_NAV_LAND else float("nan")
                self.item_target = self.v.target_from_global(it.frame, lat, lon, z)
                self.leg_origin = self.last_nav_point or (self.v.e, self.v.n, self.v.u)
                self.v.end_speed_m_s = self._corner_speed_m_s(it)
            if cmd == C.MAV_CMD_NAV_TAKEOFF:
                z = it.z if math.isfinite(it.z) and it.z > 0 else self.v.takeoff_alt_default_m()
                if it.frame in (C.MAV_FRAME_GLOBAL, C.MAV_FRAME_GLOBAL_INT):
                    z = z - self.v.origin.alt_m
                self.item_target = (self.v.e, self.v.n, max(z, 1.0))
            if cmd == C.MAV_CMD_NAV_RETURN_TO_LAUNCH:
                self.v.rtl_phase = "climb"
            if cmd == C.MAV_CMD_CONDITION_DELAY:
                self.hold_until_s = self.v.sim_s + max(it.param1, 0.0)
        if cmd == C.MAV_CMD_NAV_TAKEOFF:
            tgt = self.item_target
            assert tgt is not None
            if self.v.landed:
                self.v.landed = False
            self.v.fly_to(tgt[0], tgt[1], tgt[2], self.v.cruise_m_s(), dt)
            if self.v.u >= tgt[2] - 0.5:
                self.last_nav_point = tgt
                self._item_reached(self.seq)
                self._advance()
                return True
            return False
        if cmd in (C.MAV_CMD_NAV_WAYPOINT, C.MAV_CMD_NAV_LOITER_TIME, C.MAV_CMD_NAV_LOITER_UNLIM):
            if self.v.landed:
                if not self.v.flavor.is_px4:
                    return False  # ArduPilot does not take off without a takeoff item
                self.v.landed = False  # PX4 takes off on its own to fly the first waypoint
            tgt = self.item_target or (self.v.e, self.v.n, self.v.u)
            end = self.v.end_speed_m_s if cmd == C.MAV_CMD_NAV_WAYPOINT else 0.0
            self.v.fly_track(self.leg_origin or tgt, tgt, self.v.cruise_m_s(), dt, end_speed_m_s=end)
            if self.item_phase == "go":
                dh = math.hypot(tgt[0] - self.v.e, tgt[1] - self.v.n)
                radius = self.v.acceptance_radius_m(it) if cmd == C.MAV_CMD_NAV_WAYPOINT else 1.0
                if dh <= radius and abs(tgt[2] - self.v.u) <= 1.0 and self._hold_may_start(it):
                    if cmd == C.MAV_CMD_NAV_LOITER_UNLIM:
                        self.item_phase = "loiter_forever"
                        return False
                    self.item_phase = "hold"
                    self.hold_until_s = self.v.sim_s + max(it.param1, 0.0)
            if self.item_phase == "hold" and self.v.sim_s >= self.hold_until_s:
                self.last_nav_point = tgt
                self._item_reached(self.seq)
                self._advance()
                return True
            return False
        if cmd == C.MAV_CMD_NAV_RETURN_TO_LAUNCH:
            if self.v.step_rtl(dt):
                self._item_reached(self.seq)
                self._advance()
                return True
            return False
        if cmd == C.MAV_CMD_NAV_LAND:
            if self.item_target is not None and self.item_phase == "go":
                tgt = self.item_target
                self.v.fly_to(tgt[0], tgt[1], self.v.u, self.v.cruise_m_s(), dt)
                if math.hypot(tgt[0] - self.v.e, tgt[1] - self.v.n) < 1.0:
                    self.item_phase = "descend"
                    self.v.land_target = (tgt[0], tgt[1])
                return False
            if self.v.land_target is None or self.item_phase == "go":
                self.v.land_target = (self.v.e, self.v.n)
                self.item_phase = "descend"
            if self.v.step_land(dt):
                self._item_reached(self.seq)
                self._advance()
                return True
            return False
        if cmd == C.MAV_CMD_DO_JUMP:
            target = int(it.param1) if math.isfinite(it.param1) else -1
            repeat = int(it.param2) if math.isfinite(it.param2) and abs(it.param2) < 2**31 else 0
            done = self.jump_counts.get(self.seq, 0)
            if (repeat < 0 or done < repeat) and 0 <= target < len(self.items):
                self.jump_counts[self.seq] = done + 1
                self._set_seq(target)
            else:
                self._advance()
            return True
        if cmd == C.MAV_CMD_DO_CHANGE_SPEED:
            speed = it.param2
            if math.isfinite(speed) and speed > 0:
                kind = int(it.param1) if math.isfinite(it.param1) and abs(it.param1) < 9 else 1
                if kind in (0, 1):
                    self.v.speed_override_m_s = min(speed, 20.0)
                elif kind == 2:
                    self.v.climb_override_m_s = min(speed, 10.0)
                elif kind == 3:
                    self.v.descent_override_m_s = min(speed, 10.0)
            self._item_reached(self.seq)
            self._advance()
            return True
        if cmd == C.MAV_CMD_CONDITION_DELAY:
            self.v.hold_here(dt)
            if self.v.sim_s >= self.hold_until_s:
                self._item_reached(self.seq)
                self._advance()
                return True
            return False
        # accepted no-op items (CONDITION_YAW, DO_SET_ROI, DO_LAND_START, ...)
        self._item_reached(self.seq)
        self._advance()
        return True

    def _hold_may_start(self, it: WireItem) -> bool:
        """May the item's hold (loiter) time start, the vehicle being within its radius?

        PX4 starts it on entering the acceptance radius. ArduCopter starts it when the waypoint is
        reached, and a waypoint it is to stop at (a hold or loiter time) is reached only once the
        position target has arrived on it with the vehicle within WPNAV_RADIUS (AC_WPNav's "regular
        waypoints", ModeAuto::verify_nav_wp / verify_loiter_time): the vehicle has stopped there. The
        mock's vehicle is its own position target, so: at rest. Measured on the real ArduCopter
        (benchmarks/flight_model.py --hold 3): within 2 m of the corner at 21.6 s, below 0.3 m/s at
        23.3 s, the hold's end at 27.1 s.
        """
        if self.v.flavor.is_px4 or it.command == mavlink.MAV_CMD_NAV_LOITER_UNLIM or not it.param1 > 0:
            return True
        return math.sqrt(self.v.ve**2 + self.v.vn**2 + self.v.vu**2) <= ARRIVED_SPEED_M_S

    def _corner_speed_m_s(self, it: WireItem) -> float:
        """PX4: the speed through this waypoint into the next leg (0: it stops here). ArduPilot's
        flavour stops on every waypoint (its S-curves are not modelled)."""
        C = mavlink
        if not self.v.flavor.is_px4 or it.command != C.MAV_CMD_NAV_WAYPOINT or it.param1 > 0:
            return 0.0
        nxt = None
        for later in self.items[self.seq + 1:]:
            if later.command in _PASSABLE_NAV:
                nxt = later if later.is_global else None
                break
            if later.command < C.MAV_CMD_DO_SET_MODE or later.command == C.MAV_CMD_DO_JUMP:
                return 0.0  # another NAV item (land, RTL, ...), a CONDITION or a jump: PX4 stops first
        if nxt is None or self.item_target is None or self.leg_origin is None:
            return 0.0
        lat, lon = nxt.lat_lon_deg()
        # the corner's angle in 3D: a climb turning into a descent is a sharp corner, though not in plan
        nxt_p = self.v.target_from_global(nxt.frame, lat, lon, nxt.z)
        a_v = [o - t for o, t in zip(self.leg_origin, self.item_target, strict=True)]
        b_v = [n - t for n, t in zip(nxt_p, self.item_target, strict=True)]
        na, nb = math.hypot(*a_v), math.hypot(*b_v)
        if na < 1e-3 or nb < 1e-3:
            return 0.0
        cos_alpha = sum(x * y for x, y in zip(a_v, b_v, strict=True)) / (na * nb)
        alpha = math.acos(max(-1.0, min(1.0, cos_alpha)))
        r = self.v.acceptance_radius_m(it)
        if alpha >= math.pi - 1e-3:  # straight on
            return self.v.cruise_m_s()
        a_turn = self.v.params["MPC_XY_TRAJ_P"] * self.v.accel_m_s2()
        return min(math.sqrt(a_turn * r * math.tan(alpha / 2.0)), self.v.cruise_m_s())

