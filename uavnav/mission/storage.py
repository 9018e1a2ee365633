"""What each autopilot stores of a mission item: the rules a read-back is checked against, as data.

An autopilot does not keep MISSION_ITEM_INT messages; it converts each item into its own storage record
and converts that back when asked. So a read-back differs from what was sent in ways that depend on the
firmware and the command: fields dropped (read back as a fixed value), rounded (whole seconds, whole
centimetres, float32 via radians), or rewritten (frame, autocontinue). :data:`RULES` holds, per
:class:`~uavnav.mission.mission.Flavour` and per (mission_type, command), what comes back;
:func:`stored_item` applies it to an item, so ``stored_item(sent) == read-back`` for a healthy upload.

Sources: ArduPilot (ArduCopter 4.7) ``AP_Mission::mavlink_int_to_mission_cmd`` /
``mission_cmd_to_mavlink_int`` and ``sanity_check_params`` (libraries/AP_Mission/AP_Mission.cpp), the
packed ``Mission_Command`` (AP_Mission.h), ``MissionItemProtocol_Fence`` / ``MissionItemProtocol_Rally``
(libraries/GCS_MAVLink) with ``AC_PolyFenceItem`` and ``RallyLocation``; PX4 (v1.17 development code)
``MavlinkMissionManager::parse_mavlink_mission_item`` / ``format_mavlink_mission_item``
(src/modules/mavlink/mavlink_mission.cpp) with ``mission_item_s`` / ``mission_fence_point_s``
(src/modules/navigator/navigation.h). Every rule is checked against both real firmwares by
tests/conformance/test_mission_storage.py.
"""

from __future__ import annotations

import enum
import math
from dataclasses import dataclass, replace

import numpy as np
from pymavlink.dialects.v20 import common as mavlink

from uavnav.mission.items import (
    MISSION_TYPE_FENCE,
    MISSION_TYPE_MISSION,
    MISSION_TYPE_RALLY,
    MissionItem,
    canonical_frame,
)
from uavnav.mission.mission import Flavour

_m = mavlink
_MIS, _FEN, _RAL = MISSION_TYPE_MISSION, MISSION_TYPE_FENCE, MISSION_TYPE_RALLY
_f32 = np.float32
FLT_EPSILON = float(np.finfo(np.float32).eps)


class Keep(enum.Enum):
    """How one param comes back (``ParamRule.kind``)."""

    FLOAT = "float32"          # stored as a float: the wire value exactly (NaN stays NaN)
    FIXED = "fixed"            # not stored: reads back ``value`` whatever was sent
    UINT8 = "uint8"            # C cast to uint8_t: truncated toward zero, modulo 256
    INT8 = "int8"
    UINT16 = "uint16"          # C cast to uint16_t: whole units, truncated, modulo 65536
    INT16 = "int16"
    ROUND_UINT16 = "round_uint16"  # (uint16_t)(x + 0.5f): rounded to a whole number
    BOOL = "bool"              # a flag: 1 when the value is > 0, else 0
    SIGN = "sign"              # only a direction bit: -1 when the value is < ``value``, else +1
    SIGNED_UINT16 = "signed_uint16"  # |x| as uint16_t plus a direction bit: whole units, sign kept
    CENTI_UINT16 = "centi_uint16"    # x * 100 as uint16_t, read back * 0.01f: whole centimetres
    TURNS = "turns"            # LOITER_TURNS count: uint8, or 1/256ths below 1
    TURNS_RADIUS = "turns_radius"    # LOITER_TURNS radius: uint8 metres, or tens of metres above 255
    YAW_RADIANS = "yaw_radians"      # degrees -> float32 radians wrapped to [0, 2pi) -> degrees


@dataclass(frozen=True)
class ParamRule:
    """One param's storage: ``kind``, with ``value`` for FIXED (the read-back) and SIGN (the threshold)."""

    kind: Keep = Keep.FLOAT
    value: float = 0.0


