"""The GCS side of the MAVLink mission microservice, as explicit state machines.

Protocol (https://mavlink.io/en/services/mission.html), for mission types mission / fence / rally:

- upload:   GCS MISSION_COUNT(n) → vehicle MISSION_REQUEST_INT(seq) (ArduPilot: legacy MISSION_REQUEST)
            → GCS MISSION_ITEM_INT(seq) … → vehicle MISSION_ACK. The vehicle drives: we answer whatever seq
            it asks for (duplicates and out-of-order requests included), resend the last item when it goes
            quiet, and accept the ACK only once every item has been asked for (an earlier ACCEPTED is a
            stale duplicate, never a silent partial).
- download: GCS MISSION_REQUEST_LIST → vehicle MISSION_COUNT(n) → GCS MISSION_REQUEST_INT(seq) for each
            seq in order → vehicle MISSION_ITEM_INT → GCS final MISSION_ACK(ACCEPTED).
- clear:    MISSION_CLEAR_ALL → MISSION_ACK.
- set current: MAV_CMD_DO_SET_MISSION_CURRENT (COMMAND_LONG); if UNSUPPORTED, the deprecated
            MISSION_SET_CURRENT, confirmed by MISSION_CURRENT.

Timeouts and retries are the spec's (1500 ms for a first answer, 250 ms per item, 5 retries), adaptive
to the measured round trip (see machine.py). Any non-zero MISSION_ACK ends a transfer with
:class:`MissionRejected` — except INVALID_SEQUENCE, which ArduPilot sends mid-stream when it sees an item
it did not ask for and then carries on; it only becomes the error if the transfer then stalls.
"""

from __future__ import annotations

import logging
import re
import struct
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

from uavnav.errors import (
    CommandRejected,
    ConfigError,
    LinkTimeout,
    MissionError,
    MissionRejected,
    MissionVerifyError,
    VehicleNotReady,
    mission_result_name,
)
from uavnav.link.command import CommandMachine
from uavnav.link.connection import MAV
from uavnav.link.machine import Machine, RttEstimator, TransferConfig, drive
from uavnav.mission.items import (
    MISSION_TYPE_FENCE,
    MISSION_TYPE_MISSION,
    MISSION_TYPE_RALLY,
    MissionItem,
)

log = logging.getLogger(__name__)

ProgressCallback = Callable[[int, int], None]
"""``progress(done, total)``: items transferred so far; called on the receive thread."""

MISSION_TYPE_NAMES = {MISSION_TYPE_MISSION: "mission", MISSION_TYPE_FENCE: "fence",
                      MISSION_TYPE_RALLY: "rally"}
MISSION_TYPES = {v: k for k, v in MISSION_TYPE_NAMES.items()}

UPLOAD_ITEM_PATIENCE_S = 3.0
ACCEPTED = MAV.MAV_MISSION_ACCEPTED
NO_SPACE = MAV.MAV_MISSION_NO_SPACE
INVALID_SEQUENCE = MAV.MAV_MISSION_INVALID_SEQUENCE
OPERATION_CANCELLED = MAV.MAV_MISSION_OPERATION_CANCELLED

_GLOBAL_FRAMES = frozenset({MAV.MAV_FRAME_GLOBAL, MAV.MAV_FRAME_GLOBAL_RELATIVE_ALT, MAV.MAV_FRAME_GLOBAL_INT,
                            MAV.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT, MAV.MAV_FRAME_GLOBAL_TERRAIN_ALT,
                            MAV.MAV_FRAME_GLOBAL_TERRAIN_ALT_INT})


# ---------------------------------------------------------------------------- wire helpers
def item_to_message(item: MissionItem, target_system: int, target_component: int) -> Any:
    """MissionItem → pymavlink MISSION_ITEM_INT."""
    return MAV.MAVLink_mission_item_int_message(
        target_system, target_component, item.seq, item.frame, item.command, item.current, item.autocontinue,
        item.param1, item.param2, item.param3, item.param4, item.x, item.y, item.z, item.mission_type)


def message_to_item(msg: Any) -> MissionItem:
    """MISSION_ITEM_INT (or the legacy float MISSION_ITEM) → MissionItem."""
    x, y = msg.x, msg.y
    if msg.get_type() == "MISSION_ITEM":  # float: degrees for global frames, metres otherwise
        scale = 1e7 if msg.frame in _GLOBAL_FRAMES else 1e4
        x, y = round(x * scale), round(y * scale)
    return MissionItem(seq=msg.seq, frame=msg.frame, command=msg.command, current=msg.current,
                       autocontinue=msg.autocontinue, param1=msg.param1, param2=msg.param2,
                       param3=msg.param3, param4=msg.param4, x=int(x), y=int(y), z=msg.z,
                       mission_type=getattr(msg, "mission_type", 0))


def _payload(msg: Any) -> bytes:
    buf = bytes(msg.get_msgbuf())
    if not buf:
        return b""
    if buf[0] == 0xFD:  # MAVLink 2: 10-byte header, trailing zero bytes of the payload are truncated
        return buf[10:10 + buf[1]]
    return buf[6:6 + buf[1]]


def _extension_u32(msg: Any, offset: int) -> int:
    data = _payload(msg).ljust(offset + 4, b"\0")
    return struct.unpack_from("<I", data, offset)[0]


def opaque_id_of(msg: Any) -> int:
    """MISSION_ACK / MISSION_COUNT ``opaque_id`` (MAVLink 2 extension), 0 when absent.

    pymavlink 2.4.50's dialects predate the field, so it is read from the raw payload when the message
    class does not know it: MISSION_ACK carries it at payload offset 4, MISSION_COUNT at 5.
    """
    value = getattr(msg, "opaque_id", None)
    if value is not None:
        return int(value)
    mtype = msg.get_type()
    if mtype == "MISSION_ACK":
        return _extension_u32(msg, 4)
    if mtype == "MISSION_COUNT":
        return _extension_u32(msg, 5)
    return 0


