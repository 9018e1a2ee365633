"""Wearing the mock down (issue 15, "The mock"): a thousand UDP peers that come and go, and a handler
that raises half-way through a transfer. The 10-minute fuzz soak is benchmarks/link_fuzz_soak.py.
"""

from __future__ import annotations

import socket
import threading
import time
from typing import Any

import pytest
from pymavlink.dialects.v20 import ardupilotmega as mav

from sitl_mock.server import MockConfig, MockServer
from tests.attacks.test_signing_attacks import RawPeer, _port, _Sink
from tests.unit.link.fakes import waypoints
from uavnav.link.client import MissionClient
from uavnav.link.connection import MavConnection


def _thread_cpu_s(thread: threading.Thread) -> float:
    """User + system CPU seconds of one thread of this process (Linux /proc)."""
    with open(f"/proc/self/task/{thread.native_id}/stat") as f:
        fields = f.read().rsplit(")", 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / 100.0  # utime, stime in clock ticks (USER_HZ 100)


def _flood_of_peers(dest: tuple[str, int], n: int) -> None:
    beat = bytes(mav.MAVLink_heartbeat_message(6, 8, 0, 0, 4, 3).pack(mav.MAVLink(_Sink(), 250, 190)))
    for _ in range(n):  # each from a port of its own, never heard from again (a CLI run, a fuzzer)
        with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
            s.bind(("127.0.0.1", 0))
            s.sendto(beat, dest)


def _busy(thread: threading.Thread, seconds: float = 1.0) -> float:
    cpu0, t0 = _thread_cpu_s(thread), time.monotonic()
    time.sleep(seconds)
    return (_thread_cpu_s(thread) - cpu0) / (time.monotonic() - t0)


def test_a_thousand_peers_neither_fill_the_table_nor_stay_in_the_cpu() -> None:
    # PX4: it streams telemetry unasked to every peer, the heavier flavour to hold a full table
    cfg = MockConfig(flavor="px4", endpoints=["udpin:127.0.0.1:0"], speedup=10, gps_fix_delay_s=0.1,
                     peer_idle_s=2.0)
    with MockServer(cfg) as server, MavConnection.open(server.gcs_urls()[0], timeout_s=5) as conn:
        assert server._thread is not None
        ours = f"udpin 127.0.0.1:{conn._transport.port.getsockname()[1]}"
        before = _busy(server._thread)
        _flood_of_peers(_port(server), 1000)
        time.sleep(0.3)
        assert len(server.links) <= cfg.max_peers and ours in [lk.name for lk in server.links]
        started = time.monotonic()
        MissionClient(conn).upload_items(waypoints(50))
        assert time.monotonic() - started < 5
        # the stale peers' idle time runs out, seen by the once-a-second sweep; ours heartbeats at 1 Hz
        deadline = time.monotonic() + cfg.peer_idle_s + 1.0 + 2.0  # + the sweep's period + slack
        while [lk.name for lk in server.links] != [ours] and time.monotonic() < deadline:
            time.sleep(0.1)
        assert [lk.name for lk in server.links] == [ours]
        after = _busy(server._thread)
        # the work per second is what one peer costs again, whoever came and went meanwhile
        assert after < 1.5 * before + 0.05, (before, after)
        assert len(server.missions.plans[0].items) == 50


def test_a_newcomer_replaces_a_peer_that_never_said_anything_valid_first() -> None:
    cfg = MockConfig(flavor="px4", endpoints=["udpin:127.0.0.1:0"], speedup=10, max_peers=4)
    with MockServer(cfg) as server, MavConnection.open(server.gcs_urls()[0], timeout_s=5) as conn:
        noise = [RawPeer(_port(server)) for _ in range(10)]
        try:
            for peer in noise:
                peer.send(b"\xfd\x09garbage that is no frame")
                time.sleep(0.01)
            time.sleep(0.2)
            ours = f"udpin 127.0.0.1:{conn._transport.port.getsockname()[1]}"
            assert len(server.links) <= 4 and ours in [lk.name for lk in server.links]
        finally:
            for peer in noise:
                peer.close()


def test_a_handler_that_raises_mid_upload_answers_error_and_frees_the_transfer() -> None:
    # The mock answers MISSION_ACK(ERROR) at once and frees the transfer; the client takes an ERROR in
    # the middle of the items for a dropped transfer (as PX4's timeout is) and starts again: once
    # broken, the upload completes on the next round; broken for good, it fails with the ERROR after
    # its bounded rounds. Either way answered within seconds, never left to time out.
    cfg = MockConfig(flavor="px4", endpoints=["udpin:127.0.0.1:0"], speedup=10, gps_fix_delay_s=0.1)
    with MockServer(cfg) as server, MavConnection.open(server.gcs_urls()[0], timeout_s=5) as conn:
        real_store = server.missions.store
        calls = {"n": 0, "broken_from": 3, "broken_to": 3}

        def store_broken(*a: Any, **kw: Any) -> Any:
            calls["n"] += 1
            if calls["broken_from"] <= calls["n"] <= calls["broken_to"]:
                raise OverflowError("a value beyond what the handler expected")
            return real_store(*a, **kw)

        server.missions.store = store_broken  # type: ignore[method-assign]
        client = MissionClient(conn)
        started = time.monotonic()
        client.upload_items(waypoints(6))          # broken once: the next round completes
        assert time.monotonic() - started < 5.0
        assert len(server.missions.plans[0].items) == 6 and server.missions.transfers == {}
        calls["n"], calls["broken_to"] = 0, 10**9  # broken for good from the third item on
        started = time.monotonic()
        with pytest.raises(Exception, match="ERROR") as info:
            client.upload_items(waypoints(7))
        assert time.monotonic() - started < 10.0, info.value  # answered, not left to time out
        assert server.missions.transfers == {}
        assert len(server.missions.plans[0].items) == 6   # the old plan stands
        server.missions.store = real_store  # type: ignore[method-assign]
        client.upload_items(waypoints(7))  # the next upload is served normally
        assert len(server.missions.plans[0].items) == 7
