"""Signing attacks (issue 15, "Signing"): forged future timestamps, replays from another UDP port, and
unsigned traffic beside a signed session, against uavnav's receive path and against the mock.

The attacker is plain pymavlink on its own UDP socket, as any local process could be.
"""

from __future__ import annotations

import socket
import threading
import time
from collections.abc import Iterator
from typing import Any

import pytest
from pymavlink.dialects.v20 import ardupilotmega as mav

from sitl_mock.server import MockConfig, MockServer
from tests.unit.link.fakes import waypoints
from uavnav.link.client import MissionClient
from uavnav.link.connection import MavConnection
from uavnav.link.machine import TransferConfig
from uavnav.link.signing import SignatureVerifier, wall_timestamp

KEY = bytes(range(32))
OTHER_KEY = bytes(32 - i for i in range(32))


class _Sink:
    def write(self, buf: bytes) -> None:
        pass


def signer(key: bytes, *, sysid: int = 255, compid: int = 190, link_id: int = 1,
           timestamp: int | None = None) -> Any:
    enc = mav.MAVLink(_Sink(), srcSystem=sysid, srcComponent=compid)
    enc.signing.secret_key, enc.signing.sign_outgoing, enc.signing.link_id = key, True, link_id
    enc.signing.timestamp = wall_timestamp() if timestamp is None else timestamp
    return enc


class RawPeer:
    """A UDP socket on a port of its own, with a key-less parser for what comes back."""

    def __init__(self, dest: tuple[str, int]) -> None:
        self.dest = dest
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.bind(("127.0.0.1", 0))
        self.sock.settimeout(0.05)
        self.parser = mav.MAVLink(None)
        self.parser.robust_parsing = True

    def send(self, frame: bytes) -> None:
        self.sock.sendto(frame, self.dest)

    def recv(self, mtype: str, timeout_s: float) -> Any:
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            try:
                data = self.sock.recv(65536)
            except TimeoutError:
                continue
            for m in self.parser.parse_buffer(data) or []:
                if m.get_type() == mtype:
                    return m
        return None

    def close(self) -> None:
        self.sock.close()


@pytest.fixture
def mock_server(request: pytest.FixtureRequest) -> Iterator[MockServer]:
    flavor = getattr(request, "param", "ardupilot")
    cfg = MockConfig(flavor=flavor, endpoints=["udpin:127.0.0.1:0"], speedup=20, gps_fix_delay_s=0.1,
                     signing_key=KEY)
    with MockServer(cfg) as server:
        yield server


def _port(server: MockServer) -> tuple[str, int]:
    host, port = server.actual_urls()[0].split(":")[1:]
    return host, int(port)


def _client(server: MockServer) -> MavConnection:
    conn = MavConnection.open(server.gcs_urls()[0], signing_key=KEY, timeout_s=5)
    return conn


def _upload(conn: MavConnection, n: int) -> None:
    deadline = time.monotonic() + 5
    client = MissionClient(conn)
    while True:  # ArduPilot needs its home before it takes a mission
        try:
            client.upload_items(waypoints(n))
            return
        except Exception:
            if time.monotonic() > deadline:
                raise
            time.sleep(0.1)


# ------------------------------------------------------------------------------------ the verifier
def test_forged_future_timestamps_never_lock_out_the_right_key() -> None:
    verifier = SignatureVerifier(KEY)
    future = wall_timestamp() + 10**12
    forger = signer(OTHER_KEY, timestamp=future)
    for _ in range(256):
        assert not verifier.check(bytes(mav.MAVLink_heartbeat_message(6, 8, 0, 0, 4, 3).pack(forger)))
    assert verifier.streams == {}  # nothing stored from a frame that did not authenticate
    right = signer(KEY)
    assert verifier.check(bytes(mav.MAVLink_heartbeat_message(6, 8, 0, 0, 4, 3).pack(right)))
    assert verifier.bad_signature == 256 and verifier.accepted == 1


def test_timestamps_are_kept_per_stream_and_a_replay_is_refused() -> None:
    verifier = SignatureVerifier(KEY)
    a, b = signer(KEY, link_id=1), signer(KEY, link_id=2, timestamp=wall_timestamp() - 1000)
    frame_a = bytes(mav.MAVLink_mission_clear_all_message(1, 1, 0).pack(a))
    frame_b = bytes(mav.MAVLink_mission_clear_all_message(1, 1, 0).pack(b))
    assert verifier.check(frame_a)
    assert verifier.check(frame_b)  # older than a's, but another stream (link id 2)
    assert not verifier.check(frame_a) and not verifier.check(frame_b)  # replays
    stale = signer(KEY, link_id=3, timestamp=wall_timestamp() - 7_000_000)  # 70 s behind us
    assert not verifier.check(bytes(mav.MAVLink_heartbeat_message(6, 8, 0, 0, 4, 3).pack(stale)))
    assert verifier.replayed == 3


