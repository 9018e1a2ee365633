"""The simulated multicopter: state, a point-mass model and the flight logic of each behaviour.

Point-mass kinematics, integrated with a fixed simulated step ``dt``:

    v_des   = direction to target * min(v_cruise, sqrt(2 * a_max * distance))   (brake to stop on target)
    dv      = clip(v_des - v, |dv| <= a_max * dt)   separately for horizontal and vertical
    v      += dv ;  p += v * dt

Waypoint legs (AUTO) and GUIDED position targets are flown along the straight segment from the leg's
origin (the previous waypoint once reached, else where the vehicle was when the leg began) to its
target, as ArduCopter's AC_WPNav ("advance the target along the track from origin to destination") and
PX4's auto mode do, with s the distance covered along the unit direction u and x the cross-track error:

    v_des   = u * min(v_track, sqrt(2 * a_track * (L - s))) + k_xt * x
    v_track = the largest speed along u whose horizontal part is <= v_cruise and vertical part <= the
              climb (descent) rate; a_track likewise from a_max

PX4's flavour shapes the along-track speed as PX4's FlightTaskAuto does (TrajMath.hpp): it brakes for
a waypoint early enough for its jerk limit j (``MPC_JERK_AUTO``), and through a corner of interior
angle alpha it keeps the speed a circle inside the acceptance radius r allows at a share p
(``MPC_XY_TRAJ_P``) of the acceleration limit, instead of stopping:

    v_end   = min(v_cruise, sqrt(p * a_max * r * tan(alpha / 2)))         (0 where the vehicle stops)
    v_max   = (-b + sqrt(b^2 + 4 * (2 * a_max * (L - s) + v_end^2))) / 2,  b = 4 * a_max^2 / j

and its acceleration grows at most at the jerk limit (|a| <= |a_prev| + j * dt).

Horizontal speed is limited by the cruise speed (ArduPilot ``WPNAV_SPEED``, PX4 ``MPC_XY_CRUISE``,
changed by DO_CHANGE_SPEED), vertical by the climb and descent rates, both axes by the acceleration
limit. Attitude is what a quadrotor needs to produce the commanded acceleration (small-angle), yaw
follows the direction of travel. Positions are ENU metres from home (the ``--home`` point, where the
vehicle starts and where GPS sets home); WGS84 conversion is pymap3d's.

Mission execution (AUTO): takeoff, waypoints (acceptance radius, hold time in param1), loiter time and
unlimited, DO_CHANGE_SPEED, DO_JUMP with repeat counters, CONDITION_DELAY, RTL and LAND. An item is
*reached* (MISSION_ITEM_REACHED) when it completes, i.e. after its hold or loiter time, as both
firmwares report it; the hold starts on entering the acceptance radius (PX4) or once at rest on the
waypoint (ArduPilot). DO_JUMP is control flow and is never reported as reached.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import pymap3d
from pymavlink.dialects.v20 import ardupilotmega as mavlink

from .flavors import (
    PX4_AUTO,
    PX4_AUTO_LOITER,
    Behaviour,
    Flavor,
    px4_mode,
)
from .mission_server import WireItem
from .params import ParamTable

GRAVITY = 9.80665
ARRIVED_SPEED_M_S = 0.1   # ArduPilot flavour: "at rest on the waypoint", when a hold may start
RELATIVE_FRAMES = frozenset(
    {
        mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT,
        mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT,
        mavlink.MAV_FRAME_GLOBAL_TERRAIN_ALT,
        mavlink.MAV_FRAME_GLOBAL_TERRAIN_ALT_INT,  # flat terrain
    }
)

MISSION_STATE_NO_MISSION, MISSION_STATE_NOT_STARTED, MISSION_STATE_ACTIVE = 1, 2, 3
MISSION_STATE_PAUSED, MISSION_STATE_COMPLETE = 4, 5

LANDED_ON_GROUND, LANDED_IN_AIR, LANDED_TAKEOFF, LANDED_LANDING = 1, 2, 3, 4


# the items PX4 flies through at speed when one follows a waypoint (any other stops it first)
_PASSABLE_NAV = (mavlink.MAV_CMD_NAV_WAYPOINT, mavlink.MAV_CMD_NAV_LOITER_TIME,
                 mavlink.MAV_CMD_NAV_LOITER_UNLIM)


@dataclass(frozen=True)
class Home:
    lat_deg: float
    lon_deg: float
    alt_m: float  # AMSL


class Vehicle:
    """State and flight logic. ``events(kind, **data)`` reports what a GCS should hear about:
    ``item_reached(seq)``, ``current_changed(seq)``, ``mode_changed``, ``armed_changed``, ``text``."""

    def __init__(
        self,
        flavor: Flavor,
        params: ParamTable,
        home: Home,
        events: Callable[..., None] | None = None,
        gps_fix_delay_s: float = 2.0,
    ) -> None:
        self.flavor = flavor
        self.params = params
        self.origin = home  # ENU origin = start point = the home GPS will set
        self.events = events or (lambda kind, **kw: None)
        self.gps_fix_delay_s = gps_fix_delay_s
        self.sim_s = 0.0
        self.e = self.n = self.u = 0.0
        self._lla_key: tuple[object, ...] | None = None
        self._lla = (0.0, 0.0, 0.0)
        self.ve = self.vn = self.vu = 0.0
        self.ae = self.an = self.au = 0.0
        self.end_speed_m_s = 0.0  # the speed the current leg ends at (PX4: through a corner)
        self.yaw_rad = 0.0
        self.armed = False
        self.landed = True
        self.custom_mode = flavor.initial_mode
        self.gps_fix = False
        self.home: Home | None = None
        self.target: tuple[float, float, float] | None = None  # hold / guided target (ENU)
        self.target_origin: tuple[float, float, float] | None = None  # where a GUIDED leg began
        self.target_speed_m_s: float | None = None  # guided speed override
        self.speed_override_m_s: float | None = None  # DO_CHANGE_SPEED in a mission
        self.climb_override_m_s: float | None = None
        self.descent_override_m_s: float | None = None
        self.rtl_phase = "climb"
        self._rtl_alt_m = 0.0
        self.land_target: tuple[float, float] | None = None
        self.battery_pct = 100.0
        self.last_setpoint_sim_s = -math.inf
        # mission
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

    # ------------------------------------------------------------ geometry
    def lla(self) -> tuple[float, float, float]:
        # every position message of a step asks, and pymap3d's scalar path costs ~100 µs a call (a third
        # of the mock's CPU in a lockstep run): convert once per position
        key = (self.e, self.n, self.u, self.origin)
        if key != self._lla_key:
            lat, lon, alt = pymap3d.enu2geodetic(
                self.e, self.n, self.u, self.origin.lat_deg, self.origin.lon_deg, self.origin.alt_m
            )
            self._lla_key, self._lla = key, (float(lat), float(lon), float(alt))
        return self._lla

    def enu_of(self, lat_deg: float, lon_deg: float, alt_amsl_m: float) -> tuple[float, float, float]:
        e, n, u = pymap3d.geodetic2enu(
            lat_deg, lon_deg, alt_amsl_m, self.origin.lat_deg, self.origin.lon_deg, self.origin.alt_m
        )
        return float(e), float(n), float(u)

    def target_from_global(
        self, frame: int, lat_deg: float, lon_deg: float, z_m: float, keep_alt_if_nan: bool = True
    ) -> tuple[float, float, float]:
        """A MAVLink global position (frame decides what z means) -> ENU target. lat/lon 0,0 or NaN
        means "here" (ArduPilot's convention for items without a position)."""
        alt_amsl = self.origin.alt_m + z_m if frame in RELATIVE_FRAMES else z_m
        if not math.isfinite(z_m) and keep_alt_if_nan:
            alt_amsl = self.origin.alt_m + self.u
        here = (
            not math.isfinite(lat_deg)
            or not math.isfinite(lon_deg)
            or (abs(lat_deg) < 1e-7 and abs(lon_deg) < 1e-7)
        )
        if here:
            _, _, u = self.enu_of(self.origin.lat_deg, self.origin.lon_deg, alt_amsl)
            return self.e, self.n, u
        # the alt here is an altitude above the ellipsoid at that point: take the local "up" as
        # altitude difference (flat earth within a mission's extent) so "relative 20 m" flies at 20 m
        e, n, _ = self.enu_of(lat_deg, lon_deg, self.origin.alt_m)
        return e, n, alt_amsl - self.origin.alt_m

    # ------------------------------------------------------------ limits (from parameters)
    def cruise_m_s(self) -> float:
        base = self.params["MPC_XY_CRUISE"] if self.flavor.is_px4 else self.params["WPNAV_SPEED"] / 100.0
        return self.speed_override_m_s or base

    def climb_m_s(self) -> float:
        if self.climb_override_m_s:
            return self.climb_override_m_s
        return self.params["MPC_Z_VEL_MAX_UP"] if self.flavor.is_px4 else self.params["WPNAV_SPEED_UP"] / 100

    def descent_m_s(self) -> float:
        if self.descent_override_m_s:
            return self.descent_override_m_s
        return self.params["MPC_Z_VEL_MAX_DN"] if self.flavor.is_px4 else self.params["WPNAV_SPEED_DN"] / 100

    def accel_m_s2(self) -> float:
        return self.params["MPC_ACC_HOR"] if self.flavor.is_px4 else self.params["WPNAV_ACCEL"] / 100

    def land_speed_m_s(self) -> float:
        return self.params["MPC_LAND_SPEED"] if self.flavor.is_px4 else self.params["LAND_SPEED"] / 100

    def rtl_alt_m(self) -> float:
        return self.params["RTL_RETURN_ALT"] if self.flavor.is_px4 else self.params["RTL_ALT"] / 100

    def acceptance_radius_m(self, item: WireItem) -> float:
        if self.flavor.is_px4:
            return item.param2 if item.param2 > 0 else self.params["NAV_ACC_RAD"]
        return self.params["WPNAV_RADIUS"] / 100.0  # ArduCopter ignores param2

    def takeoff_alt_default_m(self) -> float:
        return self.params["MIS_TAKEOFF_ALT"] if self.flavor.is_px4 else 10.0

    # ------------------------------------------------------------ state helpers
    @property
    def behaviour(self) -> Behaviour:
        return self.flavor.behaviour(self.custom_mode)

    @property
    def speed_h_m_s(self) -> float:
        return math.hypot(self.ve, self.vn)

    def landed_state(self) -> int:
        if self.landed:
            return LANDED_ON_GROUND
        if self.behaviour in (Behaviour.LAND,) or (
            self.behaviour is Behaviour.RTL and self.rtl_phase == "land"
        ):
            return LANDED_LANDING
        if self.vu > 0.3 and self.u < 3.0:
            return LANDED_TAKEOFF
        return LANDED_IN_AIR

    def set_mode(self, custom_mode: int) -> None:
        if custom_mode == self.custom_mode:
            return
        self.custom_mode = custom_mode
        b = self.behaviour
        if b in (Behaviour.HOLD, Behaviour.GUIDED):
            self.target, self.target_origin = self._brake_point(), None
            self.target_speed_m_s = None
        elif b is Behaviour.RTL:
            self.rtl_phase = "climb"
        elif b is Behaviour.LAND:
            self.land_target = (self.e, self.n)
        elif b is Behaviour.AUTO:
            self.mission_started = True
            self.last_nav_point = None  # a resumed mission flies its leg from where the vehicle is
            if self.mission_complete:
                pass  # stays complete until the current item is set again
            self.item_phase = "start"
        self.events("mode_changed", mode=custom_mode)

    def _brake_point(self) -> tuple[float, float, float]:
        a = max(self.accel_m_s2(), 0.1)
        v = self.speed_h_m_s
        if v < 1e-3:
            return (self.e, self.n, self.u)
        d = v * v / (2 * a)
        return (self.e + self.ve / v * d, self.n + self.vn / v * d, self.u)

    def arm(self) -> None:
        self.armed = True
        self.events("armed_changed", armed=True)

    def disarm(self) -> None:
        self.armed = False
        self.ve = self.vn = self.vu = 0.0
        self.events("armed_changed", armed=False)

    def takeoff(self, alt_rel_m: float) -> None:
        self.landed = False
        self.target, self.target_origin = (self.e, self.n, alt_rel_m), None

    def goto(self, target: tuple[float, float, float]) -> None:
        """A GUIDED position target: flown along the segment from here to it."""
        self.target, self.target_origin = target, (self.e, self.n, self.u)

    # ------------------------------------------------------------ mission
    @property
    def first_seq(self) -> int:
        return 1 if self.flavor.home_at_seq0 else 0

    def load_mission(self, items: list[WireItem]) -> None:
        keep = self.seq if self.flavor.upload_keeps_index else -1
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
            self.events("current_changed", seq=seq)

    def set_current(self, seq: int, reset_jumps: bool = False) -> bool:
        if not 0 <= seq < max(len(self.items), 1) or not self.items:
            return False
        if self.flavor.home_at_seq0 and seq == 0:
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
        return MISSION_STATE_ACTIVE if self.behaviour is Behaviour.AUTO else MISSION_STATE_PAUSED

    def _complete_mission(self) -> None:
        if not self.mission_complete:
            self.mission_complete = True
            self.events("text", severity=mavlink.MAV_SEVERITY_INFO, text="Mission: complete")
            self.events("mission_complete")
        if self.flavor.is_px4 and not self.landed:
            self.set_mode(px4_mode(PX4_AUTO, PX4_AUTO_LOITER))
        else:
            self.target, self.target_origin = (self.e, self.n, self.u), None

    def _item_reached(self, seq: int) -> None:
        self.events("item_reached", seq=seq)

    def _advance(self) -> None:
        nxt = self.seq + 1
        if nxt >= len(self.items):
            self._complete_mission()
            return
        self._set_seq(nxt)

    def _step_mission(self, dt: float) -> None:
        if self.mission_complete or not self.items or self.seq >= len(self.items):
            self.mission_complete = bool(self.items) or self.mission_complete
            self._hold_here(dt)
            return
        for _ in range(32):  # a chain of immediate items is run in one step; DO_JUMP loops stop here
            it = self.items[self.seq]
            if not self._run_item(it, dt):
                return
            if self.mission_complete or self.behaviour is not Behaviour.AUTO:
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
                self.item_target = self.target_from_global(it.frame, lat, lon, z)
                self.leg_origin = self.last_nav_point or (self.e, self.n, self.u)
                self.end_speed_m_s = self._corner_speed_m_s(it)
            if cmd == C.MAV_CMD_NAV_TAKEOFF:
                z = it.z if math.isfinite(it.z) and it.z > 0 else self.takeoff_alt_default_m()
                if it.frame in (C.MAV_FRAME_GLOBAL, C.MAV_FRAME_GLOBAL_INT):
                    z = z - self.origin.alt_m
                self.item_target = (self.e, self.n, max(z, 1.0))
            if cmd == C.MAV_CMD_NAV_RETURN_TO_LAUNCH:
                self.rtl_phase = "climb"
            if cmd == C.MAV_CMD_CONDITION_DELAY:
                self.hold_until_s = self.sim_s + max(it.param1, 0.0)
        if cmd == C.MAV_CMD_NAV_TAKEOFF:
            tgt = self.item_target
            assert tgt is not None
            if self.landed:
                self.landed = False
            self._fly_to(tgt[0], tgt[1], tgt[2], self.cruise_m_s(), dt)
            if self.u >= tgt[2] - 0.5:
                self.last_nav_point = tgt
                self._item_reached(self.seq)
                self._advance()
                return True
            return False
        if cmd in (C.MAV_CMD_NAV_WAYPOINT, C.MAV_CMD_NAV_LOITER_TIME, C.MAV_CMD_NAV_LOITER_UNLIM):
            if self.landed:
                if not self.flavor.is_px4:
                    return False  # ArduPilot does not take off without a takeoff item
                self.landed = False  # PX4 takes off on its own to fly the first waypoint
            tgt = self.item_target or (self.e, self.n, self.u)
            end = self.end_speed_m_s if cmd == C.MAV_CMD_NAV_WAYPOINT else 0.0
            self._fly_track(self.leg_origin or tgt, tgt, self.cruise_m_s(), dt, end_speed_m_s=end)
            if self.item_phase == "go":
                dh = math.hypot(tgt[0] - self.e, tgt[1] - self.n)
                radius = self.acceptance_radius_m(it) if cmd == C.MAV_CMD_NAV_WAYPOINT else 1.0
                if dh <= radius and abs(tgt[2] - self.u) <= 1.0 and self._hold_may_start(it):
                    if cmd == C.MAV_CMD_NAV_LOITER_UNLIM:
                        self.item_phase = "loiter_forever"
                        return False
                    self.item_phase = "hold"
                    self.hold_until_s = self.sim_s + max(it.param1, 0.0)
            if self.item_phase == "hold" and self.sim_s >= self.hold_until_s:
                self.last_nav_point = tgt
                self._item_reached(self.seq)
                self._advance()
                return True
            return False
        if cmd == C.MAV_CMD_NAV_RETURN_TO_LAUNCH:
            if self._step_rtl(dt):
                self._item_reached(self.seq)
                self._advance()
                return True
            return False
        if cmd == C.MAV_CMD_NAV_LAND:
            if self.item_target is not None and self.item_phase == "go":
                tgt = self.item_target
                self._fly_to(tgt[0], tgt[1], self.u, self.cruise_m_s(), dt)
                if math.hypot(tgt[0] - self.e, tgt[1] - self.n) < 1.0:
                    self.item_phase = "descend"
                    self.land_target = (tgt[0], tgt[1])
                return False
            if self.land_target is None or self.item_phase == "go":
                self.land_target = (self.e, self.n)
                self.item_phase = "descend"
            if self._step_land(dt):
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
                    self.speed_override_m_s = min(speed, 20.0)
                elif kind == 2:
                    self.climb_override_m_s = min(speed, 10.0)
                elif kind == 3:
                    self.descent_override_m_s = min(speed, 10.0)
            self._item_reached(self.seq)
            self._advance()
            return True
        if cmd == C.MAV_CMD_CONDITION_DELAY:
            self._hold_here(dt)
            if self.sim_s >= self.hold_until_s:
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
        if self.flavor.is_px4 or it.command == mavlink.MAV_CMD_NAV_LOITER_UNLIM or not it.param1 > 0:
            return True
        return math.sqrt(self.ve**2 + self.vn**2 + self.vu**2) <= ARRIVED_SPEED_M_S

    def _corner_speed_m_s(self, it: WireItem) -> float:
        """PX4: the speed through this waypoint into the next leg (0: it stops here). ArduPilot's
        flavour stops on every waypoint (its S-curves are not modelled)."""
        C = mavlink
        if not self.flavor.is_px4 or it.command != C.MAV_CMD_NAV_WAYPOINT or it.param1 > 0:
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
        nxt_p = self.target_from_global(nxt.frame, lat, lon, nxt.z)
        a_v = [o - t for o, t in zip(self.leg_origin, self.item_target, strict=True)]
        b_v = [n - t for n, t in zip(nxt_p, self.item_target, strict=True)]
        na, nb = math.hypot(*a_v), math.hypot(*b_v)
        if na < 1e-3 or nb < 1e-3:
            return 0.0
        cos_alpha = sum(x * y for x, y in zip(a_v, b_v, strict=True)) / (na * nb)
        alpha = math.acos(max(-1.0, min(1.0, cos_alpha)))
        r = self.acceptance_radius_m(it)
        if alpha >= math.pi - 1e-3:  # straight on
            return self.cruise_m_s()
        a_turn = self.params["MPC_XY_TRAJ_P"] * self.accel_m_s2()
        return min(math.sqrt(a_turn * r * math.tan(alpha / 2.0)), self.cruise_m_s())

    # ------------------------------------------------------------ behaviours
    def _hold_here(self, dt: float) -> None:
        if self.target is None:
            self.target, self.target_origin = (self.e, self.n, self.u), None
        if self.target_origin is None:
            self._fly_to(*self.target, self.cruise_m_s(), dt)
        else:
            self._fly_track(self.target_origin, self.target, self.cruise_m_s(), dt)

    def _step_rtl(self, dt: float) -> bool:
        """Climb to the RTL altitude (or stay higher), fly home, land. True once landed."""
        if self.rtl_phase == "climb":
            self._rtl_alt_m = max(self.rtl_alt_m(), self.u)
            self.rtl_phase = "rise"
        if self.rtl_phase == "rise":
            self._fly_to(self.e, self.n, self._rtl_alt_m, self.cruise_m_s(), dt)
            if self.u >= self._rtl_alt_m - 0.5:
                self.rtl_phase = "return"
            return False
        if self.rtl_phase == "return":
            self._fly_to(0.0, 0.0, self._rtl_alt_m, self.cruise_m_s(), dt)
            if math.hypot(self.e, self.n) < 1.0:
                self.rtl_phase = "land"
                self.land_target = (0.0, 0.0)
            return False
        return self._step_land(dt)

    def _step_land(self, dt: float) -> bool:
        le, ln = self.land_target if self.land_target is not None else (self.e, self.n)
        # descend fast high up, at the landing speed for the last 10 m (both firmwares do)
        rate = self.descent_m_s() if self.u > 10.0 else self.land_speed_m_s()
        self._fly_to(le, ln, -1.0, self.cruise_m_s(), dt, max_descent=rate)
        if self.u <= 0.0:
            self.u = 0.0
            self.landed = True
            self.ve = self.vn = self.vu = 0.0
            self.events("text", severity=mavlink.MAV_SEVERITY_INFO, text="Landed")
            if self.armed:
                self.disarm()
            return True
        return False

    def _fly_to(
        self, te: float, tn: float, tu: float, speed: float, dt: float, max_descent: float | None = None
    ) -> None:
        a = max(self.accel_m_s2(), 0.1)
        de, dn, du = te - self.e, tn - self.n, tu - self.u
        dh = math.hypot(de, dn)
        sp = (
            self.target_speed_m_s
            if (self.target_speed_m_s and self.behaviour is not Behaviour.AUTO)
            else speed
        )
        vmax = min(sp, self._stopping_speed_m_s(a, dh))
        if dh > 1e-6:
            vde, vdn = de / dh * vmax, dn / dh * vmax
        else:
            vde = vdn = 0.0
        up, down = self.climb_m_s(), (max_descent if max_descent is not None else self.descent_m_s())
        vz = math.copysign(min(self._stopping_speed_m_s(a, abs(du)), up if du > 0 else down), du)
        self._accelerate(vde, vdn, vz, (te, tn, tu), dt)

    def _stopping_speed_m_s(self, a: float, dist_m: float, end_speed_m_s: float = 0.0) -> float:
        """The fastest speed from which the vehicle still slows to ``end_speed_m_s`` within ``dist_m``:
        a point mass's sqrt(2 a d); PX4's jerk-limited profile brakes 2a/j sooner (TrajMath's
        computeMaxSpeedFromDistance)."""
        if not self.flavor.is_px4 or not math.isfinite(a):
            return math.sqrt(2.0 * a * dist_m + end_speed_m_s * end_speed_m_s)
        b = 4.0 * a * a / self.params["MPC_JERK_AUTO"]
        c = 2.0 * a * dist_m + end_speed_m_s * end_speed_m_s
        return max(0.5 * (-b + math.sqrt(b * b + 4.0 * c)), end_speed_m_s)

    XT_GAIN_1_S = 2.0  # cross-track correction: metres per second of velocity per metre off the track
    XT_SHARE = 0.9  # most of the acceleration limit the cross-track correction may take

    def _fly_track(
        self, origin: tuple[float, float, float], target: tuple[float, float, float], speed: float, dt: float,
        end_speed_m_s: float = 0.0,
    ) -> None:
        """Fly the segment origin -> target (see the module docstring), braking to stop on the target
        (or, PX4, to pass it at ``end_speed_m_s``)."""
        oe, on, ou = origin
        te, tn, tu = target
        se, sn, su = te - oe, tn - on, tu - ou
        length = math.sqrt(se * se + sn * sn + su * su)
        if length < 0.05:
            self._fly_to(te, tn, tu, speed, dt)
            return
        ue, un, uu = se / length, sn / length, su / length
        s = min(max((self.e - oe) * ue + (self.n - on) * un + (self.u - ou) * uu, 0.0), length)
        xe, xn, xu = oe + ue * s - self.e, on + un * s - self.n, ou + uu * s - self.u
        guided_speed = self.target_speed_m_s and self.behaviour is not Behaviour.AUTO
        sp = self.target_speed_m_s if guided_speed else speed
        up, down = self.climb_m_s(), self.descent_m_s()
        a = max(self.accel_m_s2(), 0.1)
        uh = math.hypot(ue, un)
        v_track, a_track = math.inf, math.inf
        if uh > 1e-6:
            v_track, a_track = sp / uh, a / uh
        if abs(uu) > 1e-6:
            v_track = min(v_track, (up if uu > 0 else down) / abs(uu))
            a_track = min(a_track, a / abs(uu))
        end = min(end_speed_m_s, v_track) if self.flavor.is_px4 else 0.0
        v = min(v_track, self._stopping_speed_m_s(a_track, length - s, end))
        k = self.XT_GAIN_1_S
        vde, vdn, vz = ue * v + k * xe, un * v + k * xn, uu * v + k * xu
        vh = math.hypot(vde, vdn)
        if vh > sp:
            vde, vdn = vde / vh * sp, vdn / vh * sp
        vz = max(-down, min(up, vz))
        self._accelerate(vde, vdn, vz, target, dt, along=(ue, un, uu))

    def _accelerate(
        self,
        vde: float,
        vdn: float,
        vz: float,
        target: tuple[float, float, float],
        dt: float,
        along: tuple[float, float, float] | None = None,
    ) -> None:
        """Move the velocity toward the desired one within the acceleration limit, then the position.

        Off a track the horizontal and vertical changes are limited apart. On a track (unit direction
        ``along``) the change across the track is served first, with at most ``XT_SHARE`` of the limit,
        and the change along it gets what is left, as a position controller holding the vehicle on its
        line does; the along-track part is never starved, so a vehicle carried backwards along the track
        by its momentum still brakes.
        """
        a = max(self.accel_m_s2(), 0.1)
        te, tn, tu = target
        dve, dvn, dvu = vde - self.ve, vdn - self.vn, vz - self.vu
        dvh = math.hypot(dve, dvn)
        j = self.params["MPC_JERK_AUTO"] if self.flavor.is_px4 else math.inf
        lim = a * dt
        if along is not None:
            ue, un, uu = along
            par = dve * ue + dvn * un + dvu * uu
            pe, pn, pu = dve - par * ue, dvn - par * un, dvu - par * uu
            perp = math.sqrt(pe * pe + pn * pn + pu * pu)
            cap = self.XT_SHARE * lim
            if perp > cap:
                pe, pn, pu, perp = pe / perp * cap, pn / perp * cap, pu / perp * cap, cap
            par_lim = math.sqrt(lim * lim - perp * perp)
            if math.isfinite(j):
                # PX4: the speed along the line changes as its jerk-limited smoothing does: the
                # acceleration ramps at j and eases off as the speed nears the wanted one (sqrt(2 j dv))
                a_prev = abs(self.ae * ue + self.an * un + self.au * uu)
                par_lim = min(par_lim, max(min(a_prev + j * dt, math.sqrt(2.0 * j * abs(par))), j * dt) * dt)
            par = math.copysign(min(abs(par), par_lim), par)
            dve, dvn, dvu = pe + par * ue, pn + par * un, pu + par * uu
        else:
            h_lim, v_lim = lim, lim
            if math.isfinite(j):  # PX4 off a line (hold, takeoff): the same easing on each axis group
                h_lim = min(lim, max(min(math.hypot(self.ae, self.an) + j * dt, math.sqrt(2 * j * dvh)),
                                     j * dt) * dt)
                v_lim = min(lim, max(min(abs(self.au) + j * dt, math.sqrt(2 * j * abs(dvu))), j * dt) * dt)
            if dvh > h_lim:
                dve, dvn = dve / dvh * h_lim, dvn / dvh * h_lim
            dvu = max(-v_lim, min(v_lim, dvu))
        self.ae, self.an, self.au = dve / dt, dvn / dt, dvu / dt
        self.ve += dve
        self.vn += dvn
        self.vu += dvu
        self.e += self.ve * dt
        self.n += self.vn * dt
        self.u += self.vu * dt
        if math.hypot(te - self.e, tn - self.n) < 0.02 and math.hypot(self.ve, self.vn) < 0.05:
            self.e, self.n, self.ve, self.vn = te, tn, 0.0, 0.0
        if abs(tu - self.u) < 0.02 and abs(self.vu) < 0.05:
            self.u, self.vu = tu, 0.0
        if self.speed_h_m_s > 0.5:
            self.yaw_rad = math.atan2(self.ve, self.vn)  # yaw from north, clockwise

    # ------------------------------------------------------------ the step
    def step(self, dt: float) -> None:
        self.sim_s += dt
        if not self.gps_fix and self.sim_s >= self.gps_fix_delay_s:
            self.gps_fix = True
            self.home = Home(self.origin.lat_deg, self.origin.lon_deg, self.origin.alt_m)
            self.events("home_set")
        if self.armed:
            self.battery_pct = max(0.0, self.battery_pct - 0.02 * dt)
        if not self.armed:
            self.ve = self.vn = self.vu = 0.0
            if self.u > 0.0:  # disarmed in the air: a fall, as a rigid point (forced disarm)
                self.u = 0.0
            self.landed = True
            return
        b = self.behaviour
        if b is Behaviour.AUTO:
            self._step_mission(dt)
        elif b is Behaviour.RTL:
            if self.landed:
                return
            self._step_rtl(dt)
        elif b is Behaviour.LAND:
            if not self.landed:
                self._step_land(dt)
        elif b is Behaviour.TAKEOFF:
            if self.target is None or self.target[2] <= 0.0:
                self.takeoff(self.takeoff_alt_default_m())
            self.landed = False
            self._hold_here(dt)
            if self.u >= (self.target[2] if self.target else 0.0) - 0.3:
                self.set_mode(px4_mode(PX4_AUTO, PX4_AUTO_LOITER))
        elif not self.landed:
            self._hold_here(dt)
        elif self.target is not None and self.target[2] > 0.0:
            self.landed = False  # a takeoff target above the ground
            self._hold_here(dt)
        if self.u < 0.0:
            self.u = 0.0
            self.vu = max(self.vu, 0.0)

    def attitude(self) -> tuple[float, float, float]:
        """(roll, pitch, yaw) rad that produce the current horizontal acceleration."""
        cy, sy = math.cos(self.yaw_rad), math.sin(self.yaw_rad)
        a_fwd = self.an * cy + self.ae * sy
        a_right = self.ae * cy - self.an * sy
        pitch = -math.atan2(a_fwd, GRAVITY)
        roll = math.atan2(a_right, GRAVITY)
        return roll, pitch, self.yaw_rad

    def snapshot(self) -> dict[str, object]:
        lat, lon, alt = self.lla()
        return {
            "t_s": round(self.sim_s, 3),
            "lat_deg": lat,
            "lon_deg": lon,
            "alt_amsl_m": round(alt, 3),
            "alt_rel_m": round(self.u, 3),
            "enu_m": [round(self.e, 3), round(self.n, 3), round(self.u, 3)],
            "vel_enu_m_s": [round(self.ve, 3), round(self.vn, 3), round(self.vu, 3)],
            "mode": self.flavor.mode_name(self.custom_mode),
            "custom_mode": self.custom_mode,
            "armed": self.armed,
            "landed": self.landed,
            "seq": self.seq,
            "mission_state": self.mission_state(),
        }
