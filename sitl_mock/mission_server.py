"""The vehicle side of the MAVLink mission microservice, for mission, fence and rally plans.

Follows https://mavlink.io/en/services/mission.html and, where the firmwares differ, what they do
(checked against ArduPilot ``libraries/GCS_MAVLink/MissionItemProtocol.cpp`` and PX4
``src/modules/mavlink/mavlink_mission.cpp``):

upload     MISSION_COUNT -> [vehicle] MISSION_REQUEST_INT(seq) (ArduPilot: legacy MISSION_REQUEST)
           -> MISSION_ITEM_INT(seq) ... -> [vehicle] MISSION_ACK. The vehicle drives: it re-requests
           the expected item after ``upload_retry_s`` (ArduPilot 1 s, PX4 250 ms) and gives up after
           ``upload_timeout_s`` without an item (ArduPilot 8 s, acking OPERATION_CANCELLED; PX4 5 s,
           only a STATUSTEXT). A wrong seq: ArduPilot acks INVALID_SEQUENCE and goes on, PX4 ignores it.
download   MISSION_REQUEST_LIST -> MISSION_COUNT -> MISSION_REQUEST_INT(seq) -> MISSION_ITEM_INT ...
           -> [GCS] MISSION_ACK. A legacy MISSION_REQUEST gets a float MISSION_ITEM.
clear      MISSION_CLEAR_ALL(type; 255 = all) -> MISSION_ACK.
partial    MISSION_WRITE_PARTIAL_LIST(start, end) (ArduPilot only) replaces items start..end.

Atomic replace, in both flavours: items are collected in a transfer buffer and become the vehicle's
plan only when the last one is in and every item was valid. A failed, cancelled or timed-out upload
leaves the previous plan exactly as it was (real ArduPilot writes items into the live mission as
they arrive; PX4 double-buffers - here both double-buffer).

All protocol timers are wall-clock time (the GCS on the other end lives in wall time).
"""

from __future__ import annotations

import logging
import math
import struct
import zlib
from collections.abc import Callable
from dataclasses import dataclass, field, replace
from typing import Any

from pymavlink.dialects.v20 import ardupilotmega as mavlink

from .dialect import MissionAck, MissionCount
from .flavors import Flavor

log = logging.getLogger("sitl_mock.mission")

TYPE_MISSION, TYPE_FENCE, TYPE_RALLY, TYPE_ALL = 0, 1, 2, 255
PLAN_TYPES = (TYPE_MISSION, TYPE_FENCE, TYPE_RALLY)

GLOBAL_FRAMES = frozenset(
    {
        mavlink.MAV_FRAME_GLOBAL,
        mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT,
        mavlink.MAV_FRAME_GLOBAL_TERRAIN_ALT,
        mavlink.MAV_FRAME_GLOBAL_INT,
        mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT,
        mavlink.MAV_FRAME_GLOBAL_TERRAIN_ALT_INT,
    }
)

C = mavlink
# The fence commands (what else each firmware takes is in its store function below).
FENCE_COMMANDS = frozenset(
    {
        C.MAV_CMD_NAV_FENCE_RETURN_POINT,
        C.MAV_CMD_NAV_FENCE_POLYGON_VERTEX_INCLUSION,
        C.MAV_CMD_NAV_FENCE_POLYGON_VERTEX_EXCLUSION,
        C.MAV_CMD_NAV_FENCE_CIRCLE_INCLUSION,
        C.MAV_CMD_NAV_FENCE_CIRCLE_EXCLUSION,
    }
)


@dataclass(frozen=True)
class WireItem:
    """One stored plan item, as MISSION_ITEM_INT fields. For global frames ``x``/``y`` are degE7."""

    seq: int
    frame: int
    command: int
    current: int = 0
    autocontinue: int = 1
    param1: float = 0.0
    param2: float = 0.0
    param3: float = 0.0
    param4: float = 0.0
    x: int = 0
    y: int = 0
    z: float = 0.0
    mission_type: int = TYPE_MISSION

    @property
    def is_global(self) -> bool:
        return self.frame in GLOBAL_FRAMES

    def lat_lon_deg(self) -> tuple[float, float]:
        return self.x / 1e7, self.y / 1e7

    def crc_bytes(self) -> bytes:
        # x / y as their low 32 bits: the same bytes as int32 for every stored item, and an item a
        # handler has not refused yet can never make the plan id raise (struct.error mid-transfer)
        return struct.pack(
            "<HHB4fIIf",
            self.command,
            self.frame,
            self.autocontinue,
            self.param1,
            self.param2,
            self.param3,
            self.param4,
            self.x & 0xFFFFFFFF,
            self.y & 0xFFFFFFFF,
            self.z,
        )


# ---------------------------------------------------------------------------------------------------
# What the firmwares store. Written from the firmwares' own conversions, struct by struct:
# ArduPilot AP_Mission::mavlink_int_to_mission_cmd -> Mission_Command -> mission_cmd_to_mavlink_int
# (plus sanity_check_params, MissionItemProtocol_Fence / _Rally), PX4
# MavlinkMissionManager::parse_mavlink_mission_item -> mission_item_s -> format_mavlink_mission_item.
# An item goes in, the MAV_MISSION_RESULT and the item as the firmware would read it back come out.

_F32 = struct.Struct("<f")
_FLT_EPSILON = 2.0**-23


def _f32(x: float) -> float:
    """A C float (what a float field or a float multiply keeps)."""
    return _F32.unpack(_F32.pack(x))[0] if math.isfinite(x) else x


def _cast(x: float, bits: int, signed: bool = False) -> int:
    """A C cast from float to an integer type as x86-64 code does it: cvttss2si to int32 (NaN and
    out-of-range give INT32_MIN), then the low ``bits`` bits."""
    v = int(x) if math.isfinite(x) and -(2.0**31) <= x < 2.0**31 else -(2**31)  # int(): toward zero
    v &= (1 << bits) - 1
    if signed and v >= 1 << (bits - 1):
        v -= 1 << bits
    return v


# ArduPilot: AP_Mission::stored_in_location (the commands that keep a Location)
AP_LOCATION_COMMANDS = frozenset(
    {
        C.MAV_CMD_NAV_WAYPOINT,
        C.MAV_CMD_NAV_LOITER_UNLIM,
        C.MAV_CMD_NAV_LOITER_TURNS,
        C.MAV_CMD_NAV_LOITER_TIME,
        C.MAV_CMD_NAV_LAND,
        C.MAV_CMD_NAV_TAKEOFF,
        C.MAV_CMD_NAV_CONTINUE_AND_CHANGE_ALT,
        C.MAV_CMD_NAV_LOITER_TO_ALT,
        C.MAV_CMD_NAV_SPLINE_WAYPOINT,
        C.MAV_CMD_NAV_GUIDED_ENABLE,
        C.MAV_CMD_DO_SET_HOME,
        C.MAV_CMD_DO_LAND_START,
        C.MAV_CMD_DO_GO_AROUND,
        C.MAV_CMD_DO_SET_ROI_LOCATION,
        C.MAV_CMD_DO_SET_ROI,
        C.MAV_CMD_NAV_VTOL_TAKEOFF,
        C.MAV_CMD_NAV_VTOL_LAND,
        C.MAV_CMD_NAV_PAYLOAD_PLACE,
    }
)
# sanity_check_params: which params may be NaN (1-based); every other NaN is INVALID_PARAMn
_AP_NAN_OK = {
    C.MAV_CMD_NAV_WAYPOINT: {4},
    C.MAV_CMD_NAV_LOITER_UNLIM: {4},
    C.MAV_CMD_NAV_LAND: {4},
    C.MAV_CMD_NAV_TAKEOFF: {4},
    C.MAV_CMD_NAV_VTOL_TAKEOFF: {4},
    C.MAV_CMD_NAV_VTOL_LAND: {3, 4},
}
_AP_INVALID_PARAM = (
    C.MAV_MISSION_INVALID_PARAM1,
    C.MAV_MISSION_INVALID_PARAM2,
    C.MAV_MISSION_INVALID_PARAM3,
    C.MAV_MISSION_INVALID_PARAM4,
)
_AP_LOCATION_FRAMES = {
    C.MAV_FRAME_MISSION: (False, False),  # (relative_alt, terrain_alt)
    C.MAV_FRAME_GLOBAL: (False, False),
    C.MAV_FRAME_GLOBAL_INT: (False, False),
    C.MAV_FRAME_GLOBAL_RELATIVE_ALT: (True, False),
    C.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT: (True, False),
    C.MAV_FRAME_GLOBAL_TERRAIN_ALT: (True, True),
    C.MAV_FRAME_GLOBAL_TERRAIN_ALT_INT: (True, True),
}