def mission_current_ids(msg: Any) -> tuple[int, int, int]:
    """MISSION_CURRENT (mission_id, fence_id, rally_points_id), 0 where the vehicle does not send them."""
    if getattr(msg, "mission_id", None) is not None:
        return int(msg.mission_id), int(msg.fence_id), int(msg.rally_points_id)
    return _extension_u32(msg, 6), _extension_u32(msg, 10), _extension_u32(msg, 14)


def _mission_type_of(msg: Any) -> int:
    return int(getattr(msg, "mission_type", 0) or 0)


@dataclass(frozen=True)
class UploadResult:
    count: int
    mission_type: int
    opaque_id: int            # the vehicle's id for the plan it now holds (0: it does not say)
    legacy_requests: int      # how many requests came as the deprecated MISSION_REQUEST
    resends: int              # messages we sent again after a timeout


@dataclass(frozen=True)
class DownloadResult:
    items: tuple[MissionItem, ...]
    mission_type: int
    opaque_id: int
    resends: int
    count: int                # what MISSION_COUNT said (== len(items) unless count_only)


# ---------------------------------------------------------------------------- upload
class UploadMachine(Machine):
    """Upload ``items`` (seq 0..n-1) of one mission type."""

    MESSAGE_TYPES = frozenset({"MISSION_REQUEST_INT", "MISSION_REQUEST", "MISSION_ACK", "STATUSTEXT"})

    def __init__(self, send: Any, items: Sequence[MissionItem], *, mission_type: int = MISSION_TYPE_MISSION,
                 progress: ProgressCallback | None = None, **kw: Any) -> None:
        super().__init__(send, **kw)
        for i, item in enumerate(items):
            if item.seq != i:
                raise MissionError(f"item {i} has seq {item.seq}; items must be numbered 0..n-1 in order")
        self.items = [item if item.mission_type == mission_type else
                      MissionItem(**{**item.__dict__, "mission_type": mission_type}) for item in items]
        self.mission_type = mission_type
        self.progress = progress
        self.state = "idle"
        self.max_requested = -1
        self.max_sent = -1
        self.last_sent_seq: int | None = None
        self.legacy_requests = 0
        self.implied_requests = 0
        self._implied_at: float | None = None
        self._error_acks = 0
        self._sent_at_seq: dict[int, float] = {}  # when each item was last sent
        self._messages: list[Any] = [None] * len(self.items)
        self.resends = 0
        self.invalid_sequence_seen = False
        self.not_ready_text: str | None = None

    @property
    def count(self) -> int:
        return len(self.items)

    def _count_message(self) -> Any:
        return MAV.MAVLink_mission_count_message(self.target_system, self.target_component, self.count,
                                                 self.mission_type)

    def start(self, now: float) -> None:
        self.state = "count_sent"
        self._send(self._count_message())
        self._sent_fresh(now)
        self._arm(now, self.config.timeout_s)
        if self.progress:
            self.progress(0, self.count)

    def handle(self, msg: Any, now: float) -> None:
        mtype = msg.get_type()
        if mtype == "STATUSTEXT":
            text = str(msg.text).strip("\0 ")
            if msg.get_srcSystem() == self.target_system and re.search(r"only \d+ items", text.lower()):
                self.not_ready_text = text
                if self.state == "no_space":
                    self._maybe_fail_no_space(final=False)
            return
        if not self._is_from_target(msg) or _mission_type_of(msg) != self.mission_type:
            return
        if mtype in ("MISSION_REQUEST_INT", "MISSION_REQUEST"):
            self._on_request(msg.seq, legacy=mtype == "MISSION_REQUEST", now=now)
        elif mtype == "MISSION_ACK":
            self._on_ack(msg, now)

    def _on_request(self, seq: int, *, legacy: bool, now: float) -> None:
        if seq >= self.count or self.state == "idle":
            log.debug("ignoring request for seq %d of a %d-item upload (stale)", seq, self.count)
            return
        if legacy:
            self.legacy_requests += 1
        self.invalid_sequence_seen = False  # the vehicle carried on after it: it was not terminal
        fresh = seq > self.max_requested
        if fresh:
            self._answered(now)  # the request for a new seq is the answer to our previous item/count
        else:
            self._retransmitted = True  # Karn: the next round trip is ambiguous
        sent_at = self._sent_at_seq.get(seq)
        crossing = (fresh and sent_at is not None
                    and now - sent_at < self._timeout_s(self.config.item_timeout_s))
        if not crossing:  # (a pipelined item already on its way crossed this request: do not repeat it)
            self._send_item(seq, now)
        self.state = "items"
        if fresh:
            self.max_requested = seq
            self._error_acks = 0
            self._sent_fresh(now)
            if self.progress:
                self.progress(seq, self.count)
            # Send the next items now, before the vehicle asks: its request for each then crosses the
            # item on the wire, and our latency per item is hidden (see TransferConfig.pipeline).
            for ahead in range(seq + 1, min(seq + 1 + self.config.pipeline, self.count)):
                if ahead not in self._sent_at_seq:
                    self._send_item(ahead, now)
        self._arm_after_item(now, seq)

    def _send_item(self, seq: int, now: float | None = None) -> None:
        msg = self._messages[seq]
        if msg is None:  # built once per item: a resend or an answer costs only the framing
            msg = self._messages[seq] = item_to_message(self.items[seq], self.target_system,
                                                        self.target_component)
        self._send(msg)
        self.last_sent_seq = seq
        self.max_sent = max(self.max_sent, seq)
        if now is not None:
            self._sent_at_seq[seq] = now

    def _all_sent(self) -> bool:
        return self.max_sent == self.count - 1

    def _on_ack(self, msg: Any, now: float) -> None:
        result = int(msg.type)
        if result == ACCEPTED:
            if self.count == 0 or self._all_sent():
                self._answered(now)
                if self.progress:
                    self.progress(self.count, self.count)
                self._finish(UploadResult(self.count, self.mission_type, opaque_id_of(msg),
                                          self.legacy_requests, self.resends))
            else:  # a duplicated / delayed ACK of an earlier transfer: never take it as success
                log.debug("ignoring ACCEPTED before all %d items were requested", self.count)
            return
        if result == INVALID_SEQUENCE and self.state == "items":
            # ArduPilot: an item it did not expect; the transfer goes on. If that item was our resend of
            # the highest seq it asked for, it already holds that one (its expected seq only grows, one
            # item at a time), so it expects the next: its request was lost. Answer the implied request
            # now instead of waiting for the vehicle's own timer (250 ms per lost request).
            # The hint is only as good as the guess (a late duplicate of an older item also draws this
            # ack), so the retransmit timer keeps resending the item actually requested, and the hint is
            # sent at most once per retransmit interval.
            self.invalid_sequence_seen = True
            nxt = self.max_sent + 1
            interval = self._timeout_s(self.config.item_timeout_s)
            in_window = nxt <= self.max_requested + self.config.upload_window - 1
            if (0 < nxt < self.count and in_window
                    and (self._implied_at is None or now - self._implied_at >= interval)):
                self.implied_requests += 1
                self._implied_at = now
                self._send_item(nxt, now)
            return
        seq = self.max_requested if self.max_requested >= 0 else None
        if result == NO_SPACE and self.state == "count_sent" and self.count > 0:
            # ArduPilot explains NO_SPACE in a STATUSTEXT ("Only 0 items are supported" before it has a
            # home), which may arrive just after the ACK: give it a moment before deciding what it meant
            self.state = "no_space"
            self.deadline = now + min(0.25, self.config.timeout_s)
            self._maybe_fail_no_space(final=False)
            return
        if (result == MAV.MAV_MISSION_ERROR and not self._all_sent()
                and self._error_acks < self.config.retries):
            # possibly a leftover of the previous transfer (PX4 acks ERROR to each item that arrives
            # after an upload ended); a real refusal repeats each time the vehicle sees our next message
            self._error_acks += 1
            if self.state == "count_sent":
                self._send(self._count_message())
            return
        if self._all_sent() and result == MAV.MAV_MISSION_ERROR:
            # Once every item is out, the vehicle may have finished (its ACK lost or overtaken) and now
            # answers a late or resent item it no longer expects: PX4 acks ERROR ("IGN MISSION_ITEM: No
            # transfer"). Whether it holds the plan only a read-back can tell; say so instead of
            # claiming either outcome.
            err = LinkTimeout(f"{MISSION_TYPE_NAMES.get(self.mission_type, self.mission_type)} upload to "
                              f"system {self.target_system} on {self.link_name}: the final MISSION_ACK was "
                              f"lost; the resent last item drew {mission_result_name(result)}")
            err.ack_missing = True  # type: ignore[attr-defined]
            self._fail(err)
            return
        self._fail(MissionRejected(result, seq))

    def _maybe_fail_no_space(self, *, final: bool) -> None:
        text = self.not_ready_text
        if text is not None and re.search(r"\bonly 0 items\b", text.lower()):
            self._fail(VehicleNotReady(NO_SPACE, None, (
                f"vehicle is not ready for a mission: it has no home position yet "
                f"(it answered MISSION_COUNT with NO_SPACE, {text!r}); "
                "wait for a GPS fix and home, or use --wait-ready")))
        elif text is not None or final:
            why = f" ({text!r})" if text else ""
            self._fail(MissionRejected(NO_SPACE, None, (
                f"vehicle has no room for {self.count} {MISSION_TYPE_NAMES.get(self.mission_type, '')} "
                f"items: {mission_result_name(NO_SPACE)}{why}")))

    def poll(self, now: float) -> None:
        if self.state == "no_space" and self.deadline is not None and now >= self.deadline:
            self._maybe_fail_no_space(final=True)
            return
        super().poll(now)

    def _on_timeout(self, now: float) -> None:
        self.resends += 1
        if self.state == "count_sent":
            self._send(self._count_message())
            self._arm(now, self.config.timeout_s)
            return
        # Resend the newest item the vehicle asked for (an old request answered on the way must not
        # become what we keep resending) and, up to ``upload_window`` items, the ones after it that we
        # may have sent already, plus one more. Silence after item k means our item was lost or the
        # vehicle's next request was; both firmwares take any item whose seq is the one they expect and
        # drop (PX4) or INVALID_SEQUENCE-ack (ArduPilot) the others, and both wait on their own retry
        # timer (PX4 250 ms, ArduPilot 1 s) after a lost request. The vehicle's expected seq lies in
        # [highest requested, highest sent + 1], so this covers it whichever message was lost.
        lo = max(self.max_requested, 0)
        hi = min(self.max_sent + 1, lo + self.config.upload_window - 1, self.count - 1)
        for seq in range(lo, max(lo, hi) + 1):
            self._send_item(seq, now)
        self.implied_requests += max(0, hi - lo)
        seq = lo
        self._arm_after_item(now, seq)

    def _arm_after_item(self, now: float, seq: int) -> None:
        if self._all_sent():  # (the last item may have gone out ahead of its request)
            # Waiting for the final ACK. A vehicle that finished ignores (ArduPilot) or refuses (PX4) our
            # resends, so a lost ACK never comes back: after ten retransmit timeouts (at most the spec's
            # 1.5 s) stop and let a read-back decide (LinkTimeout with ack_missing) instead of waiting
            # out every retry.
            patience = min(self.config.timeout_s, max(0.25, 10 * self._timeout_s(self.config.item_timeout_s)))
            self._arm(now, self.config.timeout_s, patience_s=patience)
        else:
            # The vehicle drives an upload and re-requests on its own timer (ArduPilot 1 s), so wait at
            # least a few of those before calling the link dead; it cancels by itself much later (5-8 s).
            self._arm(now, self.config.item_timeout_s,
                      patience_s=max((self.config.retries + 1) * self.config.item_timeout_s,
                                     UPLOAD_ITEM_PATIENCE_S))

    def _give_up(self, now: float) -> None:
        if self.invalid_sequence_seen and not self._all_sent():
            # INVALID_SEQUENCE was the last word before the end: it was terminal after all
            err = MissionRejected(INVALID_SEQUENCE, self.max_requested)
            err.stalled = True  # type: ignore[attr-defined]
            self._fail(err)
            return
        if self.state == "count_sent":
            what = f"no MISSION_REQUEST after MISSION_COUNT({self.count})"
        elif self._all_sent():
            what = f"no MISSION_ACK after the last item (seq {self.count - 1})"
        else:
            what = f"no MISSION_REQUEST after item {self.last_sent_seq} of {self.count}"
        err = LinkTimeout(f"{MISSION_TYPE_NAMES.get(self.mission_type, self.mission_type)} upload to system "
                          f"{self.target_system} on {self.link_name}: {what}, {self.config.retries} retries")
        err.ack_missing = self._all_sent()  # type: ignore[attr-defined]
        self._fail(err)


