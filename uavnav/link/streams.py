"""Asking a vehicle for the telemetry uavnav reads: message intervals (or the legacy data streams) and
its home position, on a thread of its own, again after a link drop or a reboot."""

from __future__ import annotations

import logging
import math
import threading
import time
from collections.abc import Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING

from uavnav.errors import LinkError, LinkTimeout
from uavnav.link.command import mav_result_name
from uavnav.link.connection import MAV

if TYPE_CHECKING:
    from uavnav.link.vehicle import Vehicle

log = logging.getLogger(__name__)


@dataclass(frozen=True)
class StreamRequest:
    """A message :class:`Telemetry` reads and the rate to ask for, in Hz of the vehicle's own clock
    (a SITL at speedup 10 sends ten times as many per wall second)."""

    message_id: int
    rate_hz: float

    @property
    def interval_us(self) -> int:
        return round(1e6 / self.rate_hz)


TELEMETRY_STREAMS: tuple[StreamRequest, ...] = (
    StreamRequest(MAV.MAVLINK_MSG_ID_GLOBAL_POSITION_INT, 10.0),
    StreamRequest(MAV.MAVLINK_MSG_ID_GPS_RAW_INT, 2.0),
    StreamRequest(MAV.MAVLINK_MSG_ID_SYS_STATUS, 1.0),
    StreamRequest(MAV.MAVLINK_MSG_ID_EXTENDED_SYS_STATE, 2.0),
    StreamRequest(MAV.MAVLINK_MSG_ID_MISSION_CURRENT, 2.0),
    # home moves (ArduCopter sets it again where it arms); a slow stream keeps it current
    StreamRequest(MAV.MAVLINK_MSG_ID_HOME_POSITION, 0.5),
    # ArduPilot only (PX4 answers FAILED): its EKF's position verdict, which arming waits for
    StreamRequest(MAV.MAVLINK_MSG_ID_EKF_STATUS_REPORT, 1.0),
)
"""What uavnav asks every vehicle for on connect."""

LEGACY_STREAMS: tuple[tuple[int, float], ...] = (
    (MAV.MAV_DATA_STREAM_POSITION, 10.0),         # ArduPilot: GLOBAL_POSITION_INT, LOCAL_POSITION_NED
    (MAV.MAV_DATA_STREAM_EXTENDED_STATUS, 2.0),   # SYS_STATUS, GPS_RAW_INT, MISSION_CURRENT, ...
)
"""REQUEST_DATA_STREAM (stream id, Hz) for vehicles without SET_MESSAGE_INTERVAL. ArduCopter puts
EXTENDED_SYS_STATE in no stream, so there the landed state stays unknown."""


