"""Vehicle behaviour, ArduPilot flavour: one scripted session on ``sitl_mock --flavor ardupilot`` and on the
real ArduCopter, asserting the same observable answers.

In order (the target lives for the module): what arrives unasked; what SET_MESSAGE_INTERVAL,
REQUEST_MESSAGE and REQUEST_DATA_STREAM turn on and their COMMAND_ACKs; arming before the position
estimate is ready (refused, FAILED, a STATUSTEXT "Arm: <check>") and after; mode changes by
DO_SET_MODE; takeoff in GUIDED with the landed states it passes through; an AUTO mission started with
MISSION_START; a second upload, which keeps the first one's item index; RTL down to an automatic disarm.
PX4 is in test_vehicle_behaviour_px4.py (one firmware per module). Differences that remain are in
docs/autopilots.md, "Mock vs firmware: vehicle behaviour".
"""

from __future__ import annotations

import contextlib
import math
import socket
import time
from collections.abc import Callable, Iterable
from typing import Any

import pytest
from pymavlink import mavutil
from pymavlink.dialects.v20 import ardupilotmega as M

from uavnav.link.vehicle import Vehicle, mode_number
from uavnav.mission import Flavour, Mission
from uavnav.mission.items import MissionItem

pytestmark = pytest.mark.integration

STREAMED = ("GLOBAL_POSITION_INT", "GPS_RAW_INT", "SYS_STATUS", "EXTENDED_SYS_STATE", "ATTITUDE", "VFR_HUD",
            "LOCAL_POSITION_NED", "MISSION_CURRENT")


class RawGcs:
    """A bare pymavlink ground station that asks for nothing by itself."""

    def __init__(self, url: str, sysid: int) -> None:
        self.target = sysid
        self.conn = mavutil.mavlink_connection(url, source_system=245, source_component=190)
        # our own MAVLink 2 codec: mavutil's module-wide dialect is whatever was set last in this process
        self.conn.mav = M.MAVLink(self.conn, srcSystem=245, srcComponent=190)
        self.conn.mav.robust_parsing = True
        self.conn.WIRE_PROTOCOL_VERSION = "2.0"
        self.conn.first_byte = False
        self._hb = 0.0
        # the real PX4 at speed-up 10 streams ~1,600 messages per wall second: a default socket buffer
        # overflows while this process parses on a busy machine, and a COMMAND_ACK is lost with it
        port = getattr(self.conn, "port", None)
        if isinstance(port, socket.socket):
            for option in (getattr(socket, "SO_RCVBUFFORCE", None), socket.SO_RCVBUF):
                if option is not None:
                    with contextlib.suppress(OSError):
                        port.setsockopt(socket.SOL_SOCKET, option, 8 << 20)
                        break

    def close(self) -> None:
        self.conn.close()

    def collect(self, duration_s: float, until: Callable[[Any], bool] | None = None) -> list[Any]:
        """Every message from the vehicle for ``duration_s`` (or until ``until(msg)``), heartbeating."""
        out: list[Any] = []
        end = time.monotonic() + duration_s
        while time.monotonic() < end:
            if time.monotonic() - self._hb > 0.5:
                self.conn.mav.heartbeat_send(M.MAV_TYPE_GCS, M.MAV_AUTOPILOT_INVALID, 0, 0, 0)
                self._hb = time.monotonic()
            m = self.conn.recv_match(blocking=True, timeout=0.05)
            if m is None or m.get_srcSystem() != self.target:
                continue
            out.append(m)
            if until is not None and until(m):
                break
        return out

    def command(self, command: int, *params: float, tries: int = 8) -> tuple[int | None, list[Any]]:
        """(COMMAND_ACK result or None, everything received until the ACK and 0.3 s after it). Sent
        again (confirmation + 1) after 1 s without an answer, as the command protocol has it."""
        p = [*params] + [0.0] * (7 - len(params))
        got: list[Any] = []
        acks: list[Any] = []
        for confirmation in range(tries):
            self.conn.mav.command_long_send(self.target, 1, command, confirmation, *p)
            got += self.collect(1.0, until=lambda m: m.get_type() == "COMMAND_ACK" and m.command == command)
            acks = [m for m in got if m.get_type() == "COMMAND_ACK" and m.command == command]
            if acks:
                # after a resend, the answer to the other copy may still come: wait it out, or the next
                # command of this id takes it for its own (COMMAND_ACK names no request)
                got += self.collect(1.0 if confirmation else 0.3)
                break
        return (acks[0].result if acks else None), got


