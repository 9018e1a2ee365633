"""A small table of each firmware's real parameters (names, units and defaults as the firmware has them),
served through the parameter protocol: PARAM_REQUEST_LIST / PARAM_REQUEST_READ / PARAM_SET -> PARAM_VALUE.

The vehicle reads its limits from here, so setting ``WPNAV_SPEED`` (cm/s, ArduPilot) or
``MPC_XY_CRUISE`` (m/s, PX4) changes how fast it flies.

Encoding on the wire: ArduPilot sends every value as the float of its number (C cast); PX4 sends
INT32 parameters bytewise (the int's four bytes reinterpreted as a float), as its capability bits say.
"""

from __future__ import annotations

import logging
import math
import struct
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

from pymavlink.dialects.v20 import ardupilotmega as mavlink

log = logging.getLogger("sitl_mock")
REAL32 = mavlink.MAV_PARAM_TYPE_REAL32
INT32 = mavlink.MAV_PARAM_TYPE_INT32
INT16 = mavlink.MAV_PARAM_TYPE_INT16
INT8 = mavlink.MAV_PARAM_TYPE_INT8


@dataclass
class Param:
    name: str
    value: float
    ptype: int
    minimum: float = -math.inf
    maximum: float = math.inf


def _ardupilot_table(sysid: int) -> list[Param]:
    return [
        Param("SYSID_THISMAV", sysid, INT16, 1, 255),
        Param("WPNAV_SPEED", 1000.0, REAL32, 10, 2000),  # cm/s horizontal cruise
        Param("WPNAV_SPEED_UP", 250.0, REAL32, 10, 1000),  # cm/s
        Param("WPNAV_SPEED_DN", 150.0, REAL32, 10, 500),  # cm/s
        Param("WPNAV_ACCEL", 250.0, REAL32, 50, 500),  # cm/s/s
        Param("WPNAV_RADIUS", 200.0, REAL32, 5, 1000),  # cm
        Param("RTL_ALT", 1500.0, REAL32, 200, 300000),  # cm
        Param("RTL_CONE_SLOPE", 3.0, REAL32, 0.0, 10.0),  # the mock returns at RTL_ALT (no cone)
        Param("LAND_SPEED", 50.0, REAL32, 30, 200),  # cm/s final descent
        Param("PILOT_TKOFF_ALT", 0.0, REAL32, 0, 1000),  # cm
        Param("FENCE_ENABLE", 0, INT8, 0, 1),  # the fence is stored, not enforced (docs/sitl_mock.md)
        Param("FENCE_TYPE", 7, INT8, 0, 15),  # bitmask: 1 altitude max, 2 circle, 4 polygons, 8 alt min
        Param("FENCE_ACTION", 1, INT8, 0, 6),  # 1 RTL or land, 4 brake or land
        Param("FENCE_ALT_MAX", 100.0, REAL32, 10.0, 1000.0),  # m
        Param("ARMING_CHECK", 1, INT32, 0, 0x7FFFFFFF),
        Param("MIS_TOTAL", 0, INT16, 0, 32766),
    ]


def _px4_table(sysid: int) -> list[Param]:
    return [
        Param("MAV_SYS_ID", sysid, INT32, 1, 250),
        Param("MPC_XY_CRUISE", 5.0, REAL32, 3.0, 20.0),  # m/s
        Param("MPC_XY_VEL_MAX", 12.0, REAL32, 0.0, 20.0),  # m/s
        Param("MPC_Z_VEL_MAX_UP", 3.0, REAL32, 0.5, 8.0),  # m/s
        Param("MPC_Z_VEL_MAX_DN", 1.5, REAL32, 0.5, 4.0),  # m/s
        Param("MPC_ACC_HOR", 3.0, REAL32, 2.0, 15.0),  # m/s^2
        Param("MPC_JERK_AUTO", 4.0, REAL32, 1.0, 80.0),  # m/s^3
        Param("MPC_XY_TRAJ_P", 0.5, REAL32, 0.1, 1.0),  # share of MPC_ACC_HOR taken in a turn
        Param("MPC_LAND_SPEED", 0.7, REAL32, 0.6, 4.0),  # m/s
        Param("NAV_ACC_RAD", 2.0, REAL32, 0.05, 200.0),  # m
        Param("MIS_TAKEOFF_ALT", 2.5, REAL32, 0.0, 100.0),  # m
        Param("RTL_RETURN_ALT", 30.0, REAL32, 0.0, 150.0),  # m
        Param("RTL_CONE_ANG", 45.0, REAL32, 0.0, 90.0),  # deg; the mock returns at RTL_RETURN_ALT
        Param("COM_RC_IN_MODE", 1, INT32, 0, 4),
        Param("NAV_DLL_ACT", 0, INT32, 0, 6),
        Param("GF_ACTION", 2, INT32, 0, 5),  # 2 hold; the fence is stored, not enforced
        Param("GF_MAX_VER_DIST", 0.0, REAL32, 0.0, 10000.0),  # m above home; 0: none
    ]