class TelemetryRequests:
    """Asks the vehicle for the streams :class:`Telemetry` reads, on a thread of its own.

    A round sets every interval with MAV_CMD_SET_MESSAGE_INTERVAL; a vehicle that answers UNSUPPORTED
    (or nothing) gets REQUEST_DATA_STREAM instead. HOME_POSITION is then requested every
    ``home_retry_s`` until one arrives (MAV_CMD_REQUEST_MESSAGE; MAV_CMD_GET_HOME_POSITION if that is
    UNSUPPORTED): ArduPilot accepts the request before it has a home and simply sends nothing.
    A new round starts after a link drop or a reboot (:class:`Telemetry` tells), and when heartbeats
    arrive but no streamed message has for ``quiet_s`` (an answer lost, or a reboot we missed).
    An interval set through :meth:`Vehicle.command_result` is remembered and asked for in later rounds.
    """

    def __init__(self, vehicle: Vehicle, streams: Sequence[StreamRequest] = TELEMETRY_STREAMS, *,
                 home_retry_s: float = 1.0, quiet_s: float = 5.0) -> None:
        self._vehicle = vehicle
        self._telemetry = vehicle.telemetry
        self.home_retry_s = home_retry_s
        self.quiet_s = quiet_s
        self._quiet_wait_s = quiet_s  # doubles (to a minute) while quiet re-asks bring nothing
        self.lock = threading.RLock()  # one SET_MESSAGE_INTERVAL at a time, so the newest wish wins
        self._intervals_us: dict[int, int] = {s.message_id: s.interval_us for s in streams}
        self.results: dict[int, int | None] = {}  # message id -> MAV_RESULT of its last request
        self.method: str | None = None  # "message_interval" or "data_stream", once a round is done
        self.rounds = 0
        self.home_requests = 0
        self._home_command = MAV.MAV_CMD_REQUEST_MESSAGE
        self._home_pending = True
        self._home_seen = 0  # Telemetry.home_messages when the current home request began
        self._asked_s = -math.inf
        self._home_asked_s = -math.inf
        self._wanted = True
        self._wake = threading.Event()
        self._stop = threading.Event()
        self.first_round = threading.Event()
        self._thread = threading.Thread(target=self._run, daemon=True,
                                        name=f"telemetry-requests {vehicle.conn.url}")
        self._telemetry.add_restart_listener(self._on_restart)

    def start(self) -> TelemetryRequests:
        self._thread.start()
        return self

    def close(self, *, join_s: float = 2.0) -> None:
        """Stop asking. A command in flight ends when the connection closes (Vehicle.close closes it
        before joining), so this does not wait for its answer."""
        self._stop.set()
        self._wake.set()
        if join_s > 0 and self._thread.is_alive() and self._thread is not threading.current_thread():
            self._thread.join(timeout=join_s)

    def remember(self, message_id: int, interval_us: float) -> None:
        """Ask for ``message_id`` at ``interval_us`` in later rounds too (-1 off, 0 the default)."""
        with self.lock:
            self._intervals_us[int(message_id)] = round(interval_us)

    def request_again(self, why: str = "asked") -> None:
        """Start a new round soon (on the requests thread)."""
        log.info("asking %s for telemetry again: %s", self._vehicle.conn.url, why)
        self._wanted = True
        self._wake.set()

    def _on_restart(self, kind: str) -> None:
        self.request_again(kind.replace("_", " "))

    # ------------------------------------------------------------------ the thread
    def _run(self) -> None:
        try:
            while not self._stop.is_set():
                now = time.monotonic()
                if self._wanted or self._quiet(now):
                    self._wanted = False
                    self._round()
                    self.first_round.set()
                    now = time.monotonic()
                if self._home_pending and self._telemetry.home_messages > self._home_seen:
                    self._home_pending = False
                if self._home_pending and now - self._home_asked_s >= self.home_retry_s:
                    self._ask_home()
                self._wake.wait(0.25)
                self._wake.clear()
        except LinkError as exc:  # the connection closed under us: nothing more to ask
            log.debug("telemetry requests on %s stop: %s", self._vehicle.conn.url, exc)
        except Exception:  # a bug here must not pass silently, nor take the receive thread with it
            log.exception("telemetry requests on %s failed", self._vehicle.conn.url)
        finally:
            self.first_round.set()

    def _quiet(self, now: float) -> bool:
        """Heartbeats but no streams for ``quiet_s`` since the last round: ask again."""
        t = self._telemetry
        if t.last_stream_s is not None and now - t.last_stream_s <= self.quiet_s:
            self._quiet_wait_s = self.quiet_s  # streams flow
            return False
        if now - self._asked_s < self._quiet_wait_s or t.last_heartbeat_s is None:
            return False
        if now - t.last_heartbeat_s > t.link_gap_s:
            return False  # nobody is there: the next heartbeat after the gap starts a round
        self._quiet_wait_s = min(2 * self._quiet_wait_s, 60.0)  # a vehicle that streams nothing at all
        return True

    def _round(self) -> None:
        self.rounds += 1
        self._asked_s = time.monotonic()
        self._home_pending = True
        self._home_seen = self._telemetry.home_messages
        self._home_asked_s = -math.inf
        with self.lock:
            wanted = dict(self._intervals_us)
        method = "message_interval"
        for message_id, interval_us in wanted.items():
            if self._stop.is_set():
                return
            with self.lock:
                interval_us = self._intervals_us.get(message_id, interval_us)
                try:
                    result: int | None = self._vehicle.command_result(
                        MAV.MAV_CMD_SET_MESSAGE_INTERVAL, message_id, interval_us, remember=False)
                except LinkTimeout:
                    result = None
            self.results[message_id] = result
            if result in (None, MAV.MAV_RESULT_UNSUPPORTED):
                method = "data_stream"  # no SET_MESSAGE_INTERVAL here: nothing else will do better
                break
            if result != MAV.MAV_RESULT_ACCEPTED:
                log.info("vehicle on %s refused an interval for message %d: %s", self._vehicle.conn.url,
                         message_id, mav_result_name(result))
        if method == "data_stream":
            self._request_data_streams()
        self.method = method
        self._asked_s = time.monotonic()

    def _request_data_streams(self) -> None:
        v = self._vehicle
        for stream_id, rate_hz in LEGACY_STREAMS:  # no answer exists for it
            v.conn.send(MAV.MAVLink_request_data_stream_message(
                v.identity.system_id, v.identity.component_id, stream_id, max(1, round(rate_hz)), 1))

    def _ask_home(self) -> None:
        self.home_requests += 1
        params: tuple[float, ...] = ((MAV.MAVLINK_MSG_ID_HOME_POSITION,)
                                     if self._home_command == MAV.MAV_CMD_REQUEST_MESSAGE else ())
        try:
            result = self._vehicle.command_result(self._home_command, *params)
        except LinkTimeout:
            result = None  # asked again after home_retry_s
        self._home_asked_s = time.monotonic()  # the retry period counts from the answer
        if result == MAV.MAV_RESULT_UNSUPPORTED:
            if self._home_command == MAV.MAV_CMD_REQUEST_MESSAGE:
                self._home_command = MAV.MAV_CMD_GET_HOME_POSITION
                self._home_asked_s = -math.inf
            else:  # neither: home comes unasked or not at all
                self._home_pending = False