# ---------------------------------------------------------------------------- download
class DownloadMachine(Machine):
    """Download all items of one mission type. ``count_only`` stops after MISSION_COUNT (plan id check)."""

    MESSAGE_TYPES = frozenset({"MISSION_COUNT", "MISSION_ITEM_INT", "MISSION_ITEM", "MISSION_ACK",
                               "MISSION_REQUEST", "MISSION_REQUEST_INT"})

    def __init__(self, send: Any, *, mission_type: int = MISSION_TYPE_MISSION,
                 progress: ProgressCallback | None = None, count_only: bool = False,
                 resume: DownloadResult | None = None, **kw: Any) -> None:
        super().__init__(send, **kw)
        self.mission_type = mission_type
        self.progress = progress
        self.count_only = count_only
        self.state = "idle"
        self.count = 0
        self.opaque_id = 0
        self.items: list[MissionItem] = []
        # items of an interrupted download of the same plan: kept if the vehicle reports the same
        # count and plan id again, so a retry continues instead of starting over
        self.resume = resume
        self._error_acks = 0
        self.resends = 0
        self.invalid_sequence_seen = False
        # busy vehicle (DENIED): when it first said so, when we ask again, how long we wait before that
        self._denied_since: float | None = None
        self._busy_retry_at: float | None = None
        self._busy_delay_s = 0.0
        self.denied = 0
        # mission types of upload requests addressed to us that no upload of ours asked for (a late
        # duplicate MISSION_COUNT opened them on the vehicle), not yet cancelled; and how many we cancelled
        self._strays: set[int] = set()
        self.cancelled_strays = 0

    def _list_message(self) -> Any:
        return MAV.MAVLink_mission_request_list_message(self.target_system, self.target_component,
                                                        self.mission_type)

    def _request_message(self, seq: int) -> Any:
        return MAV.MAVLink_mission_request_int_message(self.target_system, self.target_component, seq,
                                                       self.mission_type)

    def _ack_message(self, result: int, mission_type: int | None = None) -> Any:
        return MAV.MAVLink_mission_ack_message(self.target_system, self.target_component, result,
                                               self.mission_type if mission_type is None else mission_type)

    def start(self, now: float) -> None:
        self.state = "list_sent"
        self._send(self._list_message())
        self._sent_fresh(now)
        self._arm(now, self.config.timeout_s)

    def handle(self, msg: Any, now: float) -> None:
        mtype = msg.get_type()
        if mtype in ("MISSION_REQUEST", "MISSION_REQUEST_INT"):
            self._on_stray_request(msg)
            return
        if not self._is_from_target(msg) or _mission_type_of(msg) != self.mission_type:
            return
        if mtype == "MISSION_COUNT":
            if self.state != "list_sent":
                return  # a duplicate; we already know the count
            self._busy_done()
            self._answered(now)
            self._error_acks = 0
            self.count, self.opaque_id = int(msg.count), opaque_id_of(msg)
            if (self.resume is not None and self.resume.count == self.count
                    and self.resume.opaque_id == self.opaque_id and len(self.resume.items) < self.count):
                self.items = list(self.resume.items)
            if self.progress:
                self.progress(len(self.items), self.count)
            if self.count_only:
                # tell the vehicle we are done so it does not wait for requests (spec: cancel)
                self._send(self._ack_message(OPERATION_CANCELLED))
                self._finish(self._result_value())
            elif self.count == 0:
                self._send(self._ack_message(ACCEPTED))
                self._finish(self._result_value())
            else:
                self.state = "items"
                self._request(len(self.items), now)
        elif mtype in ("MISSION_ITEM_INT", "MISSION_ITEM"):
            if self.state != "items" or msg.seq != len(self.items):
                return  # duplicate, stale or out of order: we ask for each seq until we have it
            if mtype == "MISSION_ITEM" and msg.frame in _GLOBAL_FRAMES:
                log.warning("vehicle answered MISSION_REQUEST_INT with float MISSION_ITEM (seq %d): "
                            "positions lose precision", msg.seq)
            self._busy_done()
            self._answered(now)
            self._error_acks = 0
            self.items.append(message_to_item(msg))
            if self.progress:
                self.progress(len(self.items), self.count)
            if len(self.items) == self.count:
                self._send(self._ack_message(ACCEPTED))
                self._finish(self._result_value())
            else:
                self._request(len(self.items), now)
        elif mtype == "MISSION_ACK":
            result = int(msg.type)
            if result == ACCEPTED:
                return  # stale: a download ends with *our* ACK
            if result == INVALID_SEQUENCE:
                self.invalid_sequence_seen = True
                return
            if result == MAV.MAV_MISSION_DENIED:
                self._on_denied(now)
                return
            # A download has no ACK of its own until ours, so an error ACK may be a late leftover of
            # the previous transfer (PX4 acks ERROR to an upload item that arrives after the end). A real
            # refusal repeats when we ask again; a leftover does not.
            self._error_acks += 1
            # PX4 sends ERROR for each late upload item (a lossy link leaves several behind), so
            # tolerate as many of those as we would resend; other codes are believed the second time
            limit = self.config.retries + 1 if result == MAV.MAV_MISSION_ERROR else 2
            if self._error_acks >= limit:
                self._fail(MissionRejected(result, len(self.items) if self.state == "items" else None))
                return
            self.resends += 1
            if self.state == "list_sent":
                self._send(self._list_message())
            else:
                self._send(self._request_message(len(self.items)))

    def _request(self, seq: int, now: float) -> None:
        self._send(self._request_message(seq))
        self._sent_fresh(now)
        self._arm(now, self.config.item_timeout_s)

    # A vehicle refuses a download with DENIED while it is receiving an upload of that type (ArduPilot;
    # PX4 ignores the request instead). That upload may be a phantom of ours: on a link that duplicates
    # and delays, a copy of our MISSION_COUNT can reach the vehicle after our upload finished, and the
    # vehicle (rightly, per the protocol) opens a new upload, sends us MISSION_REQUEST(0) and re-requests
    # on its timer until it gives up (ArduPilot 8 s). The spec's way out is the GCS cancelling the
    # transfer it did not start: MISSION_ACK(OPERATION_CANCELLED, mission_type). So DENIED means "busy":
    # cancel any such upload addressed to us, ask again with a growing delay, and surface DENIED only
    # if it persists for as long as the whole wait for a first answer (``(retries + 1) · timeout_s``).
    def _on_stray_request(self, msg: Any) -> None:
        """An upload request addressed to us: we upload nothing, so it belongs to an upload the vehicle
        opened on a late duplicate of an old MISSION_COUNT (or a late copy of an old request)."""
        if (msg.get_srcSystem() != self.target_system
                or (self.target_component and msg.get_srcComponent() != self.target_component)
                or getattr(msg, "target_system", 0) != self.own_system
                or getattr(msg, "target_component", 0) not in (0, self.own_component)):
            return
        self._strays.add(_mission_type_of(msg))
        if self._denied_since is not None:  # the vehicle is busy and not serving us: cancel now
            self._cancel_strays()

    def _cancel_strays(self) -> None:
        # Only once the vehicle has shown it is not serving our download (DENIED, or REQUEST_LIST
        # ignored): a late copy of an old request looks the same as a phantom upload's, and a MISSION_ACK
        # from us in the middle of a download would end that download on PX4.
        for mission_type in sorted(self._strays):
            log.info("cancelling a %s upload we did not start (a late duplicate MISSION_COUNT opened it)",
                     MISSION_TYPE_NAMES.get(mission_type, mission_type))
            self._send(self._ack_message(OPERATION_CANCELLED, mission_type))
            self.cancelled_strays += 1
        self._strays.clear()

    def _on_denied(self, now: float) -> None:
        self.denied += 1
        if self._denied_since is None:
            self._denied_since, self._busy_delay_s = now, 0.0
        if now - self._denied_since >= (self.config.retries + 1) * self.config.timeout_s - 1e-9:
            self._fail(self._denied_error())
            return
        self._cancel_strays()
        if self._busy_retry_at is not None:
            return  # a retry is already scheduled (this DENIED answers an earlier copy)
        # back off: the first retry after a per-item timeout, doubling up to the first-answer timeout
        floor_s = min(self.config.item_timeout_s, self.config.timeout_s)
        self._busy_delay_s = min(self.config.timeout_s, max(floor_s, 2 * self._busy_delay_s))
        self._busy_retry_at = self.deadline = now + self._busy_delay_s
        log.info("%s download: vehicle busy (DENIED); asking again in %.2f s",
                 MISSION_TYPE_NAMES.get(self.mission_type, self.mission_type), self._busy_delay_s)

    def _denied_error(self) -> MissionRejected:
        return MissionRejected(MAV.MAV_MISSION_DENIED, len(self.items) if self.state == "items" else None)

    def _busy_done(self) -> None:
        self._denied_since = self._busy_retry_at = None

    def _ask_again(self, now: float) -> None:
        """Resend what we are waiting on (REQUEST_LIST or the next item's request)."""
        self.resends += 1
        self._retransmitted = True  # Karn: the answer's round trip is ambiguous
        if self.state == "list_sent":
            self._send(self._list_message())
            self._arm(now, self.config.timeout_s)
        else:
            self._send(self._request_message(len(self.items)))
            self._arm(now, self.config.item_timeout_s)

    def poll(self, now: float) -> None:
        if self._busy_retry_at is not None and not self.done:
            if now < self._busy_retry_at:
                return
            self._busy_retry_at = None
            self._waited_s = 0.0  # the vehicle answered: the wait for an answer starts again
            self._ask_again(now)
            return
        super().poll(now)

    def _result_value(self) -> DownloadResult:
        return DownloadResult(tuple(self.items), self.mission_type, self.opaque_id, self.resends, self.count)

    def _on_timeout(self, now: float) -> None:
        if self.state == "list_sent" and self._strays:
            self._cancel_strays()  # REQUEST_LIST unanswered: the vehicle may be busy with them (PX4)
        self.resends += 1
        if self.state == "list_sent":
            self._send(self._list_message())
            self._arm(now, self.config.timeout_s)
        else:
            self._send(self._request_message(len(self.items)))
            self._arm(now, self.config.item_timeout_s)

    def _give_up(self, now: float) -> None:
        if self._denied_since is not None:
            # still refusing when our patience ran out: the vehicle is busy, say so
            self._fail(self._denied_error())
            return
        if self.state == "list_sent":
            what = "no MISSION_COUNT after MISSION_REQUEST_LIST"
        else:
            what = f"no MISSION_ITEM_INT for seq {len(self.items)} of {self.count}"
        err = LinkTimeout(f"{MISSION_TYPE_NAMES.get(self.mission_type, self.mission_type)} download "
                          f"from system {self.target_system} on {self.link_name}: {what}, "
                          f"{self.config.retries} retries")
        err.partial = self._result_value() if self.state == "items" else None  # type: ignore[attr-defined]
        self._fail(err)


