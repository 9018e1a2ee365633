"""The vehicle side of the MAVLink mission microservice, for mission, fence and rally plans.

Follows https://mavlink.io/en/services/mission.html and, where the firmwares differ, what they do
(checked against ArduPilot ``libraries/GCS_MAVLink/MissionItemProtocol.cpp`` and PX4
``src/modules/mavlink/mavlink_mission.cpp``):

upload     MISSION_COUNT -> [vehicle] MISSION_REQUEST_INT(seq) (ArduPilot: legacy MISSION_REQUEST)
           -> MISSION_ITEM_INT(seq) ... -> [vehicle] MISSION_ACK. The vehicle drives: it re-requests
           the expected item after ``upload_retry_s`` (ArduPilot 1 s, PX4 250 ms) and gives up after
           ``upload_timeout_s`` without an item (ArduPilot 8 s, acking OPERATION_CANCELLED; PX4 5 s,
           only a STATUSTEXT). A wrong seq: ArduPilot acks INVALID_SEQUENCE and goes on, PX4 ignores it.
download   MISSION_REQUEST_LIST -> MISSION_COUNT -> MISSION_REQUEST_INT(seq) -> MISSION_ITEM_INT ...
           -> [GCS] MISSION_ACK. A legacy MISSION_REQUEST gets a float MISSION_ITEM.
clear      MISSION_CLEAR_ALL(type; 255 = all) -> MISSION_ACK.
partial    MISSION_WRITE_PARTIAL_LIST(start, end) (ArduPilot only) replaces items start..end.

Atomic replace, in both flavours: items are collected in a transfer buffer and become the vehicle's
plan only when the last one is in and every item was valid. A failed, cancelled or timed-out upload
leaves the previous plan exactly as it was (real ArduPilot writes items into the live mission as
they arrive; PX4 double-buffers - here both double-buffer).

All protocol timers are wall-clock time (the GCS on the other end lives in wall time).
"""

from __future__ import annotations

import logging
from collections.abc import Callable
from dataclasses import replace
from typing import Any

from pymavlink.dialects.v20 import ardupilotmega as mavlink

from .dialect import MissionAck
from .flavors import Flavor
from .items import PLAN_TYPES, TYPE_ALL, TYPE_FENCE, TYPE_MISSION, TYPE_RALLY, Plan, WireItem, plan_id
from .mission_download import Downloads
from .mission_upload import Transfer, Uploads, owner_of
from .storage_ardupilot import ardupilot_store, ardupilot_stored
from .storage_px4 import px4_item_crc, px4_store, px4_stored

log = logging.getLogger("sitl_mock.mission")

Sender = Callable[[Any, Any], None]


