"""Commands (COMMAND_LONG and COMMAND_INT, each with a COMMAND_ACK), modes with each firmware's numbers,
arming rules, guided flight, parameters and message intervals."""

from __future__ import annotations

import itertools
import math
import statistics
import struct

import pytest
from pymavlink.dialects.v20 import ardupilotmega as mavlink

from .gcs import Gcs, home_placeholder, offset, takeoff, wp

C = mavlink
PX4_LOITER = (4 << 16) | (3 << 24)
PX4_TAKEOFF = (4 << 16) | (2 << 24)
PX4_MISSION = (4 << 16) | (4 << 24)
PX4_OFFBOARD = 6 << 16
ARMED = C.MAV_MODE_FLAG_SAFETY_ARMED


def _ready(sitl_mock, flavor: str, speedup: float = 50, **kw):
    mock = sitl_mock(flavor=flavor, speedup=speedup, gps_delay_s=0.5, **kw)
    gcs = Gcs(mock.gcs_url)
    assert gcs.wait_heartbeat() is not None
    assert gcs.wait_gps_home() is not None
    return gcs


def _airborne(gcs: Gcs, flavor: str, alt: float = 15.0) -> None:
    if flavor == "ardupilot":
        assert gcs.command(C.MAV_CMD_DO_SET_MODE, 1, 4).result == C.MAV_RESULT_ACCEPTED  # GUIDED
        assert gcs.command(C.MAV_CMD_COMPONENT_ARM_DISARM, 1).result == C.MAV_RESULT_ACCEPTED
        assert gcs.command(C.MAV_CMD_NAV_TAKEOFF, 0, 0, 0, 0, 0, 0, alt).result == C.MAV_RESULT_ACCEPTED
    else:
        assert gcs.command(C.MAV_CMD_COMPONENT_ARM_DISARM, 1).result == C.MAV_RESULT_ACCEPTED
        amsl = 488.0 + alt
        assert gcs.command(C.MAV_CMD_NAV_TAKEOFF, 0, 0, 0, math.nan, math.nan, math.nan, amsl).result == (
            C.MAV_RESULT_ACCEPTED
        )
    pos = gcs.recv("GLOBAL_POSITION_INT", timeout=10, cond=lambda m: m.relative_alt > (alt - 0.6) * 1000)
    assert pos is not None


def _heartbeat(gcs: Gcs, cond) -> object:
    return gcs.recv("HEARTBEAT", timeout=5, cond=cond)


@pytest.mark.parametrize(
    ("flavor", "refusal", "home_request"),
    [
        ("ardupilot", C.MAV_RESULT_FAILED, C.MAV_RESULT_ACCEPTED),  # accepted, and nothing sent
        ("px4", C.MAV_RESULT_TEMPORARILY_REJECTED, C.MAV_RESULT_FAILED),
    ],
)
def test_arming_refused_until_gps_fix_and_home(sitl_mock, flavor, refusal, home_request):
    mock = sitl_mock(flavor=flavor, speedup=4, gps_delay_s=4.0)
    with Gcs(mock.gcs_url) as gcs:
        assert gcs.wait_heartbeat() is not None
        ack = gcs.command(C.MAV_CMD_COMPONENT_ARM_DISARM, 1)
        assert ack.result == refusal
        assert gcs.command(C.MAV_CMD_REQUEST_MESSAGE, C.MAVLINK_MSG_ID_HOME_POSITION).result == home_request
        assert gcs.recv("HOME_POSITION", timeout=0.2) is None
        assert gcs.command(C.MAV_CMD_GET_HOME_POSITION).result == C.MAV_RESULT_FAILED
        assert gcs.wait_gps_home(timeout=10) is not None
        assert gcs.recv("GPS_RAW_INT", cond=lambda m: m.fix_type >= 3) is not None
        assert gcs.command(C.MAV_CMD_COMPONENT_ARM_DISARM, 1).result == C.MAV_RESULT_ACCEPTED
        assert _heartbeat(gcs, lambda m: m.base_mode & ARMED) is not None
        assert gcs.command(C.MAV_CMD_COMPONENT_ARM_DISARM, 0).result == C.MAV_RESULT_ACCEPTED
        assert _heartbeat(gcs, lambda m: not m.base_mode & ARMED) is not None