# ---------------------------------------------------------------------------- clear
class ClearMachine(Machine):
    """MISSION_CLEAR_ALL → MISSION_ACK for one mission type (or MAV_MISSION_TYPE_ALL = 255)."""

    MESSAGE_TYPES = frozenset({"MISSION_ACK"})

    def __init__(self, send: Any, *, mission_type: int = MISSION_TYPE_MISSION, **kw: Any) -> None:
        super().__init__(send, **kw)
        self.mission_type = mission_type

    def _message(self) -> Any:
        return MAV.MAVLink_mission_clear_all_message(self.target_system, self.target_component,
                                                     self.mission_type)

    def start(self, now: float) -> None:
        self._send(self._message())
        self._sent_fresh(now)
        self._arm(now, self.config.timeout_s)

    def handle(self, msg: Any, now: float) -> None:
        if not self._is_from_target(msg) or _mission_type_of(msg) != self.mission_type:
            return
        result = int(msg.type)
        if result == ACCEPTED:
            self._answered(now)
            self._finish(opaque_id_of(msg))
        elif result != INVALID_SEQUENCE:
            self._fail(MissionRejected(result, None))

    def _on_timeout(self, now: float) -> None:
        self._send(self._message())
        self._arm(now, self.config.timeout_s)

    def _give_up(self, now: float) -> None:
        self._fail(LinkTimeout(f"no MISSION_ACK for MISSION_CLEAR_ALL from system {self.target_system} on "
                               f"{self.link_name} after {self.config.retries} retries"))