@dataclass
class ApCommand:
    """AP_Mission::Mission_Command as a Copter build fills it: the uint16 ``p1``, the command's packed
    ``content`` (already in its storage types) and the Location with its flag bits."""

    id: int
    p1: int = 0
    content: tuple[float, ...] = (0.0, 0.0, 0.0, 0.0)
    lat: int = 0
    lng: int = 0
    alt_cm: int = 0
    relative_alt: bool = False
    terrain_alt: bool = False
    loiter_ccw: bool = False
    loiter_xtrack: bool = False
    type_bits: int = 0


def _ap_to_cmd(it: WireItem) -> tuple[int, ApCommand | None]:
    """mavlink_int_to_mission_cmd, for the commands a Copter mission can hold."""
    p = (it.param1, it.param2, it.param3, it.param4)
    nan_ok = _AP_NAN_OK.get(it.command, set())
    for k, v in enumerate(p):
        if (math.isnan(v) and k + 1 not in nan_ok) or math.isinf(v):
            return _AP_INVALID_PARAM[k], None
    cmd = ApCommand(it.command)
    c = it.command
    if c in (
        C.MAV_CMD_NAV_WAYPOINT,
        C.MAV_CMD_NAV_TAKEOFF,
        C.MAV_CMD_NAV_SPLINE_WAYPOINT,
        C.MAV_CMD_NAV_VTOL_LAND,
        C.MAV_CMD_DO_SET_ROI,
        C.MAV_CMD_DO_SET_ROI_LOCATION,
        C.MAV_CMD_DO_SET_ROI_NONE,
    ):
        cmd.p1 = _cast(p[0], 16)  # delay s / pitch / options / ROI mode / gimbal id
    elif c == C.MAV_CMD_NAV_LOITER_UNLIM:
        cmd.p1 = _cast(abs(p[2]), 16)
        cmd.loiter_ccw = p[2] < 0
    elif c == C.MAV_CMD_NAV_LOITER_TURNS:
        turns = _f32(p[0])
        if 0 < turns < 1:
            turns = _f32(turns * 256.0)
            cmd.type_bits |= 2
        cmd.p1 = _cast(min(255.0, turns), 16)
        radius = abs(_f32(p[2]))
        if radius <= 255:
            r8 = _cast(radius, 8)
        else:
            r8 = _cast(min(255.0, _f32(radius * _f32(0.1))), 8)
            cmd.type_bits |= 1
        cmd.p1 |= r8 << 8
        cmd.loiter_ccw = p[2] < 0
        cmd.loiter_xtrack = p[3] > 0
    elif c == C.MAV_CMD_NAV_LOITER_TIME:
        cmd.p1 = _cast(p[0], 16)
        cmd.loiter_ccw = p[2] < 0
        cmd.loiter_xtrack = p[3] > 0
    elif c == C.MAV_CMD_NAV_LAND:
        cmd.p1 = _cast(p[0], 16)
        if not math.isnan(p[3]):
            cmd.loiter_ccw = _f32(p[3]) <= -_FLT_EPSILON  # is_negative()
    elif c == C.MAV_CMD_NAV_LOITER_TO_ALT:
        cmd.p1 = _cast(abs(p[1]), 16)
        cmd.loiter_ccw = p[1] < 0
        cmd.loiter_xtrack = p[3] > 0
    elif c == C.MAV_CMD_NAV_PAYLOAD_PLACE:
        cmd.p1 = _cast(_f32(_f32(p[0]) * 100.0), 16)  # max descent, cm
    elif c in (C.MAV_CMD_CONDITION_DELAY, C.MAV_CMD_CONDITION_DISTANCE):
        cmd.content = (_f32(p[0]), 0.0, 0.0, 0.0)
    elif c == C.MAV_CMD_CONDITION_YAW:
        cmd.content = (_f32(p[0]), _f32(p[1]), float(_cast(p[2], 8, True)), float(_cast(p[3], 8)))
    elif c == C.MAV_CMD_DO_JUMP:
        cmd.content = (float(_cast(p[0], 16)), float(_cast(p[1], 16, True)), 0.0, 0.0)
    elif c == C.MAV_CMD_DO_CHANGE_SPEED:
        cmd.content = (float(_cast(p[0], 8)), _f32(p[1]), _f32(p[2]), 0.0)
    elif c in (C.MAV_CMD_NAV_RETURN_TO_LAUNCH, C.MAV_CMD_DO_LAND_START, C.MAV_CMD_NAV_VTOL_TAKEOFF):
        pass
    else:
        return C.MAV_MISSION_UNSUPPORTED, None
    if c in AP_LOCATION_COMMANDS:
        if not -900000000 <= it.x <= 900000000:
            return C.MAV_MISSION_INVALID_PARAM5_X, None
        if not -1800000000 <= it.y <= 1800000000:
            return C.MAV_MISSION_INVALID_PARAM6_Y, None
        if math.isnan(it.z) or abs(it.z) >= 83000:  # LOCATION_ALT_MAX_M
            return C.MAV_MISSION_INVALID_PARAM7, None
        if it.frame not in _AP_LOCATION_FRAMES:
            return C.MAV_MISSION_UNSUPPORTED_FRAME, None
        cmd.lat, cmd.lng = it.x, it.y
        cmd.alt_cm = _cast(_f32(_f32(it.z) * 100.0), 24, True)  # int32 cm in a 24-bit field
        cmd.relative_alt, cmd.terrain_alt = _AP_LOCATION_FRAMES[it.frame]
    return C.MAV_MISSION_ACCEPTED, cmd


