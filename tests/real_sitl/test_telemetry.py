"""Telemetry the way a ground station gets it, on the real ArduCopter: nothing useful arrives unasked, and
``Vehicle.connect`` asks for it, so ``wait_ready`` works."""

from __future__ import annotations

from typing import Any

import pytest

from uavnav.errors import LinkTimeout
from uavnav.link.vehicle import MAV, TELEMETRY_STREAMS, Vehicle

pytestmark = [pytest.mark.real_sitl, pytest.mark.integration]


def _unasked(url: str) -> tuple[set[str], bool]:
    """Connect without asking for anything; what arrives, and whether wait_ready gives up."""
    seen: set[str] = set()
    with Vehicle.connect(url, telemetry=None, request_capabilities=False) as v:
        v.conn.subscribe(lambda m: seen.add(m.get_type()))
        try:
            v.wait_ready(2.0)
            timed_out = False
        except LinkTimeout:
            timed_out = True
    return seen, timed_out


def test_arducopter_streams_nothing_unasked(real_ardupilot: Any) -> None:
    # first in the module: no GCS has set an interval on this firmware yet
    seen, timed_out = real_ardupilot.call(_unasked, real_ardupilot.url)
    assert "HEARTBEAT" in seen
    assert not seen & {"GLOBAL_POSITION_INT", "GPS_RAW_INT", "SYS_STATUS", "EXTENDED_SYS_STATE"}
    assert timed_out


def _ready(url: str) -> dict[str, Any]:
    with Vehicle.connect(url) as v:
        v.wait_ready(30.0)
        v.position(timeout_s=2.0)
        v.telemetry.wait_for(lambda t: t.landed_state is not None, 2.0, "EXTENDED_SYS_STATE")
        assert v.requests is not None
        got = {"method": v.requests.method, "results": dict(v.requests.results),
               "landed": v.telemetry.landed_state, "home": v.telemetry.home, "fix": v.telemetry.gps_fix_type}
        # ready means ready to arm: ArduCopter has home seconds before its EKF position allows arming
        v.set_mode("GUIDED")
        got["arm"] = v.command_result(MAV.MAV_CMD_COMPONENT_ARM_DISARM, 1)
        got["texts"] = [s.text for s in v.statustexts()][-5:]
        if got["arm"] == MAV.MAV_RESULT_ACCEPTED:
            v.disarm()
        return got


def test_wait_ready_asks_for_telemetry_on_arducopter(real_ardupilot: Any) -> None:
    got = real_ardupilot.call(_ready, real_ardupilot.url)
    assert got["method"] == "message_interval"
    assert got["results"] == {s.message_id: MAV.MAV_RESULT_ACCEPTED for s in TELEMETRY_STREAMS}
    assert got["fix"] >= 3
    assert got["home"] is not None
    assert got["landed"] == MAV.MAV_LANDED_STATE_ON_GROUND
    assert got["arm"] == MAV.MAV_RESULT_ACCEPTED, got["texts"]
