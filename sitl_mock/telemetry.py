"""Telemetry encoders: one vehicle's state as the MAVLink messages its firmware sends.

:meth:`Telemetry.message` builds one message by name from the vehicle, the clock and the stored plans
(None where the firmware would send nothing, e.g. a position before the GPS fix). What is sent when is
``sitl_mock.streams``'s business.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from typing import Any

from pymavlink.dialects.v20 import ardupilotmega as mavlink

from .clock import SimClock
from .dialect import MissionCurrent
from .flavors import Behaviour, Flavor
from .items import TYPE_FENCE, TYPE_MISSION, TYPE_RALLY
from .mission_server import MissionServer
from .vehicle import Vehicle

S = mavlink
# EKF_STATUS_REPORT flags as ArduCopter's EKF3 reports them before and after it uses GPS
EKF_FLAGS_NO_GPS = (
    S.EKF_ATTITUDE | S.EKF_VELOCITY_HORIZ | S.EKF_VELOCITY_VERT | S.EKF_POS_VERT_ABS | S.EKF_CONST_POS_MODE
)
EKF_FLAGS_GPS = (
    S.EKF_ATTITUDE
    | S.EKF_VELOCITY_HORIZ
    | S.EKF_VELOCITY_VERT
    | S.EKF_POS_HORIZ_REL
    | S.EKF_POS_HORIZ_ABS
    | S.EKF_POS_VERT_ABS
    | S.EKF_PRED_POS_HORIZ_REL
    | S.EKF_PRED_POS_HORIZ_ABS
)
SENSORS = (
    S.MAV_SYS_STATUS_SENSOR_3D_GYRO
    | S.MAV_SYS_STATUS_SENSOR_3D_ACCEL
    | S.MAV_SYS_STATUS_SENSOR_3D_MAG
    | S.MAV_SYS_STATUS_SENSOR_ABSOLUTE_PRESSURE
    | S.MAV_SYS_STATUS_SENSOR_GPS
    | S.MAV_SYS_STATUS_SENSOR_MOTOR_OUTPUTS
    | S.MAV_SYS_STATUS_AHRS
    | S.MAV_SYS_STATUS_SENSOR_BATTERY
)
# the position messages: none before the GPS fix (GPS_RAW_INT then says "no fix")
POSITION_MESSAGES = frozenset(
    {"GLOBAL_POSITION_INT", "LOCAL_POSITION_NED", "ATTITUDE", "GPS_RAW_INT", "VFR_HUD"}
)


def _i16(x: float) -> int:
    return max(-32768, min(32767, round(x)))


class Telemetry:
    """The message encoders of one vehicle (system id ``sysid``)."""

    def __init__(
        self, flavor: Flavor, vehicle: Vehicle, clock: SimClock, missions: MissionServer, sysid: int
    ) -> None:
        self.flavor, self.vehicle, self.clock, self.missions, self.sysid = (
            flavor,
            vehicle,
            clock,
            missions,
            sysid,
        )
        self._encoders: dict[str, Callable[[], Any]] = {
            "HEARTBEAT": self.heartbeat,
            "AUTOPILOT_VERSION": self.autopilot_version,
            "HOME_POSITION": self.home_position,
            "MISSION_CURRENT": self.mission_current,
            "SYS_STATUS": self.sys_status,
            "SYSTEM_TIME": lambda: S.MAVLink_system_time_message(
                int(time.time() * 1e6), self.clock.time_boot_ms
            ),
            "EKF_STATUS_REPORT": self.ekf_status_report,
            "EXTENDED_SYS_STATE": lambda: S.MAVLink_extended_sys_state_message(
                S.MAV_VTOL_STATE_UNDEFINED, self.vehicle.landed_state()
            ),
            "GLOBAL_POSITION_INT": self.global_position_int,
            "LOCAL_POSITION_NED": self.local_position_ned,
            "ATTITUDE": self.attitude,
            "GPS_RAW_INT": self.gps_raw_int,
            "VFR_HUD": self.vfr_hud,
        }

    def message(self, name: str) -> Any:
        """The message ``name`` now, or None (unknown, or nothing to say yet)."""
        if name in POSITION_MESSAGES and not self.vehicle.gps_fix:
            if name == "GPS_RAW_INT":
                return S.MAVLink_gps_raw_int_message(self.clock.time_usec, 1, 0, 0, 0, 9999, 9999, 0, 0, 0)
            return None  # no position before the fix
        encode = self._encoders.get(name)
        return None if encode is None else encode()

    # ------------------------------------------------------------------ status
    def heartbeat(self) -> Any:
        v = self.vehicle
        b = v.behaviour
        base = S.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED | S.MAV_MODE_FLAG_STABILIZE_ENABLED
        if b is not Behaviour.HOLD:
            base |= S.MAV_MODE_FLAG_GUIDED_ENABLED
        if b is Behaviour.AUTO:
            base |= S.MAV_MODE_FLAG_AUTO_ENABLED
        if v.armed:
            base |= S.MAV_MODE_FLAG_SAFETY_ARMED
        status = S.MAV_STATE_ACTIVE if v.armed else S.MAV_STATE_STANDBY
        return S.MAVLink_heartbeat_message(
            S.MAV_TYPE_QUADROTOR, self.flavor.autopilot, base, v.custom_mode, status, 3
        )

    def autopilot_version(self) -> Any:
        uid = 0x5E1F_0000_0000_0000 | self.sysid  # unique per system id, as a vehicle's board uid is
        return S.MAVLink_autopilot_version_message(
            self.flavor.capabilities,
            self.flavor.flight_sw_version,
            0,
            0,
            0,
            [0] * 8,
            [0] * 8,
            [0] * 8,
            0x1209,
            0x5741,
            uid,
        )

    def home_position(self) -> Any:
        h = self.vehicle.home
        if h is None:
            return None
        return S.MAVLink_home_position_message(
            round(h.lat_deg * 1e7),
            round(h.lon_deg * 1e7),
            round(h.alt_m * 1000),
            0.0,
            0.0,
            0.0,
            [1.0, 0.0, 0.0, 0.0],
            0.0,
            0.0,
            0.0,
            self.clock.time_usec,
        )

    def mission_current(self) -> Any:
        v = self.vehicle
        n = self.missions.item_count(TYPE_MISSION)
        total = max(n - 1, 0) if self.flavor.home_at_seq0 else n
        mode = 1 if v.behaviour is Behaviour.AUTO else 2
        ids = [self.missions.plan_id(t) for t in (TYPE_MISSION, TYPE_FENCE, TYPE_RALLY)]
        return MissionCurrent(max(v.seq, 0), total, v.mission_state(), mode, *ids)

    def sys_status(self) -> Any:
        v = self.vehicle
        sensors = SENSORS
        health = sensors if v.gps_fix else sensors & ~S.MAV_SYS_STATUS_SENSOR_GPS
        if not self.flavor.is_px4:
            # ArduPilot reports its pre-arm verdict here (PX4 does not); the mock's is its arming rule
            sensors |= S.MAV_SYS_STATUS_PREARM_CHECK
            if v.armed or (v.gps_fix and v.home is not None):
                health |= S.MAV_SYS_STATUS_PREARM_CHECK
        volts = 12.6 - 2.4 * (1 - v.battery_pct / 100)
        return S.MAVLink_sys_status_message(
            sensors,
            sensors,
            health,
            150,
            round(volts * 1000),
            1500 if v.armed else 50,
            round(v.battery_pct),
            0,
            0,
            0,
            0,
            0,
            0,
        )

    def ekf_status_report(self) -> Any:
        v = self.vehicle
        flags = EKF_FLAGS_GPS if v.gps_fix and v.home is not None else EKF_FLAGS_NO_GPS
        return S.MAVLink_ekf_status_report_message(flags, 0.1, 0.1, 0.1, 0.05, 0.0)

    # ------------------------------------------------------------------ position (after the GPS fix)
    def global_position_int(self) -> Any:
        v = self.vehicle
        lat, lon, alt = v.lla()
        return S.MAVLink_global_position_int_message(
            self.clock.time_boot_ms,
            round(lat * 1e7),
            round(lon * 1e7),
            round(alt * 1000),
            round(v.u * 1000),
            _i16(v.vn * 100),
            _i16(v.ve * 100),
            _i16(-v.vu * 100),
            round(self._heading_deg() * 100) % 36000,
        )

    def local_position_ned(self) -> Any:
        v = self.vehicle
        tb = self.clock.time_boot_ms
        return S.MAVLink_local_position_ned_message(tb, v.n, v.e, -v.u, v.vn, v.ve, -v.vu)

    def attitude(self) -> Any:
        roll, pitch, yaw = self.vehicle.attitude()
        yaw = math.atan2(math.sin(yaw), math.cos(yaw))
        return S.MAVLink_attitude_message(self.clock.time_boot_ms, roll, pitch, yaw, 0.0, 0.0, 0.0)

    def gps_raw_int(self) -> Any:
        v = self.vehicle
        lat, lon, alt = v.lla()
        cog = round(math.degrees(math.atan2(v.ve, v.vn)) % 360 * 100) if v.speed_h_m_s > 0.2 else 65535
        return S.MAVLink_gps_raw_int_message(
            self.clock.time_usec,
            3,
            round(lat * 1e7),
            round(lon * 1e7),
            round(alt * 1000),
            121,
            200,
            round(v.speed_h_m_s * 100),
            cog,
            10,
        )

    def vfr_hud(self) -> Any:
        v = self.vehicle
        _, _, alt = v.lla()
        throttle = 0 if not v.armed or v.landed else 45
        return S.MAVLink_vfr_hud_message(
            v.speed_h_m_s, v.speed_h_m_s, round(self._heading_deg()) % 360, throttle, alt, v.vu
        )

    def _heading_deg(self) -> float:
        return math.degrees(self.vehicle.yaw_rad) % 360.0
