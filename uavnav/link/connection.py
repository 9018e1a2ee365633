"""A MAVLink 2 connection to one vehicle: transport, GCS heartbeat, discovery, signing, dispatch.

pymavlink supplies the transports (``udpin:``, ``udpout:``, ``tcp:``, ``tcpin:``, serial) and the message
classes; this module adds what a ground station needs on top of them:

- MAVLink 2 always (fence and rally items, ``opaque_id`` and signing need it), without touching
  pymavlink's ``MAVLINK20`` environment switch or its module-global dialect;
- a 1 Hz GCS HEARTBEAT from a background thread, because vehicles that learn their peer from its first
  packet (``udpin`` on the vehicle side, PX4's and ArduPilot's GCS links) must hear from us first;
- discovery of the vehicle's system / component id from its HEARTBEAT, with a bounded wait;
- one receive thread that hands every message to the subscribers that asked for its type, so a mission
  transfer, a command and the telemetry view can run at the same time without stealing each other's
  messages (a plain ``recv_match`` loop in each would).
"""

from __future__ import annotations

import hashlib
import logging
import re
import threading
import time
from collections.abc import Callable, Iterable
from dataclasses import dataclass
from typing import Any

from pymavlink import mavutil
from pymavlink.dialects.v20 import ardupilotmega as mavlink2

from uavnav.errors import ConfigError, LinkError, LinkTimeout
from uavnav.mission.mission import Flavour

log = logging.getLogger(__name__)

MAV = mavlink2
"""The MAVLink 2 dialect module (ardupilotmega includes common): message classes and enums."""

GCS_SYSTEM_ID = 255
GCS_COMPONENT_ID = mavlink2.MAV_COMP_ID_MISSIONPLANNER  # 190, what QGroundControl and MAVProxy use

_SCHEMES = ("udpin:", "udpout:", "udp:", "tcp:", "tcpin:", "serial:")
_NOT_VEHICLES = frozenset({mavlink2.MAV_TYPE_GCS, mavlink2.MAV_TYPE_GIMBAL, mavlink2.MAV_TYPE_ADSB,
                           mavlink2.MAV_TYPE_ONBOARD_CONTROLLER})

MessageHandler = Callable[[Any], None]


@dataclass(frozen=True)
class VehicleIdentity:
    """Who answered: from the vehicle's HEARTBEAT."""

    system_id: int
    component_id: int
    autopilot: int       # MAV_AUTOPILOT (3 ArduPilot, 12 PX4)
    vehicle_type: int    # MAV_TYPE (2 quadrotor, ...)

    @property
    def flavour(self) -> Flavour:
        """Whose conventions the vehicle follows (modes, home at seq 0, mission start): ArduPilot, else
        PX4 (a generic MAVLink autopilot is driven as PX4, as QGroundControl does)."""
        return Flavour.from_firmware_type(self.autopilot)


def parse_signing_key(key: str | bytes) -> bytes:
    """A 32-byte MAVLink 2 signing key from 64 hex digits, or the SHA-256 of a passphrase.

    The passphrase form is what MAVProxy's ``signing setup`` does, so both ends can share one string.
    """
    if isinstance(key, bytes):
        if len(key) != 32:
            raise ConfigError(f"signing key has {len(key)} bytes", field="--signing-key",
                              expected="32 bytes, 64 hex digits or a passphrase")
        return key
    if not key:
        raise ConfigError("empty signing key", field="--signing-key",
                          expected="64 hex digits or a passphrase")
    if re.fullmatch(r"[0-9a-fA-F]{64}", key):
        return bytes.fromhex(key)
    return hashlib.sha256(key.encode()).digest()


