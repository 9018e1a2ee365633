"""MavConnection over real loopback UDP against a bare pymavlink peer written here."""

from __future__ import annotations

import threading
import time

import pytest
from pymavlink import mavutil
from pymavlink.dialects.v20 import ardupilotmega as mav

from uavnav.errors import ConfigError, LinkTimeout
from uavnav.link.connection import MavConnection, parse_signing_key
from uavnav.link.framing import mission_request_fields


class Peer:
    """A vehicle stand-in: pymavlink udpin on a free port, MAVLink 2, heartbeats on demand."""

    def __init__(self, autopilot: int = mav.MAV_AUTOPILOT_PX4, sysid: int = 1) -> None:
        self.conn = mavutil.mavlink_connection("udpin:127.0.0.1:0", source_system=sysid, source_component=1)
        self.conn.mav = mav.MAVLink(self.conn, srcSystem=sysid, srcComponent=1)
        self.conn.first_byte = False
        self.port = self.conn.port.getsockname()[1]
        self.autopilot = autopilot
        self.received: list = []
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._loop, daemon=True)
        self._thread.start()

    @property
    def url(self) -> str:
        return f"udpout:127.0.0.1:{self.port}"

    def _loop(self) -> None:
        last_hb = 0.0
        while not self._stop.is_set():
            try:
                msg = self.conn.recv_msg()
            except mav.MAVError:  # a frame signed with another key
                continue
            if msg is not None and msg.get_type() != "BAD_DATA":
                self.received.append((time.monotonic(), msg))
            if self.conn.clients and time.monotonic() - last_hb > 0.2:
                self.conn.mav.heartbeat_send(mav.MAV_TYPE_QUADROTOR, self.autopilot, 0, 0, 3)
                last_hb = time.monotonic()
            if msg is None:
                self.conn.select(0.02)

    def close(self) -> None:
        self._stop.set()
        self._thread.join(2)
        self.conn.close()


@pytest.fixture
def peer():
    p = Peer()
    yield p
    p.close()


def test_connect_sends_heartbeats_first_and_discovers_the_vehicle(peer: Peer) -> None:
    with MavConnection.open(peer.url, timeout_s=5) as conn:
        assert conn.identity is not None
        assert (conn.target_system, conn.target_component, conn.identity.flavour) == (1, 1, "px4")
        time.sleep(1.2)
    beats = [m for _, m in peer.received if m.get_type() == "HEARTBEAT"]
    assert len(beats) >= 2
    assert beats[0].type == mav.MAV_TYPE_GCS and beats[0].get_srcSystem() == 255
    assert beats[0].get_srcComponent() == mav.MAV_COMP_ID_MISSIONPLANNER
    assert all(m._header.mlen is not None and m.get_msgbuf()[0] == 0xFD for m in beats)  # MAVLink 2


def test_no_vehicle_is_a_link_timeout_naming_the_url() -> None:
    import socket

    s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    s.bind(("127.0.0.1", 0))
    url = f"udpout:127.0.0.1:{s.getsockname()[1]}"
    try:
        t0 = time.monotonic()
        with pytest.raises(LinkTimeout, match=url):
            MavConnection.open(url, timeout_s=0.5)
        assert time.monotonic() - t0 < 3
    finally:
        s.close()
    assert not [t for t in threading.enumerate() if t.name.startswith("mav-") and url in t.name]


def test_subscribers_each_get_every_message_of_their_types(peer: Peer) -> None:
    with MavConnection.open(peer.url, timeout_s=5) as conn:
        a, b, c = [], [], []
        conn.subscribe(a.append, ("HEARTBEAT",))
        conn.subscribe(b.append, ("HEARTBEAT", "STATUSTEXT"))
        conn.subscribe(c.append, ("STATUSTEXT",))
        peer.conn.mav.statustext_send(mav.MAV_SEVERITY_INFO, b"hello")
        deadline = time.monotonic() + 3
        while (not c or len(a) < 2) and time.monotonic() < deadline:
            time.sleep(0.02)
        assert c and c[0].text == "hello"
        assert len(a) >= 2 and all(m.get_type() == "HEARTBEAT" for m in a)
        assert {m.get_type() for m in b} == {"HEARTBEAT", "STATUSTEXT"}


def _until(cond, timeout_s: float = 3.0) -> None:
    deadline = time.monotonic() + timeout_s
    while not cond() and time.monotonic() < deadline:
        time.sleep(0.01)
    assert cond()


