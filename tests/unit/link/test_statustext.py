"""A vehicle's STATUSTEXT reason arrives whole: long texts joined from their MAVLink 2 chunks, PX4's
event marker (a trailing tab) dropped. The bytes are those the real PX4 v1.17 SITL sent on a refused arm
(issue 29: the reason was reported as "t\\t")."""

from __future__ import annotations

from typing import Any

from pymavlink.dialects.v20 import common as mav

from uavnav.link.connection import VehicleIdentity
from uavnav.link.vehicle import Telemetry


class _Conn:
    def subscribe(self, callback: Any, types: Any) -> Any:
        self.callback = callback
        return self


def _received(text: bytes, id_: int = 0, chunk_seq: int = 0, src: int = 1) -> Any:
    """A STATUSTEXT as decoded off the wire from system ``src``."""
    sender = mav.MAVLink(None, srcSystem=src, srcComponent=1)
    buf = mav.MAVLink_statustext_message(mav.MAV_SEVERITY_CRITICAL, text, id_, chunk_seq).pack(sender)
    return mav.MAVLink(None).decode(bytearray(buf))


def _telemetry() -> tuple[Telemetry, _Conn]:
    conn = _Conn()
    t = Telemetry(conn, VehicleIdentity(1, 1, mav.MAV_AUTOPILOT_PX4, mav.MAV_TYPE_QUADROTOR))  # type: ignore[arg-type]
    return t, conn


def test_px4s_two_chunk_refusal_is_joined_and_its_event_tab_dropped() -> None:
    t, conn = _telemetry()
    conn.callback(_received(b"Arming denied: Resolve system health failures firs", 0, 0))
    conn.callback(_received(b"t\t", 0, 1))
    conn.callback(_received(b"Armed by external command\t", 1, 0))
    assert [s.text for s in t.statustexts] == ["Arming denied: Resolve system health failures first",
                                               "Armed by external command"]


def test_a_chunk_that_does_not_follow_stays_a_text_of_its_own() -> None:
    t, conn = _telemetry()
    conn.callback(_received(b"PreArm: Need Position Estimate"))
    conn.callback(_received(b"tail", 7, 2))                 # chunk 2 of a text whose start was lost
    conn.callback(_received(b"from another system", src=2))  # not the vehicle's
    assert [s.text for s in t.statustexts] == ["PreArm: Need Position Estimate", "tail"]
