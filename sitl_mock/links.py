"""Endpoints and links: the mock's side of pymavlink-style connection strings, on 127.0.0.1 sockets.

``udpin:HOST:PORT``  bind and wait; every address that sends us a datagram becomes a link (a real
                     vehicle learns its GCS from the first packet). Port 0 picks a free port.
``udpout:HOST:PORT`` push to a GCS listening there (PX4 SITL pushes to 14550 and 14540); replies come
                     back to our ephemeral source port.
``tcpin:HOST:PORT``  listen; every accepted client is a link (ArduPilot SITL listens on 5760).

Each link has its own pymavlink ``MAVLink`` object (its own parser state, sequence numbers and
signing state) and its own fault lines.
"""

from __future__ import annotations

import contextlib
import hashlib
import itertools
import logging
import socket
import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

from pymavlink.dialects.v20 import ardupilotmega as mavlink

from .faults import FaultConfig, FaultLine

log = logging.getLogger("sitl_mock.links")

# What each firmware still accepts unsigned once signing is on, on a network link (both accept
# everything on USB, which the mock has not): ArduPilot's GCS_Signing.cpp accept_list (RADIO_STATUS,
# RADIO); PX4's mavlink_sign_control.cpp unsigned_messages with MAV_SIGN_CFG 1 "non-USB" (RADIO_STATUS,
# ADSB_VEHICLE, COLLISION). Everything else unsigned (heartbeats, reads, commands) is dropped.
UNSIGNED_ACCEPTED = {
    "ardupilot": frozenset({mavlink.MAVLINK_MSG_ID_RADIO_STATUS, mavlink.MAVLINK_MSG_ID_RADIO}),
    "px4": frozenset(
        {
            mavlink.MAVLINK_MSG_ID_RADIO_STATUS,
            mavlink.MAVLINK_MSG_ID_ADSB_VEHICLE,
            mavlink.MAVLINK_MSG_ID_COLLISION,
        }
    ),
}

_SIGNING_EPOCH = 1420070400  # 1 Jan 2015, the MAVLink signing timestamp epoch
_NEW_STREAM_WINDOW = 6_000_000  # a new stream may start at most a minute (10 us units) behind us
_MAX_STREAMS = 64


def _wall_timestamp() -> int:
    return int((time.time() - _SIGNING_EPOCH) * 100_000)


class SigningStreams:
    """The vehicle's receive-side signing state, shared by all its links as both firmwares share one
    mavlink_signing_streams_t: the last accepted timestamp per (link id, system id, component id)
    stream, as in the frame, so where a frame came from (UDP port, TCP client) does not matter and a
    replay from a new port is as old as it was. A frame's signature is checked before its timestamp,
    and the timestamp is stored only once both pass (the C library's mavlink_signature_check order)."""

    def __init__(self, key: bytes, accept_unsigned: frozenset[int]) -> None:
        self.key = key
        self.accept_unsigned = accept_unsigned
        self.streams: dict[tuple[int, int, int], int] = {}
        self.highest = 0

    def check(self, frame: bytes) -> bool:
        if len(frame) < 25 or hashlib.sha256(self.key + frame[:-6]).digest()[:6] != frame[-6:]:
            return False
        stamp = int.from_bytes(frame[-12:-6], "little")
        stream = (frame[-13], frame[5], frame[6])
        last = self.streams.get(stream)
        if last is None:
            if stamp + _NEW_STREAM_WINDOW < max(_wall_timestamp(), self.highest):
                return False
            if len(self.streams) >= _MAX_STREAMS:
                return False
        elif stamp <= last:
            return False
        self.streams[stream] = stamp
        self.highest = max(self.highest, stamp)
        return True


def signing_key_from(text: str) -> bytes:
    """64 hex digits -> those 32 bytes; anything else -> SHA-256 of the passphrase (as MAVProxy does)."""
    t = text.strip()
    if len(t) == 64:
        try:
            return bytes.fromhex(t)
        except ValueError:
            pass
    return hashlib.sha256(t.encode()).digest()


@dataclass(frozen=True)
class EndpointSpec:
    kind: str  # udpin | udpout | tcpin
    host: str
    port: int

    @classmethod
    def parse(cls, url: str) -> EndpointSpec:
        kind, sep, rest = url.partition(":")
        host, sep2, port = rest.rpartition(":")
        if not sep or not sep2 or kind not in ("udpin", "udpout", "tcpin"):
            raise ValueError(
                f"endpoint {url!r}: expected udpin:HOST:PORT, udpout:HOST:PORT or tcpin:HOST:PORT"
            )
        if host in ("", "0.0.0.0", "localhost"):
            host = "127.0.0.1"  # loopback only: the mock never listens on other interfaces
        try:
            port_n = int(port)
        except ValueError:
            raise ValueError(f"endpoint {url!r}: port {port!r} is not a number") from None
        if not 0 <= port_n <= 65535 or (kind == "udpout" and port_n == 0):
            raise ValueError(f"endpoint {url!r}: bad port {port_n}")
        return cls(kind, host, port_n)

    def url(self) -> str:
        return f"{self.kind}:{self.host}:{self.port}"


