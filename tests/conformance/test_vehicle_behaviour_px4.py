"""Vehicle behaviour, PX4 flavour: one scripted session on ``sitl_mock --flavor px4`` and on the real PX4
(SIH), asserting the same observable answers.

In order: what streams unasked (PX4 streams its GCS-link set without being asked) and what
SET_MESSAGE_INTERVAL / REQUEST_MESSAGE / REQUEST_DATA_STREAM change; mode changes by DO_SET_MODE
(PX4's main/sub modes) and their refusals; MISSION_START without a mission; takeoff, a mission in
AUTO.MISSION, RTL down to the automatic disarm, with the landed states on the way. Arming before the
estimator is ready is not part of it: the real PX4 is ready about a second after it starts, before a
test can ask (docs/autopilots.md, "Mock vs firmware: vehicle behaviour").
"""

from __future__ import annotations

import math
import time
from typing import Any

import pytest
from pymavlink.dialects.v20 import ardupilotmega as M

from tests.conformance.test_vehicle_behaviour import RawGcs, _types, follow_landed_states
from uavnav.link.vehicle import Vehicle, mode_number
from uavnav.mission import Flavour, Mission
from uavnav.mission.items import MissionItem

pytestmark = pytest.mark.integration

UNASKED = {"GLOBAL_POSITION_INT", "GPS_RAW_INT", "SYS_STATUS", "EXTENDED_SYS_STATE", "HOME_POSITION",
           "MISSION_CURRENT", "ATTITUDE", "VFR_HUD", "LOCAL_POSITION_NED"}


def _streams(url: str, sysid: int) -> dict[str, Any]:
    gcs = RawGcs(url, sysid)
    try:
        out: dict[str, Any] = {}
        gcs.collect(3.0, until=lambda m: m.get_type() == "HEARTBEAT")
        seen: set[str] = set()

        def all_seen(m: Any) -> bool:
            seen.add(m.get_type())
            return seen >= UNASKED

        gcs.collect(8.0, until=all_seen)  # HOME_POSITION, the slowest, comes at 0.5 Hz
        out["unasked"] = seen
        gpi = M.MAVLINK_MSG_ID_GLOBAL_POSITION_INT
        out["off_ack"], _ = gcs.command(M.MAV_CMD_SET_MESSAGE_INTERVAL, gpi, -1)
        gcs.collect(0.3)
        out["after_off"] = _types(gcs.collect(0.6))
        out["interval_ack"], _ = gcs.command(M.MAV_CMD_SET_MESSAGE_INTERVAL, gpi, 200_000)
        gcs.collect(0.2)
        out["after_interval"] = _types(gcs.collect(0.6))
        out["unknown_ack"], _ = gcs.command(M.MAV_CMD_SET_MESSAGE_INTERVAL, 12345, 100_000)
        out["home_ack"], got = gcs.command(M.MAV_CMD_REQUEST_MESSAGE, M.MAVLINK_MSG_ID_HOME_POSITION)
        out["home_got"] = "HOME_POSITION" in _types(got)
        gcs.conn.mav.request_data_stream_send(sysid, 1, M.MAV_DATA_STREAM_ALL, 0, 0)  # ignored by PX4
        gcs.collect(0.3)
        out["after_stream_stop"] = _types(gcs.collect(0.6))
        return out
    finally:
        gcs.close()


def test_streams_unasked_and_on_request(px4_vehicle: Any) -> None:
    t = px4_vehicle
    got = t.call(_streams, t.url, t.sysid)
    assert got["unasked"] >= UNASKED, UNASKED - got["unasked"]
    assert got["off_ack"] == M.MAV_RESULT_ACCEPTED
    assert "GLOBAL_POSITION_INT" not in got["after_off"]
    assert got["interval_ack"] == M.MAV_RESULT_ACCEPTED
    assert "GLOBAL_POSITION_INT" in got["after_interval"]
    assert got["unknown_ack"] == M.MAV_RESULT_FAILED
    assert got["home_ack"] == M.MAV_RESULT_ACCEPTED and got["home_got"]
    assert {"GPS_RAW_INT", "SYS_STATUS", "ATTITUDE"} <= got["after_stream_stop"]


def _modes(url: str) -> dict[str, Any]:
    out: dict[str, Any] = {}
    with Vehicle.connect(url) as v:
        v.wait_ready(60.0)
        out["prearm"] = v.telemetry.prearm_ok
        out["modes"] = {}
        for name in ("POSCTL", "AUTO.TAKEOFF", "AUTO.MISSION", "AUTO.LOITER"):
            number, params = mode_number(Flavour.PX4, name)
            result = v.command_result(M.MAV_CMD_DO_SET_MODE, *params)
            if result == M.MAV_RESULT_ACCEPTED:
                v.telemetry.wait_for(lambda t, n=number: t.custom_mode == n, 3.0, f"HEARTBEAT in {name}")
            out["modes"][name] = result
        out["start_empty"] = v.command_result(M.MAV_CMD_MISSION_START, 0, 0)
        out["arm"] = v.command_result(M.MAV_CMD_COMPONENT_ARM_DISARM, 1)
        v.telemetry.wait_for(lambda t: t.armed, 3.0, "armed HEARTBEAT")
        out["disarm"] = v.command_result(M.MAV_CMD_COMPONENT_ARM_DISARM, 0)
        v.telemetry.wait_for(lambda t: not t.armed, 3.0, "disarmed HEARTBEAT")
    return out