class Location(enum.Enum):
    """How x / y / z and the frame come back (``CommandRule.location``)."""

    AP_LOCATION = "ap_location"  # AP Location: degE7 kept, alt int32 cm (truncated), frame from its flags
    AP_NONE = "ap_none"          # AP keeps no location: frame 0 (GLOBAL), x/y/z 0
    AP_FENCE = "ap_fence"        # AC_PolyFenceItem: degE7 kept, no altitude (z 0), frame 0
    AP_RALLY = "ap_rally"        # RallyLocation: degE7 kept, alt int16 whole metres, frame kept
    PX4_GLOBAL = "px4_global"    # mission_item_s: lat/lon as double (exact), alt float32, frame rel/abs
    PX4_MISSION = "px4_mission"  # frame MISSION: x/y/z in float params[4..6] (x/y rounded to float32)
    PX4_FENCE = "px4_fence"      # mission_fence_point_s: lat/lon double, alt float32, frame read absolute


class Autocontinue(enum.Enum):
    KEEP = "keep"    # stored as a 1-bit flag
    ONE = "one"      # not stored: reads back 1
    ZERO = "zero"    # not stored: reads back 0


@dataclass(frozen=True)
class CommandRule:
    """What one autopilot keeps of one command: the four params, the location, autocontinue.

    ``frames`` are the MAV_FRAMEs it accepts the command in (others are refused); ``nan_params`` the
    params (1-4) it accepts as NaN (ArduPilot refuses NaN elsewhere; PX4 never checks);
    ``param1_range`` the [low, high) param1 it accepts (a vertex count, an ROI mode)."""

    params: tuple[ParamRule, ParamRule, ParamRule, ParamRule]
    location: Location
    frames: frozenset[int]
    autocontinue: Autocontinue
    nan_params: frozenset[int] = frozenset({1, 2, 3, 4})
    param1_range: tuple[float, float] = (-math.inf, math.inf)


K, Z = ParamRule(), ParamRule(Keep.FIXED, 0.0)


def _p(kind: Keep, value: float = 0.0) -> ParamRule:
    return ParamRule(kind, value)


_GLOBAL = frozenset({_m.MAV_FRAME_GLOBAL, _m.MAV_FRAME_GLOBAL_INT, _m.MAV_FRAME_GLOBAL_RELATIVE_ALT,
                     _m.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT})
_TERRAIN = frozenset({_m.MAV_FRAME_GLOBAL_TERRAIN_ALT, _m.MAV_FRAME_GLOBAL_TERRAIN_ALT_INT})
_ANY_FRAME = frozenset(range(256))  # a command without a location: its frame is not looked at
# mavlink_int_to_mission_cmd: a location is taken in MISSION (as absolute), global and terrain frames
_AP_LOC_FRAMES = _GLOBAL | _TERRAIN | {_m.MAV_FRAME_MISSION}
_MISSION_FRAME = frozenset({_m.MAV_FRAME_MISSION})
# is_negative(x) is x <= -FLT_EPSILON; as "x < threshold" that is the next float32 towards zero
_AP_NEGATIVE = float(np.nextafter(_f32(-FLT_EPSILON), _f32(0.0)))


def _ap(params: tuple[ParamRule, ...], location: Location = Location.AP_LOCATION, *,
        nan: frozenset[int] = frozenset()) -> CommandRule:
    # AP_Mission stores no autocontinue: mission_cmd_to_mavlink_int always answers 1
    frames = _AP_LOC_FRAMES if location is Location.AP_LOCATION else _ANY_FRAME
    return CommandRule(params, location, frames, Autocontinue.ONE, nan)  # type: ignore[arg-type]


def _px4(params: tuple[ParamRule, ...], location: Location = Location.PX4_GLOBAL) -> CommandRule:
    frames = _MISSION_FRAME if location is Location.PX4_MISSION else _GLOBAL
    return CommandRule(params, location, frames, Autocontinue.KEEP)  # type: ignore[arg-type]


_AP_ALT_MAX_M = 83000.0  # Location's 24-bit centimetres
_P4 = frozenset({4})  # sanity_check_params: only param4 (yaw) may be NaN for these

# MissionItemProtocol_Fence refuses a vertex count above 255 (INVALID_PARAM1)
_AP_MAX_VERTICES = (-math.inf, math.nextafter(255.0, math.inf))