def _open_transport(url: str, baud: int, source_system: int, source_component: int) -> Any:
    """pymavlink transport for ``url`` (serial: ``/dev/ttyX``, ``/dev/ttyX,BAUD``, ``serial:DEV:BAUD``)."""
    if url.startswith("serial:"):
        device, _, rate = url[len("serial:"):].partition(":")
        if rate:
            if not rate.isdigit():
                raise ConfigError(f"bad baud rate {rate!r} in {url!r}", field="--connect",
                                  expected="serial:DEVICE:BAUD")
            baud = int(rate)
        return mavutil.mavserial(device, baud=baud, source_system=source_system,
                                 source_component=source_component)
    if url.startswith(_SCHEMES):
        host_port = url.split(":", 1)[1]
        if not re.fullmatch(r"[^:]*:\d+", host_port):
            raise ConfigError(f"bad connection string {url!r}", field="--connect",
                              expected="SCHEME:HOST:PORT")
        return mavutil.mavlink_connection(url, source_system=source_system, source_component=source_component)
    if url.startswith("/") or url.upper().startswith("COM"):
        device, _, rate = url.partition(",")
        if rate:
            if not rate.isdigit():
                raise ConfigError(f"bad baud rate {rate!r} in {url!r}", field="--connect",
                                  expected="DEVICE,BAUD")
            baud = int(rate)
        return mavutil.mavserial(device, baud=baud, source_system=source_system,
                                 source_component=source_component)
    raise ConfigError(f"unknown connection string {url!r}", field="--connect",
                      expected="udpin:HOST:PORT, udpout:HOST:PORT, tcp:HOST:PORT, tcpin:HOST:PORT, "
                               "or a serial device such as /dev/ttyUSB0,57600")


# The upload's critical path is one MISSION_REQUEST(_INT) in, one MISSION_ITEM_INT out, per item;
# pymavlink's generic parser spends ~60 µs of Python on each, which on a loaded machine is most of an
# upload's time. These two (5-byte payload) are decoded directly from an unsigned MAVLink 2 datagram,
# CRC checked as pymavlink does; anything else (signed, several frames, other ids) takes pymavlink's path.
_FAST_TYPES = {cls.id: cls for cls in (mavlink2.MAVLink_mission_request_int_message,
                                       mavlink2.MAVLink_mission_request_message)}


def fast_decode(frame: bytes) -> Any | None:
    """The pymavlink message for a datagram holding exactly one unsigned MAVLink 2 MISSION_REQUEST_INT or
    MISSION_REQUEST with a valid CRC; None for anything else (the caller then uses pymavlink)."""
    n = len(frame)
    if n < 12 or frame[0] != 0xFD or frame[2] != 0 or n != 12 + frame[1]:
        return None
    msg_id = frame[7] | frame[8] << 8 | frame[9] << 16
    cls = _FAST_TYPES.get(msg_id)
    if cls is None:
        return None
    plen = frame[1]
    crc = mavlink2.x25crc(frame[1:10 + plen])
    crc.accumulate(bytes((cls.crc_extra,)))
    if crc.crc != frame[10 + plen] | frame[11 + plen] << 8:
        return None
    payload = frame[10:10 + plen].ljust(cls.unpacker.size, b"\0")
    seq, target_system, target_component, mission_type = cls.unpacker.unpack(payload[:cls.unpacker.size])
    msg = cls(target_system, target_component, seq, mission_type)
    msg._header = mavlink2.MAVLink_header(msg_id, 0, frame[3], plen, frame[4], frame[5], frame[6])
    msg._msgbuf = bytearray(frame)
    msg._payload = payload
    msg._crc = crc.crc
    return msg


class Subscription:
    """A handle from :meth:`MavConnection.subscribe`; ``close()`` (or ``with``) unsubscribes."""

    def __init__(self, conn: MavConnection, handler: MessageHandler, types: frozenset[str] | None) -> None:
        self._conn = conn
        self.handler = handler
        self.types = types

    def close(self) -> None:
        self._conn._unsubscribe(self)

    def __enter__(self) -> Subscription:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