# ---------------------------------------------------------------------------- set current
class SetCurrentMachine(Machine):
    """MAV_CMD_DO_SET_MISSION_CURRENT; on UNSUPPORTED the legacy MISSION_SET_CURRENT → MISSION_CURRENT."""

    MESSAGE_TYPES = frozenset({"COMMAND_ACK", "MISSION_CURRENT"})

    def __init__(self, send: Any, seq: int, *, reset_jumps: bool = False, **kw: Any) -> None:
        super().__init__(send, **kw)
        if seq < 0:
            raise MissionError(f"mission seq must be >= 0, got {seq}")
        self.seq = seq
        self.state = "idle"
        self.used_legacy = False
        self._kw = kw
        self._command = CommandMachine(send, MAV.MAV_CMD_DO_SET_MISSION_CURRENT,
                                       (float(seq), 1.0 if reset_jumps else 0.0), **kw)

    def _legacy_message(self) -> Any:
        return MAV.MAVLink_mission_set_current_message(self.target_system, self.target_component, self.seq)

    def start(self, now: float) -> None:
        self.state = "command"
        self._command.start(now)
        self.deadline = self._command.deadline

    def handle(self, msg: Any, now: float) -> None:
        mtype = msg.get_type()
        if self.state == "command" and mtype == "COMMAND_ACK":
            self._command.handle(msg, now)
            self.deadline = self._command.deadline
            if self._command.done:
                self._after_command(now)
        elif (self.state == "legacy" and mtype == "MISSION_CURRENT"
              and msg.get_srcSystem() == self.target_system and msg.seq == self.seq):
            self._finish(self.seq)

    def _after_command(self, now: float) -> None:
        if self._command.error is not None:
            self._fail(self._command.error)
            return
        result = self._command.result()
        if result == MAV.MAV_RESULT_ACCEPTED:
            self._finish(self.seq)
        elif result == MAV.MAV_RESULT_UNSUPPORTED:
            self.state, self.used_legacy = "legacy", True
            self._send(self._legacy_message())
            self._sent_fresh(now)
            self._arm(now, self.config.timeout_s)
        else:
            self._fail(CommandRejected(MAV.MAV_CMD_DO_SET_MISSION_CURRENT, result,
                                       f"vehicle refused to set the current mission item to {self.seq}: "
                                       f"MAV_RESULT {result}"))

    def poll(self, now: float) -> None:
        if self.state == "command":
            self._command.poll(now)
            self.deadline = self._command.deadline
            if self._command.done:
                self._after_command(now)
        else:
            super().poll(now)

    def _on_timeout(self, now: float) -> None:
        self._send(self._legacy_message())
        self._arm(now, self.config.timeout_s)

    def _give_up(self, now: float) -> None:
        self._fail(LinkTimeout(f"MISSION_SET_CURRENT({self.seq}): no MISSION_CURRENT with that seq from "
                               f"system {self.target_system} on {self.link_name}"))


