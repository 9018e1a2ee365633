"""One vehicle's mode changes (when each firmware takes a mode, refuses it, and why) and the guided
position targets (SET_POSITION_TARGET_GLOBAL_INT) that ArduPilot GUIDED and PX4 OFFBOARD fly."""

from __future__ import annotations

import logging
import math
import time
from typing import TYPE_CHECKING, Any

from pymavlink.dialects.v20 import ardupilotmega as mavlink

from .flavors import Behaviour

if TYPE_CHECKING:
    from .autopilot import Autopilot

log = logging.getLogger("sitl_mock")
R = mavlink
_GLOBAL_INT_FRAMES = {
    mavlink.MAV_FRAME_GLOBAL_INT: mavlink.MAV_FRAME_GLOBAL,
    mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT: mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT,
    mavlink.MAV_FRAME_GLOBAL_TERRAIN_ALT_INT: mavlink.MAV_FRAME_GLOBAL_TERRAIN_ALT,
}
_TARGET_FRAMES = (
    mavlink.MAV_FRAME_GLOBAL,
    mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT,
    mavlink.MAV_FRAME_GLOBAL_TERRAIN_ALT,
)
_IGNORE_POSITION = (
    mavlink.POSITION_TARGET_TYPEMASK_X_IGNORE
    | mavlink.POSITION_TARGET_TYPEMASK_Y_IGNORE
    | mavlink.POSITION_TARGET_TYPEMASK_Z_IGNORE
)


class ModeControl:
    """Mode requests and guided setpoints of the vehicle ``ap``."""

    def __init__(self, ap: Autopilot) -> None:
        self.ap = ap
        self.flavor = ap.flavor
        self.last_setpoint_wall = -math.inf  # PX4 enters OFFBOARD only while setpoints stream

    def request(self, custom_mode: int, link: Any = None) -> int:
        """Switch mode if the firmware would; returns a MAV_RESULT."""
        v = self.ap.vehicle
        if custom_mode not in self.flavor.modes:
            return R.MAV_RESULT_FAILED
        b = self.flavor.behaviour(custom_mode)
        if b is Behaviour.AUTO:
            if len(v.items) <= v.first_seq:
                if self.flavor.is_px4 and v.armed:  # disarmed, PX4 takes the mode all the same
                    self.ap.statustext(mavlink.MAV_SEVERITY_CRITICAL, "Mode: No valid mission available")
                    return R.MAV_RESULT_TEMPORARILY_REJECTED  # as PX4's commander answers it
            elif (
                not self.flavor.is_px4
                and v.armed
                and v.landed
                and 0 <= v.seq < len(v.items)
                and v.items[v.seq].command != mavlink.MAV_CMD_NAV_TAKEOFF
            ):
                self.ap.statustext(mavlink.MAV_SEVERITY_CRITICAL, "Auto: Missing Takeoff Cmd")
                return R.MAV_RESULT_FAILED
        if (
            b is Behaviour.GUIDED
            and self.flavor.is_px4
            and time.monotonic() - self.last_setpoint_wall > 1.0
        ):
            self.ap.statustext(mavlink.MAV_SEVERITY_CRITICAL, "Switching to Offboard rejected: no setpoints")
            return R.MAV_RESULT_TEMPORARILY_REJECTED
        v.set_mode(custom_mode)
        return R.MAV_RESULT_ACCEPTED

    def set_mode_msg(self, link: Any, m: Any, now: float) -> None:
        """The SET_MODE message; ArduPilot answers it with a COMMAND_ACK carrying the message id."""
        result = self.request(m.custom_mode, link)
        self.ap.send(
            link,
            mavlink.MAVLink_command_ack_message(
                mavlink.MAVLINK_MSG_ID_SET_MODE, result, 0, 0, m.get_srcSystem(), m.get_srcComponent()
            ),
        )

    def set_position_target_global_int(self, link: Any, m: Any, now: float) -> None:
        self.last_setpoint_wall = now
        v = self.ap.vehicle
        if v.behaviour is not Behaviour.GUIDED or not v.armed:
            return  # both firmwares ignore position targets outside guided / offboard
        if m.type_mask & _IGNORE_POSITION:
            log.info(
                "SET_POSITION_TARGET_GLOBAL_INT without position (mask %d): velocity control is "
                "not simulated",
                m.type_mask,
            )
            return
        frame = _GLOBAL_INT_FRAMES.get(m.coordinate_frame, m.coordinate_frame)
        if frame not in _TARGET_FRAMES:
            return
        lat, lon = m.lat_int / 1e7, m.lon_int / 1e7
        if not (-90 <= lat <= 90 and -180 <= lon <= 180) or not math.isfinite(m.alt):
            return
        v.goto(v.target_from_global(frame, lat, lon, m.alt))
        if v.landed and v.target[2] > 0.5:
            v.landed = False