def _types(msgs: Iterable[Any]) -> set[str]:
    return {m.get_type() for m in msgs}


def _texts(msgs: Iterable[Any]) -> list[str]:
    return [m.text for m in msgs if m.get_type() == "STATUSTEXT"]


# ------------------------------------------------------------------------------------ telemetry
def _unasked_and_requests(url: str, sysid: int) -> dict[str, Any]:
    gcs = RawGcs(url, sysid)
    try:
        out: dict[str, Any] = {}
        first = gcs.collect(3.0, until=lambda m: m.get_type() == "HEARTBEAT")
        # at once, before the position estimate exists (home comes ~20 s of simulated time after boot)
        out["early_arm"], got = gcs.command(M.MAV_CMD_COMPONENT_ARM_DISARM, 1)
        out["early_texts"] = _texts(got)
        got += gcs.collect(1.0)
        out["unasked"] = _types(first + got)
        gpi = M.MAVLINK_MSG_ID_GLOBAL_POSITION_INT
        out["interval_ack"], got = gcs.command(M.MAV_CMD_SET_MESSAGE_INTERVAL, gpi, 100_000)
        got += gcs.collect(0.6)
        out["after_interval"] = _types(got)
        out["off_ack"], _ = gcs.command(M.MAV_CMD_SET_MESSAGE_INTERVAL, gpi, -1)
        gcs.collect(0.3)
        out["after_off"] = _types(gcs.collect(0.6))
        out["unknown_ack"], got = gcs.command(M.MAV_CMD_SET_MESSAGE_INTERVAL, 12345, 100_000)
        out["unknown_texts"] = _texts(got)
        out["too_fast_ack"], got = gcs.command(M.MAV_CMD_SET_MESSAGE_INTERVAL, gpi, 5)
        out["too_fast_texts"] = _texts(got)
        out["request_ack"], got = gcs.command(M.MAV_CMD_REQUEST_MESSAGE, M.MAVLINK_MSG_ID_SYS_STATUS)
        out["request_got"] = [m.get_type() for m in got].count("SYS_STATUS")
        out["request_unknown_ack"], _ = gcs.command(M.MAV_CMD_REQUEST_MESSAGE, 12345)
        gcs.conn.mav.request_data_stream_send(sysid, 1, M.MAV_DATA_STREAM_POSITION, 2, 1)
        gcs.collect(0.3)
        out["position_stream"] = _types(gcs.collect(0.8))
        gcs.conn.mav.request_data_stream_send(sysid, 1, M.MAV_DATA_STREAM_POSITION, 0, 0)
        gcs.collect(0.3)
        out["stream_off"] = _types(gcs.collect(0.6))
        return out
    finally:
        gcs.close()


def test_arming_refused_early_and_streams_only_what_is_asked_for(ardupilot_vehicle: Any) -> None:
    t = ardupilot_vehicle
    got = t.call(_unasked_and_requests, t.url, t.sysid)
    assert got["early_arm"] == M.MAV_RESULT_FAILED
    # the firmware names the first check that fails, which depends on how far its EKF has got
    # ("Arm: Accels inconsistent", "Arm: EKF attitude is bad", "Arm: Need Position Estimate", ...)
    assert any(text.startswith("Arm: ") for text in got["early_texts"]), got["early_texts"]
    assert "HEARTBEAT" in got["unasked"]
    assert not got["unasked"] & set(STREAMED), got["unasked"]
    assert got["interval_ack"] == M.MAV_RESULT_ACCEPTED
    assert "GLOBAL_POSITION_INT" in got["after_interval"]
    assert not got["after_interval"] & {"GPS_RAW_INT", "SYS_STATUS", "ATTITUDE"}
    assert got["off_ack"] == M.MAV_RESULT_ACCEPTED
    assert "GLOBAL_POSITION_INT" not in got["after_off"]
    assert got["unknown_ack"] == M.MAV_RESULT_DENIED
    assert "No ap_message for mavlink id (12345)" in got["unknown_texts"]
    assert got["too_fast_ack"] == M.MAV_RESULT_DENIED
    assert any("too fast" in text for text in got["too_fast_texts"]), got["too_fast_texts"]
    assert got["request_ack"] == M.MAV_RESULT_ACCEPTED and got["request_got"] == 1
    assert got["request_unknown_ack"] == M.MAV_RESULT_FAILED
    # REQUEST_DATA_STREAM POSITION: the position messages (LOCAL_POSITION_NED only once the EKF has an
    # origin), nothing of the other streams
    assert "GLOBAL_POSITION_INT" in got["position_stream"]
    assert not got["position_stream"] & {"SYS_STATUS", "GPS_RAW_INT", "ATTITUDE", "EXTENDED_SYS_STATE"}
    assert not got["stream_off"] & {"GLOBAL_POSITION_INT", "LOCAL_POSITION_NED"}