def _ap_to_item(cmd: ApCommand, it: WireItem) -> WireItem:
    """mission_cmd_to_mavlink_int: the packet starts zeroed with autocontinue 1."""
    p = [0.0, 0.0, 0.0, 0.0]
    c, p1 = cmd.id, cmd.p1
    if c in (
        C.MAV_CMD_NAV_WAYPOINT,
        C.MAV_CMD_NAV_TAKEOFF,
        C.MAV_CMD_NAV_SPLINE_WAYPOINT,
        C.MAV_CMD_NAV_VTOL_LAND,
        C.MAV_CMD_DO_SET_ROI,
        C.MAV_CMD_DO_SET_ROI_LOCATION,
        C.MAV_CMD_DO_SET_ROI_NONE,
    ):
        p[0] = float(p1)
    elif c == C.MAV_CMD_NAV_LOITER_UNLIM:
        p[2] = -float(p1) if cmd.loiter_ccw else float(p1)
    elif c == C.MAV_CMD_NAV_LOITER_TURNS:
        p[0] = float(p1 & 0xFF)
        p[2] = float(p1 >> 8)
        if cmd.loiter_ccw:
            p[2] = -p[2]
        if cmd.type_bits & 1:
            p[2] *= 10
        if cmd.type_bits & 2:
            p[0] = _f32(p[0] / 256.0)
        p[3] = float(cmd.loiter_xtrack)
    elif c == C.MAV_CMD_NAV_LOITER_TIME:
        p[0] = float(p1)
        p[2] = -1.0 if cmd.loiter_ccw else 1.0
        p[3] = float(cmd.loiter_xtrack)
    elif c == C.MAV_CMD_NAV_LAND:
        p[0] = float(p1)
        p[3] = -1.0 if cmd.loiter_ccw else 1.0
    elif c == C.MAV_CMD_NAV_LOITER_TO_ALT:
        p[1] = -float(p1) if cmd.loiter_ccw else float(p1)
        p[3] = float(cmd.loiter_xtrack)
    elif c == C.MAV_CMD_NAV_PAYLOAD_PLACE:
        p[0] = _f32(p1 * _f32(0.01))
    else:
        p = list(cmd.content)
    frame, x, y, z = C.MAV_FRAME_GLOBAL, 0, 0, 0.0
    if c in AP_LOCATION_COMMANDS:
        x, y, z = cmd.lat, cmd.lng, _f32(cmd.alt_cm * _f32(0.01))
        frame = C.MAV_FRAME_GLOBAL_RELATIVE_ALT if cmd.relative_alt else C.MAV_FRAME_GLOBAL
        if cmd.terrain_alt:
            frame = C.MAV_FRAME_GLOBAL_TERRAIN_ALT
    return replace(
        it,
        frame=frame,
        current=0,
        autocontinue=1,
        param1=p[0],
        param2=p[1],
        param3=p[2],
        param4=p[3],
        x=x,
        y=y,
        z=z,
    )


_AP_FENCE_FRAMES = frozenset(GLOBAL_FRAMES)
_AP_RALLY_FRAMES = {
    C.MAV_FRAME_GLOBAL: C.MAV_FRAME_GLOBAL,
    C.MAV_FRAME_GLOBAL_INT: C.MAV_FRAME_GLOBAL,
    C.MAV_FRAME_GLOBAL_RELATIVE_ALT: C.MAV_FRAME_GLOBAL_RELATIVE_ALT,
    C.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT: C.MAV_FRAME_GLOBAL_RELATIVE_ALT,
    C.MAV_FRAME_GLOBAL_TERRAIN_ALT: C.MAV_FRAME_GLOBAL_TERRAIN_ALT,
    C.MAV_FRAME_GLOBAL_TERRAIN_ALT_INT: C.MAV_FRAME_GLOBAL_TERRAIN_ALT,
}


def ardupilot_store(it: WireItem, count: int | None = None) -> tuple[int, WireItem | None]:
    """ArduCopter's answer to one uploaded item and what it reads back. ``count`` is the upload's item
    count (a DO_JUMP must land inside it)."""
    if it.mission_type == TYPE_FENCE:
        # MissionItemProtocol_Fence: AC_PolyFenceItem keeps type, lat/lon and a uint8 count or a float
        # radius; the packet it answers with starts zeroed (frame 0, autocontinue 0, z 0)
        if it.frame not in _AP_FENCE_FRAMES:
            return C.MAV_MISSION_UNSUPPORTED_FRAME, None
        if it.command not in FENCE_COMMANDS:
            return C.MAV_MISSION_UNSUPPORTED, None
        p1 = 0.0
        if it.command in (
            C.MAV_CMD_NAV_FENCE_POLYGON_VERTEX_INCLUSION,
            C.MAV_CMD_NAV_FENCE_POLYGON_VERTEX_EXCLUSION,
        ):
            if it.param1 > 255:
                return C.MAV_MISSION_INVALID_PARAM1, None
            p1 = float(_cast(it.param1, 8))
        elif it.command != C.MAV_CMD_NAV_FENCE_RETURN_POINT:
            p1 = _f32(it.param1)
        return C.MAV_MISSION_ACCEPTED, replace(
            it,
            frame=C.MAV_FRAME_GLOBAL,
            current=0,
            autocontinue=0,
            param1=p1,
            param2=0.0,
            param3=0.0,
            param4=0.0,
            z=0.0,
        )
    if it.mission_type == TYPE_RALLY:
        # MissionItemProtocol_Rally: RallyLocation keeps lat/lon, int16 metres and the altitude frame
        if it.command != C.MAV_CMD_NAV_RALLY_POINT:
            return C.MAV_MISSION_UNSUPPORTED, None
        if not -900000000 <= it.x <= 900000000:
            return C.MAV_MISSION_INVALID_PARAM5_X, None
        if not -1800000000 <= it.y <= 1800000000:
            return C.MAV_MISSION_INVALID_PARAM6_Y, None
        if not -32768 <= it.z <= 32767:
            return C.MAV_MISSION_INVALID_PARAM7, None
        if it.frame not in _AP_RALLY_FRAMES:
            return C.MAV_MISSION_UNSUPPORTED_FRAME, None
        return C.MAV_MISSION_ACCEPTED, replace(
            it,
            frame=_AP_RALLY_FRAMES[it.frame],
            current=0,
            autocontinue=0,
            param1=0.0,
            param2=0.0,
            param3=0.0,
            param4=0.0,
            z=float(_cast(it.z, 16, True)),
        )
    result, cmd = _ap_to_cmd(it)
    if cmd is None:
        return result, None
    if cmd.id == C.MAV_CMD_DO_JUMP and count is not None:
        target = int(cmd.content[0])
        if target == 0 or target >= count:  # MissionItemProtocol_Waypoints::append_item
            return C.MAV_MISSION_ERROR, None
    return result, _ap_to_item(cmd, it)


# AP_Mission::convert_MISSION_ITEM_to_MISSION_ITEM_INT: these keep x / y as they are, every other
# command's x / y must be a latitude / longitude in degrees (check_lat / check_lng) to be scaled by 1e7
_AP_XY_AS_IS = frozenset(
    {
        C.MAV_CMD_DO_DIGICAM_CONTROL,
        C.MAV_CMD_DO_DIGICAM_CONFIGURE,
        C.MAV_CMD_NAV_ATTITUDE_TIME,
        C.MAV_CMD_DO_GIMBAL_MANAGER_PITCHYAW,
    }
)


def ardupilot_float_result(msg: Any) -> int:
    """ArduPilot's answer to the float MISSION_ITEM's conversion, before the item itself is checked:
    x = 1e30 is INVALID_PARAM5_X (NaN too: fabsf(NaN) <= 90 is false), whatever the frame."""
    if int(msg.command) in _AP_XY_AS_IS:
        return C.MAV_MISSION_ACCEPTED
    if not abs(msg.x) <= 90.0:
        return C.MAV_MISSION_INVALID_PARAM5_X
    if not abs(msg.y) <= 180.0:
        return C.MAV_MISSION_INVALID_PARAM6_Y
    return C.MAV_MISSION_ACCEPTED


