"""Waypoint legs and GUIDED targets are flown along the segment, as AC_WPNav and PX4's auto mode do:
a steep climb does not bend the track (horizontal and vertical limits are combined along the line),
and after a corner the vehicle converges onto the next leg from the waypoint, not from where it was."""

from __future__ import annotations

import itertools

import numpy as np
import pytest
from pymavlink.dialects.v20 import ardupilotmega as mavlink

from sitl_mock.flavors import Behaviour, get_flavor
from sitl_mock.mission_server import WireItem
from sitl_mock.params import ParamTable
from sitl_mock.vehicle import Home, Vehicle

from .gcs import LAT0, LON0, offset

C = mavlink
REL = C.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT
DT = 0.02
# north, east, up (m): a leg east at 10 m, a steep climb north (30 m up over 60 m), a descent west
CORNERS = [(0.0, 0.0, 10.0), (0.0, 60.0, 10.0), (60.0, 60.0, 40.0), (60.0, 0.0, 10.0)]


def _vehicle(flavor: str) -> Vehicle:
    f = get_flavor(flavor)
    v = Vehicle(f, ParamTable(f.name, 1), Home(LAT0, LON0, 488.0), gps_fix_delay_s=0.0)
    v.step(DT)
    return v


def _item(seq: int, command: int, n: float = 0.0, e: float = 0.0, up: float = 0.0) -> WireItem:
    lat, lon = offset(n, e)
    return WireItem(seq, REL, command, x=round(lat * 1e7), y=round(lon * 1e7), z=up)


def _neu(enu: tuple[float, float, float]) -> tuple[float, float, float]:
    return enu[1], enu[0], enu[2]


def _segment_distance(p: np.ndarray, a: np.ndarray, b: np.ndarray) -> float:
    ab = b - a
    u = float(np.clip((p - a) @ ab / (ab @ ab), 0.0, 1.0))
    return float(np.linalg.norm(a + u * ab - p))


def _fly(v: Vehicle, until, max_s: float) -> np.ndarray:
    track = []
    for _ in range(int(max_s / DT)):
        v.step(DT)
        track.append((v.n, v.e, v.u))
        if until():
            break
    return np.array(track)


@pytest.mark.parametrize("flavor", ["ardupilot", "px4"])
def test_mission_legs_stay_on_their_segments(flavor):
    v = _vehicle(flavor)
    base = 1 if flavor == "ardupilot" else 0
    items = [_item(0, C.MAV_CMD_NAV_WAYPOINT)] if base else []   # ArduPilot: seq 0 is home
    items.append(_item(base, C.MAV_CMD_NAV_TAKEOFF, up=CORNERS[0][2]))
    items += [_item(base + 1 + i, C.MAV_CMD_NAV_WAYPOINT, *c) for i, c in enumerate(CORNERS[1:])]
    items.append(_item(len(items), C.MAV_CMD_NAV_LOITER_UNLIM, *CORNERS[-1]))   # as uavnav ends them
    v.load_mission(items)
    v.arm()
    v.set_mode(v.flavor.mode_for(Behaviour.AUTO))
    # the legs' true end points: the vehicle's own conversion of the items' WGS84 positions
    corners = np.array([CORNERS[0]] + [_neu(v.target_from_global(REL, *it.lat_lon_deg(), it.z))
                                       for it in items[base + 1:-1]])
    track = _fly(v, lambda: v.item_phase == "loiter_forever" and
                 np.linalg.norm(np.array([v.n, v.e, v.u]) - corners[-1]) < 0.05, 200.0)
    assert v.item_phase == "loiter_forever" and np.linalg.norm(track[-1] - corners[-1]) < 0.05
    radius = v.params["NAV_ACC_RAD"] if v.flavor.is_px4 else v.params["WPNAV_RADIUS"] / 100.0
    # on each leg, away from the corners (where the vehicle turns inside the acceptance radius), the
    # track is on the segment; the old point-to-target model bent the climb by ~10 m
    worst_leg, worst_corner = 0.0, 0.0
    for p in track[track[:, 2] > CORNERS[0][2] - 0.5]:
        d_leg = min(_segment_distance(p, a, b) for a, b in itertools.pairwise(corners))
        near_corner = np.linalg.norm(corners[1:-1] - p, axis=1).min() < 3 * radius + 3.0
        if near_corner:
            worst_corner = max(worst_corner, d_leg)
        else:
            worst_leg = max(worst_leg, d_leg)
    assert worst_leg < 0.5
    assert worst_corner < radius + 0.5


def test_guided_target_is_flown_along_the_line_from_where_the_command_arrived():
    v = _vehicle("ardupilot")
    v.arm()
    v.set_mode(v.flavor.mode_for(Behaviour.GUIDED))
    v.takeoff(10.0)
    _fly(v, lambda: v.u > 9.99, 60.0)
    start = np.array([v.n, v.e, v.u])
    goal = np.array([20.0, 40.0, 25.0])      # climbs 15 m over 45 m: steeper than 2.5 / 10 m/s
    v.goto((goal[1], goal[0], goal[2]))     # (east, north, up)
    track = _fly(v, lambda: np.linalg.norm(np.array([v.n, v.e, v.u]) - goal) < 0.02, 60.0)
    assert np.linalg.norm(track[-1] - goal) < 0.05
    assert max(_segment_distance(p, start, goal) for p in track) < 0.5   # point-to-target: 3.6 m
