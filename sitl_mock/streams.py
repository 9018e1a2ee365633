"""What one vehicle sends unasked, and when: heartbeats (wall time), TIMESYNC requests and the
telemetry streams (simulated-time rates, capped in wall time), per link.

What a new link gets unasked is the flavour's (``Flavor.unasked_rates_hz``: nothing on ArduPilot, PX4's
GCS-link rates); a GCS sets the rest per link with SET_MESSAGE_INTERVAL (both) or REQUEST_DATA_STREAM
(ArduPilot). Each link's table lives here, keyed by link id, so one link can carry several vehicles.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import Any

from pymavlink.dialects.v20 import ardupilotmega as mavlink

from .clock import SimClock
from .flavors import Flavor
from .links import Link
from .telemetry import Telemetry

R = mavlink
STREAMABLE = (
    "GLOBAL_POSITION_INT",
    "LOCAL_POSITION_NED",
    "ATTITUDE",
    "GPS_RAW_INT",
    "SYS_STATUS",
    "EXTENDED_SYS_STATE",
    "VFR_HUD",
    "MISSION_CURRENT",
    "HOME_POSITION",
    "SYSTEM_TIME",
    "EKF_STATUS_REPORT",
)
STREAM_IDS = {getattr(mavlink, f"MAVLINK_MSG_ID_{n}"): n for n in STREAMABLE}
ARDUPILOT_ONLY = frozenset({"EKF_STATUS_REPORT"})  # PX4 has no such message
MAX_INTERVAL_US = 60_000_000  # ArduPilot clamps longer intervals to a minute


def param_int(x: float, default: int) -> int:
    """A command parameter as an int; NaN / inf / absurd values -> default (MAVSDK sends NaN for unused)."""
    if not math.isfinite(x) or abs(x) > 2**31:
        return default
    return round(x)


class Streams:
    """The send schedule of one vehicle on each of its links."""

    def __init__(
        self,
        flavor: Flavor,
        clock: SimClock,
        telemetry: Telemetry,
        links: list[Link],
        statustext: Callable[[int, str], None],
        *,
        src: tuple[int, int],
        heartbeat_wall_hz: float,
        max_stream_wall_hz: float,
    ) -> None:
        self.flavor, self.clock, self.telemetry, self.links = flavor, clock, telemetry, links
        self._statustext = statustext
        self.src = src  # the vehicle's (system id, component id): what its messages go out as
        self.heartbeat_period_s = 1.0 / heartbeat_wall_hz
        self.max_stream_wall_hz = max_stream_wall_hz
        # link id -> msg name -> [interval_sim_s, next_due_sim_s, last_wall_s]
        self.tables: dict[int, dict[str, list[float]]] = {}
        self._last_heartbeat_wall: dict[int, float] = {}
        self._heartbeat_off: set[int] = set()  # links that set HEARTBEAT's interval to -1 (ArduPilot)
        self._data_stream_hz: dict[int, dict[str, float]] = {}  # link -> REQUEST_DATA_STREAM rates
        self._next_timesync_s = flavor.timesync_period_s
        self.next_due_s = 0.0  # when the next stream falls due (simulated s)

    # ------------------------------------------------------------------ links
    def add_link(self, link: Link) -> None:
        table = {}
        for name in STREAMABLE:
            hz = self.flavor.unasked_rates_hz.get(name, 0.0)
            table[name] = [1.0 / hz if hz > 0 else 0.0, self.clock.sim_s, -math.inf]
        self.tables[link.id] = table
        self._data_stream_hz[link.id] = {}

    def drop_link(self, link: Link) -> None:
        self.tables.pop(link.id, None)
        self._data_stream_hz.pop(link.id, None)
        self._heartbeat_off.discard(link.id)
        self._last_heartbeat_wall.pop(link.id, None)

    # ------------------------------------------------------------------ heartbeats
    def heartbeat_due(self) -> None:
        """A mode or arming change: a real autopilot's next heartbeat shows it; send it now."""
        for link in self.links:
            self._last_heartbeat_wall[link.id] = -math.inf

    def send_due_heartbeats(self, now: float) -> None:
        """The heartbeats a change made due (lockstep: sent before a SIM_STEP's ACK)."""
        for lk in self.links:
            if self._last_heartbeat_wall.get(lk.id) == -math.inf and lk.id not in self._heartbeat_off:
                lk.send(self.telemetry.heartbeat(), now, self.src)
                self._last_heartbeat_wall[lk.id] = now

    def tick(self, now: float) -> None:
        """Heartbeats (1 Hz wall), TIMESYNC requests and the streams."""
        heartbeat = None
        for link in list(self.links):
            if link.id in self._heartbeat_off:
                continue
            if now - self._last_heartbeat_wall.get(link.id, -math.inf) >= self.heartbeat_period_s:
                heartbeat = heartbeat or self.telemetry.heartbeat()
                link.send(heartbeat, now, self.src)
                self._last_heartbeat_wall[link.id] = now
        period = self.flavor.timesync_period_s
        if period > 0 and self.clock.sim_s >= self._next_timesync_s:
            # ArduPilot asks every GCS for a time sync now and then (ts1: its clock in ns, tc1 = 0)
            self._next_timesync_s = self.clock.sim_s + period
            msg = mavlink.MAVLink_timesync_message(0, int(self.clock.sim_s * 1e9))
            for link in list(self.links):
                link.send(msg, now, self.src)
        self.send_due(now)

    # ------------------------------------------------------------------ streams
    def send_due(self, now: float) -> None:
        """Send every stream that is due in simulated time and not over its wall-rate cap, and note
        when the next one falls due (the physics loop calls back then, so a message carries the
        state and time_boot_ms of the step it was due at, not of the end of a batch)."""
        sim = self.clock.sim_s
        # in lockstep nothing is capped: the ground station set the pace and waits for every message
        min_wall = 0.0 if self.clock.lockstep else 1.0 / self.max_stream_wall_hz
        next_due = math.inf
        for link in list(self.links):
            for name, st in self.tables[link.id].items():
                interval, due, last_wall = st
                if interval <= 0:
                    continue
                if now - last_wall < min_wall:
                    continue  # capped: looked at again on the next loop pass
                if sim >= due:
                    due = due + interval if due + interval > sim else sim + interval
                    st[1], st[2] = due, now
                    msg = self.telemetry.message(name)
                    if msg is not None:
                        link.send(msg, now, self.src)
                next_due = min(next_due, due)  # a stream just sent is due again then, in these steps
        self.next_due_s = next_due

    def set_rate(self, link: Link, name: str, hz: float) -> None:
        st = self.tables[link.id][name]
        interval = 1.0 / hz if hz > 0 else 0.0
        if self.clock.lockstep and interval == st[0]:
            return  # asked again for the rate it has (a GCS's periodic re-request): keep its phase
        st[0] = interval
        st[1] = self.clock.sim_s

    def stream_name(self, msg_id: int) -> str | None:
        name = STREAM_IDS.get(msg_id)
        if name in ARDUPILOT_ONLY and self.flavor.is_px4:
            return None
        return name

    # ------------------------------------------------------------------ the requests that set them
    def set_message_interval(self, link: Link, p: tuple[float, ...]) -> int:
        """SET_MESSAGE_INTERVAL: -1 off, 0 the default (ArduPilot: the rate REQUEST_DATA_STREAM gave the
        message's stream, else off; PX4: its GCS-link rate), > 0 that interval in µs."""
        msg_id = param_int(p[0], -1)
        interval_us = p[1]
        if not math.isfinite(interval_us):
            return R.MAV_RESULT_DENIED
        if msg_id == mavlink.MAVLINK_MSG_ID_HEARTBEAT:
            if interval_us < 0:
                self._heartbeat_off.add(link.id)  # ArduPilot lets a GCS silence even this
            else:
                self._heartbeat_off.discard(link.id)
            return R.MAV_RESULT_ACCEPTED
        name = self.stream_name(msg_id)
        if name is None:
            if not self.flavor.is_px4:
                self._statustext(mavlink.MAV_SEVERITY_INFO, f"No ap_message for mavlink id ({msg_id})")
            return self.flavor.unknown_interval_result
        if interval_us < -1 and not self.flavor.is_px4:
            return R.MAV_RESULT_DENIED
        if interval_us < 0:
            hz = 0.0
        elif interval_us == 0:
            hz = (
                self.flavor.unasked_rates_hz.get(name, 0.0)
                if self.flavor.is_px4
                else self._data_stream_hz.get(link.id, {}).get(name, 0.0)
            )
        else:
            if interval_us < self.flavor.min_interval_us:
                self._statustext(
                    mavlink.MAV_SEVERITY_INFO,
                    f"Requested rate for message ID {msg_id} too fast. Increase SCHED_LOOP_RATE",
                )
                return R.MAV_RESULT_DENIED
            hz = 1e6 / min(interval_us, MAX_INTERVAL_US)
        self.set_rate(link, name, hz)
        return R.MAV_RESULT_ACCEPTED

    def get_message_interval(self, link: Link, p: tuple[float, ...], after: list[Any]) -> int:
        msg_id = param_int(p[0], -1)
        name = self.stream_name(msg_id)
        if name is None:
            return self.flavor.unknown_interval_result
        interval_s = self.tables[link.id][name][0]
        interval_us = round(interval_s * 1e6) if interval_s > 0 else -1  # -1: not streamed
        after.append(mavlink.MAVLink_message_interval_message(msg_id, interval_us))
        return R.MAV_RESULT_ACCEPTED

    def request_data_stream(self, link: Link, m: Any, now: float) -> None:
        """Legacy stream control (MAVProxy, Mission Planner). ArduPilot sets the rate of the stream's
        messages (ALL: every stream), overriding their SET_MESSAGE_INTERVAL; no answer is sent. PX4
        ignores it."""
        streams = self.flavor.data_streams
        if not streams:
            return
        if m.start_stop == 0:
            hz = 0.0
        elif m.start_stop == 1:
            hz = max(float(m.req_message_rate), 0.0)
        else:
            return
        if m.req_stream_id == mavlink.MAV_DATA_STREAM_ALL:
            names = [n for group in streams.values() for n in group]
        elif m.req_stream_id in streams:
            names = list(streams[m.req_stream_id])
        else:
            return  # a stream id it does not know: ignored
        rates = self._data_stream_hz.setdefault(link.id, {})
        for name in names:
            rates[name] = hz
            self.set_rate(link, name, hz)