@pytest.mark.parametrize("flavor", ["ardupilot", "px4"])
def test_modes_by_command_and_by_set_mode(sitl_mock, flavor):
    gcs = _ready(sitl_mock, flavor)
    if flavor == "ardupilot":
        for number in (4, 5, 6, 9, 0):  # GUIDED LOITER RTL LAND STABILIZE
            assert gcs.command(C.MAV_CMD_DO_SET_MODE, 1, number).result == C.MAV_RESULT_ACCEPTED
            assert _heartbeat(gcs, lambda m, n=number: m.custom_mode == n) is not None
        assert gcs.command(C.MAV_CMD_DO_SET_MODE, 1, 99).result == C.MAV_RESULT_FAILED
        gcs.mav.set_mode_send(1, 1, 5)
        ack = gcs.recv("COMMAND_ACK", cond=lambda m: m.command == C.MAVLINK_MSG_ID_SET_MODE)
        assert ack.result == C.MAV_RESULT_ACCEPTED
        assert _heartbeat(gcs, lambda m: m.custom_mode == 5) is not None
    else:
        for main, sub, custom in ((4, 3, PX4_LOITER), (4, 6, (4 << 16) | (6 << 24)), (3, 0, 3 << 16)):
            assert gcs.command(C.MAV_CMD_DO_SET_MODE, 1, main, sub).result == C.MAV_RESULT_ACCEPTED
            assert _heartbeat(gcs, lambda m, c=custom: m.custom_mode == c) is not None
        # OFFBOARD needs a stream of setpoints first; a mission mode needs a mission once armed
        assert gcs.command(C.MAV_CMD_DO_SET_MODE, 1, 6).result == C.MAV_RESULT_TEMPORARILY_REJECTED
        assert gcs.command(C.MAV_CMD_DO_SET_MODE, 1, 4, 4).result == C.MAV_RESULT_ACCEPTED  # disarmed
        assert gcs.command(C.MAV_CMD_DO_SET_MODE, 1, 4, 3).result == C.MAV_RESULT_ACCEPTED
        assert gcs.command(C.MAV_CMD_COMPONENT_ARM_DISARM, 1).result == C.MAV_RESULT_ACCEPTED
        assert gcs.command(C.MAV_CMD_DO_SET_MODE, 1, 4, 4).result == C.MAV_RESULT_TEMPORARILY_REJECTED
        assert gcs.command(C.MAV_CMD_COMPONENT_ARM_DISARM, 0).result == C.MAV_RESULT_ACCEPTED
        gcs.mav.set_mode_send(1, 1, PX4_LOITER)
        assert gcs.recv("COMMAND_ACK", cond=lambda m: m.command == C.MAVLINK_MSG_ID_SET_MODE) is not None
    # modes only change with custom-mode base flags
    assert gcs.command(C.MAV_CMD_DO_SET_MODE, 0, 4).result == C.MAV_RESULT_UNSUPPORTED
    gcs.close()


@pytest.mark.parametrize("flavor", ["ardupilot", "px4"])
def test_takeoff_reposition_and_rtl(sitl_mock, flavor):
    gcs = _ready(sitl_mock, flavor, speedup=80)
    if flavor == "ardupilot":  # ArduCopter refuses a takeoff when disarmed
        assert gcs.command(C.MAV_CMD_DO_SET_MODE, 1, 4).result == C.MAV_RESULT_ACCEPTED
        assert gcs.command(C.MAV_CMD_NAV_TAKEOFF, 0, 0, 0, 0, 0, 0, 10).result == C.MAV_RESULT_FAILED
    _airborne(gcs, flavor, alt=15)
    state = gcs.recv("EXTENDED_SYS_STATE", cond=lambda m: m.landed_state == C.MAV_LANDED_STATE_IN_AIR)
    assert state is not None
    if flavor == "px4":
        assert _heartbeat(gcs, lambda m: m.custom_mode == PX4_LOITER) is not None  # after AUTO_TAKEOFF
    lat, lon = offset(80, -40)
    ack = gcs.command(
        C.MAV_CMD_DO_REPOSITION,
        -1,
        C.MAV_DO_REPOSITION_FLAGS_CHANGE_MODE,
        0,
        math.nan,
        lat,
        lon,
        25,
        use_int=True,
        frame=C.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT,
    )
    assert ack.result == C.MAV_RESULT_ACCEPTED
    there = gcs.recv(
        "GLOBAL_POSITION_INT",
        timeout=10,
        cond=lambda m: (
            abs(m.lat - round(lat * 1e7)) < 20
            and abs(m.lon - round(lon * 1e7)) < 30
            and abs(m.relative_alt - 25000) < 500
        ),
    )
    assert there is not None
    assert gcs.command(C.MAV_CMD_COMPONENT_ARM_DISARM, 0).result != C.MAV_RESULT_ACCEPTED  # not in the air
    assert gcs.command(C.MAV_CMD_NAV_RETURN_TO_LAUNCH).result == C.MAV_RESULT_ACCEPTED
    landed = _heartbeat(gcs, lambda m: not m.base_mode & ARMED)
    assert landed is not None
    pos = gcs.recv("GLOBAL_POSITION_INT")
    assert abs(pos.lat - round(47.397742 * 1e7)) < 20 and pos.relative_alt < 200
    gcs.close()