_link_ids = itertools.count(1)
ESTABLISHED_MESSAGES = 3  # valid messages from a UDP peer before it counts as a GCS that stays


class Link:
    """One GCS peer: a MAVLink codec plus a way to write bytes to it."""

    def __init__(
        self,
        name: str,
        write: Callable[[bytes], None],
        sysid: int,
        compid: int,
        faults: FaultConfig,
        signing: SigningStreams | None,
    ) -> None:
        self.id = next(_link_ids)
        self.name = name
        self._write = write
        self.mav = mavlink.MAVLink(None, srcSystem=sysid, srcComponent=compid)
        self.mav.robust_parsing = True
        # a link may carry several vehicles: each (system id, component id) has its own sequence numbers
        self._src = (sysid, compid)
        self._seq_of: dict[tuple[int, int], int] = {}
        self.out_faults = FaultLine(faults.outbound, faults.seed * 1000 + 2 * self.id, faults.msg_prefixes)
        self.in_faults = FaultLine(faults.inbound, faults.seed * 1000 + 2 * self.id + 1, faults.msg_prefixes)
        self.bad_frames = 0
        self.rx_messages = 0
        self.tx_messages = 0
        self.last_rx_wall = 0.0
        self.last_datagram_wall = self.created_wall = time.monotonic()
        self.closed = False
        self.signing = signing
        self.signing_counts = {"good": 0, "bad": 0, "unsigned_accepted": 0, "rejected": 0}
        # received frames are decoded without a key and checked by ``signing`` (not by pymavlink, which
        # stores a frame's timestamp before it verifies the signature)
        self._rx = mavlink.MAVLink(None, srcSystem=sysid, srcComponent=compid) if signing else self.mav
        self._rx.robust_parsing = True
        if signing is not None:
            self.mav.signing.secret_key = signing.key
            self.mav.signing.sign_outgoing = True
            self.mav.signing.link_id = self.id & 0xFF
            self.mav.signing.timestamp = max(_wall_timestamp(), signing.highest)

    def send(self, msg: Any, now_wall: float, src: tuple[int, int] | None = None) -> None:
        """Send ``msg`` as system/component ``src`` (default: the link's own)."""
        if self.closed:
            return
        if src is not None and src != self._src:
            self._seq_of[self._src] = self.mav.seq
            self._src = src
            self.mav.srcSystem, self.mav.srcComponent = src
            self.mav.seq = self._seq_of.get(src, 0)
        try:
            buf = bytes(msg.pack(self.mav))
            # pymavlink's MAVLink.send() advances the sequence number, pack() does not: do it here,
            # so a GCS can count lost frames from the gaps as it would with a real vehicle
            self.mav.seq = (self.mav.seq + 1) % 256
            self.mav.total_packets_sent += 1
        except Exception:  # a field out of range for its wire type: log, never crash
            log.exception("cannot pack %s", msg.get_type())
            return
        self.tx_messages += 1
        for frame in self.out_faults.push(buf, msg.get_type(), now_wall):
            self._raw_write(frame)

    def flush_due(self, now_wall: float) -> None:
        for frame in self.out_faults.due(now_wall):
            self._raw_write(frame)

    def _raw_write(self, data: bytes) -> None:
        try:
            self._write(data)
        except OSError as exc:  # peer gone / buffer full: a lossy link, not a crash
            log.debug("write to %s failed: %s", self.name, exc)

    def parse(self, data: bytes) -> list[Any]:
        """Bytes from the peer -> good messages (bad frames are counted and dropped)."""
        out: list[Any] = []
        try:
            msgs = self._rx.parse_buffer(data) or []
        except Exception as exc:  # pymavlink may raise on pathological input; resync and go on
            log.debug("parser error on %s: %s", self.name, exc)
            self.bad_frames += 1
            self._rx.buf = bytearray()
            self._rx.buf_index = 0
            return out
        for m in msgs:
            if m.get_type() == "BAD_DATA":
                self.bad_frames += 1
                continue
            if self.signing is not None and not self._signed_ok(m):
                continue
            out.append(m)
        return out

    def _signed_ok(self, m: Any) -> bool:
        assert self.signing is not None
        frame = bytes(m.get_msgbuf())
        counts = self.signing_counts
        if frame[0] == 0xFD and frame[2] & 0x01:
            ok = self.signing.check(frame)
            counts["good" if ok else "bad"] += 1
            return ok
        ok = m.get_msgId() in self.signing.accept_unsigned
        counts["unsigned_accepted" if ok else "rejected"] += 1
        return ok


