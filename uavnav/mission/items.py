"""Wire-level mission item: the fields of MAVLink MISSION_ITEM_INT, nothing friendlier.

Positions are integer degE7 (``x`` latitude, ``y`` longitude) because float MISSION_ITEM loses ~0.6 m;
``z`` is altitude in metres in ``frame``'s reference. The builder (builder.py) makes these from a path;
the file formats and the link read and write them.
"""

from __future__ import annotations

import math
import struct
from dataclasses import dataclass, replace
from typing import Any

from pymavlink.dialects.v20 import common as _mavlink

# MAV_MISSION_TYPE
MISSION_TYPE_MISSION = _mavlink.MAV_MISSION_TYPE_MISSION
MISSION_TYPE_FENCE = _mavlink.MAV_MISSION_TYPE_FENCE
MISSION_TYPE_RALLY = _mavlink.MAV_MISSION_TYPE_RALLY
MISSION_TYPE_ALL = _mavlink.MAV_MISSION_TYPE_ALL


@dataclass(frozen=True)
class MissionItem:
    """One MISSION_ITEM_INT. ``param1..4`` may be NaN (meaning "unset" / "keep current")."""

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
    mission_type: int = MISSION_TYPE_MISSION

    @property
    def lat_deg(self) -> float:
        return self.x / 1e7

    @property
    def lon_deg(self) -> float:
        return self.y / 1e7

    def with_seq(self, seq: int) -> MissionItem:
        return replace(self, seq=seq)

    def params(self) -> tuple[float, float, float, float]:
        return (self.param1, self.param2, self.param3, self.param4)


def wire_float(x: float) -> float:
    """``x`` as a file shows it: a value that is exactly a float32 (all a vehicle sends: params and z are
    float32 on the wire) becomes its shortest decimal that is the same float32 (27.60999870300293 ->
    27.61); any other value is kept. The vehicle receives the same bits either way."""
    try:
        f32 = _F32.unpack(_F32.pack(x))[0]
    except (OverflowError, struct.error):
        return x
    if f32 != x or not math.isfinite(x):
        return x
    for digits in range(1, 10):          # 9 significant digits always identify a float32
        short = float(f"{x:.{digits}g}")
        if _F32.unpack(_F32.pack(short))[0] == f32:
            return short
    return x


_F32 = struct.Struct("<f")


def deg_to_e7(deg: float) -> int:
    """Degrees -> the nearest integer degE7 (MISSION_ITEM_INT x/y)."""
    if not math.isfinite(deg):
        raise ValueError(f"latitude/longitude must be finite, got {deg}")
    return round(deg * 1e7)


# --- wire helpers -------------------------------------------------------------------------------------
# pymavlink's generated constants, never bare numbers (MAV_FRAME, MAV_CMD).
_m = _mavlink

# The *_INT frames are the same reference as their plain twins: MISSION_ITEM_INT always carries degE7
# integers, whatever the frame says. MAVLink deprecates the *_INT frames, QGroundControl only recognises
# the plain ones (MissionItem::relativeAltitude() checks frame == MAV_FRAME_GLOBAL_RELATIVE_ALT) and
# ArduPilot answers a download with the plain ones, so files store and comparisons use the plain frame.
_CANONICAL_FRAME = {
    _m.MAV_FRAME_GLOBAL_INT: _m.MAV_FRAME_GLOBAL,
    _m.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT: _m.MAV_FRAME_GLOBAL_RELATIVE_ALT,
    _m.MAV_FRAME_GLOBAL_TERRAIN_ALT_INT: _m.MAV_FRAME_GLOBAL_TERRAIN_ALT,
}

#: Frames whose z is an altitude: plain and *_INT, (absolute, relative to home, above terrain).
ALTITUDE_FRAMES = frozenset({
    _m.MAV_FRAME_GLOBAL, _m.MAV_FRAME_GLOBAL_INT,
    _m.MAV_FRAME_GLOBAL_RELATIVE_ALT, _m.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT,
    _m.MAV_FRAME_GLOBAL_TERRAIN_ALT, _m.MAV_FRAME_GLOBAL_TERRAIN_ALT_INT,
})

