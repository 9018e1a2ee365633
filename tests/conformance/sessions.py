"""Plain-pymavlink mission sessions the conformance tests run against the mock and the real firmware:
an independent read-back and an upload that answers whatever request the vehicle sends, with the INT
or the legacy float items."""

from __future__ import annotations

import time

from pymavlink import mavutil

from uavnav.mission.items import MissionItem, from_message

M = mavutil.mavlink
PLAIN_FRAME = {M.MAV_FRAME_GLOBAL_INT: M.MAV_FRAME_GLOBAL,
               M.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT: M.MAV_FRAME_GLOBAL_RELATIVE_ALT,
               M.MAV_FRAME_GLOBAL_TERRAIN_ALT_INT: M.MAV_FRAME_GLOBAL_TERRAIN_ALT}


def read_back(url: str, sysid: int, mission_type: int, timeout_s: float = 20.0) -> list[MissionItem]:
    """Every item of one list, with plain pymavlink (MISSION_REQUEST_LIST / MISSION_REQUEST_INT)."""
    conn = mavutil.mavlink_connection(url, source_system=246, source_component=190)
    try:
        deadline = time.monotonic() + timeout_s
        while True:  # a udpout link is only known to the vehicle once we have sent something
            conn.mav.heartbeat_send(M.MAV_TYPE_GCS, M.MAV_AUTOPILOT_INVALID, 0, 0, 0)
            if conn.recv_match(type="HEARTBEAT", blocking=True, timeout=1) is not None:
                break
            assert time.monotonic() < deadline, "no HEARTBEAT"
        count = None
        while count is None:
            assert time.monotonic() < deadline, "no MISSION_COUNT"
            conn.mav.mission_request_list_send(sysid, 1, mission_type)
            msg = conn.recv_match(type="MISSION_COUNT", blocking=True, timeout=1)
            if msg is not None and getattr(msg, "mission_type", 0) == mission_type:
                count = msg.count
        items: list[MissionItem] = []
        while len(items) < count:
            assert time.monotonic() < deadline, f"item {len(items)} of {count} never came"
            conn.mav.mission_request_int_send(sysid, 1, len(items), mission_type)
            msg = conn.recv_match(type="MISSION_ITEM_INT", blocking=True, timeout=0.5)
            if msg is not None and msg.seq == len(items) and msg.mission_type == mission_type:
                items.append(from_message(msg))
        conn.mav.mission_ack_send(sysid, 1, M.MAV_MISSION_ACCEPTED, mission_type)
        return items
    finally:
        conn.close()


def raw_upload(url: str, sysid: int, items: list[MissionItem], mission_type: int,
               timeout_s: float = 60.0, *, legacy: bool = False,
               requests: list[str] | None = None) -> int:
    """Upload with plain pymavlink; the vehicle's final MISSION_ACK type. NO_SPACE before an
    ArduPilot has its home is waited out. ``legacy``: the items go as float MISSION_ITEMs (degrees,
    plain frames); ``requests`` collects the type of each request the vehicle sent."""
    conn = mavutil.mavlink_connection(url, source_system=246, source_component=190)
    try:
        deadline = time.monotonic() + timeout_s
        sent = False
        answered: dict[int, float] = {}
        while True:
            assert time.monotonic() < deadline, "no MISSION_ACK"
            conn.mav.heartbeat_send(M.MAV_TYPE_GCS, M.MAV_AUTOPILOT_INVALID, 0, 0, 0)
            conn.mav.mission_count_send(sysid, 1, len(items), mission_type)
            while True:
                msg = conn.recv_match(type=["MISSION_REQUEST", "MISSION_REQUEST_INT", "MISSION_ACK"],
                                      blocking=True, timeout=1.0)
                if msg is None or getattr(msg, "mission_type", 0) != mission_type:
                    break
                if msg.get_type() == "MISSION_ACK":
                    if msg.type == M.MAV_MISSION_NO_SPACE and len(items) <= 10:
                        time.sleep(1.0)  # no home yet
                        break
                    if sent or msg.type == M.MAV_MISSION_NO_SPACE:
                        return int(msg.type)
                    continue  # a late answer to the previous upload's duplicate item
                if time.monotonic() - answered.get(msg.seq, -1.0) < 0.5:
                    continue  # PX4 re-requests fast: a duplicate item would draw a second ACK (ERROR)
                answered[msg.seq] = time.monotonic()
                if requests is not None:
                    requests.append(msg.get_type())
                it = items[msg.seq]
                sent = True
                if legacy:
                    conn.mav.mission_item_send(sysid, 1, it.seq, PLAIN_FRAME.get(it.frame, it.frame),
                                               it.command, 0, it.autocontinue, it.param1, it.param2,
                                               it.param3, it.param4, it.x / 1e7, it.y / 1e7, it.z,
                                               mission_type)
                else:
                    conn.mav.mission_item_int_send(sysid, 1, it.seq, it.frame, it.command, 0,
                                                   it.autocontinue, it.param1, it.param2, it.param3,
                                                   it.param4, it.x, it.y, it.z, mission_type)
    finally:
        conn.close()
