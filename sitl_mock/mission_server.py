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
import math
import struct
import zlib
from collections.abc import Callable
from dataclasses import dataclass, field, replace
from typing import Any

from pymavlink.dialects.v20 import ardupilotmega as mavlink

from .dialect import MissionAck, MissionCount
from .flavors import Flavor

log = logging.getLogger("sitl_mock.mission")

TYPE_MISSION, TYPE_FENCE, TYPE_RALLY, TYPE_ALL = 0, 1, 2, 255
PLAN_TYPES = (TYPE_MISSION, TYPE_FENCE, TYPE_RALLY)

GLOBAL_FRAMES = frozenset(
    {
        mavlink.MAV_FRAME_GLOBAL,
        mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT,
        mavlink.MAV_FRAME_GLOBAL_TERRAIN_ALT,
        mavlink.MAV_FRAME_GLOBAL_INT,
        mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT,
        mavlink.MAV_FRAME_GLOBAL_TERRAIN_ALT_INT,
    }
)

C = mavlink
# What each plan type may contain (others -> MAV_MISSION_UNSUPPORTED).
MISSION_COMMANDS = frozenset(
    {
        C.MAV_CMD_NAV_WAYPOINT,
        C.MAV_CMD_NAV_LOITER_UNLIM,
        C.MAV_CMD_NAV_LOITER_TIME,
        C.MAV_CMD_NAV_RETURN_TO_LAUNCH,
        C.MAV_CMD_NAV_LAND,
        C.MAV_CMD_NAV_TAKEOFF,
        C.MAV_CMD_CONDITION_DELAY,
        C.MAV_CMD_CONDITION_YAW,
        C.MAV_CMD_DO_JUMP,
        C.MAV_CMD_DO_CHANGE_SPEED,
        C.MAV_CMD_DO_LAND_START,
        C.MAV_CMD_DO_SET_ROI,
        C.MAV_CMD_DO_SET_ROI_NONE,
    }
)
FENCE_COMMANDS = frozenset(
    {
        C.MAV_CMD_NAV_FENCE_RETURN_POINT,
        C.MAV_CMD_NAV_FENCE_POLYGON_VERTEX_INCLUSION,
        C.MAV_CMD_NAV_FENCE_POLYGON_VERTEX_EXCLUSION,
        C.MAV_CMD_NAV_FENCE_CIRCLE_INCLUSION,
        C.MAV_CMD_NAV_FENCE_CIRCLE_EXCLUSION,
    }
)
RALLY_COMMANDS = frozenset({C.MAV_CMD_NAV_RALLY_POINT})
COMMANDS_BY_TYPE = {TYPE_MISSION: MISSION_COMMANDS, TYPE_FENCE: FENCE_COMMANDS, TYPE_RALLY: RALLY_COMMANDS}


@dataclass(frozen=True)
class WireItem:
    """One stored plan item, as MISSION_ITEM_INT fields. For global frames ``x``/``y`` are degE7."""

    seq: int
    frame: int
    command: int
    current: int = 0
    autocontinue: int = 1
    param1: float = 0.0
    param2: float = 0.0
    param3: float = 0.0
    param4: float = 0.0
    x: int = 0
    y: int = 0
    z: float = 0.0
    mission_type: int = TYPE_MISSION

    @property
    def is_global(self) -> bool:
        return self.frame in GLOBAL_FRAMES

    def lat_lon_deg(self) -> tuple[float, float]:
        return self.x / 1e7, self.y / 1e7

    def crc_bytes(self) -> bytes:
        return struct.pack(
            "<HHB4fiif",
            self.command,
            self.frame,
            self.autocontinue,
            self.param1,
            self.param2,
            self.param3,
            self.param4,
            self.x,
            self.y,
            self.z,
        )


