"""What every GCS-side protocol state machine here shares: injected sender and clock, retransmit timer.

A machine never reads a socket or a clock itself. Its driver (``drive``) feeds it messages and calls
``poll(now)`` when its deadline passes, both on the connection's receive thread, so unit tests can run a
whole transfer with a fake vehicle and a fake clock, and the real link answers each request the moment
it is parsed, with no thread hand-off (on loopback that latency was most of a transfer's time).

The retransmit timeout follows RFC 6298 (Jacobson/Karels): ``RTO = SRTT + 4·RTTVAR`` from round trips
measured on exchanges that were not retransmitted (Karn's rule), doubled on each consecutive timeout,
clamped to ``[min, cap]`` where the cap is the MAVLink spec's timeout for that wait (1500 ms for a
first answer, 250 ms per item). On a clean fast link it converges to a few tens of milliseconds, so a
lost message costs that instead of 250 ms; on a slow radio the measured RTT pushes it up to the cap.
"""

from __future__ import annotations

import logging
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass, replace
from typing import Any

from uavnav.errors import LinkError

log = logging.getLogger(__name__)

Sender = Callable[[Any], None]
Clock = Callable[[], float]

ITEM_PATIENCE_S = 3.0
"""The least a transfer waits for the next item (or request) before calling the link dead. The spec's
6 x 250 ms is too little on a bad link: at 30 % loss each way half the round trips fail, and 1.5 s of
quick adaptive resends missed often enough that one download in two hit it somewhere in 120 items
(each costing a whole restart); both firmwares themselves wait far longer (ArduPilot 8 s, PX4 5 s)."""


@dataclass(frozen=True)
class TransferConfig:
    """Timeouts and retries of the mission and command protocols (defaults are the MAVLink spec's)."""

    timeout_s: float = 1.5          # waiting for a first answer: MISSION_COUNT, REQUEST_LIST, CLEAR_ALL, ACK
    item_timeout_s: float = 0.25    # waiting for the next MISSION_REQUEST / MISSION_ITEM_INT
    retries: int = 5                # resends of one message before giving up
    adaptive: bool = True           # shorten the waits to the measured round trip (never beyond the above)
    min_timeout_s: float = 0.01     # floor of the adaptive timeout
    command_timeout_s: float = 1.5  # COMMAND_ACK wait (IN_PROGRESS extends it)
    pipeline: int = 16              # upload: keep up to this many items ahead of the vehicle's requests
    #                                 (0: only answer requests, as the spec's sequence diagram), topped
    #                                 up in batches of half; both firmwares take an in-order item whose
    #                                 seq they expect, requested or not (UploadMachine._send_ahead); a
    #                                 serial radio at most 4 (MissionClient)
    upload_window: int = 4          # on an upload timeout, resend up to this many items (1: only the
    #                                 requested one, as the spec; see UploadMachine._on_timeout)
    download_window: int = 32       # download: keep up to this many requests out ahead, asked in
    #                                 batches of half of it (1: one at a time, as the spec's sequence
    #                                 diagram); PX4 only while nothing is lost, a serial radio at most 8
    #                                 (see DownloadMachine._request_window, MissionClient)

    def __post_init__(self) -> None:
        from uavnav.errors import ConfigError

        for name in ("timeout_s", "item_timeout_s", "min_timeout_s", "command_timeout_s"):
            if not getattr(self, name) > 0:
                raise ConfigError(f"{name} must be > 0, got {getattr(self, name)}", field=name)
        if not 0 <= self.pipeline <= 16:
            raise ConfigError(f"pipeline must be 0..16 items, got {self.pipeline}", field="pipeline")
        if not 1 <= self.download_window <= 64:
            raise ConfigError(f"download_window must be 1..64, got {self.download_window}",
                              field="download_window")
        if self.upload_window < 1:
            raise ConfigError(f"upload_window must be >= 1, got {self.upload_window}", field="upload_window")
        if self.retries < 0:
            raise ConfigError(f"retries must be >= 0, got {self.retries}", field="retries")

    def scaled(self, factor: float) -> TransferConfig:
        """All timeouts times ``factor`` (``--timeout`` for slow radios)."""
        return replace(self, timeout_s=self.timeout_s * factor, item_timeout_s=self.item_timeout_s * factor,
                       command_timeout_s=self.command_timeout_s * factor)


