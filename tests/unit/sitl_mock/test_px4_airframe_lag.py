"""The PX4 flavour reports an airframe that trails PX4's trajectory setpoint when it brakes, as the real
PX4 SIH does: braked from 4-5 m/s to a point a few metres ahead it passes the setpoint's stop by about a
metre, then comes back; it never flies faster than the cruise speed. ArduPilot's reports are the
setpoint itself."""

from __future__ import annotations

import math

import pytest

from sitl_mock.flavors import PX4_AUTO, PX4_AUTO_LOITER, get_flavor, px4_mode
from sitl_mock.params import ParamTable
from sitl_mock.vehicle import Home, Vehicle

DT = 0.05


def _cruising(flavor: str, speed_m_s: float) -> tuple[Vehicle, list[float]]:
    f = get_flavor(flavor)
    v = Vehicle(f, ParamTable(f.name, 1), Home(47.0, 8.0, 488.0), gps_fix_delay_s=0.0)
    v.step(DT)
    v.arm()
    if f.is_px4:
        v.set_mode(px4_mode(PX4_AUTO, PX4_AUTO_LOITER))
    else:
        v.set_mode(4)  # GUIDED
    v.takeoff(10.0)
    for _ in range(400):
        v.step(DT)
    v.goto((300.0, 0.0, 10.0))
    v.target_speed_m_s = speed_m_s
    speeds = []
    for _ in range(int(30 / DT)):
        v.step(DT)
        speeds.append(v.reported_speed_h_m_s)
        if v.e > 40.0:
            break
    return v, speeds


def _brake(v: Vehicle, ahead_m: float, speed_m_s: float) -> tuple[float, float, float]:
    """-> (farthest setpoint, farthest airframe, airframe after 15 s), east of where the command came."""
    e0 = v.pos_e
    v.goto((e0 + ahead_m, 0.0, 10.0))
    v.target_speed_m_s = speed_m_s
    sp_max = air_max = -math.inf
    for _ in range(int(15 / DT)):
        v.step(DT)
        sp_max, air_max = max(sp_max, v.e - e0), max(air_max, v.pos_e - e0)
    return sp_max, air_max, v.pos_e - e0


@pytest.mark.parametrize("speed_m_s, ahead_m", [(5.0, 2.0), (4.0, 6.0)])
def test_px4_airframe_passes_the_setpoints_stop_and_comes_back(speed_m_s: float, ahead_m: float) -> None:
    v, speeds = _cruising("px4", speed_m_s)
    assert max(speeds) <= speed_m_s + 1e-6
    sp_max, air_max, rest = _brake(v, ahead_m, speed_m_s)
    # the real PX4 SIH: 1.0-1.5 m past its setpoint from 4-5 m/s
    assert 0.6 <= air_max - sp_max <= 1.8, (sp_max, air_max)
    assert abs(rest - ahead_m) < 0.5


def test_ardupilot_reports_its_setpoint() -> None:
    v, speeds = _cruising("ardupilot", 5.0)
    assert max(speeds) <= 5.0 + 1e-6
    sp_max, air_max, _ = _brake(v, 2.0, 5.0)
    assert air_max == sp_max and (v.off_e, v.off_n) == (0.0, 0.0)