# ArduPilot commands whose position is stored (AP_Mission keeps a Location for them); the rest read
# back in frame 0 with x/y/z 0.
AP_LOCATION_COMMANDS = frozenset(
    {
        C.MAV_CMD_NAV_WAYPOINT,
        C.MAV_CMD_NAV_LOITER_UNLIM,
        C.MAV_CMD_NAV_LOITER_TURNS,
        C.MAV_CMD_NAV_LOITER_TIME,
        C.MAV_CMD_NAV_LAND,
        C.MAV_CMD_NAV_TAKEOFF,
        C.MAV_CMD_DO_SET_ROI,
        C.MAV_CMD_DO_LAND_START,
    }
)


def _fin(x: float) -> float:
    return x if math.isfinite(x) else 0.0


def ardupilot_stored(it: WireItem) -> WireItem:
    """What ArduPilot's storage keeps of an item, i.e. what it reads back (MAVLINK_NOTES.md, seen on
    ArduCopter SITL; AP_Mission's packed command): no NaN params; altitude as int32 centimetres;
    NAV_WAYPOINT keeps only its hold time, as uint16 whole seconds (acceptance radius, pass radius
    and yaw dropped), NAV_LOITER_TIME its time likewise; commands without a stored location come
    back in frame 0 with x/y/z 0; autocontinue reads 1; rally altitude is int16 metres."""
    p = [_fin(it.param1), _fin(it.param2), _fin(it.param3), _fin(it.param4)]
    frame, x, y, z = it.frame, it.x, it.y, _fin(it.z)
    if it.mission_type == TYPE_MISSION:
        if it.command in (C.MAV_CMD_NAV_WAYPOINT, C.MAV_CMD_NAV_LOITER_TIME):
            p[0] = float(min(max(int(p[0]), 0), 65535))
        if it.command == C.MAV_CMD_NAV_WAYPOINT:
            p[1] = p[2] = p[3] = 0.0
        if it.command in AP_LOCATION_COMMANDS:
            z = int(z * 100.0) / 100.0
        else:
            frame, x, y, z = mavlink.MAV_FRAME_GLOBAL, 0, 0, 0.0
    elif it.mission_type == TYPE_RALLY:
        z = float(max(min(int(z), 32767), -32768))
    return replace(
        it, frame=frame, x=x, y=y, z=z, param1=p[0], param2=p[1], param3=p[2], param4=p[3], autocontinue=1
    )


@dataclass
class Plan:
    items: list[WireItem] = field(default_factory=list)
    opaque_id: int = 0  # CRC32 of the items; 0 for an empty plan (what PX4 reports)


def plan_id(items: list[WireItem]) -> int:
    crc = 0
    for it in items:
        crc = zlib.crc32(it.crc_bytes(), crc)
    return crc & 0xFFFFFFFF if items else 0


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


Sender = Callable[[Any, Any], None]


