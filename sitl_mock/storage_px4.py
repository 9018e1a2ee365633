"""What PX4 stores of an uploaded item, how it reads it back, and its plan id.

Written from MavlinkMissionManager::parse_mavlink_mission_item -> mission_item_s ->
format_mavlink_mission_item (src/modules/mavlink/mavlink_mission.cpp) and crc32_for_mission_item.
An item goes in, the MAV_MISSION_RESULT and the item as the firmware would read it back come out.
"""

from __future__ import annotations

import math
import struct
import zlib
from dataclasses import replace
from typing import Any

from pymavlink.dialects.v20 import ardupilotmega as mavlink

from .items import FENCE_COMMANDS, GLOBAL_FRAMES, TYPE_FENCE, TYPE_MISSION, WireItem, c_cast, f32

C = mavlink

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
# format_mavlink_mission_item picks the frame's form by the link's mode, not by how the item came
PLAIN_FRAME = {
    C.MAV_FRAME_GLOBAL_INT: C.MAV_FRAME_GLOBAL,
    C.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT: C.MAV_FRAME_GLOBAL_RELATIVE_ALT,
}
INT_FRAME = {plain: int_frame for int_frame, plain in PLAIN_FRAME.items()}
_PI_F = f32(math.pi)
_TWO_PI_F = f32(2 * math.pi)


def _px4_radians_wrapped(deg: float) -> float:
    r = f32(f32(deg) * f32(_PI_F / f32(180.0)))  # math::radians in float
    if math.isfinite(r) and not 0.0 <= r < _TWO_PI_F:  # wrap_2pi
        r = f32(r - f32(_TWO_PI_F * math.floor(f32(r * f32(1.0 / _TWO_PI_F)))))
    return r


def _px4_degrees(rad: float) -> float:
    return f32(rad * f32(f32(180.0) / _PI_F))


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
        params[6] = f32(it.z)
        relative = _PX4_GLOBAL_FRAMES[it.frame]
        if nav == C.MAV_CMD_NAV_WAYPOINT:
            params[0], params[1], params[3] = f32(p[0]), f32(p[1]), _px4_radians_wrapped(p[3])
        elif nav == C.MAV_CMD_NAV_LOITER_UNLIM:
            params[2], params[3] = f32(p[2]), _px4_radians_wrapped(p[3])
        elif nav == C.MAV_CMD_NAV_LOITER_TIME:
            params[0], params[2] = f32(p[0]), f32(p[2])
            force_heading, xtrack = p[1] > 0, p[3] > 0
            params[3] = _px4_radians_wrapped(p[3])
        elif nav == C.MAV_CMD_NAV_LAND:
            params[3] = _px4_radians_wrapped(p[3])
            u16 = c_cast(p[1], 16)  # land_precision
        elif nav in (C.MAV_CMD_NAV_TAKEOFF, C.MAV_CMD_NAV_VTOL_TAKEOFF, C.MAV_CMD_NAV_VTOL_LAND):
            params[3] = _px4_radians_wrapped(p[3])
        elif nav == C.MAV_CMD_NAV_LOITER_TO_ALT:
            force_heading, xtrack = p[0] > 0, p[3] > 0
            params[2] = f32(p[1])
        elif nav == C.MAV_CMD_DO_SET_ROI:
            if c_cast(p[0], 32, True) != C.MAV_ROI_LOCATION:
                return C.MAV_MISSION_INVALID_PARAM1, None
            params[0] = float(C.MAV_ROI_LOCATION)
        elif nav in (
            C.MAV_CMD_NAV_FENCE_POLYGON_VERTEX_INCLUSION,
            C.MAV_CMD_NAV_FENCE_POLYGON_VERTEX_EXCLUSION,
        ):
            u16 = c_cast(f32(f32(p[0]) + 0.5), 16)  # vertex_count
        elif nav in (C.MAV_CMD_NAV_FENCE_CIRCLE_INCLUSION, C.MAV_CMD_NAV_FENCE_CIRCLE_EXCLUSION):
            params[0] = f32(p[0])  # circle_radius
        frame = it.frame
    elif it.frame == C.MAV_FRAME_MISSION:
        if nav not in _PX4_MISSION_FRAME_COMMANDS:
            return C.MAV_MISSION_UNSUPPORTED, None
        params = [f32(v) for v in p] + [f32(float(it.x)), f32(float(it.y)), f32(it.z)]
        if nav == C.MAV_CMD_DO_JUMP:
            jump_index, jump_repeat = c_cast(p[0], 16, True), c_cast(p[1], 16)
        elif nav == C.MAV_CMD_DO_SET_ROI and c_cast(p[0], 32, True) not in (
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


def px4_float_xy(msg: Any) -> tuple[int, int]:
    """x / y of a legacy float MISSION_ITEM as PX4 keeps them, in degE7: a global frame's position is
    stored as the double of the float (mission_item_s lat / lon) and read back rounded (47.3977419
    degrees, float32 47.39774322509766, becomes 473977432); beyond int32 (x = 1e30) as INT32_MAX like
    NaN, never a bigger int. Other frames keep the float's integer part."""
    if int(msg.frame) in GLOBAL_FRAMES:
        xi = round(msg.x * 1e7) if abs(msg.x) < 214.7 else 2**31 - 1
        yi = round(msg.y * 1e7) if abs(msg.y) < 214.7 else 2**31 - 1
        return xi, yi
    return (int(msg.x) if abs(msg.x) < 2**31 else 0), (int(msg.y) if abs(msg.y) < 2**31 else 0)


def px4_stored(it: WireItem) -> WireItem:
    """What PX4 reads back of an item it accepts (ValueError naming the result otherwise)."""
    result, stored = px4_store(it)
    if stored is None:
        raise ValueError(f"PX4 refuses item {it.seq} (command {it.command}): MAV_MISSION_RESULT {result}")
    return stored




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

