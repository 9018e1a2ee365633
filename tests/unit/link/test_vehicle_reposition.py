"""Vehicle.reposition: the altitude each autopilot understands (above home; PX4's navigator: AMSL)."""

from __future__ import annotations

import math
from types import SimpleNamespace
from typing import Any

import pytest
from pymavlink.dialects.v20 import common as mav

from uavnav.errors import VehicleNotReady
from uavnav.link.connection import VehicleIdentity
from uavnav.link.vehicle import Home, Vehicle


def _vehicle(autopilot: int, *, home_amsl_m: float | None, position: Any = None) -> tuple[Vehicle, list]:
    """A Vehicle whose link is replaced by a recorder of the commands it sends."""
    v = object.__new__(Vehicle)
    sent: list[tuple[int, tuple[float, ...], dict[str, Any]]] = []
    v.identity = VehicleIdentity(1, 1, autopilot, mav.MAV_TYPE_QUADROTOR)
    v.telemetry = SimpleNamespace(home=None if home_amsl_m is None else Home(47.4, 8.5, home_amsl_m),
                                  position=position)
    v.command = lambda command, *params, **kw: sent.append((command, params, kw))  # type: ignore[method-assign]
    return v, sent


def test_px4_reposition_goes_out_amsl() -> None:
    # PX4 reads DO_REPOSITION param7 as AMSL whatever the frame: 15 m "above home" sent as it is flew the
    # real PX4 SITL from 15 m up to the ground (home 488 m AMSL)
    v, sent = _vehicle(mav.MAV_AUTOPILOT_PX4, home_amsl_m=488.0)
    v.reposition(47.3978, 8.5457, 15.0, speed_m_s=8.0)
    [(command, params, kw)] = sent
    assert command == mav.MAV_CMD_DO_REPOSITION
    assert kw["use_int"] and kw["frame"] == mav.MAV_FRAME_GLOBAL_INT
    assert params[0] == 8.0 and int(params[1]) & mav.MAV_DO_REPOSITION_FLAGS_CHANGE_MODE
    assert math.isnan(params[3])                      # keep the yaw mode
    assert params[4:6] == (47.3978, 8.5457)
    assert params[6] == pytest.approx(503.0)


def test_px4_without_home_uses_the_report_height() -> None:
    pos = SimpleNamespace(alt_m=510.0, rel_alt_m=20.0)
    v, sent = _vehicle(mav.MAV_AUTOPILOT_PX4, home_amsl_m=None, position=pos)
    v.reposition(47.3978, 8.5457, 15.0)
    assert sent[0][1][6] == pytest.approx(505.0)


def test_px4_with_nothing_known_refuses() -> None:
    v, sent = _vehicle(mav.MAV_AUTOPILOT_PX4, home_amsl_m=None)
    with pytest.raises(VehicleNotReady):
        v.reposition(47.3978, 8.5457, 15.0)
    assert not sent


def test_ardupilot_command_stays_relative_to_home() -> None:
    v, sent = _vehicle(mav.MAV_AUTOPILOT_ARDUPILOTMEGA, home_amsl_m=488.0)
    v.reposition(47.3978, 8.5457, 15.0, method="command")
    [(_, params, kw)] = sent
    assert kw["frame"] == mav.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT and params[6] == 15.0
