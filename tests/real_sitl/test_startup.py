"""The real firmwares start, speak MAVLink on the private loopback and stop by PID."""

from __future__ import annotations

from typing import Any

import pytest
from pymavlink import mavutil

pytestmark = pytest.mark.integration


def _heartbeat(url: str) -> Any:
    conn = mavutil.mavlink_connection(url, source_system=250)
    try:
        return conn.recv_match(type="HEARTBEAT", blocking=True, timeout=10)
    finally:
        conn.close()


def test_arducopter_sends_heartbeat(real_ardupilot: Any) -> None:
    hb = real_ardupilot.call(_heartbeat, real_ardupilot.url)
    assert hb is not None and hb.autopilot == mavutil.mavlink.MAV_AUTOPILOT_ARDUPILOTMEGA


def test_px4_sends_heartbeat(real_px4: Any) -> None:
    hb = real_px4.call(_heartbeat, real_px4.url)
    assert hb is not None and hb.autopilot == mavutil.mavlink.MAV_AUTOPILOT_PX4