# ------------------------------------------------------------------------------- uavnav's receive path
def test_forged_heartbeats_to_uavnavs_port_do_not_break_a_signed_upload(mock_server: MockServer) -> None:
    with _client(mock_server) as conn:
        local_port = conn._transport.port.getsockname()[1]
        attacker = RawPeer(("127.0.0.1", local_port))
        beats: list[Any] = []
        sub = conn.subscribe(beats.append, ("HEARTBEAT",))  # as the Vehicle's telemetry does
        try:
            for link_id in range(256):  # every stream the vehicle could be sending on
                forger = signer(OTHER_KEY, sysid=1, compid=1, link_id=link_id,
                                timestamp=wall_timestamp() + 10**12)
                attacker.send(bytes(mav.MAVLink_heartbeat_message(2, 3, 0, 0, 4, 3).pack(forger)))
            time.sleep(0.2)
            started = time.monotonic()
            _upload(conn, 20)
            assert time.monotonic() - started < 5
        finally:
            attacker.close()
            sub.close()
        assert conn._reader.verifier.bad_signature >= 256
        # only the vehicle's own (signed, base_mode set) heartbeats got through, none of the forged ones
        assert all(b.get_signed() and b.base_mode != 0 for b in beats)
    assert len(mock_server.missions.plans[0].items) == 20


def test_unsigned_frames_reach_no_subscriber_of_a_signed_link(mock_server: MockServer) -> None:
    with _client(mock_server) as conn:
        got: list[Any] = []
        sub = conn.subscribe(got.append, ("STATUSTEXT", "RADIO_STATUS"))
        attacker = RawPeer(("127.0.0.1", conn._transport.port.getsockname()[1]))
        plain = mav.MAVLink(_Sink(), srcSystem=1, srcComponent=1)
        try:
            attacker.send(bytes(mav.MAVLink_statustext_message(2, b"unsigned lie").pack(plain)))
            attacker.send(bytes(mav.MAVLink_radio_status_message(200, 190, 50, 0, 0, 0, 0).pack(plain)))
            time.sleep(0.3)
        finally:
            attacker.close()
            sub.close()
        # what a radio injects gets through unsigned, nothing else does (the vehicle's own texts are signed)
        assert [m.get_type() for m in got if not m.get_signed()] == ["RADIO_STATUS"]


# ----------------------------------------------------------------------------------------- the mock
def test_a_signed_clear_replayed_from_another_port_is_refused(mock_server: MockServer) -> None:
    with _client(mock_server) as conn:
        _upload(conn, 5)
    first, second = RawPeer(_port(mock_server)), RawPeer(_port(mock_server))
    try:
        clear = bytes(mav.MAVLink_mission_clear_all_message(1, 1, 0).pack(signer(KEY, link_id=7)))
        first.send(clear)
        assert first.recv("MISSION_ACK", 2.0) is not None
        assert mock_server.missions.plans[0].items == []
        with _client(mock_server) as conn:
            _upload(conn, 5)
        second.send(clear)  # captured seconds ago, sent again from a new port
        assert second.recv("MISSION_ACK", 0.5) is None
        assert len(mock_server.missions.plans[0].items) == 5
    finally:
        first.close()
        second.close()


@pytest.mark.parametrize("mock_server", ["ardupilot", "px4"], indirect=True)
def test_the_mock_takes_unsigned_only_what_its_firmware_does(mock_server: MockServer) -> None:
    peer = RawPeer(_port(mock_server))
    plain = mav.MAVLink(_Sink(), srcSystem=250, srcComponent=190)
    try:
        peer.send(bytes(mav.MAVLink_heartbeat_message(6, 8, 0, 0, 4, 3).pack(plain)))
        assert peer.recv("HEARTBEAT", 2.0) is not None  # it still talks (signed) to a new peer
        peer.send(bytes(mav.MAVLink_radio_status_message(200, 190, 50, 0, 0, 0, 0).pack(plain)))
        peer.send(bytes(mav.MAVLink_mission_request_list_message(1, 1, 0).pack(plain)))
        assert peer.recv("MISSION_COUNT", 0.5) is None
        port = peer.sock.getsockname()[1]
        counts = next(lk["signing"] for lk in mock_server.stats()["links"] if lk["name"].endswith(f":{port}"))
        assert counts["unsigned_accepted"] == 1 and counts["rejected"] == 2  # RADIO_STATUS only
    finally:
        peer.close()


@pytest.mark.parametrize("mock_server", ["px4"], indirect=True)
def test_unsigned_requests_from_another_port_do_not_slow_a_signed_download(mock_server: MockServer) -> None:
    with _client(mock_server) as conn:
        _upload(conn, 200)
        stop = threading.Event()
        plain = mav.MAVLink(_Sink(), srcSystem=250, srcComponent=190)
        flood = RawPeer(_port(mock_server))

        def pester() -> None:
            while not stop.is_set():
                flood.send(bytes(mav.MAVLink_mission_request_list_message(1, 1, 0).pack(plain)))
                stop.wait(0.02)  # 50 per second

        thread = threading.Thread(target=pester, daemon=True)
        thread.start()
        try:
            started = time.monotonic()
            result = MissionClient(conn, TransferConfig()).download_items()
            elapsed = time.monotonic() - started
        finally:
            stop.set()
            thread.join()
            flood.close()
        assert len(result.items) == 200
        assert elapsed < 10.0  # (1.5 s before the flood on a quiet machine; it took 63.6 s with it)