@pytest.mark.parametrize("flavor", ["ardupilot", "px4"])
def test_land_command_descends_and_disarms(sitl_mock, flavor):
    gcs = _ready(sitl_mock, flavor, speedup=80)
    _airborne(gcs, flavor, alt=8)
    assert gcs.command(C.MAV_CMD_NAV_LAND, use_int=True).result == C.MAV_RESULT_ACCEPTED
    assert gcs.recv("EXTENDED_SYS_STATE", cond=lambda m: m.landed_state == C.MAV_LANDED_STATE_LANDING)
    assert _heartbeat(gcs, lambda m: not m.base_mode & ARMED) is not None
    gcs.close()


@pytest.mark.parametrize(("flavor", "guided"), [("ardupilot", None), ("px4", PX4_OFFBOARD)])
def test_set_position_target_global_int_in_guided(sitl_mock, flavor, guided):
    gcs = _ready(sitl_mock, flavor, speedup=80)
    _airborne(gcs, flavor, alt=10)
    lat, lon = offset(-60, 30)

    def setpoint():
        gcs.mav.set_position_target_global_int_send(
            0,
            1,
            1,
            C.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT,
            3576,
            round(lat * 1e7),
            round(lon * 1e7),
            18,
            0,
            0,
            0,
            0,
            0,
            0,
            0,
            0,
        )

    setpoint()
    if guided is not None:  # PX4 enters OFFBOARD only while setpoints stream
        assert gcs.command(C.MAV_CMD_DO_SET_MODE, 1, 6).result == C.MAV_RESULT_ACCEPTED
        setpoint()
    there = None
    for _ in range(20):
        setpoint()
        there = gcs.recv(
            "GLOBAL_POSITION_INT",
            timeout=0.5,
            cond=lambda m: abs(m.lat - round(lat * 1e7)) < 20 and abs(m.relative_alt - 18000) < 500,
        )
        if there is not None:
            break
    assert there is not None
    gcs.close()


@pytest.mark.parametrize("flavor", ["ardupilot", "px4"])
def test_mission_start_and_set_current(sitl_mock, flavor):
    ap = flavor == "ardupilot"
    gcs = _ready(sitl_mock, flavor)
    # no mission yet: PX4 refuses; ArduCopter (disarmed) switches to AUTO all the same
    no_mission = gcs.command(C.MAV_CMD_MISSION_START).result
    assert no_mission == (C.MAV_RESULT_ACCEPTED if ap else C.MAV_RESULT_DENIED)
    if ap:
        assert _heartbeat(gcs, lambda m: m.custom_mode == 3) is not None
        assert gcs.command(C.MAV_CMD_DO_SET_MODE, 1, 4).result == C.MAV_RESULT_ACCEPTED  # GUIDED again
    items = (
        ([home_placeholder()] if ap else [])
        + [takeoff(10)]
        + [wp(*offset(20 * i, 0), 10) for i in range(1, 4)]
    )
    assert gcs.upload(items)[0].type == C.MAV_MISSION_ACCEPTED
    ack = gcs.command(C.MAV_CMD_DO_SET_MISSION_CURRENT, 3)
    assert ack.result == C.MAV_RESULT_ACCEPTED
    cur = gcs.recv("MISSION_CURRENT", cond=lambda m: m.seq == 3)
    assert cur is not None and cur.total == 4 and cur.mission_state == 2  # not started
    assert gcs.command(C.MAV_CMD_DO_SET_MISSION_CURRENT, 40).result == C.MAV_RESULT_FAILED
    gcs.mav.mission_set_current_send(1, 1, 1 if ap else 0)  # the legacy message
    assert gcs.recv("MISSION_CURRENT", cond=lambda m: m.seq == (1 if ap else 0)) is not None
    assert gcs.command(C.MAV_CMD_MISSION_START).result == C.MAV_RESULT_ACCEPTED
    if ap:  # ArduPilot: AUTO, still disarmed (and AUTO is not armable)
        hb = _heartbeat(gcs, lambda m: m.custom_mode == 3)
        assert hb is not None and not hb.base_mode & ARMED
        assert gcs.command(C.MAV_CMD_COMPONENT_ARM_DISARM, 1).result == C.MAV_RESULT_FAILED
    else:  # PX4: arms and flies the mission
        hb = _heartbeat(gcs, lambda m: m.custom_mode == PX4_MISSION and m.base_mode & ARMED)
        assert hb is not None
        assert gcs.recv("MISSION_CURRENT", cond=lambda m: m.mission_state == 3) is not None  # active
    gcs.close()


