"""Connecting asks for the vehicle's HEARTBEAT (MAV_CMD_REQUEST_MESSAGE) instead of waiting for the next
one: against peers that answer as ArduPilot and PX4 do (tests/real_sitl/test_connect_at_once.py checks
the firmwares themselves) and that send their own heartbeat only every 30 s."""

from __future__ import annotations

import threading
import time

import pytest
from pymavlink import mavutil
from pymavlink.dialects.v20 import ardupilotmega as mav

from uavnav.link.connection import MavConnection


class SlowPeer:
    """A vehicle on udpin: a heartbeat every 30 s, ATTITUDE at 20 Hz once a GCS is known (a firmware's
    streams); REQUEST_MESSAGE(HEARTBEAT) answered like ArduPilot (any target system; ACK, then
    HEARTBEAT) or PX4 (its own system only; HEARTBEAT, then ACK)."""

    def __init__(self, autopilot: int, sysid: int = 1) -> None:
        self.conn = mavutil.mavlink_connection("udpin:127.0.0.1:0", source_system=sysid, source_component=1)
        self.conn.mav = mav.MAVLink(self.conn, srcSystem=sysid, srcComponent=1)
        self.sysid = sysid
        self.autopilot = autopilot
        self.requests: list[tuple[int, int]] = []
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._loop, daemon=True)
        self._thread.start()

    @property
    def url(self) -> str:
        return f"udpout:127.0.0.1:{self.conn.port.getsockname()[1]}"

    def _heartbeat(self) -> None:
        self.conn.mav.heartbeat_send(mav.MAV_TYPE_QUADROTOR, self.autopilot, 0, 0, 3)

    def _loop(self) -> None:
        last = time.monotonic()  # the first heartbeat would come 30 s after the start
        last_stream = 0.0
        while not self._stop.is_set():
            msg = self.conn.recv_msg()
            if msg is not None and msg.get_type() == "COMMAND_LONG" \
                    and msg.command == mav.MAV_CMD_REQUEST_MESSAGE and msg.param1 == 0:
                self.requests.append((msg.target_system, msg.target_component))
                px4 = self.autopilot == mav.MAV_AUTOPILOT_PX4
                if msg.target_system == self.sysid or not px4:
                    ack = (mav.MAV_CMD_REQUEST_MESSAGE, mav.MAV_RESULT_ACCEPTED, 0, 0, 255, 190)
                    if px4:
                        self._heartbeat()
                    self.conn.mav.command_ack_send(*ack)
                    if not px4:
                        self._heartbeat()
            now = time.monotonic()
            if self.conn.clients and now - last > 30:
                self._heartbeat()
                last = now
            if self.conn.clients and now - last_stream > 0.05:
                self.conn.mav.attitude_send(int(now * 1e3) & 0xFFFFFFFF, 0, 0, 0, 0, 0, 0)
                last_stream = now
            if msg is None:
                self.conn.select(0.01)

    def close(self) -> None:
        self._stop.set()
        self._thread.join(2)
        self.conn.close()


@pytest.mark.parametrize(("autopilot", "sysid"), [(mav.MAV_AUTOPILOT_ARDUPILOTMEGA, 1),
                                                  (mav.MAV_AUTOPILOT_PX4, 1), (mav.MAV_AUTOPILOT_PX4, 7)],
                         ids=["ardupilot", "px4", "px4-system-7"])
def test_connect_asks_for_the_heartbeat_and_takes_its_ack(autopilot: int, sysid: int) -> None:
    peer = SlowPeer(autopilot, sysid)
    try:
        t0 = time.monotonic()
        with MavConnection.open(peer.url, timeout_s=5) as conn:
            took = time.monotonic() - t0
            assert conn.identity is not None and conn.target_system == sysid
        assert took < 0.5  # the peer's own heartbeat would have taken 30 s
        # asked of every system (PX4 ignores that) and of system 1 at once; of any other system once
        # it was heard from
        assert {(0, 0), (1, 0)} <= set(peer.requests)
        if sysid != 1:
            assert (sysid, 0) in peer.requests
    finally:
        peer.close()


def test_a_peer_that_never_answers_still_connects_on_its_own_heartbeat() -> None:
    from tests.unit.link.test_connection import Peer  # heartbeats every 0.2 s, ignores commands

    peer = Peer()
    try:
        with MavConnection.open(peer.url, timeout_s=5) as conn:
            assert conn.target_system == 1
    finally:
        peer.close()
