"""The real firmwares answer MAV_CMD_REQUEST_MESSAGE(HEARTBEAT) the way connecting relies on
(uavnav.link.connection.MavConnection.wait_vehicle): ArduCopter for any target system, COMMAND_ACK then
HEARTBEAT; PX4 only when addressed to its own system, HEARTBEAT then COMMAND_ACK. And a connect then
takes a round trip, not the wait for the next 1 Hz heartbeat."""

from __future__ import annotations

import time
from typing import Any

import pytest
from pymavlink import mavutil

from uavnav.link.connection import MavConnection

pytestmark = pytest.mark.integration
M = mavutil.mavlink


def _answers(url: str) -> dict[tuple[int, int], list[str]]:
    """What comes back within 0.3 s of a request to every system (0, 0) and to the vehicle's own."""
    conn = mavutil.mavlink_connection(url, source_system=250)
    try:
        conn.mav.heartbeat_send(M.MAV_TYPE_GCS, M.MAV_AUTOPILOT_INVALID, 0, 0, 0)  # (udpout: who we are)
        hb = conn.recv_match(type="HEARTBEAT", blocking=True, timeout=10)
        assert hb is not None
        out = {}
        for target in ((0, 0), (hb.get_srcSystem(), 0)):
            conn.mav.command_long_send(*target, M.MAV_CMD_REQUEST_MESSAGE, 0, M.MAVLINK_MSG_ID_HEARTBEAT,
                                       0, 0, 0, 0, 0, 0)
            seen, t = [], time.monotonic()
            while time.monotonic() - t < 0.3:
                m = conn.recv_match(type=["HEARTBEAT", "COMMAND_ACK"], blocking=True, timeout=0.05)
                if m is not None and (m.get_type() == "HEARTBEAT" or m.command == M.MAV_CMD_REQUEST_MESSAGE):
                    seen.append(m.get_type() if m.get_type() == "HEARTBEAT" else f"ACK {m.result}")
            out[target] = seen
        return out
    finally:
        conn.close()


def _connect_s(url: str) -> float:
    t0 = time.monotonic()
    with MavConnection.open(url, timeout_s=10):
        return time.monotonic() - t0


def test_arducopter_answers_a_heartbeat_request_to_any_system(real_ardupilot: Any) -> None:
    out = real_ardupilot.call(_answers, real_ardupilot.url)
    for target in out:
        assert out[target][:2] == [f"ACK {M.MAV_RESULT_ACCEPTED}", "HEARTBEAT"], out
    assert max(real_ardupilot.call(_connect_s, real_ardupilot.url) for _ in range(3)) < 0.5


def test_px4_answers_a_heartbeat_request_addressed_to_it(real_px4: Any) -> None:
    out = real_px4.call(_answers, real_px4.url)
    assert not any(a.startswith("ACK") for a in out[(0, 0)]), out   # PX4's evaluate_target_ok
    own = next(t for t in out if t != (0, 0))
    assert out[own][:2] == ["HEARTBEAT", f"ACK {M.MAV_RESULT_ACCEPTED}"], out
    assert max(real_px4.call(_connect_s, real_px4.url) for _ in range(3)) < 0.5