@pytest.mark.parametrize("flavor", ["ardupilot", "px4"])
def test_message_interval_is_in_simulated_time(sitl_mock, flavor):
    gcs = _ready(sitl_mock, flavor, speedup=20)
    ack = gcs.command(C.MAV_CMD_SET_MESSAGE_INTERVAL, C.MAVLINK_MSG_ID_GLOBAL_POSITION_INT, 2_000_000)
    assert ack.result == C.MAV_RESULT_ACCEPTED
    gcs.drain(0.3)
    stamps = []
    while len(stamps) < 6:
        m = gcs.recv("GLOBAL_POSITION_INT", timeout=3)
        assert m is not None
        stamps.append(m.time_boot_ms)
    gaps = [b - a for a, b in itertools.pairwise(stamps)]
    # never faster than asked; on time unless the CPU starved the loop (then a message comes late)
    assert min(gaps) >= 1900 and 1900 <= statistics.median(gaps) <= 2300, gaps
    assert gcs.command(C.MAV_CMD_SET_MESSAGE_INTERVAL, C.MAVLINK_MSG_ID_GLOBAL_POSITION_INT, -1).result == 0
    gcs.drain(0.3)
    assert gcs.recv("GLOBAL_POSITION_INT", timeout=0.6) is None  # disabled
    unknown = C.MAV_RESULT_DENIED if flavor == "ardupilot" else C.MAV_RESULT_FAILED
    assert gcs.command(C.MAV_CMD_SET_MESSAGE_INTERVAL, 12345, 1000).result == unknown
    gcs.close()


@pytest.mark.parametrize("flavor", ["ardupilot", "px4"])
def test_parameters(sitl_mock, flavor):
    gcs = _ready(sitl_mock, flavor)
    gcs.mav.param_request_list_send(1, 1)
    first = gcs.recv("PARAM_VALUE")
    names = {first.param_id}
    while len(names) < first.param_count:
        m = gcs.recv("PARAM_VALUE", timeout=2)
        assert m is not None
        names.add(m.param_id)
    speed = "WPNAV_SPEED" if flavor == "ardupilot" else "MPC_XY_CRUISE"
    assert speed in names
    gcs.mav.param_set_send(1, 1, speed.encode(), 7.0 if flavor == "px4" else 700.0, C.MAV_PARAM_TYPE_REAL32)
    echo = gcs.recv("PARAM_VALUE", cond=lambda m: m.param_id == speed)
    assert echo.param_value == pytest.approx(7.0 if flavor == "px4" else 700.0)
    gcs.mav.param_request_read_send(1, 1, speed.encode(), -1)
    assert gcs.recv("PARAM_VALUE", cond=lambda m: m.param_id == speed).param_value == echo.param_value
    gcs.mav.param_request_read_send(1, 1, b"", 0)
    assert gcs.recv("PARAM_VALUE", cond=lambda m: m.param_index == 0) is not None
    if flavor == "px4":  # INT32 parameters travel bytewise
        gcs.mav.param_request_read_send(1, 1, b"MAV_SYS_ID", -1)
        m = gcs.recv("PARAM_VALUE", cond=lambda m: m.param_id == "MAV_SYS_ID")
        assert m.param_type == C.MAV_PARAM_TYPE_INT32
        assert struct.unpack("<i", struct.pack("<f", m.param_value))[0] == 1
    gcs.close()


@pytest.mark.parametrize(("flavor", "items"), [("ardupilot", 650), ("px4", 10000)])
def test_mission_capacity_is_the_firmwares(flavor, items):
    from sitl_mock.mission_server import TYPE_MISSION
    from sitl_mock.server import MockConfig, MockServer

    server = MockServer(MockConfig(flavor=flavor))  # not opened: no sockets
    assert server.missions.capacity[TYPE_MISSION] == items
    assert MockServer(MockConfig(flavor=flavor, capacity=30)).missions.capacity[TYPE_MISSION] == 30