def ardupilot_stored(it: WireItem) -> WireItem:
    """What ArduCopter reads back of an item it accepts (ValueError naming the result otherwise)."""
    result, stored = ardupilot_store(it)
    if stored is None:
        raise ValueError(
            f"ArduPilot refuses item {it.seq} (command {it.command}): MAV_MISSION_RESULT {result}"
        )
    return stored


# PX4: mission_item_s keeps float params[7] in a union with the navigation fields:
# [0] time_inside / circle_radius, [1] acceptance_radius, [2] loiter_radius, [3] yaw (radians),
# [6] altitude; lat/lon are doubles; the flags are bits (frame 4, autocontinue 1, ...).
_PX4_GLOBAL_FRAMES = {
    C.MAV_FRAME_GLOBAL: False,  # -> altitude_is_relative
    C.MAV_FRAME_GLOBAL_INT: False,
    C.MAV_FRAME_GLOBAL_RELATIVE_ALT: True,
    C.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT: True,
}
# frame MAV_FRAME_MISSION commands parse_mavlink_mission_item takes (params copied as they are)
_PX4_MISSION_FRAME_COMMANDS = frozenset(
    {
        C.MAV_CMD_DO_JUMP,
        C.MAV_CMD_DO_SET_ROI,
        C.MAV_CMD_DO_CHANGE_SPEED,
        C.MAV_CMD_DO_SET_HOME,
        C.MAV_CMD_DO_LAND_START,
        C.MAV_CMD_NAV_DELAY,
        C.MAV_CMD_NAV_RETURN_TO_LAUNCH,
        C.MAV_CMD_DO_SET_ROI_NONE,
        C.MAV_CMD_CONDITION_DELAY,
        C.MAV_CMD_CONDITION_DISTANCE,
        C.MAV_CMD_DO_VTOL_TRANSITION,
        C.MAV_CMD_DO_SET_CAM_TRIGG_DIST,
    }
)
_PX4_GLOBAL_COMMANDS = frozenset(
    {
        C.MAV_CMD_NAV_WAYPOINT,
        C.MAV_CMD_NAV_LOITER_UNLIM,
        C.MAV_CMD_NAV_LOITER_TIME,
        C.MAV_CMD_NAV_LAND,
        C.MAV_CMD_NAV_TAKEOFF,
        C.MAV_CMD_NAV_LOITER_TO_ALT,
        C.MAV_CMD_DO_SET_ROI,
        C.MAV_CMD_DO_SET_ROI_LOCATION,
        C.MAV_CMD_NAV_VTOL_TAKEOFF,
        C.MAV_CMD_NAV_VTOL_LAND,
        C.MAV_CMD_NAV_FENCE_POLYGON_VERTEX_INCLUSION,
        C.MAV_CMD_NAV_FENCE_POLYGON_VERTEX_EXCLUSION,
        C.MAV_CMD_NAV_FENCE_CIRCLE_INCLUSION,
        C.MAV_CMD_NAV_FENCE_CIRCLE_EXCLUSION,
        C.MAV_CMD_NAV_FENCE_RETURN_POINT,
        C.MAV_CMD_NAV_RALLY_POINT,
    }
)
_PLAIN_FRAME = {
    C.MAV_FRAME_GLOBAL_INT: C.MAV_FRAME_GLOBAL,
    C.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT: C.MAV_FRAME_GLOBAL_RELATIVE_ALT,
}
_PI_F = _f32(math.pi)
_TWO_PI_F = _f32(2 * math.pi)


def _px4_radians_wrapped(deg: float) -> float:
    r = _f32(_f32(deg) * _f32(_PI_F / _f32(180.0)))  # math::radians in float
    if math.isfinite(r) and not 0.0 <= r < _TWO_PI_F:  # wrap_2pi
        r = _f32(r - _f32(_TWO_PI_F * math.floor(_f32(r * _f32(1.0 / _TWO_PI_F)))))
    return r


def _px4_degrees(rad: float) -> float:
    return _f32(rad * _f32(_f32(180.0) / _PI_F))