def mission_type_from_name(name: str | int) -> int:
    """``"mission"`` / ``"fence"`` / ``"rally"`` (or 0/1/2) → MAV_MISSION_TYPE."""
    if isinstance(name, int):
        if name in MISSION_TYPE_NAMES:
            return name
    elif name.lower() in MISSION_TYPES:
        return MISSION_TYPES[name.lower()]
    raise ConfigError(f"unknown mission type {name!r}", field="--mission-type",
                      expected="mission, fence or rally")


# ---------------------------------------------------------------------------- client over a connection
class MissionClient:
    """Mission upload / download / clear / set current over one link, with whole-transfer retries.

    Wire level: lists of :class:`MissionItem`. The round-trip estimate is shared by all transfers on the
    link, so a transfer's retransmit timeout starts from what the previous ones measured. Build it on a
    :class:`MavConnection` (``MissionClient(conn)``) or, for tests, on any ``send`` / ``run`` pair
    (``MissionClient.on(send, run, target_system=..., ...)``).
    """

    def __init__(self, conn: Any = None, config: TransferConfig | None = None, *,
                 clock: Callable[[], float] = time.monotonic, sleep: Callable[[float], None] = time.sleep
                 ) -> None:
        self.conn = conn
        self.config = config or TransferConfig()
        self.rtt = RttEstimator()
        self.clock = clock
        self.sleep = sleep
        self._send: Callable[[Any], None] | None = conn.send if conn is not None else None
        self._runner: Callable[[Machine], Any] | None = (
            (lambda m: drive(conn, m, clock=clock)) if conn is not None else None)
        self._ids: dict[str, Any] = {}

    @classmethod
    def on(cls, send: Callable[[Any], None], run: Callable[[Machine], Any], *, target_system: int,
           target_component: int, own_system: int = 255, own_component: int = 190,
           config: TransferConfig | None = None, clock: Callable[[], float] = time.monotonic,
           sleep: Callable[[float], None] = time.sleep, link_name: str = "the link") -> MissionClient:
        client = cls(None, config, clock=clock, sleep=sleep)
        client._send, client._runner = send, run
        client._ids = {"target_system": target_system, "target_component": target_component,
                       "own_system": own_system, "own_component": own_component, "link_name": link_name}
        return client

    def _kw(self) -> dict[str, Any]:
        conn = self.conn
        ids = self._ids or {"target_system": conn.target_system, "target_component": conn.target_component,
                            "own_system": conn.source_system, "own_component": conn.source_component,
                            "link_name": conn.url}
        return {**ids, "config": self.config, "rtt": self.rtt}

    def _run(self, machine: Machine) -> Any:
        assert self._runner is not None
        return self._runner(machine)

    def _cancel(self, mission_type: int) -> None:
        kw = self._kw()
        assert self._send is not None
        self._send(MAV.MAVLink_mission_ack_message(kw["target_system"], kw["target_component"],
                                                   OPERATION_CANCELLED, mission_type))

    def upload_items(self, items: Sequence[MissionItem], *, mission_type: int = MISSION_TYPE_MISSION,
                     progress: ProgressCallback | None = None, wait_ready_s: float = 0.0,
                     attempts: int = 3) -> UploadResult:
        """Upload ``items``; returns when the vehicle ACKs ACCEPTED, raises otherwise.

        A transfer lost to the link (LinkTimeout before the last item, or the vehicle's
        OPERATION_CANCELLED after its own timeout) is cancelled and started again; it gives up after
        ``attempts`` consecutive rounds that got no further than the best one before. The vehicle keeps
        its previous plan until an upload completes. ``wait_ready_s``: how long to keep retrying while
        the vehicle says it is not ready (no home yet).
        """
        assert self._send is not None
        ready_deadline = self.clock() + wait_ready_s
        best, idle_rounds = -2, 0
        while True:
            machine = UploadMachine(self._send, items, mission_type=mission_type, progress=progress,
                                    **self._kw())
            try:
                return self._run(machine)
            except VehicleNotReady:
                if self.clock() >= ready_deadline:
                    raise
                log.info("vehicle not ready for a mission yet; asking again")
                self.sleep(min(1.0, max(0.0, ready_deadline - self.clock())))
                continue
            except LinkTimeout as exc:
                if getattr(exc, "ack_missing", False):
                    raise
                error: Exception = exc
                self._cancel(mission_type)
            except MissionRejected as exc:
                # the vehicle's own timeout, or a stall after INVALID_SEQUENCE: both are the link's doing
                if exc.result != OPERATION_CANCELLED and not getattr(exc, "stalled", False):
                    raise
                error = exc
            idle_rounds = 0 if machine.max_requested > best else idle_rounds + 1
            best = max(best, machine.max_requested)
            if idle_rounds >= attempts:
                raise error
            log.warning("upload interrupted at item %d of %d (%s); starting again", machine.max_requested,
                        len(items), error)

    def download_items(self, mission_type: int = MISSION_TYPE_MISSION, *,
                       progress: ProgressCallback | None = None, attempts: int = 3) -> DownloadResult:
        """All items of ``mission_type`` as the vehicle holds them (ArduPilot: seq 0 is its home).

        When a download times out it is started again and continues where it stopped if the vehicle
        still reports the same plan (count and opaque id); it gives up after ``attempts`` consecutive
        rounds that brought no new item.
        """
        assert self._send is not None
        resume: DownloadResult | None = None
        idle_rounds = 0
        while True:
            try:
                return self._run(DownloadMachine(self._send, mission_type=mission_type, progress=progress,
                                                 resume=resume, **self._kw()))
            except LinkTimeout as exc:
                partial = getattr(exc, "partial", None)
                gained = partial is not None and (resume is None or len(partial.items) > len(resume.items))
                idle_rounds = 0 if gained else idle_rounds + 1
                if idle_rounds >= attempts:
                    raise
                resume = partial if partial is not None else resume
                log.warning("download interrupted (%s); asking again", exc)
                self._cancel(mission_type)

    def plan_id(self, mission_type: int = MISSION_TYPE_MISSION) -> tuple[int, int]:
        """(count, opaque_id) the vehicle reports for its current plan, without downloading it."""
        assert self._send is not None
        result = self._run(DownloadMachine(self._send, mission_type=mission_type, count_only=True,
                                           **self._kw()))
        return result.count, result.opaque_id

    def clear(self, mission_type: int = MISSION_TYPE_MISSION) -> None:
        """MISSION_CLEAR_ALL for ``mission_type`` (255: all types)."""
        assert self._send is not None
        self._run(ClearMachine(self._send, mission_type=mission_type, **self._kw()))

    def set_current(self, seq: int, *, reset_jumps: bool = False) -> bool:
        """Make ``seq`` the current mission item; True when the legacy MISSION_SET_CURRENT was needed."""
        assert self._send is not None
        machine = SetCurrentMachine(self._send, seq, reset_jumps=reset_jumps, **self._kw())
        self._run(machine)
        return machine.used_legacy


