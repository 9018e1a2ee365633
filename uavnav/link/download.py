"""Mission download (GCS side), as a state machine: MISSION_REQUEST_LIST → vehicle MISSION_COUNT(n) →
MISSION_REQUEST_INT(seq) for each seq in order → vehicle MISSION_ITEM_INT → our final MISSION_ACK(ACCEPTED).

Timeouts and retries are the spec's (https://mavlink.io/en/services/mission.html), adaptive to the
measured round trip (machine.py). A busy vehicle (DENIED) is asked again with a growing delay; an
interrupted download can resume from its partial result if the vehicle still reports the same plan.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass
from typing import Any

from uavnav.errors import LinkTimeout, MissionRejected
from uavnav.link.connection import MAV
from uavnav.link.machine import ITEM_PATIENCE_S, Machine
from uavnav.link.wire import (
    ACCEPTED,
    INVALID_SEQUENCE,
    OPERATION_CANCELLED,
    ProgressCallback,
    mission_type_of,
    opaque_id_of,
    type_name,
)
from uavnav.mission.items import GLOBAL_FRAMES, MISSION_TYPE_MISSION, MissionItem, from_message

log = logging.getLogger(__name__)

#: copies of each request once a strict download has lost something (see DownloadMachine._send_requests)
LOSSY_COPIES = 3


@dataclass(frozen=True)
class DownloadResult:
    items: tuple[MissionItem, ...]
    mission_type: int
    opaque_id: int
    resends: int
    count: int                # what MISSION_COUNT said (== len(items) unless count_only)



class DownloadMachine(Machine):
    """Download all items of one mission type. ``count_only`` stops after MISSION_COUNT (plan id check)."""

    MESSAGE_TYPES = frozenset({"MISSION_COUNT", "MISSION_ITEM_INT", "MISSION_ITEM", "MISSION_ACK",
                               "MISSION_REQUEST", "MISSION_REQUEST_INT", "STATUSTEXT"})

    #: PX4's words when it aborts a download (handle_mission_request_both): a request that was neither
    #: the next seq nor the last one again, e.g. a late duplicate of an old request on a bad link
    PX4_ABORT_TEXT = "req. wp was unexpected"
    #: and when it drops one it has had no request for in MAVLINK_MISSION_PROTOCOL_TIMEOUT_DEFAULT (5 s
    #: of its clock: 0.5 s of wall time on a SITL at speed-up 10); either way it then ignores requests
    PX4_TIMEOUT_TEXT = "operation timeout"

    def __init__(self, send: Any, *, mission_type: int = MISSION_TYPE_MISSION,
                 progress: ProgressCallback | None = None, count_only: bool = False,
                 resume: DownloadResult | None = None, windowed: bool = True, pace_s: float = 0.0,
                 window: int | None = None, copies: int = 1, expect_count: int | None = None,
                 **kw: Any) -> None:
        super().__init__(send, **kw)
        self.mission_type = mission_type
        # a read-back: a MISSION_COUNT other than this already fails the verify; the items are not fetched
        self.expect_count = expect_count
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
        # strict vehicle: a MISSION_ACK(ERROR) came after this round's first answer. PX4 sends it when it
        # aborts (its STATUSTEXT may be lost), and then ignores every request, so if the re-ask it drew
        # goes unanswered too the round is over at once instead of after the whole patience
        self._abort_suspected = False
        self._answers_this_round = 0
        self.resends = 0
        self.invalid_sequence_seen = False
        # ``windowed``: the vehicle answers each request on its own (see _request_window)
        self._window = self.config.download_window if windowed else 1
        if window is not None:
            self._window = max(1, min(window, self.config.download_window))
        # requests go out in batches of at least this many (one datagram: see _request_window)
        self._refill = max(1, self._window // 2)
        # ``strict``: the vehicle takes only the next seq or the last one again (PX4); a window is then
        # kept only while nothing is lost (see _ask_first_missing)
        self.strict = not windowed
        self.window_closed = False
        # a gap between an answer and the next request (0: none), after the vehicle aborted downloads on
        # requests that arrived out of order: a late copy of a request then lands before the next one
        self.pace_s = pace_s
        self._paced_until: float | None = None
        # ``copies``: each request of a strict, one-at-a-time download goes out this many times, in
        # separate datagrams (see _send_requests); raised to LOSSY_COPIES at the first timeout
        self.copies = max(1, copies)
        self._copied: set[int] = set()         # seqs asked in several copies (their extra answers are ours)
        self._last_fresh_at: float | None = None  # when the request for the newest seq went out
        self._asked = -1                       # highest seq requested so far
        self._asked_at: dict[int, float] = {}  # when each seq was first requested
        self._reasked: set[int] = set()        # seqs requested again (Karn: no RTT sample)
        self._ahead: dict[int, MissionItem] = {}  # answers that overtook a lost one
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
        if mtype == "STATUSTEXT":
            if self.state == "items" and msg.get_srcSystem() == self.target_system:
                text = str(msg.text).lower()
                if self.PX4_ABORT_TEXT in text:
                    self._aborted()  # waiting out the retries would get no answer: start again now
                elif self.PX4_TIMEOUT_TEXT in text and self.strict:
                    self._aborted(why="the vehicle dropped it (\"Operation timeout\": no request reached "
                                      "it for its protocol timeout)", timed_out=True)
            return
        if mtype in ("MISSION_REQUEST", "MISSION_REQUEST_INT"):
            self._on_stray_request(msg)
            return
        if not self._is_from_target(msg) or mission_type_of(msg) != self.mission_type:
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
            if self.count_only or (self.expect_count is not None and self.count != self.expect_count):
                # tell the vehicle we are done so it does not wait for requests (spec: cancel)
                self._send(self._ack_message(OPERATION_CANCELLED))
                self._finish(self._result_value())
            elif self.count == 0:
                self._send(self._ack_message(ACCEPTED))
                self._finish(self._result_value())
            else:
                self.state = "items"
                self._request_window(now)
        elif mtype in ("MISSION_ITEM_INT", "MISSION_ITEM"):
            seq = msg.seq
            if self.state != "items" or not len(self.items) <= seq < len(self.items) + self._window:
                if self.state == "items" and seq < len(self.items):
                    if seq in self._copied:
                        pass  # the answer to another copy of our request
                    elif seq in self._reasked:
                        self._duplicate_answer(seq)  # a second copy: was our resend of its request needless?
                    else:
                        self.rtt.link_duplicates += 1  # asked once, answered twice: the link duplicates
                return  # duplicate or stale: we ask for each seq until we have it
            if mtype == "MISSION_ITEM" and msg.frame in GLOBAL_FRAMES:
                log.warning("vehicle answered MISSION_REQUEST_INT with float MISSION_ITEM (seq %d): "
                            "positions lose precision", seq)
            if seq > len(self.items):  # an earlier answer was lost: keep this one until the gap fills
                self._ahead.setdefault(seq, from_message(msg))
                return
            self._busy_done()
            self._answered(now, key=seq)
            self._error_acks = 0
            self._abort_suspected = False
            self._answers_this_round += 1
            self.items.append(from_message(msg))
            while len(self.items) in self._ahead:
                self.items.append(self._ahead.pop(len(self.items)))
            if self.progress:
                self.progress(len(self.items), self.count)
            if len(self.items) == self.count:
                self._send(self._ack_message(ACCEPTED))
                self._finish(self._result_value())
            elif self._window == 1 and (gap := self._gap_s(now)) > 0:
                self._paced_until = self.deadline = now + gap
            else:
                self._request_window(now)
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
            if (result == MAV.MAV_MISSION_ERROR and self.strict and self.state == "items"
                    and self._answers_this_round > 0):
                self._abort_suspected = True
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

    # Requests go out up to ``window`` ahead of the first missing item, in order, in batches: once half
    # the window has been answered, the next half is asked in one write (one datagram). On loopback a
    # datagram's cost is the vehicle's wake-up, not its bytes, so the vehicle then answers a whole batch
    # per wake-up, and our receive thread reads a run of answers per wake-up too (700 items from MAVSDK's
    # mission server: 0.12 s with 32 ahead, 0.19 s one at a time; docs/link.md). ArduPilot answers any
    # stored seq (MissionItemProtocol::handle_mission_request_int) and keeps the window through losses
    # (selective repeat). PX4 takes only the next seq or the last one again and aborts on anything else
    # (handle_mission_request_both): requests sent in order, in one datagram, arrive in order, but after
    # a loss re-asking an earlier seq would abort the download, so there the window closes at the first
    # timeout (see _ask_first_missing) and the client asks one item at a time if it must start again.
    def _request_window(self, now: float) -> None:
        first = len(self.items)
        if self._asked - first + 1 <= self._window - self._refill:  # (else: enough are out, wait)
            batch = []
            for seq in range(max(first, self._asked + 1), min(self.count, first + self._window)):
                if seq not in self._ahead:
                    batch.append(seq)
                    self._asked_at[seq] = now
                self._asked = seq
            if batch:
                self._send_requests(batch)
                self._last_fresh_at = now
        # the timer and the round-trip sample are for the first missing item
        self._sent_fresh(self._asked_at.get(first, now))
        self._retransmitted = first in self._reasked
        self._arm_item(now)

    def _arm_item(self, now: float) -> None:
        self._arm(now, self.config.item_timeout_s,
                  patience_s=max((self.config.retries + 1) * self.config.item_timeout_s, ITEM_PATIENCE_S))

    def _ask_first_missing(self, now: float) -> None:
        """Ask again for every missing seq of the window (one, unless windowed): selective repeat, so a
        loss costs one round trip for all that the window lost, and the window stays open."""
        first = len(self.items)
        if self.strict and self._window > 1 and first < self._asked:
            # PX4 may have served past ``first`` (its answer lost or late): re-asking it would abort the
            # download, and a vehicle that does not abort (MAVSDK's server) may never answer it (seen:
            # the whole 3 s patience waited out). Start again at once, one item at a time.
            self.window_closed = True
            self._aborted(why=f"an answer inside a window of {self._window} requests was lost; "
                              "this vehicle serves only the next seq or the same one again")
            return
        if self.strict and self._window == 1 and self.copies < LOSSY_COPIES and self.pace_s == 0:
            # the link loses: ask in several copies from now on, unless it has also made the vehicle
            # abort (``pace_s``): then it delays or reorders beyond the spacing, and every extra copy is
            # one more straggler that can land in a later request's place (seen on the mock's 10 %
            # loss, 5 % reorder and 40 ms delays: a download aborted again and again)
            self.copies = LOSSY_COPIES
        batch = []
        for seq in range(first, max(first + 1, min(self.count, first + self._window, self._asked + 1))):
            if seq not in self._ahead:
                batch.append(seq)
                self._reasked.add(seq)
        if batch:
            self._send_requests(batch)  # in one datagram: they cannot arrive out of order
        self._arm_item(now)

    # A vehicle that serves only the next seq or the same one again (PX4) cannot be asked ahead on a
    # link that loses, so each lost request or answer costs a retransmit timeout: at 30 % loss each
    # way half the exchanges fail (measured on the PX4 mock: 120 items, 125 timeouts, 14-17 s). Asking
    # the same seq in ``copies`` datagrams is within its rule (a copy after the first is "the same one
    # again", answered again), and one exchange of three then fails with probability 0.51^3 = 0.13.
    # The price is the spacing: a copy that the link delays must not land after the request for the
    # next seq has been served (the vehicle aborts the download on it), so after a lossy link has shown
    # itself, consecutive seqs are asked at least ``_spacing_s`` apart: 4 RTTVAR, the spread of round
    # trips the link has shown, which bounds how much later one copy can arrive than another.
    def _send_requests(self, seqs: list[int]) -> None:
        msgs = [self._request_message(seq) for seq in seqs]
        if self.copies > 1 and len(seqs) == 1:
            self._copied.update(seqs)
            for _ in range(self.copies):
                self._send(msgs[0])
        else:
            self._send_many(msgs)

    def _spacing_s(self) -> float:
        if self.copies == 1 and not self.rtt.link_duplicates:
            return 0.0  # nothing of ours can arrive late twice
        return min(self.config.item_timeout_s, 4 * self.rtt.rttvar_s)

    def _gap_s(self, now: float) -> float:
        """How long to wait before asking the next seq: the pace after aborts, and the spacing."""
        since = now - self._last_fresh_at if self._last_fresh_at is not None else 0.0
        return max(self.pace_s, self._spacing_s() - since)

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
        self._strays.add(mission_type_of(msg))
        if self._denied_since is not None:  # the vehicle is busy and not serving us: cancel now
            self._cancel_strays()

    def _cancel_strays(self) -> None:
        # Only once the vehicle has shown it is not serving our download (DENIED, or REQUEST_LIST
        # ignored): a late copy of an old request looks the same as a phantom upload's, and a MISSION_ACK
        # from us in the middle of a download would end that download on PX4.
        for mission_type in sorted(self._strays):
            log.info("cancelling a %s upload we did not start (a late duplicate MISSION_COUNT opened it)",
                     type_name(mission_type))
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
                 type_name(self.mission_type), self._busy_delay_s)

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
            self._ask_first_missing(now)

    def poll(self, now: float) -> None:
        if self._paced_until is not None and not self.done:
            if now >= self._paced_until:
                self._paced_until = None
                self._request_window(now)
            return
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
        if self._abort_suspected:
            self._aborted(why="the vehicle answered MISSION_ACK(ERROR), then nothing: it aborted")
            return
        if self.state == "list_sent" and self._strays:
            self._cancel_strays()  # REQUEST_LIST unanswered: the vehicle may be busy with them (PX4)
        self.resends += 1
        if self.state == "list_sent":
            self._send(self._list_message())
            self._arm(now, self.config.timeout_s)
        else:
            self._ask_first_missing(now)

    def _aborted(self, why: str = "", *, timed_out: bool = False) -> None:
        what = (f"stopped at seq {len(self.items)} of {self.count}: {why}" if why else
                f"the vehicle aborted it at seq {len(self.items)} of {self.count} "
                "(a request it did not expect, e.g. a late duplicate)")
        err = LinkTimeout(f"{type_name(self.mission_type)} download from system {self.target_system} on "
                          f"{self.link_name}: {what}")
        err.partial = self._result_value()  # type: ignore[attr-defined]
        err.aborted = True  # type: ignore[attr-defined]
        err.timed_out = timed_out  # type: ignore[attr-defined]
        self._fail(err)

    def _give_up(self, now: float) -> None:
        if self._denied_since is not None:
            # still refusing when our patience ran out: the vehicle is busy, say so
            self._fail(self._denied_error())
            return
        if self.state == "list_sent":
            what = "no MISSION_COUNT after MISSION_REQUEST_LIST"
        else:
            what = f"no MISSION_ITEM_INT for seq {len(self.items)} of {self.count}"
        err = LinkTimeout(f"{type_name(self.mission_type)} download "
                          f"from system {self.target_system} on {self.link_name}: {what}, "
                          f"{self.config.retries} retries")
        err.partial = self._result_value() if self.state == "items" else None  # type: ignore[attr-defined]
        self._fail(err)