class MissionServer:
    """Stores the three plans and runs transfers. ``send(link, msg)`` puts a message on one link."""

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
        self._send = send
        self.capacity = {TYPE_MISSION: capacity, TYPE_FENCE: fence_capacity, TYPE_RALLY: rally_capacity}
        self.plans: dict[int, Plan] = {t: Plan() for t in PLAN_TYPES}
        self._home_item = home_item or (lambda: None)
        self._on_commit = on_commit or (lambda t, p: None)
        self._statustext = statustext or (lambda sev, text: None)
        self._current_seq = current_seq or (lambda: 0)
        self.upload_timeout_s = flavor.upload_timeout_s if upload_timeout_s is None else upload_timeout_s
        self.upload_retry_s = flavor.upload_retry_s if upload_retry_s is None else upload_retry_s
        self.sysid, self.compid = sysid, compid
        # ArduPilot runs one protocol object per plan type; PX4 one state machine for all.
        self.transfers: dict[int, Transfer] = {}
        self._px4_int_mode = True
        self._px4_sendlist: tuple[tuple[int, int, int], int] | None = None
        self._px4_last_done: tuple[tuple[int, int, int], int, int] | None = None
        self.stats = {
            "uploads_accepted": 0,
            "uploads_failed": 0,
            "uploads_timed_out": 0,
            "requests_sent": 0,
            "items_served": 0,
        }
        if flavor.home_at_seq0:
            self.plans[TYPE_MISSION] = Plan()

    # ----------------------------------------------------------------- helpers
    def _slot(self, mission_type: int) -> int:
        return mission_type if not self.flavor.is_px4 else -1

    def _active(self, mission_type: int) -> Transfer | None:
        return self.transfers.get(self._slot(mission_type))

    def _ack(
        self, link: Any, sysid: int, compid: int, result: int, mission_type: int, opaque_id: int = 0
    ) -> None:
        """MISSION_ACK; an accepted upload carries the new plan's id in opaque_id (0 otherwise)."""
        self._send(link, MissionAck(sysid, compid, result, mission_type, opaque_id))

    def item_count(self, mission_type: int) -> int:
        n = len(self.plans[mission_type].items)
        if mission_type == TYPE_MISSION and self.flavor.home_at_seq0:
            # ArduPilot: item 0 is home and always counted once home exists
            return max(n, 1) if self._home_item() is not None else n
        return n

    def plan_id(self, mission_type: int) -> int:
        """The stored plan's id (a CRC32 of its items; 0 for an empty plan), as PX4 does it."""
        return self.plans[mission_type].opaque_id if mission_type in self.plans else 0

    def max_items(self, mission_type: int) -> int:
        if mission_type == TYPE_MISSION and self.flavor.home_at_seq0 and self._home_item() is None:
            return 0  # ArduPilot before its home is known ("Only 0 items are supported", seen)
        return self.capacity[mission_type]

    def stored_item(self, mission_type: int, seq: int) -> WireItem | None:
        if mission_type == TYPE_MISSION and self.flavor.home_at_seq0 and seq == 0:
            return self._home_item()
        items = self.plans[mission_type].items
        return items[seq] if 0 <= seq < len(items) else None

    @staticmethod
    def _owner(link: Any, msg: Any) -> tuple[int, int, int]:
        return (link.id, msg.get_srcSystem(), msg.get_srcComponent())

    # ----------------------------------------------------------------- validation
    def validate(self, it: WireItem) -> int:
        """MAV_MISSION_RESULT for one item, in the order a firmware checks it."""
        if it.frame not in self.flavor.frames:
            return mavlink.MAV_MISSION_UNSUPPORTED_FRAME
        if it.command not in COMMANDS_BY_TYPE.get(it.mission_type, frozenset()):
            return mavlink.MAV_MISSION_UNSUPPORTED
        if it.is_global:
            lat, lon = it.lat_lon_deg()
            if not (-90.0 <= lat <= 90.0):
                return mavlink.MAV_MISSION_INVALID_PARAM5_X
            if not (-180.0 <= lon <= 180.0):
                return mavlink.MAV_MISSION_INVALID_PARAM6_Y
            if not math.isfinite(it.z):
                return mavlink.MAV_MISSION_INVALID_PARAM7
        if it.command == mavlink.MAV_CMD_DO_JUMP and not math.isfinite(it.param1):
            return mavlink.MAV_MISSION_INVALID_PARAM1
        return mavlink.MAV_MISSION_ACCEPTED

    # ----------------------------------------------------------------- upload
    def handle_count(self, link: Any, msg: Any, now: float) -> None:
        mtype = getattr(msg, "mission_type", 0)
        sysid, compid = msg.get_srcSystem(), msg.get_srcComponent()
        if mtype not in PLAN_TYPES:
            self._ack(link, sysid, compid, mavlink.MAV_MISSION_UNSUPPORTED, mtype)
            return
        owner = self._owner(link, msg)
        active = self._active(mtype)
        if active is not None:
            if active.owner != owner:
                self._statustext(mavlink.MAV_SEVERITY_WARNING, "Mission upload busy")
                self._ack(link, sysid, compid, self.flavor.busy_result, mtype)
                return
            if (
                self.flavor.is_px4
                and active.expected == active.first
                and active.count == msg.count
                and active.mission_type == mtype
            ):
                # PX4: our first MISSION_REQUEST was probably lost; ask again
                self._request(active, now)
                return
            self.transfers.pop(self._slot(mtype), None)  # the same GCS restarts its upload
        if self.flavor.is_px4:
            self._px4_sendlist = None
        if msg.count > self.max_items(mtype):
            self._ack(link, sysid, compid, mavlink.MAV_MISSION_NO_SPACE, mtype)
            self._statustext(
                mavlink.MAV_SEVERITY_WARNING, f"Only {self.max_items(mtype)} items are supported"
            )
            return
        if msg.count == 0:
            self._commit(mtype, [])
            self._ack(link, sysid, compid, mavlink.MAV_MISSION_ACCEPTED, mtype)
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
        self._request(t, now)

    def handle_write_partial(self, link: Any, msg: Any, now: float) -> None:
        mtype = getattr(msg, "mission_type", 0)
        sysid, compid = msg.get_srcSystem(), msg.get_srcComponent()
        if not self.flavor.partial_write:
            return  # PX4 has no handler for MISSION_WRITE_PARTIAL_LIST: it is ignored
        if mtype not in PLAN_TYPES:
            self._ack(link, sysid, compid, mavlink.MAV_MISSION_UNSUPPORTED, mtype)
            return
        active = self._active(mtype)
        if active is not None and active.owner != self._owner(link, msg):
            self._ack(link, sysid, compid, self.flavor.busy_result, mtype)
            return
        n = self.item_count(mtype)
        start, end = msg.start_index, msg.end_index
        if start < 0 or end < start or start > n or end > n:
            self._statustext(mavlink.MAV_SEVERITY_WARNING, "Flight plan update rejected")
            self._ack(link, sysid, compid, mavlink.MAV_MISSION_ERROR, mtype)
            return
        count = max(n, end + 1)
        if count > self.max_items(mtype):
            self._ack(link, sysid, compid, mavlink.MAV_MISSION_NO_SPACE, mtype)
            return
        t = Transfer(
            owner=self._owner(link, msg),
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
        self._request(t, now)

    def _request(self, t: Transfer, now: float) -> None:
        sysid, compid = t.owner[1], t.owner[2]
        if t.use_int:
            m = mavlink.MAVLink_mission_request_int_message(sysid, compid, t.expected, t.mission_type)
        else:
            m = mavlink.MAVLink_mission_request_message(sysid, compid, t.expected, t.mission_type)
        t.last_req_wall = now
        t.requests_sent += 1
        self.stats["requests_sent"] += 1
        self._send(t.link, m)

    def handle_item(self, link: Any, msg: Any, now: float, is_int: bool) -> None:
        mtype = getattr(msg, "mission_type", 0)
        sysid, compid = msg.get_srcSystem(), msg.get_srcComponent()
        t = self._active(mtype)
        if self.flavor.is_px4:
            self._px4_int_mode = is_int
        if t is None or t.mission_type != mtype:
            if not self.flavor.is_px4:
                return  # ArduPilot: no upload in progress on this link -> ignored
            done = self._px4_last_done
            if done is not None and done == (self._owner(link, msg), mtype, msg.seq + 1):
                # PX4: the last item again - our ACCEPTED was lost; say it again
                self._ack(link, sysid, compid, mavlink.MAV_MISSION_ACCEPTED, mtype, self.plan_id(mtype))
                return
            self._statustext(mavlink.MAV_SEVERITY_CRITICAL, "IGN MISSION_ITEM: No transfer")
            self._ack(link, sysid, compid, mavlink.MAV_MISSION_ERROR, mtype)
            return
        if t.owner != self._owner(link, msg):
            self._ack(link, sysid, compid, self.flavor.busy_result, mtype)
            return
        if msg.seq != t.expected:
            if self.flavor.is_px4:
                return  # PX4: ignore; the retry timer re-requests the expected one
            self._ack(link, sysid, compid, mavlink.MAV_MISSION_INVALID_SEQUENCE, mtype)
            return
        item = self._to_wire(msg, is_int, mtype)
        result = self.validate(item)
        if mtype == TYPE_MISSION and self.flavor.home_at_seq0 and item.seq == 0:
            result = mavlink.MAV_MISSION_ACCEPTED  # ArduPilot replaces item 0 by its home anyway
        if result != mavlink.MAV_MISSION_ACCEPTED:
            self.transfers.pop(self._slot(mtype), None)
            self.stats["uploads_failed"] += 1
            self._statustext(mavlink.MAV_SEVERITY_WARNING, f"Mission item {item.seq} rejected ({result})")
            self._ack(link, sysid, compid, result, mtype)
            return
        t.items[item.seq] = item
        t.last_rx_wall = now
        t.expected += 1
        if t.expected > t.last:
            self.transfers.pop(self._slot(mtype), None)
            if t.partial:
                items = list(self.plans[mtype].items)
                if mtype == TYPE_MISSION and self.flavor.home_at_seq0 and not items:
                    home = self._home_item()
                    items = [home] if home is not None else []
                while len(items) < t.count:
                    items.append(t.items[len(items)])
                for seq, it in t.items.items():
                    items[seq] = it
            else:
                items = [t.items[s] for s in range(t.count)]
            self._commit(mtype, items)
            self.stats["uploads_accepted"] += 1
            self._px4_last_done = (t.owner, mtype, t.count)
            self._ack(link, sysid, compid, mavlink.MAV_MISSION_ACCEPTED, mtype, self.plan_id(mtype))
            return
        self._request(t, now)

    def _to_wire(self, msg: Any, is_int: bool, mtype: int) -> WireItem:
        frame = int(msg.frame)
        x, y = msg.x, msg.y
        if frame in GLOBAL_FRAMES:
            if is_int:
                xi, yi = int(x), int(y)
            else:
                xi = round(x * 1e7) if math.isfinite(x) else 2**31 - 1
                yi = round(y * 1e7) if math.isfinite(y) else 2**31 - 1
        else:
            xi = int(x) if math.isfinite(x) else 0
            yi = int(y) if math.isfinite(y) else 0
        return WireItem(
            seq=int(msg.seq),
            frame=frame,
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

    def _commit(self, mtype: int, items: list[WireItem]) -> None:
        items = [replace(it, seq=i, current=0, mission_type=mtype) for i, it in enumerate(items)]
        if not self.flavor.is_px4:
            items = [ardupilot_stored(it) if it.seq > 0 or mtype != TYPE_MISSION else it for it in items]
        plan = Plan(items=items, opaque_id=plan_id(items))
        self.plans[mtype] = plan
        self._on_commit(mtype, plan)

    def handle_ack(self, link: Any, msg: Any, now: float) -> None:
        """A GCS's MISSION_ACK: ends a download; OPERATION_CANCELLED (or any error) from the uploading
        GCS cancels its upload, leaving the stored plan untouched."""
        mtype = getattr(msg, "mission_type", 0)
        t = self._active(mtype)
        if t is not None and t.owner == self._owner(link, msg) and t.mission_type == mtype:
            if msg.type == mavlink.MAV_MISSION_UNSUPPORTED and self.flavor.is_px4:
                t.use_int = not t.use_int  # PX4: the GCS can't do this request type; switch
                self._request(t, now)
                return
            if msg.type != mavlink.MAV_MISSION_ACCEPTED:
                self.transfers.pop(self._slot(mtype), None)
                self.stats["uploads_failed"] += 1
                log.info("upload of type %d cancelled by the GCS (%d)", mtype, msg.type)
            return
        if self._px4_sendlist is not None and self._px4_sendlist[0] == self._owner(link, msg):
            self._px4_sendlist = None

    # ----------------------------------------------------------------- download
    def handle_request_list(self, link: Any, msg: Any, now: float) -> None:
        mtype = getattr(msg, "mission_type", 0)
        sysid, compid = msg.get_srcSystem(), msg.get_srcComponent()
        if mtype not in PLAN_TYPES:
            self._ack(link, sysid, compid, mavlink.MAV_MISSION_UNSUPPORTED, mtype)
            return
        active = self._active(mtype)
        if active is not None:
            if self.flavor.is_px4:
                self._statustext(
                    mavlink.MAV_SEVERITY_INFO, "Mission download request ignored, already active"
                )
                return
            self._ack(link, sysid, compid, mavlink.MAV_MISSION_DENIED, mtype)
            return
        if self.flavor.is_px4:
            self._px4_sendlist = (self._owner(link, msg), mtype)
        self._send(link, MissionCount(sysid, compid, self.item_count(mtype), mtype, self.plan_id(mtype)))

    def handle_request(self, link: Any, msg: Any, now: float, is_int: bool) -> None:
        mtype = getattr(msg, "mission_type", 0)
        sysid, compid = msg.get_srcSystem(), msg.get_srcComponent()
        if mtype not in PLAN_TYPES:
            self._ack(link, sysid, compid, mavlink.MAV_MISSION_UNSUPPORTED, mtype)
            return
        if self._active(mtype) is not None:
            if not self.flavor.is_px4:
                self._ack(link, sysid, compid, mavlink.MAV_MISSION_DENIED, mtype)
            return
        if self.flavor.is_px4:
            self._px4_int_mode = is_int
            if self._px4_sendlist is None or self._px4_sendlist != (self._owner(link, msg), mtype):
                return  # PX4 answers only the partner of a download it started
        it = self.stored_item(mtype, msg.seq)
        if it is None:
            if self.flavor.is_px4:
                self._px4_sendlist = None
                self._ack(link, sysid, compid, mavlink.MAV_MISSION_ERROR, mtype)
            else:
                self._ack(link, sysid, compid, mavlink.MAV_MISSION_INVALID_SEQUENCE, mtype)
            return
        current = 1 if (mtype == TYPE_MISSION and msg.seq == self._current_seq()) else 0
        self.stats["items_served"] += 1
        if is_int:
            out = mavlink.MAVLink_mission_item_int_message(
                sysid,
                compid,
                msg.seq,
                it.frame,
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
                it.frame,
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
        self._send(link, out)

    # ----------------------------------------------------------------- clear
    def handle_clear_all(self, link: Any, msg: Any, now: float) -> None:
        mtype = getattr(msg, "mission_type", 0)
        sysid, compid = msg.get_srcSystem(), msg.get_srcComponent()
        types = PLAN_TYPES if mtype == TYPE_ALL else (mtype,)
        if mtype != TYPE_ALL and mtype not in PLAN_TYPES:
            self._ack(link, sysid, compid, mavlink.MAV_MISSION_UNSUPPORTED, mtype)
            return
        if any(self._active(t) is not None for t in types):
            if self.flavor.is_px4:
                self._statustext(mavlink.MAV_SEVERITY_CRITICAL, "WPM: IGN CLEAR CMD: Busy")
                return
            self._ack(link, sysid, compid, mavlink.MAV_MISSION_ERROR, mtype)
            return
        for t in types:
            self._commit(t, [])
        self._ack(link, sysid, compid, mavlink.MAV_MISSION_ACCEPTED, mtype)

    # ----------------------------------------------------------------- timers
    def update(self, now: float) -> None:
        for slot, t in list(self.transfers.items()):
            if now - t.last_rx_wall > self.upload_timeout_s:
                self.transfers.pop(slot, None)
                self.stats["uploads_timed_out"] += 1
                if self.flavor.cancel_ack_on_timeout:
                    self._ack(
                        t.link,
                        t.owner[1],
                        t.owner[2],
                        mavlink.MAV_MISSION_OPERATION_CANCELLED,
                        t.mission_type,
                    )
                else:
                    self._statustext(mavlink.MAV_SEVERITY_CRITICAL, "Operation timeout")
                continue
            if now - t.last_req_wall > self.upload_retry_s:
                self._request(t, now)

    def drop_link(self, link_id: int) -> None:
        """A TCP client went away: its upload ends (the stored plan stays)."""
        for slot, t in list(self.transfers.items()):
            if t.owner[0] == link_id:
                self.transfers.pop(slot, None)
