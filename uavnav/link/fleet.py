"""Several vehicles on one link: discovery, addressing by system id, and concurrent verified uploads.

    with FleetConnection.open("udpin:127.0.0.1:14550") as link:
        vehicles = [Vehicle.attach(link, ident.system_id) for ident in link.vehicles(count=4)]
        reports = upload_missions([(v, mission_for(v)) for v in vehicles])

A :class:`FleetConnection` is a :class:`MavConnection` (one socket, one receive thread, one GCS
heartbeat) that keeps a :class:`~uavnav.link.roster.Roster` of the autopilots heard on it, and gives
each vehicle a :class:`SystemLink`: the connection as one vehicle sees it. Through it a vehicle

- hears only messages of its own system id (its telemetry, command answers and mission transfers are
  its own, whatever the others send);
- sends only to its own system: on a ``udpin`` link, where each vehicle sends from an address of its
  own, a message with a ``target_system`` goes to the address that system was last heard from, not to
  every peer as pymavlink's ``udpin`` does (:class:`RoutedUdp`); messages for everyone (our HEARTBEAT)
  still go to all;
- is refused anything once a second vehicle answers with its system id, and any arming command
  (ARM, NAV_TAKEOFF, MISSION_START) until it has been heard long enough to be sure it is one vehicle
  (:class:`~uavnav.errors.DuplicateSystemId`).

``Vehicle.connect(url, system_id=K)`` opens (or joins) the one shared FleetConnection of ``url`` in
this process, so several Vehicles of one URL share its socket; ``Vehicle.connect(url)`` without a
system id is the one-vehicle link it always was.
"""

from __future__ import annotations

import collections
import concurrent.futures
import contextlib
import errno
import logging
import threading
import time
from collections.abc import Iterable, Iterator, Mapping, Sequence
from dataclasses import replace
from typing import TYPE_CHECKING, Any

from pymavlink import mavutil

from uavnav.errors import FleetUploadError, LinkError, LinkTimeout, UavnavError
from uavnav.link.connection import (
    _ID_BY_NAME,
    MAV,
    MavConnection,
    MessageHandler,
    RawHandler,
    Subscription,
    TimerHandler,
    VehicleIdentity,
)
from uavnav.link.framing import crc_ok
from uavnav.link.roster import Roster
from uavnav.link.urls import no_answer_hint, pymavlink_url

if TYPE_CHECKING:
    from uavnav.link.plan import PlanUploadReport
    from uavnav.link.vehicle import Vehicle

log = logging.getLogger(__name__)

_UDP_MAX = 65535
_ARMING = frozenset({MAV.MAV_CMD_MISSION_START, MAV.MAV_CMD_NAV_TAKEOFF})


class RoutedUdp(mavutil.mavudp):
    """pymavlink's ``udpin`` socket, knowing which address each system id sends from.

    ``write`` sends to ``dest`` when the connection set one (under its send lock), else to every peer
    as ``mavudp`` does. Each datagram's frames are looked at by their headers only: the sender's
    system id gives the route, and a HEARTBEAT (CRC checked) goes to ``on_heartbeat`` with the address.
    """

    routes: dict[int, tuple[str, int]]
    dest: tuple[str, int] | None
    on_heartbeat: Any

    @classmethod
    def adopt(cls, transport: mavutil.mavudp) -> RoutedUdp:
        """The socket pymavlink opened, routed from now on (its class swapped in place, so every
        ``isinstance(..., mavudp)`` of the receive loop still holds)."""
        transport.__class__ = cls
        routed: RoutedUdp = transport  # type: ignore[assignment]
        routed.routes, routed.dest, routed.on_heartbeat = {}, None, None
        return routed

    def recv(self, n: int | None = None) -> bytes | str:
        try:
            data, addr = self.port.recvfrom(_UDP_MAX)
        except OSError as exc:
            if exc.errno in (errno.EAGAIN, errno.EWOULDBLOCK, errno.ECONNREFUSED):
                return ""
            raise
        self.note_datagram(data, addr)
        return data

    def note_datagram(self, data: bytes, addr: tuple[str, int]) -> None:
        """What ``mavudp.recv`` records of a peer, and the route of every system id in ``data``."""
        self.clients.add(addr)
        self.clients_last_alive[addr] = time.time()
        i, n = 0, len(data)
        while i + 10 <= n:
            magic = data[i]
            if magic == 0xFD:
                length = 12 + data[i + 1] + (13 if data[i + 2] & 1 else 0)
                sysid, compid, payload = data[i + 5], data[i + 6], i + 10
                msgid = data[i + 7] | data[i + 8] << 8 | data[i + 9] << 16
            elif magic == 0xFE:
                length = 8 + data[i + 1]
                sysid, compid, payload = data[i + 3], data[i + 4], i + 6
                msgid = data[i + 5]
            else:
                return  # not a frame start: a garbled datagram says nothing of who sent it
            if i + length > n:
                return
            self.routes[sysid] = addr
            if msgid == 0 and self.on_heartbeat is not None and crc_ok(data[i:i + length]):
                body = bytes(data[payload:payload + data[i + 1]]).ljust(9, b"\0")  # (MAVLink 2 trims zeros)
                self.on_heartbeat(sysid, compid, body[4], body[5], f"{addr[0]}:{addr[1]}")
            i += length

    def write(self, buf: bytes) -> None:
        dest = self.dest
        if dest is None:
            super().write(buf)
            return
        try:
            self.port.sendto(buf, dest)
        except OSError as exc:
            log.debug("send to %s failed: %s", dest, exc)


