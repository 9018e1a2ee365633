"""What ArduCopter stores of an uploaded item, and how it reads it back.

Written from the firmware's own conversions, struct by struct: AP_Mission::mavlink_int_to_mission_cmd
-> Mission_Command -> mission_cmd_to_mavlink_int (plus sanity_check_params, MissionItemProtocol_Fence /
_Rally), and AP_Mission::convert_MISSION_ITEM_to_MISSION_ITEM_INT for the legacy float MISSION_ITEM.
An item goes in, the MAV_MISSION_RESULT and the item as the firmware would read it back come out.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from typing import Any

from pymavlink.dialects.v20 import ardupilotmega as mavlink

from .items import FENCE_COMMANDS, GLOBAL_FRAMES, TYPE_FENCE, TYPE_RALLY, WireItem, c_cast, f32

C = mavlink
_FLT_EPSILON = 2.0**-23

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
        cmd.p1 = c_cast(p[0], 16)  # delay s / pitch / options / ROI mode / gimbal id
    elif c == C.MAV_CMD_NAV_LOITER_UNLIM:
        cmd.p1 = c_cast(abs(p[2]), 16)
        cmd.loiter_ccw = p[2] < 0
    elif c == C.MAV_CMD_NAV_LOITER_TURNS:
        turns = f32(p[0])
        if 0 < turns < 1:
            turns = f32(turns * 256.0)
            cmd.type_bits |= 2
        cmd.p1 = c_cast(min(255.0, turns), 16)
        radius = abs(f32(p[2]))
        if radius <= 255:
            r8 = c_cast(radius, 8)
        else:
            r8 = c_cast(min(255.0, f32(radius * f32(0.1))), 8)
            cmd.type_bits |= 1
        cmd.p1 |= r8 << 8
        cmd.loiter_ccw = p[2] < 0
        cmd.loiter_xtrack = p[3] > 0
    elif c == C.MAV_CMD_NAV_LOITER_TIME:
        cmd.p1 = c_cast(p[0], 16)
        cmd.loiter_ccw = p[2] < 0
        cmd.loiter_xtrack = p[3] > 0
    elif c == C.MAV_CMD_NAV_LAND:
        cmd.p1 = c_cast(p[0], 16)
        if not math.isnan(p[3]):
            cmd.loiter_ccw = f32(p[3]) <= -_FLT_EPSILON  # is_negative()
    elif c == C.MAV_CMD_NAV_LOITER_TO_ALT:
        cmd.p1 = c_cast(abs(p[1]), 16)
        cmd.loiter_ccw = p[1] < 0
        cmd.loiter_xtrack = p[3] > 0
    elif c == C.MAV_CMD_NAV_PAYLOAD_PLACE:
        cmd.p1 = c_cast(f32(f32(p[0]) * 100.0), 16)  # max descent, cm
    elif c in (C.MAV_CMD_CONDITION_DELAY, C.MAV_CMD_CONDITION_DISTANCE):
        cmd.content = (f32(p[0]), 0.0, 0.0, 0.0)
    elif c == C.MAV_CMD_CONDITION_YAW:
        cmd.content = (f32(p[0]), f32(p[1]), float(c_cast(p[2], 8, True)), float(c_cast(p[3], 8)))
    elif c == C.MAV_CMD_DO_JUMP:
        cmd.content = (float(c_cast(p[0], 16)), float(c_cast(p[1], 16, True)), 0.0, 0.0)
    elif c == C.MAV_CMD_DO_CHANGE_SPEED:
        cmd.content = (float(c_cast(p[0], 8)), f32(p[1]), f32(p[2]), 0.0)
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
        cmd.alt_cm = c_cast(f32(f32(it.z) * 100.0), 24, True)  # int32 cm in a 24-bit field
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
            p[0] = f32(p[0] / 256.0)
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
        p[0] = f32(p1 * f32(0.01))
    else:
        p = list(cmd.content)
    frame, x, y, z = C.MAV_FRAME_GLOBAL, 0, 0, 0.0
    if c in AP_LOCATION_COMMANDS:
        x, y, z = cmd.lat, cmd.lng, f32(cmd.alt_cm * f32(0.01))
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
            p1 = float(c_cast(it.param1, 8))
        elif it.command != C.MAV_CMD_NAV_FENCE_RETURN_POINT:
            p1 = f32(it.param1)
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
            z=float(c_cast(it.z, 16, True)),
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


def ardupilot_float_xy(msg: Any) -> tuple[int, int]:
    """x / y of a legacy float MISSION_ITEM as convert_MISSION_ITEM_to_MISSION_ITEM_INT makes them:
    ``packet.x * 1.0e7f``, a float32 product, cast to int32 (so 47.3977419 degrees, float32
    47.39774322509766, becomes 473977440: the exact product 473977432.25 rounded to float32); the
    commands that keep x / y as they are get the plain cast. Call after :func:`ardupilot_float_result`
    accepted the message (latitude / longitude in range)."""
    if int(msg.command) in _AP_XY_AS_IS:
        return c_cast(msg.x, 32, True), c_cast(msg.y, 32, True)
    return c_cast(f32(f32(msg.x) * 1e7), 32, True), c_cast(f32(f32(msg.y) * 1e7), 32, True)


def ardupilot_stored(it: WireItem) -> WireItem:
    """What ArduCopter reads back of an item it accepts (ValueError naming the result otherwise)."""
    result, stored = ardupilot_store(it)
    if stored is None:
        raise ValueError(
            f"ArduPilot refuses item {it.seq} (command {it.command}): MAV_MISSION_RESULT {result}"
        )
    return stored