def px4_store(it: WireItem, int_mode: bool = True) -> tuple[int, WireItem | None]:
    """PX4's answer to one uploaded item and what it reads back (MISSION_ITEM_INT when ``int_mode``)."""
    params = [0.0] * 7
    nav = it.command
    lat = lon = 0.0
    relative = xtrack = force_heading = False
    jump_index = jump_repeat = u16 = 0
    p = (it.param1, it.param2, it.param3, it.param4)
    if it.frame in _PX4_GLOBAL_FRAMES and (
        int_mode or it.frame in (C.MAV_FRAME_GLOBAL, C.MAV_FRAME_GLOBAL_RELATIVE_ALT)
    ):
        if nav not in _PX4_GLOBAL_COMMANDS:
            return C.MAV_MISSION_UNSUPPORTED, None
        lat, lon = it.x * 1e-7, it.y * 1e-7
        params[6] = _f32(it.z)
        relative = _PX4_GLOBAL_FRAMES[it.frame]
        if nav == C.MAV_CMD_NAV_WAYPOINT:
            params[0], params[1], params[3] = _f32(p[0]), _f32(p[1]), _px4_radians_wrapped(p[3])
        elif nav == C.MAV_CMD_NAV_LOITER_UNLIM:
            params[2], params[3] = _f32(p[2]), _px4_radians_wrapped(p[3])
        elif nav == C.MAV_CMD_NAV_LOITER_TIME:
            params[0], params[2] = _f32(p[0]), _f32(p[2])
            force_heading, xtrack = p[1] > 0, p[3] > 0
            params[3] = _px4_radians_wrapped(p[3])
        elif nav == C.MAV_CMD_NAV_LAND:
            params[3] = _px4_radians_wrapped(p[3])
            u16 = _cast(p[1], 16)  # land_precision
        elif nav in (C.MAV_CMD_NAV_TAKEOFF, C.MAV_CMD_NAV_VTOL_TAKEOFF, C.MAV_CMD_NAV_VTOL_LAND):
            params[3] = _px4_radians_wrapped(p[3])
        elif nav == C.MAV_CMD_NAV_LOITER_TO_ALT:
            force_heading, xtrack = p[0] > 0, p[3] > 0
            params[2] = _f32(p[1])
        elif nav == C.MAV_CMD_DO_SET_ROI:
            if _cast(p[0], 32, True) != C.MAV_ROI_LOCATION:
                return C.MAV_MISSION_INVALID_PARAM1, None
            params[0] = float(C.MAV_ROI_LOCATION)
        elif nav in (
            C.MAV_CMD_NAV_FENCE_POLYGON_VERTEX_INCLUSION,
            C.MAV_CMD_NAV_FENCE_POLYGON_VERTEX_EXCLUSION,
        ):
            u16 = _cast(_f32(_f32(p[0]) + 0.5), 16)  # vertex_count
        elif nav in (C.MAV_CMD_NAV_FENCE_CIRCLE_INCLUSION, C.MAV_CMD_NAV_FENCE_CIRCLE_EXCLUSION):
            params[0] = _f32(p[0])  # circle_radius
        frame = it.frame
    elif it.frame == C.MAV_FRAME_MISSION:
        if nav not in _PX4_MISSION_FRAME_COMMANDS:
            return C.MAV_MISSION_UNSUPPORTED, None
        params = [_f32(v) for v in p] + [_f32(float(it.x)), _f32(float(it.y)), _f32(it.z)]
        if nav == C.MAV_CMD_DO_JUMP:
            jump_index, jump_repeat = _cast(p[0], 16, True), _cast(p[1], 16)
        elif nav == C.MAV_CMD_DO_SET_ROI and _cast(p[0], 32, True) not in (
            C.MAV_ROI_NONE,
            C.MAV_ROI_WPNEXT,
            C.MAV_ROI_WPINDEX,
        ):
            return C.MAV_MISSION_INVALID_PARAM1, None
        frame = C.MAV_FRAME_MISSION
    else:
        return C.MAV_MISSION_UNSUPPORTED_FRAME, None
    autocontinue = it.autocontinue & 1
    fence_cmds = FENCE_COMMANDS
    if it.mission_type == TYPE_MISSION and (nav in fence_cmds or nav == C.MAV_CMD_NAV_RALLY_POINT):
        return C.MAV_MISSION_ERROR, None  # "check that we don't get a wrong item"
    if it.mission_type == TYPE_FENCE:
        # mission_fence_point_s: lat, lon, alt, vertex count or radius, command, frame; read back into
        # a zeroed mission_item_s, so the frame comes back absolute and autocontinue 0
        if nav in (
            C.MAV_CMD_NAV_FENCE_POLYGON_VERTEX_INCLUSION,
            C.MAV_CMD_NAV_FENCE_POLYGON_VERTEX_EXCLUSION,
        ):
            if u16 < 3:
                return C.MAV_MISSION_ERROR, None  # "Fence: too few vertices"
            out_p1 = float(u16)
        else:
            out_p1 = params[0] if nav != C.MAV_CMD_NAV_FENCE_RETURN_POINT else 0.0
        gframe = C.MAV_FRAME_GLOBAL_INT if int_mode else C.MAV_FRAME_GLOBAL
        return C.MAV_MISSION_ACCEPTED, replace(
            it,
            frame=gframe,
            current=0,
            autocontinue=0,
            param1=out_p1,
            param2=0.0,
            param3=0.0,
            param4=0.0,
            x=round(lat * 1e7),
            y=round(lon * 1e7),
            z=params[6],
        )
    # format_mavlink_mission_item
    if frame == C.MAV_FRAME_MISSION:
        out = list(params[:4])
        if nav == C.MAV_CMD_DO_JUMP:
            out[0], out[1] = float(jump_index), float(jump_repeat)
        return C.MAV_MISSION_ACCEPTED, replace(
            it,
            frame=frame,
            current=0,
            autocontinue=autocontinue,
            param1=out[0],
            param2=out[1],
            param3=out[2],
            param4=out[3],
            x=round(params[4]),
            y=round(params[5]),
            z=params[6],
        )
    out = [0.0, 0.0, 0.0, 0.0]
    if nav == C.MAV_CMD_NAV_WAYPOINT:
        out = [params[0], params[1], 0.0, _px4_degrees(params[3])]
    elif nav == C.MAV_CMD_NAV_LOITER_UNLIM:
        out = [0.0, 0.0, params[2], _px4_degrees(params[3])]
    elif nav == C.MAV_CMD_NAV_LOITER_TIME:
        out = [params[0], float(force_heading), params[2], float(xtrack)]
    elif nav == C.MAV_CMD_NAV_LAND:
        out = [0.0, float(u16), 0.0, _px4_degrees(params[3])]
    elif nav in (C.MAV_CMD_NAV_TAKEOFF, C.MAV_CMD_NAV_VTOL_TAKEOFF, C.MAV_CMD_NAV_VTOL_LAND):
        out = [0.0, 0.0, 0.0, _px4_degrees(params[3])]
    elif nav == C.MAV_CMD_NAV_LOITER_TO_ALT:
        out = [float(force_heading), params[2], 0.0, float(xtrack)]
    if int_mode:
        gframe = C.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT if relative else C.MAV_FRAME_GLOBAL_INT
    else:
        gframe = C.MAV_FRAME_GLOBAL_RELATIVE_ALT if relative else C.MAV_FRAME_GLOBAL
    return C.MAV_MISSION_ACCEPTED, replace(
        it,
        frame=gframe,
        current=0,
        autocontinue=autocontinue,
        param1=out[0],
        param2=out[1],
        param3=out[2],
        param4=out[3],
        x=round(lat * 1e7),
        y=round(lon * 1e7),
        z=params[6],
    )


def px4_stored(it: WireItem) -> WireItem:
    """What PX4 reads back of an item it accepts (ValueError naming the result otherwise)."""
    result, stored = px4_store(it)
    if stored is None:
        raise ValueError(f"PX4 refuses item {it.seq} (command {it.command}): MAV_MISSION_RESULT {result}")
    return stored


@dataclass
class Plan:
    items: list[WireItem] = field(default_factory=list)
    opaque_id: int = 0  # CRC32 of the items; 0 for an empty plan (what PX4 reports)


def plan_id(items: list[WireItem]) -> int:
    """The ArduPilot flavour's plan id: a CRC32 over the stored items (ArduPilot's own support for
    opaque_id depends on its version; PX4's is :func:`px4_item_crc`)."""
    crc = 0
    for it in items:
        crc = zlib.crc32(it.crc_bytes(), crc)
    return crc & 0xFFFFFFFF if items else 0


_PX4_CRC_ITEM_INT = struct.Struct("<BHB4fiif")
_PX4_CRC_ITEM_FLOAT = struct.Struct("<BHB7f")


def px4_item_crc(msg: Any, is_int: bool, crc: int) -> int:
    """PX4's plan id, one received item further (MavlinkMissionManager::crc32_for_mission_item): over
    the item *as received*, not as stored, frame, command and autocontinue then param1..4, x, y, z as
    float32s, packed; MISSION_ITEM_INT's x / y are their int32 bits, as PX4 decodes every item as a
    float MISSION_ITEM. The CRC is NuttX's crc32part: zlib's without the pre- and post-inversion."""
    fields = (msg.frame & 0xFF, msg.command & 0xFFFF, msg.autocontinue & 0xFF, msg.param1, msg.param2,
              msg.param3, msg.param4, msg.x, msg.y, msg.z)
    data = (_PX4_CRC_ITEM_INT if is_int else _PX4_CRC_ITEM_FLOAT).pack(*fields)
    return zlib.crc32(data, crc ^ 0xFFFFFFFF) ^ 0xFFFFFFFF


@dataclass
class Transfer:
    owner: tuple[int, int, int]  # (link id, sysid, compid)
    link: Any
    mission_type: int
    first: int
    last: int  # inclusive
    count: int  # size of the resulting plan
    expected: int
    partial: bool
    started_wall: float
    last_rx_wall: float
    last_req_wall: float
    use_int: bool
    items: dict[int, WireItem] = field(default_factory=dict)
    requests_sent: int = 0
    crc: int = 0  # PX4: its plan id so far, over the items received in order (px4_item_crc)


Sender = Callable[[Any, Any], None]


