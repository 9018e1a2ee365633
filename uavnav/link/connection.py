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

import contextlib
import hashlib
import logging
import os
import re
import select
import socket
import threading
import time
from collections.abc import Callable, Iterable, Mapping, Sequence
from dataclasses import dataclass
from typing import Any

from pymavlink import mavutil
from pymavlink.dialects.v20 import ardupilotmega as mavlink2

from uavnav.errors import ConfigError, LinkError, LinkTimeout
from uavnav.link.framing import FrameReader, RawFrame, encode, fast_encodable
from uavnav.link.pump import PumpedUdp
from uavnav.link.signing import SignatureVerifier, wall_timestamp
from uavnav.link.urls import no_answer_hint, pymavlink_url
from uavnav.mission.mission import Flavour

log = logging.getLogger(__name__)
_pymavlink_log = logging.getLogger("pymavlink")


def _pymavlink_print(*args: Any, **_kw: Any) -> None:
    _pymavlink_log.warning(" ".join(str(a) for a in args))


# pymavlink prints connection retries ("[Errno 111] Connection refused sleeping") and socket resets on
# stdout, which is the user's data channel (`--json`, `download --out -`): they go to the log (stderr)
mavutil.print = _pymavlink_print  # type: ignore[attr-defined]

MAV = mavlink2
"""The MAVLink 2 dialect module (ardupilotmega includes common): message classes and enums."""

GCS_SYSTEM_ID = 255
GCS_COMPONENT_ID = mavlink2.MAV_COMP_ID_MISSIONPLANNER  # 190, what QGroundControl and MAVProxy use

_SCHEMES = ("udpin:", "udpout:", "udp:", "tcp:", "tcpin:", "serial:")
_NOT_VEHICLES = frozenset({mavlink2.MAV_TYPE_GCS, mavlink2.MAV_TYPE_GIMBAL, mavlink2.MAV_TYPE_ADSB,
                           mavlink2.MAV_TYPE_ONBOARD_CONTROLLER})

_ID_BY_NAME = {cls.msgname: msg_id for msg_id, cls in mavlink2.mavlink_map.items()}

MessageHandler = Callable[[Any], None]
TimerHandler = Callable[[], float | None]
RawHandler = Callable[[bytes], bool]
"""Called on the receive thread; returns when (``time.monotonic()``) it wants to be called again, or None."""

ACCEPT_UNSIGNED = frozenset({mavlink2.MAVLINK_MSG_ID_RADIO_STATUS, mavlink2.MAVLINK_MSG_ID_RADIO})
"""What a signing GCS still takes unsigned: what a radio modem injects itself (ArduPilot's accept list)."""

IDLE_WAIT_S = 0.05  # the longest the receive thread sleeps without a timer asking for less

RCVBUF_BYTES = 4 << 20
"""Receive buffer asked for on UDP sockets (the kernel grants at most net.core.rmem_max). The default
(~208 KiB, and each datagram costs a whole buffer slot) overflowed while the receive thread was behind
or descheduled: the real PX4 at speedup 10 floods the link, and what the kernel drops there may be a
mission item or a request we then wait a timeout for (docs/link.md). Not on TCP, which drops nothing
(it flow-controls) and whose receive buffer the kernel grows by itself; a fixed SO_RCVBUF turns that
autotuning off."""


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
    url = pymavlink_url(url, baud=baud)  # either spelling (MAVSDK's too), checked before any socket opens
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


class Subscription:
    """A handle from :meth:`MavConnection.subscribe`; ``close()`` (or ``with``) unsubscribes."""

    def __init__(self, conn: MavConnection, handler: MessageHandler, types: frozenset[str] | None,
                 timer: TimerHandler | None = None, raw: Mapping[str, RawHandler] | None = None) -> None:
        self._conn = conn
        self.handler = handler
        self.types = types
        self.timer = timer
        self.raw = dict(raw or {})

    def close(self) -> None:
        self._conn._unsubscribe(self)

    def __enter__(self) -> Subscription:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


