"""Plan items as the mock stores them, and the C conversions both firmwares' storage is written in.

A :class:`WireItem` is one stored item in MISSION_ITEM_INT's fields; a :class:`Plan` is one stored list
(mission, fence or rally) with its id. :func:`f32` and :func:`c_cast` are C's float and float-to-int
conversions, from which ``storage_ardupilot`` and ``storage_px4`` rebuild what each firmware keeps.
"""

from __future__ import annotations

import math
import struct
import zlib
from dataclasses import dataclass, field

from pymavlink.dialects.v20 import ardupilotmega as mavlink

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
# The fence commands (what else each firmware takes is in its store function).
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


_F32 = struct.Struct("<f")
_FLT_EPSILON = 2.0**-23


def f32(x: float) -> float:
    """A C float (what a float field or a float multiply keeps)."""
    return _F32.unpack(_F32.pack(x))[0] if math.isfinite(x) else x


def c_cast(x: float, bits: int, signed: bool = False) -> int:
    """A C cast from float to an integer type as x86-64 code does it: cvttss2si to int32 (NaN and
    out-of-range give INT32_MIN), then the low ``bits`` bits."""
    v = int(x) if math.isfinite(x) and -(2.0**31) <= x < 2.0**31 else -(2**31)  # int(): toward zero
    v &= (1 << bits) - 1
    if signed and v >= 1 << (bits - 1):
        v -= 1 << bits
    return v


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
