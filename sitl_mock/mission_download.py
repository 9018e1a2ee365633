"""Mission downloads, the vehicle's side: MISSION_REQUEST_LIST -> MISSION_COUNT, each requested item
(MISSION_ITEM_INT, or a float MISSION_ITEM for a legacy MISSION_REQUEST), the GCS's final ACK.

ArduPilot answers any request for a stored item; PX4 runs a download as a state machine with one
partner, which accepts only the next item or the last one again and times out.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

from pymavlink.dialects.v20 import ardupilotmega as mavlink

from .dialect import MissionCount
from .items import PLAN_TYPES, TYPE_MISSION
from .mission_upload import owner_of
from .storage_px4 import INT_FRAME, PLAIN_FRAME

if TYPE_CHECKING:
    from .mission_server import MissionServer


class Downloads:
    """The PX4 flavour's open download (ArduPilot keeps no download state) of mission server ``ms``."""

    #: an open PX4 download with no request for this long is closed ("Operation timeout"): the real PX4
    #: SITL at speed-up 10 closed one 1.7 s after the last request (and answered MISSION_COUNT with
    #: ERROR, "WPM: IGN MISSION_COUNT: Busy", until then)
    PX4_SENDLIST_TIMEOUT_S = 2.0

    def __init__(self, ms: MissionServer) -> None:
        self.ms = ms
        self.flavor = ms.flavor
        self.stats = ms.stats
        self.open: tuple[tuple[int, int, int], int] | None = None  # (partner, mission type)
        self.partner_rx_wall = 0.0  # when the open download's partner last asked for something
        self.next_seq = 0  # PX4's _transfer_seq of a download

    def blocks_upload(self, now: float) -> bool:
        """PX4: does an open download refuse a MISSION_COUNT now? (A stale one is closed instead.)"""
        if self.open is None:
            return False
        if now - self.partner_rx_wall < self.PX4_SENDLIST_TIMEOUT_S:
            return True
        self.open = None
        return False

    def handle_ack(self, link: Any, msg: Any) -> None:
        """The partner's MISSION_ACK ends its download."""
        if self.open is not None and self.open[0] == owner_of(link, msg):
            self.open = None

    def update(self, now: float) -> None:
        if self.open is not None and now - self.partner_rx_wall > self.PX4_SENDLIST_TIMEOUT_S:
            self.open = None
            self.ms.statustext(mavlink.MAV_SEVERITY_CRITICAL, "Operation timeout")

    def abort(self, owner: tuple[int, int, int]) -> None:
        if self.open is not None and self.open[0] == owner:
            self.open = None

    def drop_link(self, link_id: int) -> None:
        if self.open is not None and self.open[0][0] == link_id:
            self.open = None

    def handle_request_list(self, link: Any, msg: Any, now: float) -> None:
        mtype = getattr(msg, "mission_type", 0)
        sysid, compid = msg.get_srcSystem(), msg.get_srcComponent()
        if mtype not in PLAN_TYPES:
            self.ms.ack(link, sysid, compid, mavlink.MAV_MISSION_UNSUPPORTED, mtype)
            return
        active = self.ms.uploads.active(mtype)
        if active is not None:
            if self.flavor.is_px4:
                self.ms.statustext(
                    mavlink.MAV_SEVERITY_INFO, "Mission download request ignored, already active"
                )
                return
            self.ms.ack(link, sysid, compid, mavlink.MAV_MISSION_DENIED, mtype)
            return
        if self.flavor.is_px4:
            self.open = (owner_of(link, msg), mtype)
            self.partner_rx_wall = now
            self.next_seq = 0
        count, plan = self.ms.item_count(mtype), self.ms.plan_id(mtype)
        self.ms.send(link, MissionCount(sysid, compid, count, mtype, plan))

    def handle_request(self, link: Any, msg: Any, now: float, is_int: bool) -> None:
        mtype = getattr(msg, "mission_type", 0)
        sysid, compid = msg.get_srcSystem(), msg.get_srcComponent()
        if mtype not in PLAN_TYPES:
            self.ms.ack(link, sysid, compid, mavlink.MAV_MISSION_UNSUPPORTED, mtype)
            return
        if self.ms.uploads.active(mtype) is not None:
            if not self.flavor.is_px4:
                self.ms.ack(link, sysid, compid, mavlink.MAV_MISSION_DENIED, mtype)
            return
        if self.flavor.is_px4:
            self.ms.uploads.note_int_mode(is_int)
            if self.open is None or self.open != (owner_of(link, msg), mtype):
                return  # PX4 answers only the partner of a download it started
            self.partner_rx_wall = now
            # handle_mission_request_both: only the next seq or the last one again; any other request
            # aborts the download (a GCS that skips ahead or goes back must start over)
            if msg.seq == self.next_seq and msg.seq < self.ms.item_count(mtype):
                self.next_seq += 1
            elif msg.seq != self.next_seq - 1:
                self.open = None
                self.ms.ack(link, sysid, compid, mavlink.MAV_MISSION_ERROR, mtype)
                self.ms.statustext(mavlink.MAV_SEVERITY_CRITICAL, "WPM: REJ. CMD: Req. WP was unexpected")
                return
        it = self.ms.stored_item(mtype, msg.seq)
        if it is None:
            if self.flavor.is_px4:
                self.open = None
                self.ms.ack(link, sysid, compid, mavlink.MAV_MISSION_ERROR, mtype)
            else:
                self.ms.ack(link, sysid, compid, mavlink.MAV_MISSION_INVALID_SEQUENCE, mtype)
            return
        current = 1 if (mtype == TYPE_MISSION and msg.seq == self.ms.current_seq()) else 0
        frame = it.frame
        self.stats["items_served"] += 1
        if self.flavor.is_px4:  # format_mavlink_mission_item: the frame's form follows the request's
            frame = (INT_FRAME if is_int else PLAIN_FRAME).get(frame, frame)
        if is_int:
            out = mavlink.MAVLink_mission_item_int_message(
                sysid,
                compid,
                msg.seq,
                frame,
                it.command,
                current,
                it.autocontinue,
                it.param1,
                it.param2,
                it.param3,
                it.param4,
                it.x,
                it.y,
                it.z,
                mtype,
            )
        else:
            x, y = (it.x / 1e7, it.y / 1e7) if it.is_global else (float(it.x), float(it.y))
            out = mavlink.MAVLink_mission_item_message(
                sysid,
                compid,
                msg.seq,
                frame,
                it.command,
                current,
                it.autocontinue,
                it.param1,
                it.param2,
                it.param3,
                it.param4,
                x,
                y,
                it.z,
                mtype,
            )
        self.ms.send(link, out)