class FleetConnection(MavConnection):
    """One MAVLink link carrying several vehicles. Open with :meth:`open` (no vehicle is waited for);
    :meth:`vehicles` finds them, :meth:`system` gives one vehicle's :class:`SystemLink`."""

    def __init__(self, transport: Any, url: str, **kw: Any) -> None:
        routed = None
        if isinstance(transport, mavutil.mavudp) and transport.udp_server:
            routed = RoutedUdp.adopt(transport)
        super().__init__(transport, url, **kw)
        self._send_lock = threading.RLock()  # type: ignore[assignment]  # (send sets the route, then sends)
        self.routed = routed
        self.roster = Roster(url)
        self._users = 0
        self._asked_version: set[int] = set()
        if routed is not None:
            routed.on_heartbeat = self.roster.heartbeat
        else:  # TCP, serial: one peer, no addresses; heartbeats as messages
            self.subscribe(lambda m: self.roster.heartbeat(m.get_srcSystem(), m.get_srcComponent(), m.type,
                                                           m.autopilot), ("HEARTBEAT",))
        self.subscribe(lambda m: self.roster.autopilot_version(m.get_srcSystem(), m.uid, bytes(m.uid2)),
                       ("AUTOPILOT_VERSION",))

    def _update_wanted(self) -> None:
        """As MavConnection's, and one raw handler more per type that only vehicles want, each with a
        raw handler of its own (several uploads at once): it hands each frame to its system's, so
        concurrent transfers keep the raw fast path one transfer alone has."""
        super()._update_wanted()
        raw = dict(self._reader.raw)
        for name in {n for s in self._subs for n in s.raw}:
            wanting = [s for s in self._subs if s.types is None or name in s.types]
            systems = {getattr(s, "system_id", None) for s in wanting}
            if len(wanting) < 2 or None in systems or len(systems) != len(wanting) or \
                    not all(name in s.raw for s in wanting):
                continue
            table = {s.system_id: s.raw[name] for s in wanting}  # type: ignore[attr-defined]
            raw[_ID_BY_NAME[name]] = lambda frame, t=table: (h := t.get(frame[5])) is not None and h(frame)
        self._reader.raw = raw

    def refresh_wanted(self) -> None:
        with self._subs_lock:
            self._update_wanted()

    @classmethod
    def open(cls, url: str, *, wait_heartbeat: bool = False, **kw: Any) -> FleetConnection:  # type: ignore[override]
        """Open ``url`` as :meth:`MavConnection.open` does, without waiting for a vehicle by default."""
        conn = super().open(url, wait_heartbeat=wait_heartbeat, **kw)
        assert isinstance(conn, FleetConnection)
        return conn

    # ------------------------------------------------------------------ sending, routed
    def send(self, msg: Any, *, everywhere: bool = False) -> None:
        """Send ``msg``: to the address its ``target_system`` was heard from (``everywhere``: to all)."""
        target = int(getattr(msg, "target_system", 0) or 0)
        if target:
            self.roster.check(target)
        routed = self.routed
        if routed is None:
            super().send(msg)
            return
        with self._send_lock:
            routed.dest = None if everywhere or not target else routed.routes.get(target)
            try:
                super().send(msg)
            finally:
                routed.dest = None

    def send_many(self, msgs: Sequence[Any]) -> None:
        targets = {int(getattr(m, "target_system", 0) or 0) for m in msgs}
        if len(targets) != 1 or self.routed is None:
            for msg in msgs:
                self.send(msg)
            return
        target = targets.pop()
        if target:
            self.roster.check(target)
        with self._send_lock:
            self.routed.dest = self.routed.routes.get(target) if target else None
            try:
                super().send_many(msgs)
            finally:
                self.routed.dest = None

    # ------------------------------------------------------------------ discovery
    def vehicles(self, count: int | None = None, *, timeout_s: float = 10.0,
                 settle_s: float = 2.5) -> list[VehicleIdentity]:
        """The autopilots on the link, by system id: at least ``count`` of them (LinkTimeout if fewer come
        within ``timeout_s``), or (``count=None``) all heard within ``settle_s``. Each is heard for the
        roster's ``confirm_s`` first, and asked for AUTOPILOT_VERSION (its uid); a system id two vehicles
        answer to raises :class:`~uavnav.errors.DuplicateSystemId`."""
        roster = self.roster
        t0 = time.monotonic()

        def enough(r: Roster) -> bool:
            self._ask_versions(r.systems())
            if any(r.duplicates):
                return True
            found = r.systems()
            if count is not None and len(found) < count:
                return False
            if count is None and time.monotonic() - t0 < settle_s:
                return False
            return all(r.confirmed(s) for s in found)

        ok = roster.wait(enough, max(timeout_s, settle_s) if count is None else timeout_s)
        for sysid in sorted(roster.duplicates):
            roster.check(sysid)
        found = roster.systems()
        if not ok and (count is not None and len(found) < count):
            raise LinkTimeout(f"{len(found)} of {count} vehicles on {self.url} within {timeout_s:g} s "
                              f"(systems {found or 'none'}); {no_answer_hint(self.url)}")
        return [ident for s in found if (ident := roster.identity(s)) is not None]

    def _ask_versions(self, systems: Iterable[int]) -> None:
        for sysid in systems:
            if sysid in self._asked_version:
                continue
            self._asked_version.add(sysid)
            ident = self.roster.identity(sysid)
            # to every peer: a second vehicle with this id answers too, with its own uid (a duplicate
            # already known, or a closed link, the caller sees anyway)
            with contextlib.suppress(UavnavError):
                self.send(MAV.MAVLink_command_long_message(
                    sysid, ident.component_id if ident else 0, MAV.MAV_CMD_REQUEST_MESSAGE, 0,
                    MAV.MAVLINK_MSG_ID_AUTOPILOT_VERSION, 0, 0, 0, 0, 0, 0), everywhere=True)

    def wait_system(self, system_id: int, timeout_s: float = 10.0) -> VehicleIdentity:
        """The identity of ``system_id`` once its HEARTBEAT has come (LinkTimeout after ``timeout_s``)."""
        if not self.roster.wait(lambda r: r.identity(system_id) is not None, timeout_s):
            heard = self.roster.systems() or "none"
            raise LinkTimeout(f"no HEARTBEAT from system {system_id} on {self.url} within {timeout_s:g} s "
                              f"(heard: systems {heard}); {no_answer_hint(self.url)}")
        self._ask_versions([system_id])
        self.roster.check(system_id)
        ident = self.roster.identity(system_id)
        assert ident is not None
        return ident

    def system(self, system_id: int, *, timeout_s: float = 10.0) -> SystemLink:
        """The link as vehicle ``system_id`` sees it (waits up to ``timeout_s`` for its HEARTBEAT)."""
        return SystemLink(self, self.wait_system(system_id, timeout_s))

    # ------------------------------------------------------------------ sharing one URL in a process
    def _acquire(self) -> None:
        with _SHARED_LOCK:
            self._users += 1

    def release(self) -> None:
        """One user fewer of a :func:`shared_link`; the last one closes it."""
        with _SHARED_LOCK:
            self._users -= 1
            if self._users > 0:
                return
            for key, conn in list(_SHARED.items()):
                if conn is self:
                    del _SHARED[key]
        self.close()


