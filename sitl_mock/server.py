"""The mock autopilot: endpoints + vehicle + mission server + parameters + telemetry, in one loop.

One thread runs everything (select() on the sockets, fixed-step physics in simulated time, protocol
timers in wall time), so there are no locks and a run is deterministic given its inputs and seed.
:class:`MockServer` can run in the calling thread (``run()``, as ``python -m sitl_mock`` does) or in a
background thread (``start_thread()``), for in-process tests.
"""

from __future__ import annotations

import contextlib
import json
import logging
import math
import os
import select
import sys
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, TextIO

from pymavlink.dialects.v20 import ardupilotmega as mavlink

from .clock import SimClock
from .dialect import MissionCurrent
from .faults import FaultConfig
from .flavors import (
    AP_AUTO,
    AP_GUIDED,
    AP_LAND,
    AP_RTL,
    PX4_AUTO,
    PX4_AUTO_LAND,
    PX4_AUTO_LOITER,
    PX4_AUTO_MISSION,
    PX4_AUTO_RTL,
    PX4_AUTO_TAKEOFF,
    Behaviour,
    Flavor,
    get_flavor,
    px4_mode,
)
from .links import Endpoint, EndpointSpec, Link, _LinkFactory, gcs_url_for, mavsdk_url_for, open_endpoint
from .mission_server import TYPE_FENCE, TYPE_MISSION, TYPE_RALLY, MissionServer, Plan, WireItem
from .params import ParamTable
from .vehicle import Home, Vehicle

log = logging.getLogger("sitl_mock")

R = mavlink  # MAV_RESULT_* and friends
FORCE_MAGIC = 21196  # param2 of ARM_DISARM that forces it

# The messages the mock can stream. What a new link gets unasked is the flavour's
# (Flavor.unasked_rates_hz: nothing on ArduPilot, PX4's GCS-link rates); a GCS sets the rest per link
# with SET_MESSAGE_INTERVAL (both) or REQUEST_DATA_STREAM (ArduPilot).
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
# EKF_STATUS_REPORT flags as ArduCopter's EKF3 reports them before and after it uses GPS
EKF_FLAGS_NO_GPS = (
    mavlink.EKF_ATTITUDE
    | mavlink.EKF_VELOCITY_HORIZ
    | mavlink.EKF_VELOCITY_VERT
    | mavlink.EKF_POS_VERT_ABS
    | mavlink.EKF_CONST_POS_MODE
)
EKF_FLAGS_GPS = (
    mavlink.EKF_ATTITUDE
    | mavlink.EKF_VELOCITY_HORIZ
    | mavlink.EKF_VELOCITY_VERT
    | mavlink.EKF_POS_HORIZ_REL
    | mavlink.EKF_POS_HORIZ_ABS
    | mavlink.EKF_POS_VERT_ABS
    | mavlink.EKF_PRED_POS_HORIZ_REL
    | mavlink.EKF_PRED_POS_HORIZ_ABS
)
MAX_INTERVAL_US = 60_000_000  # ArduPilot clamps longer intervals to a minute
MAV_CMD_SIM_STEP = mavlink.MAV_CMD_USER_1
"""Lockstep stepping (COMMAND_LONG/INT, the first user-defined command id, 31010): param1 = simulated
time in seconds since boot to run to. See :meth:`MockServer._cmd_sim_step` and ``sitl_mock.clock``."""
MISSION_COMPIDS = (0, mavlink.MAV_COMP_ID_MISSIONPLANNER)


# PX4 takes a command addressed to all systems (target 0) only for these (its evaluate_target_ok).
_PX4_BROADCAST_COMMANDS = frozenset({mavlink.MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES,
                                     mavlink.MAV_CMD_REQUEST_PROTOCOL_VERSION})


@dataclass
class MockConfig:
    flavor: str = "ardupilot"
    endpoints: list[str] = field(default_factory=list)  # empty: the flavour's SITL defaults
    speedup: float = 1.0
    home: tuple[float, float, float] = (47.397742, 8.545594, 488.0)  # PX4 SITL's default home
    sysid: int = 1
    compid: int = mavlink.MAV_COMP_ID_AUTOPILOT1
    gps_fix_delay_s: float = 2.0  # simulated seconds until GPS fix and home
    capacity: int | None = None  # mission items; None: the flavour's (ArduCopter 650, PX4 10000)
    fence_capacity: int = 100
    rally_capacity: int = 20
    faults: FaultConfig = field(default_factory=FaultConfig)
    signing_key: bytes | None = None
    record: str | None = None
    record_period_s: float = 0.2  # simulated seconds between record lines
    upload_timeout_s: float | None = None  # None: the flavour's (ArduPilot 8 s, PX4 5 s), wall time
    upload_retry_s: float | None = None
    parent_pid: int | None = None  # exit when this process is gone (no orphaned mocks after a killed test)
    max_stream_wall_hz: float = 25.0  # no stream faster than this in wall time, whatever the speedup
    heartbeat_wall_hz: float = 1.0
    lockstep: bool = False  # simulated time passes only on MAV_CMD_SIM_STEP (see sitl_mock.clock)
    peer_idle_s: float = 30.0  # a UDP peer silent this long (wall s) is forgotten
    max_peers: int = 16  # links per endpoint (UDP peers, TCP clients); the real firmwares serve one per port


class Recorder:
    """The vehicle's true state as JSON lines (sim time, position, mode, armed, seq) and events."""

    def __init__(self, path: str, period_s: float) -> None:
        self._f: TextIO = Path(path).open("w", buffering=1)  # noqa: SIM115 - lives as long as the mock
        self.period_s = period_s
        self._next_s = 0.0

    def tick(self, v: Vehicle) -> None:
        if v.sim_s + 1e-9 >= self._next_s:
            self._next_s = v.sim_s + self.period_s
            self.write(v.snapshot())

    def event(self, sim_s: float, kind: str, data: dict[str, Any]) -> None:
        self.write({"t_s": round(sim_s, 3), "event": kind, **data})

    def write(self, obj: dict[str, Any]) -> None:
        if not self._f.closed:
            self._f.write(json.dumps(obj) + "\n")

    def close(self) -> None:
        self._f.close()