class RttEstimator:
    """RFC 6298 smoothed round-trip time; shared by the transfers on one link so each starts informed."""

    ALPHA, BETA = 1 / 8, 1 / 4

    def __init__(self) -> None:
        self.srtt_s: float | None = None
        self.rttvar_s = 0.0
        self.samples = 0
        # raised when a resend proves unnecessary (``spurious``), decayed by clean samples: the floor under
        # the adaptive timeout (never above the spec's cap, which ``Machine._timeout_s`` applies)
        self.floor_s = 0.0
        self.spurious_resends = 0
        # answers that came twice to a question asked once: the link itself duplicates, so "every copy
        # was answered" no longer proves a resend needless (seen: 10 % duplicates raised the floor to
        # 4x the round trip, and each loss then cost that)
        self.link_duplicates = 0

    def sample(self, rtt_s: float) -> None:
        if rtt_s < 0:
            return
        if self.srtt_s is None:
            self.srtt_s, self.rttvar_s = rtt_s, rtt_s / 2
        else:
            self.rttvar_s = (1 - self.BETA) * self.rttvar_s + self.BETA * abs(self.srtt_s - rtt_s)
            self.srtt_s = (1 - self.ALPHA) * self.srtt_s + self.ALPHA * rtt_s
        self.samples += 1
        self.floor_s *= 1 - self.FLOOR_DECAY

    #: per clean sample the raised floor loses this fraction (half-life ~11 exchanges): a load that has
    #: gone lets loss recovery get quick again, a load that stays keeps proving the floor right. Quick,
    #: because a link that duplicates answers sometimes fakes the evidence (a copy of the answer to a
    #: resend whose original was lost), and each such raise is at least 1.5x the timeout it measured:
    #: a slow decay let those raises compound to the cap (tests: 30 % loss with 10 % duplicates)
    FLOOR_DECAY = 1 / 16
    #: after a spurious resend the floor goes to this multiple of the round trip that was cut short
    FLOOR_MARGIN = 1.5

    def spurious(self, rtt_s: float) -> None:
        """A resend proved unnecessary: the first answer was to the original, ``rtt_s`` after it was sent.

        Karn's rule keeps exactly the slow round trips (those the timer cut short) out of the estimate,
        so on an overloaded machine SRTT learns only from the quick ones and the timeout stays at its
        floor while most answers come later (one upload: 377 resends). Eifel's response (RFC 4015): the
        original's round trip is a valid sample once we know it was the original that was answered;
        take it, and raise the floor above it so the same delay does not fire the timer again.
        """
        if rtt_s <= 0 or self.link_duplicates:
            return
        self.spurious_resends += 1
        self.sample(rtt_s)
        self.floor_s = max(self.floor_s, self.FLOOR_MARGIN * rtt_s)

    def rto_s(self) -> float | None:
        """SRTT + 4·RTTVAR, or None before the first sample."""
        if self.srtt_s is None:
            return None
        return self.srtt_s + 4 * self.rttvar_s


