"""Mission uploads, the vehicle's side: MISSION_COUNT / MISSION_WRITE_PARTIAL_LIST, the vehicle's
requests and their retries, each item through the flavour's storage, the commit and the final ACK.

ArduPilot runs one transfer per plan type, PX4 one for all (``_slot``). Items collect in the transfer
and become the plan only when the last one is in (see ``sitl_mock.mission_server``).
"""

from __future__ import annotations

import logging
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

from pymavlink.dialects.v20 import ardupilotmega as mavlink

from .flavors import Flavor
from .items import PLAN_TYPES, TYPE_MISSION, WireItem
from .storage_ardupilot import ardupilot_float_result, ardupilot_float_xy
from .storage_px4 import px4_float_xy, px4_item_crc

if TYPE_CHECKING:
    from .mission_server import MissionServer

log = logging.getLogger("sitl_mock.mission")
C = mavlink


def owner_of(link: Any, msg: Any) -> tuple[int, int, int]:
    """Who a transfer belongs to: (link id, the GCS's system id, its component id)."""
    return (link.id, msg.get_srcSystem(), msg.get_srcComponent())


@dataclass
class Transfer:
    owner: tuple[int, int, int]  # (link id, sysid, compid)
    link: Any
    mission_type: int
    first: int
    last: int  # inclusive
    count: int  # size of the resulting plan
    expected: int
    partial: bool
    started_wall: float
    last_rx_wall: float
    last_req_wall: float
    use_int: bool
    items: dict[int, WireItem] = field(default_factory=dict)
    requests_sent: int = 0
    crc: int = 0  # PX4: its plan id so far, over the items received in order (px4_item_crc)


