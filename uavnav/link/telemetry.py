"""The telemetry view of one vehicle: the latest state from its messages, updated on the receive thread,
read as consistent snapshots; and the link drops and reboots it notices."""

from __future__ import annotations

import logging
import threading
import time
from collections import deque
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

from uavnav.errors import LinkTimeout
from uavnav.link.connection import MAV, MavConnection, VehicleIdentity
from uavnav.link.modes import flavour_of, mode_name

log = logging.getLogger(__name__)


@dataclass(frozen=True)
class Position:
    """From GLOBAL_POSITION_INT. ``alt_m`` is AMSL, ``rel_alt_m`` above home; velocity NED m/s."""

    lat_deg: float
    lon_deg: float
    alt_m: float
    rel_alt_m: float
    vn_m_s: float
    ve_m_s: float
    vd_m_s: float
    heading_deg: float | None
    time_boot_ms: int
    received_s: float  # time.monotonic() when it arrived


@dataclass(frozen=True)
class Home:
    lat_deg: float
    lon_deg: float
    alt_m: float  # AMSL


@dataclass(frozen=True)
class MissionProgress:
    """From MISSION_CURRENT / MISSION_ITEM_REACHED. ``state`` is MISSION_STATE (0 unknown … 5 complete)."""

    current_seq: int
    total: int | None
    state: int | None
    last_reached_seq: int | None


@dataclass(frozen=True)
class StatusText:
    severity: int
    text: str
    received_s: float


@dataclass(frozen=True)
class VehicleEvent:
    """Something that happened: kind ``"item_reached"`` (value seq), ``"current"`` (seq), ``"statustext"``
    (StatusText), ``"mode"`` (name), ``"armed"`` (bool), ``"home"`` (Home), ``"link_restored"`` and
    ``"reboot"`` (None)."""

    kind: str
    value: Any
    received_s: float


@dataclass(frozen=True)
class TelemetrySnapshot:
    """One consistent reading of :class:`Telemetry` (:meth:`Telemetry.snapshot`): what a loop's step reads
    of a vehicle, taken under the view's lock at once instead of field by field."""

    system_id: int
    position: Position | None
    home: Home | None
    armed: bool
    custom_mode: int | None
    mode: str | None
    gps_fix_type: int
    landed_state: int | None
    battery_remaining_pct: int | None
    progress: MissionProgress
    last_heartbeat_s: float | None
    link_drops: int
    reboots: int


