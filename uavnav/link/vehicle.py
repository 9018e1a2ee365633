"""Vehicle control over MAVLink: connect, missions, arm, modes, takeoff, mission start, guided
repositioning, and a thread-safe telemetry view. One API for ArduPilot (copter) and PX4.

    with Vehicle.connect("udpout:127.0.0.1:14550") as v:
        v.wait_ready(30)
        v.upload_mission(mission)            # verified by read-back
        v.start_mission()                    # PX4: MISSION_START arms; ArduPilot: GUIDED, arm, AUTO
        v.wait_item_reached(len(mission.items) - 1, timeout_s=120)

Flavour differences: ArduPilot copter custom modes (GUIDED 4, AUTO 3, ...) set with
``MAV_CMD_DO_SET_MODE(1, mode)``; PX4's ``custom_mode = main << 16 | sub << 24`` (AUTO.MISSION = 4, 4);
ArduPilot retargets in GUIDED with SET_POSITION_TARGET_GLOBAL_INT (type_mask 3576, position only), PX4
with MAV_CMD_DO_REPOSITION; PX4's MISSION_START arms and switches to mission, ArduPilot's only sets AUTO.

Telemetry is asked for, as a ground station must: ArduPilot sends little more than HEARTBEAT, STATUSTEXT
and TIMESYNC (and HOME_POSITION once, when home is set) until a GCS sets message intervals. On connect,
:class:`TelemetryRequests` sets an interval for every message :class:`Telemetry` reads
(MAV_CMD_SET_MESSAGE_INTERVAL; REQUEST_DATA_STREAM where that is unsupported), asks for HOME_POSITION
until one arrives (MAV_CMD_REQUEST_MESSAGE; MAV_CMD_GET_HOME_POSITION where that is unsupported), and
asks again after a link drop or a reboot of the vehicle.
"""

from __future__ import annotations

import contextlib
import logging
import math
import threading
import time
from collections import deque
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

from uavnav.errors import CommandRejected, ConfigError, LinkError, LinkTimeout, VehicleNotReady
from uavnav.link.client import MissionClient
from uavnav.link.command import CommandMachine, mav_result_name
from uavnav.link.connection import MAV, MavConnection, VehicleIdentity
from uavnav.link.machine import TransferConfig, drive
from uavnav.link.plan import PlanProgress, PlanTransfer, PlanUploadReport
from uavnav.mission.items import MISSION_TYPE_MISSION
from uavnav.mission.mission import Flavour

log = logging.getLogger(__name__)

START_RETRY_S = 0.2  # between two MISSION_STARTs refused for now

# ArduCopter custom modes (ArduCopter/mode.h)
ARDUPILOT_COPTER_MODES = {"STABILIZE": 0, "ACRO": 1, "ALT_HOLD": 2, "AUTO": 3, "GUIDED": 4, "LOITER": 5,
                          "RTL": 6, "CIRCLE": 7, "LAND": 9, "BRAKE": 17}
ARDUPILOT_ALIASES = {"MISSION": "AUTO", "HOLD": "LOITER"}

# PX4 main / sub modes (px4_custom_mode.h); custom_mode = main << 16 | sub << 24
PX4_MAIN = {"MANUAL": 1, "ALTCTL": 2, "POSCTL": 3, "AUTO": 4, "ACRO": 5, "OFFBOARD": 6, "STABILIZED": 7}
PX4_AUTO_SUB = {"READY": 1, "TAKEOFF": 2, "LOITER": 3, "MISSION": 4, "RTL": 5, "LAND": 6}
PX4_ALIASES = {"AUTO": "AUTO.MISSION", "MISSION": "AUTO.MISSION", "GUIDED": "AUTO.LOITER",
               "HOLD": "AUTO.LOITER", "LOITER": "AUTO.LOITER", "RTL": "AUTO.RTL", "LAND": "AUTO.LAND",
               "TAKEOFF": "AUTO.TAKEOFF"}

POSITION_ONLY_TYPE_MASK = 3576  # ignore velocity, acceleration, yaw, yaw rate: position setpoint only
FORCE_ARM_MAGIC = 21196         # MAV_CMD_COMPONENT_ARM_DISARM param2 that skips pre-arm checks


