"""Mission-protocol wire helpers shared by the transfer machines: mission type names, result codes,
the MAVLink 2 extension fields pymavlink 2.4.50 does not decode (``opaque_id``, MISSION_CURRENT ids),
and PX4's plan id of a list of items.

The item <-> MISSION_ITEM_INT codec is :func:`uavnav.mission.items.to_message` / ``from_message``.
"""

from __future__ import annotations

import struct
import zlib
from collections.abc import Callable, Sequence
from typing import Any

from uavnav.errors import ConfigError
from uavnav.link.connection import MAV
from uavnav.mission.items import MISSION_TYPE_FENCE, MISSION_TYPE_MISSION, MISSION_TYPE_RALLY, MissionItem

ProgressCallback = Callable[[int, int], None]
"""``progress(done, total)``: items transferred so far; called on the receive thread."""

MISSION_TYPE_NAMES = {MISSION_TYPE_MISSION: "mission", MISSION_TYPE_FENCE: "fence",
                      MISSION_TYPE_RALLY: "rally"}
MISSION_TYPES = {v: k for k, v in MISSION_TYPE_NAMES.items()}

ACCEPTED = MAV.MAV_MISSION_ACCEPTED
NO_SPACE = MAV.MAV_MISSION_NO_SPACE
INVALID_SEQUENCE = MAV.MAV_MISSION_INVALID_SEQUENCE
OPERATION_CANCELLED = MAV.MAV_MISSION_OPERATION_CANCELLED


def type_name(mission_type: int) -> str:
    """``"mission"`` / ``"fence"`` / ``"rally"``, or the number for anything else."""
    return MISSION_TYPE_NAMES.get(mission_type, str(mission_type))


def mission_type_from_name(name: str | int) -> int:
    """``"mission"`` / ``"fence"`` / ``"rally"`` (or 0/1/2) → MAV_MISSION_TYPE."""
    if isinstance(name, int):
        if name in MISSION_TYPE_NAMES:
            return name
    elif name.lower() in MISSION_TYPES:
        return MISSION_TYPES[name.lower()]
    raise ConfigError(f"unknown mission type {name!r}", field="--mission-type",
                      expected="mission, fence or rally")


def mission_type_of(msg: Any) -> int:
    """The message's ``mission_type`` (0 when a MAVLink 1 peer leaves the extension out)."""
    return int(getattr(msg, "mission_type", 0) or 0)


def _payload(msg: Any) -> bytes:
    buf = bytes(msg.get_msgbuf())
    if not buf:
        return b""
    if buf[0] == 0xFD:  # MAVLink 2: 10-byte header, trailing zero bytes of the payload are truncated
        return buf[10:10 + buf[1]]
    return buf[6:6 + buf[1]]


def _extension_u32(msg: Any, offset: int) -> int:
    data = _payload(msg).ljust(offset + 4, b"\0")
    return struct.unpack_from("<I", data, offset)[0]


def opaque_id_of(msg: Any) -> int:
    """MISSION_ACK / MISSION_COUNT ``opaque_id`` (MAVLink 2 extension), 0 when absent.

    pymavlink 2.4.50's dialects predate the field, so it is read from the raw payload when the message
    class does not know it: MISSION_ACK carries it at payload offset 4, MISSION_COUNT at 5.
    """
    value = getattr(msg, "opaque_id", None)
    if value is not None:
        return int(value)
    mtype = msg.get_type()
    if mtype == "MISSION_ACK":
        return _extension_u32(msg, 4)
    if mtype == "MISSION_COUNT":
        return _extension_u32(msg, 5)
    return 0


# PX4's plan id (MavlinkMissionManager::crc32_for_mission_item, mavlink_mission.cpp): a CRC-32 chained
# over every item it receives, of frame (uint8), command (uint16), autocontinue (uint8), then
# param1..4, x, y, z as seven float32s, packed, where x and y are MISSION_ITEM_INT's int32 bits taken
# as they are. PX4's crc32part (NuttX) has no pre- or post-inversion, which zlib's crc32 has: hence
# the XORs. It is the opaque_id of its MISSION_ACK(ACCEPTED) and, later, of its MISSION_COUNT. Checked
# against the real PX4 SITL (v1.17), NaN params included.
_PX4_CRC_ITEM = struct.Struct("<BHB4fiif")


def px4_plan_id(items: Sequence[MissionItem]) -> int:
    """The ``opaque_id`` PX4 reports for a plan of ``items`` received as MISSION_ITEM_INT (0: empty).

    A vehicle that reports this id for a plan of this count received exactly these items, in order;
    it is computed over what arrived, not over what the vehicle then stores (PX4 drops or converts some
    fields: mission.storage), so two lists that PX4 stores alike can still have different ids."""
    crc = 0
    for it in items:
        data = _PX4_CRC_ITEM.pack(it.frame, it.command, it.autocontinue, it.param1, it.param2, it.param3,
                                  it.param4, it.x, it.y, it.z)
        crc = zlib.crc32(data, crc ^ 0xFFFFFFFF) ^ 0xFFFFFFFF
    return crc


def mission_current_ids(msg: Any) -> tuple[int, int, int]:
    """MISSION_CURRENT (mission_id, fence_id, rally_points_id), 0 where the vehicle does not send them."""
    if getattr(msg, "mission_id", None) is not None:
        return int(msg.mission_id), int(msg.fence_id), int(msg.rally_points_id)
    return _extension_u32(msg, 6), _extension_u32(msg, 10), _extension_u32(msg, 14)


_WIRE_RANGES = {"B": "uint8 0..255", "b": "int8 -128..127", "H": "uint16 0..65535", "h": "int16",
                "I": "uint32 0..4294967295", "i": "int32 -2147483648..2147483647", "Q": "uint64",
                "q": "int64", "f": "a float32 (|x| <= 3.4e38, NaN allowed)", "d": "a float64"}


def wire_misfit(msg: Any) -> str | None:
    """Why ``msg`` (a pymavlink message without arrays) cannot be packed: ``"field x = 1e+39 does not fit
    a float32 ..."``; None when it can. Checked before the first byte of a transfer is sent, so an
    unpackable value fails the transfer at once with its name instead of in the receive thread."""
    cls = type(msg)
    values = [getattr(msg, name) for name in cls.ordered_fieldnames]
    try:
        cls.unpacker.pack(*values)
        return None
    except (struct.error, OverflowError, TypeError, ValueError):
        pass
    for name, code, value in zip(cls.ordered_fieldnames, cls.unpacker.format.lstrip("<"), values,
                                 strict=True):
        try:
            struct.pack("<" + code, value)
        except (struct.error, OverflowError, TypeError, ValueError):
            return f"field {name} = {value!r} does not fit its wire type, {_WIRE_RANGES.get(code, code)}"
    return "its fields do not pack"