_SHARED: dict[str, FleetConnection] = {}
_SHARED_LOCK = threading.Lock()


def shared_link(url: str, **open_kw: Any) -> FleetConnection:
    """The process's one FleetConnection of ``url`` (opened on first use with ``open_kw``; later users
    get it as it is); call :meth:`FleetConnection.release` when done."""
    key = pymavlink_url(url)
    with _SHARED_LOCK:
        conn = _SHARED.get(key)
        if conn is not None and not conn.closed:
            conn._users += 1
            return conn
    conn = FleetConnection.open(url, **open_kw)
    with _SHARED_LOCK:
        other = _SHARED.get(key)
        if other is not None and not other.closed:  # opened meanwhile by another thread
            other._users += 1
            conn.close()
            return other
        _SHARED[key] = conn
        conn._users = 1
    return conn


def _arms(msg: Any) -> bool:
    if msg.get_type() not in ("COMMAND_LONG", "COMMAND_INT"):
        return False
    if msg.command == MAV.MAV_CMD_COMPONENT_ARM_DISARM:
        return msg.param1 == 1
    return msg.command in _ARMING


class SystemLink:
    """One vehicle's view of a :class:`FleetConnection`: what a :class:`Vehicle` (and its mission client,
    telemetry and machines) uses of a MavConnection, for one system id. ``close()`` detaches this vehicle
    (a transfer in flight ends); the shared link closes only with ``owns_link`` (``Vehicle.connect``)."""

    def __init__(self, fleet: FleetConnection, identity: VehicleIdentity, *, owns_link: bool = False) -> None:
        self.fleet = fleet
        self.identity = identity
        self.url = fleet.url
        self.source_system = fleet.source_system
        self.source_component = fleet.source_component
        self.owns_link = owns_link
        self._closed = threading.Event()

    @property
    def system_id(self) -> int:
        return self.identity.system_id

    @property
    def target_system(self) -> int:
        return self.identity.system_id

    @property
    def target_component(self) -> int:
        return self.identity.component_id

    @property
    def closed(self) -> bool:
        return self._closed.is_set() or self.fleet.closed

    @property
    def rx_error(self) -> BaseException | None:
        return self.fleet.rx_error

    @property
    def rx_errors(self) -> int:
        return self.fleet.rx_errors

    @property
    def messages_received(self) -> int:
        return self.fleet.messages_received

    def close(self) -> None:
        if self._closed.is_set():
            return
        self._closed.set()
        if self.owns_link:
            self.fleet.release()

    def before_command(self, command: int, params: Sequence[float]) -> None:
        """Called by :class:`Vehicle` before it sends a command (on its own thread, outside the receive
        thread's locks): an arming one waits until this system id is known to be one vehicle."""
        if command in _ARMING or (command == MAV.MAV_CMD_COMPONENT_ARM_DISARM and params and params[0] == 1):
            self.fleet.roster.wait_confirmed(self.system_id)

    def send(self, msg: Any) -> None:
        if self._closed.is_set():
            raise LinkError(f"system {self.system_id} on {self.url} is detached")
        roster = self.fleet.roster
        roster.check(self.system_id)
        if _arms(msg) and not roster.confirmed(self.system_id):  # (no waiting here: see before_command)
            raise LinkError(f"system {self.system_id} on {self.url} is not known to be one vehicle yet")
        self.fleet.send(msg)

    def send_many(self, msgs: Sequence[Any]) -> None:
        if self._closed.is_set():
            raise LinkError(f"system {self.system_id} on {self.url} is detached")
        self.fleet.send_many(msgs)

    def subscribe(self, handler: MessageHandler, types: Iterable[str] | None = None, *,
                  timer: TimerHandler | None = None,
                  raw: Mapping[str, RawHandler] | None = None) -> Subscription:
        """:meth:`MavConnection.subscribe`, for messages of this system id only."""
        sysid = self.system_id

        def mine(msg: Any) -> None:
            if msg.get_srcSystem() == sysid:
                handler(msg)

        def only_mine(fn: RawHandler) -> RawHandler:
            # an unsigned MAVLink 2 frame: system id at byte 5; another's is declined (decoded, then
            # dropped by ``mine``)
            return lambda frame: frame[5] == sysid and fn(frame)

        wrapped = {name: only_mine(fn) for name, fn in (raw or {}).items()}
        sub = self.fleet.subscribe(mine, types, timer=timer, raw=wrapped or None)
        if wrapped:  # a vehicle's: its raw frames are told from the others' (FleetConnection._update_wanted)
            sub.system_id = sysid  # type: ignore[attr-defined]
            self.fleet.refresh_wanted()
        return sub

    def wake(self) -> None:
        self.fleet.wake()