def px4_custom_mode(main: int, sub: int = 0) -> int:
    return (main << 16) | (sub << 24)


def as_flavour(flavour: Flavour | str) -> Flavour:
    """``Flavour`` from an enum member or its name ("ardupilot", "px4"); ConfigError otherwise."""
    if isinstance(flavour, Flavour):
        return flavour
    try:
        return Flavour(str(flavour).lower())
    except ValueError:
        raise ConfigError(f"unknown flavour {flavour!r}", field="flavour",
                          expected=", ".join(f.value for f in Flavour)) from None


def flavour_of(identity: VehicleIdentity) -> Flavour:
    """How to drive the vehicle: a generic MAVLink autopilot is driven as PX4 (as QGroundControl does)."""
    return Flavour.from_firmware_type(identity.autopilot)


def mode_number(flavour: Flavour | str, name: str) -> tuple[int, tuple[float, float, float]]:
    """(custom_mode as HEARTBEAT shows it, DO_SET_MODE params 1-3) for a mode name of ``flavour``."""
    flavour = as_flavour(flavour)
    key = name.upper().replace("_MISSION", ".MISSION") if flavour is Flavour.PX4 else name.upper()
    flag = float(MAV.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED)
    if flavour is Flavour.ARDUPILOT:
        key = ARDUPILOT_ALIASES.get(key, key)
        if key not in ARDUPILOT_COPTER_MODES:
            raise ConfigError(f"unknown ArduCopter mode {name!r}", field="mode",
                              expected=", ".join(sorted(ARDUPILOT_COPTER_MODES)))
        number = ARDUPILOT_COPTER_MODES[key]
        return number, (flag, float(number), 0.0)
    key = PX4_ALIASES.get(key, key)
    main_name, _, sub_name = key.partition(".")
    if main_name not in PX4_MAIN or (sub_name and (main_name != "AUTO" or sub_name not in PX4_AUTO_SUB)):
        raise ConfigError(f"unknown PX4 mode {name!r}", field="mode",
                          expected=", ".join([*PX4_MAIN, *(f"AUTO.{s}" for s in PX4_AUTO_SUB)]))
    main = PX4_MAIN[main_name]
    sub = PX4_AUTO_SUB[sub_name] if sub_name else 0
    return px4_custom_mode(main, sub), (flag, float(main), float(sub))


def mode_name(flavour: Flavour | str, custom_mode: int) -> str:
    if as_flavour(flavour) is Flavour.ARDUPILOT:
        for name, number in ARDUPILOT_COPTER_MODES.items():
            if number == custom_mode:
                return name
        return f"MODE_{custom_mode}"
    main, sub = (custom_mode >> 16) & 0xFF, (custom_mode >> 24) & 0xFF
    main_name = next((n for n, v in PX4_MAIN.items() if v == main), f"MAIN_{main}")
    if main_name == "AUTO":
        return "AUTO." + next((n for n, v in PX4_AUTO_SUB.items() if v == sub), f"SUB_{sub}")
    return main_name