class Uploads:
    """The open uploads of one vehicle's mission server ``ms`` (its plans, acks and storage)."""

    def __init__(self, ms: MissionServer) -> None:
        self.ms = ms
        self.flavor = ms.flavor
        self.stats = ms.stats
        self.transfers: dict[int, Transfer] = {}
        # PX4 asks for a fresh link's first upload with the legacy MISSION_REQUEST and uses the INT
        # messages once the GCS has (MavlinkMissionManager::_int_mode; measured on the real PX4 SITL)
        self._px4_int_mode = False
        self._px4_last_done: tuple[tuple[int, int, int], int, int] | None = None

    def note_int_mode(self, is_int: bool) -> None:
        """PX4: a GCS used the INT (or the float) messages; the next request is of that kind. PX4 keeps
        this per MAVLink instance; the mock per vehicle."""
        self._px4_int_mode = is_int

    def _slot(self, mission_type: int) -> int:
        return mission_type if not self.flavor.is_px4 else -1

    def active(self, mission_type: int) -> Transfer | None:
        return self.transfers.get(self._slot(mission_type))

    def handle_count(self, link: Any, msg: Any, now: float) -> None:
        mtype = getattr(msg, "mission_type", 0)
        sysid, compid = msg.get_srcSystem(), msg.get_srcComponent()
        if mtype not in PLAN_TYPES:
            self.ms.ack(link, sysid, compid, mavlink.MAV_MISSION_UNSUPPORTED, mtype)
            return
        owner = owner_of(link, msg)
        active = self.active(mtype)
        if active is not None:
            if active.owner != owner:
                self.ms.statustext(mavlink.MAV_SEVERITY_WARNING, "Mission upload busy")
                self.ms.ack(link, sysid, compid, self.flavor.busy_result, mtype)
                return
            if (
                self.flavor.is_px4
                and active.expected == active.first
                and active.count == msg.count
                and active.mission_type == mtype
            ):
                # PX4: our first MISSION_REQUEST was probably lost; ask again
                self.request(active, now)
                return
            self.transfers.pop(self._slot(mtype), None)  # the same GCS restarts its upload
        if self.flavor.is_px4 and self.ms.downloads.blocks_upload(now):
            # PX4 (seen on its SITL): a download still open, e.g. its final ACK lost, makes every
            # MISSION_COUNT draw ERROR until the download times out
            self.ms.statustext(mavlink.MAV_SEVERITY_CRITICAL, "WPM: IGN MISSION_COUNT: Busy")
            self.ms.ack(link, sysid, compid, mavlink.MAV_MISSION_ERROR, mtype)
            return
        if msg.count > self.ms.max_items(mtype):
            self.ms.ack(link, sysid, compid, mavlink.MAV_MISSION_NO_SPACE, mtype)
            if not self.flavor.is_px4:  # PX4 says nothing (a PX4_DEBUG line only)
                self.ms.statustext(
                    mavlink.MAV_SEVERITY_WARNING, f"Only {self.ms.max_items(mtype)} items are supported"
                )
            return
        if msg.count == 0:
            self.ms.commit(mtype, [])
            self.ms.ack(link, sysid, compid, mavlink.MAV_MISSION_ACCEPTED, mtype)
            return
        t = Transfer(
            owner=owner,
            link=link,
            mission_type=mtype,
            first=0,
            last=msg.count - 1,
            count=msg.count,
            expected=0,
            partial=False,
            started_wall=now,
            last_rx_wall=now,
            last_req_wall=now,
            use_int=not self.flavor.legacy_upload_request,
        )
        if self.flavor.is_px4:
            t.use_int = self._px4_int_mode
        self.transfers[self._slot(mtype)] = t
        self.request(t, now)

    def handle_write_partial(self, link: Any, msg: Any, now: float) -> None:
        mtype = getattr(msg, "mission_type", 0)
        sysid, compid = msg.get_srcSystem(), msg.get_srcComponent()
        if not self.flavor.partial_write:
            return  # PX4 has no handler for MISSION_WRITE_PARTIAL_LIST: it is ignored
        if mtype not in PLAN_TYPES:
            self.ms.ack(link, sysid, compid, mavlink.MAV_MISSION_UNSUPPORTED, mtype)
            return
        active = self.active(mtype)
        if active is not None and active.owner != owner_of(link, msg):
            self.ms.ack(link, sysid, compid, self.flavor.busy_result, mtype)
            return
        n = self.ms.item_count(mtype)
        start, end = msg.start_index, msg.end_index
        if start < 0 or end < start or start > n or end > n:
            self.ms.statustext(mavlink.MAV_SEVERITY_WARNING, "Flight plan update rejected")
            self.ms.ack(link, sysid, compid, mavlink.MAV_MISSION_ERROR, mtype)
            return
        count = max(n, end + 1)
        if count > self.ms.max_items(mtype):
            self.ms.ack(link, sysid, compid, mavlink.MAV_MISSION_NO_SPACE, mtype)
            return
        t = Transfer(
            owner=owner_of(link, msg),
            link=link,
            mission_type=mtype,
            first=start,
            last=end,
            count=count,
            expected=start,
            partial=True,
            started_wall=now,
            last_rx_wall=now,
            last_req_wall=now,
            use_int=not self.flavor.legacy_upload_request,
        )
        self.transfers[self._slot(mtype)] = t
        self.request(t, now)

    def request(self, t: Transfer, now: float) -> None:
        sysid, compid = t.owner[1], t.owner[2]
        if t.use_int:
            m = mavlink.MAVLink_mission_request_int_message(sysid, compid, t.expected, t.mission_type)
        else:
            m = mavlink.MAVLink_mission_request_message(sysid, compid, t.expected, t.mission_type)
        t.last_req_wall = now
        t.requests_sent += 1
        self.stats["requests_sent"] += 1
        self.ms.send(t.link, m)

    def handle_item(self, link: Any, msg: Any, now: float, is_int: bool) -> None:
        mtype = getattr(msg, "mission_type", 0)
        sysid, compid = msg.get_srcSystem(), msg.get_srcComponent()
        t = self.active(mtype)
        if self.flavor.is_px4:
            self.note_int_mode(is_int)
        if t is None or t.mission_type != mtype:
            if not self.flavor.is_px4:
                return  # ArduPilot: no upload in progress on this link -> ignored
            done = self._px4_last_done
            if done is not None and done == (owner_of(link, msg), mtype, msg.seq + 1):
                # PX4: the last item again - our ACCEPTED was lost; say it again
                self.ms.ack(link, sysid, compid, mavlink.MAV_MISSION_ACCEPTED, mtype, self.ms.plan_id(mtype))
                return
            self.ms.statustext(mavlink.MAV_SEVERITY_CRITICAL, "IGN MISSION_ITEM: No transfer")
            self.ms.ack(link, sysid, compid, mavlink.MAV_MISSION_ERROR, mtype)
            return
        if t.owner != owner_of(link, msg):
            self.ms.ack(link, sysid, compid, self.flavor.busy_result, mtype)
            return
        if msg.seq != t.expected:
            if self.flavor.is_px4:
                return  # PX4: ignore; the retry timer re-requests the expected one
            self.ms.ack(link, sysid, compid, mavlink.MAV_MISSION_INVALID_SEQUENCE, mtype)
            return
        result = C.MAV_MISSION_ACCEPTED
        if not is_int and not self.flavor.is_px4:
            result = ardupilot_float_result(msg)
        if result == C.MAV_MISSION_ACCEPTED:
            item = to_wire(msg, is_int, mtype, self.flavor)
            # ArduPilot validates seq 0 like any item (replace_item -> mavlink_int_to_mission_cmd) before
            # it stores it; reading it back always answers the vehicle's own home (stored_item)
            result, stored = self.ms.store(item, t.count, is_int)
        if result != mavlink.MAV_MISSION_ACCEPTED:
            self.transfers.pop(self._slot(mtype), None)
            self.stats["uploads_failed"] += 1
            self.ms.statustext(mavlink.MAV_SEVERITY_WARNING, f"Mission item {msg.seq} rejected ({result})")
            self.ms.ack(link, sysid, compid, result, mtype)
            return
        assert stored is not None
        t.items[item.seq] = stored
        if self.flavor.is_px4:
            t.crc = px4_item_crc(msg, is_int, t.crc)
            t.use_int = is_int  # PX4's next request is of the kind the GCS just used
        t.last_rx_wall = now
        t.expected += 1
        if t.expected > t.last:
            self.transfers.pop(self._slot(mtype), None)
            if t.partial:
                items = list(self.ms.plans[mtype].items)
                if mtype == TYPE_MISSION and self.flavor.home_at_seq0 and not items:
                    home = self.ms.home_item()
                    items = [home] if home is not None else []
                while len(items) < t.count:
                    items.append(t.items[len(items)])
                for seq, it in t.items.items():
                    items[seq] = it
            else:
                items = [t.items[s] for s in range(t.count)]
            self.ms.commit(mtype, items, t.crc if self.flavor.is_px4 else None)
            self.stats["uploads_accepted"] += 1
            self._px4_last_done = (t.owner, mtype, t.count)
            self.ms.ack(link, sysid, compid, mavlink.MAV_MISSION_ACCEPTED, mtype, self.ms.plan_id(mtype))
            return
        self.request(t, now)

    def handle_ack(self, link: Any, msg: Any, now: float) -> bool:
        """A GCS's MISSION_ACK to its upload: OPERATION_CANCELLED (or any error) from the uploading GCS
        cancels it, leaving the stored plan untouched. False if the sender has no upload open."""
        mtype = getattr(msg, "mission_type", 0)
        t = self.active(mtype)
        if t is not None and t.owner == owner_of(link, msg) and t.mission_type == mtype:
            if msg.type == mavlink.MAV_MISSION_UNSUPPORTED and self.flavor.is_px4:
                t.use_int = not t.use_int  # PX4: the GCS can't do this request type; switch
                self._px4_int_mode = t.use_int
                self.request(t, now)
                return True
            if msg.type != mavlink.MAV_MISSION_ACCEPTED:
                self.transfers.pop(self._slot(mtype), None)
                self.stats["uploads_failed"] += 1
                log.info("upload of type %d cancelled by the GCS (%d)", mtype, msg.type)
            return True
        return False

    def update(self, now: float) -> None:
        """Re-request the expected item, or give the upload up (wall-time protocol timers)."""
        for slot, t in list(self.transfers.items()):
            if now - t.last_rx_wall > self.ms.upload_timeout_s:
                self.transfers.pop(slot, None)
                self.stats["uploads_timed_out"] += 1
                if self.flavor.cancel_ack_on_timeout:
                    self.ms.ack(
                        t.link,
                        t.owner[1],
                        t.owner[2],
                        mavlink.MAV_MISSION_OPERATION_CANCELLED,
                        t.mission_type,
                    )
                else:
                    self.ms.statustext(mavlink.MAV_SEVERITY_CRITICAL, "Operation timeout")
                continue
            if now - t.last_req_wall > self.ms.upload_retry_s:
                self.request(t, now)

    def abort(self, owner: tuple[int, int, int]) -> None:
        """End the uploads of ``owner`` (a handler failed on its message)."""
        for slot, t in list(self.transfers.items()):
            if t.owner == owner:
                self.transfers.pop(slot, None)
                self.stats["uploads_failed"] += 1

    def drop_link(self, link_id: int) -> None:
        """A TCP client went away or a UDP peer was forgotten: its transfers end (the stored plan stays)."""
        for slot, t in list(self.transfers.items()):
            if t.owner[0] == link_id:
                self.transfers.pop(slot, None)



def to_wire(msg: Any, is_int: bool, mtype: int, flavor: Flavor) -> WireItem:
    """A received MISSION_ITEM(_INT) as the item the firmware's conversion makes of it."""
    if is_int:
        xi, yi = int(msg.x), int(msg.y)
    elif flavor.is_px4:
        xi, yi = px4_float_xy(msg)
    else:
        xi, yi = ardupilot_float_xy(msg)
    return WireItem(
        seq=int(msg.seq),
        frame=int(msg.frame),
        command=int(msg.command),
        current=int(msg.current),
        autocontinue=int(msg.autocontinue),
        param1=float(msg.param1),
        param2=float(msg.param2),
        param3=float(msg.param3),
        param4=float(msg.param4),
        x=xi,
        y=yi,
        z=float(msg.z),
        mission_type=mtype,
    )