# ---------------------------------------------------------------------------- whole plans, verified
PlanProgress = Callable[[str, int, int], None]
"""``progress(phase, done, total)``, phase e.g. ``"upload mission"``, ``"verify fence"``."""


@dataclass(frozen=True)
class PlanUploadReport:
    """What ``upload_mission`` did. ``verified``: read back and found equal (or the upload was skipped
    because the vehicle's plan id showed it already holds this plan)."""

    counts: dict[int, int]          # mission_type -> items uploaded
    opaque_ids: dict[int, int]      # mission_type -> the vehicle's plan id (0: not reported)
    verified: bool
    skipped: tuple[int, ...]        # mission types not uploaded: the vehicle already held them
    rounds: int                     # upload rounds (1 unless a read-back differed)
    elapsed_s: float
    flavour: str


def _phase(progress: PlanProgress | None, phase: str) -> ProgressCallback | None:
    if progress is None:
        return None
    return lambda done, total: progress(phase, done, total)


def _fingerprint(items: Sequence[MissionItem]) -> str:
    import hashlib

    return hashlib.sha256(repr(tuple(items)).encode()).hexdigest()


def _mission_api() -> Any:
    import uavnav.mission as mission_api  # imported late: uavnav.mission is optional for wire-level use

    return mission_api


