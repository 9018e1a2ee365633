"""Fuzz soak of sitl_mock (issue 15, "The mock"): many UDP peers that come and go, sending noise,
truncated and bad-CRC frames and random valid messages, while one GCS watches the heartbeat.

    python benchmarks/link_fuzz_soak.py [--minutes 10] [--rate 1500] [--flavor ardupilot] [--signed]

The mock runs as ``python -m sitl_mock`` (its own process, so its CPU and memory are its own). Every
second a fresh batch of source ports sends ``--rate`` datagrams in all; the watcher (uavnav's
MavConnection, like a real GCS) records the gaps between the vehicle's heartbeats. At the end: the
longest heartbeat gap, the mock's CPU seconds per wall second and its RSS growth, how many peers it
holds, and whether a normal 120-item upload and read-back then succeed. Targets: heartbeat gap close
to 1 s, CPU not growing with the number of peers seen, memory flat, the upload verified.
"""

from __future__ import annotations

import argparse
import itertools
import multiprocessing
import os
import random
import socket
import sys
import time
from pathlib import Path
from typing import Any

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))


def _proc_cpu_rss(pid: int) -> tuple[float, int]:
    with open(f"/proc/{pid}/stat") as f:
        fields = f.read().rsplit(")", 1)[1].split()
    cpu = (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")
    with open(f"/proc/{pid}/status") as f:
        rss = next(int(line.split()[1]) for line in f if line.startswith("VmRSS:"))
    return cpu, rss * 1024


def _junk(rng: random.Random, valid: list[bytes]) -> bytes:
    kind = rng.random()
    if kind < 0.3:
        return rng.randbytes(rng.randint(1, 300))  # noise
    frame = bytearray(rng.choice(valid))
    if kind < 0.5:
        return bytes(frame[: rng.randint(1, len(frame))])  # truncated
    if kind < 0.7:
        frame[rng.randrange(len(frame))] ^= 1 << rng.randrange(8)  # a flipped bit (bad CRC)
        return bytes(frame)
    return bytes(frame)  # valid: heartbeats, requests, counts, clears, commands from strangers


def _valid_frames() -> list[bytes]:
    from pymavlink.dialects.v20 import ardupilotmega as mav

    class _Sink:
        def write(self, b: bytes) -> None:
            pass

    enc = mav.MAVLink(_Sink(), srcSystem=200, srcComponent=190)
    msgs = [mav.MAVLink_heartbeat_message(6, 8, 0, 0, 4, 3),
            mav.MAVLink_mission_request_list_message(1, 1, 0),
            mav.MAVLink_mission_request_int_message(1, 1, 3, 0),
            mav.MAVLink_mission_count_message(1, 1, 5, 0),
            mav.MAVLink_mission_item_int_message(1, 1, 0, 6, 16, 0, 1, 0, 0, 0, 0, 473977418, 85455939,
                                                 20, 0),
            mav.MAVLink_mission_ack_message(1, 1, 0, 0),
            mav.MAVLink_command_long_message(1, 1, 512, 0, 0, 0, 0, 0, 0, 0, 0),
            mav.MAVLink_param_request_list_message(1, 1),
            mav.MAVLink_timesync_message(0, 1)]
    return [bytes(m.pack(enc)) for m in msgs]


def _fuzz(dest: tuple[str, int], seconds: float, rate: int, ports_per_second: int, counts: Any) -> None:
    rng = random.Random(7)
    valid = _valid_frames()
    end = time.monotonic() + seconds
    sent = ports = 0
    socks: list[socket.socket] = []
    while time.monotonic() < end:
        second = time.monotonic()
        for s in socks:
            s.close()
        socks = []
        for _ in range(ports_per_second):  # fresh source ports every second: peers that come and go
            s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
            s.bind(("127.0.0.1", 0))
            socks.append(s)
        ports += len(socks)
        for i in range(rate):
            try:
                socks[i % len(socks)].sendto(_junk(rng, valid), dest)
                sent += 1
            except OSError:
                pass
            if i % 100 == 99:
                time.sleep(max(0.0, second + (i + 1) / rate - time.monotonic()))
        time.sleep(max(0.0, second + 1.0 - time.monotonic()))
    for s in socks:
        s.close()
    counts[0], counts[1] = sent, ports


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--minutes", type=float, default=10.0)
    ap.add_argument("--rate", type=int, default=1500, help="datagrams per second, all peers together")
    ap.add_argument("--ports-per-second", type=int, default=50, help="fresh source ports per second")
    ap.add_argument("--flavor", default="ardupilot")
    ap.add_argument("--signed", action="store_true", help="the mock has a signing key; the watcher too")
    args = ap.parse_args()

    from sitl_mock.process import MockProcess
    from tests.integration.link_helpers import mission_of
    from uavnav.errors import MissionRejected
    from uavnav.link.client import MissionClient
    from uavnav.link.connection import MavConnection
    from uavnav.link.plan import PlanTransfer, plan_flavour

    key = "fuzz soak key" if args.signed else None
    mock = MockProcess(flavor=args.flavor, endpoint="udpin:127.0.0.1:0", speedup=1, gps_delay_s=0.2,
                       signing_key=key).start()
    try:
        host, port = mock.gcs_url.split(":")[1:]
        dest = (host, int(port))
        watcher = MavConnection.open(mock.gcs_url, timeout_s=20, signing_key=key)
        beats: list[float] = []
        sub = watcher.subscribe(lambda m: beats.append(time.monotonic()) if m.get_srcSystem() == 1 else None,
                                ("HEARTBEAT",))
        cpu0, rss0 = _proc_cpu_rss(mock.pid)
        t0 = time.monotonic()
        # the fuzzer in a process of its own: in this one it would hold the GIL from the watcher
        ctx = multiprocessing.get_context("spawn")
        counts = ctx.Array("q", 2)
        fuzzer = ctx.Process(target=_fuzz, args=(dest, args.minutes * 60, args.rate, args.ports_per_second,
                                                  counts))
        fuzzer.start()
        fuzzer.join()
        sent, ports = counts[0], counts[1]
        wall = time.monotonic() - t0
        cpu1, rss1 = _proc_cpu_rss(mock.pid)
        sub.close()
        gaps = [b - a for a, b in itertools.pairwise(beats)]
        flavour = plan_flavour(watcher.identity.flavour)
        t = time.monotonic()
        denied = 0
        while True:  # a stranger's MISSION_COUNT holds the vehicle until its upload times out (8 s / 5 s)
            try:
                report: Any = PlanTransfer(MissionClient(watcher), flavour).upload_mission(
                    mission_of(120, flavour))
                break
            except MissionRejected:
                denied += 1
                if time.monotonic() - t > 20:
                    raise
                time.sleep(0.5)
        upload_s = time.monotonic() - t
        watcher.close()
        print(f"fuzz soak, {args.flavor}{' signed' if args.signed else ''}: {wall / 60:.1f} min, {sent} "
              f"datagrams ({sent / wall:.0f}/s) from {ports} ports")
        print(f"  heartbeat gaps: max {max(gaps):.2f} s, {len(beats)} heartbeats")
        print(f"  mock CPU {cpu1 - cpu0:.1f} s in {wall:.0f} s ({(cpu1 - cpu0) / wall:.0%}), "
              f"RSS {rss0 / 2**20:.1f} -> {rss1 / 2**20:.1f} MiB")
        print(f"  then a 120-item upload: verified={report.verified} in {upload_s:.2f} s "
              f"({denied} refusals first while a stranger's upload held the vehicle)")
    finally:
        mock.stop()
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