class MavConnection:
    """One MAVLink 2 link to one vehicle. Open with :meth:`open`; thread-safe ``send`` and ``subscribe``."""

    def __init__(self, transport: Any, url: str, *, source_system: int = GCS_SYSTEM_ID,
                 source_component: int = GCS_COMPONENT_ID, heartbeat_hz: float = 1.0,
                 pump: bool = False) -> None:
        self.url = url
        self._transport = transport
        # Our own MAVLink 2 encoder/parser: pymavlink would pick v1 unless MAVLINK20 is in the environment.
        self.mav = mavlink2.MAVLink(transport, srcSystem=source_system, srcComponent=source_component)
        self.mav.robust_parsing = True
        transport.mav = self.mav
        port = getattr(transport, "port", None)
        if isinstance(port, socket.socket) and port.type == socket.SOCK_DGRAM and RCVBUF_BYTES:
            with contextlib.suppress(OSError):
                port.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, RCVBUF_BYTES)
        transport.WIRE_PROTOCOL_VERSION = "2.0"
        transport.first_byte = False  # stops pymavlink's auto-switch, which rewrites os.environ
        self.source_system = source_system
        self.source_component = source_component
        self.identity: VehicleIdentity | None = None
        self._send_lock = threading.Lock()
        self._subs_lock = threading.Lock()
        self._subs: tuple[Subscription, ...] = ()
        self._stop = threading.Event()
        self._close_hooks: list[Callable[[], None]] = []
        self._heartbeat_period_s = 1.0 / heartbeat_hz if heartbeat_hz > 0 else 0.0
        self._rx_thread = threading.Thread(target=self._receive_loop, name=f"mav-rx {url}", daemon=True)
        self._hb_thread = threading.Thread(target=self._heartbeat_loop, name=f"mav-hb {url}", daemon=True)
        self.rx_error: BaseException | None = None
        self.rx_errors = 0  # how many times the receive thread failed (a transfer watching it fails at once)
        # wakes the receive thread from its wait (a new timer deadline); a socket pair, so select sees it
        self._wake_r, self._wake_w = socket.socketpair()
        self._wake_r.setblocking(False)
        self._wake_w.setblocking(False)
        self.messages_received = 0
        self._reader = FrameReader(self.mav)
        self._update_wanted()
        if pump and isinstance(transport, mavutil.mavudp) and os.name == "posix":   # (pass_fds)
            self._transport = PumpedUdp(transport)   # configured above; from now on only its sender

    # ------------------------------------------------------------------ life cycle
    @classmethod
    def open(cls, url: str, *, baud: int = 57600, source_system: int = GCS_SYSTEM_ID,
             source_component: int = GCS_COMPONENT_ID, signing_key: str | bytes | None = None,
             heartbeat_hz: float = 1.0, wait_heartbeat: bool = True, timeout_s: float = 10.0,
             target_system: int | None = None, pump: bool = False) -> MavConnection:
        """Open ``url``, start the heartbeat and receive threads, and (by default) wait for the vehicle.

        ``pump``: a UDP link's datagrams are received by a child process (:mod:`uavnav.link.pump`), for
        long sessions whose caller computes while a fast vehicle streams; it adds a hop to each round
        trip, so one-shot transfers go without.

        Raises ``ConfigError`` for a malformed URL, ``LinkError`` when the transport cannot be opened and
        ``LinkTimeout`` (naming the URL) when no vehicle heartbeat arrives within ``timeout_s``.
        """
        key = parse_signing_key(signing_key) if signing_key is not None else None
        try:
            transport = _open_transport(url, baud, source_system, source_component)
        except ConfigError:
            raise
        except Exception as exc:  # pymavlink raises bare OSError / SerialException / socket.error
            raise LinkError(f"cannot open {url}: {exc}; {no_answer_hint(url)}") from exc
        conn = cls(transport, url, source_system=source_system, source_component=source_component,
                   heartbeat_hz=heartbeat_hz, pump=pump)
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
        signing = self.mav.signing
        with self._send_lock:
            signing.secret_key = key
            signing.sign_outgoing = True
            signing.allow_unsigned_callback = None
            signing.link_id = link_id
            signing.timestamp = max(signing.timestamp, wall_timestamp())
        # Received frames are checked by our verifier, not pymavlink's (signing.py says why). Our own
        # outgoing timestamp is the newest of the two clocks, as the spec asks.
        self._reader.verifier = SignatureVerifier(
            key, accept_unsigned=ACCEPT_UNSIGNED,
            local_timestamp=lambda: max(signing.timestamp, wall_timestamp()))

    def start(self) -> None:
        self._rx_thread.start()
        if self._heartbeat_period_s:
            self._hb_thread.start()

    def close(self) -> None:
        """Stop both threads and close the transport. Idempotent."""
        if self._stop.is_set():
            return
        self._stop.set()
        for hook in list(self._close_hooks):
            hook()
        self.wake()
        for thread in (self._hb_thread, self._rx_thread):
            if thread.is_alive():
                thread.join(timeout=2.0)
        try:
            self._transport.close()
        except Exception as exc:  # closing a dead serial port or socket must not mask the real error
            log.debug("closing %s: %s", self.url, exc)
        self._wake_r.close()
        self._wake_w.close()

    @property
    def closed(self) -> bool:
        return self._stop.is_set()

    def on_close(self, hook: Callable[[], None]) -> Callable[[], None]:
        """Call ``hook`` when the connection closes (a waiter wakes then, not at its next poll); returns
        the function that cancels it."""
        self._close_hooks.append(hook)
        return lambda: self._close_hooks.remove(hook) if hook in self._close_hooks else None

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
                mav = self.mav
                if mav.signing.sign_outgoing or not fast_encodable(msg):
                    mav.send(msg)
                else:  # the transfer's own messages: the same bytes as pymavlink's pack, at a fraction
                    buf = encode(msg, mav.seq, mav.srcSystem, mav.srcComponent)
                    self._transport.write(buf)
                    mav.seq = (mav.seq + 1) % 256
                    mav.total_packets_sent += 1
                    mav.total_bytes_sent += len(buf)
            except OSError as exc:
                # udpin before the peer is known has nowhere to send; TCP peers may go away
                log.debug("send %s to %s failed: %s", msg.get_type(), self.url, exc)

    def send_many(self, msgs: Sequence[Any]) -> None:
        """Send several messages in one write: one UDP datagram (or TCP segment) of whole frames.

        MAVLink over UDP carries a byte stream cut into datagrams, and every parser here (PX4's
        receiver, ArduPilot's UDP port, MAVSDK's, pymavlink's) reads all the frames a datagram holds.
        On loopback a datagram costs a wake-up of the vehicle, most of a round trip's time; a burst of
        requests in one costs one. Falls back to one ``send`` each when signing or a message needs
        pymavlink, or when the batch would not fit a datagram.
        """
        if len(msgs) <= 1 or self.mav.signing.sign_outgoing or not all(map(fast_encodable, msgs)):
            for msg in msgs:
                self.send(msg)
            return
        if self._stop.is_set():
            raise LinkError(f"connection to {self.url} is closed")
        with self._send_lock:
            mav = self.mav
            frames = []
            for msg in msgs:
                frames.append(encode(msg, mav.seq, mav.srcSystem, mav.srcComponent))
                mav.seq = (mav.seq + 1) % 256
            buf = b"".join(frames)
            try:
                self._transport.write(buf)
            except OSError as exc:
                log.debug("send of %d messages to %s failed: %s", len(msgs), self.url, exc)
            mav.total_packets_sent += len(frames)
            mav.total_bytes_sent += len(buf)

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
    def subscribe(self, handler: MessageHandler, types: Iterable[str] | None = None, *,
                  timer: TimerHandler | None = None,
                  raw: Mapping[str, RawHandler] | None = None) -> Subscription:
        """Call ``handler(msg)`` on the receive thread for each message of ``types`` (all if None), and
        ``timer()`` there too whenever the time it last returned has come (and after each batch of
        messages) — so a protocol machine's messages and its timeouts are handled on one thread, with no
        hand-off to the caller's.

        ``raw``: message type -> ``fn(frame) -> bool``, given the frame itself (unsigned MAVLink 2, CRC
        checked) instead of ``handler`` the message, while this subscription is the only one that wants
        the type and signing is off; ``fn`` returns False to have it decoded and handed to ``handler``.
        For a transfer's hot path (an upload's MISSION_REQUEST_INT: no message object per request).

        Handlers must be quick and must not block: they run on the one receive thread.
        """
        if raw and (types is None or not set(raw) <= set(types)):
            raise ValueError("raw handlers only for types the subscription names")
        sub = Subscription(self, handler, frozenset(types) if types is not None else None, timer, raw)
        with self._subs_lock:
            self._subs = (*self._subs, sub)
            self._update_wanted()
        if timer is not None:
            self.wake()
        return sub

    def wake(self) -> None:
        """Make the receive thread look at its timers now (e.g. after a machine armed a new deadline)."""
        with contextlib.suppress(OSError):
            self._wake_w.send(b"\0")

    def _unsubscribe(self, sub: Subscription) -> None:
        with self._subs_lock:
            self._subs = tuple(s for s in self._subs if s is not sub)
            self._update_wanted()

    def _update_wanted(self) -> None:
        """Tell the frame reader which message ids to decode (those some subscriber asked for), and which
        to hand on raw (a raw handler's, when no other subscriber wants that type)."""
        raw: dict[int, RawHandler] = {}
        for sub in self._subs:
            for name, fn in sub.raw.items():
                if all(s is sub or (s.types is not None and name not in s.types) for s in self._subs):
                    raw[_ID_BY_NAME[name]] = fn
        self._reader.raw = raw
        if any(s.types is None for s in self._subs):
            self._reader.wanted = None
            return
        ids = {_ID_BY_NAME[t] for s in self._subs for t in s.types or () if t in _ID_BY_NAME}
        self._reader.wanted = frozenset(ids)

    def _receive_loop(self) -> None:
        transport = self._transport
        # UDP and TCP: read what the socket has and cut the frames ourselves (framing.py): the
        # transfer's messages skip pymavlink's generic parser, and a TCP read takes every frame that has
        # arrived instead of pymavlink's one read per frame. Serial keeps recv_msg's stream handling.
        pumped = isinstance(transport, PumpedUdp)
        sockets = pumped or isinstance(transport, (mavutil.mavudp, mavutil.mavtcp, mavutil.mavtcpin))
        datagrams = isinstance(transport, mavutil.mavudp)
        # TCP: acknowledge every segment at once. A vehicle that does not set TCP_NODELAY (MAVSDK's
        # server) holds each small write behind an unacknowledged one (Nagle), and our delayed ACK then
        # costs it 40 ms whenever we send nothing back for a while (a batch of download requests being
        # answered: 700 items took 3.4 s instead of 0.2 s). Linux clears the flag after use, so it is set
        # again after every read.
        quickack = getattr(socket, "TCP_QUICKACK", None) if sockets and not datagrams else None
        reader = self._reader
        next_timer = 0.0
        while not self._stop.is_set():
            try:
                if pumped:
                    msgs = [m for d in transport.recv_batch() for m in reader.feed(d, datagram=True) or ()]
                elif sockets or reader.verifier is not None:  # (serial too once signing is on)
                    data = transport.recv(65536) if sockets else transport.recv()
                    if data and quickack is not None:
                        with contextlib.suppress(OSError, AttributeError):  # (tcpin: the accepted socket)
                            transport.port.setsockopt(socket.IPPROTO_TCP, quickack, 1)
                    msgs = reader.feed(data, datagram=datagrams) if data else None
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
                self.rx_errors += 1
                log.warning("receive from %s failed: %s", self.url, exc)
                self._stop.wait(0.2)
                continue
            for msg in msgs or ():
                if type(msg) is RawFrame:
                    if self._dispatch_raw(msg):
                        continue
                    msg = reader.decode(msg.frame)  # (declined: the usual way)
                    if msg is None:
                        continue
                self._dispatch(msg)
            now = time.monotonic()
            if msgs or now >= next_timer:
                next_timer = self._run_timers(now)
            if not msgs:  # nothing (whole) yet: sleep until the socket has more or a timer is due
                self._wait_readable(transport, sockets, max(0.0, min(next_timer - now, IDLE_WAIT_S)))

    def _run_timers(self, now: float) -> float:
        nxt = now + IDLE_WAIT_S
        for sub in self._subs:
            if sub.timer is not None:
                try:
                    due = sub.timer()
                except Exception:
                    log.exception("timer of a subscription raised")
                    continue
                if due is not None and due < nxt:
                    nxt = due
        return nxt

    def _wait_readable(self, transport: Any, sockets: bool, timeout_s: float) -> None:
        if not sockets or transport.fd is None:
            transport.select(timeout_s)
            return
        with contextlib.suppress(OSError, ValueError):
            ready, _, _ = select.select([transport.fd, self._wake_r], [], [], timeout_s)
            if self._wake_r in ready:
                with contextlib.suppress(BlockingIOError):
                    self._wake_r.recv(4096)

    def _dispatch_raw(self, raw: RawFrame) -> bool:
        try:
            handled = bool(raw.handler(raw.frame))
        except Exception:
            log.exception("raw handler raised")
            handled = True  # (dropped, as a handler's exception drops the message)
        if handled:
            self.messages_received += 1
        return handled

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
    def _signing_hint(self) -> str | None:
        """Why a signed link heard nothing although frames came: a key mismatch is not a missing vehicle."""
        v = self._reader.verifier
        if v is None:
            return None
        if v.bad_signature:
            return (f"{v.bad_signature} frames came signed with another key: a signing key mismatch "
                    "(is --signing-key the one set up on the vehicle?)")
        if v.unsigned_refused:
            return (f"{v.unsigned_refused} frames came unsigned and were refused: the vehicle does not sign "
                    "(set signing up on it, or connect without --signing-key)")
        return None

    def wait_vehicle(self, timeout_s: float, *, target_system: int | None = None) -> VehicleIdentity:
        """Wait for the first vehicle HEARTBEAT (from ``target_system`` if given) and remember who it is.

        The heartbeat is asked for at once (MAV_CMD_REQUEST_MESSAGE) rather than waited for (up to a
        second): ArduPilot answers a request to any system (target 0) with COMMAND_ACK then HEARTBEAT;
        PX4 answers only a request addressed to its own system, HEARTBEAT then COMMAND_ACK. So requests go
        out now (to all systems and to system 1), and one to each system heard from before its heartbeat
        (a udpin link can send only after the first datagram). Once the heartbeat is in, the ACK of a
        request the vehicle answers is waited for (briefly), so it cannot be taken for the ACK of the next
        REQUEST_MESSAGE."""
        found: list[VehicleIdentity] = []
        got, acked = threading.Event(), threading.Event()
        asked: dict[int, bool] = {}  # system -> addressed to it (else to all)

        def ask(system: int) -> None:
            asked[system] = system != 0
            self.send(mavlink2.MAVLink_command_long_message(
                system, 0, mavlink2.MAV_CMD_REQUEST_MESSAGE, 0, mavlink2.MAVLINK_MSG_ID_HEARTBEAT,
                0, 0, 0, 0, 0, 0))

        def on_message(msg: Any) -> None:
            src = msg.get_srcSystem()
            if target_system is not None and src != target_system:
                return
            if msg.get_type() == "COMMAND_ACK":
                if msg.command == mavlink2.MAV_CMD_REQUEST_MESSAGE:
                    acked.set()
            elif got.is_set():
                return
            elif msg.get_type() == "HEARTBEAT":
                if msg.type in _NOT_VEHICLES or msg.autopilot == mavlink2.MAV_AUTOPILOT_INVALID:
                    return
                found.append(VehicleIdentity(src, msg.get_srcComponent(), msg.autopilot, msg.type))
                got.set()
            elif src not in asked and src != self.mav.srcSystem:
                ask(src)

        with self.subscribe(on_message):
            # (system 1 too: the usual id, answered by PX4 before any message of it arrives)
            for system in (0, 1) if target_system is None else (target_system,):
                ask(system)
            if not got.wait(timeout_s):
                who = f"system {target_system}" if target_system is not None else "any vehicle"
                raise LinkTimeout(f"no HEARTBEAT from {who} on {self.url} within {timeout_s:g} s; "
                                  f"{self._signing_hint() or no_answer_hint(self.url)}")
            answers = asked.get(found[0].system_id, False) or (
                0 in asked and found[0].autopilot == mavlink2.MAV_AUTOPILOT_ARDUPILOTMEGA)
            if answers:
                acked.wait(0.1)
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
