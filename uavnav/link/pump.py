"""A receive pump for UDP links: a small child process drains the socket and hands the datagrams over
in batches, so a busy caller does not starve the receive thread.

Why: Python's receive thread needs the GIL back after every ``recvfrom``; while the caller's thread
computes, each hand-back waits for it. Against the real PX4 at speed-up 10, with the caller busy, the
receive thread handled 156 of ~3,000 messages/s (PX4's default streams) and 125-204 of ~255 (the
loop's stream settings); the socket's queue grew, and the newest position the caller saw was seconds
old (docs/autopilots.md, "What held the loop on PX4"). The child has no other thread: it reads every
datagram as it comes and writes them, framed, to a stream socket, where one ``recv`` of the receive
thread takes everything that arrived meanwhile.

Record format on the stream: ``!4sHH`` (source IPv4 address, port, length) + the datagram. The child
runs as a plain script (``python -I -S pump.py UDP_FD STREAM_FD``, standard library only, so it starts
in milliseconds) and exits when the stream's other end closes — also when the parent dies.

The parent owns shutdown: the child runs in a session of its own (so a terminal's Ctrl-C, sent to the
whole foreground process group, does not reach it) and ignores SIGINT besides. Otherwise Ctrl-C of
``uavnav run`` killed the pump first, and the RTL that the interrupt commands found no receiver.
"""

from __future__ import annotations

import contextlib
import os
import select
import signal
import socket
import struct
import subprocess
import sys
import time
from typing import Any

HEADER = struct.Struct("!4sHH")
BATCH_BYTES = 256 * 1024   # the most the child gathers before a write (it writes at once when idle)


def serve(udp_fd: int, out_fd: int) -> None:
    """The child: move datagrams from ``udp_fd`` to the stream ``out_fd`` until the stream closes."""
    udp = socket.socket(fileno=udp_fd)
    out = socket.socket(fileno=out_fd)
    udp.setblocking(False)
    while True:
        ready, _, _ = select.select([udp, out], [], [], 1.0)
        if out in ready:                      # the parent never writes: readable means closed
            return
        if udp not in ready:
            continue
        batch = bytearray()
        while len(batch) < BATCH_BYTES:
            try:
                data, (host, port) = udp.recvfrom(65535)[:2]
            except (BlockingIOError, InterruptedError):
                break
            except OSError:                   # e.g. ECONNREFUSED after a send to a closed port
                continue
            batch += HEADER.pack(socket.inet_aton(host), port, len(data))
            batch += data
        if batch:
            try:
                out.sendall(batch)
            except OSError:
                return


class PumpedUdp:
    """A pymavlink ``mavudp`` transport whose receiving is done by a :func:`serve` child.

    Sending, closing and the peer bookkeeping stay the transport's own (the same socket: the child holds
    a duplicate of its descriptor); :meth:`recv_batch` does what ``mavudp.recv`` does for each datagram.
    """

    def __init__(self, transport: Any) -> None:
        self.inner = transport
        parent, child = socket.socketpair(socket.AF_UNIX, socket.SOCK_STREAM)
        self._sock = parent
        udp_fd = transport.port.fileno()
        try:
            self._proc = subprocess.Popen(
                [sys.executable, "-I", "-S", os.path.abspath(__file__), str(udp_fd), str(child.fileno())],
                pass_fds=(udp_fd, child.fileno()), stdin=subprocess.DEVNULL, close_fds=True,
                start_new_session=True)
        finally:
            child.close()
        self._buf = bytearray()

    @property
    def fd(self) -> int:
        return self._sock.fileno()

    @property
    def pid(self) -> int:
        return self._proc.pid

    def write(self, buf: bytes) -> None:
        self.inner.write(buf)

    def recv_batch(self) -> list[bytes]:
        """Every whole datagram that has arrived (non-blocking; [] when none)."""
        try:
            chunk = self._sock.recv(1 << 20, socket.MSG_DONTWAIT)
        except (BlockingIOError, InterruptedError):
            return []
        if not chunk:
            raise OSError(f"the receive pump (pid {self._proc.pid}) closed its stream")
        buf = self._buf
        buf += chunk
        out: list[bytes] = []
        i, n, h = 0, len(buf), HEADER.size
        peers = set()
        # a routed socket (uavnav.link.fleet.RoutedUdp) learns each datagram's sender itself
        note = getattr(self.inner, "note_datagram", None)
        while n - i >= h:
            host, port, length = HEADER.unpack_from(buf, i)
            if n - i - h < length:
                break
            datagram = bytes(buf[i + h:i + h + length])
            out.append(datagram)
            if note is not None:
                note(datagram, (socket.inet_ntoa(host), port))
            else:
                peers.add((host, port))
            i += h + length
        del buf[:i]
        for host, port in peers:
            self._note_peer((socket.inet_ntoa(host), port))
        return out

    def _note_peer(self, addr: tuple[str, int]) -> None:
        # what mavudp.recv records of a datagram's source, so that write() answers the right peer
        t = self.inner
        if t.udp_server:
            t.clients.add(addr)
            t.clients_last_alive[addr] = time.time()
        elif t.broadcast:
            t.last_address = addr

    def close(self) -> None:
        with contextlib.suppress(OSError):
            self._sock.close()
        try:
            self._proc.wait(timeout=2.0)
        except subprocess.TimeoutExpired:
            self._proc.kill()
            self._proc.wait()
        self.inner.close()

    def __getattr__(self, name: str) -> Any:   # port, udp_server, ... of the transport
        if name == "inner":
            raise AttributeError(name)
        return getattr(self.inner, name)


if __name__ == "__main__":
    signal.signal(signal.SIGINT, signal.SIG_IGN)   # the parent stops us by closing the stream
    serve(int(sys.argv[1]), int(sys.argv[2]))