class MockServer:
    def __init__(self, config: MockConfig) -> None:
        self.cfg = config
        self.flavor: Flavor = get_flavor(config.flavor)
        self.clock = SimClock(config.speedup, lockstep=config.lockstep)
        self.params = ParamTable(self.flavor.name, config.sysid)
        lat, lon, alt = config.home
        self.vehicle = Vehicle(
            self.flavor,
            self.params,
            Home(lat, lon, alt),
            events=self._on_vehicle_event,
            gps_fix_delay_s=config.gps_fix_delay_s,
        )
        self.missions = MissionServer(
            self.flavor,
            self._send,
            capacity=self.flavor.capacity if config.capacity is None else config.capacity,
            fence_capacity=config.fence_capacity,
            rally_capacity=config.rally_capacity,
            home_item=self._home_item,
            on_commit=self._on_commit,
            statustext=self.statustext,
            current_seq=lambda: self.vehicle.seq,
            upload_timeout_s=config.upload_timeout_s,
            upload_retry_s=config.upload_retry_s,
            sysid=config.sysid,
            compid=config.compid,
        )
        self.links: list[Link] = []
        self.endpoints: list[Endpoint] = []
        self.recorder = Recorder(config.record, config.record_period_s) if config.record else None
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None
        self._last_heartbeat_wall: dict[int, float] = {}
        self._heartbeat_off: set[int] = set()  # links that set HEARTBEAT's interval to -1 (ArduPilot)
        self._data_stream_hz: dict[int, dict[str, float]] = {}  # link -> REQUEST_DATA_STREAM rates
        self._next_timesync_s = self.flavor.timesync_period_s
        self._last_setpoint_wall = -math.inf
        self._next_stream_due_s = 0.0
        self.commands_handled: dict[int, int] = {}
        self.errors = 0
        self._handlers: dict[str, Callable[[Link, Any, float], None]] = {
            "HEARTBEAT": lambda link, m, now: None,
            "PARAM_REQUEST_LIST": self._param_request_list,
            "PARAM_REQUEST_READ": self._param_request_read,
            "PARAM_SET": self._param_set,
            "COMMAND_LONG": self._command_long,
            "COMMAND_INT": self._command_int,
            "SET_MODE": self._set_mode_msg,
            "MISSION_COUNT": self._mission(self.missions.handle_count),
            "MISSION_ITEM_INT": self._mission(lambda lk, m, now: self.missions.handle_item(lk, m, now, True)),
            "MISSION_ITEM": self._mission(lambda lk, m, now: self.missions.handle_item(lk, m, now, False)),
            "MISSION_REQUEST_LIST": self._mission(self.missions.handle_request_list),
            "MISSION_REQUEST_INT": self._mission(
                lambda lk, m, now: self.missions.handle_request(lk, m, now, True)
            ),
            "MISSION_REQUEST": self._mission(
                lambda lk, m, now: self.missions.handle_request(lk, m, now, False)
            ),
            "MISSION_ACK": self._mission(self.missions.handle_ack),
            "MISSION_CLEAR_ALL": self._mission(self.missions.handle_clear_all),
            "MISSION_WRITE_PARTIAL_LIST": self._mission(self.missions.handle_write_partial),
            "MISSION_SET_CURRENT": self._mission(self._mission_set_current),
            "SET_POSITION_TARGET_GLOBAL_INT": self._set_position_target_global_int,
            "REQUEST_DATA_STREAM": self._request_data_stream,
            "TIMESYNC": self._timesync,
        }

    # ================================================================ lifecycle
    def open(self) -> list[str]:
        """Bind every endpoint; returns their actual URLs (ports resolved)."""
        factory = _LinkFactory(
            self.cfg.sysid,
            self.cfg.compid,
            self.cfg.faults,
            self.cfg.signing_key,
            on_new=self._on_new_link,
            on_closed=self._on_closed_link,
            flavor="px4" if self.flavor.is_px4 else "ardupilot",
            peer_idle_s=self.cfg.peer_idle_s,
            max_peers=self.cfg.max_peers,
        )
        urls = self.cfg.endpoints or list(self.flavor.default_endpoints)
        for url in urls:
            self.endpoints.append(open_endpoint(EndpointSpec.parse(url), factory))
        return self.actual_urls()

    def actual_urls(self) -> list[str]:
        return [ep.actual_url() for ep in self.endpoints]

    def gcs_urls(self) -> list[str]:
        return [gcs_url_for(u) for u in self.actual_urls()]

    def mavsdk_urls(self) -> list[str]:
        return [mavsdk_url_for(u) for u in self.actual_urls()]

    def stop(self) -> None:
        self._stop.set()
        if self._thread is not None and self._thread is not threading.current_thread():
            self._thread.join(timeout=5.0)

    def start_thread(self) -> MockServer:
        """Open the endpoints and run the loop in a daemon thread (in-process API)."""
        if not self.endpoints:
            self.open()
        self._thread = threading.Thread(target=self.run, name="sitl_mock", daemon=True)
        self._thread.start()
        return self

    def __enter__(self) -> MockServer:
        return self.start_thread()

    def __exit__(self, *exc: object) -> None:
        self.stop()

    def close(self) -> None:
        for ep in self.endpoints:
            with contextlib.suppress(OSError):
                ep.close()
        if self.recorder:
            self.recorder.close()

    def stats(self) -> dict[str, Any]:
        return {
            "sim_s": round(self.clock.sim_s, 3),
            "links": [
                {
                    "name": lk.name,
                    "rx": lk.rx_messages,
                    "tx": lk.tx_messages,
                    "bad_frames": lk.bad_frames,
                    "faults_in": lk.in_faults.stats.as_dict(),
                    "faults_out": lk.out_faults.stats.as_dict(),
                    "signing": dict(lk.signing_counts),
                }
                for lk in self.links
            ],
            "mission": dict(self.missions.stats),
            "errors": self.errors,
        }

    # ================================================================ the loop
    def run(self) -> None:
        if not self.endpoints:
            self.open()
        next_parent_check = 0.0
        try:
            while not self._stop.is_set():
                now = time.monotonic()
                self._run_steps(self.clock.steps_due(max_steps=400), now)
                if now >= next_parent_check:
                    next_parent_check = now + 1.0
                    for ep in self.endpoints:
                        ep.expire(now)
                    if self.cfg.parent_pid is not None and os.getppid() != self.cfg.parent_pid:
                        log.warning("parent %d is gone: stopping", self.cfg.parent_pid)
                        break
                self.missions.update(now)
                self._telemetry(now)
                for link in list(self.links):
                    link.flush_due(now)
                    for m in link.in_faults.due(now):
                        self._dispatch(link, m, now)
                for ep in self.endpoints:
                    flush = getattr(ep, "flush", None)
                    if flush is not None:
                        flush()
                # wake for I/O at once, otherwise every 20 ms wall: physics then runs the steps that fell
                # due as one batch (cheap when idle at a high speedup; telemetry is capped in wall time)
                timeout = 0.0 if self.clock.wall_until_next_step() <= 0.0 else 0.02
                socks = [s for ep in self.endpoints for s in ep.fileobjs()]
                try:
                    readable, _, _ = select.select(socks, [], [], timeout)
                except (OSError, ValueError):
                    readable = []
                    time.sleep(timeout)
                now = time.monotonic()
                for sock in readable:
                    for ep in self.endpoints:
                        if sock in ep.fileobjs():
                            for link, data in ep.on_readable(sock, now):
                                self._receive(link, data, now)
                            break
        finally:
            self.close()

    def _run_steps(self, n: int, now: float) -> None:
        """``n`` fixed physics steps, each stream sent at the step it falls due (so a message carries
        the state and time_boot_ms of that step, not of the end of a batch)."""
        dt = self.clock.step_s
        for _ in range(n):
            self.vehicle.step(dt)
            self.clock.advance()
            if self.clock.sim_s >= self._next_stream_due_s:
                self._streams(now)
            if self.recorder:
                self.recorder.tick(self.vehicle)

    def _receive(self, link: Link, data: bytes, now: float) -> None:
        for m in link.parse(data):
            link.rx_messages += 1
            link.last_rx_wall = now
            for delivered in link.in_faults.push(m, m.get_type(), now):
                self._dispatch(link, delivered, now)

    def _dispatch(self, link: Link, m: Any, now: float) -> None:
        name = m.get_type()
        handler = self._handlers.get(name)
        if handler is None:
            return  # unknown or uninteresting message: ignored, as a vehicle does
        ts = getattr(m, "target_system", None)
        if ts is not None and ts not in (0, self.cfg.sysid):
            return
        tc = getattr(m, "target_component", None)
        allowed = (
            (0, self.cfg.compid, *MISSION_COMPIDS) if name.startswith("MISSION") else (0, self.cfg.compid)
        )
        if tc is not None and name != "SET_MODE" and tc not in allowed:
            return
        log.debug("rx %s", m)
        try:
            handler(link, m, now)
        except Exception:  # out-of-range fields, NaNs, anything: log it, keep flying
            self.errors += 1
            log.exception("error handling %s from %s", name, link.name)

    # ================================================================ sending
    def _send(self, link: Link, msg: Any) -> None:
        link.send(msg, time.monotonic())

    def broadcast(self, msg: Any) -> None:
        now = time.monotonic()
        for link in list(self.links):
            link.send(msg, now)

    def statustext(self, severity: int, text: str) -> None:
        self.broadcast(mavlink.MAVLink_statustext_message(severity, text.encode()[:50]))
        if self.recorder:
            self.recorder.event(self.clock.sim_s, "statustext", {"severity": severity, "text": text})

    def _on_new_link(self, link: Link) -> None:
        self.links.append(link)
        for name in STREAMABLE:
            hz = self.flavor.unasked_rates_hz.get(name, 0.0)
            link.streams[name] = [1.0 / hz if hz > 0 else 0.0, self.clock.sim_s, -math.inf]
        self._data_stream_hz[link.id] = {}
        log.info("new link %s", link.name)

    def _on_closed_link(self, link: Link) -> None:
        if link in self.links:
            self.links.remove(link)
        self._data_stream_hz.pop(link.id, None)
        self._heartbeat_off.discard(link.id)
        self._last_heartbeat_wall.pop(link.id, None)
        self.missions.drop_link(link.id)

    def _set_stream(self, link: Link, name: str, hz: float) -> None:
        st = link.streams[name]
        interval = 1.0 / hz if hz > 0 else 0.0
        if self.clock.lockstep and interval == st[0]:
            return  # asked again for the rate it has (a GCS's periodic re-request): keep its phase
        st[0] = interval
        st[1] = self.clock.sim_s

    # ================================================================ events
    def _on_vehicle_event(self, kind: str, **data: Any) -> None:
        v = self.vehicle
        if kind == "item_reached":
            self.broadcast(mavlink.MAVLink_mission_item_reached_message(data["seq"]))
        elif kind == "current_changed":
            self.broadcast(self._msg("MISSION_CURRENT"))
        elif kind == "home_set":
            self.broadcast(self._msg("HOME_POSITION"))
            if not self.flavor.is_px4:
                self.statustext(mavlink.MAV_SEVERITY_INFO, "EKF3 IMU0 is using GPS")
        elif kind == "text":
            self.statustext(data["severity"], data["text"])
        elif kind in ("mode_changed", "armed_changed"):
            for link in self.links:  # a real autopilot's next heartbeat shows it; send it now
                self._last_heartbeat_wall[link.id] = -math.inf
        if self.recorder and kind != "text":
            if kind == "mode_changed":
                data = {**data, "mode_name": self.flavor.mode_name(data["mode"])}
            self.recorder.event(v.sim_s, kind, data)

    def _on_commit(self, mission_type: int, plan: Plan) -> None:
        if mission_type == TYPE_MISSION:
            self.vehicle.load_mission(plan.items)
            if not self.flavor.is_px4:
                self.params.set_internal("MIS_TOTAL", max(len(plan.items) - 1, 0))
            self.broadcast(self._msg("MISSION_CURRENT"))
        if self.recorder:
            self.recorder.event(
                self.clock.sim_s,
                "plan_committed",
                {"mission_type": mission_type, "count": len(plan.items), "opaque_id": plan.opaque_id},
            )

    def _home_item(self) -> WireItem | None:
        h = self.vehicle.home
        if h is None:
            return None
        return WireItem(
            seq=0,
            frame=mavlink.MAV_FRAME_GLOBAL,
            command=mavlink.MAV_CMD_NAV_WAYPOINT,
            x=round(h.lat_deg * 1e7),
            y=round(h.lon_deg * 1e7),
            z=h.alt_m,
        )

    # ================================================================ telemetry
    def _telemetry(self, now: float) -> None:
        """Heartbeats (1 Hz wall) and the streams (simulated-time rates, capped in wall time)."""
        hb_period = 1.0 / self.cfg.heartbeat_wall_hz
        heartbeat = None
        for link in list(self.links):
            if link.id in self._heartbeat_off:
                continue
            if now - self._last_heartbeat_wall.get(link.id, -math.inf) >= hb_period:
                heartbeat = heartbeat or self._msg("HEARTBEAT")
                link.send(heartbeat, now)
                self._last_heartbeat_wall[link.id] = now
        period = self.flavor.timesync_period_s
        if period > 0 and self.clock.sim_s >= self._next_timesync_s:
            # ArduPilot asks every GCS for a time sync now and then (ts1: its clock in ns, tc1 = 0)
            self._next_timesync_s = self.clock.sim_s + period
            self.broadcast(mavlink.MAVLink_timesync_message(0, int(self.clock.sim_s * 1e9)))
        self._streams(now)

    def _streams(self, now: float) -> None:
        """Send every stream that is due in simulated time and not over its wall-rate cap, and note
        when the next one falls due (the physics loop calls back then, so a message carries the
        state and time_boot_ms of the step it was due at, not of the end of a batch)."""
        sim = self.clock.sim_s
        # in lockstep nothing is capped: the ground station set the pace and waits for every message
        min_wall = 0.0 if self.clock.lockstep else 1.0 / self.cfg.max_stream_wall_hz
        next_due = math.inf
        for link in list(self.links):
            for name, st in link.streams.items():
                interval, due, last_wall = st
                if interval <= 0:
                    continue
                if now - last_wall < min_wall:
                    continue  # capped: looked at again on the next loop pass
                if sim >= due:
                    due = due + interval if due + interval > sim else sim + interval
                    st[1], st[2] = due, now
                    msg = self._msg(name)
                    if msg is not None:
                        link.send(msg, now)
                next_due = min(next_due, due)  # a stream just sent is due again then, in these steps
        self._next_stream_due_s = next_due

    def _msg(self, name: str) -> Any:
        v = self.vehicle
        tb = self.clock.time_boot_ms
        if name == "HEARTBEAT":
            b = v.behaviour
            base = mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED | mavlink.MAV_MODE_FLAG_STABILIZE_ENABLED
            if b is not Behaviour.HOLD:
                base |= mavlink.MAV_MODE_FLAG_GUIDED_ENABLED
            if b is Behaviour.AUTO:
                base |= mavlink.MAV_MODE_FLAG_AUTO_ENABLED
            if v.armed:
                base |= mavlink.MAV_MODE_FLAG_SAFETY_ARMED
            status = mavlink.MAV_STATE_ACTIVE if v.armed else mavlink.MAV_STATE_STANDBY
            return mavlink.MAVLink_heartbeat_message(
                mavlink.MAV_TYPE_QUADROTOR, self.flavor.autopilot, base, v.custom_mode, status, 3
            )
        if name == "AUTOPILOT_VERSION":
            uid = 0x5E1F_0000_0000_0000 | self.cfg.sysid
            return mavlink.MAVLink_autopilot_version_message(
                self.flavor.capabilities,
                self.flavor.flight_sw_version,
                0,
                0,
                0,
                [0] * 8,
                [0] * 8,
                [0] * 8,
                0x1209,
                0x5741,
                uid,
            )
        if name == "HOME_POSITION":
            h = v.home
            if h is None:
                return None
            return mavlink.MAVLink_home_position_message(
                round(h.lat_deg * 1e7),
                round(h.lon_deg * 1e7),
                round(h.alt_m * 1000),
                0.0,
                0.0,
                0.0,
                [1.0, 0.0, 0.0, 0.0],
                0.0,
                0.0,
                0.0,
                self.clock.time_usec,
            )
        if name == "MISSION_CURRENT":
            n = self.missions.item_count(TYPE_MISSION)
            total = max(n - 1, 0) if self.flavor.home_at_seq0 else n
            mode = 1 if v.behaviour is Behaviour.AUTO else 2
            ids = [self.missions.plan_id(t) for t in (TYPE_MISSION, TYPE_FENCE, TYPE_RALLY)]
            return MissionCurrent(max(v.seq, 0), total, v.mission_state(), mode, *ids)
        if name == "SYS_STATUS":
            S = mavlink
            sensors = (
                S.MAV_SYS_STATUS_SENSOR_3D_GYRO
                | S.MAV_SYS_STATUS_SENSOR_3D_ACCEL
                | S.MAV_SYS_STATUS_SENSOR_3D_MAG
                | S.MAV_SYS_STATUS_SENSOR_ABSOLUTE_PRESSURE
                | S.MAV_SYS_STATUS_SENSOR_GPS
                | S.MAV_SYS_STATUS_SENSOR_MOTOR_OUTPUTS
                | S.MAV_SYS_STATUS_AHRS
                | S.MAV_SYS_STATUS_SENSOR_BATTERY
            )
            health = sensors if v.gps_fix else sensors & ~S.MAV_SYS_STATUS_SENSOR_GPS
            if not self.flavor.is_px4:
                # ArduPilot reports its pre-arm verdict here (PX4 does not); the mock's is its arming rule
                sensors |= S.MAV_SYS_STATUS_PREARM_CHECK
                if v.armed or (v.gps_fix and v.home is not None):
                    health |= S.MAV_SYS_STATUS_PREARM_CHECK
            volts = 12.6 - 2.4 * (1 - v.battery_pct / 100)
            return S.MAVLink_sys_status_message(
                sensors,
                sensors,
                health,
                150,
                round(volts * 1000),
                1500 if v.armed else 50,
                round(v.battery_pct),
                0,
                0,
                0,
                0,
                0,
                0,
            )
        if name == "SYSTEM_TIME":
            return mavlink.MAVLink_system_time_message(int(time.time() * 1e6), tb)
        if name == "EKF_STATUS_REPORT":
            flags = EKF_FLAGS_GPS if v.gps_fix and v.home is not None else EKF_FLAGS_NO_GPS
            return mavlink.MAVLink_ekf_status_report_message(flags, 0.1, 0.1, 0.1, 0.05, 0.0)
        if name == "EXTENDED_SYS_STATE":
            return mavlink.MAVLink_extended_sys_state_message(
                mavlink.MAV_VTOL_STATE_UNDEFINED, v.landed_state()
            )
        if not v.gps_fix:
            if name == "GPS_RAW_INT":
                return mavlink.MAVLink_gps_raw_int_message(
                    self.clock.time_usec, 1, 0, 0, 0, 9999, 9999, 0, 0, 0
                )
            return None  # no position before the fix
        lat, lon, alt = v.lla()
        hdg_deg = math.degrees(v.yaw_rad) % 360.0
        if name == "GLOBAL_POSITION_INT":
            return mavlink.MAVLink_global_position_int_message(
                tb,
                round(lat * 1e7),
                round(lon * 1e7),
                round(alt * 1000),
                round(v.u * 1000),
                _i16(v.vn * 100),
                _i16(v.ve * 100),
                _i16(-v.vu * 100),
                round(hdg_deg * 100) % 36000,
            )
        if name == "LOCAL_POSITION_NED":
            return mavlink.MAVLink_local_position_ned_message(tb, v.n, v.e, -v.u, v.vn, v.ve, -v.vu)
        if name == "ATTITUDE":
            roll, pitch, yaw = v.attitude()
            yaw = math.atan2(math.sin(yaw), math.cos(yaw))
            return mavlink.MAVLink_attitude_message(tb, roll, pitch, yaw, 0.0, 0.0, 0.0)
        if name == "GPS_RAW_INT":
            cog = round(math.degrees(math.atan2(v.ve, v.vn)) % 360 * 100) if v.speed_h_m_s > 0.2 else 65535
            return mavlink.MAVLink_gps_raw_int_message(
                self.clock.time_usec,
                3,
                round(lat * 1e7),
                round(lon * 1e7),
                round(alt * 1000),
                121,
                200,
                round(v.speed_h_m_s * 100),
                cog,
                10,
            )
        if name == "VFR_HUD":
            throttle = 0 if not v.armed or v.landed else 45
            return mavlink.MAVLink_vfr_hud_message(
                v.speed_h_m_s, v.speed_h_m_s, round(hdg_deg) % 360, throttle, alt, v.vu
            )
        return None

    # ================================================================ parameters
    def _param_value(self, link: Link, index: int) -> None:
        p = self.params.by_index(index)
        if p is None:
            return
        self._send(
            link,
            mavlink.MAVLink_param_value_message(
                p.name.encode(), self.params.encode(p), p.ptype, len(self.params), index
            ),
        )

    def _param_request_list(self, link: Link, m: Any, now: float) -> None:
        for i in range(len(self.params)):
            self._param_value(link, i)

    def _param_request_read(self, link: Link, m: Any, now: float) -> None:
        if m.param_index >= 0:
            self._param_value(link, m.param_index)
            return
        name = _param_name(m.param_id)
        if self.params.by_name(name) is not None:
            self._param_value(link, self.params.index_of(name))

    def _param_set(self, link: Link, m: Any, now: float) -> None:
        name = _param_name(m.param_id)
        p = self.params.set(name, m.param_value)
        if p is None:
            log.info("PARAM_SET of unknown %r ignored", name)
            return
        # every GCS hears the new value (so a second GCS stays in sync), as both firmwares do
        index = self.params.index_of(name)
        self.broadcast(
            mavlink.MAVLink_param_value_message(
                p.name.encode(), self.params.encode(p), p.ptype, len(self.params), index
            )
        )

    def _request_data_stream(self, link: Link, m: Any, now: float) -> None:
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
            self._set_stream(link, name, hz)

    def _timesync(self, link: Link, m: Any, now: float) -> None:
        if m.tc1 == 0:  # a request: answer with our clock (ns)
            self._send(link, mavlink.MAVLink_timesync_message(int(self.clock.sim_s * 1e9), m.ts1))

    # ================================================================ modes
    def _set_mode_msg(self, link: Link, m: Any, now: float) -> None:
        result = self.request_mode(m.custom_mode, link)
        # ArduPilot answers SET_MODE with a COMMAND_ACK carrying the message id as command
        self._send(
            link,
            mavlink.MAVLink_command_ack_message(
                mavlink.MAVLINK_MSG_ID_SET_MODE, result, 0, 0, m.get_srcSystem(), m.get_srcComponent()
            ),
        )

    def request_mode(self, custom_mode: int, link: Link | None = None) -> int:
        """Switch mode if the firmware would; returns a MAV_RESULT."""
        v = self.vehicle
        if custom_mode not in self.flavor.modes:
            return R.MAV_RESULT_FAILED
        b = self.flavor.behaviour(custom_mode)
        if b is Behaviour.AUTO:
            if len(v.items) <= v.first_seq:
                if self.flavor.is_px4 and v.armed:  # disarmed, PX4 takes the mode all the same
                    self.statustext(mavlink.MAV_SEVERITY_CRITICAL, "Mode: No valid mission available")
                    return R.MAV_RESULT_TEMPORARILY_REJECTED  # as PX4's commander answers it
            elif (
                not self.flavor.is_px4
                and v.armed
                and v.landed
                and 0 <= v.seq < len(v.items)
                and v.items[v.seq].command != mavlink.MAV_CMD_NAV_TAKEOFF
            ):
                self.statustext(mavlink.MAV_SEVERITY_CRITICAL, "Auto: Missing Takeoff Cmd")
                return R.MAV_RESULT_FAILED
        if b is Behaviour.GUIDED and self.flavor.is_px4 and now_wall() - self._last_setpoint_wall > 1.0:
            self.statustext(mavlink.MAV_SEVERITY_CRITICAL, "Switching to Offboard rejected: no setpoints")
            return R.MAV_RESULT_TEMPORARILY_REJECTED
        v.set_mode(custom_mode)
        return R.MAV_RESULT_ACCEPTED

    # ================================================================ commands
    def _command_long(self, link: Link, m: Any, now: float) -> None:
        p = (m.param1, m.param2, m.param3, m.param4, m.param5, m.param6, m.param7)
        self._command(link, m, m.command, p, frame=None)

    def _command_int(self, link: Link, m: Any, now: float) -> None:
        p = (m.param1, m.param2, m.param3, m.param4, m.x / 1e7, m.y / 1e7, m.z)
        self._command(link, m, m.command, p, frame=m.frame, raw_xy=(m.x, m.y))

    def _command(
        self,
        link: Link,
        m: Any,
        command: int,
        p: tuple[float, ...],
        frame: int | None,
        raw_xy: tuple[int, int] | None = None,
    ) -> None:
        if self.flavor.is_px4 and m.target_system == 0 and command not in _PX4_BROADCAST_COMMANDS:
            return
        self.commands_handled[command] = self.commands_handled.get(command, 0) + 1
        log.debug("command %d %s from %d/%d", command, p, m.get_srcSystem(), m.get_srcComponent())
        handler = self._command_handlers().get(command)
        after: list[Any] = []
        result = R.MAV_RESULT_UNSUPPORTED if handler is None else handler(link, p, frame, after)
        param2 = self.clock.time_boot_ms & 0x7FFFFFFF if command == MAV_CMD_SIM_STEP else 0
        ack = mavlink.MAVLink_command_ack_message(command, result, 0, param2, m.get_srcSystem(),
                                                  m.get_srcComponent())
        # The message a REQUEST_MESSAGE asked for: ArduPilot sends it after the ACK, PX4 before (the
        # mock does so for HEARTBEAT only, so far: its tests' ground station reads the ACK first).
        answer = [msg for msg in after if msg is not None]
        px4_first = self.flavor.is_px4 and command == mavlink.MAV_CMD_REQUEST_MESSAGE and _int(p[0], -1) == 0
        for msg in ([*answer, ack] if px4_first else [ack, *answer]):
            self._send(link, msg)

    def _command_handlers(self) -> dict[int, Callable[[Link, tuple[float, ...], int | None, list[Any]], int]]:
        C = mavlink
        return {
            C.MAV_CMD_COMPONENT_ARM_DISARM: self._cmd_arm,
            C.MAV_CMD_DO_SET_MODE: self._cmd_set_mode,
            C.MAV_CMD_NAV_TAKEOFF: self._cmd_takeoff,
            C.MAV_CMD_MISSION_START: self._cmd_mission_start,
            C.MAV_CMD_DO_SET_MISSION_CURRENT: self._cmd_set_current,
            C.MAV_CMD_DO_REPOSITION: self._cmd_reposition,
            C.MAV_CMD_NAV_RETURN_TO_LAUNCH: self._cmd_rtl,
            C.MAV_CMD_NAV_LAND: self._cmd_land,
            C.MAV_CMD_SET_MESSAGE_INTERVAL: self._cmd_message_interval,
            C.MAV_CMD_GET_MESSAGE_INTERVAL: self._cmd_get_message_interval,
            C.MAV_CMD_REQUEST_MESSAGE: self._cmd_request_message,
            C.MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES: self._cmd_capabilities,
            C.MAV_CMD_GET_HOME_POSITION: self._cmd_home,
            C.MAV_CMD_DO_CHANGE_SPEED: self._cmd_change_speed,
            MAV_CMD_SIM_STEP: self._cmd_sim_step,
        }

    def _cmd_sim_step(self, link: Link, p: tuple[float, ...], frame: int | None, after: list[Any]) -> int:
        """MAV_CMD_SIM_STEP (lockstep only): run to simulated time param1 (seconds since boot, the
        clock of time_boot_ms; to the first physics step at or after it), at once. The telemetry of
        those steps is sent before the ACK, whose result_param2 is time_boot_ms after them. A target
        not ahead runs nothing (so a resent command does not step twice). DENIED when free-running,
        and for param1 < 0 or more than an hour ahead."""
        if not self.clock.lockstep:
            return R.MAV_RESULT_DENIED
        target = p[0]
        if not (math.isfinite(target) and 0.0 <= target <= self.clock.sim_s + 3600.0):
            return R.MAV_RESULT_DENIED
        now = time.monotonic()
        self._run_steps(self.clock.steps_to(target), now)
        for lk in self.links:  # a mode or arming change in these steps: its HEARTBEAT before the ACK
            if self._last_heartbeat_wall.get(lk.id) == -math.inf and lk.id not in self._heartbeat_off:
                lk.send(self._msg("HEARTBEAT"), now)
                self._last_heartbeat_wall[lk.id] = now
        return R.MAV_RESULT_ACCEPTED

    def _cmd_arm(self, link: Link, p: tuple[float, ...], frame: int | None, after: list[Any]) -> int:
        v = self.vehicle
        force = _int(p[1], 0) == FORCE_MAGIC
        if p[0] >= 0.5:
            if v.armed:
                return R.MAV_RESULT_ACCEPTED
            if not force and (not v.gps_fix or v.home is None):
                if self.flavor.is_px4:
                    self.statustext(mavlink.MAV_SEVERITY_CRITICAL, "Arming denied: No global position")
                    return R.MAV_RESULT_TEMPORARILY_REJECTED
                # checks run at arming time say "Arm:"; the periodic pre-arm report says "PreArm:"
                self.statustext(mavlink.MAV_SEVERITY_CRITICAL, "Arm: Need Position Estimate")
                return R.MAV_RESULT_FAILED
            if (
                not force
                and not self.flavor.is_px4
                and v.behaviour in (Behaviour.AUTO, Behaviour.RTL, Behaviour.LAND)
            ):
                self.statustext(mavlink.MAV_SEVERITY_CRITICAL, "Arm: Mode not armable")
                return R.MAV_RESULT_FAILED
            v.arm()
            return R.MAV_RESULT_ACCEPTED
        if not v.armed:
            return R.MAV_RESULT_ACCEPTED
        if not v.landed and not force:
            self.statustext(mavlink.MAV_SEVERITY_CRITICAL, "Disarm: vehicle is in the air")
            return R.MAV_RESULT_TEMPORARILY_REJECTED if self.flavor.is_px4 else R.MAV_RESULT_FAILED
        v.disarm()
        return R.MAV_RESULT_ACCEPTED

    def _cmd_set_mode(self, link: Link, p: tuple[float, ...], frame: int | None, after: list[Any]) -> int:
        if not math.isfinite(p[0]) or not math.isfinite(p[1]):
            return R.MAV_RESULT_DENIED
        if not (_int(p[0], 0) & mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED):
            return R.MAV_RESULT_UNSUPPORTED  # only custom modes are meaningful for both firmwares
        if self.flavor.is_px4:
            sub = _int(p[2], 0)
            main = _int(p[1], 0)
            if main == PX4_AUTO and sub == 0:
                sub = PX4_AUTO_LOITER
            custom = px4_mode(main, sub if main == PX4_AUTO else 0)
        else:
            custom = _int(p[1], -1)
        return self.request_mode(custom, link)

    def _cmd_takeoff(self, link: Link, p: tuple[float, ...], frame: int | None, after: list[Any]) -> int:
        v = self.vehicle
        if self.flavor.is_px4:
            # PX4: param7 is AMSL; NaN means MIS_TAKEOFF_ALT
            alt_rel = p[6] - v.origin.alt_m if math.isfinite(p[6]) else v.takeoff_alt_default_m()
            # in the air too: PX4 switches to AUTO.TAKEOFF and climbs (or descends) to the new altitude
            v.set_mode(px4_mode(PX4_AUTO, PX4_AUTO_TAKEOFF))
            v.takeoff(max(alt_rel, 1.0))
            return R.MAV_RESULT_ACCEPTED
        # ArduCopter: a user takeoff needs an armed vehicle on the ground in a takeoff-capable mode
        if not v.armed or not v.landed or v.behaviour not in (Behaviour.GUIDED, Behaviour.HOLD):
            return R.MAV_RESULT_FAILED
        alt = p[6] if math.isfinite(p[6]) else 0.0
        if alt <= 0.0:
            return R.MAV_RESULT_FAILED
        v.takeoff(alt)
        return R.MAV_RESULT_ACCEPTED

    def _cmd_mission_start(
        self, link: Link, p: tuple[float, ...], frame: int | None, after: list[Any]
    ) -> int:
        v = self.vehicle
        if len(v.items) <= v.first_seq and self.flavor.is_px4:  # ArduCopter switches to AUTO all the same
            self.statustext(mavlink.MAV_SEVERITY_CRITICAL, "Mission start denied! No valid mission")
            return R.MAV_RESULT_DENIED
        first = _int(p[0], 0)
        if 0 < first < len(v.items):
            v.set_current(first)
        if self.flavor.is_px4:
            if not v.armed:
                res = self._cmd_arm(link, (1.0, 0.0, 0, 0, 0, 0, 0), None, after)
                if res != R.MAV_RESULT_ACCEPTED:
                    return res
            return self.request_mode(px4_mode(PX4_AUTO, PX4_AUTO_MISSION), link)
        return self.request_mode(AP_AUTO, link)

    def _cmd_set_current(self, link: Link, p: tuple[float, ...], frame: int | None, after: list[Any]) -> int:
        v = self.vehicle
        seq = _int(p[0], -1)
        reset = _int(p[1], 0) == 1
        if seq == -1:
            if reset:
                v.jump_counts = {}
            return R.MAV_RESULT_ACCEPTED
        if not v.set_current(seq, reset_jumps=reset):
            return R.MAV_RESULT_FAILED
        return R.MAV_RESULT_ACCEPTED

    def _mission_set_current(self, link: Link, m: Any, now: float) -> None:
        if self.vehicle.set_current(int(m.seq)):
            return  # the MISSION_CURRENT broadcast is the answer
        self.statustext(mavlink.MAV_SEVERITY_CRITICAL, "WPM: WP CURR CMD: Not in list")

    def _cmd_reposition(self, link: Link, p: tuple[float, ...], frame: int | None, after: list[Any]) -> int:
        v = self.vehicle
        if not v.armed or v.landed:
            return R.MAV_RESULT_FAILED
        change_mode = bool(_int(p[1], 0) & mavlink.MAV_DO_REPOSITION_FLAGS_CHANGE_MODE)
        guided_mode = px4_mode(PX4_AUTO, PX4_AUTO_LOITER) if self.flavor.is_px4 else AP_GUIDED
        if v.custom_mode != guided_mode:
            if not change_mode:
                return R.MAV_RESULT_DENIED
            v.set_mode(guided_mode)
        f = frame if frame is not None else mavlink.MAV_FRAME_GLOBAL
        v.goto(v.target_from_global(f, p[4], p[5], p[6]))
        v.target_speed_m_s = p[0] if math.isfinite(p[0]) and p[0] > 0 else None
        return R.MAV_RESULT_ACCEPTED

    def _cmd_rtl(self, link: Link, p: tuple[float, ...], frame: int | None, after: list[Any]) -> int:
        return self.request_mode(px4_mode(PX4_AUTO, PX4_AUTO_RTL) if self.flavor.is_px4 else AP_RTL, link)

    def _cmd_land(self, link: Link, p: tuple[float, ...], frame: int | None, after: list[Any]) -> int:
        return self.request_mode(px4_mode(PX4_AUTO, PX4_AUTO_LAND) if self.flavor.is_px4 else AP_LAND, link)

    def _cmd_message_interval(
        self, link: Link, p: tuple[float, ...], frame: int | None, after: list[Any]
    ) -> int:
        """SET_MESSAGE_INTERVAL: -1 off, 0 the default (ArduPilot: the rate REQUEST_DATA_STREAM gave the
        message's stream, else off; PX4: its GCS-link rate), > 0 that interval in µs."""
        msg_id = _int(p[0], -1)
        interval_us = p[1]
        if not math.isfinite(interval_us):
            return R.MAV_RESULT_DENIED
        if msg_id == mavlink.MAVLINK_MSG_ID_HEARTBEAT:
            if interval_us < 0:
                self._heartbeat_off.add(link.id)  # ArduPilot lets a GCS silence even this
            else:
                self._heartbeat_off.discard(link.id)
            return R.MAV_RESULT_ACCEPTED
        name = self._stream_name(msg_id)
        if name is None:
            if not self.flavor.is_px4:
                self.statustext(mavlink.MAV_SEVERITY_INFO, f"No ap_message for mavlink id ({msg_id})")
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
                self.statustext(
                    mavlink.MAV_SEVERITY_INFO,
                    f"Requested rate for message ID {msg_id} too fast. Increase SCHED_LOOP_RATE",
                )
                return R.MAV_RESULT_DENIED
            hz = 1e6 / min(interval_us, MAX_INTERVAL_US)
        self._set_stream(link, name, hz)
        return R.MAV_RESULT_ACCEPTED

    def _stream_name(self, msg_id: int) -> str | None:
        name = STREAM_IDS.get(msg_id)
        if name in ARDUPILOT_ONLY and self.flavor.is_px4:
            return None
        return name

    def _cmd_get_message_interval(
        self, link: Link, p: tuple[float, ...], frame: int | None, after: list[Any]
    ) -> int:
        msg_id = _int(p[0], -1)
        name = self._stream_name(msg_id)
        if name is None:
            return self.flavor.unknown_interval_result
        interval_s = link.streams[name][0]
        interval_us = round(interval_s * 1e6) if interval_s > 0 else -1  # -1: not streamed
        after.append(mavlink.MAVLink_message_interval_message(msg_id, interval_us))
        return R.MAV_RESULT_ACCEPTED

    def _cmd_request_message(
        self, link: Link, p: tuple[float, ...], frame: int | None, after: list[Any]
    ) -> int:
        msg_id = _int(p[0], -1)
        if msg_id == mavlink.MAVLINK_MSG_ID_AUTOPILOT_VERSION:
            after.append(self._msg("AUTOPILOT_VERSION"))
            return R.MAV_RESULT_ACCEPTED
        if msg_id == mavlink.MAVLINK_MSG_ID_HEARTBEAT:
            after.append(self._msg("HEARTBEAT"))
            return R.MAV_RESULT_ACCEPTED
        name = self._stream_name(msg_id)
        if name is None:
            return self.flavor.unknown_request_result
        msg = self._msg(name)
        if msg is None:  # e.g. HOME_POSITION before home exists: ArduPilot accepts and sends nothing
            return (
                self.flavor.home_request_before_home if name == "HOME_POSITION" else R.MAV_RESULT_FAILED
            )
        after.append(msg)
        return R.MAV_RESULT_ACCEPTED

    def _cmd_capabilities(self, link: Link, p: tuple[float, ...], frame: int | None, after: list[Any]) -> int:
        after.append(self._msg("AUTOPILOT_VERSION"))
        return R.MAV_RESULT_ACCEPTED

    def _cmd_home(self, link: Link, p: tuple[float, ...], frame: int | None, after: list[Any]) -> int:
        msg = self._msg("HOME_POSITION")
        if msg is None:
            return R.MAV_RESULT_FAILED
        after.append(msg)
        return R.MAV_RESULT_ACCEPTED

    def _cmd_change_speed(self, link: Link, p: tuple[float, ...], frame: int | None, after: list[Any]) -> int:
        speed = p[1]
        if not math.isfinite(speed) or speed <= 0 or speed > 50:
            return R.MAV_RESULT_DENIED
        kind = _int(p[0], 1)
        v = self.vehicle
        if kind == 2:
            v.climb_override_m_s = speed
        elif kind == 3:
            v.descent_override_m_s = speed
        else:
            v.speed_override_m_s = speed
            v.target_speed_m_s = None
        return R.MAV_RESULT_ACCEPTED

    # ================================================================ guided setpoints
    def _set_position_target_global_int(self, link: Link, m: Any, now: float) -> None:
        self._last_setpoint_wall = now
        v = self.vehicle
        if v.behaviour is not Behaviour.GUIDED or not v.armed:
            return  # both firmwares ignore position targets outside guided / offboard
        ignore_pos = (
            mavlink.POSITION_TARGET_TYPEMASK_X_IGNORE
            | mavlink.POSITION_TARGET_TYPEMASK_Y_IGNORE
            | mavlink.POSITION_TARGET_TYPEMASK_Z_IGNORE
        )
        if m.type_mask & ignore_pos:
            log.info(
                "SET_POSITION_TARGET_GLOBAL_INT without position (mask %d): velocity control is "
                "not simulated",
                m.type_mask,
            )
            return
        frame = {
            mavlink.MAV_FRAME_GLOBAL_INT: mavlink.MAV_FRAME_GLOBAL,
            mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT: mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT,
            mavlink.MAV_FRAME_GLOBAL_TERRAIN_ALT_INT: mavlink.MAV_FRAME_GLOBAL_TERRAIN_ALT,
        }.get(m.coordinate_frame, m.coordinate_frame)
        if frame not in (
            mavlink.MAV_FRAME_GLOBAL,
            mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT,
            mavlink.MAV_FRAME_GLOBAL_TERRAIN_ALT,
        ):
            return
        lat, lon = m.lat_int / 1e7, m.lon_int / 1e7
        if not (-90 <= lat <= 90 and -180 <= lon <= 180) or not math.isfinite(m.alt):
            return
        v.goto(v.target_from_global(frame, lat, lon, m.alt))
        if v.landed and v.target[2] > 0.5:
            v.landed = False

    def _mission(self, fn: Callable[[Link, Any, float], None]) -> Callable[[Link, Any, float], None]:
        """A mission handler that cannot leave a transfer half-answered: if it raises, the sender's
        transfer (upload or PX4 download) ends and the sender gets MISSION_ACK(ERROR), as a firmware
        that refuses an item does, instead of silence until its retries run out."""

        def handle(link: Link, m: Any, now: float) -> None:
            try:
                fn(link, m, now)
            except Exception:
                self.errors += 1
                log.exception("error handling %s from %s", m.get_type(), link.name)
                self.missions.abort(link, m)

        return handle


def now_wall() -> float:
    return time.monotonic()


def _int(x: float, default: int) -> int:
    """A command parameter as an int; NaN / inf / absurd values -> default (MAVSDK sends NaN for unused)."""
    if not math.isfinite(x) or abs(x) > 2**31:
        return default
    return round(x)


def _i16(x: float) -> int:
    return max(-32768, min(32767, round(x)))


def _param_name(raw: Any) -> str:
    if isinstance(raw, bytes):
        raw = raw.decode("ascii", "replace")
    return str(raw).split("\x00", 1)[0].strip()


def print_ready(urls: list[str], stream: TextIO = sys.stdout) -> None:
    """The machine-readable ready line: ``sitl_mock ready URL [URL ...]`` (actual bound addresses)."""
    stream.write("sitl_mock ready " + " ".join(urls) + "\n")
    stream.flush()


__all__ = ["TYPE_FENCE", "TYPE_MISSION", "TYPE_RALLY", "MockConfig", "MockServer", "print_ready"]
