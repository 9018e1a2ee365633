"""The MAVLink parameter protocol, one parameter at a time, as a state machine (driven by ``drive``).

    read:  PARAM_REQUEST_READ(name)          -> PARAM_VALUE(name)
    write: PARAM_SET(name, value, type)      -> PARAM_VALUE(name, the value now in force)

Both are resent on a timeout (the protocol has no ACK of its own: the PARAM_VALUE echo is the answer).
A write is done when the echo comes back; the vehicle may have clamped or refused the value, so the
caller compares what it got. PX4 packs integer parameters byte-wise into PARAM_VALUE's float
(MAV_PROTOCOL_CAPABILITY_PARAM_ENCODE_BYTEWISE); ArduPilot sends every value as a float cast
(PARAM_ENCODE_C_CAST). See https://mavlink.io/en/services/parameter.html.
"""

from __future__ import annotations

import struct
from typing import Any

from uavnav.errors import LinkTimeout
from uavnav.link.connection import MAV
from uavnav.link.machine import Machine

INT_TYPES = frozenset({MAV.MAV_PARAM_TYPE_UINT8, MAV.MAV_PARAM_TYPE_INT8, MAV.MAV_PARAM_TYPE_UINT16,
                       MAV.MAV_PARAM_TYPE_INT16, MAV.MAV_PARAM_TYPE_UINT32, MAV.MAV_PARAM_TYPE_INT32})


def encode(value: float, param_type: int, *, bytewise: bool) -> float:
    """The float PARAM_SET carries for ``value`` of ``param_type``."""
    if bytewise and param_type in INT_TYPES:
        return struct.unpack("<f", struct.pack("<i", round(value)))[0]
    return float(value)


def decode(wire: float, param_type: int, *, bytewise: bool) -> float:
    """The value a PARAM_VALUE's float stands for."""
    if bytewise and param_type in INT_TYPES:
        return float(struct.unpack("<i", struct.pack("<f", wire))[0])
    return float(wire)


class ParamMachine(Machine):
    """Read (``value`` None) or write one parameter; ``result()`` is (value, MAV_PARAM_TYPE) in force."""

    MESSAGE_TYPES = frozenset({"PARAM_VALUE"})

    def __init__(self, send: Any, name: str, value: float | None = None, *,
                 param_type: int = MAV.MAV_PARAM_TYPE_REAL32, bytewise: bool = False, **kw: Any) -> None:
        super().__init__(send, **kw)
        if not 1 <= len(name) <= 16:
            raise ValueError(f"parameter name {name!r}: expected 1..16 characters")
        self.name, self.value, self.param_type, self.bytewise = name, value, param_type, bytewise

    def _message(self) -> Any:
        name = self.name.encode("ascii")
        if self.value is None:
            return MAV.MAVLink_param_request_read_message(self.target_system, self.target_component, name, -1)
        wire = encode(self.value, self.param_type, bytewise=self.bytewise)
        return MAV.MAVLink_param_set_message(self.target_system, self.target_component, name, wire,
                                             self.param_type)

    def start(self, now: float) -> None:
        self._send(self._message())
        self._sent_fresh(now)
        self._arm(now, self.config.timeout_s)

    def handle(self, msg: Any, now: float) -> None:
        if msg.get_type() != "PARAM_VALUE" or msg.get_srcSystem() != self.target_system:
            return
        got = msg.param_id
        if isinstance(got, bytes):
            got = got.decode("ascii", "replace")
        if got.rstrip("\x00") != self.name:
            return
        self._answered(now)
        self._finish((decode(msg.param_value, msg.param_type, bytewise=self.bytewise), int(msg.param_type)))

    def _on_timeout(self, now: float) -> None:
        self._send(self._message())
        self._arm(now, self.config.timeout_s)

    def _give_up(self, now: float) -> None:
        what = "read" if self.value is None else f"set to {self.value:g}"
        self._fail(LinkTimeout(f"no PARAM_VALUE for {self.name} ({what}) from system {self.target_system} "
                               f"on {self.link_name} after {self.config.retries} retries"))


def _run(vehicle: Any, machine: ParamMachine) -> tuple[float, int]:
    from uavnav.link.machine import drive

    return drive(vehicle.conn, machine)


def _bytewise(vehicle: Any) -> bool:
    from uavnav.mission.mission import Flavour

    return vehicle.flavour == Flavour.PX4


def get_param(vehicle: Any, name: str) -> float:
    """A parameter's value on ``vehicle`` (uavnav.link.Vehicle); LinkTimeout if it does not answer."""
    m = ParamMachine(vehicle.conn.send, name, bytewise=_bytewise(vehicle), **vehicle.missions._kw())
    return _run(vehicle, m)[0]


def set_param(vehicle: Any, name: str, value: float, *, integer: bool = False) -> float:
    """Set a parameter on ``vehicle``; -> the value it holds now (compare: it may clamp or refuse)."""
    ptype = MAV.MAV_PARAM_TYPE_INT32 if integer else MAV.MAV_PARAM_TYPE_REAL32
    m = ParamMachine(vehicle.conn.send, name, value, param_type=ptype, bytewise=_bytewise(vehicle),
                     **vehicle.missions._kw())
    return _run(vehicle, m)[0]
