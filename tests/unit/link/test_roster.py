"""The roster tells two vehicles with one system id from one vehicle that moved, on a clock of its own."""

from __future__ import annotations

import pytest

from uavnav.errors import DuplicateSystemId, LinkTimeout
from uavnav.link.connection import MAV
from uavnav.link.roster import Roster

COPTER, ARDUPILOT, PX4 = MAV.MAV_TYPE_QUADROTOR, MAV.MAV_AUTOPILOT_ARDUPILOTMEGA, MAV.MAV_AUTOPILOT_PX4


class Clock:
    def __init__(self) -> None:
        self.t = 100.0

    def __call__(self) -> float:
        return self.t


def roster() -> tuple[Roster, Clock]:
    clock = Clock()
    return Roster("udpin:127.0.0.1:14550", clock=clock), clock


def test_two_sources_interleaving_are_two_vehicles_named_in_the_error() -> None:
    r, clock = roster()
    for src in ("127.0.0.1:5001", "127.0.0.1:5002", "127.0.0.1:5001"):
        r.heartbeat(1, 1, COPTER, ARDUPILOT, src)
        clock.t += 0.5
    with pytest.raises(DuplicateSystemId) as info:
        r.check(1)
    assert info.value.system_id == 1
    assert "127.0.0.1:5001" in str(info.value) and "127.0.0.1:5002" in str(info.value)
    assert not r.confirmed(1)


def test_a_vehicle_that_moved_to_a_new_port_is_one_vehicle() -> None:
    r, clock = roster()
    for _ in range(3):
        r.heartbeat(1, 1, COPTER, ARDUPILOT, "127.0.0.1:5001")
        clock.t += 1.0
    for _ in range(5):  # rebooted: a new source port, the old one silent
        r.heartbeat(1, 1, COPTER, ARDUPILOT, "127.0.0.1:6001")
        clock.t += 1.0
    r.check(1)
    assert r.confirmed(1)


def test_not_confirmed_while_a_second_source_is_undecided() -> None:
    r, clock = roster()
    r.heartbeat(1, 1, COPTER, ARDUPILOT, "127.0.0.1:5001")
    clock.t += 2.5
    r.heartbeat(1, 1, COPTER, ARDUPILOT, "127.0.0.1:5002")  # the old one was heard 2.5 s ago
    assert not r.confirmed(1)
    with pytest.raises(LinkTimeout):
        r.wait_confirmed(1, timeout_s=0.0)
    clock.t += 3.5  # the first fell silent: it moved
    assert r.confirmed(1)


def test_kinds_interleaving_on_one_stream_are_two_vehicles() -> None:
    """TCP or serial (no addresses): an ArduPilot and a PX4 answering as system 3."""
    r, clock = roster()
    for autopilot in (ARDUPILOT, PX4, ARDUPILOT):
        r.heartbeat(3, 1, COPTER, autopilot)
        clock.t += 0.4
    with pytest.raises(DuplicateSystemId, match="two kinds"):
        r.check(3)


def test_two_unique_ids_for_one_system_are_two_vehicles() -> None:
    r, _ = roster()
    r.heartbeat(2, 1, COPTER, ARDUPILOT)
    r.autopilot_version(2, 0x1111, bytes(18))
    r.autopilot_version(2, 0x1111, bytes(18))  # the same vehicle answering twice
    r.check(2)
    r.autopilot_version(2, 0x2222, bytes(18))
    with pytest.raises(DuplicateSystemId, match="unique ids"):
        r.check(2)


def test_ground_stations_and_gimbals_are_not_vehicles() -> None:
    r, _ = roster()
    r.heartbeat(255, 190, MAV.MAV_TYPE_GCS, MAV.MAV_AUTOPILOT_INVALID, "127.0.0.1:7000")
    r.heartbeat(1, 154, MAV.MAV_TYPE_GIMBAL, MAV.MAV_AUTOPILOT_INVALID, "127.0.0.1:7001")
    r.heartbeat(4, 1, COPTER, PX4, "127.0.0.1:7002")
    assert r.systems() == [4]
    ident = r.identity(4)
    assert ident is not None and ident.flavour.value == "px4"