#: Commands whose x/y/z are a location (the rest carry no position: RTL, DO_*, CONDITION_*).
POSITIONAL_COMMANDS = frozenset({
    _m.MAV_CMD_NAV_WAYPOINT, _m.MAV_CMD_NAV_LOITER_UNLIM, _m.MAV_CMD_NAV_LOITER_TURNS,
    _m.MAV_CMD_NAV_LOITER_TIME, _m.MAV_CMD_NAV_LAND, _m.MAV_CMD_NAV_TAKEOFF,
    _m.MAV_CMD_NAV_LOITER_TO_ALT, _m.MAV_CMD_NAV_SPLINE_WAYPOINT, _m.MAV_CMD_NAV_VTOL_TAKEOFF,
    _m.MAV_CMD_NAV_VTOL_LAND, _m.MAV_CMD_NAV_PAYLOAD_PLACE, _m.MAV_CMD_DO_SET_ROI_LOCATION,
    _m.MAV_CMD_DO_LAND_START, _m.MAV_CMD_DO_REPOSITION,
    _m.MAV_CMD_NAV_FENCE_POLYGON_VERTEX_INCLUSION, _m.MAV_CMD_NAV_FENCE_POLYGON_VERTEX_EXCLUSION,
    _m.MAV_CMD_NAV_FENCE_CIRCLE_INCLUSION, _m.MAV_CMD_NAV_FENCE_CIRCLE_EXCLUSION,
    _m.MAV_CMD_NAV_RALLY_POINT,
})


def canonical_frame(frame: int) -> int:
    """The plain frame equivalent to ``frame`` (GLOBAL_RELATIVE_ALT_INT -> GLOBAL_RELATIVE_ALT, ...)."""
    return _CANONICAL_FRAME.get(frame, frame)


def has_position(command: int) -> bool:
    """True when ``command``'s x/y/z is a location."""
    return command in POSITIONAL_COMMANDS


def to_message(item: MissionItem, target_system: int, target_component: int
               ) -> _mavlink.MAVLink_mission_item_int_message:
    """The pymavlink MISSION_ITEM_INT message for ``item``."""
    return _mavlink.MAVLink_mission_item_int_message(
        target_system, target_component, item.seq, item.frame, item.command, item.current,
        item.autocontinue, item.param1, item.param2, item.param3, item.param4, item.x, item.y, item.z,
        item.mission_type)


#: Frames whose x/y are degrees (float MISSION_ITEM) or degE7 (MISSION_ITEM_INT); in the others they are
#: metres (float) or metres x 1e4 (int), per the MISSION_ITEM_INT field description.
GLOBAL_FRAMES = ALTITUDE_FRAMES


def from_message(msg: Any) -> MissionItem:
    """A MissionItem from a received MISSION_ITEM_INT, the legacy float MISSION_ITEM (scaled to the
    integer encoding), or any object with MISSION_ITEM_INT's fields (e.g. MAVSDK's MissionRaw items)."""
    x, y = msg.x, msg.y
    get_type = getattr(msg, "get_type", None)
    if get_type is not None and get_type() == "MISSION_ITEM":
        scale = 1e7 if msg.frame in GLOBAL_FRAMES else 1e4
        x, y = round(x * scale), round(y * scale)
    return MissionItem(
        seq=int(msg.seq), frame=int(msg.frame), command=int(msg.command),
        current=int(msg.current), autocontinue=int(msg.autocontinue),
        param1=float(msg.param1), param2=float(msg.param2),
        param3=float(msg.param3), param4=float(msg.param4),
        x=int(x), y=int(y), z=float(msg.z),
        mission_type=int(getattr(msg, "mission_type", MISSION_TYPE_MISSION) or 0))