class MissionServer:
    """One vehicle's three plans and the transfers that change or read them (``uploads``,
    ``downloads``). ``send(link, msg)`` puts a message on one link."""

    PX4_SENDLIST_TIMEOUT_S = Downloads.PX4_SENDLIST_TIMEOUT_S

    def __init__(
        self,
        flavor: Flavor,
        send: Sender,
        *,
        capacity: int = 650,
        fence_capacity: int = 100,
        rally_capacity: int = 20,
        home_item: Callable[[], WireItem | None] | None = None,
        on_commit: Callable[[int, Plan], None] | None = None,
        statustext: Callable[[int, str], None] | None = None,
        current_seq: Callable[[], int] | None = None,
        upload_timeout_s: float | None = None,
        upload_retry_s: float | None = None,
        sysid: int = 1,
        compid: int = 1,
    ) -> None:
        self.flavor = flavor
        self.send = send
        self.capacity = {TYPE_MISSION: capacity, TYPE_FENCE: fence_capacity, TYPE_RALLY: rally_capacity}
        self.plans: dict[int, Plan] = {t: Plan() for t in PLAN_TYPES}
        self.home_item = home_item or (lambda: None)
        self._on_commit = on_commit or (lambda t, p: None)
        self.statustext = statustext or (lambda sev, text: None)
        self.current_seq = current_seq or (lambda: 0)
        self.upload_timeout_s = flavor.upload_timeout_s if upload_timeout_s is None else upload_timeout_s
        self.upload_retry_s = flavor.upload_retry_s if upload_retry_s is None else upload_retry_s
        self.sysid, self.compid = sysid, compid
        self.stats = {
            "uploads_accepted": 0,
            "uploads_failed": 0,
            "uploads_timed_out": 0,
            "requests_sent": 0,
            "items_served": 0,
        }
        self.uploads = Uploads(self)
        self.downloads = Downloads(self)

    @property
    def transfers(self) -> dict[int, Transfer]:
        """The open uploads by slot (ArduPilot: one per plan type; PX4: one for all)."""
        return self.uploads.transfers

    # ----------------------------------------------------------------- the stored plans
    def ack(
        self, link: Any, sysid: int, compid: int, result: int, mission_type: int, opaque_id: int = 0
    ) -> None:
        """MISSION_ACK; an accepted upload carries the new plan's id in opaque_id (0 otherwise)."""
        self.send(link, MissionAck(sysid, compid, result, mission_type, opaque_id))

    def item_count(self, mission_type: int) -> int:
        n = len(self.plans[mission_type].items)
        if mission_type == TYPE_MISSION and self.flavor.home_at_seq0:
            # ArduPilot: item 0 is home and always counted once home exists
            return max(n, 1) if self.home_item() is not None else n
        return n

    def plan_id(self, mission_type: int) -> int:
        """The stored plan's id (a CRC32 of its items; 0 for an empty plan), as PX4 does it."""
        return self.plans[mission_type].opaque_id if mission_type in self.plans else 0

    def max_items(self, mission_type: int) -> int:
        if mission_type == TYPE_MISSION and self.flavor.home_at_seq0 and self.home_item() is None:
            return 0  # ArduPilot before its home is known ("Only 0 items are supported", seen)
        return self.capacity[mission_type]

    def stored_item(self, mission_type: int, seq: int) -> WireItem | None:
        if mission_type == TYPE_MISSION and self.flavor.home_at_seq0 and seq == 0:
            return self.home_item()
        items = self.plans[mission_type].items
        return items[seq] if 0 <= seq < len(items) else None

    def store(
        self, it: WireItem, count: int | None = None, int_mode: bool = True
    ) -> tuple[int, WireItem | None]:
        """The firmware's MAV_MISSION_RESULT for one item and the item as it then reads back."""
        if self.flavor.is_px4:
            return px4_store(it, int_mode)
        return ardupilot_store(it, count)

    def validate(self, it: WireItem) -> int:
        """MAV_MISSION_RESULT for one item, in the order the firmware checks it."""
        return self.store(it)[0]

    def commit(self, mtype: int, items: list[WireItem], opaque_id: int | None = None) -> None:
        items = [replace(it, seq=i, current=0, mission_type=mtype) for i, it in enumerate(items)]
        plan = Plan(items=items, opaque_id=plan_id(items) if opaque_id is None else opaque_id)
        self.plans[mtype] = plan
        self._on_commit(mtype, plan)

    # ----------------------------------------------------------------- the messages
    def handle_count(self, link: Any, msg: Any, now: float) -> None:
        self.uploads.handle_count(link, msg, now)

    def handle_write_partial(self, link: Any, msg: Any, now: float) -> None:
        self.uploads.handle_write_partial(link, msg, now)

    def handle_item(self, link: Any, msg: Any, now: float, is_int: bool) -> None:
        self.uploads.handle_item(link, msg, now, is_int)

    def handle_request_list(self, link: Any, msg: Any, now: float) -> None:
        self.downloads.handle_request_list(link, msg, now)

    def handle_request(self, link: Any, msg: Any, now: float, is_int: bool) -> None:
        self.downloads.handle_request(link, msg, now, is_int)

    def handle_ack(self, link: Any, msg: Any, now: float) -> None:
        """A GCS's MISSION_ACK: cancels its upload (if it is not ACCEPTED) or ends its download."""
        if not self.uploads.handle_ack(link, msg, now):
            self.downloads.handle_ack(link, msg)

    def handle_clear_all(self, link: Any, msg: Any, now: float) -> None:
        mtype = getattr(msg, "mission_type", 0)
        sysid, compid = msg.get_srcSystem(), msg.get_srcComponent()
        types = PLAN_TYPES if mtype == TYPE_ALL else (mtype,)
        if mtype != TYPE_ALL and mtype not in PLAN_TYPES:
            self.ack(link, sysid, compid, mavlink.MAV_MISSION_UNSUPPORTED, mtype)
            return
        if any(self.uploads.active(t) is not None for t in types):
            if self.flavor.is_px4:
                self.statustext(mavlink.MAV_SEVERITY_CRITICAL, "WPM: IGN CLEAR CMD: Busy")
                return
            self.ack(link, sysid, compid, mavlink.MAV_MISSION_ERROR, mtype)
            return
        for t in types:
            self.commit(t, [])
        self.ack(link, sysid, compid, mavlink.MAV_MISSION_ACCEPTED, mtype)

    # ----------------------------------------------------------------- timers and endings
    def update(self, now: float) -> None:
        self.downloads.update(now)
        self.uploads.update(now)

    def abort(self, link: Any, msg: Any) -> None:
        """A handler failed on ``msg``: end the sender's transfers and tell it MISSION_ACK(ERROR)."""
        owner = owner_of(link, msg)
        self.uploads.abort(owner)
        self.downloads.abort(owner)
        mtype = getattr(msg, "mission_type", 0)
        self.ack(link, owner[1], owner[2], mavlink.MAV_MISSION_ERROR, mtype if mtype in PLAN_TYPES else 0)

    def drop_link(self, link_id: int) -> None:
        """A TCP client went away or a UDP peer was forgotten: its transfers end (the stored plan stays)."""
        self.uploads.drop_link(link_id)
        self.downloads.drop_link(link_id)


__all__ = [
    "PLAN_TYPES",
    "TYPE_ALL",
    "TYPE_FENCE",
    "TYPE_MISSION",
    "TYPE_RALLY",
    "MissionServer",
    "Plan",
    "Transfer",
    "WireItem",
    "ardupilot_store",
    "ardupilot_stored",
    "plan_id",
    "px4_item_crc",
    "px4_store",
    "px4_stored",
]