class Telemetry:
    """Latest vehicle state, updated on the receive thread; every read is a consistent snapshot.

    It also notices when the vehicle must be asked for its streams again: a HEARTBEAT after more than
    ``link_gap_s`` (wall) of silence (a link drop, or a reboot), or ``time_boot_ms`` going backwards (a
    reboot: streams, home and GPS state start afresh). Listeners added with :meth:`add_restart_listener`
    hear ``"link_restored"`` or ``"reboot"``; a reboot also clears home, position and the GPS fix.
    """

    TYPES = ("HEARTBEAT", "GLOBAL_POSITION_INT", "HOME_POSITION", "MISSION_CURRENT", "MISSION_ITEM_REACHED",
             "STATUSTEXT", "GPS_RAW_INT", "EXTENDED_SYS_STATE", "SYS_STATUS", "SYSTEM_TIME",
             "EKF_STATUS_REPORT")
    STREAMED = frozenset({"GLOBAL_POSITION_INT", "GPS_RAW_INT", "SYS_STATUS", "EXTENDED_SYS_STATE",
                          "MISSION_CURRENT", "EKF_STATUS_REPORT"})
    """Types that arrive only while a stream is on (on ArduPilot: only when asked for)."""
    BOOT_CLOCK_SLACK_MS = 1000  # reordered datagrams may step back a little; a reboot steps back more

    def __init__(self, conn: MavConnection, identity: VehicleIdentity, *, max_events: int = 1000,
                 link_gap_s: float = 3.0) -> None:
        self._identity = identity
        self._flavour = flavour_of(identity)
        self._cond = threading.Condition()
        self.link_gap_s = link_gap_s
        self.position: Position | None = None
        self.home: Home | None = None
        self.home_messages = 0  # HOME_POSITION messages received (a request's answer is a new one)
        self.gps_fix_type = 0
        self.battery_remaining_pct: int | None = None
        self.sensors_present = 0  # SYS_STATUS onboard_control_sensors_present / _health (MAV_SYS_STATUS_*)
        self.sensors_health = 0
        self.sys_status_seen = False
        self.ekf_flags: int | None = None  # EKF_STATUS_REPORT.flags (ArduPilot), None until one arrives
        self.last_heartbeat_s: float | None = None
        self.last_stream_s: float | None = None  # when a STREAMED message last arrived
        self.time_boot_ms: int | None = None
        self.link_drops = 0
        self.reboots = 0
        self._restart_listeners: list[Callable[[str], None]] = []
        self.custom_mode: int | None = None
        self.base_mode = 0
        self.system_status = 0
        self.landed_state: int | None = None
        self.current_seq: int | None = None
        self.mission_total: int | None = None
        self.mission_state: int | None = None
        self.reached: list[int] = []
        self.statustexts: deque[StatusText] = deque(maxlen=200)
        self._text_chunk: tuple[tuple[int, int], int] | None = None   # (component, id), chunk of the last
        self.events: deque[VehicleEvent] = deque(maxlen=max_events)
        self._listeners: list[Callable[[VehicleEvent], None]] = []
        self._sub = conn.subscribe(self._on_message, self.TYPES)

    def close(self) -> None:
        self._sub.close()

    @property
    def armed(self) -> bool:
        return bool(self.base_mode & MAV.MAV_MODE_FLAG_SAFETY_ARMED)

    @property
    def prearm_ok(self) -> bool | None:
        """The vehicle's own pre-arm verdict (SYS_STATUS bit MAV_SYS_STATUS_PREARM_CHECK); None when it
        does not report one (or no SYS_STATUS has arrived)."""
        if not self.sensors_present & MAV.MAV_SYS_STATUS_PREARM_CHECK:
            return None
        return bool(self.sensors_health & MAV.MAV_SYS_STATUS_PREARM_CHECK)

    @property
    def position_estimate_ok(self) -> bool | None:
        """ArduCopter's "position ok" on the ground, from EKF_STATUS_REPORT: an absolute horizontal
        position (or its prediction) and no constant-position mode. None without a report."""
        flags = self.ekf_flags
        if flags is None:
            return None
        horizontal = flags & (MAV.EKF_POS_HORIZ_ABS | MAV.EKF_PRED_POS_HORIZ_ABS)
        return bool(horizontal) and not flags & MAV.EKF_CONST_POS_MODE

    def add_restart_listener(self, listener: Callable[[str], None]) -> None:
        """Call ``listener("link_restored" | "reboot")`` (on the receive thread; keep it quick)."""
        with self._cond:
            self._restart_listeners.append(listener)

    def _restarted(self, kind: str, now: float) -> None:
        if kind == "reboot":
            self.reboots += 1
            self.home = None  # the rebooted vehicle sets (and may move) its home anew
            self.position = None
            self.gps_fix_type = 0
            self.ekf_flags = None
        else:
            self.link_drops += 1
        self._event(kind, None, now)
        for listener in self._restart_listeners:
            try:
                listener(kind)
            except Exception:
                log.exception("telemetry restart listener raised")

    def _boot_clock(self, time_boot_ms: int, now: float) -> None:
        if self.time_boot_ms is not None and time_boot_ms < self.time_boot_ms - self.BOOT_CLOCK_SLACK_MS:
            log.info("vehicle clock went back from %d to %d ms: it rebooted", self.time_boot_ms, time_boot_ms)
            self.time_boot_ms = time_boot_ms
            self._restarted("reboot", now)
        self.time_boot_ms = time_boot_ms if self.time_boot_ms is None else max(self.time_boot_ms,
                                                                                 time_boot_ms)

    def add_listener(self, listener: Callable[[VehicleEvent], None]) -> None:
        """Call ``listener(event)`` (on the receive thread; keep it quick) for each new event."""
        with self._cond:
            self._listeners.append(listener)

    def _event(self, kind: str, value: Any, now: float) -> None:
        ev = VehicleEvent(kind, value, now)
        self.events.append(ev)
        for listener in self._listeners:
            try:
                listener(ev)
            except Exception:
                log.exception("telemetry listener raised")

    def _join_statustext(self, msg: Any, now: float) -> StatusText:
        """Store a STATUSTEXT, a long text's later chunks (MAVLink 2 ``chunk_seq`` > 0) joined to its
        start: PX4 splits "Arming denied: Resolve system health failures first" into 50 characters and
        "t" (both with ``id`` 0 on the first long text, so the chunk number alone links them), and ends a
        text it also sends as an event with a tab. Both kept the reason to "t\\t"."""
        text = str(msg.text).split("\0", 1)[0]
        chunk = int(getattr(msg, "chunk_seq", 0) or 0)
        key = (msg.get_srcComponent(), int(getattr(msg, "id", 0) or 0))
        last = self.statustexts[-1] if self.statustexts else None
        if chunk > 0 and last is not None and self._text_chunk == (key, chunk - 1):
            self.statustexts.pop()
            text = last.text + text
        self._text_chunk = (key, chunk)
        st = StatusText(int(msg.severity), text.rstrip("\t"), now)
        self.statustexts.append(st)
        return st

    def _on_message(self, msg: Any) -> None:
        if msg.get_srcSystem() != self._identity.system_id:
            return
        mtype = msg.get_type()
        now = time.monotonic()
        with self._cond:
            if mtype in self.STREAMED:
                self.last_stream_s = now
            if mtype == "GLOBAL_POSITION_INT":
                self._boot_clock(int(msg.time_boot_ms), now)
                self.position = Position(msg.lat / 1e7, msg.lon / 1e7, msg.alt / 1000.0,
                                         msg.relative_alt / 1000.0, msg.vx / 100.0, msg.vy / 100.0,
                                         msg.vz / 100.0, None if msg.hdg == 65535 else msg.hdg / 100.0,
                                         int(msg.time_boot_ms), now)
            elif mtype == "HEARTBEAT":
                if msg.get_srcComponent() != self._identity.component_id:
                    return
                silent_s = None if self.last_heartbeat_s is None else now - self.last_heartbeat_s
                self.last_heartbeat_s = now
                if silent_s is not None and silent_s > self.link_gap_s:
                    log.info("HEARTBEAT again after %.1f s of silence", silent_s)
                    self._restarted("link_restored", now)
                armed_before = self.armed
                if self.custom_mode != msg.custom_mode:
                    self._event("mode", mode_name(self._flavour, msg.custom_mode), now)
                self.custom_mode, self.base_mode = int(msg.custom_mode), int(msg.base_mode)
                self.system_status = int(msg.system_status)
                if self.armed != armed_before:
                    self._event("armed", self.armed, now)
            elif mtype == "HOME_POSITION":
                home = Home(msg.latitude / 1e7, msg.longitude / 1e7, msg.altitude / 1000.0)
                self.home_messages += 1
                if home != self.home:
                    self.home = home
                    self._event("home", home, now)
            elif mtype == "GPS_RAW_INT":
                self.gps_fix_type = int(msg.fix_type)
            elif mtype == "EXTENDED_SYS_STATE":
                self.landed_state = int(msg.landed_state)
            elif mtype == "SYS_STATUS":
                self.sys_status_seen = True
                self.sensors_present = int(msg.onboard_control_sensors_present)
                self.sensors_health = int(msg.onboard_control_sensors_health)
                pct = int(msg.battery_remaining)
                self.battery_remaining_pct = None if pct < 0 else pct  # -1: not estimated
            elif mtype == "EKF_STATUS_REPORT":
                self.ekf_flags = int(msg.flags)
            elif mtype == "SYSTEM_TIME":
                self._boot_clock(int(msg.time_boot_ms), now)
            elif mtype == "MISSION_CURRENT":
                if self.current_seq != msg.seq:
                    self._event("current", int(msg.seq), now)
                self.current_seq = int(msg.seq)
                self.mission_total = getattr(msg, "total", None)
                self.mission_state = getattr(msg, "mission_state", None)
            elif mtype == "MISSION_ITEM_REACHED":
                if not self.reached or self.reached[-1] != msg.seq:  # streams repeat it
                    self.reached.append(int(msg.seq))
                    self._event("item_reached", int(msg.seq), now)
            elif mtype == "STATUSTEXT":
                st = self._join_statustext(msg, now)
                self._event("statustext", st, now)
            self._cond.notify_all()

    def snapshot(self) -> TelemetrySnapshot:
        """Everything at once, consistent (the receive thread cannot update it half-way)."""
        with self._cond:
            cm = self.custom_mode
            return TelemetrySnapshot(
                self._identity.system_id, self.position, self.home, self.armed, cm,
                None if cm is None else mode_name(self._flavour, cm), self.gps_fix_type, self.landed_state,
                self.battery_remaining_pct, self._progress(), self.last_heartbeat_s, self.link_drops,
                self.reboots)

    def progress(self) -> MissionProgress:
        with self._cond:
            return self._progress()

    def _progress(self) -> MissionProgress:
        return MissionProgress(self.current_seq if self.current_seq is not None else -1, self.mission_total,
                               self.mission_state, self.reached[-1] if self.reached else None)

    def recent_statustexts(self) -> list[StatusText]:
        """The last 200 STATUSTEXTs, oldest first."""
        with self._cond:
            return list(self.statustexts)

    def wait_for(self, predicate: Callable[[Telemetry], bool], timeout_s: float, what: str) -> None:
        """Block until ``predicate(self)`` holds (checked on every message) or raise LinkTimeout."""
        deadline = time.monotonic() + timeout_s
        with self._cond:
            while not predicate(self):
                remaining = deadline - time.monotonic()
                if remaining <= 0:
                    raise LinkTimeout(f"timed out after {timeout_s:g} s waiting for {what}")
                self._cond.wait(min(remaining, 0.5))

