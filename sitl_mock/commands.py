"""One vehicle's commands: COMMAND_LONG / COMMAND_INT, each answered with a COMMAND_ACK (and, for the
requests, the message asked for after it), as each firmware answers it.

MAV_CMD_SIM_STEP (:data:`MAV_CMD_SIM_STEP`, the first user command, 31010) is the mock's own: lockstep
stepping, see ``sitl_mock.clock`` and docs/runner.md "Lockstep".
"""

from __future__ import annotations

import logging
import math
from collections.abc import Callable
from typing import TYPE_CHECKING, Any

from pymavlink.dialects.v20 import ardupilotmega as mavlink

from .flavors import (
    AP_AUTO,
    AP_GUIDED,
    AP_LAND,
    AP_RTL,
    PX4_AUTO,
    PX4_AUTO_LAND,
    PX4_AUTO_LOITER,
    PX4_AUTO_MISSION,
    PX4_AUTO_RTL,
    PX4_AUTO_TAKEOFF,
    Behaviour,
    px4_mode,
)
from .links import Link
from .streams import param_int

if TYPE_CHECKING:
    from .autopilot import Autopilot

log = logging.getLogger("sitl_mock")

# PX4 takes a command addressed to all systems (target 0) only for these (its evaluate_target_ok).
_PX4_BROADCAST_COMMANDS = frozenset({mavlink.MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES,
                                     mavlink.MAV_CMD_REQUEST_PROTOCOL_VERSION})
R = mavlink  # MAV_RESULT_* and friends
FORCE_MAGIC = 21196  # param2 of ARM_DISARM that forces it
MAV_CMD_SIM_STEP = mavlink.MAV_CMD_USER_1
"""Lockstep stepping (COMMAND_LONG/INT, the first user-defined command id, 31010): param1 = simulated
time in seconds since boot to run to. See :meth:`Commands.cmd_sim_step` and ``sitl_mock.clock``."""

Handler = Callable[[Link, tuple[float, ...], "int | None", list[Any]], int]