class MavConnection:
    """One MAVLink 2 link to one vehicle. Open with :meth:`open`; thread-safe ``send`` and ``subscribe``."""

    def __init__(self, transport: Any, url: str, *, source_system: int = GCS_SYSTEM_ID,
                 source_component: int = GCS_COMPONENT_ID, heartbeat_hz: float = 1.0) -> None:
        self.url = url
        self._transport = transport
        # Our own MAVLink 2 encoder/parser: pymavlink would pick v1 unless MAVLINK20 is in the environment.
        self.mav = mavlink2.MAVLink(transport, srcSystem=source_system, srcComponent=source_component)
        self.mav.robust_parsing = True
        transport.mav = self.mav
        transport.WIRE_PROTOCOL_VERSION = "2.0"
        transport.first_byte = False  # stops pymavlink's auto-switch, which rewrites os.environ
        self.source_system = source_system
        self.source_component = source_component
        self.identity: VehicleIdentity | None = None
        self._send_lock = threading.Lock()
        self._subs_lock = threading.Lock()
        self._subs: tuple[Subscription, ...] = ()
        self._stop = threading.Event()
        self._heartbeat_period_s = 1.0 / heartbeat_hz if heartbeat_hz > 0 else 0.0
        self._rx_thread = threading.Thread(target=self._receive_loop, name=f"mav-rx {url}", daemon=True)
        self._hb_thread = threading.Thread(target=self._heartbeat_loop, name=f"mav-hb {url}", daemon=True)
        self.rx_error: BaseException | None = None
        self.messages_received = 0

    # ------------------------------------------------------------------ life cycle
    @classmethod
    def open(cls, url: str, *, baud: int = 57600, source_system: int = GCS_SYSTEM_ID,
             source_component: int = GCS_COMPONENT_ID, signing_key: str | bytes | None = None,
             heartbeat_hz: float = 1.0, wait_heartbeat: bool = True, timeout_s: float = 10.0,
             target_system: int | None = None) -> MavConnection:
        """Open ``url``, start the heartbeat and receive threads, and (by default) wait for the vehicle.

        Raises ``ConfigError`` for a malformed URL, ``LinkError`` when the transport cannot be opened and
        ``LinkTimeout`` (naming the URL) when no vehicle heartbeat arrives within ``timeout_s``.
        """
        key = parse_signing_key(signing_key) if signing_key is not None else None
        try:
            transport = _open_transport(url, baud, source_system, source_component)
        except ConfigError:
            raise
        except Exception as exc:  # pymavlink raises bare OSError / SerialException / socket.error
            raise LinkError(f"cannot open {url}: {exc}") from exc
        conn = cls(transport, url, source_system=source_system, source_component=source_component,
                   heartbeat_hz=heartbeat_hz)
        if key is not None:
            conn.enable_signing(key)
        conn.start()
        if wait_heartbeat:
            try:
                conn.wait_vehicle(timeout_s, target_system=target_system)
            except BaseException:
                conn.close()
                raise
        return conn

    def enable_signing(self, key: bytes, *, link_id: int = 1) -> None:
        """Sign everything we send; accept only correctly signed messages from now on."""
        with self._send_lock:
            epoch_offset = 1420070400  # MAVLink signing timestamps count 10 µs since 2015-01-01
            self.mav.signing.secret_key = key
            self.mav.signing.sign_outgoing = True
            self.mav.signing.allow_unsigned_callback = None
            self.mav.signing.link_id = link_id
            self.mav.signing.timestamp = int((max(time.time(), epoch_offset) - epoch_offset) * 1e5)

    def start(self) -> None:
        self._rx_thread.start()
        if self._heartbeat_period_s:
            self._hb_thread.start()

    def close(self) -> None:
        """Stop both threads and close the transport. Idempotent."""
        if self._stop.is_set():
            return
        self._stop.set()
        for thread in (self._hb_thread, self._rx_thread):
            if thread.is_alive():
                thread.join(timeout=2.0)
        try:
            self._transport.close()
        except Exception as exc:  # closing a dead serial port or socket must not mask the real error
            log.debug("closing %s: %s", self.url, exc)

    @property
    def closed(self) -> bool:
        return self._stop.is_set()

    def __enter__(self) -> MavConnection:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    # ------------------------------------------------------------------ sending
    def send(self, msg: Any) -> None:
        """Send one pymavlink message object (e.g. ``MAV.MAVLink_mission_count_message(...)``)."""
        if self._stop.is_set():
            raise LinkError(f"connection to {self.url} is closed")
        with self._send_lock:
            try:
                self.mav.send(msg)
            except OSError as exc:
                # udpin before the peer is known has nowhere to send; TCP peers may go away
                log.debug("send %s to %s failed: %s", msg.get_type(), self.url, exc)

    def _heartbeat_loop(self) -> None:
        hb = mavlink2.MAVLink_heartbeat_message(
            mavlink2.MAV_TYPE_GCS, mavlink2.MAV_AUTOPILOT_INVALID, 0, 0, mavlink2.MAV_STATE_ACTIVE, 3)
        while not self._stop.is_set():
            try:
                self.send(hb)
            except LinkError:
                return
            self._stop.wait(self._heartbeat_period_s)

    # ------------------------------------------------------------------ receiving
    def subscribe(self, handler: MessageHandler, types: Iterable[str] | None = None) -> Subscription:
        """Call ``handler(msg)`` on the receive thread for each message of ``types`` (all if None).

        Handlers must be quick and must not block: they run on the one receive thread.
        """
        sub = Subscription(self, handler, frozenset(types) if types is not None else None)
        with self._subs_lock:
            self._subs = (*self._subs, sub)
        return sub

    def _unsubscribe(self, sub: Subscription) -> None:
        with self._subs_lock:
            self._subs = tuple(s for s in self._subs if s is not sub)

    def _receive_loop(self) -> None:
        transport = self._transport
        # UDP: parse whole datagrams ourselves. pymavlink's recv_msg adds per-message bookkeeping
        # (packet-loss counters, per-system state) we do not use, and this loop is on the critical path
        # of every mission item. Other transports keep recv_msg's stream handling.
        datagrams = isinstance(transport, mavutil.mavudp)
        while not self._stop.is_set():
            try:
                if datagrams:
                    data = transport.recv()
                    fast = fast_decode(data) if data and self.mav.signing.secret_key is None else None
                    msgs = [fast] if fast is not None else (self.mav.parse_buffer(data) if data else None)
                else:
                    msg = transport.recv_msg()
                    msgs = [msg] if msg is not None else None
            except mavlink2.MAVError as exc:  # e.g. a frame signed with another key: drop it, go on
                log.debug("dropped a frame from %s: %s", self.url, exc)
                continue
            except Exception as exc:  # a dead socket or port: stop, and tell waiters through rx_error
                if self._stop.is_set():
                    return
                self.rx_error = exc
                log.warning("receive from %s failed: %s", self.url, exc)
                self._stop.wait(0.2)
                continue
            if not msgs:
                transport.select(0.05)
                continue
            for msg in msgs:
                self._dispatch(msg)

    def _dispatch(self, msg: Any) -> None:
        mtype = msg.get_type()
        if mtype == "BAD_DATA":
            return
        self.messages_received += 1
        for sub in self._subs:  # a tuple snapshot: subscribe/unsubscribe from handlers is safe
            if sub.types is None or mtype in sub.types:
                try:
                    sub.handler(msg)
                except Exception:
                    log.exception("handler for %s raised", mtype)

    # ------------------------------------------------------------------ discovery
    def wait_vehicle(self, timeout_s: float, *, target_system: int | None = None) -> VehicleIdentity:
        """Wait for the first vehicle HEARTBEAT (from ``target_system`` if given) and remember who it is."""
        found: list[VehicleIdentity] = []
        got = threading.Event()

        def on_heartbeat(msg: Any) -> None:
            if got.is_set() or msg.type in _NOT_VEHICLES or msg.autopilot == mavlink2.MAV_AUTOPILOT_INVALID:
                return
            if target_system is not None and msg.get_srcSystem() != target_system:
                return
            found.append(VehicleIdentity(msg.get_srcSystem(), msg.get_srcComponent(), msg.autopilot,
                                         msg.type))
            got.set()

        with self.subscribe(on_heartbeat, ("HEARTBEAT",)):
            if not got.wait(timeout_s):
                who = f"system {target_system}" if target_system is not None else "any vehicle"
                raise LinkTimeout(f"no HEARTBEAT from {who} on {self.url} within {timeout_s:g} s")
        self.identity = found[0]
        log.info("vehicle on %s: system %d component %d, %s", self.url, self.identity.system_id,
                 self.identity.component_id, self.identity.flavour)
        return self.identity

    @property
    def target_system(self) -> int:
        if self.identity is None:
            raise LinkError(f"no vehicle discovered on {self.url} yet")
        return self.identity.system_id

    @property
    def target_component(self) -> int:
        if self.identity is None:
            raise LinkError(f"no vehicle discovered on {self.url} yet")
        return self.identity.component_id
