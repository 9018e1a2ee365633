"""The mock's server: endpoints, the loop, the shared clock, and the vehicles it serves.

One thread runs everything (select() on the sockets, fixed-step physics in simulated time, protocol
timers in wall time), so there are no locks and a run is deterministic given its inputs and seed.
:class:`MockServer` can run in the calling thread (``run()``, as ``python -m sitl_mock`` does) or in a
background thread (``start_thread()``), for in-process tests. Each vehicle is an
:class:`sitl_mock.autopilot.Autopilot`; a message goes to the vehicles of the link it came in on, each
of which answers only what is addressed to its system id (or to everyone).
"""

from __future__ import annotations

import contextlib
import json
import logging
import os
import select
import sys
import threading
import time
from dataclasses import dataclass, field
from typing import Any, TextIO

from pymavlink.dialects.v20 import ardupilotmega as mavlink

from .autopilot import DEFAULT_HOME, Autopilot, VehicleOptions, VehicleSpec
from .clock import SimClock
from .commands import MAV_CMD_SIM_STEP
from .faults import FaultConfig
from .flavors import get_flavor
from .fleet import DEFAULT_PAD_SPACING_M, SITL, own_endpoints, pad_home
from .items import TYPE_FENCE, TYPE_MISSION, TYPE_RALLY
from .links import Endpoint, EndpointSpec, Link, _LinkFactory, gcs_url_for, mavsdk_url_for, open_endpoint
from .recorder import Recorder

log = logging.getLogger("sitl_mock")


@dataclass
class MockConfig:
    flavor: str = "ardupilot"
    endpoints: list[str] = field(default_factory=list)  # empty: the flavour's SITL defaults
    speedup: float = 1.0
    home: tuple[float, float, float] = DEFAULT_HOME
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
    # a fleet (sitl_mock.fleet): the flavours of vehicles sysid, sysid + 1, ...; empty: one of ``flavor``
    fleet: list[str] = field(default_factory=list)
    pad_spacing_m: float = DEFAULT_PAD_SPACING_M  # vehicle k stands k * this east of ``home``
    # each vehicle's own endpoints: "sitl" or URL templates (sitl_mock.fleet.own_endpoints); ``endpoints``
    # are then the shared ones. A fleet with neither gets "sitl", as the firmwares' instances would.
    vehicle_endpoints: list[str] = field(default_factory=list)

    def vehicle_specs(self) -> list[VehicleSpec]:
        """The vehicles to serve: system ids ``sysid``.., flavours, homes on the pad, own endpoints."""
        flavours = self.fleet or [self.flavor]
        last = self.sysid + len(flavours) - 1
        if not (self.sysid >= 1 and last <= 255):
            raise ValueError(f"system ids {self.sysid}..{last}: expected 1..255")
        templates = self.vehicle_endpoints
        if not templates and not self.endpoints and len(flavours) > 1:
            templates = [SITL]
        specs = []
        for k, flavour in enumerate(flavours):
            sysid = self.sysid + k
            home = pad_home(self.home, k, self.pad_spacing_m)
            own = tuple(own_endpoints(templates, flavour, sysid - 1))
            specs.append(VehicleSpec(sysid, get_flavor(flavour).name, home, own))
        return specs

    def vehicle_options(self) -> VehicleOptions:
        return VehicleOptions(
            compid=self.compid,
            gps_fix_delay_s=self.gps_fix_delay_s,
            capacity=self.capacity,
            fence_capacity=self.fence_capacity,
            rally_capacity=self.rally_capacity,
            upload_timeout_s=self.upload_timeout_s,
            upload_retry_s=self.upload_retry_s,
            heartbeat_wall_hz=self.heartbeat_wall_hz,
            max_stream_wall_hz=self.max_stream_wall_hz,
        )