#: ArduCopter's storage, command by command (Copter build: the Plane-only branches do not apply).
ARDUPILOT_RULES: dict[tuple[int, int], tuple[CommandRule, ...]] = {
    # p1 delay is uint16 cmd.p1 (whole s); Copter keeps no acceptance/pass radius or yaw
    (_MIS, _m.MAV_CMD_NAV_WAYPOINT): (_ap((_p(Keep.UINT16), Z, Z, Z), nan=_P4),),
    # radius |p3| is cmd.p1 (whole m) plus the loiter_ccw bit; yaw not stored
    (_MIS, _m.MAV_CMD_NAV_LOITER_UNLIM): (_ap((Z, Z, _p(Keep.SIGNED_UINT16), Z), nan=_P4),),
    # turns in the low byte of p1 (1/256ths below 1), radius in the high byte, p4 the xtrack bit
    (_MIS, _m.MAV_CMD_NAV_LOITER_TURNS): (_ap((_p(Keep.TURNS), Z, _p(Keep.TURNS_RADIUS), _p(Keep.BOOL))),),
    # time is cmd.p1 (whole s); p3 keeps only the loiter_ccw bit (read back -1/+1); p4 the xtrack bit
    (_MIS, _m.MAV_CMD_NAV_LOITER_TIME): (_ap((_p(Keep.UINT16), Z, _p(Keep.SIGN), _p(Keep.BOOL))),),
    # no params and no location stored
    (_MIS, _m.MAV_CMD_NAV_RETURN_TO_LAUNCH): (_ap((Z, Z, Z, Z), Location.AP_NONE),),
    # p1 abort alt is cmd.p1 (whole m); p4 keeps only the loiter_ccw bit (is_negative; NaN -> +1)
    (_MIS, _m.MAV_CMD_NAV_LAND): (_ap((_p(Keep.UINT16), Z, Z, _p(Keep.SIGN, _AP_NEGATIVE)), nan=_P4),),
    # p1 minimum pitch is cmd.p1 (whole degrees); yaw not stored
    (_MIS, _m.MAV_CMD_NAV_TAKEOFF): (_ap((_p(Keep.UINT16), Z, Z, Z), nan=_P4),),
    # radius |p2| is cmd.p1 plus the loiter_ccw bit; p4 the xtrack bit
    (_MIS, _m.MAV_CMD_NAV_LOITER_TO_ALT): (_ap((Z, _p(Keep.SIGNED_UINT16), Z, _p(Keep.BOOL))),),
    # p1 delay is cmd.p1 (whole s)
    (_MIS, _m.MAV_CMD_NAV_SPLINE_WAYPOINT): (_ap((_p(Keep.UINT16), Z, Z, Z)),),
    # nothing but the location
    (_MIS, _m.MAV_CMD_NAV_VTOL_TAKEOFF): (_ap((Z, Z, Z, Z), nan=_P4),),
    # p1 options is cmd.p1
    (_MIS, _m.MAV_CMD_NAV_VTOL_LAND): (_ap((_p(Keep.UINT16), Z, Z, Z), nan=frozenset({3, 4})),),
    # p1 max descent is cmd.p1 in cm (m * 100, read back * 0.01f)
    (_MIS, _m.MAV_CMD_NAV_PAYLOAD_PLACE): (_ap((_p(Keep.CENTI_UINT16), Z, Z, Z)),),
    # delay is a float in content.delay
    (_MIS, _m.MAV_CMD_CONDITION_DELAY): (_ap((K, Z, Z, Z), Location.AP_NONE),),
    (_MIS, _m.MAV_CMD_CONDITION_DISTANCE): (_ap((K, Z, Z, Z), Location.AP_NONE),),
    # angle and rate float, direction int8, relative uint8
    (_MIS, _m.MAV_CMD_CONDITION_YAW): (_ap((K, K, _p(Keep.INT8), _p(Keep.UINT8)), Location.AP_NONE),),
    # target uint16, repeat count int16
    (_MIS, _m.MAV_CMD_DO_JUMP): (_ap((_p(Keep.UINT16), _p(Keep.INT16), Z, Z), Location.AP_NONE),),
    # speed type uint8, speed and throttle float
    (_MIS, _m.MAV_CMD_DO_CHANGE_SPEED): (_ap((_p(Keep.UINT8), K, K, Z), Location.AP_NONE),),
    # a location and nothing else
    (_MIS, _m.MAV_CMD_DO_LAND_START): (_ap((Z, Z, Z, Z)),),
    # p1 gimbal device id is cmd.p1
    (_MIS, _m.MAV_CMD_DO_SET_ROI_LOCATION): (_ap((_p(Keep.UINT16), Z, Z, Z)),),
    (_MIS, _m.MAV_CMD_DO_SET_ROI_NONE): (_ap((_p(Keep.UINT16), Z, Z, Z), Location.AP_NONE),),
    # p1 ROI mode is cmd.p1
    (_MIS, _m.MAV_CMD_DO_SET_ROI): (_ap((_p(Keep.UINT16), Z, Z, Z)),),
    # AC_PolyFenceItem: vertex count uint8; AC_Fence keeps no autocontinue (reads 0) and no altitude
    (_FEN, _m.MAV_CMD_NAV_FENCE_POLYGON_VERTEX_INCLUSION): (
        CommandRule((_p(Keep.UINT8), Z, Z, Z), Location.AP_FENCE, _GLOBAL | _TERRAIN, Autocontinue.ZERO,
                    frozenset(), _AP_MAX_VERTICES),),
    (_FEN, _m.MAV_CMD_NAV_FENCE_POLYGON_VERTEX_EXCLUSION): (
        CommandRule((_p(Keep.UINT8), Z, Z, Z), Location.AP_FENCE, _GLOBAL | _TERRAIN, Autocontinue.ZERO,
                    frozenset(), _AP_MAX_VERTICES),),
    # radius is a float
    (_FEN, _m.MAV_CMD_NAV_FENCE_CIRCLE_INCLUSION): (
        CommandRule((K, Z, Z, Z), Location.AP_FENCE, _GLOBAL | _TERRAIN, Autocontinue.ZERO, frozenset()),),
    (_FEN, _m.MAV_CMD_NAV_FENCE_CIRCLE_EXCLUSION): (
        CommandRule((K, Z, Z, Z), Location.AP_FENCE, _GLOBAL | _TERRAIN, Autocontinue.ZERO, frozenset()),),
    # RallyLocation: no params, alt int16 metres, no autocontinue (reads 0)
    (_RAL, _m.MAV_CMD_NAV_RALLY_POINT): (
        CommandRule((Z, Z, Z, Z), Location.AP_RALLY, _GLOBAL | _TERRAIN, Autocontinue.ZERO, frozenset()),),
}