class MissionServer:
    """Stores the three plans and runs transfers. ``send(link, msg)`` puts a message on one link."""

    def __init__(
        self,
        flavor: Flavor,
        send: Sender,
        *,
        capacity: int = 650,
        fence_capacity: int = 100,
        rally_capacity: int = 20,
        home_item: Callable[[], WireItem | None] | None = None,
        on_commit: Callable[[int, Plan], None] | None = None,
        statustext: Callable[[int, str], None] | None = None,
        current_seq: Callable[[], int] | None = None,
        upload_timeout_s: float | None = None,
        upload_retry_s: float | None = None,
        sysid: int = 1,
        compid: int = 1,
    ) -> None:
        self.flavor = flavor
        self._send = send
        self.capacity = {TYPE_MISSION: capacity, TYPE_FENCE: fence_capacity, TYPE_RALLY: rally_capacity}
        self.plans: dict[int, Plan] = {t: Plan() for t in PLAN_TYPES}
        self._home_item = home_item or (lambda: None)
        self._on_commit = on_commit or (lambda t, p: None)
        self._statustext = statustext or (lambda sev, text: None)
        self._current_seq = current_seq or (lambda: 0)
        self.upload_timeout_s = flavor.upload_timeout_s if upload_timeout_s is None else upload_timeout_s
        self.upload_retry_s = flavor.upload_retry_s if upload_retry_s is None else upload_retry_s
        self.sysid, self.compid = sysid, compid
        # ArduPilot runs one protocol object per plan type; PX4 one state machine for all.
        self.transfers: dict[int, Transfer] = {}
        self._px4_int_mode = True
        self._px4_sendlist: tuple[tuple[int, int, int], int] | None = None
        self._px4_sendlist_rx = 0.0  # when the open download's partner last asked for something
        self._px4_next_seq = 0  # PX4's _transfer_seq of a download
        self._px4_last_done: tuple[tuple[int, int, int], int, int] | None = None
        self.stats = {
            "uploads_accepted": 0,
            "uploads_failed": 0,
            "uploads_timed_out": 0,
            "requests_sent": 0,
            "items_served": 0,
        }
        if flavor.home_at_seq0:
            self.plans[TYPE_MISSION] = Plan()

    # ----------------------------------------------------------------- helpers
    def _slot(self, mission_type: int) -> int:
        return mission_type if not self.flavor.is_px4 else -1

    def _active(self, mission_type: int) -> Transfer | None:
        return self.transfers.get(self._slot(mission_type))

    def _ack(
        self, link: Any, sysid: int, compid: int, result: int, mission_type: int, opaque_id: int = 0
    ) -> None:
        """MISSION_ACK; an accepted upload carries the new plan's id in opaque_id (0 otherwise)."""
        self._send(link, MissionAck(sysid, compid, result, mission_type, opaque_id))

    def item_count(self, mission_type: int) -> int:
        n = len(self.plans[mission_type].items)
        if mission_type == TYPE_MISSION and self.flavor.home_at_seq0:
            # ArduPilot: item 0 is home and always counted once home exists
            return max(n, 1) if self._home_item() is not None else n
        return n

    def plan_id(self, mission_type: int) -> int:
        """The stored plan's id (a CRC32 of its items; 0 for an empty plan), as PX4 does it."""
        return self.plans[mission_type].opaque_id if mission_type in self.plans else 0

    def max_items(self, mission_type: int) -> int:
        if mission_type == TYPE_MISSION and self.flavor.home_at_seq0 and self._home_item() is None:
            return 0  # ArduPilot before its home is known ("Only 0 items are supported", seen)
        return self.capacity[mission_type]

    def stored_item(self, mission_type: int, seq: int) -> WireItem | None:
        if mission_type == TYPE_MISSION and self.flavor.home_at_seq0 and seq == 0:
            return self._home_item()
        items = self.plans[mission_type].items
        return items[seq] if 0 <= seq < len(items) else None

    @staticmethod
    def _owner(link: Any, msg: Any) -> tuple[int, int, int]:
        return (link.id, msg.get_srcSystem(), msg.get_srcComponent())

    # ----------------------------------------------------------------- validation
    def store(
        self, it: WireItem, count: int | None = None, int_mode: bool = True
    ) -> tuple[int, WireItem | None]:
        """The firmware's MAV_MISSION_RESULT for one item and the item as it then reads back."""
        if self.flavor.is_px4:
            return px4_store(it, int_mode)
        return ardupilot_store(it, count)

    def validate(self, it: WireItem) -> int:
        """MAV_MISSION_RESULT for one item, in the order the firmware checks it."""
        return self.store(it)[0]

    # ----------------------------------------------------------------- upload
    def handle_count(self, link: Any, msg: Any, now: float) -> None:
        mtype = getattr(msg, "mission_type", 0)
        sysid, compid = msg.get_srcSystem(), msg.get_srcComponent()
        if mtype not in PLAN_TYPES:
            self._ack(link, sysid, compid, mavlink.MAV_MISSION_UNSUPPORTED, mtype)
            return
        owner = self._owner(link, msg)
        active = self._active(mtype)
        if active is not None:
            if active.owner != owner:
                self._statustext(mavlink.MAV_SEVERITY_WARNING, "Mission upload busy")
                self._ack(link, sysid, compid, self.flavor.busy_result, mtype)
                return
            if (
                self.flavor.is_px4
                and active.expected == active.first
                and active.count == msg.count
                and active.mission_type == mtype
            ):
                # PX4: our first MISSION_REQUEST was probably lost; ask again
                self._request(active, now)
                return
            self.transfers.pop(self._slot(mtype), None)  # the same GCS restarts its upload
        if self.flavor.is_px4 and self._px4_sendlist is not None:
            if now - self._px4_sendlist_rx < self.PX4_SENDLIST_TIMEOUT_S:
                # PX4 (seen on its SITL): a download still open, e.g. its final ACK lost, makes every
                # MISSION_COUNT draw ERROR until the download times out
                self._statustext(mavlink.MAV_SEVERITY_CRITICAL, "WPM: IGN MISSION_COUNT: Busy")
                self._ack(link, sysid, compid, mavlink.MAV_MISSION_ERROR, mtype)
                return
            self._px4_sendlist = None
        if msg.count > self.max_items(mtype):
            self._ack(link, sysid, compid, mavlink.MAV_MISSION_NO_SPACE, mtype)
            if not self.flavor.is_px4:  # PX4 says nothing (a PX4_DEBUG line only)
                self._statustext(
                    mavlink.MAV_SEVERITY_WARNING, f"Only {self.max_items(mtype)} items are supported"
                )
            return
        if msg.count == 0:
            self._commit(mtype, [])
            self._ack(link, sysid, compid, mavlink.MAV_MISSION_ACCEPTED, mtype)
            return
        t = Transfer(
            owner=owner,
            link=link,
            mission_type=mtype,
            first=0,
            last=msg.count - 1,
            count=msg.count,
            expected=0,
            partial=False,
            started_wall=now,
            last_rx_wall=now,
            last_req_wall=now,
            use_int=not self.flavor.legacy_upload_request,
        )
        if self.flavor.is_px4:
            t.use_int = self._px4_int_mode
        self.transfers[self._slot(mtype)] = t
        self._request(t, now)

    def handle_write_partial(self, link: Any, msg: Any, now: float) -> None:
        mtype = getattr(msg, "mission_type", 0)
        sysid, compid = msg.get_srcSystem(), msg.get_srcComponent()
        if not self.flavor.partial_write:
            return  # PX4 has no handler for MISSION_WRITE_PARTIAL_LIST: it is ignored
        if mtype not in PLAN_TYPES:
            self._ack(link, sysid, compid, mavlink.MAV_MISSION_UNSUPPORTED, mtype)
            return
        active = self._active(mtype)
        if active is not None and active.owner != self._owner(link, msg):
            self._ack(link, sysid, compid, self.flavor.busy_result, mtype)
            return
        n = self.item_count(mtype)
        start, end = msg.start_index, msg.end_index
        if start < 0 or end < start or start > n or end > n:
            self._statustext(mavlink.MAV_SEVERITY_WARNING, "Flight plan update rejected")
            self._ack(link, sysid, compid, mavlink.MAV_MISSION_ERROR, mtype)
            return
        count = max(n, end + 1)
        if count > self.max_items(mtype):
            self._ack(link, sysid, compid, mavlink.MAV_MISSION_NO_SPACE, mtype)
            return
        t = Transfer(
            owner=self._owner(link, msg),
            link=link,
            mission_type=mtype,
            first=start,
            last=end,
            count=count,
            expected=start,
            partial=True,
            started_wall=now,
            last_rx_wall=now,
            last_req_wall=now,
            use_int=not self.flavor.legacy_upload_request,
        )
        self.transfers[self._slot(mtype)] = t
        self._request(t, now)

    def _request(self, t: Transfer, now: float) -> None:
        sysid, compid = t.owner[1], t.owner[2]
        if t.use_int:
            m = mavlink.MAVLink_mission_request_int_message(sysid, compid, t.expected, t.mission_type)
        else:
            m = mavlink.MAVLink_mission_request_message(sysid, compid, t.expected, t.mission_type)
        t.last_req_wall = now
        t.requests_sent += 1
        self.stats["requests_sent"] += 1
        self._send(t.link, m)

    def handle_item(self, link: Any, msg: Any, now: float, is_int: bool) -> None:
        mtype = getattr(msg, "mission_type", 0)
        sysid, compid = msg.get_srcSystem(), msg.get_srcComponent()
        t = self._active(mtype)
        if self.flavor.is_px4:
            self._px4_int_mode = is_int
        if t is None or t.mission_type != mtype:
            if not self.flavor.is_px4:
                return  # ArduPilot: no upload in progress on this link -> ignored
            done = self._px4_last_done
            if done is not None and done == (self._owner(link, msg), mtype, msg.seq + 1):
                # PX4: the last item again - our ACCEPTED was lost; say it again
                self._ack(link, sysid, compid, mavlink.MAV_MISSION_ACCEPTED, mtype, self.plan_id(mtype))
                return
            self._statustext(mavlink.MAV_SEVERITY_CRITICAL, "IGN MISSION_ITEM: No transfer")
            self._ack(link, sysid, compid, mavlink.MAV_MISSION_ERROR, mtype)
            return
        if t.owner != self._owner(link, msg):
            self._ack(link, sysid, compid, self.flavor.busy_result, mtype)
            return
        if msg.seq != t.expected:
            if self.flavor.is_px4:
                return  # PX4: ignore; the retry timer re-requests the expected one
            self._ack(link, sysid, compid, mavlink.MAV_MISSION_INVALID_SEQUENCE, mtype)
            return
        result = C.MAV_MISSION_ACCEPTED
        if not is_int and not self.flavor.is_px4:
            result = ardupilot_float_result(msg)
        if result == C.MAV_MISSION_ACCEPTED:
            item = self._to_wire(msg, is_int, mtype)
            # ArduPilot validates seq 0 like any item (replace_item -> mavlink_int_to_mission_cmd) before
            # it stores it; reading it back always answers the vehicle's own home (stored_item)
            result, stored = self.store(item, t.count, t.use_int)
        if result != mavlink.MAV_MISSION_ACCEPTED:
            self.transfers.pop(self._slot(mtype), None)
            self.stats["uploads_failed"] += 1
            self._statustext(mavlink.MAV_SEVERITY_WARNING, f"Mission item {msg.seq} rejected ({result})")
            self._ack(link, sysid, compid, result, mtype)
            return
        assert stored is not None
        t.items[item.seq] = stored
        if self.flavor.is_px4:
            t.crc = px4_item_crc(msg, is_int, t.crc)
        t.last_rx_wall = now
        t.expected += 1
        if t.expected > t.last:
            self.transfers.pop(self._slot(mtype), None)
            if t.partial:
                items = list(self.plans[mtype].items)
                if mtype == TYPE_MISSION and self.flavor.home_at_seq0 and not items:
                    home = self._home_item()
                    items = [home] if home is not None else []
                while len(items) < t.count:
                    items.append(t.items[len(items)])
                for seq, it in t.items.items():
                    items[seq] = it
            else:
                items = [t.items[s] for s in range(t.count)]
            self._commit(mtype, items, t.crc if self.flavor.is_px4 else None)
            self.stats["uploads_accepted"] += 1
            self._px4_last_done = (t.owner, mtype, t.count)
            self._ack(link, sysid, compid, mavlink.MAV_MISSION_ACCEPTED, mtype, self.plan_id(mtype))
            return
        self._request(t, now)

    def _to_wire(self, msg: Any, is_int: bool, mtype: int) -> WireItem:
        frame = int(msg.frame)
        x, y = msg.x, msg.y
        if frame in GLOBAL_FRAMES:
            if is_int:
                xi, yi = int(x), int(y)
            else:  # degrees -> degE7; beyond int32 (x = 1e30) as INT32_MAX like NaN, never a bigger int
                xi = round(x * 1e7) if abs(x) < 214.7 else 2**31 - 1
                yi = round(y * 1e7) if abs(y) < 214.7 else 2**31 - 1
        elif is_int:
            xi, yi = int(x), int(y)
        elif self.flavor.is_px4:
            xi = int(x) if abs(x) < 2**31 else 0
            yi = int(y) if abs(y) < 2**31 else 0
        else:  # ArduPilot: C's float -> int32 (INT32_MIN beyond, x86)
            xi, yi = _cast(x, 32, True), _cast(y, 32, True)
        return WireItem(
            seq=int(msg.seq),
            frame=frame,
            command=int(msg.command),
            current=int(msg.current),
            autocontinue=int(msg.autocontinue),
            param1=float(msg.param1),
            param2=float(msg.param2),
            param3=float(msg.param3),
            param4=float(msg.param4),
            x=xi,
            y=yi,
            z=float(msg.z),
            mission_type=mtype,
        )

    def _commit(self, mtype: int, items: list[WireItem], opaque_id: int | None = None) -> None:
        items = [replace(it, seq=i, current=0, mission_type=mtype) for i, it in enumerate(items)]
        plan = Plan(items=items, opaque_id=plan_id(items) if opaque_id is None else opaque_id)
        self.plans[mtype] = plan
        self._on_commit(mtype, plan)

    def handle_ack(self, link: Any, msg: Any, now: float) -> None:
        """A GCS's MISSION_ACK: ends a download; OPERATION_CANCELLED (or any error) from the uploading
        GCS cancels its upload, leaving the stored plan untouched."""
        mtype = getattr(msg, "mission_type", 0)
        t = self._active(mtype)
        if t is not None and t.owner == self._owner(link, msg) and t.mission_type == mtype:
            if msg.type == mavlink.MAV_MISSION_UNSUPPORTED and self.flavor.is_px4:
                t.use_int = not t.use_int  # PX4: the GCS can't do this request type; switch
                self._request(t, now)
                return
            if msg.type != mavlink.MAV_MISSION_ACCEPTED:
                self.transfers.pop(self._slot(mtype), None)
                self.stats["uploads_failed"] += 1
                log.info("upload of type %d cancelled by the GCS (%d)", mtype, msg.type)
            return
        if self._px4_sendlist is not None and self._px4_sendlist[0] == self._owner(link, msg):
            self._px4_sendlist = None

    # ----------------------------------------------------------------- download
    def handle_request_list(self, link: Any, msg: Any, now: float) -> None:
        mtype = getattr(msg, "mission_type", 0)
        sysid, compid = msg.get_srcSystem(), msg.get_srcComponent()
        if mtype not in PLAN_TYPES:
            self._ack(link, sysid, compid, mavlink.MAV_MISSION_UNSUPPORTED, mtype)
            return
        active = self._active(mtype)
        if active is not None:
            if self.flavor.is_px4:
                self._statustext(
                    mavlink.MAV_SEVERITY_INFO, "Mission download request ignored, already active"
                )
                return
            self._ack(link, sysid, compid, mavlink.MAV_MISSION_DENIED, mtype)
            return
        if self.flavor.is_px4:
            self._px4_sendlist = (self._owner(link, msg), mtype)
            self._px4_sendlist_rx = now
            self._px4_next_seq = 0
        self._send(link, MissionCount(sysid, compid, self.item_count(mtype), mtype, self.plan_id(mtype)))

    def handle_request(self, link: Any, msg: Any, now: float, is_int: bool) -> None:
        mtype = getattr(msg, "mission_type", 0)
        sysid, compid = msg.get_srcSystem(), msg.get_srcComponent()
        if mtype not in PLAN_TYPES:
            self._ack(link, sysid, compid, mavlink.MAV_MISSION_UNSUPPORTED, mtype)
            return
        if self._active(mtype) is not None:
            if not self.flavor.is_px4:
                self._ack(link, sysid, compid, mavlink.MAV_MISSION_DENIED, mtype)
            return
        if self.flavor.is_px4:
            self._px4_int_mode = is_int
            if self._px4_sendlist is None or self._px4_sendlist != (self._owner(link, msg), mtype):
                return  # PX4 answers only the partner of a download it started
            self._px4_sendlist_rx = now
            # handle_mission_request_both: only the next seq or the last one again; any other request
            # aborts the download (a GCS that skips ahead or goes back must start over)
            if msg.seq == self._px4_next_seq and msg.seq < self.item_count(mtype):
                self._px4_next_seq += 1
            elif msg.seq != self._px4_next_seq - 1:
                self._px4_sendlist = None
                self._ack(link, sysid, compid, mavlink.MAV_MISSION_ERROR, mtype)
                self._statustext(mavlink.MAV_SEVERITY_CRITICAL, "WPM: REJ. CMD: Req. WP was unexpected")
                return
        it = self.stored_item(mtype, msg.seq)
        if it is None:
            if self.flavor.is_px4:
                self._px4_sendlist = None
                self._ack(link, sysid, compid, mavlink.MAV_MISSION_ERROR, mtype)
            else:
                self._ack(link, sysid, compid, mavlink.MAV_MISSION_INVALID_SEQUENCE, mtype)
            return
        current = 1 if (mtype == TYPE_MISSION and msg.seq == self._current_seq()) else 0
        frame = it.frame
        self.stats["items_served"] += 1
        if is_int:
            out = mavlink.MAVLink_mission_item_int_message(
                sysid,
                compid,
                msg.seq,
                it.frame,
                it.command,
                current,
                it.autocontinue,
                it.param1,
                it.param2,
                it.param3,
                it.param4,
                it.x,
                it.y,
                it.z,
                mtype,
            )
        else:
            x, y = (it.x / 1e7, it.y / 1e7) if it.is_global else (float(it.x), float(it.y))
            if self.flavor.is_px4:  # format_mavlink_mission_item: plain frames outside int mode
                frame = _PLAIN_FRAME.get(frame, frame)
            out = mavlink.MAVLink_mission_item_message(
                sysid,
                compid,
                msg.seq,
                frame,
                it.command,
                current,
                it.autocontinue,
                it.param1,
                it.param2,
                it.param3,
                it.param4,
                x,
                y,
                it.z,
                mtype,
            )
        self._send(link, out)

    # ----------------------------------------------------------------- clear
    def handle_clear_all(self, link: Any, msg: Any, now: float) -> None:
        mtype = getattr(msg, "mission_type", 0)
        sysid, compid = msg.get_srcSystem(), msg.get_srcComponent()
        types = PLAN_TYPES if mtype == TYPE_ALL else (mtype,)
        if mtype != TYPE_ALL and mtype not in PLAN_TYPES:
            self._ack(link, sysid, compid, mavlink.MAV_MISSION_UNSUPPORTED, mtype)
            return
        if any(self._active(t) is not None for t in types):
            if self.flavor.is_px4:
                self._statustext(mavlink.MAV_SEVERITY_CRITICAL, "WPM: IGN CLEAR CMD: Busy")
                return
            self._ack(link, sysid, compid, mavlink.MAV_MISSION_ERROR, mtype)
            return
        for t in types:
            self._commit(t, [])
        self._ack(link, sysid, compid, mavlink.MAV_MISSION_ACCEPTED, mtype)

    # ----------------------------------------------------------------- timers
    #: an open PX4 download with no request for this long is closed ("Operation timeout"): the real PX4
    #: SITL at speed-up 10 closed one 1.7 s after the last request (and answered MISSION_COUNT with
    #: ERROR, "WPM: IGN MISSION_COUNT: Busy", until then)
    PX4_SENDLIST_TIMEOUT_S = 2.0

    def update(self, now: float) -> None:
        if self._px4_sendlist is not None and now - self._px4_sendlist_rx > self.PX4_SENDLIST_TIMEOUT_S:
            self._px4_sendlist = None
            self._statustext(mavlink.MAV_SEVERITY_CRITICAL, "Operation timeout")
        for slot, t in list(self.transfers.items()):
            if now - t.last_rx_wall > self.upload_timeout_s:
                self.transfers.pop(slot, None)
                self.stats["uploads_timed_out"] += 1
                if self.flavor.cancel_ack_on_timeout:
                    self._ack(
                        t.link,
                        t.owner[1],
                        t.owner[2],
                        mavlink.MAV_MISSION_OPERATION_CANCELLED,
                        t.mission_type,
                    )
                else:
                    self._statustext(mavlink.MAV_SEVERITY_CRITICAL, "Operation timeout")
                continue
            if now - t.last_req_wall > self.upload_retry_s:
                self._request(t, now)

    def abort(self, link: Any, msg: Any) -> None:
        """A handler failed on ``msg``: end the sender's transfers and tell it MISSION_ACK(ERROR)."""
        owner = self._owner(link, msg)
        for slot, t in list(self.transfers.items()):
            if t.owner == owner:
                self.transfers.pop(slot, None)
                self.stats["uploads_failed"] += 1
        if self._px4_sendlist is not None and self._px4_sendlist[0] == owner:
            self._px4_sendlist = None
        mtype = getattr(msg, "mission_type", 0)
        self._ack(link, owner[1], owner[2], mavlink.MAV_MISSION_ERROR, mtype if mtype in PLAN_TYPES else 0)

    def drop_link(self, link_id: int) -> None:
        """A TCP client went away or a UDP peer was forgotten: its transfers end (the stored plan stays)."""
        for slot, t in list(self.transfers.items()):
            if t.owner[0] == link_id:
                self.transfers.pop(slot, None)
        if self._px4_sendlist is not None and self._px4_sendlist[0][0] == link_id:
            self._px4_sendlist = None