def plan_flavour(identity_flavour: str) -> str:
    """The mission-file flavour for a vehicle: ArduPilot keeps home at seq 0, everything else (PX4,
    generic MAVLink) does not."""
    return "ardupilot" if identity_flavour == "ardupilot" else "px4"


class PlanTransfer:
    """Whole :class:`~uavnav.mission.Mission` plans over a :class:`MissionClient`: upload every item list
    the plan has, verify by read-back (``compare_missions``, with the flavour's known normalisations),
    download into a Mission. Never reports success for a plan the vehicle does not hold."""

    def __init__(self, client: MissionClient, flavour: str, *, home: Callable[[], Any] | None = None) -> None:
        self.client = client
        self.flavour = plan_flavour(flavour)
        self._home = home or (lambda: None)
        self._held: dict[int, tuple[str, int]] = {}  # mission_type -> (fingerprint, opaque_id) we uploaded

    def _for_vehicle(self, mission: Any) -> Any:
        api = _mission_api()
        if str(mission.flavour) == self.flavour:
            return mission
        log.info("converting a %s plan to %s numbering", mission.flavour, self.flavour)
        return api.convert_flavour(mission, self.flavour, default_home=self._home())

    def upload_mission(self, mission: Any, *, verify: bool = True, progress: PlanProgress | None = None,
                       wait_ready_s: float = 0.0, skip_unchanged: bool = False,
                       mission_types: Sequence[int] | None = None, rounds: int = 2) -> PlanUploadReport:
        """Upload ``mission`` (its mission items, and its fence / rally items if it has any).

        With ``verify`` each list is read back and compared; a difference triggers one more upload
        round, then :class:`MissionVerifyError`. ``skip_unchanged`` skips a list whose plan id
        (``opaque_id``) on the vehicle is the one it reported when we uploaded these same items.
        """
        t0 = time.monotonic()
        mission = self._for_vehicle(mission)
        api = _mission_api()
        if mission_types is None:
            mission_types = [MISSION_TYPE_MISSION] + [t for t in (MISSION_TYPE_FENCE, MISSION_TYPE_RALLY)
                                                      if mission.items_of(t)]
        counts, ids, skipped = {}, {}, []
        round_no = 0
        for mtype in mission_types:
            items = list(mission.items_of(mtype))
            name = MISSION_TYPE_NAMES[mtype]
            fp = _fingerprint(items)
            counts[mtype] = len(items)
            if skip_unchanged and self._held.get(mtype, ("", 0))[0] == fp:
                _, opaque = self.client.plan_id(mtype)
                if opaque and opaque == self._held[mtype][1]:
                    log.info("vehicle already holds this %s (plan id %#x): not uploading", name, opaque)
                    skipped.append(mtype)
                    ids[mtype] = opaque
                    continue
            for round_no in range(1, rounds + 1):
                ack_missing = False
                try:
                    result = self.client.upload_items(items, mission_type=mtype,
                                                      progress=_phase(progress, f"upload {name}"),
                                                      wait_ready_s=wait_ready_s)
                    ids[mtype] = result.opaque_id
                except LinkTimeout as exc:
                    if not (verify and getattr(exc, "ack_missing", False)):
                        raise
                    log.warning("%s; checking by read-back", exc)
                    ack_missing = True
                if not verify:
                    break
                try:
                    got = self.client.download_items(mtype, progress=_phase(progress, f"verify {name}"))
                except MissionRejected as exc:
                    if not ack_missing:
                        raise
                    # the vehicle is still in our upload (its ACK was not lost, it never finished):
                    # it refuses a download meanwhile; upload again
                    diffs = [f"read-back refused ({exc})"]
                else:
                    diffs = api.compare_missions(items, list(got.items), self.flavour, mission_type=mtype)
                if not diffs:
                    ids.setdefault(mtype, got.opaque_id)
                    break
                shown = "; ".join(str(d) for d in diffs[:3]) + (" …" if len(diffs) > 3 else "")
                if round_no == rounds:
                    what = "after a lost final ACK " if ack_missing else ""
                    raise MissionVerifyError(
                        f"the {name} read back {what}from system {self.client._kw()['target_system']} "
                        f"differs from the one sent ({len(diffs)} differences: {shown})", diffs)
                log.warning("%s read-back differs (%s); uploading again", name, shown)
            self._held[mtype] = (fp, ids.get(mtype, 0))
        return PlanUploadReport(counts, ids, verify, tuple(skipped), max(round_no, 1),
                                time.monotonic() - t0, self.flavour)

    def download_mission(self, *, mission_types: Sequence[int] = (MISSION_TYPE_MISSION,),
                         progress: PlanProgress | None = None, tolerate_unsupported: bool = True) -> Any:
        """The vehicle's plan as a Mission (ArduPilot: seq 0 is its home, reported as ``home``)."""
        api = _mission_api()
        lists: dict[int, tuple[MissionItem, ...]] = {}
        for mtype in mission_types:
            name = MISSION_TYPE_NAMES[mtype]
            try:
                got = self.client.download_items(mtype, progress=_phase(progress, f"download {name}"))
            except MissionRejected as exc:
                if (tolerate_unsupported and mtype != MISSION_TYPE_MISSION
                        and exc.result == MAV.MAV_MISSION_UNSUPPORTED):
                    log.warning("vehicle does not support %s plans", name)
                    lists[mtype] = ()
                    continue
                raise
            lists[mtype] = tuple(MissionItem(**{**it.__dict__, "current": 0}) for it in got.items)
        items = lists.get(MISSION_TYPE_MISSION, ())
        home = None
        if self.flavour == "ardupilot" and items:
            h = items[0]
            home = api.HomePosition(h.lat_deg, h.lon_deg, h.z)
        return api.Mission(items=items, flavour=self.flavour, home=home,
                           fence_items=lists.get(MISSION_TYPE_FENCE, ()),
                           rally_items=lists.get(MISSION_TYPE_RALLY, ()))
