"""The flight model: a point mass flown toward a target or along a segment, within each firmware's
speed, climb, descent, acceleration (and, PX4, jerk) limits, in ENU metres from the start point.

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
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import pymap3d
from pymavlink.dialects.v20 import ardupilotmega as mavlink

from .flavors import Behaviour, Flavor
from .items import WireItem
from .params import ParamTable

GRAVITY = 9.80665
RELATIVE_FRAMES = frozenset(
    {
        mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT,
        mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT,
        mavlink.MAV_FRAME_GLOBAL_TERRAIN_ALT,
        mavlink.MAV_FRAME_GLOBAL_TERRAIN_ALT_INT,  # flat terrain
    }
)


@dataclass(frozen=True)
class Home:
    lat_deg: float
    lon_deg: float
    alt_m: float  # AMSL


class FlightModel:
    """Kinematic state (ENU position, velocity, acceleration, yaw), the limits the parameters set, and
    the controllers that fly to a point or along a segment."""

    XT_GAIN_1_S = 2.0  # cross-track correction: metres per second of velocity per metre off the track
    XT_SHARE = 0.9  # most of the acceleration limit the cross-track correction may take

    def __init__(self, flavor: Flavor, params: ParamTable, home: Home) -> None:
        self.flavor = flavor
        self.params = params
        self.origin = home  # ENU origin = start point = the home GPS will set
        self.custom_mode = flavor.initial_mode
        self.e = self.n = self.u = 0.0
        self._lla_key: tuple[object, ...] | None = None
        self._lla = (0.0, 0.0, 0.0)
        self.ve = self.vn = self.vu = 0.0
        self.ae = self.an = self.au = 0.0
        self.end_speed_m_s = 0.0  # the speed the current leg ends at (PX4: through a corner)
        self.yaw_rad = 0.0
        self.target_speed_m_s: float | None = None  # guided speed override
        self.speed_override_m_s: float | None = None  # DO_CHANGE_SPEED in a mission
        self.climb_override_m_s: float | None = None
        self.descent_override_m_s: float | None = None

    @property
    def behaviour(self) -> Behaviour:
        return self.flavor.behaviour(self.custom_mode)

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

    @property
    def speed_h_m_s(self) -> float:
        return math.hypot(self.ve, self.vn)

    def brake_point(self) -> tuple[float, float, float]:
        a = max(self.accel_m_s2(), 0.1)
        v = self.speed_h_m_s
        if v < 1e-3:
            return (self.e, self.n, self.u)
        d = v * v / (2 * a)
        return (self.e + self.ve / v * d, self.n + self.vn / v * d, self.u)

    def fly_to(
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
        vmax = min(sp, self.stopping_speed_m_s(a, dh))
        if dh > 1e-6:
            vde, vdn = de / dh * vmax, dn / dh * vmax
        else:
            vde = vdn = 0.0
        up, down = self.climb_m_s(), (max_descent if max_descent is not None else self.descent_m_s())
        vz = math.copysign(min(self.stopping_speed_m_s(a, abs(du)), up if du > 0 else down), du)
        self.accelerate(vde, vdn, vz, (te, tn, tu), dt)

    def stopping_speed_m_s(self, a: float, dist_m: float, end_speed_m_s: float = 0.0) -> float:
        """The fastest speed from which the vehicle still slows to ``end_speed_m_s`` within ``dist_m``:
        a point mass's sqrt(2 a d); PX4's jerk-limited profile brakes 2a/j sooner (TrajMath's
        computeMaxSpeedFromDistance)."""
        if not self.flavor.is_px4 or not math.isfinite(a):
            return math.sqrt(2.0 * a * dist_m + end_speed_m_s * end_speed_m_s)
        b = 4.0 * a * a / self.params["MPC_JERK_AUTO"]
        c = 2.0 * a * dist_m + end_speed_m_s * end_speed_m_s
        return max(0.5 * (-b + math.sqrt(b * b + 4.0 * c)), end_speed_m_s)

    def fly_track(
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
            self.fly_to(te, tn, tu, speed, dt)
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
        v = min(v_track, self.stopping_speed_m_s(a_track, length - s, end))
        k = self.XT_GAIN_1_S
        vde, vdn, vz = ue * v + k * xe, un * v + k * xn, uu * v + k * xu
        vh = math.hypot(vde, vdn)
        if vh > sp:
            vde, vdn = vde / vh * sp, vdn / vh * sp
        vz = max(-down, min(up, vz))
        self.accelerate(vde, vdn, vz, target, dt, along=(ue, un, uu))

    def accelerate(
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

    def attitude(self) -> tuple[float, float, float]:
        """(roll, pitch, yaw) rad that produce the current horizontal acceleration."""
        cy, sy = math.cos(self.yaw_rad), math.sin(self.yaw_rad)
        a_fwd = self.an * cy + self.ae * sy
        a_right = self.ae * cy - self.an * sy
        pitch = -math.atan2(a_fwd, GRAVITY)
        roll = math.atan2(a_right, GRAVITY)
        return roll, pitch, self.yaw_rad