def attach_link(conn: MavConnection, system_id: int, timeout_s: float) -> SystemLink:
    """``system_id``'s view of ``conn``, which must be a :class:`FleetConnection`."""
    if not isinstance(conn, FleetConnection):
        raise LinkError(f"{conn.url} was opened for one vehicle; open it with FleetConnection.open(url) "
                        "to attach several")
    return conn.system(system_id, timeout_s=timeout_s)


def open_system(url: str, system_id: int, *, timeout_s: float = 10.0, **open_kw: Any) -> SystemLink:
    """``system_id``'s view of this process's shared link of ``url`` (closing the view releases it)."""
    fleet = shared_link(url, **open_kw)
    try:
        return SystemLink(fleet, fleet.wait_system(system_id, timeout_s), owns_link=True)
    except BaseException:
        fleet.release()
        raise


def _link_of(vehicle: Vehicle) -> Any:
    conn = vehicle.conn
    return conn.fleet if isinstance(conn, SystemLink) else conn


@contextlib.contextmanager
def _patient(vehicle: Vehicle, sharing: int) -> Iterator[None]:
    """While ``sharing`` transfers run on the vehicle's link, its adaptive timeouts start no lower than
    ``sharing`` times the usual floor: every answer then waits behind the others' on the one receive
    thread (and, for SITL, the one CPU), and a floor tuned for one transfer fired hundreds of needless
    resends in eight at once on loopback (each one work for both ends). The spec's caps stay."""
    client = vehicle.missions
    config = client.config
    if sharing > 1:
        client.config = replace(config, min_timeout_s=config.min_timeout_s * sharing)
    try:
        yield
    finally:
        client.config = config