_YAW = _p(Keep.YAW_RADIANS)

#: PX4's storage (mission_item_s; params[0..3] share a union with the navigation fields).
PX4_RULES: dict[tuple[int, int], tuple[CommandRule, ...]] = {
    # hold and acceptance radius kept; pass radius (p3) not stored; yaw stored in radians
    (_MIS, _m.MAV_CMD_NAV_WAYPOINT): (_px4((K, K, Z, _YAW)),),
    # radius kept, yaw in radians
    (_MIS, _m.MAV_CMD_NAV_LOITER_UNLIM): (_px4((Z, Z, K, _YAW)),),
    # time and radius kept; p2 is the force_heading bit, p4 the loiter_exit_xtrack bit
    (_MIS, _m.MAV_CMD_NAV_LOITER_TIME): (_px4((K, _p(Keep.BOOL), K, _p(Keep.BOOL))),),
    # stored as a frame-MISSION item: every param kept
    (_MIS, _m.MAV_CMD_NAV_RETURN_TO_LAUNCH): (_px4((K, K, K, K), Location.PX4_MISSION),),
    # abort alt (p1) not stored; p2 precision-land mode is uint16 land_precision; yaw in radians
    (_MIS, _m.MAV_CMD_NAV_LAND): (_px4((Z, _p(Keep.UINT16), Z, _YAW)),),
    # pitch (p1) not stored; yaw in radians
    (_MIS, _m.MAV_CMD_NAV_TAKEOFF): (_px4((Z, Z, Z, _YAW)),),
    # p1 the force_heading bit, radius kept, p4 the xtrack bit
    (_MIS, _m.MAV_CMD_NAV_LOITER_TO_ALT): (_px4((_p(Keep.BOOL), K, Z, _p(Keep.BOOL))),),
    (_MIS, _m.MAV_CMD_NAV_VTOL_TAKEOFF): (_px4((Z, Z, Z, _YAW)),),
    (_MIS, _m.MAV_CMD_NAV_VTOL_LAND): (_px4((Z, Z, Z, _YAW)),),
    (_MIS, _m.MAV_CMD_CONDITION_DELAY): (_px4((K, K, K, K), Location.PX4_MISSION),),
    (_MIS, _m.MAV_CMD_CONDITION_DISTANCE): (_px4((K, K, K, K), Location.PX4_MISSION),),
    # target int16 do_jump_mission_index, repeat count uint16
    (_MIS, _m.MAV_CMD_DO_JUMP): (_px4((_p(Keep.INT16), _p(Keep.UINT16), K, K), Location.PX4_MISSION),),
    (_MIS, _m.MAV_CMD_DO_CHANGE_SPEED): (_px4((K, K, K, K), Location.PX4_MISSION),),
    (_MIS, _m.MAV_CMD_DO_LAND_START): (_px4((K, K, K, K), Location.PX4_MISSION),),
    # in a global frame only the location is kept (format_mavlink_mission_item writes no params)
    (_MIS, _m.MAV_CMD_DO_SET_ROI_LOCATION): (_px4((Z, Z, Z, Z)),),
    (_MIS, _m.MAV_CMD_DO_SET_ROI_NONE): (_px4((K, K, K, K), Location.PX4_MISSION),),
    # global frame: only mode 3 (ROI_LOCATION), params not written back; frame MISSION: modes 0-2, kept
    (_MIS, _m.MAV_CMD_DO_SET_ROI): (
        replace(_px4((Z, Z, Z, Z)), param1_range=(3.0, 4.0)),
        replace(_px4((K, K, K, K), Location.PX4_MISSION), param1_range=(0.0, 3.0))),
    # vertex count (uint16_t)(p1 + 0.5f), fewer than 3 is ERROR; a fence point keeps no autocontinue
    (_FEN, _m.MAV_CMD_NAV_FENCE_POLYGON_VERTEX_INCLUSION): (
        CommandRule((_p(Keep.ROUND_UINT16), Z, Z, Z), Location.PX4_FENCE, _GLOBAL, Autocontinue.ZERO,
                    param1_range=(2.5, math.inf)),),
    (_FEN, _m.MAV_CMD_NAV_FENCE_POLYGON_VERTEX_EXCLUSION): (
        CommandRule((_p(Keep.ROUND_UINT16), Z, Z, Z), Location.PX4_FENCE, _GLOBAL, Autocontinue.ZERO,
                    param1_range=(2.5, math.inf)),),
    # radius is a float
    (_FEN, _m.MAV_CMD_NAV_FENCE_CIRCLE_INCLUSION): (
        CommandRule((K, Z, Z, Z), Location.PX4_FENCE, _GLOBAL, Autocontinue.ZERO),),
    (_FEN, _m.MAV_CMD_NAV_FENCE_CIRCLE_EXCLUSION): (
        CommandRule((K, Z, Z, Z), Location.PX4_FENCE, _GLOBAL, Autocontinue.ZERO),),
    # a whole mission_item_s: no params written back, autocontinue kept
    (_RAL, _m.MAV_CMD_NAV_RALLY_POINT): (_px4((Z, Z, Z, Z)),),
}

