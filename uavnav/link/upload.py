"""Mission upload (GCS side), as a state machine: MISSION_COUNT(n) → vehicle MISSION_REQUEST_INT(seq)
(ArduPilot: legacy MISSION_REQUEST) → MISSION_ITEM_INT(seq) … → vehicle MISSION_ACK.

The vehicle drives: we answer whatever seq it asks for (duplicates and out-of-order requests included),
send a few items ahead of its requests (never the last one: it goes out only when requested), resend
when it goes quiet, and accept ACCEPTED only once the vehicle has asked for every item. An earlier
ACCEPTED is a stale copy if the vehicle goes on requesting, and otherwise a failure (it may hold a
partial plan), never a success, whatever we had sent. Every item is checked against its wire types
before the first byte goes out, and a request for an item that does not exist is named as the cause.
Timeouts and retries are the spec's (https://mavlink.io/en/services/mission.html), adaptive to the
measured round trip (machine.py). Any non-zero MISSION_ACK ends the upload with
:class:`MissionRejected`, except INVALID_SEQUENCE, which ArduPilot sends mid-stream when it sees an item
it did not ask for and then carries on; it only becomes the error if the transfer then stalls.
"""

from __future__ import annotations

import logging
import re
from collections.abc import Sequence
from dataclasses import dataclass, replace
from typing import Any

from uavnav.errors import LinkTimeout, MissionError, MissionRejected, VehicleNotReady, mission_result_name
from uavnav.link.connection import MAV
from uavnav.link.framing import mission_request_fields
from uavnav.link.machine import ITEM_PATIENCE_S, Machine
from uavnav.link.wire import (
    ACCEPTED,
    INVALID_SEQUENCE,
    NO_SPACE,
    ProgressCallback,
    mission_type_of,
    opaque_id_of,
    type_name,
    wire_misfit,
)
from uavnav.mission.items import MISSION_TYPE_MISSION, MissionItem, to_message

log = logging.getLogger(__name__)

UPLOAD_ITEM_PATIENCE_S = ITEM_PATIENCE_S
LOSSY_PIPELINE = 2  # items sent ahead once something was lost (see UploadMachine._send_ahead)


@dataclass(frozen=True)
class UploadResult:
    count: int
    mission_type: int
    opaque_id: int            # the vehicle's id for the plan it now holds (0: it does not say)
    legacy_requests: int      # how many requests came as the deprecated MISSION_REQUEST
    resends: int              # messages we sent again after a timeout