class Machine:
    """Base of the protocol machines: ``start`` / ``handle`` / ``poll``; finished when ``done``."""

    #: message types the driver subscribes this machine to
    MESSAGE_TYPES: frozenset[str] = frozenset()

    def __init__(self, send: Sender, *, target_system: int, target_component: int,
                 config: TransferConfig | None = None, rtt: RttEstimator | None = None,
                 own_system: int = 255, own_component: int = 190, link_name: str = "the link",
                 send_many: Callable[[list[Any]], None] | None = None) -> None:
        self._send = send
        # several messages in one write (one datagram), where the link offers it (MavConnection)
        self._send_many = send_many or (lambda msgs: [send(m) for m in msgs])
        self.target_system = target_system
        self.target_component = target_component
        self.config = config or TransferConfig()
        self.rtt = rtt or RttEstimator()
        self.own_system = own_system
        self.own_component = own_component
        self.link_name = link_name
        self.done = False
        self.error: BaseException | None = None
        self.deadline: float | None = None
        self._result: Any = None
        self._waited_s = 0.0   # time waited in vain since the exchange began
        self._armed_s = 0.0    # length of the current wait
        self._cap_s = self.config.timeout_s  # the spec's timeout for the current wait
        self._patience_s = (self.config.retries + 1) * self._cap_s
        self._backoff = 1
        self._sent_at: float | None = None  # when the message now awaiting an answer was first sent
        self._retransmitted = False
        self._resent = 0       # how often the timer resent the message now awaiting an answer
        # exchanges answered after resends, by key: [first sent, answered, resends, further answers];
        # once every copy has drawn its own answer (``_duplicate_answer``), none was lost: the resends
        # were spurious (DSACK-like, RFC 3708)
        self._ambiguous: dict[Any, list[float]] = {}

    # -- for drivers
    def start(self, now: float) -> None:
        raise NotImplementedError

    def handle(self, msg: Any, now: float) -> None:
        raise NotImplementedError

    def poll(self, now: float) -> None:
        """Call when ``now >= deadline``: resend, or give up once the wait has lasted as long as the spec's
        ``retries + 1`` full timeouts (with adaptive timeouts that allows more, quicker resends)."""
        if self.done or self.deadline is None or now < self.deadline:
            return
        self._waited_s += self._armed_s
        if self._waited_s >= self._patience_s - 1e-9:
            self._give_up(now)
            return
        # no exponential backoff: on a lossy radio a lost message says nothing about congestion, and
        # doubling would make each further loss cost twice as much; the spec itself resends at a fixed
        # interval. A gentle growth still covers an RTT that jumped: 1.25× per consecutive timeout.
        self._backoff = min(self._backoff * 1.25, 8.0)
        self._retransmitted = True
        self._resent += 1
        self._on_timeout(now)

    def result(self) -> Any:
        """The outcome; raises the machine's error if it failed."""
        if not self.done:
            raise LinkError("transfer not finished")
        if self.error is not None:
            raise self.error
        return self._result

    # -- for subclasses
    def _on_timeout(self, now: float) -> None:
        raise NotImplementedError

    def _give_up(self, now: float) -> None:
        raise NotImplementedError

    def _finish(self, result: Any = None) -> None:
        self.done, self._result, self.deadline = True, result, None

    def _fail(self, error: BaseException) -> None:
        self.done, self.error, self.deadline = True, error, None

    def _timeout_s(self, cap_s: float, *, backoff: bool = True) -> float:
        rto = self.rtt.rto_s()
        if not self.config.adaptive or rto is None:
            return cap_s
        base = max(self.config.min_timeout_s, self.rtt.floor_s, rto)
        return min(cap_s, base * self._backoff if backoff else base)

    def _arm(self, now: float, cap_s: float, *, adaptive: bool = True,
             patience_s: float | None = None) -> None:
        """Wait for an answer: resend after the (adaptive) timeout, give up after ``patience_s`` of
        waiting (default: as long as ``retries + 1`` spec timeouts)."""
        self._cap_s = cap_s
        self._patience_s = (self.config.retries + 1) * cap_s if patience_s is None else patience_s
        self._armed_s = self._timeout_s(cap_s) if adaptive else cap_s
        self.deadline = now + self._armed_s

    def _sent_fresh(self, now: float) -> None:
        """A new exchange began (not a resend): reset retries, backoff and the RTT stopwatch."""
        self._waited_s = 0.0
        self._backoff = 1
        self._sent_at = now
        self._retransmitted = False
        self._resent = 0

    def _answered(self, now: float, key: Any = None) -> None:
        """The awaited answer arrived: take an RTT sample if the question was sent only once (Karn).
        If the timer had resent it, remember the exchange under ``key`` (when given) in case further
        answers show the resends were spurious."""
        if self._sent_at is not None and not self._retransmitted:
            self.rtt.sample(now - self._sent_at)
        elif self._sent_at is not None and self._resent and key is not None:
            if len(self._ambiguous) >= 64:  # only recent exchanges can still draw a second answer
                self._ambiguous.pop(next(iter(self._ambiguous)))
            self._ambiguous[key] = [self._sent_at, now, self._resent, 0]
        self._sent_at = None
        self._resent = 0

    def _duplicate_answer(self, key: Any) -> None:
        """A further answer to the exchange ``key``, which the timer had resent. Once there are as many
        as resends, the vehicle answered every copy: the original was not lost, and the first answer
        (in order on the link) was to it. On a link that itself duplicates this is sometimes wrong, at
        the cost of a higher floor for a while, still under the spec's cap."""
        entry = self._ambiguous.get(key)
        if entry is None:
            return
        entry[3] += 1
        if entry[3] >= entry[2]:
            del self._ambiguous[key]
            self.rtt.spurious(entry[1] - entry[0])

    def _is_from_target(self, msg: Any) -> bool:
        return self._is_from(msg.get_srcSystem(), msg.get_srcComponent(), getattr(msg, "target_system", 0),
                             getattr(msg, "target_component", 0))

    def _is_from(self, src_system: int, src_component: int, target_system: int,
                 target_component: int) -> bool:
        """From our vehicle (system, and component if we know it) to us or to everyone."""
        if src_system != self.target_system:
            return False
        if self.target_component and src_component != self.target_component:
            return False
        return target_system in (0, self.own_system) and target_component in (0, self.own_component)

    def raw_handlers(self) -> dict[str, Callable[[bytes, float], bool]]:
        """Message type -> ``fn(frame, now) -> bool`` that handles the raw frame instead of a message
        (False: not handled, decode it). For a driver whose link offers raw frames; ``handle`` must do
        the same with the decoded message."""
        return {}