#: The table: flavour -> (mission_type, command) -> the rules (the first whose frames fit applies).
RULES: dict[Flavour, dict[tuple[int, int], tuple[CommandRule, ...]]] = {
    Flavour.ARDUPILOT: ARDUPILOT_RULES,
    Flavour.PX4: PX4_RULES,
}


def rule_for(item: MissionItem, flavour: Flavour | str) -> CommandRule | None:
    """The rule that applies to ``item`` on ``flavour``, or None (the autopilot refuses the item, or
    the command is not in the table)."""
    for rule in RULES[Flavour(flavour)].get((item.mission_type, item.command), ()):
        if item.frame in rule.frames:
            return rule
    return None


def refusal(item: MissionItem, flavour: Flavour | str) -> str | None:
    """Why ``flavour`` refuses ``item`` on upload (None: it stores it, as :func:`stored_item` says)."""
    flavour = Flavour(flavour)
    rules = RULES[flavour].get((item.mission_type, item.command), ())
    if not rules:
        return f"{flavour} does not store command {item.command} in mission_type {item.mission_type}"
    rule = rule_for(item, flavour)
    if rule is None:
        return f"{flavour} does not take command {item.command} in frame {item.frame}"
    for k, value in enumerate(item.params(), start=1):
        if math.isnan(value) and k not in rule.nan_params:
            return f"{flavour} refuses NaN in param{k} of command {item.command}"
    if rule.location is Location.AP_LOCATION and not abs(item.z) < _AP_ALT_MAX_M:
        return f"{flavour} refuses altitude {item.z} m (LOCATION_ALT_MAX_M)"
    low, high = rule.param1_range
    if not low <= item.param1 < high:
        return f"{flavour} refuses param1 {item.param1} of command {item.command}"
    if rule.location is Location.AP_RALLY and not -32768 <= item.z <= 32767:
        return f"{flavour} refuses rally altitude {item.z} m (int16 metres)"
    return None