class UploadMachine(Machine):
    """Upload ``items`` (seq 0..n-1) of one mission type."""

    MESSAGE_TYPES = frozenset({"MISSION_REQUEST_INT", "MISSION_REQUEST", "MISSION_ACK", "STATUSTEXT"})

    def __init__(self, send: Any, items: Sequence[MissionItem], *, mission_type: int = MISSION_TYPE_MISSION,
                 progress: ProgressCallback | None = None, bursts: bool = False, checked: bool = False,
                 pipeline: int | None = None, **kw: Any) -> None:
        super().__init__(send, **kw)
        # ``bursts``: the vehicle takes any item whose seq is the one it expects, requested or not, and
        # drops the others (ArduPilot, MissionItemProtocol::handle_mission_item; see _send_burst)
        self.bursts = bursts
        self.bursts_sent = 0
        self.pipeline = self.config.pipeline if pipeline is None else pipeline
        self.clean = True  # nothing lost, resent or refused yet: the deep pipeline (see _send_ahead)
        if len(items) > 0xFFFF:
            raise MissionError(f"{len(items)} {type_name(mission_type)} items: MISSION_COUNT's count "
                               "is a uint16, at most 65535 items")
        if mission_type not in (MISSION_TYPE_MISSION, MAV.MAV_MISSION_TYPE_FENCE, MAV.MAV_MISSION_TYPE_RALLY):
            raise MissionError(f"mission_type {mission_type}: expected 0 mission, 1 fence or 2 rally")
        for i, item in enumerate(items):
            if item.seq != i:
                raise MissionError(f"item {i} has seq {item.seq}; items must be numbered 0..n-1 in order")
        self.items = [item if item.mission_type == mission_type else replace(item, mission_type=mission_type)
                      for item in items]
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
        self._progress_at = 0.0  # when the vehicle last asked for a new seq (or we sent MISSION_COUNT)
        # Every item checked against its wire types before the first byte goes out: a value that cannot
        # be packed fails here, naming the item and field, not later in the receive thread. ``checked``:
        # the caller has run uavnav.mission.validate.check_wire_types on them, so each message is built
        # when first sent, on the receive thread while the vehicle works (700 items: ~10 ms saved
        # before MISSION_COUNT), not all of them up front.
        self._messages: list[Any] = [None] * len(self.items)
        if not checked:
            for seq in range(len(self.items)):
                why = wire_misfit(self._message(seq))
                if why is not None:
                    item = self.items[seq]
                    raise MissionError(f"{type_name(mission_type)} item {item.seq} (command {item.command}): "
                                       f"{why}; nothing was sent")
        self.resends = 0
        self.invalid_sequence_seen = False
        self.not_ready_text: str | None = None
        self.count_errors = 0             # MAV_MISSION_ERROR answers to our MISSION_COUNT (PX4: busy)
        self.last_text: str | None = None  # the vehicle's latest STATUSTEXT, to name a refusal's reason
        # the vehicle's requests that fit no item of this upload (seq beyond the count, another mission
        # type), since its last valid one: the cause to name if the upload then stalls
        self.odd_request: str | None = None
        self.odd_requests = 0
        # an ACCEPTED that came before the last item was requested: a stale copy of an earlier transfer's
        # ACK if the vehicle goes on requesting, otherwise a vehicle that stopped short (never a success)
        self.premature_ack_at: int | None = None
        # seqs whose request we did not answer because the item sent ahead was crossing it; once one of
        # those is found lost (the timer fires on it, or ArduPilot says INVALID_SEQUENCE: it dropped an
        # item that came out of order) the link reorders or drops, and every request is answered
        self._suppressed: set[int] = set()
        self.answer_all = False

    def _message(self, seq: int) -> Any:
        """Item ``seq``'s MISSION_ITEM_INT, built once: a resend or an answer costs only the framing."""
        msg = self._messages[seq]
        if msg is None:
            msg = self._messages[seq] = to_message(self.items[seq], self.target_system, self.target_component)
        return msg

    @property
    def count(self) -> int:
        return len(self.items)

    def _count_message(self) -> Any:
        return MAV.MAVLink_mission_count_message(self.target_system, self.target_component, self.count,
                                                 self.mission_type)

    def start(self, now: float) -> None:
        self.state = "count_sent"
        self._send(self._count_message())
        self._progress_at = now
        self._sent_fresh(now)
        self._arm(now, self.config.timeout_s)
        if self.progress:
            self.progress(0, self.count)

    def handle(self, msg: Any, now: float) -> None:
        mtype = msg.get_type()
        if mtype == "STATUSTEXT":
            text = str(msg.text).strip("\0 \t")
            if msg.get_srcSystem() == self.target_system:
                self.last_text = text
            if msg.get_srcSystem() == self.target_system and re.search(r"only \d+ items", text.lower()):
                self.not_ready_text = text
                if self.state == "no_space":
                    self._maybe_fail_no_space(final=False)
            return
        if mtype in ("MISSION_REQUEST_INT", "MISSION_REQUEST"):
            self.request(msg.get_srcSystem(), msg.get_srcComponent(), msg.seq,
                         getattr(msg, "target_system", 0), getattr(msg, "target_component", 0),
                         mission_type_of(msg), now, legacy=mtype == "MISSION_REQUEST")
        elif (mtype == "MISSION_ACK" and self._is_from_target(msg)
              and mission_type_of(msg) == self.mission_type):
            self._on_ack(msg, now)

    def raw_handlers(self) -> dict[str, Any]:
        return {"MISSION_REQUEST_INT": self._raw_request, "MISSION_REQUEST": self._raw_legacy_request}

    def _raw_request(self, frame: bytes, now: float, *, legacy: bool = False) -> bool:
        fields = mission_request_fields(frame)
        if fields is None:
            return False
        self.request(*fields, now, legacy=legacy)
        return True

    def _raw_legacy_request(self, frame: bytes, now: float) -> bool:
        return self._raw_request(frame, now, legacy=True)

    def request(self, src_system: int, src_component: int, seq: int, target_system: int,
                target_component: int, mission_type: int, now: float, *, legacy: bool = False) -> None:
        """A MISSION_REQUEST_INT (``legacy``: MISSION_REQUEST, ArduPilot's) by its fields: ``handle``'s, or
        those of a raw frame (an upload's hot path, see MavConnection.subscribe)."""
        if not self._is_from(src_system, src_component, target_system, target_component):
            return
        if mission_type != self.mission_type:
            if self.state != "idle":
                self._odd(f"requested {type_name(mission_type)} item {seq} during a "
                          f"{type_name(self.mission_type)} upload")
            return
        self._on_request(seq, legacy=legacy, now=now)

    def _odd(self, what: str) -> None:
        """A request no item answers: ignored (it may be a stale copy), remembered as the cause if the
        upload stalls, and the cause at once when the vehicle asks nothing else ``retries + 1`` times."""
        log.debug("vehicle %s", what)
        self.odd_request = what
        self.odd_requests += 1
        if self.odd_requests > self.config.retries:
            self._fail(MissionError(f"{type_name(self.mission_type)} upload to system {self.target_system} "
                                    f"on {self.link_name}: the vehicle {what} ({self.odd_requests} such "
                                    "requests and no valid one); it does not follow the mission protocol"))

    def _on_request(self, seq: int, *, legacy: bool, now: float) -> None:
        if self.state == "idle":
            return
        if seq >= self.count:
            self._odd(f"requested seq {seq} of a {self.count}-item upload (valid: 0..{self.count - 1})")
            return
        self.odd_request, self.odd_requests = None, 0
        if legacy:
            self.legacy_requests += 1
        self.invalid_sequence_seen = False  # the vehicle carried on after it: it was not terminal
        fresh = seq > self.max_requested
        if fresh:
            self._answered(now)  # the request for a new seq is the answer to our previous item/count
        else:
            self._retransmitted = True  # Karn: the next round trip is ambiguous
            self.clean = False  # the vehicle asked again (or a copy came): something was lost
        if self.bursts and self.answer_all:
            self._on_request_bursting(seq, fresh, now)
            return
        # A request for an item sent ahead within a timeout of its sending crossed it on the wire. On a
        # clean link's deep pipeline the item may also wait its turn at the vehicle: while the requests
        # keep coming, one within a timeout of the one before crossed it too. (Timed only from the
        # item's sending, a deep pipeline's later items looked lost and went twice: ArduPilot acks each
        # copy INVALID_SEQUENCE.) If it was lost after all, the timer resends it.
        sent_at = self._sent_at_seq.get(seq)
        timeout_s = self._timeout_s(self.config.item_timeout_s)
        crossing = (fresh and sent_at is not None and not self.answer_all
                    and (now - sent_at < timeout_s or (self.clean and now - self._progress_at < timeout_s)))
        if fresh:
            self._progress_at = now
        if not crossing:  # (a pipelined item already on its way crossed this request: do not repeat it)
            self._send_item(seq, now)
        else:
            self._suppressed.add(seq)
        self.state = "items"
        if fresh:
            self.max_requested = seq
            self._error_acks = 0
            self.premature_ack_at = None  # the vehicle went on: that ACCEPTED was a stale copy
            self._sent_fresh(now)
            if self.progress:
                self.progress(seq, self.count)
            self._send_ahead(seq, now)
        self._arm_after_item(now, seq)

    def _send_ahead(self, seq: int, now: float) -> None:
        """Keep items out ahead of the vehicle's request for ``seq``, before it asks: its request for
        each then crosses the item on the wire, and our latency per item is hidden (see
        TransferConfig.pipeline). Never the last item: it goes out only when requested, so an ACCEPTED
        can only be final once the vehicle has asked for every item (a vehicle that stops short is
        caught).

        While nothing has been lost, up to ``pipeline`` items, topped up in one datagram once half of
        them are taken: a write and a wake-up of the vehicle per half-window, not per item (700 items to
        MAVSDK's mission server in about half the time, docs/link.md). From the first loss on, at most
        LOSSY_PIPELINE, one at a time: a lost item makes every item behind it one the vehicle drops,
        and PX4 drops the whole upload after its protocol timeout without an item it expects (the
        real PX4 SITL at 30 % loss: 16 s median with the deep pipeline, 1.3 s without)."""
        if not self.clean:
            for ahead in range(seq + 1, min(seq + 1 + min(self.pipeline, LOSSY_PIPELINE), self.count - 1)):
                if ahead not in self._sent_at_seq:
                    self._send_item(ahead, now)
            return
        depth = self.pipeline
        end = min(seq + depth, self.count - 2)
        lo = max(seq + 1, self.max_sent + 1)   # (every item up to max_sent has gone out at least once)
        if lo > end or self.max_sent - seq >= (depth + 1) // 2:
            return
        self._send_many([self._message(s) for s in range(lo, end + 1)])
        for s in range(lo, end + 1):
            self._sent_at_seq[s] = now
        self.last_sent_seq = end
        self.max_sent = max(self.max_sent, end)

    # On a link that has lost or reordered something (``answer_all``), to a vehicle that takes any item
    # whose seq it expects and drops the others (ArduPilot acks each dropped one INVALID_SEQUENCE), every
    # request is answered with one datagram holding the requested item and the ``upload_window - 1``
    # after it. Items in one datagram cannot overtake each other, and whichever datagram arrives, the
    # vehicle takes everything in it from the seq it expects on: a lost or late datagram is covered by
    # the next one, which the requests its items draw keep coming (measured: 120 items at 30 % loss
    # each way, 10 % duplicates, 0-30 ms jitter, mock ArduPilot: median 11.5 s before, when each item
    # went alone and each one that arrived out of order was dropped and cost a retransmit timeout).
    # The cost is bandwidth (each item goes up to ``upload_window`` times) and the vehicle's
    # INVALID_SEQUENCE for the copies it already has, so a clean link keeps the plain pipeline.
    def _on_request_bursting(self, seq: int, fresh: bool, now: float) -> None:
        self.state = "items"
        if fresh:
            self.max_requested = seq
            self._error_acks = 0
            self.premature_ack_at = None
            self._sent_fresh(now)
            if self.progress:
                self.progress(seq, self.count)
            self._send_burst(seq, now)
        elif seq == self.max_requested:
            # the vehicle asking again (its own timer) or a duplicate: a copy of the item sent within a
            # round trip is still on its way. Not our backed-off timeout: the vehicle's asking again is
            # news that the item is lost, and ignoring it for longer let the real PX4 SITL (speed-up 10:
            # its 5 s protocol timeout is 0.5 s of wall time) drop the transfer ("Operation timeout")
            sent_at = self._sent_at_seq.get(seq)
            if sent_at is None or now - sent_at >= self._timeout_s(self.config.item_timeout_s, backoff=False):
                self._send_burst(seq, now)
        # (an older seq: a late or duplicated request; the vehicle has moved on)
        self._arm_after_item(now, seq)

    def _send_burst(self, lo: int, now: float) -> None:
        """Items ``lo`` .. ``lo + upload_window - 1`` in one datagram; the last item only if requested."""
        last = self.count - 1 if self.max_requested == self.count - 1 else self.count - 2
        hi = max(lo, min(lo + self.config.upload_window - 1, last))
        self._send_many([self._message(s) for s in range(lo, hi + 1)])
        self.bursts_sent += 1
        for s in range(lo, hi + 1):
            self._sent_at_seq[s] = now
        self.last_sent_seq = hi
        self.max_sent = max(self.max_sent, hi)

    def _send_item(self, seq: int, now: float | None = None) -> None:
        self._send(self._message(seq))
        self.last_sent_seq = seq
        self.max_sent = max(self.max_sent, seq)
        if now is not None:
            self._sent_at_seq[seq] = now

    def _all_sent(self) -> bool:
        return self.max_sent == self.count - 1  # (only once requested: see _on_request)

    def _premature_error(self) -> MissionError:
        k = self.premature_ack_at
        asked = f"items 0..{k}" if k is not None and k >= 0 else "no item"
        return MissionError(
            f"{type_name(self.mission_type)} upload to system {self.target_system} on {self.link_name}: "
            f"the vehicle acknowledged ACCEPTED after requesting only {asked} of {self.count}, then "
            f"stopped; it may hold a partial {type_name(self.mission_type)}: not reported as uploaded")

    def _on_ack(self, msg: Any, now: float) -> None:
        result = int(msg.type)
        if result == ACCEPTED:
            if self.count == 0 or self.max_requested == self.count - 1:
                self._answered(now)
                if self.progress:
                    self.progress(self.count, self.count)
                self._finish(UploadResult(self.count, self.mission_type, opaque_id_of(msg),
                                          self.legacy_requests, self.resends))
            elif self._error_acks:
                # after ERROR to our items: PX4, its transfer dropped, answers an item whose seq is its
                # stored plan's last with that plan's ACCEPTED again (an item sent ahead can be that
                # one). Not about this upload, which stands dropped: it starts again
                log.debug("ACCEPTED for the vehicle's old plan after ERROR; the upload was dropped")
            else:  # a stale copy of an earlier transfer's ACK, or a vehicle that stopped short: never
                # a success; if no further request comes within the final-ACK patience, a failure
                log.debug("ACCEPTED before all %d items were requested", self.count)
                self.premature_ack_at = self.max_requested
            return
        if result == INVALID_SEQUENCE and self.state == "items":
            self.clean = False
            # ArduPilot: an item it did not expect; the transfer goes on. If that item was our resend of
            # the highest seq it asked for, it already holds that one (its expected seq only grows, one
            # item at a time), so it expects the next: its request was lost. Answer the implied request
            # now instead of waiting for the vehicle's own timer (250 ms per lost request).
            # The hint is only as good as the guess (a late duplicate of an older item also draws this
            # ack), so the retransmit timer keeps resending the item actually requested, and the hint is
            # sent at most once per retransmit interval.
            self.invalid_sequence_seen = True
            self.answer_all = True
            if self.bursts:
                return  # the copies in our bursts it already had: expected, and the bursts cover it
            nxt = self.max_sent + 1
            interval = self._timeout_s(self.config.item_timeout_s)
            in_window = nxt <= self.max_requested + self.config.upload_window - 1
            if (0 < nxt < self.count - 1 and in_window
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
        if result == MAV.MAV_MISSION_ERROR and self.state == "count_sent":
            # PX4 answers MISSION_COUNT with ERROR ("WPM: IGN MISSION_COUNT: Busy") while an earlier
            # transfer is still open on its side, e.g. a download whose final ACK the link lost, until
            # its own timeout closes it (the real PX4 SITL: 2.4 s). The COUNT timer goes on resending
            # until the first-answer patience runs out; a refusal that stands then fails with this code.
            self.count_errors += 1
            return
        if (result == MAV.MAV_MISSION_ERROR and not self._all_sent()
                and self._error_acks < self.config.retries):
            # possibly a leftover of the previous transfer (PX4 acks ERROR to each item that arrives
            # after an upload ended); a real refusal repeats each time the vehicle sees our next message
            self._error_acks += 1
            self.clean = False
            if self.state == "count_sent":
                self._send(self._count_message())
            return
        if self._all_sent() and result == MAV.MAV_MISSION_ERROR:
            # Once every item is out, the vehicle may have finished (its ACK lost or overtaken) and now
            # answers a late or resent item it no longer expects: PX4 acks ERROR ("IGN MISSION_ITEM: No
            # transfer"). Whether it holds the plan only a read-back can tell; say so instead of
            # claiming either outcome.
            err = LinkTimeout(f"{type_name(self.mission_type)} upload to "
                              f"system {self.target_system} on {self.link_name}: the final MISSION_ACK was "
                              f"lost; the resent last item drew {mission_result_name(result)}")
            err.ack_missing = True  # type: ignore[attr-defined]
            self._fail(err)
            return
        if self.premature_ack_at is not None:
            self._fail(self._premature_error())
            return
        err = MissionRejected(result, seq)
        if result == MAV.MAV_MISSION_ERROR and self.state == "items":
            # ERROR to item after item, after the vehicle had asked for items: it has no transfer open
            # any more (PX4: "Operation timeout" after 5 s without an item, then "IGN MISSION_ITEM: No
            # transfer" to each one). Its old plan stands; the client starts the upload again.
            why = f" (the vehicle said {self.last_text!r})" if self.last_text else ""
            err = MissionRejected(result, seq, f"the vehicle dropped the {type_name(self.mission_type)} "
                                               f"upload and answers items with {mission_result_name(result)}"
                                               f"{why}")
            err.dropped = True  # type: ignore[attr-defined]
        self._fail(err)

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
                f"vehicle has no room for {self.count} {type_name(self.mission_type)} "
                f"items: {mission_result_name(NO_SPACE)}{why}")))

    def poll(self, now: float) -> None:
        if self.state == "no_space" and self.deadline is not None and now >= self.deadline:
            self._maybe_fail_no_space(final=True)
            return
        super().poll(now)

    def _on_timeout(self, now: float) -> None:
        self.resends += 1
        self.clean = False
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
        if lo in self._suppressed:
            self.answer_all = True
        hi = min(self.max_sent + 1, lo + self.config.upload_window - 1, max(lo, self.count - 2))
        # in one datagram, in order: sent one by one on a reordering link they overtook each other and
        # the vehicle dropped all but the one it expected
        self._send_many([self._message(s) for s in range(lo, max(lo, hi) + 1)])
        for seq in range(lo, max(lo, hi) + 1):
            self._sent_at_seq[seq] = now
        self.last_sent_seq = max(lo, hi)
        self.max_sent = max(self.max_sent, hi)
        self.implied_requests += max(0, hi - lo)
        seq = lo
        self._arm_after_item(now, seq)

    def _arm_after_item(self, now: float, seq: int) -> None:
        if self._all_sent():  # (the last item may have gone out ahead of its request)
            # Waiting for the final ACK. A vehicle that finished ignores (ArduPilot) or refuses (PX4) our
            # resends, so a lost ACK never comes back: after ten retransmit timeouts (at most the spec's
            # 1.5 s) stop and let a read-back decide (LinkTimeout with ack_missing) instead of waiting
            # out every retry.
            self._arm(now, self.config.timeout_s, patience_s=self._ack_patience_s())
        else:
            # The vehicle drives an upload and re-requests on its own timer (ArduPilot 1 s), so wait at
            # least a few of those before calling the link dead; it cancels by itself much later (5-8 s).
            self._arm(now, self.config.item_timeout_s,
                      patience_s=max((self.config.retries + 1) * self.config.item_timeout_s,
                                     UPLOAD_ITEM_PATIENCE_S))

    def _ack_patience_s(self) -> float:
        return min(self.config.timeout_s, max(0.25, 10 * self._timeout_s(self.config.item_timeout_s)))

    def _give_up(self, now: float) -> None:
        if self.premature_ack_at is not None:
            self._fail(self._premature_error())
            return
        if self.invalid_sequence_seen and not self._all_sent():
            # INVALID_SEQUENCE was the last word before the end: it was terminal after all
            err = MissionRejected(INVALID_SEQUENCE, self.max_requested)
            err.stalled = True  # type: ignore[attr-defined]
            self._fail(err)
            return
        if self.odd_request is not None:
            what = f"the vehicle {self.odd_request} and nothing else"
        elif self.state == "count_sent" and self.count_errors:
            why = f" ({self.last_text!r})" if self.last_text else ""
            self._fail(MissionRejected(MAV.MAV_MISSION_ERROR, None, (
                f"{type_name(self.mission_type)} upload to system {self.target_system} on "
                f"{self.link_name}: the vehicle answered MISSION_COUNT({self.count}) with "
                f"{mission_result_name(MAV.MAV_MISSION_ERROR)} {self.count_errors} times{why} and never "
                "asked for an item")))
            return
        elif self.state == "count_sent":
            what = f"no MISSION_REQUEST after MISSION_COUNT({self.count})"
        elif self._all_sent():
            what = f"no MISSION_ACK after the last item (seq {self.count - 1})"
        else:
            what = f"no MISSION_REQUEST after item {self.last_sent_seq} of {self.count}"
        err = LinkTimeout(f"{type_name(self.mission_type)} upload to system "
                          f"{self.target_system} on {self.link_name}: {what}, {self.config.retries} retries")
        err.ack_missing = self._all_sent()  # type: ignore[attr-defined]
        self._fail(err)