def upload_missions(uploads: Iterable[tuple[Vehicle, Any]], **upload_kw: Any) -> list[PlanUploadReport]:
    """Upload a mission to each vehicle at once (a thread each) and verify each as
    :meth:`Vehicle.upload_mission` does; the reports in the order given. Raises
    :class:`~uavnav.errors.FleetUploadError` naming every vehicle whose upload failed, after all ended."""
    pairs = list(uploads)
    if not pairs:
        return []
    names = [f"system {v.identity.system_id} on {v.conn.url}" for v, _ in pairs]
    sharing = collections.Counter(id(_link_of(v)) for v, _ in pairs)
    with contextlib.ExitStack() as patience:
        for v, _ in pairs:
            patience.enter_context(_patient(v, sharing[id(_link_of(v))]))
        with concurrent.futures.ThreadPoolExecutor(len(pairs), thread_name_prefix="fleet-upload") as pool:
            futures = [pool.submit(v.upload_mission, mission, **upload_kw) for v, mission in pairs]
    reports: dict[str, PlanUploadReport] = {}
    errors: dict[str, BaseException] = {}
    for name, future in zip(names, futures, strict=True):
        exc = future.exception()
        if exc is None:
            reports[name] = future.result()
        elif isinstance(exc, UavnavError):
            errors[name] = exc
        else:
            raise exc
    if errors:
        raise FleetUploadError(errors, reports)
    return [reports[name] for name in names]