# --- C conversions ----------------------------------------------------------------------------------
def _c_int(x: float, bits: int, signed: bool) -> int:
    """float -> intN_t / uintN_t as x86-64 builds do it: truncate to int32 (NaN and out of range give
    INT32_MIN), keep the low ``bits`` bits."""
    x = float(_f32(x))
    t = -(2 ** 31) if not math.isfinite(x) or not -(2 ** 31) <= x < 2 ** 31 else math.trunc(x)
    t &= (1 << bits) - 1
    if signed and t >= 1 << (bits - 1):
        t -= 1 << bits
    return t


def _px4_yaw(deg: float) -> float:
    # math::radians / wrap_2pi / math::degrees, all in float32
    r = _f32(deg) * (_f32(math.pi) / _f32(180.0))
    lo, hi = _f32(0.0), _f32(2 * math.pi)
    if not (lo <= r < hi) and math.isfinite(r):
        span = hi - lo
        r = _f32(r - span * _f32(np.floor((r - lo) * (_f32(1.0) / span))))
    return float(_f32(r * (_f32(180.0) / _f32(math.pi))))


def _turns(x: float) -> float:
    stored = float(_f32(x))
    small = 0 < stored < 1
    if small:
        stored = float(_f32(stored) * _f32(256.0))
    low = _c_int(min(255.0, stored), 16, False) & 0xFF
    return float(_f32(low) / _f32(256.0)) if small else float(low)


def _turns_radius(x: float) -> float:
    a = abs(float(_f32(x)))
    if a <= 255:
        r = float(_c_int(a, 8, False))
    else:
        r = float(_c_int(min(255.0, float(_f32(a) * _f32(0.1))), 8, False)) * 10
    return -r if x < 0 else r


def stored_param(rule: ParamRule, x: float) -> float:
    """What a param sent as ``x`` reads back as under ``rule``."""
    match rule.kind:
        case Keep.FLOAT:
            return float(_f32(x))
        case Keep.FIXED:
            return rule.value
        case Keep.UINT8 | Keep.INT8 | Keep.UINT16 | Keep.INT16:
            bits = 8 if rule.kind in (Keep.UINT8, Keep.INT8) else 16
            return float(_c_int(x, bits, rule.kind in (Keep.INT8, Keep.INT16)))
        case Keep.ROUND_UINT16:
            return float(_c_int(float(_f32(x) + _f32(0.5)), 16, False))
        case Keep.BOOL:
            return 1.0 if x > 0 else 0.0
        case Keep.SIGN:
            return -1.0 if x < rule.value else 1.0
        case Keep.SIGNED_UINT16:
            magnitude = float(_c_int(abs(float(_f32(x))), 16, False))
            return -magnitude if x < 0 else magnitude
        case Keep.CENTI_UINT16:
            return float(_f32(_c_int(float(_f32(x) * _f32(100.0)), 16, False)) * _f32(0.01))
        case Keep.TURNS:
            return _turns(x)
        case Keep.TURNS_RADIUS:
            return _turns_radius(x)
        case Keep.YAW_RADIANS:
            return _px4_yaw(x)
    raise AssertionError(rule.kind)


