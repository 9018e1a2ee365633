"""Hostile vehicles and unpackable items against the upload machine (issue 15, "Uploads").

Each attack must end the upload at once with its real cause: never a success, never a misleading
"no MISSION_REQUEST" after the retries. Simulated link and clock (tests/unit/link/fakes.py).
"""

from __future__ import annotations

import re
import threading
from dataclasses import replace
from typing import Any

import pytest
from pymavlink.dialects.v20 import ardupilotmega as mav

from tests.unit.link.fakes import FakeVehicle, Sim, waypoints
from uavnav.errors import MissionError
from uavnav.link.client import MissionClient
from uavnav.link.machine import drive
from uavnav.link.upload import UploadMachine


def _upload(sim: Sim, items: list, **config: Any) -> Any:
    return sim.run(UploadMachine(sim.gcs_send, items, **sim.kw(**config)))


@pytest.mark.parametrize(("field", "value", "named"), [
    ("command", 70000, "field command = 70000"),
    ("command", -1, "field command = -1"),
    ("frame", 300, "field frame = 300"),
    ("autocontinue", 300, "field autocontinue = 300"),
    ("z", 1e39, "field z = 1e+39"),
    ("param3", -1e39, "field param3 = -1e+39"),
    ("x", 2**31, "field x = 2147483648"),
])
def test_an_unpackable_item_fails_before_the_first_byte_naming_item_and_field(field: str, value: Any,
                                                                               named: str) -> None:
    sim = Sim()
    items = waypoints(5)
    items[3] = replace(items[3], **{field: value})
    with pytest.raises(MissionError, match=rf"item 3 .*{re.escape(named)}.*nothing was sent"):
        _upload(sim, items)
    assert sim.gcs_tx.sent == {}  # not even the MISSION_COUNT


def test_more_items_than_mission_count_can_say_fails_before_sending() -> None:
    sim = Sim()
    items = [waypoints(1)[0]] * 65536  # refused on the count alone, before any item is looked at
    with pytest.raises(MissionError, match="uint16, at most 65535"):
        _upload(sim, items)
    assert sim.gcs_tx.sent == {}


class _StopsShort(FakeVehicle):
    """ACKs ACCEPTED once it holds ``count - 1 - short`` items, then stays silent (a hostile or buggy
    vehicle: it keeps a partial mission)."""

    short = 1

    def _on_item(self, msg: Any, now: float) -> None:
        if self.receiving is not None and msg.seq == self.expected == self.count - 1 - self.short:
            self.buffer.append(msg)
            self.stored[self.receiving] = list(self.buffer)
            self.receiving, self.deadline = None, None
            self._ack(mav.MAV_MISSION_ACCEPTED, getattr(msg, "mission_type", 0))
            return
        super()._on_item(msg, now)


@pytest.mark.parametrize("short", [1, 2])
@pytest.mark.parametrize("pipeline", [0, 2, 8])
def test_an_accepted_ack_before_the_last_item_was_requested_is_a_failure(short: int, pipeline: int) -> None:
    sim = Sim()
    sim.vehicle = _StopsShort(sim)
    sim.vehicle.short = short
    with pytest.raises(MissionError, match=r"ACCEPTED after requesting only items 0\.\.\d of 5.*partial"):
        _upload(sim, waypoints(5), pipeline=pipeline)
    assert sim.now < 4.0  # after the item patience, not after every retry and restart


def test_the_last_item_is_never_sent_before_the_vehicle_asks_for_it() -> None:
    sim = Sim()
    sim.vehicle.legacy_requests = False
    sent: list[int] = []
    send = sim.gcs_send

    def spy(msg: Any) -> None:
        if msg.get_type() == "MISSION_ITEM_INT" and msg.seq == 4:
            sent.append(sim.vehicle.rx.sent.get("MISSION_ITEM_INT", 0))
        send(msg)

    sim.run(UploadMachine(spy, waypoints(5), **sim.kw(pipeline=8)))
    assert sim.vehicle.stored[0] == waypoints(5)
    assert sent and sent[0] >= 4  # the vehicle had items 0..3 (and asked for 4) before 4 went out


class _AsksOutOfRange(FakeVehicle):
    """Answers MISSION_COUNT by asking for ``seq`` (beyond the count) or for another mission type."""

    seq = 7
    mission_type = 0

    def _on_count(self, count: int, mt: int, now: float) -> None:
        self.send(mav.MAVLink_mission_request_int_message(255, 190, self.seq, self.mission_type))


@pytest.mark.parametrize(("seq", "mtype", "cause"), [
    (7, 0, r"requested seq 7 of a 5-item upload \(valid: 0\.\.4\)"),
    (0, 1, r"requested fence item 0 during a mission upload"),
])
def test_a_vehicle_asking_for_items_that_do_not_exist_is_told_as_such(seq: int, mtype: int,
                                                                       cause: str) -> None:
    sim = Sim()
    sim.vehicle = _AsksOutOfRange(sim)
    sim.vehicle.seq, sim.vehicle.mission_type = seq, mtype
    with pytest.raises(MissionError, match=cause) as info:
        _upload(sim, waypoints(5))
    assert "no MISSION_REQUEST" not in str(info.value)


class _OneRequestConn:
    """Just enough of MavConnection for drive(): its handler gets one request, then silence."""

    url = "fake"
    closed = False
    rx_errors = 0

    def __init__(self, msg: Any) -> None:
        self.msg = msg

    def subscribe(self, handler: Any, types: Any, *, timer: Any, raw: Any = None) -> Any:
        conn = self

        class _Sub:
            def __enter__(self) -> None:
                threading.Timer(0.01, handler, (conn.msg,)).start()

            def __exit__(self, *exc: object) -> None:
                pass

        return _Sub()

    def wake(self) -> None:
        pass


def test_an_exception_in_the_receive_thread_ends_the_transfer_at_once_with_its_cause() -> None:
    request = mav.MAVLink_mission_request_int_message(255, 190, 0, 0)
    request.pack(mav.MAVLink(None, 1, 1))

    def broken_send(msg: Any) -> None:
        if msg.get_type() == "MISSION_ITEM_INT":
            raise OSError("the radio driver fell over")

    sim = Sim()
    machine = UploadMachine(broken_send, waypoints(3), **sim.kw())
    with pytest.raises(OSError, match="radio driver fell over"):
        drive(_OneRequestConn(request), machine)


def test_the_client_does_not_retry_a_partial_upload_into_a_success() -> None:
    sim = Sim()
    sim.vehicle = _StopsShort(sim)
    client = MissionClient.on(sim.gcs_send, sim.run, **{k: v for k, v in sim.kw().items()
                                                         if k != "config"})
    with pytest.raises(MissionError, match="partial"):
        client.upload_items(waypoints(5))