class ParamTable:
    def __init__(self, flavor_name: str, sysid: int) -> None:
        self.bytewise = flavor_name == "px4"
        table = _px4_table(sysid) if self.bytewise else _ardupilot_table(sysid)
        self._params = table
        self._by_name = {p.name: p for p in table}

    def __len__(self) -> int:
        return len(self._params)

    def __getitem__(self, name: str) -> float:
        return self._by_name[name].value

    def index_of(self, name: str) -> int:
        return self._params.index(self._by_name[name])

    def by_index(self, index: int) -> Param | None:
        return self._params[index] if 0 <= index < len(self._params) else None

    def by_name(self, name: str) -> Param | None:
        return self._by_name.get(name)

    def encode(self, p: Param) -> float:
        """The float that goes into PARAM_VALUE.param_value."""
        if self.bytewise and p.ptype != REAL32:
            return struct.unpack("<f", struct.pack("<i", int(p.value)))[0]
        return float(p.value)

    def decode(self, p: Param, wire: float) -> float:
        if self.bytewise and p.ptype != REAL32:
            return float(struct.unpack("<i", struct.pack("<f", wire))[0])
        return float(wire)

    def set(self, name: str, wire_value: float) -> Param | None:
        """Set from a PARAM_SET value; returns the parameter or None if unknown. Out-of-range or
        non-finite values are clamped/ignored as firmware does (the echoed PARAM_VALUE shows the truth)."""
        p = self._by_name.get(name)
        if p is None:
            return None
        value = self.decode(p, wire_value)
        if not math.isfinite(value):
            return p
        value = min(max(value, p.minimum), p.maximum)
        if p.ptype != REAL32:
            value = float(round(value))
        p.value = value
        return p

    def set_internal(self, name: str, value: float) -> None:
        self._by_name[name].value = value


def param_name(raw: Any) -> str:
    """PARAM_*'s param_id as a str (NUL-padded bytes or str on the wire)."""
    if isinstance(raw, bytes):
        raw = raw.decode("ascii", "replace")
    return str(raw).split("\x00", 1)[0].strip()


class ParamService:
    """The parameter protocol over one vehicle's table: PARAM_REQUEST_LIST / _READ / PARAM_SET."""

    def __init__(
        self,
        params: ParamTable,
        send: Callable[[Any, Any], None],
        broadcast: Callable[[Any], None],
    ) -> None:
        self.params, self._send, self._broadcast = params, send, broadcast

    def _value_msg(self, p: Param, index: int) -> Any:
        return mavlink.MAVLink_param_value_message(
            p.name.encode(), self.params.encode(p), p.ptype, len(self.params), index
        )

    def _send_value(self, link: Any, index: int) -> None:
        p = self.params.by_index(index)
        if p is not None:
            self._send(link, self._value_msg(p, index))

    def request_list(self, link: Any, m: Any, now: float) -> None:
        for i in range(len(self.params)):
            self._send_value(link, i)

    def request_read(self, link: Any, m: Any, now: float) -> None:
        if m.param_index >= 0:
            self._send_value(link, m.param_index)
            return
        name = param_name(m.param_id)
        if self.params.by_name(name) is not None:
            self._send_value(link, self.params.index_of(name))

    def set(self, link: Any, m: Any, now: float) -> None:
        name = param_name(m.param_id)
        p = self.params.set(name, m.param_value)
        if p is None:
            log.info("PARAM_SET of unknown %r ignored", name)
            return
        # every GCS hears the new value (so a second GCS stays in sync), as both firmwares do
        self._broadcast(self._value_msg(p, self.params.index_of(name)))