def _ap_alt_m(z: float) -> float:
    # packet.z * 100.0f into int32 (truncated) then a 24-bit field; read back alt * 0.01f
    cm = _c_int(float(_f32(z) * _f32(100.0)), 24, True)
    return float(_f32(cm) * _f32(0.01))


def _location(item: MissionItem, rule: CommandRule) -> tuple[int, int, int, float]:
    frame = canonical_frame(item.frame)
    match rule.location:
        case Location.AP_LOCATION:
            if frame == _m.MAV_FRAME_MISSION:
                frame = _m.MAV_FRAME_GLOBAL  # taken as an absolute altitude
            return frame, item.x, item.y, _ap_alt_m(item.z)
        case Location.AP_NONE:
            return _m.MAV_FRAME_GLOBAL, 0, 0, 0.0
        case Location.AP_FENCE:
            return _m.MAV_FRAME_GLOBAL, item.x, item.y, 0.0
        case Location.AP_RALLY:
            return frame, item.x, item.y, float(_c_int(item.z, 16, True))
        case Location.PX4_GLOBAL:
            return frame, item.x, item.y, float(_f32(item.z))
        case Location.PX4_MISSION:
            # float32 of an integer is an integer, so round() is exact
            return _m.MAV_FRAME_MISSION, int(_f32(item.x)), int(_f32(item.y)), float(_f32(item.z))
        case Location.PX4_FENCE:
            return _m.MAV_FRAME_GLOBAL, item.x, item.y, float(_f32(item.z))
    raise AssertionError(rule.location)


def stored_item(item: MissionItem, flavour: Flavour | str) -> MissionItem:
    """``item`` as ``flavour`` reads it back after storing it (frames in their plain form, ``current``
    0). An item the table has no rule for comes back as float32 params and a plain frame, the most a
    MISSION_ITEM_INT can promise; ArduPilot's seq-0 home slot is returned unchanged (the vehicle
    answers it with its own home)."""
    flavour = Flavour(flavour)
    if flavour.reserves_home and item.mission_type == MISSION_TYPE_MISSION and item.seq == 0:
        return item
    rule = rule_for(item, flavour)
    if rule is None:
        return replace(item, frame=canonical_frame(item.frame), current=0,
                       param1=float(_f32(item.param1)), param2=float(_f32(item.param2)),
                       param3=float(_f32(item.param3)), param4=float(_f32(item.param4)),
                       z=float(_f32(item.z)))
    p = [stored_param(r, x) for r, x in zip(rule.params, item.params(), strict=True)]
    frame, x, y, z = _location(item, rule)
    auto = {Autocontinue.KEEP: item.autocontinue & 1, Autocontinue.ONE: 1,
            Autocontinue.ZERO: 0}[rule.autocontinue]
    return replace(item, frame=frame, current=0, autocontinue=auto, param1=p[0], param2=p[1],
                   param3=p[2], param4=p[3], x=x, y=y, z=z)


def supported_commands(flavour: Flavour | str, mission_type: int = MISSION_TYPE_MISSION) -> list[int]:
    """The commands the table knows for one flavour and mission type, in number order."""
    return sorted(cmd for (mtype, cmd) in RULES[Flavour(flavour)] if mtype == mission_type)


__all__ = ["RULES", "Autocontinue", "CommandRule", "Keep", "Location", "ParamRule", "refusal", "rule_for",
           "stored_item", "stored_param", "supported_commands"]
