"""A lossy UDP proxy between a GCS and a vehicle on loopback: drops, duplicates and delays (so reorders)
each datagram on its own, seeded, independently in each direction.

    python benchmarks/link_lossy_proxy.py --gcs-port 14560 --vehicle 127.0.0.1:14550 --loss 0.3 \
        [--dup 0.1] [--jitter-ms 30] [--seed 1]
    python benchmarks/link_lossy_proxy.py --gcs-port 14560 --listen-vehicle 14550 ...   (SITL pushes to us)

The GCS connects to ``udpout:127.0.0.1:GCS_PORT``; the proxy learns the GCS's address from its first
datagram. The vehicle is either a server at a fixed address (sitl_mock ``udpin``: ``--vehicle``) or a
client that sends to a port the proxy listens on (ArduPilot ``--serial0 udpclient:``, PX4's GCS link:
``--listen-vehicle``), whose address is learned the same way. One thread, select() and a timer heap.
"""

from __future__ import annotations

import argparse
import contextlib
import heapq
import itertools
import random
import select
import socket
import threading
import time
from dataclasses import dataclass


@dataclass(frozen=True)
class Faults:
    """Per-datagram fault probabilities and delay, applied the same way in both directions."""

    loss: float = 0.0
    dup: float = 0.0
    jitter_s: float = 0.0  # each copy is held uniform(0, jitter_s) on top of the loopback's own delay


class LossyProxy:
    def __init__(self, faults: Faults, *, gcs_port: int = 0, vehicle: tuple[str, int] | None = None,
                 listen_vehicle_port: int | None = None, seed: int = 1) -> None:
        if (vehicle is None) == (listen_vehicle_port is None):
            raise ValueError("give exactly one of vehicle (an address to send to) or listen_vehicle_port")
        self.faults = faults
        self.rng = random.Random(seed)
        self.gcs_sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.gcs_sock.bind(("127.0.0.1", gcs_port))
        self.veh_sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.veh_sock.bind(("127.0.0.1", listen_vehicle_port or 0))
        for s in (self.gcs_sock, self.veh_sock):
            s.setblocking(False)
            s.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 4 << 20)
        self.vehicle_addr = vehicle
        self._learn_vehicle = vehicle is None
        self.gcs_addr: tuple[str, int] | None = None
        self._heap: list[tuple[float, int, socket.socket, tuple[str, int], bytes]] = []
        self._tick = itertools.count()
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, name="lossy-proxy", daemon=True)
        self.stats = {"up": 0, "down": 0, "dropped": 0, "duplicated": 0}

    @property
    def gcs_url(self) -> str:
        """The pymavlink URL a GCS connects with."""
        return f"udpout:127.0.0.1:{self.gcs_sock.getsockname()[1]}"

    def start(self) -> LossyProxy:
        self._thread.start()
        return self

    def stop(self) -> None:
        self._stop.set()
        self._thread.join(timeout=2.0)
        self.gcs_sock.close()
        self.veh_sock.close()

    def __enter__(self) -> LossyProxy:
        return self.start()

    def __exit__(self, *exc: object) -> None:
        self.stop()

    def _push(self, data: bytes, out: socket.socket, dest: tuple[str, int], now: float) -> None:
        f = self.faults
        if self.rng.random() < f.loss:
            self.stats["dropped"] += 1
            return
        copies = 2 if self.rng.random() < f.dup else 1
        self.stats["duplicated"] += copies - 1
        for _ in range(copies):
            due = now + (self.rng.uniform(0.0, f.jitter_s) if f.jitter_s > 0 else 0.0)
            heapq.heappush(self._heap, (due, next(self._tick), out, dest, data))

    def _run(self) -> None:
        socks = [self.gcs_sock, self.veh_sock]
        while not self._stop.is_set():
            now = time.monotonic()
            while self._heap and self._heap[0][0] <= now:
                _, _, out, dest, data = heapq.heappop(self._heap)
                with contextlib.suppress(OSError):  # nobody there (yet): a lost datagram
                    out.sendto(data, dest)
            timeout = min(0.05, max(0.0, self._heap[0][0] - now)) if self._heap else 0.05
            try:
                ready, _, _ = select.select(socks, [], [], timeout)
            except (OSError, ValueError):
                return
            now = time.monotonic()
            for sock in ready:
                for _ in range(64):
                    try:
                        data, addr = sock.recvfrom(65535)
                    except (BlockingIOError, InterruptedError):
                        break
                    except OSError:
                        break
                    if sock is self.gcs_sock:
                        self.gcs_addr = addr
                        self.stats["up"] += 1
                        if self.vehicle_addr is not None:
                            self._push(data, self.veh_sock, self.vehicle_addr, now)
                    else:
                        if self._learn_vehicle:  # a client vehicle: wherever it sends from
                            self.vehicle_addr = addr
                        self.stats["down"] += 1
                        if self.gcs_addr is not None:
                            self._push(data, self.gcs_sock, self.gcs_addr, now)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--gcs-port", type=int, required=True)
    where = ap.add_mutually_exclusive_group(required=True)
    where.add_argument("--vehicle", help="HOST:PORT of a vehicle that listens (sitl_mock udpin)")
    where.add_argument("--listen-vehicle", type=int, help="port a vehicle sends to (a SITL udpclient)")
    ap.add_argument("--loss", type=float, default=0.3)
    ap.add_argument("--dup", type=float, default=0.0)
    ap.add_argument("--jitter-ms", type=float, default=0.0)
    ap.add_argument("--seed", type=int, default=1)
    args = ap.parse_args()
    vehicle = None
    if args.vehicle:
        host, port = args.vehicle.rsplit(":", 1)
        vehicle = (host, int(port))
    proxy = LossyProxy(Faults(args.loss, args.dup, args.jitter_ms / 1000), gcs_port=args.gcs_port,
                       vehicle=vehicle, listen_vehicle_port=args.listen_vehicle, seed=args.seed)
    with proxy:
        print(f"GCS: {proxy.gcs_url}", flush=True)
        try:
            while True:
                time.sleep(3600)
        except KeyboardInterrupt:
            pass


if __name__ == "__main__":
    main()