class Endpoint:
    """Base: sockets for the selector, links it owns."""

    spec: EndpointSpec
    links: dict[Any, Link]

    def expire(self, now: float) -> None:
        """Forget peers that went quiet (UDP); nothing for the others."""

    def fileobjs(self) -> list[socket.socket]:
        raise NotImplementedError

    def on_readable(self, sock: socket.socket, now: float) -> list[tuple[Link, bytes]]:
        raise NotImplementedError

    def actual_url(self) -> str:
        raise NotImplementedError

    def close(self) -> None:
        raise NotImplementedError


class _LinkFactory:
    def __init__(
        self,
        sysid: int,
        compid: int,
        faults: FaultConfig,
        signing_key: bytes | None,
        on_new: Callable[[Link], None],
        on_closed: Callable[[Link], None],
        flavor: str = "ardupilot",
        peer_idle_s: float = 30.0,
        max_peers: int = 16,
    ) -> None:
        self.sysid, self.compid, self.faults = sysid, compid, faults
        self.peer_idle_s, self.max_peers = peer_idle_s, max_peers
        self.signing = SigningStreams(signing_key, UNSIGNED_ACCEPTED[flavor]) if signing_key else None
        self.on_new, self.on_closed = on_new, on_closed

    def make(self, name: str, write: Callable[[bytes], None]) -> Link:
        link = Link(name, write, self.sysid, self.compid, self.faults, self.signing)
        self.on_new(link)
        return link


class UdpIn(Endpoint):
    def __init__(self, spec: EndpointSpec, factory: _LinkFactory) -> None:
        self.spec = spec
        self.factory = factory
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.bind((spec.host, spec.port))
        self.sock.setblocking(False)
        self.links = {}

    def fileobjs(self) -> list[socket.socket]:
        return [self.sock]

    def on_readable(self, sock: socket.socket, now: float) -> list[tuple[Link, bytes]]:
        out = []
        for _ in range(256):
            try:
                data, addr = self.sock.recvfrom(65535)
            except (BlockingIOError, InterruptedError):
                break
            except OSError:  # e.g. ICMP port unreachable surfaced on Linux
                break
            link = self.links.get(addr)
            if link is None:
                if len(self.links) >= self.factory.max_peers:
                    self._evict_one()
                link = self.factory.make(
                    f"udpin {addr[0]}:{addr[1]}", lambda b, a=addr: self.sock.sendto(b, a)
                )
                self.links[addr] = link
            link.last_datagram_wall = now
            out.append((link, data))
        return out

    # Every uavnav run, MAVSDK session or fuzzer port is a new UDP peer, and UDP says nothing when one
    # goes: without a bound the table (and the heartbeats and streams sent to each entry) grew with
    # everyone who ever sent a datagram. A peer silent for ``peer_idle_s`` is forgotten (a live GCS
    # sends HEARTBEAT at 1 Hz), and the table holds at most ``max_peers``: a newcomer replaces a peer
    # that has not delivered ESTABLISHED_MESSAGES valid messages (noise, unsigned traffic on a signed
    # vehicle, a one-datagram port), else the youngest one, so a GCS that was there before a flood of
    # new ports stays (evicting by fewest messages or by silence let a chatty flood push out a GCS that
    # only heartbeats: the fuzz soak saw 6 s gaps). So per-loop work is bounded whoever came and went.
    def expire(self, now: float) -> None:
        idle = self.factory.peer_idle_s
        for addr, link in list(self.links.items()):
            if now - link.last_datagram_wall > idle:
                self._forget(addr)

    def _evict_one(self) -> None:
        links = self.links  # not yet established first, then the youngest: whoever talked longest stays
        addr = min(
            links, key=lambda a: (links[a].rx_messages >= ESTABLISHED_MESSAGES, -links[a].created_wall)
        )
        self._forget(addr)

    def _forget(self, addr: Any) -> None:
        link = self.links.pop(addr)
        link.closed = True
        log.info("forgetting UDP peer %s", link.name)
        self.factory.on_closed(link)

    def actual_url(self) -> str:
        host, port = self.sock.getsockname()
        return f"udpin:{host}:{port}"

    def close(self) -> None:
        for link in self.links.values():
            link.closed = True
        self.sock.close()


