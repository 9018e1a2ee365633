"""Vehicle.start_mission asks again while the vehicle refuses the start for now (PX4's commander before
its navigator has checked a new mission: DENIED, "No valid mission"), and never for a refusal that
stands."""

from __future__ import annotations

from types import SimpleNamespace
from typing import Any

import pytest
from pymavlink.dialects.v20 import common as mav

from uavnav.errors import CommandRejected
from uavnav.link.connection import VehicleIdentity
from uavnav.link.vehicle import Vehicle

PX4, ARDUPILOT = mav.MAV_AUTOPILOT_PX4, mav.MAV_AUTOPILOT_ARDUPILOTMEGA


def _vehicle(autopilot: int, refusals: list[int]) -> tuple[Vehicle, list[int], list[float]]:
    """A Vehicle whose MISSION_START is refused with ``refusals`` first; it records starts and pauses."""
    v = object.__new__(Vehicle)
    v.identity = VehicleIdentity(1, 1, autopilot, mav.MAV_TYPE_QUADROTOR)
    v.telemetry = SimpleNamespace(wait_for=lambda *a, **k: None, armed=True)
    starts: list[int] = []
    pauses: list[float] = []

    def command(command: int, *params: float, **kw: Any) -> None:
        if command == mav.MAV_CMD_MISSION_START:
            starts.append(int(params[0]))
            if refusals:
                raise CommandRejected(command, refusals.pop(0), "No valid mission")

    v.command = command  # type: ignore[method-assign]
    v.set_current = lambda seq: None  # type: ignore[method-assign]
    v.set_mode = lambda name: None  # type: ignore[method-assign]
    v.arm = lambda: None  # type: ignore[method-assign]
    return v, starts, pauses


def test_px4_denied_start_is_asked_again_until_it_takes() -> None:
    v, starts, pauses = _vehicle(PX4, [mav.MAV_RESULT_DENIED, mav.MAV_RESULT_DENIED])
    v.start_mission(pause=pauses.append)
    assert starts == [0, 0, 0] and len(pauses) == 2


def test_a_start_denied_for_good_fails_within_the_bound() -> None:
    v, starts, _ = _vehicle(PX4, [mav.MAV_RESULT_DENIED] * 1000)
    with pytest.raises(CommandRejected, match="No valid mission"):
        v.start_mission(retry_s=0.5)
    assert 2 <= len(starts) <= 4


@pytest.mark.parametrize(("autopilot", "result"), [(PX4, mav.MAV_RESULT_UNSUPPORTED),
                                                   (ARDUPILOT, mav.MAV_RESULT_DENIED),
                                                   (ARDUPILOT, mav.MAV_RESULT_FAILED)])
def test_a_refusal_that_stands_is_not_asked_again(autopilot: int, result: int) -> None:
    # ArduCopter's DENIED (e.g. an empty mission, or its first item) does not go away by asking again
    v, starts, pauses = _vehicle(autopilot, [result])
    with pytest.raises(CommandRejected):
        v.start_mission(pause=pauses.append)
    assert len(starts) == 1 and pauses == []


def test_temporarily_rejected_is_asked_again_on_any_autopilot() -> None:
    v, starts, pauses = _vehicle(ARDUPILOT, [mav.MAV_RESULT_TEMPORARILY_REJECTED])
    v.start_mission(pause=pauses.append)
    assert len(starts) == 2 and pauses == [0.2]
