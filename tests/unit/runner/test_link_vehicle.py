"""The runner's adapter over uavnav.link (LinkVehicle) speaks each autopilot's dialect of the commands it
sends: a stand-in link Vehicle records what would go on the wire."""

from __future__ import annotations

from types import SimpleNamespace
from typing import Any

import pytest
from pymavlink.dialects.v20 import common as mav

from uavnav.errors import CommandRejected
from uavnav.link.vehicle import Home
from uavnav.runner.link_vehicle import LinkVehicle


class _Conn:
    closed = False
    url = "fake:"

    def subscribe(self, fn: Any, types: Any) -> Any:
        return SimpleNamespace(close=lambda: None)


class _LinkStandIn:
    """What LinkVehicle uses of uavnav.link.vehicle.Vehicle, recording commands and repositions."""

    def __init__(self, flavour: str, home_amsl_m: float | None) -> None:
        self.flavour = flavour
        self.identity = SimpleNamespace(system_id=1)
        self.conn = _Conn()
        self.telemetry = SimpleNamespace(home=None if home_amsl_m is None else Home(47.4, 8.5, home_amsl_m),
                                         armed=True)
        self.mode = "AUTO.LOITER" if flavour == "px4" else "GUIDED"
        self.commands: list[tuple[int, tuple[float, ...], dict[str, Any]]] = []
        self.repositions: list[tuple[float, float, float]] = []
        self.reposition_kw: list[dict[str, Any]] = []

    def command_result(self, command: int, *params: float, **kw: Any) -> int:
        self.commands.append((command, params, kw))
        return mav.MAV_RESULT_ACCEPTED

    def command(self, command: int, *params: float, **kw: Any) -> None:
        self.commands.append((command, params, kw))

    def reposition(self, lat_deg: float, lon_deg: float, alt_m: float, **kw: Any) -> None:
        self.repositions.append((lat_deg, lon_deg, alt_m))
        self.reposition_kw.append(kw)


def test_px4_goto_is_a_reposition_command_at_the_cruise_speed() -> None:
    # PX4 flies a GUIDED-like goto with DO_REPOSITION (Vehicle.reposition sends PX4 its AMSL altitude:
    # tests/unit/link/test_vehicle_reposition.py)
    link = _LinkStandIn("px4", home_amsl_m=488.0)
    v = LinkVehicle(link, speed_m_s=8.0)   # type: ignore[arg-type]
    v.goto(47.3978, 8.5457, 15.0)
    assert link.repositions == [(47.3978, 8.5457, 15.0)]
    assert link.reposition_kw == [{"speed_m_s": 8.0, "method": "command"}]


def test_ardupilot_reposition_stays_relative_to_home() -> None:
    link = _LinkStandIn("ardupilot", home_amsl_m=488.0)
    v = LinkVehicle(link, speed_m_s=8.0)   # type: ignore[arg-type]
    v.goto(47.3978, 8.5457, 15.0)
    assert link.repositions == [(47.3978, 8.5457, 15.0)]


def test_streams_the_runner_does_not_read_are_switched_off_on_connect() -> None:
    # the real PX4 at speed-up 10 sent ~1,600 messages per wall second (ATTITUDE, LOCAL_POSITION_NED,
    # ... at ~25 Hz of its clock each); the receive thread fell behind and two in three position
    # reports were dropped with the MISSION_ACKs among them
    link = _LinkStandIn("px4", home_amsl_m=488.0)
    LinkVehicle(link)   # type: ignore[arg-type]
    intervals = {int(p[0]): p[1] for c, p, _ in link.commands if c == mav.MAV_CMD_SET_MESSAGE_INTERVAL}
    for msg_id in (mav.MAVLINK_MSG_ID_ATTITUDE, mav.MAVLINK_MSG_ID_ATTITUDE_QUATERNION,
                   mav.MAVLINK_MSG_ID_ATTITUDE_TARGET, mav.MAVLINK_MSG_ID_LOCAL_POSITION_NED,
                   mav.MAVLINK_MSG_ID_POSITION_TARGET_LOCAL_NED, mav.MAVLINK_MSG_ID_SERVO_OUTPUT_RAW):
        assert intervals.get(msg_id) == -1, msg_id
    # position reports at 10 Hz of the vehicle's clock: a report every 0.8 m at 8 m/s
    assert intervals[mav.MAVLINK_MSG_ID_GLOBAL_POSITION_INT] == pytest.approx(1e5)


def test_takeoff_is_asked_again_while_the_autopilot_is_not_ready_to_arm() -> None:
    # the real ArduCopter reports a fix and a home before its EKF has a position estimate
    link = _LinkStandIn("ardupilot", home_amsl_m=488.0)
    refusals = [CommandRejected(mav.MAV_CMD_COMPONENT_ARM_DISARM, mav.MAV_RESULT_FAILED,
                                "vehicle refused arming: PreArm: Need Position Estimate")] * 2
    taken: list[float] = []

    def takeoff(alt_m: float, *, wait: bool) -> None:
        if refusals:
            raise refusals.pop()
        taken.append(alt_m)

    link.wait_ready = lambda timeout_s: None          # type: ignore[attr-defined]
    link.takeoff = takeoff                            # type: ignore[attr-defined]
    v = LinkVehicle(link, ready_timeout_s=5.0)   # type: ignore[arg-type]
    v.takeoff_retry_s = 0.01
    v.arm_and_takeoff(15.0)
    assert taken == [15.0] and not refusals


def test_takeoff_refusals_end_at_the_ready_timeout() -> None:
    link = _LinkStandIn("ardupilot", home_amsl_m=488.0)

    def takeoff(alt_m: float, *, wait: bool) -> None:
        raise CommandRejected(mav.MAV_CMD_COMPONENT_ARM_DISARM, mav.MAV_RESULT_FAILED, "PreArm: Gyros")

    link.wait_ready = lambda timeout_s: None          # type: ignore[attr-defined]
    link.takeoff = takeoff                            # type: ignore[attr-defined]
    v = LinkVehicle(link, ready_timeout_s=0.2)   # type: ignore[arg-type]
    v.takeoff_retry_s = 0.05
    with pytest.raises(CommandRejected, match="Gyros"):
        v.arm_and_takeoff(15.0)