# ------------------------------------------------------------------------------------ arming, modes
def _arming(url: str) -> dict[str, Any]:
    out: dict[str, Any] = {}
    with Vehicle.connect(url) as v:
        v.wait_ready(60.0)
        out["modes"] = {}
        for name in ("GUIDED", "LOITER", "AUTO", "RTL", "LAND", "STABILIZE"):
            number, params = mode_number(Flavour.ARDUPILOT, name)
            result = v.command_result(M.MAV_CMD_DO_SET_MODE, *params)
            v.telemetry.wait_for(lambda t, n=number: t.custom_mode == n, 3.0, f"HEARTBEAT in {name}")
            out["modes"][name] = result
        out["start_empty"] = v.command_result(M.MAV_CMD_MISSION_START, 0, 0)  # no mission uploaded yet
        v.telemetry.wait_for(lambda t: t.custom_mode == 3, 3.0, "AUTO after MISSION_START")
        v.set_mode("GUIDED")
        out["takeoff_disarmed"] = v.command_result(M.MAV_CMD_NAV_TAKEOFF, 0, 0, 0, math.nan, math.nan,
                                                   math.nan, 10)
        # wait_ready waited for the vehicle's own pre-arm verdict too: one attempt must do
        out["prearm_reported"] = v.telemetry.prearm_ok
        since = time.monotonic()
        out["armed"] = v.command_result(M.MAV_CMD_COMPONENT_ARM_DISARM, 1)
        time.sleep(0.2)
        out["arm_texts"] = [s.text for s in v.statustexts() if s.received_s >= since]
        if out["armed"] != M.MAV_RESULT_ACCEPTED:
            return out
        v.telemetry.wait_for(lambda t: t.armed, 3.0, "armed HEARTBEAT")
        out["disarm"] = v.command_result(M.MAV_CMD_COMPONENT_ARM_DISARM, 0)
        v.telemetry.wait_for(lambda t: not t.armed, 3.0, "disarmed HEARTBEAT")
    return out


def test_modes_and_arming_when_ready(ardupilot_vehicle: Any) -> None:
    t = ardupilot_vehicle
    got = t.call(_arming, t.url)
    # disarmed on the ground, with no mission: every one of these is accepted and shown in the HEARTBEAT
    assert got["modes"] == dict.fromkeys(("GUIDED", "LOITER", "AUTO", "RTL", "LAND", "STABILIZE"),
                                         M.MAV_RESULT_ACCEPTED)
    assert got["start_empty"] == M.MAV_RESULT_ACCEPTED  # and it is in AUTO (PX4 refuses: DENIED)
    assert got["takeoff_disarmed"] == M.MAV_RESULT_FAILED
    assert got["prearm_reported"] is True  # SYS_STATUS carries MAV_SYS_STATUS_PREARM_CHECK
    assert got["armed"] == M.MAV_RESULT_ACCEPTED, got["arm_texts"]
    assert got["disarm"] == M.MAV_RESULT_ACCEPTED


