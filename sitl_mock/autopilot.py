"""One simulated vehicle of the mock: its parameters, flight, plans, telemetry, streams, modes and
commands, and the dispatch of what is addressed to its system id.

An :class:`Autopilot` owns no sockets and no clock: ``sitl_mock.server`` feeds it the messages of the
links it is on (one link may carry several vehicles), steps its physics on the shared clock and asks it
to send what is due. Everything it sends carries its own system id.
"""

from __future__ import annotations

import logging
import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

from pymavlink.dialects.v20 import ardupilotmega as mavlink

from .clock import SimClock
from .commands import Commands
from .flavors import Flavor, get_flavor
from .items import TYPE_MISSION, Plan, WireItem
from .links import Link
from .mission_server import MissionServer
from .modes import ModeControl
from .params import ParamService, ParamTable
from .recorder import Recorder
from .streams import Streams
from .telemetry import Telemetry
from .vehicle import Home, Vehicle

log = logging.getLogger("sitl_mock")

DEFAULT_HOME = (47.397742, 8.545594, 488.0)  # PX4 SITL's default home
MISSION_COMPIDS = (0, mavlink.MAV_COMP_ID_MISSIONPLANNER)


@dataclass(frozen=True)
class VehicleSpec:
    """Who one vehicle of the mock is: its system id, flavour, home (where it starts, AMSL) and the
    endpoints that are its alone (a fleet's shared endpoints are the server's)."""

    sysid: int = 1
    flavor: str = "ardupilot"
    home: tuple[float, float, float] = DEFAULT_HOME
    endpoints: tuple[str, ...] = ()


@dataclass(frozen=True)
class VehicleOptions:
    """What every vehicle of one mock shares (from ``MockConfig``)."""

    compid: int = mavlink.MAV_COMP_ID_AUTOPILOT1
    gps_fix_delay_s: float = 2.0
    capacity: int | None = None  # mission items; None: the flavour's (ArduCopter 650, PX4 10000)
    fence_capacity: int = 100
    rally_capacity: int = 20
    upload_timeout_s: float | None = None
    upload_retry_s: float | None = None
    heartbeat_wall_hz: float = 1.0
    max_stream_wall_hz: float = 25.0


