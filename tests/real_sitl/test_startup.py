"""The real firmwares start, speak MAVLink on the private loopback and stop by PID."""

from __future__ import annotations

import pytest
from pymavlink import mavutil

pytestmark = [pytest.mark.real_sitl, pytest.mark.integration]


def _heartbeat(url: str) -> object:
    conn = mavutil.mavlink_connection(url, source_system=250)
    try:
        return conn.recv_match(type="HEARTBEAT", blocking=True, timeout=10)
    finally:
        conn.close()


@pytest.mark.parametrize("kind", ["ardupilot", "px4"])
def test_firmware_sends_heartbeat(kind: str, request: pytest.FixtureRequest) -> None:
    ap = request.getfixturevalue(f"real_{kind}")
    hb = ap.call(_heartbeat, ap.url)
    assert hb is not None
    assert hb.autopilot == (mavutil.mavlink.MAV_AUTOPILOT_ARDUPILOTMEGA if kind == "ardupilot"
                            else mavutil.mavlink.MAV_AUTOPILOT_PX4)