def test_a_raw_handler_gets_the_frames_only_while_no_other_subscriber_wants_their_type(peer: Peer) -> None:
    # an upload's MISSION_REQUEST_INTs go to its raw handler undecoded (the hot path); another subscriber
    # to the type must still get every one decoded, so then nothing is taken raw
    with MavConnection.open(peer.url, timeout_s=5) as conn:
        raw: list[bytes] = []
        decoded: list = []
        other: list = []
        conn.subscribe(decoded.append, ("MISSION_REQUEST_INT", "STATUSTEXT"),
                       raw={"MISSION_REQUEST_INT": lambda frame: raw.append(frame) or True})
        peer.conn.mav.mission_request_int_send(255, 190, 7, 0)
        _until(lambda: raw)
        assert mission_request_fields(raw[0]) == (1, 1, 7, 255, 190, 0) and decoded == []
        with conn.subscribe(other.append, ("MISSION_REQUEST_INT",)):
            peer.conn.mav.mission_request_int_send(255, 190, 8, 0)
            _until(lambda: decoded and other)
            assert [m.seq for m in decoded] == [8] and [m.seq for m in other] == [8] and len(raw) == 1
        peer.conn.mav.mission_request_int_send(255, 190, 9, 2)
        peer.conn.mav.statustext_send(mav.MAV_SEVERITY_INFO, b"after")
        _until(lambda: len(raw) == 2 and len(decoded) == 2)
        assert mission_request_fields(raw[1])[2:] == (9, 255, 190, 2)
        assert decoded[-1].get_type() == "STATUSTEXT"


def test_a_raw_frame_the_handler_declines_is_decoded_and_dispatched(peer: Peer) -> None:
    with MavConnection.open(peer.url, timeout_s=5) as conn:
        decoded: list = []
        conn.subscribe(decoded.append, ("MISSION_REQUEST_INT",), raw={"MISSION_REQUEST_INT": lambda f: False})
        peer.conn.mav.mission_request_int_send(255, 190, 3, 1)
        _until(lambda: decoded)
        assert (decoded[0].seq, decoded[0].mission_type, decoded[0].get_srcSystem()) == (3, 1, 1)
    with pytest.raises(ValueError, match="raw"):
        conn.subscribe(decoded.append, ("HEARTBEAT",), raw={"MISSION_REQUEST_INT": lambda f: True})


def test_close_stops_both_threads(peer: Peer) -> None:
    conn = MavConnection.open(peer.url, timeout_s=5)
    names = {t.name for t in threading.enumerate()}
    assert f"mav-rx {peer.url}" in names and f"mav-hb {peer.url}" in names
    conn.close()
    names = {t.name for t in threading.enumerate()}
    assert f"mav-rx {peer.url}" not in names and f"mav-hb {peer.url}" not in names
    conn.close()  # idempotent


def test_signing_signs_everything_we_send(peer: Peer) -> None:
    key = "00112233445566778899aabbccddeeff00112233445566778899aabbccddeeff"
    peer.conn.setup_signing(bytes.fromhex(key), sign_outgoing=True)
    with MavConnection.open(peer.url, timeout_s=5, signing_key=key):
        time.sleep(0.3)
    beats = [m for _, m in peer.received if m.get_type() == "HEARTBEAT"]
    assert beats and all(m.get_signed() for m in beats)


def test_wrong_key_hears_nothing(peer: Peer) -> None:
    peer.conn.setup_signing(parse_signing_key("right passphrase"), sign_outgoing=True)
    with pytest.raises(LinkTimeout):
        MavConnection.open(peer.url, timeout_s=0.8, signing_key="wrong passphrase")


@pytest.mark.parametrize("url", ["bogus", "udpout:127.0.0.1", "udpin:localhost:x", "/dev/ttyS0,fast",
                                 "serial:/dev/ttyS0:abc"])
def test_malformed_urls_are_config_errors(url: str) -> None:
    with pytest.raises(ConfigError, match="--connect"):
        MavConnection.open(url, timeout_s=0.1)


def test_signing_keys() -> None:
    assert parse_signing_key("ab" * 32) == bytes.fromhex("ab" * 32)
    assert len(parse_signing_key("a passphrase")) == 32
    with pytest.raises(ConfigError):
        parse_signing_key("")
