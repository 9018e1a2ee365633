"""A vehicle that lies about its count or stops answering ends every command with a clear error within
seconds, naming the vehicle (issue 29: 65,535 items announced, then a stall, held ``download`` and
``upload``'s read-back for 89.8 s)."""

from __future__ import annotations

import time
from pathlib import Path

import pytest
from pymavlink.dialects.v20 import ardupilotmega as mav

from tests.integration.link_helpers import mission_of
from tests.unit.link.test_connection import Peer
from uavnav.cli import main
from uavnav.mission import MissionItem, save_mission
from uavnav.mission.items import from_message, to_message

pytestmark = pytest.mark.integration


class LyingVehicle(Peer):
    """Stores what it is sent, then announces ``count`` items in a download and answers ``answered``."""

    def __init__(self, count: int, answered: int) -> None:
        self.count, self.answered = count, answered
        self.stored: list[MissionItem] = []
        self._expect = 0
        super().__init__(autopilot=mav.MAV_AUTOPILOT_PX4)

    def _loop(self) -> None:
        last_hb = 0.0
        while not self._stop.is_set():
            msg = self.conn.recv_msg()
            if msg is not None:
                self._answer(msg)
            if self.conn.clients and time.monotonic() - last_hb > 0.2:
                self.conn.mav.heartbeat_send(mav.MAV_TYPE_QUADROTOR, self.autopilot, 0, 0, 3)
                last_hb = time.monotonic()
            if msg is None:
                self.conn.select(0.02)

    def _answer(self, msg) -> None:
        t, m = msg.get_type(), self.conn.mav
        if t == "MISSION_COUNT" and msg.mission_type == 0:
            self.stored, self._expect, self._n = [], 0, msg.count
            m.mission_request_int_send(255, 190, 0, 0)
        elif t == "MISSION_ITEM_INT" and msg.seq == self._expect:
            self.stored.append(from_message(msg))
            self._expect += 1
            if self._expect < self._n:
                m.mission_request_int_send(255, 190, self._expect, 0)
            else:
                m.mission_ack_send(255, 190, 0, 0)
        elif t == "MISSION_REQUEST_LIST" and msg.mission_type == 0:
            m.mission_count_send(255, 190, self.count, 0)
        elif t == "MISSION_REQUEST_INT" and msg.mission_type == 0 and msg.seq < min(self.answered,
                                                                                      len(self.stored)):
            m.send(to_message(self.stored[msg.seq], 255, 190))


@pytest.fixture
def plan(tmp_path: Path) -> Path:
    p = tmp_path / "m.plan"
    save_mission(mission_of(10, "px4"), p)
    return p


def _timed(argv: list[str], capsys) -> tuple[int, str, float]:
    t0 = time.monotonic()
    code = main(argv)
    return code, capsys.readouterr().err, time.monotonic() - t0


def test_a_read_back_count_unlike_the_one_sent_fails_the_verify_at_once(plan: Path, capsys) -> None:
    v = LyingVehicle(count=65535, answered=65535)
    try:
        code, err, took = _timed(["upload", str(plan), "--connect", v.url, "--read-back"], capsys)
    finally:
        v.close()
    assert code == 1 and took < 5, (took, err)
    assert "65535" in err and "10" in err and v.url in err, err


@pytest.mark.parametrize("count", [65535])
def test_a_download_that_stalls_ends_within_seconds_naming_the_vehicle(count: int, plan: Path, tmp_path: Path,
                                                                      capsys) -> None:
    v = LyingVehicle(count=count, answered=5)
    try:
        assert main(["upload", str(plan), "--connect", v.url, "--no-verify"]) == 0
        code, err, took = _timed(["download", "--connect", v.url, "--out", str(tmp_path / "d.plan")], capsys)
    finally:
        v.close()
    assert code == 1 and took < 15, (took, err)
    assert f"seq 5 of {count}" in err and v.url in err, err