def drive(conn: Any, machine: Machine, *, clock: Clock = time.monotonic) -> Any:
    """Run ``machine`` on a :class:`~uavnav.link.connection.MavConnection` until done; its result.

    Messages and deadlines are both handled on the connection's receive thread (a subscription with a
    timer), so a request is answered the moment it is parsed and no thread hand-off sits on the critical
    path; this thread only waits for the end. ``clock`` must count the same seconds as
    ``time.monotonic`` (the receive thread sleeps by it).
    """
    lock = threading.Lock()  # taken by this thread only for start(); uncontended on the receive thread
    finished = threading.Event()

    def on_message(msg: Any) -> None:
        with lock:
            if machine.done:
                return
            try:
                machine.handle(msg, clock())
            except Exception as exc:  # ends the transfer with its real cause, never a timeout later
                machine._fail(exc)
            if machine.done:
                finished.set()

    def on_timer() -> float | None:
        with lock:
            if not machine.done:
                try:
                    machine.poll(clock())
                except Exception as exc:  # a bug must end the transfer, not leave the caller waiting
                    machine._fail(exc)
            if machine.done:
                finished.set()
                return None
            return machine.deadline

    def raw(fn: Callable[[bytes, float], bool]) -> Callable[[bytes], bool]:
        def on_raw(frame: bytes) -> bool:
            with lock:
                if machine.done:
                    return True
                try:
                    handled = fn(frame, clock())
                except Exception as exc:
                    machine._fail(exc)
                    handled = True
                if machine.done:
                    finished.set()
                return handled
        return on_raw

    raw_handlers = {name: raw(fn) for name, fn in machine.raw_handlers().items()}
    with conn.subscribe(on_message, machine.MESSAGE_TYPES, timer=on_timer, raw=raw_handlers or None):
        with lock:
            machine.start(clock())
            if machine.done:
                finished.set()
        conn.wake()  # the receive thread picks up the first deadline now
        rx_errors = getattr(conn, "rx_errors", 0)
        on_close = getattr(conn, "on_close", None)  # closing wakes this wait (a CLI command exits at once)
        cancel = on_close(finished.set) if on_close is not None else None
        try:
            while not finished.wait(0.1) or not machine.done:
                if conn.closed:
                    raise LinkError(f"connection to {conn.url} closed during the transfer")
                if getattr(conn, "rx_errors", 0) != rx_errors:  # the receive thread hit a transport error
                    raise LinkError(f"receive from {conn.url} failed during the transfer: {conn.rx_error}")
        finally:
            if cancel is not None:
                cancel()
    return machine.result()
