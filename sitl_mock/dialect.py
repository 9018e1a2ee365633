"""Plan-identity extension fields that the installed pymavlink (2.4.50) dialects predate.

Current common.xml appends to three messages (MAVLink 2 extensions go after the base fields, in
declaration order, and do not enter CRC_EXTRA, so old receivers still decode the base fields):

    MISSION_COUNT    ... mission_type uint8, opaque_id uint32         (plan id, on download)
    MISSION_ACK      ... mission_type uint8, opaque_id uint32         (new plan id, on upload)
    MISSION_CURRENT  ... mission_mode uint8, mission_id uint32, fence_id uint32, rally_points_id uint32

The mock only *sends* these (it never needs to read a GCS's opaque_id), so the classes below are
used for encoding and are not registered in pymavlink's decode map: nothing global changes.
"""

from __future__ import annotations

import struct
from typing import Any

from pymavlink.dialects.v20 import ardupilotmega as mavlink


def _extend(base: type, extras: list[tuple[str, str, str]]) -> type:
    """A subclass of a pymavlink message class with extension fields appended (name, C type, struct
    code)."""
    names = [n for n, _, _ in extras]
    fmt = base.unpacker.format + "".join(code for _, _, code in extras)
    n_base = len(base.fieldnames)

    def __init__(self: Any, *args: Any, **kwargs: Any) -> None:
        values = {n: kwargs.pop(n, 0) for n in names}
        if len(args) > n_base:
            values.update(zip(names, args[n_base:], strict=False))
            args = args[:n_base]
        base.__init__(self, *args, **kwargs)
        self._fieldnames = type(self).fieldnames
        for n, v in values.items():
            setattr(self, n, v)

    def pack(self: Any, mav: Any, force_mavlink1: bool = False) -> bytes:
        fields = [getattr(self, n) for n in type(self).ordered_fieldnames]
        return self._pack(mav, self.crc_extra, self.unpacker.pack(*fields), force_mavlink1=force_mavlink1)

    k = len(base.orders)
    namespace = {
        "fieldnames": [*base.fieldnames, *names],
        "ordered_fieldnames": [*base.ordered_fieldnames, *names],
        "fieldtypes": [*base.fieldtypes, *(t for _, t, _ in extras)],
        "native_format": bytearray(fmt.encode()),
        "orders": [*base.orders, *range(k, k + len(extras))],
        "lengths": [*base.lengths, *([1] * len(extras))],
        "array_lengths": [*base.array_lengths, *([0] * len(extras))],
        "unpacker": struct.Struct(fmt),
        "__init__": __init__,
        "pack": pack,
    }
    return type(base.__name__, (base,), namespace)


MissionCount = _extend(mavlink.MAVLink_mission_count_message, [("opaque_id", "uint32_t", "I")])
MissionAck = _extend(mavlink.MAVLink_mission_ack_message, [("opaque_id", "uint32_t", "I")])
MissionCurrent = _extend(
    mavlink.MAVLink_mission_current_message,
    [("mission_id", "uint32_t", "I"), ("fence_id", "uint32_t", "I"), ("rally_points_id", "uint32_t", "I")],
)
