"""Telemetry the way a ground station gets it, on a freshly started real ArduCopter: it streams nothing
unasked (tests/conformance/test_vehicle_behaviour.py shows it), ``Vehicle.connect`` asks for it, and
``wait_ready`` returns once the vehicle would arm."""

from __future__ import annotations

import time
from typing import Any

import pytest

from uavnav.link.vehicle import MAV, TELEMETRY_STREAMS, Vehicle

pytestmark = [pytest.mark.real_sitl, pytest.mark.integration]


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


def _reboot(url: str) -> dict[str, Any]:
    with Vehicle.connect(url) as v:
        v.wait_ready(30.0)
        assert v.requests is not None
        rounds = v.requests.rounds
        got: dict[str, Any] = {"reboot": v.command_result(MAV.MAV_CMD_PREFLIGHT_REBOOT_SHUTDOWN, 1)}
        sent_s = time.monotonic()
        # ArduCopter SITL answers ACCEPTED and its streams stop (measured: 4.5 s without a position
        # report while heartbeats went on; whether its clock starts again depends on the build). uavnav
        # sees the silence or the restart, asks again, and the reports come back
        deadline = sent_s + 60.0
        while time.monotonic() < deadline:
            pos = v.telemetry.position
            if v.requests.rounds > rounds and pos is not None and pos.received_s > sent_s + 1.0:
                break
            time.sleep(0.2)
        got["rounds"] = v.requests.rounds - rounds
        pos = v.telemetry.position
        got["reports_back"] = pos is not None and pos.received_s > sent_s + 1.0
        v.wait_ready(60.0)
        return got


def test_telemetry_is_asked_for_again_after_arducopter_reboots(real_ardupilot: Any) -> None:
    got = real_ardupilot.call(_reboot, real_ardupilot.url)
    assert got["reboot"] == MAV.MAV_RESULT_ACCEPTED
    assert got["rounds"] >= 1 and got["reports_back"], got