class UdpOut(Endpoint):
    def __init__(self, spec: EndpointSpec, factory: _LinkFactory) -> None:
        self.spec = spec
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.bind(("127.0.0.1", 0))
        self.sock.setblocking(False)
        dest = (spec.host, spec.port)
        self.link = factory.make(f"udpout {spec.host}:{spec.port}", lambda b: self.sock.sendto(b, dest))
        self.links = {dest: self.link}

    def fileobjs(self) -> list[socket.socket]:
        return [self.sock]

    def on_readable(self, sock: socket.socket, now: float) -> list[tuple[Link, bytes]]:
        out = []
        for _ in range(256):
            try:
                data, _addr = self.sock.recvfrom(65535)
            except (BlockingIOError, InterruptedError):
                break
            except OSError:  # nobody listening yet (ICMP refused): keep pushing
                break
            out.append((self.link, data))
        return out

    def actual_url(self) -> str:
        return f"udpout:{self.spec.host}:{self.spec.port}"

    def close(self) -> None:
        self.link.closed = True
        self.sock.close()


class TcpIn(Endpoint):
    def __init__(self, spec: EndpointSpec, factory: _LinkFactory) -> None:
        self.spec = spec
        self.factory = factory
        self.server = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
        self.server.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        self.server.bind((spec.host, spec.port))
        self.server.listen(8)
        self.server.setblocking(False)
        self.links = {}  # client socket -> Link
        self._pending: dict[socket.socket, bytearray] = {}
        self.on_new_socket: Callable[[socket.socket], None] = lambda s: None
        self.on_closed_socket: Callable[[socket.socket], None] = lambda s: None

    def fileobjs(self) -> list[socket.socket]:
        return [self.server, *self.links.keys()]

    def _sendall(self, conn: socket.socket, data: bytes) -> None:
        pending = self._pending.setdefault(conn, bytearray())
        if len(pending) > 1 << 20:
            return  # a reader this slow loses whole frames, never half of one
        pending += data
        self.flush(conn)

    def flush(self, conn: socket.socket | None = None) -> None:
        for c in [conn] if conn is not None else list(self._pending):
            pending = self._pending.get(c)
            if not pending:
                continue
            try:
                n = c.send(pending)
            except (BlockingIOError, InterruptedError):
                continue
            except OSError:
                pending.clear()
                continue
            del pending[:n]

    def on_readable(self, sock: socket.socket, now: float) -> list[tuple[Link, bytes]]:
        if sock is self.server:
            try:
                conn, addr = self.server.accept()
            except (BlockingIOError, InterruptedError, OSError):
                return []
            if len(self.links) >= self.factory.max_peers:  # bounded like the UDP table: refuse the newcomer
                with contextlib.suppress(OSError):
                    conn.close()
                return []
            conn.setblocking(False)
            conn.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
            link = self.factory.make(f"tcpin {addr[0]}:{addr[1]}", lambda b, c=conn: self._sendall(c, b))
            self.links[conn] = link
            self.on_new_socket(conn)
            return []
        link = self.links.get(sock)
        if link is None:
            return []
        try:
            data = sock.recv(65536)
        except (BlockingIOError, InterruptedError):
            return []
        except OSError:
            data = b""
        if not data:
            self._drop(sock)
            return []
        return [(link, data)]

    def _drop(self, sock: socket.socket) -> None:
        link = self.links.pop(sock, None)
        self._pending.pop(sock, None)
        self.on_closed_socket(sock)
        with contextlib.suppress(OSError):
            sock.close()
        if link is not None:
            link.closed = True
            self.factory.on_closed(link)

    def actual_url(self) -> str:
        host, port = self.server.getsockname()
        return f"tcpin:{host}:{port}"

    def close(self) -> None:
        for sock in list(self.links):
            self._drop(sock)
        self.server.close()


def open_endpoint(spec: EndpointSpec, factory: _LinkFactory) -> Endpoint:
    if spec.kind == "udpin":
        return UdpIn(spec, factory)
    if spec.kind == "udpout":
        return UdpOut(spec, factory)
    return TcpIn(spec, factory)


def gcs_url_for(actual: str) -> str:
    """The pymavlink URL a GCS uses to reach an endpoint of ours."""
    spec = EndpointSpec.parse(actual)
    if spec.kind == "udpin":
        return f"udpout:{spec.host}:{spec.port}"
    if spec.kind == "udpout":
        return f"udpin:{spec.host}:{spec.port}"
    return f"tcp:{spec.host}:{spec.port}"


def mavsdk_url_for(actual: str) -> str:
    """The MAVSDK (>= 2; 4.1 checked) connection URL for an endpoint of ours."""
    spec = EndpointSpec.parse(actual)
    if spec.kind == "udpin":
        return f"udpout://{spec.host}:{spec.port}"
    if spec.kind == "udpout":
        return f"udpin://{spec.host}:{spec.port}"
    return f"tcpout://{spec.host}:{spec.port}"