class Autopilot:
    """One vehicle. ``step_to(sim_s)`` is the mock's lockstep step (every vehicle runs to ``sim_s``)."""

    def __init__(
        self,
        spec: VehicleSpec,
        options: VehicleOptions,
        clock: SimClock,
        recorder: Recorder | None,
        step_to: Callable[[float], None],
    ) -> None:
        self.spec = spec
        self.sysid, self.compid = spec.sysid, options.compid
        self.flavor: Flavor = get_flavor(spec.flavor)
        self.clock = clock
        self.recorder = recorder
        self.step_to = step_to
        self.params = ParamTable(self.flavor.name, self.sysid)
        lat, lon, alt = spec.home
        self.vehicle = Vehicle(
            self.flavor,
            self.params,
            Home(lat, lon, alt),
            events=self._on_vehicle_event,
            gps_fix_delay_s=options.gps_fix_delay_s,
        )
        self.missions = MissionServer(
            self.flavor,
            self.send,
            capacity=self.flavor.capacity if options.capacity is None else options.capacity,
            fence_capacity=options.fence_capacity,
            rally_capacity=options.rally_capacity,
            home_item=self._home_item,
            on_commit=self._on_commit,
            statustext=self.statustext,
            current_seq=lambda: self.vehicle.seq,
            upload_timeout_s=options.upload_timeout_s,
            upload_retry_s=options.upload_retry_s,
            sysid=self.sysid,
            compid=self.compid,
        )
        self.links: list[Link] = []  # the links this vehicle is on
        self.telemetry = Telemetry(self.flavor, self.vehicle, clock, self.missions, self.sysid)
        self.streams = Streams(
            self.flavor,
            clock,
            self.telemetry,
            self.links,
            self.statustext,
            src=(self.sysid, self.compid),
            heartbeat_wall_hz=options.heartbeat_wall_hz,
            max_stream_wall_hz=options.max_stream_wall_hz,
        )
        self.modes = ModeControl(self)
        self.commands = Commands(self)
        self.param_service = ParamService(self.params, self.send, self.broadcast)
        self.errors = 0
        ms = self.missions
        self._handlers: dict[str, Callable[[Link, Any, float], None]] = {
            "HEARTBEAT": lambda link, m, now: None,
            "PARAM_REQUEST_LIST": self.param_service.request_list,
            "PARAM_REQUEST_READ": self.param_service.request_read,
            "PARAM_SET": self.param_service.set,
            "COMMAND_LONG": self.commands.command_long,
            "COMMAND_INT": self.commands.command_int,
            "SET_MODE": self.modes.set_mode_msg,
            "MISSION_COUNT": self._mission(ms.handle_count),
            "MISSION_ITEM_INT": self._mission(lambda lk, m, now: ms.handle_item(lk, m, now, True)),
            "MISSION_ITEM": self._mission(lambda lk, m, now: ms.handle_item(lk, m, now, False)),
            "MISSION_REQUEST_LIST": self._mission(ms.handle_request_list),
            "MISSION_REQUEST_INT": self._mission(lambda lk, m, now: ms.handle_request(lk, m, now, True)),
            "MISSION_REQUEST": self._mission(lambda lk, m, now: ms.handle_request(lk, m, now, False)),
            "MISSION_ACK": self._mission(ms.handle_ack),
            "MISSION_CLEAR_ALL": self._mission(ms.handle_clear_all),
            "MISSION_WRITE_PARTIAL_LIST": self._mission(ms.handle_write_partial),
            "MISSION_SET_CURRENT": self._mission(self.commands.mission_set_current),
            "SET_POSITION_TARGET_GLOBAL_INT": self.modes.set_position_target_global_int,
            "REQUEST_DATA_STREAM": self.streams.request_data_stream,
            "TIMESYNC": self._timesync,
        }

    # ================================================================ links and messages
    def add_link(self, link: Link) -> None:
        self.links.append(link)
        self.streams.add_link(link)

    def drop_link(self, link: Link) -> None:
        if link in self.links:
            self.links.remove(link)
        self.streams.drop_link(link)
        self.missions.drop_link(link.id)

    def handle(self, link: Link, m: Any, now: float) -> None:
        """One message from ``link``: handled if it is addressed to this vehicle (or to everyone)."""
        name = m.get_type()
        handler = self._handlers.get(name)
        if handler is None:
            return  # unknown or uninteresting message: ignored, as a vehicle does
        ts = getattr(m, "target_system", None)
        if ts is not None and ts not in (0, self.sysid):
            return
        tc = getattr(m, "target_component", None)
        allowed = (0, self.compid, *MISSION_COMPIDS) if name.startswith("MISSION") else (0, self.compid)
        if tc is not None and name != "SET_MODE" and tc not in allowed:
            return
        log.debug("rx %s", m)
        try:
            handler(link, m, now)
        except Exception:  # out-of-range fields, NaNs, anything: log it, keep flying
            self.errors += 1
            log.exception("error handling %s from %s", name, link.name)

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

    def _timesync(self, link: Link, m: Any, now: float) -> None:
        if m.tc1 == 0:  # a request: answer with our clock (ns)
            self.send(link, mavlink.MAVLink_timesync_message(int(self.clock.sim_s * 1e9), m.ts1))

    # ================================================================ sending
    def send(self, link: Link, msg: Any) -> None:
        link.send(msg, time.monotonic(), (self.sysid, self.compid))

    def broadcast(self, msg: Any) -> None:
        now = time.monotonic()
        for link in list(self.links):
            link.send(msg, now, (self.sysid, self.compid))

    def statustext(self, severity: int, text: str) -> None:
        self.broadcast(mavlink.MAVLink_statustext_message(severity, text.encode()[:50]))
        if self.recorder:
            self.recorder.event(
                self.clock.sim_s, "statustext", {"severity": severity, "text": text}, self.sysid
            )

    # ================================================================ the vehicle's events
    def _on_vehicle_event(self, kind: str, **data: Any) -> None:
        if kind == "item_reached":
            self.broadcast(mavlink.MAVLink_mission_item_reached_message(data["seq"]))
        elif kind == "current_changed":
            self.broadcast(self.telemetry.mission_current())
        elif kind == "home_set":
            self.broadcast(self.telemetry.home_position())
            if not self.flavor.is_px4:
                self.statustext(mavlink.MAV_SEVERITY_INFO, "EKF3 IMU0 is using GPS")
        elif kind == "text":
            self.statustext(data["severity"], data["text"])
        elif kind in ("mode_changed", "armed_changed"):
            self.streams.heartbeat_due()
        if self.recorder and kind != "text":
            if kind == "mode_changed":
                data = {**data, "mode_name": self.flavor.mode_name(data["mode"])}
            self.recorder.event(self.vehicle.sim_s, kind, data, self.sysid)

    def _on_commit(self, mission_type: int, plan: Plan) -> None:
        if mission_type == TYPE_MISSION:
            self.vehicle.load_mission(plan.items)
            if not self.flavor.is_px4:
                self.params.set_internal("MIS_TOTAL", max(len(plan.items) - 1, 0))
            self.broadcast(self.telemetry.mission_current())
        if self.recorder:
            self.recorder.event(
                self.clock.sim_s,
                "plan_committed",
                {"mission_type": mission_type, "count": len(plan.items), "opaque_id": plan.opaque_id},
                self.sysid,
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