# ------------------------------------------------------------------------------------------ telemetry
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
        text it also sends as an event with a tab. Both kept the reason to "t\\t" (issue 29)."""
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

    def wait_for(self, predicate: Callable[[Telemetry], bool], timeout_s: float, what: str) -> None:
        """Block until ``predicate(self)`` holds (checked on every message) or raise LinkTimeout."""
        deadline = time.monotonic() + timeout_s
        with self._cond:
            while not predicate(self):
                remaining = deadline - time.monotonic()
                if remaining <= 0:
                    raise LinkTimeout(f"timed out after {timeout_s:g} s waiting for {what}")
                self._cond.wait(min(remaining, 0.5))


# ------------------------------------------------------------------------------------- telemetry requests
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


# ------------------------------------------------------------------------------------------ vehicle
class Vehicle:
    """One connected autopilot. Build with :meth:`connect`; close it (or use ``with``)."""

    def __init__(self, conn: MavConnection, *, config: TransferConfig | None = None) -> None:
        if conn.identity is None:
            raise LinkError(f"no vehicle discovered on {conn.url}")
        self.conn = conn
        self.identity = conn.identity
        self.config = config or TransferConfig()
        self.telemetry = Telemetry(conn, self.identity)
        self.missions = MissionClient(conn, self.config)
        self.plans = PlanTransfer(self.missions, self.flavour, home=self._planned_home)
        self.capabilities: int | None = None
        self.requests: TelemetryRequests | None = None

    @classmethod
    def connect(cls, url: str, *, timeout_s: float = 10.0, signing_key: str | bytes | None = None,
                baud: int = 57600, config: TransferConfig | None = None, target_system: int | None = None,
                source_system: int = 255, source_component: int = 190,
                request_capabilities: bool = True,
                telemetry: Sequence[StreamRequest] | None = TELEMETRY_STREAMS,
                first_request_wait_s: float = 0.0, pump: bool = False) -> Vehicle:
        """Open ``url`` (pymavlink syntax), wait for the vehicle's HEARTBEAT, ask for its capabilities
        and for ``telemetry`` (None: ask for nothing; see :class:`TelemetryRequests`).

        The telemetry requests run on their own thread; connect waits at most ``first_request_wait_s``
        for their first round (by default not at all: an interval set meanwhile through
        :meth:`command_result` wins over the round's either way). ``pump``: see
        :meth:`MavConnection.open`. Raises ConfigError (bad URL),
        LinkError (cannot open) or LinkTimeout (no vehicle in time).
        """
        conn = MavConnection.open(url, baud=baud, signing_key=signing_key, timeout_s=timeout_s,
                                  target_system=target_system, source_system=source_system,
                                  source_component=source_component, pump=pump)
        try:
            vehicle = cls(conn, config=config)
            if request_capabilities:
                vehicle._request_capabilities()
            if telemetry is not None:
                vehicle.request_telemetry(telemetry, wait_s=first_request_wait_s)
        except BaseException:
            conn.close()
            raise
        return vehicle

    def request_telemetry(self, streams: Sequence[StreamRequest] = TELEMETRY_STREAMS, *,
                          wait_s: float = 0.0) -> TelemetryRequests:
        """Start asking for ``streams`` (and home), now and after every link drop or reboot; wait up to
        ``wait_s`` for the first round of answers. Idempotent."""
        if self.requests is None:
            self.requests = TelemetryRequests(self, streams).start()
        if wait_s > 0:
            self.requests.first_round.wait(wait_s)
        return self.requests

    def close(self) -> None:
        if self.requests is not None:
            self.requests.close(join_s=0.0)
        self.telemetry.close()
        self.conn.close()  # ends a request in flight (its drive() sees the closed link)
        if self.requests is not None:
            self.requests.close()

    def __enter__(self) -> Vehicle:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    @property
    def flavour(self) -> Flavour:
        """ARDUPILOT or PX4 (a generic MAVLink autopilot is driven as PX4); equal to its name."""
        return flavour_of(self.identity)

    def _planned_home(self) -> Any:
        home = self.telemetry.home
        if home is None:
            return None
        from uavnav.mission import HomePosition

        return HomePosition(home.lat_deg, home.lon_deg, home.alt_m)

    def _request_capabilities(self) -> None:
        """AUTOPILOT_VERSION via REQUEST_MESSAGE; its round trip also seeds the transfer timers."""
        got: list[Any] = []
        sub = self.conn.subscribe(
            lambda m: got.append(m) if m.get_srcSystem() == self.identity.system_id else None,
            ("AUTOPILOT_VERSION",))
        try:
            t0 = time.monotonic()
            machine = CommandMachine(self.conn.send, MAV.MAV_CMD_REQUEST_MESSAGE,
                                     (MAV.MAVLINK_MSG_ID_AUTOPILOT_VERSION,), **self.missions._kw())
            result = drive(self.conn, machine)
            if result == MAV.MAV_RESULT_ACCEPTED:
                if machine.confirmation == 0:  # Karn: a resent command's round trip is ambiguous
                    self.missions.rtt.sample(time.monotonic() - t0)
                deadline = time.monotonic() + 1.0
                while not got and time.monotonic() < deadline:
                    time.sleep(0.005)
                if got:
                    self.capabilities = int(got[0].capabilities)
        except LinkTimeout:
            log.info("vehicle on %s did not answer REQUEST_MESSAGE(AUTOPILOT_VERSION)", self.conn.url)
        finally:
            sub.close()

    # ------------------------------------------------------------------ commands
    def command_result(self, command: int, *params: float, use_int: bool = False,
                       frame: int = MAV.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT, remember: bool = True) -> int:
        """Send a command (COMMAND_LONG, or COMMAND_INT with ``use_int``) with retries; its MAV_RESULT.

        An accepted SET_MESSAGE_INTERVAL is remembered (unless ``remember=False``) and asked for again
        after a link drop or a reboot, as the vehicle then forgets it.
        """
        requests = self.requests
        if command == MAV.MAV_CMD_SET_MESSAGE_INTERVAL and remember and requests is not None and params:
            with requests.lock:  # after any round in flight, so this wish is the one the vehicle keeps
                result = self._command_result(command, params, use_int, frame)
                if result == MAV.MAV_RESULT_ACCEPTED:
                    requests.remember(int(params[0]), params[1] if len(params) > 1 else 0.0)
                return result
        return self._command_result(command, params, use_int, frame)

    def _command_result(self, command: int, params: Sequence[float], use_int: bool, frame: int) -> int:
        machine = CommandMachine(self.conn.send, command, tuple(params), use_int=use_int, frame=frame,
                                 **self.missions._kw())
        return int(drive(self.conn, machine))

    def command(self, command: int, *params: float, use_int: bool = False,
                frame: int = MAV.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT, what: str | None = None) -> None:
        """Like :meth:`command_result` but raises CommandRejected unless ACCEPTED, naming the reason the
        vehicle gave in a STATUSTEXT right after (e.g. "Arm: Need Position Estimate")."""
        since = time.monotonic()
        result = self.command_result(command, *params, use_int=use_int, frame=frame)
        if result != MAV.MAV_RESULT_ACCEPTED:
            self._refused(command, result, what, since)

    def _refused(self, command: int, result: int, what: str | None, since: float) -> None:
        # the explanation follows the ACK: the real PX4 at speed 1 sent it up to ~0.3 s later
        def explained(t: Telemetry) -> bool:
            return any(st.received_s >= since for st in t.statustexts)

        with contextlib.suppress(LinkTimeout):
            self.telemetry.wait_for(explained, 0.5, "a STATUSTEXT")
        time.sleep(0.05)  # and a long text's next chunk
        texts = [s.text for s in list(self.telemetry.statustexts) if s.received_s >= since]
        why = f": {texts[-1]}" if texts else ""
        raise CommandRejected(command, result, f"vehicle refused {what or f'command {command}'}: "
                                               f"{mav_result_name(result)}{why}")

    def arm(self, *, force: bool = False, timeout_s: float = 5.0) -> None:
        self.command(MAV.MAV_CMD_COMPONENT_ARM_DISARM, 1, FORCE_ARM_MAGIC if force else 0, what="arming")
        self.telemetry.wait_for(lambda t: t.armed, timeout_s, "the vehicle to report armed")

    def disarm(self, *, force: bool = False, timeout_s: float = 5.0) -> None:
        self.command(MAV.MAV_CMD_COMPONENT_ARM_DISARM, 0, FORCE_ARM_MAGIC if force else 0, what="disarming")
        self.telemetry.wait_for(lambda t: not t.armed, timeout_s, "the vehicle to report disarmed")

    def set_mode(self, name: str, *, timeout_s: float = 5.0) -> None:
        """Switch to mode ``name`` (flavour names or the aliases GUIDED / AUTO / HOLD / RTL / LAND) and wait
        for the HEARTBEAT to show it. Uses DO_SET_MODE; falls back to SET_MODE if that is unsupported."""
        custom, params = mode_number(self.flavour, name)
        if self.telemetry.custom_mode == custom:
            return
        since = time.monotonic()
        result = self.command_result(MAV.MAV_CMD_DO_SET_MODE, *params)
        if result == MAV.MAV_RESULT_UNSUPPORTED:
            self.conn.send(MAV.MAVLink_set_mode_message(self.identity.system_id,
                                                        MAV.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, custom))
        elif result != MAV.MAV_RESULT_ACCEPTED:
            self._refused(MAV.MAV_CMD_DO_SET_MODE, result, f"mode {name}", since)
        self.telemetry.wait_for(lambda t: t.custom_mode == custom, timeout_s, f"mode {name}")

    @property
    def mode(self) -> str | None:
        cm = self.telemetry.custom_mode
        return None if cm is None else mode_name(self.flavour, cm)

    @property
    def armed(self) -> bool:
        return self.telemetry.armed

    def wait_ready(self, timeout_s: float = 30.0) -> None:
        """Wait for a 3D GPS fix, a home position (what ArduPilot's missions need) and, where the vehicle
        reports them, its pre-arm verdict (SYS_STATUS) and EKF position (EKF_STATUS_REPORT): ArduCopter
        has home seconds before its position estimate allows arming ("Arm: Need Position Estimate")."""
        requests = self.requests

        def ready(t: Telemetry) -> bool:
            if t.gps_fix_type < 3 or t.home is None:
                return False
            if t.prearm_ok is False or t.position_estimate_ok is False:
                return False
            if requests is None:
                return True
            if not requests.first_round.is_set():
                return False  # what the vehicle will report is not known yet
            ekf_asked = requests.results.get(MAV.MAVLINK_MSG_ID_EKF_STATUS_REPORT) == MAV.MAV_RESULT_ACCEPTED
            # the verdicts are on their way when they were asked for
            return t.sys_status_seen and (t.ekf_flags is not None or not ekf_asked)

        try:
            self.telemetry.wait_for(ready, timeout_s, "a GPS fix, a home position and the pre-arm checks")
        except LinkTimeout as exc:
            raise LinkTimeout(f"{exc}: {self._not_ready_why()}") from None

    def _not_ready_why(self) -> str:
        """What ``wait_ready`` still waits for, and the vehicle's own last warning: a vehicle that refuses
        to arm ("Preflight Fail: vertical velocity unstable") is not a lost link."""
        t = self.telemetry
        with t._cond:
            missing = [why for bad, why in (
                (t.gps_fix_type < 3, f"no 3D GPS fix (fix type {t.gps_fix_type})"),
                (t.home is None, "no home position"),
                (t.prearm_ok is False, "its pre-arm checks fail"),
                (t.position_estimate_ok is False, "no EKF position estimate"),
                (not t.sys_status_seen, "no SYS_STATUS")) if bad]
            warnings = [st.text for st in t.statustexts if st.severity <= MAV.MAV_SEVERITY_WARNING]
        said = f'; it last said "{warnings[-1]}"' if warnings else ""
        return (", ".join(missing) or "its first telemetry round unanswered") + said

    def takeoff(self, alt_m: float, *, wait: bool = True, timeout_s: float = 60.0,
                tolerance_m: float = 0.5) -> None:
        """Arm if needed and climb to ``alt_m`` above home. ArduPilot: GUIDED, arm, NAV_TAKEOFF(param7
        relative); PX4: arm, NAV_TAKEOFF(param7 AMSL)."""
        if not (alt_m > 0 and math.isfinite(alt_m)):
            raise ConfigError(f"takeoff altitude must be > 0 m, got {alt_m}", field="alt_m")
        if self.flavour is Flavour.ARDUPILOT:
            self.set_mode("GUIDED")
            if not self.armed:
                self.arm()
            self.command(MAV.MAV_CMD_NAV_TAKEOFF, 0, 0, 0, math.nan, math.nan, math.nan, alt_m,
                         what="takeoff")
        else:
            home = self.telemetry.home
            if home is None:
                raise LinkError("PX4 takeoff needs the home altitude (NAV_TAKEOFF param7 is AMSL); "
                                "no HOME_POSITION yet: call wait_ready() first")
            if not self.armed:
                self.arm()
            self.command(MAV.MAV_CMD_NAV_TAKEOFF, math.nan, 0, 0, math.nan, math.nan, math.nan,
                         home.alt_m + alt_m, what="takeoff")
        if wait:
            self.telemetry.wait_for(
                lambda t: t.position is not None and t.position.rel_alt_m >= alt_m - tolerance_m,
                timeout_s, f"the climb to {alt_m:g} m")

    def start_mission(self, *, first_seq: int = 0, retry_s: float = 3.0,
                      pause: Callable[[float], None] = time.sleep) -> None:
        """Fly the uploaded mission from ``first_seq`` (0: its first item). PX4: MISSION_START from that
        item (it arms and switches to AUTO.MISSION). ArduPilot: arm in GUIDED if needed, make the item
        current, then MISSION_START, which selects AUTO.

        ArduCopter denies MISSION_START's first/last item and resumes where its mission index stands, and
        a new upload keeps that index: a mission replaced after the old one had reached item 6 would be
        flown from the vehicle straight to the new item 6. So the item is set first, explicitly.

        PX4's commander takes MISSION_START only once its navigator has checked the new mission
        (``auto_mission_available``); straight after an upload it can still answer DENIED, "Mission start
        denied! No valid mission" (seen on the real PX4 at speed-up 10). So on PX4 a DENIED, and on any
        vehicle a TEMPORARILY_REJECTED, is asked again every 0.2 s (``pause``) for up to ``retry_s``.
        """
        if self.flavour is Flavour.ARDUPILOT:
            if not self.armed:
                self.set_mode("GUIDED")
                self.arm()
            self.set_current(max(first_seq, 1))
            first_seq = 0
        again = {MAV.MAV_RESULT_TEMPORARILY_REJECTED}
        if self.flavour is Flavour.PX4:
            again.add(MAV.MAV_RESULT_DENIED)
        deadline = time.monotonic() + retry_s
        while True:
            try:
                self.command(MAV.MAV_CMD_MISSION_START, first_seq, 0, what="mission start")
                break
            except CommandRejected as exc:
                if exc.result not in again or time.monotonic() + START_RETRY_S > deadline:
                    raise
                log.info("mission start refused (%s); asking again", exc)
                pause(START_RETRY_S)
        expected, _ = mode_number(self.flavour, "AUTO")
        self.telemetry.wait_for(lambda t: t.custom_mode == expected, 5.0, "the mission mode")

    def reposition(self, lat_deg: float, lon_deg: float, alt_m: float, *, speed_m_s: float | None = None,
                   method: str = "auto") -> None:
        """Fly to a point (``alt_m`` above home) now, for fast replanning.

        ``method``: ``"setpoint"`` SET_POSITION_TARGET_GLOBAL_INT (position-only type_mask; needs GUIDED;
        no acknowledgement exists for it), ``"command"`` MAV_CMD_DO_REPOSITION as COMMAND_INT (degE7,
        switches mode itself), ``"auto"`` the flavour's usual one (ArduPilot setpoint, PX4 command).
        """
        for name, v, lo, hi in (("lat_deg", lat_deg, -90, 90), ("lon_deg", lon_deg, -180, 180)):
            if not (math.isfinite(v) and lo <= v <= hi):
                raise ConfigError(f"{name} {v} out of range [{lo}, {hi}]", field=name)
        if not math.isfinite(alt_m):
            raise ConfigError(f"alt_m must be finite, got {alt_m}", field="alt_m")
        if method == "auto":
            method = "setpoint" if self.flavour is Flavour.ARDUPILOT else "command"
        if method == "setpoint":
            if self.flavour is Flavour.ARDUPILOT:
                self.set_mode("GUIDED")
            boot_ms = self.telemetry.position.time_boot_ms if self.telemetry.position else 0
            self.conn.send(MAV.MAVLink_set_position_target_global_int_message(
                boot_ms, self.identity.system_id, self.identity.component_id,
                MAV.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT, POSITION_ONLY_TYPE_MASK,
                round(lat_deg * 1e7), round(lon_deg * 1e7), alt_m, 0, 0, 0, 0, 0, 0, 0, 0))
            if speed_m_s is not None:
                self.command(MAV.MAV_CMD_DO_CHANGE_SPEED, 1, speed_m_s, -1, what="speed change")
        elif method == "command":
            frame, alt = MAV.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT, alt_m
            if self.flavour is Flavour.PX4:
                # PX4's navigator takes DO_REPOSITION's param7 as AMSL whatever the frame says
                # (navigator_main.cpp: rep->current.alt = cmd.param7): a height above home sent as it
                # is would fly the vehicle into the ground. So it goes out AMSL, in the frame that says so.
                frame, alt = MAV.MAV_FRAME_GLOBAL_INT, self._home_amsl_m() + alt_m
            self.command(MAV.MAV_CMD_DO_REPOSITION, -1 if speed_m_s is None else speed_m_s,
                         MAV.MAV_DO_REPOSITION_FLAGS_CHANGE_MODE, 0, math.nan, lat_deg, lon_deg, alt,
                         use_int=True, frame=frame, what="reposition")
        else:
            raise ConfigError(f"unknown reposition method {method!r}", field="method",
                              expected="auto, setpoint or command")

    def return_to_launch(self) -> None:
        self.command(MAV.MAV_CMD_NAV_RETURN_TO_LAUNCH, what="return to launch")

    def land(self) -> None:
        self.command(MAV.MAV_CMD_NAV_LAND, 0, 0, 0, math.nan, math.nan, math.nan, math.nan, what="land")

    # ------------------------------------------------------------------ telemetry views
    def position(self, *, timeout_s: float = 2.0) -> Position:
        """The latest GLOBAL_POSITION_INT (waits up to ``timeout_s`` for the first one)."""
        self.telemetry.wait_for(lambda t: t.position is not None, timeout_s, "a GLOBAL_POSITION_INT")
        assert self.telemetry.position is not None
        return self.telemetry.position

    def _home_amsl_m(self) -> float:
        """Home's altitude AMSL: HOME_POSITION, else the newest report's altitude less its height."""
        home, pos = self.telemetry.home, self.telemetry.position
        if home is not None:
            return home.alt_m
        if pos is not None:
            return pos.alt_m - pos.rel_alt_m
        raise VehicleNotReady("no home position or position report yet: cannot give PX4 an AMSL altitude")

    def home(self, *, timeout_s: float = 2.0) -> Home:
        self.telemetry.wait_for(lambda t: t.home is not None, timeout_s, "a HOME_POSITION")
        assert self.telemetry.home is not None
        return self.telemetry.home

    def mission_progress(self) -> MissionProgress:
        t = self.telemetry
        with t._cond:
            return MissionProgress(t.current_seq if t.current_seq is not None else -1, t.mission_total,
                                   t.mission_state, t.reached[-1] if t.reached else None)

    def wait_item_reached(self, seq: int, *, timeout_s: float = 60.0) -> None:
        """Block until MISSION_ITEM_REACHED(seq) has been seen (now or earlier on this connection)."""
        self.telemetry.wait_for(lambda t: seq in t.reached, timeout_s, f"MISSION_ITEM_REACHED({seq})")

    def statustexts(self) -> list[StatusText]:
        with self.telemetry._cond:
            return list(self.telemetry.statustexts)

    # ------------------------------------------------------------------ missions
    def upload_mission(self, mission: Any, *, verify: bool = True, progress: PlanProgress | None = None,
                       wait_ready_s: float = 0.0, skip_unchanged: bool = False,
                       mission_types: Sequence[int] | None = None, read_back: bool = False
                       ) -> PlanUploadReport:
        """Upload a :class:`~uavnav.mission.Mission` (converted to this vehicle's flavour if needed) and,
        unless ``verify=False``, verify it: by read-back, or by PX4's plan id unless ``read_back``; see
        :meth:`PlanTransfer.upload_mission`."""
        return self.plans.upload_mission(mission, verify=verify, progress=progress,
                                         wait_ready_s=wait_ready_s, skip_unchanged=skip_unchanged,
                                         mission_types=mission_types, read_back=read_back)

    def download_mission(self, *, mission_types: Sequence[int] = (MISSION_TYPE_MISSION,),
                         progress: PlanProgress | None = None) -> Any:
        return self.plans.download_mission(mission_types=mission_types, progress=progress)

    def clear_mission(self, mission_type: int = MISSION_TYPE_MISSION) -> None:
        self.missions.clear(mission_type)

    def set_current(self, seq: int, *, reset_jumps: bool = False) -> None:
        self.missions.set_current(seq, reset_jumps=reset_jumps)
