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
import time
from collections.abc import Callable, Sequence
from typing import Any

from uavnav.errors import CommandRejected, ConfigError, LinkError, LinkTimeout, VehicleNotReady
from uavnav.link.client import MissionClient
from uavnav.link.command import CommandMachine, mav_result_name
from uavnav.link.connection import MAV, MavConnection, VehicleIdentity
from uavnav.link.fleet import SystemLink, attach_link, open_system
from uavnav.link.machine import TransferConfig, drive
from uavnav.link.modes import (
    ARDUPILOT_ALIASES,
    ARDUPILOT_COPTER_MODES,
    PX4_ALIASES,
    PX4_AUTO_SUB,
    PX4_MAIN,
    as_flavour,
    flavour_of,
    mode_name,
    mode_number,
    px4_custom_mode,
)
from uavnav.link.plan import PlanProgress, PlanTransfer, PlanUploadReport
from uavnav.link.streams import LEGACY_STREAMS, TELEMETRY_STREAMS, StreamRequest, TelemetryRequests
from uavnav.link.telemetry import (
    Home,
    MissionProgress,
    Position,
    StatusText,
    Telemetry,
    TelemetrySnapshot,
    VehicleEvent,
)
from uavnav.mission.items import MISSION_TYPE_MISSION
from uavnav.mission.mission import Flavour

__all__ = [
    "ARDUPILOT_ALIASES",
    "ARDUPILOT_COPTER_MODES",
    "FORCE_ARM_MAGIC",
    "LEGACY_STREAMS",
    "MAV",
    "POSITION_ONLY_TYPE_MASK",
    "PX4_ALIASES",
    "PX4_AUTO_SUB",
    "PX4_MAIN",
    "TELEMETRY_STREAMS",
    "Flavour",
    "Home",
    "MissionProgress",
    "Position",
    "StatusText",
    "StreamRequest",
    "Telemetry",
    "TelemetryRequests",
    "TelemetrySnapshot",
    "Vehicle",
    "VehicleEvent",
    "VehicleIdentity",
    "as_flavour",
    "flavour_of",
    "mav_result_name",
    "mode_name",
    "mode_number",
    "px4_custom_mode",
]

log = logging.getLogger(__name__)

START_RETRY_S = 0.2  # between two MISSION_STARTs refused for now

POSITION_ONLY_TYPE_MASK = 3576  # ignore velocity, acceleration, yaw, yaw rate: position setpoint only
FORCE_ARM_MAGIC = 21196         # MAV_CMD_COMPONENT_ARM_DISARM param2 that skips pre-arm checks


class Vehicle:
    """One connected autopilot. Build with :meth:`connect`; close it (or use ``with``)."""

    def __init__(self, conn: MavConnection | SystemLink, *, config: TransferConfig | None = None) -> None:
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
                first_request_wait_s: float = 0.0, pump: bool = False,
                system_id: int | None = None) -> Vehicle:
        """Open ``url`` (pymavlink syntax), wait for the vehicle's HEARTBEAT, ask for its capabilities
        and for ``telemetry`` (None: ask for nothing; see :class:`TelemetryRequests`).

        The telemetry requests run on their own thread; connect waits at most ``first_request_wait_s``
        for their first round (by default not at all: an interval set meanwhile through
        :meth:`command_result` wins over the round's either way). ``pump``: see
        :meth:`MavConnection.open`. ``system_id``: vehicle ``system_id`` of a link that carries several;
        Vehicles of one URL then share this process's one link of it (:mod:`uavnav.link.fleet`), closed
        with the last of them. Raises ConfigError (bad URL), LinkError (cannot open), LinkTimeout (no
        vehicle in time) or DuplicateSystemId (two vehicles answer to ``system_id``).
        """
        if system_id is not None:
            link: Any = open_system(url, system_id, timeout_s=timeout_s, baud=baud, signing_key=signing_key,
                                    source_system=source_system, source_component=source_component, pump=pump)
        else:
            link = MavConnection.open(url, baud=baud, signing_key=signing_key, timeout_s=timeout_s,
                                      target_system=target_system, source_system=source_system,
                                      source_component=source_component, pump=pump)
        return cls._started(link, config, request_capabilities, telemetry, first_request_wait_s)

    @classmethod
    def attach(cls, conn: MavConnection, system_id: int, *, timeout_s: float = 10.0,
               config: TransferConfig | None = None, request_capabilities: bool = True,
               telemetry: Sequence[StreamRequest] | None = TELEMETRY_STREAMS,
               first_request_wait_s: float = 0.0) -> Vehicle:
        """Vehicle ``system_id`` of ``conn``, a link carrying several (a :class:`FleetConnection`): it hears
        only its own messages and sends only to its own system. Closing it detaches it; the link stays
        open for the others. Raises LinkTimeout (no HEARTBEAT from it) or DuplicateSystemId."""
        link = attach_link(conn, system_id, timeout_s)
        return cls._started(link, config, request_capabilities, telemetry, first_request_wait_s)

    @classmethod
    def _started(cls, link: Any, config: TransferConfig | None, request_capabilities: bool,
                 telemetry: Sequence[StreamRequest] | None, first_request_wait_s: float) -> Vehicle:
        try:
            vehicle = cls(link, config=config)
            if request_capabilities:
                vehicle._request_capabilities()
            if telemetry is not None:
                vehicle.request_telemetry(telemetry, wait_s=first_request_wait_s)
        except BaseException:
            link.close()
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
        before = getattr(self.conn, "before_command", None)  # a fleet's link: no arming while in doubt
        if before is not None:
            before(command, params)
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
        missing = [why for bad, why in (
            (t.gps_fix_type < 3, f"no 3D GPS fix (fix type {t.gps_fix_type})"),
            (t.home is None, "no home position"),
            (t.prearm_ok is False, "its pre-arm checks fail"),
            (t.position_estimate_ok is False, "no EKF position estimate"),
            (not t.sys_status_seen, "no SYS_STATUS")) if bad]
        warnings = [st.text for st in t.recent_statustexts() if st.severity <= MAV.MAV_SEVERITY_WARNING]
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
        return self.telemetry.progress()

    def wait_item_reached(self, seq: int, *, timeout_s: float = 60.0) -> None:
        """Block until MISSION_ITEM_REACHED(seq) has been seen (now or earlier on this connection)."""
        self.telemetry.wait_for(lambda t: seq in t.reached, timeout_s, f"MISSION_ITEM_REACHED({seq})")

    def statustexts(self) -> list[StatusText]:
        return self.telemetry.recent_statustexts()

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