class Commands:
    """The command handlers of the vehicle ``ap``."""

    def __init__(self, ap: Autopilot) -> None:
        self.ap = ap
        self.flavor = ap.flavor
        self.handled: dict[int, int] = {}  # command id -> how many were received
        C = mavlink
        streams = ap.streams
        self.handlers: dict[int, Handler] = {  # command id -> handler (public: tests stub some)
            C.MAV_CMD_COMPONENT_ARM_DISARM: self.cmd_arm,
            C.MAV_CMD_DO_SET_MODE: self.cmd_set_mode,
            C.MAV_CMD_NAV_TAKEOFF: self.cmd_takeoff,
            C.MAV_CMD_MISSION_START: self.cmd_mission_start,
            C.MAV_CMD_DO_SET_MISSION_CURRENT: self.cmd_set_current,
            C.MAV_CMD_DO_REPOSITION: self.cmd_reposition,
            C.MAV_CMD_NAV_RETURN_TO_LAUNCH: self.cmd_rtl,
            C.MAV_CMD_NAV_LAND: self.cmd_land,
            C.MAV_CMD_SET_MESSAGE_INTERVAL: lambda lk, p, frame, after: streams.set_message_interval(lk, p),
            C.MAV_CMD_GET_MESSAGE_INTERVAL: lambda lk, p, _, out: streams.get_message_interval(lk, p, out),
            C.MAV_CMD_REQUEST_MESSAGE: self.cmd_request_message,
            C.MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES: self.cmd_capabilities,
            C.MAV_CMD_GET_HOME_POSITION: self.cmd_home,
            C.MAV_CMD_DO_CHANGE_SPEED: self.cmd_change_speed,
            MAV_CMD_SIM_STEP: self.cmd_sim_step,
        }

    def command_long(self, link: Link, m: Any, now: float) -> None:
        p = (m.param1, m.param2, m.param3, m.param4, m.param5, m.param6, m.param7)
        self._command(link, m, m.command, p, frame=None)

    def command_int(self, link: Link, m: Any, now: float) -> None:
        p = (m.param1, m.param2, m.param3, m.param4, m.x / 1e7, m.y / 1e7, m.z)
        self._command(link, m, m.command, p, frame=m.frame)

    def _command(self, link: Link, m: Any, command: int, p: tuple[float, ...], frame: int | None) -> None:
        # (SIM_STEP is the mock's own: a broadcast one steps and answers on every vehicle)
        if self.ap.flavor.is_px4 and m.target_system == 0 and command not in _PX4_BROADCAST_COMMANDS \
                and command != MAV_CMD_SIM_STEP:
            return
        self.handled[command] = self.handled.get(command, 0) + 1
        log.debug("command %d %s from %d/%d", command, p, m.get_srcSystem(), m.get_srcComponent())
        handler = self.handlers.get(command)
        after: list[Any] = []
        result = R.MAV_RESULT_UNSUPPORTED if handler is None else handler(link, p, frame, after)
        param2 = self.ap.clock.time_boot_ms & 0x7FFFFFFF if command == MAV_CMD_SIM_STEP else 0
        ack = mavlink.MAVLink_command_ack_message(command, result, 0, param2, m.get_srcSystem(),
                                                  m.get_srcComponent())
        # The message a REQUEST_MESSAGE asked for: ArduPilot sends it after the ACK, PX4 before (the
        # mock does so for HEARTBEAT only, so far: its tests' ground station reads the ACK first).
        answer = [msg for msg in after if msg is not None]
        px4_first = self.ap.flavor.is_px4 and command == mavlink.MAV_CMD_REQUEST_MESSAGE and \
            param_int(p[0], -1) == 0
        for msg in ([*answer, ack] if px4_first else [ack, *answer]):
            self.ap.send(link, msg)

    def cmd_sim_step(self, link: Link, p: tuple[float, ...], frame: int | None, after: list[Any]) -> int:
        """MAV_CMD_SIM_STEP (lockstep only): run to simulated time param1 (seconds since boot, the
        clock of time_boot_ms; to the first physics step at or after it), at once. The telemetry of
        those steps is sent before the ACK, whose result_param2 is time_boot_ms after them. A target
        not ahead runs nothing (so a resent command does not step twice). DENIED when free-running,
        and for param1 < 0 or more than an hour ahead."""
        if not self.ap.clock.lockstep:
            return R.MAV_RESULT_DENIED
        target = p[0]
        if not (math.isfinite(target) and 0.0 <= target <= self.ap.clock.sim_s + 3600.0):
            return R.MAV_RESULT_DENIED
        self.ap.step_to(target)  # every vehicle of the mock, with their due heartbeats before the ACK
        return R.MAV_RESULT_ACCEPTED

    def cmd_arm(self, link: Link, p: tuple[float, ...], frame: int | None, after: list[Any]) -> int:
        v = self.ap.vehicle
        force = param_int(p[1], 0) == FORCE_MAGIC
        if p[0] >= 0.5:
            if v.armed:
                return R.MAV_RESULT_ACCEPTED
            if not force and (not v.gps_fix or v.home is None):
                if self.flavor.is_px4:
                    self.ap.statustext(mavlink.MAV_SEVERITY_CRITICAL, "Arming denied: No global position")
                    return R.MAV_RESULT_TEMPORARILY_REJECTED
                # checks run at arming time say "Arm:"; the periodic pre-arm report says "PreArm:"
                self.ap.statustext(mavlink.MAV_SEVERITY_CRITICAL, "Arm: Need Position Estimate")
                return R.MAV_RESULT_FAILED
            if (
                not force
                and not self.flavor.is_px4
                and v.behaviour in (Behaviour.AUTO, Behaviour.RTL, Behaviour.LAND)
            ):
                self.ap.statustext(mavlink.MAV_SEVERITY_CRITICAL, "Arm: Mode not armable")
                return R.MAV_RESULT_FAILED
            v.arm()
            return R.MAV_RESULT_ACCEPTED
        if not v.armed:
            return R.MAV_RESULT_ACCEPTED
        if not v.landed and not force:
            self.ap.statustext(mavlink.MAV_SEVERITY_CRITICAL, "Disarm: vehicle is in the air")
            return R.MAV_RESULT_TEMPORARILY_REJECTED if self.flavor.is_px4 else R.MAV_RESULT_FAILED
        v.disarm()
        return R.MAV_RESULT_ACCEPTED

    def cmd_set_mode(self, link: Link, p: tuple[float, ...], frame: int | None, after: list[Any]) -> int:
        if not math.isfinite(p[0]) or not math.isfinite(p[1]):
            return R.MAV_RESULT_DENIED
        if not (param_int(p[0], 0) & mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED):
            return R.MAV_RESULT_UNSUPPORTED  # only custom modes are meaningful for both firmwares
        if self.flavor.is_px4:
            sub = param_int(p[2], 0)
            main = param_int(p[1], 0)
            if main == PX4_AUTO and sub == 0:
                sub = PX4_AUTO_LOITER
            custom = px4_mode(main, sub if main == PX4_AUTO else 0)
        else:
            custom = param_int(p[1], -1)
        return self.ap.modes.request(custom, link)

    def cmd_takeoff(self, link: Link, p: tuple[float, ...], frame: int | None, after: list[Any]) -> int:
        v = self.ap.vehicle
        if self.flavor.is_px4:
            # PX4: param7 is AMSL; NaN means MIS_TAKEOFF_ALT
            alt_rel = p[6] - v.origin.alt_m if math.isfinite(p[6]) else v.takeoff_alt_default_m()
            # in the air too: PX4 switches to AUTO.TAKEOFF and climbs (or descends) to the new altitude
            v.set_mode(px4_mode(PX4_AUTO, PX4_AUTO_TAKEOFF))
            v.takeoff(max(alt_rel, 1.0))
            return R.MAV_RESULT_ACCEPTED
        # ArduCopter: a user takeoff needs an armed vehicle on the ground in a takeoff-capable mode
        if not v.armed or not v.landed or v.behaviour not in (Behaviour.GUIDED, Behaviour.HOLD):
            return R.MAV_RESULT_FAILED
        alt = p[6] if math.isfinite(p[6]) else 0.0
        if alt <= 0.0:
            return R.MAV_RESULT_FAILED
        v.takeoff(alt)
        return R.MAV_RESULT_ACCEPTED

    def cmd_mission_start(
        self, link: Link, p: tuple[float, ...], frame: int | None, after: list[Any]
    ) -> int:
        v = self.ap.vehicle
        if len(v.items) <= v.first_seq and self.flavor.is_px4:  # ArduCopter switches to AUTO all the same
            self.ap.statustext(mavlink.MAV_SEVERITY_CRITICAL, "Mission start denied! No valid mission")
            return R.MAV_RESULT_DENIED
        first = param_int(p[0], 0)
        if 0 < first < len(v.items):
            v.set_current(first)
        if self.flavor.is_px4:
            if not v.armed:
                res = self.cmd_arm(link, (1.0, 0.0, 0, 0, 0, 0, 0), None, after)
                if res != R.MAV_RESULT_ACCEPTED:
                    return res
            return self.ap.modes.request(px4_mode(PX4_AUTO, PX4_AUTO_MISSION), link)
        return self.ap.modes.request(AP_AUTO, link)

    def cmd_set_current(self, link: Link, p: tuple[float, ...], frame: int | None, after: list[Any]) -> int:
        v = self.ap.vehicle
        seq = param_int(p[0], -1)
        reset = param_int(p[1], 0) == 1
        if seq == -1:
            if reset:
                v.jump_counts = {}
            return R.MAV_RESULT_ACCEPTED
        if not v.set_current(seq, reset_jumps=reset):
            return R.MAV_RESULT_FAILED
        return R.MAV_RESULT_ACCEPTED

    def mission_set_current(self, link: Link, m: Any, now: float) -> None:
        """MISSION_SET_CURRENT (the message; the command is DO_SET_MISSION_CURRENT)."""
        if self.ap.vehicle.set_current(int(m.seq)):
            return  # the MISSION_CURRENT broadcast is the answer
        self.ap.statustext(mavlink.MAV_SEVERITY_CRITICAL, "WPM: WP CURR CMD: Not in list")

    def cmd_reposition(self, link: Link, p: tuple[float, ...], frame: int | None, after: list[Any]) -> int:
        v = self.ap.vehicle
        if not v.armed or v.landed:
            return R.MAV_RESULT_FAILED
        change_mode = bool(param_int(p[1], 0) & mavlink.MAV_DO_REPOSITION_FLAGS_CHANGE_MODE)
        guided_mode = px4_mode(PX4_AUTO, PX4_AUTO_LOITER) if self.flavor.is_px4 else AP_GUIDED
        if v.custom_mode != guided_mode:
            if not change_mode:
                return R.MAV_RESULT_DENIED
            v.set_mode(guided_mode)
        f = frame if frame is not None else mavlink.MAV_FRAME_GLOBAL
        v.goto(v.target_from_global(f, p[4], p[5], p[6]))
        v.target_speed_m_s = p[0] if math.isfinite(p[0]) and p[0] > 0 else None
        return R.MAV_RESULT_ACCEPTED

    def cmd_rtl(self, link: Link, p: tuple[float, ...], frame: int | None, after: list[Any]) -> int:
        mode = px4_mode(PX4_AUTO, PX4_AUTO_RTL) if self.flavor.is_px4 else AP_RTL
        return self.ap.modes.request(mode, link)

    def cmd_land(self, link: Link, p: tuple[float, ...], frame: int | None, after: list[Any]) -> int:
        mode = px4_mode(PX4_AUTO, PX4_AUTO_LAND) if self.flavor.is_px4 else AP_LAND
        return self.ap.modes.request(mode, link)

    def cmd_request_message(
        self, link: Link, p: tuple[float, ...], frame: int | None, after: list[Any]
    ) -> int:
        msg_id = param_int(p[0], -1)
        if msg_id == mavlink.MAVLINK_MSG_ID_AUTOPILOT_VERSION:
            after.append(self.ap.telemetry.autopilot_version())
            return R.MAV_RESULT_ACCEPTED
        if msg_id == mavlink.MAVLINK_MSG_ID_HEARTBEAT:
            after.append(self.ap.telemetry.heartbeat())
            return R.MAV_RESULT_ACCEPTED
        name = self.ap.streams.stream_name(msg_id)
        if name is None:
            return self.flavor.unknown_request_result
        msg = self.ap.telemetry.message(name)
        if msg is None:  # e.g. HOME_POSITION before home exists: ArduPilot accepts and sends nothing
            return (
                self.flavor.home_request_before_home if name == "HOME_POSITION" else R.MAV_RESULT_FAILED
            )
        after.append(msg)
        return R.MAV_RESULT_ACCEPTED

    def cmd_capabilities(self, link: Link, p: tuple[float, ...], frame: int | None, after: list[Any]) -> int:
        after.append(self.ap.telemetry.autopilot_version())
        return R.MAV_RESULT_ACCEPTED

    def cmd_home(self, link: Link, p: tuple[float, ...], frame: int | None, after: list[Any]) -> int:
        msg = self.ap.telemetry.home_position()
        if msg is None:
            return R.MAV_RESULT_FAILED
        after.append(msg)
        return R.MAV_RESULT_ACCEPTED

    def cmd_change_speed(self, link: Link, p: tuple[float, ...], frame: int | None, after: list[Any]) -> int:
        speed = p[1]
        if not math.isfinite(speed) or speed <= 0 or speed > 50:
            return R.MAV_RESULT_DENIED
        kind = param_int(p[0], 1)
        v = self.ap.vehicle
        if kind == 2:
            v.climb_override_m_s = speed
        elif kind == 3:
            v.descent_override_m_s = speed
        else:
            v.speed_override_m_s = speed
            v.target_speed_m_s = None
        return R.MAV_RESULT_ACCEPTED