class MockServer:
    def __init__(self, config: MockConfig) -> None:
        self.cfg = config
        self.clock = SimClock(config.speedup, lockstep=config.lockstep)
        self.recorder = Recorder(config.record, config.record_period_s) if config.record else None
        options = config.vehicle_options()
        self.autopilots = [
            Autopilot(spec, options, self.clock, self.recorder, self.step_to)
            for spec in config.vehicle_specs()
        ]
        self.links: list[Link] = []
        self.endpoints: list[Endpoint] = []
        self._vehicles_of: dict[int, list[Autopilot]] = {}  # link id -> the vehicles on that link
        self._endpoint_vehicles: list[tuple[Endpoint, list[Autopilot]]] = []
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None

    # the first (for a single-vehicle mock: the only) vehicle's parts
    @property
    def vehicle(self) -> Any:
        return self.autopilots[0].vehicle

    @property
    def missions(self) -> Any:
        return self.autopilots[0].missions

    @property
    def params(self) -> Any:
        return self.autopilots[0].params

    @property
    def commands_handled(self) -> dict[int, int]:
        return self.autopilots[0].commands.handled

    @property
    def flavor(self) -> Any:
        return self.autopilots[0].flavor

    @property
    def errors(self) -> int:
        return sum(ap.errors for ap in self.autopilots)

    def stream_table(self, link: Link, sysid: int | None = None) -> dict[str, list[float]]:
        """One vehicle's (default: the first's) stream schedule on ``link``: message name ->
        [interval_sim_s, next_due_sim_s, last_wall_s]."""
        ap = self.autopilots[0] if sysid is None else next(a for a in self.autopilots if a.sysid == sysid)
        return ap.streams.tables[link.id]

    # ================================================================ lifecycle
    def open(self) -> list[str]:
        """Bind every endpoint (the shared ones, then each vehicle's own); returns their actual URLs
        (ports resolved). A single vehicle without endpoints gets its flavour's SITL defaults."""
        shared = list(self.cfg.endpoints)
        if not shared and not any(ap.spec.endpoints for ap in self.autopilots):
            shared = list(self.autopilots[0].flavor.default_endpoints)
        for url in shared:
            self._open(url, self.autopilots)
        for ap in self.autopilots:
            for url in ap.spec.endpoints:
                self._open(url, [ap])
        return self.actual_urls()

    def vehicles(self) -> list[dict[str, Any]]:
        """Each vehicle as the ``sitl_mock vehicle`` line gives it: sysid, flavor, home, the actual
        URLs of the endpoints it is on (shared first)."""
        return [
            {
                "sysid": ap.sysid,
                "flavor": ap.flavor.name,
                "home": list(ap.spec.home),
                "urls": [ep.actual_url() for ep, aps in self._endpoint_vehicles if ap in aps],
            }
            for ap in self.autopilots
        ]

    def _open(self, url: str, vehicles: list[Autopilot]) -> Endpoint:
        first = vehicles[0]

        def on_new(link: Link) -> None:
            self.links.append(link)
            self._vehicles_of[link.id] = vehicles
            for ap in vehicles:
                ap.add_link(link)
            log.info("new link %s", link.name)

        factory = _LinkFactory(
            first.sysid,
            first.compid,
            self.cfg.faults,
            self.cfg.signing_key,
            on_new=on_new,
            on_closed=self._on_closed_link,
            flavor="px4" if first.flavor.is_px4 else "ardupilot",
            peer_idle_s=self.cfg.peer_idle_s,
            max_peers=self.cfg.max_peers,
        )
        ep = open_endpoint(EndpointSpec.parse(url), factory)
        self.endpoints.append(ep)
        self._endpoint_vehicles.append((ep, vehicles))
        return ep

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
            "vehicles": [
                {
                    "sysid": ap.sysid,
                    "flavor": ap.flavor.name,
                    "mission": dict(ap.missions.stats),
                    "errors": ap.errors,
                }
                for ap in self.autopilots
            ],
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
                for ap in self.autopilots:
                    ap.missions.update(now)
                    ap.streams.tick(now)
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
        """``n`` fixed physics steps of every vehicle, each stream sent at the step it falls due (so a
        message carries the state and time_boot_ms of that step, not of the end of a batch)."""
        dt = self.clock.step_s
        for _ in range(n):
            for ap in self.autopilots:
                ap.vehicle.step(dt)
            self.clock.advance()
            for ap in self.autopilots:
                if self.clock.sim_s >= ap.streams.next_due_s:
                    ap.streams.send_due(now)
                if self.recorder:
                    self.recorder.tick(ap.vehicle, ap.sysid)

    def step_to(self, target_sim_s: float) -> None:
        """Lockstep: every vehicle runs to ``target_sim_s`` at once; then the heartbeats a mode or
        arming change in those steps made due go out (before the SIM_STEP's ACK)."""
        now = time.monotonic()
        self._run_steps(self.clock.steps_to(target_sim_s), now)
        for ap in self.autopilots:
            ap.streams.send_due_heartbeats(now)

    def _receive(self, link: Link, data: bytes, now: float) -> None:
        for m in link.parse(data):
            link.rx_messages += 1
            link.last_rx_wall = now
            for delivered in link.in_faults.push(m, m.get_type(), now):
                self._dispatch(link, delivered, now)

    def _dispatch(self, link: Link, m: Any, now: float) -> None:
        for ap in self._vehicles_of.get(link.id, ()):
            ap.handle(link, m, now)

    def _on_closed_link(self, link: Link) -> None:
        if link in self.links:
            self.links.remove(link)
        for ap in self._vehicles_of.pop(link.id, ()):
            ap.drop_link(link)


def print_ready(
    urls: list[str], stream: TextIO = sys.stdout, vehicles: list[dict[str, Any]] | None = None
) -> None:
    """The machine-readable ready line, ``sitl_mock ready URL [URL ...]`` (actual bound addresses), after
    one ``sitl_mock vehicle {json}`` line per vehicle (:meth:`MockServer.vehicles`)."""
    for v in vehicles or []:
        stream.write("sitl_mock vehicle " + json.dumps(v) + "\n")
    stream.write("sitl_mock ready " + " ".join(urls) + "\n")
    stream.flush()


__all__ = [
    "MAV_CMD_SIM_STEP",
    "TYPE_FENCE",
    "TYPE_MISSION",
    "TYPE_RALLY",
    "MockConfig",
    "MockServer",
    "get_flavor",
    "print_ready",
]