def test_modes_and_arming(px4_vehicle: Any) -> None:
    t = px4_vehicle
    got = t.call(_modes, t.url)
    assert got["prearm"] is None  # PX4 puts no MAV_SYS_STATUS_PREARM_CHECK in SYS_STATUS
    # disarmed, every one is taken, AUTO.MISSION without a mission too (armed, PX4 refuses that one)
    assert got["modes"] == dict.fromkeys(("POSCTL", "AUTO.TAKEOFF", "AUTO.MISSION", "AUTO.LOITER"),
                                         M.MAV_RESULT_ACCEPTED)
    assert got["start_empty"] == M.MAV_RESULT_DENIED  # "Mission start denied! No valid mission"
    assert got["arm"] == M.MAV_RESULT_ACCEPTED
    assert got["disarm"] == M.MAV_RESULT_ACCEPTED


def _flight(url: str) -> dict[str, Any]:
    out: dict[str, Any] = {}
    with Vehicle.connect(url) as v:
        landed = follow_landed_states(v)
        v.wait_ready(60.0)       # a fresh PX4 refuses arming for a while (this test may run first)
        home = v.home()
        v.takeoff(10.0, timeout_s=60.0)
        out["in_air"] = list(landed)
        # PX4 takes a new takeoff altitude in the air (AUTO.TAKEOFF again); ArduCopter refuses it
        out["takeoff_in_air"] = v.command_result(M.MAV_CMD_NAV_TAKEOFF, math.nan, 0, 0, math.nan, math.nan,
                                                 math.nan, home.alt_m + 12.0)
        out["disarm_in_air"] = v.command_result(M.MAV_CMD_COMPONENT_ARM_DISARM, 0)
        north = round(15.0 / 111_320.0 * 1e7)
        lat, lon = round(home.lat_deg * 1e7), round(home.lon_deg * 1e7)
        rel, wp = M.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT, M.MAV_CMD_NAV_WAYPOINT
        items = [MissionItem(seq=0, frame=rel, command=wp, x=lat + north, y=lon, z=10.0),
                 MissionItem(seq=1, frame=rel, command=wp, x=lat, y=lon, z=10.0)]
        v.upload_mission(Mission(items=items, flavour=Flavour.PX4))
        # PX4's commander denies MISSION_START ("No valid mission") until its navigator has checked the
        # new mission, which at speed-up 10 can come after the upload's ACK: asked again for up to 10 s
        # (3 s were not always enough with another SITL beside it on the 2 cores)
        deadline = time.monotonic() + 10.0
        while True:
            out["mission_start"] = v.command_result(M.MAV_CMD_MISSION_START, 0, 0)
            if out["mission_start"] != M.MAV_RESULT_DENIED or time.monotonic() > deadline:
                break
            time.sleep(0.2)
        mission_mode, _ = mode_number(Flavour.PX4, "AUTO.MISSION")
        v.telemetry.wait_for(lambda t: t.custom_mode == mission_mode, 10.0, "AUTO.MISSION")
        v.wait_item_reached(0, timeout_s=60.0)
        out["rtl"] = v.command_result(M.MAV_CMD_NAV_RETURN_TO_LAUNCH)
        rtl_mode, _ = mode_number(Flavour.PX4, "AUTO.RTL")
        v.telemetry.wait_for(lambda t: t.custom_mode == rtl_mode, 3.0, "AUTO.RTL")
        v.telemetry.wait_for(lambda t: not t.armed, 120.0, "the automatic disarm after landing")
        time.sleep(0.5)
        out["landed"] = list(landed)
    return out


def test_takeoff_mission_and_rtl(px4_vehicle: Any) -> None:
    t = px4_vehicle
    got = t.call(_flight, t.url)
    assert got["in_air"][:1] == [M.MAV_LANDED_STATE_ON_GROUND]
    assert M.MAV_LANDED_STATE_TAKEOFF in got["in_air"]
    assert got["takeoff_in_air"] == M.MAV_RESULT_ACCEPTED
    assert got["disarm_in_air"] == M.MAV_RESULT_TEMPORARILY_REJECTED
    assert got["mission_start"] == M.MAV_RESULT_ACCEPTED
    assert got["rtl"] == M.MAV_RESULT_ACCEPTED
    assert got["landed"][-2:] == [M.MAV_LANDED_STATE_LANDING, M.MAV_LANDED_STATE_ON_GROUND], got["landed"]