def follow_landed_states(v: Vehicle) -> list[int]:
    """Wait until ``v`` is ready; then the landed states it reports, in order, are appended to the list
    returned (starting with the current one, which may have come before the subscription)."""
    landed: list[int] = []

    def on_state(m: Any) -> None:
        if not landed or landed[-1] != m.landed_state:
            landed.append(int(m.landed_state))

    v.conn.subscribe(on_state, ("EXTENDED_SYS_STATE",))
    v.wait_ready(60.0)
    v.telemetry.wait_for(lambda t: t.landed_state is not None, 3.0, "EXTENDED_SYS_STATE")
    before = int(v.telemetry.landed_state or 0)
    if not landed or landed[0] != before:
        landed.insert(0, before)
    return landed


# ------------------------------------------------------------------------------------ flight
def _flight(url: str) -> dict[str, Any]:
    out: dict[str, Any] = {}
    with Vehicle.connect(url) as v:
        landed = follow_landed_states(v)
        v.takeoff(10.0, timeout_s=60.0)
        out["in_air"] = list(landed)
        out["takeoff_in_air"] = v.command_result(M.MAV_CMD_NAV_TAKEOFF, 0, 0, 0, math.nan, math.nan,
                                                 math.nan, 20)
        out["disarm_in_air"] = v.command_result(M.MAV_CMD_COMPONENT_ARM_DISARM, 0)
        home = v.home()
        north = round(15.0 / 111_320.0 * 1e7)
        lat, lon = round(home.lat_deg * 1e7), round(home.lon_deg * 1e7)
        rel = M.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT
        wp = M.MAV_CMD_NAV_WAYPOINT
        items = [MissionItem(seq=0, frame=M.MAV_FRAME_GLOBAL_INT, command=wp, x=lat, y=lon, z=home.alt_m),
                 MissionItem(seq=1, frame=rel, command=wp, x=lat + north, y=lon, z=10.0),
                 MissionItem(seq=2, frame=rel, command=wp, x=lat, y=lon, z=10.0)]
        v.upload_mission(Mission(items=items, flavour=Flavour.ARDUPILOT))
        out["mission_start"] = v.command_result(M.MAV_CMD_MISSION_START, 0, 0)
        v.telemetry.wait_for(lambda t: t.custom_mode == 3, 3.0, "AUTO")
        v.wait_item_reached(1, timeout_s=60.0)
        v.telemetry.wait_for(lambda t: t.current_seq == 2, 10.0, "item 2 current")
        # the same mission again, out of AUTO: the index stays where the old one was, and a bare
        # MISSION_START would resume there; Vehicle.start_mission starts at the first item
        v.set_mode("GUIDED")
        v.upload_mission(Mission(items=items, flavour=Flavour.ARDUPILOT))
        time.sleep(1.0)
        out["current_after_upload"] = v.mission_progress().current_seq
        seqs: list[int] = []
        v.conn.subscribe(lambda m: seqs.append(int(m.seq)), ("MISSION_CURRENT",))
        v.start_mission()
        v.wait_item_reached(2, timeout_s=60.0)
        out["current_after_start"] = seqs
        out["rtl"] = v.command_result(M.MAV_CMD_NAV_RETURN_TO_LAUNCH)
        v.telemetry.wait_for(lambda t: t.custom_mode == 6, 3.0, "RTL")
        v.telemetry.wait_for(lambda t: not t.armed, 120.0, "the automatic disarm after landing")
        time.sleep(0.5)
        out["landed"] = list(landed)
    return out


def test_takeoff_auto_and_rtl(ardupilot_vehicle: Any) -> None:
    t = ardupilot_vehicle
    got = t.call(_flight, t.url)
    assert got["in_air"][:1] == [M.MAV_LANDED_STATE_ON_GROUND]
    assert M.MAV_LANDED_STATE_TAKEOFF in got["in_air"]
    assert got["takeoff_in_air"] == M.MAV_RESULT_FAILED
    assert got["disarm_in_air"] == M.MAV_RESULT_FAILED
    assert got["mission_start"] == M.MAV_RESULT_ACCEPTED
    assert got["current_after_upload"] == 2   # AP_Mission keeps its index across a write
    assert 1 in got["current_after_start"], got["current_after_start"]
    assert got["rtl"] == M.MAV_RESULT_ACCEPTED
    after = got["landed"][len(got["in_air"]) - 1:]
    assert after[-2:] == [M.MAV_LANDED_STATE_LANDING, M.MAV_LANDED_STATE_ON_GROUND], got["landed"]
