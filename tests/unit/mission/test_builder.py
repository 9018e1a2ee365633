"""The path -> mission builder: item sequence, altitude mapping, flavours, fences, rally, bad input."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays
from pymavlink.dialects.v20 import common as mavlink

from uavnav.errors import MissionError
from uavnav.geo import GeoOrigin
from uavnav.mission import (
    FenceCircle,
    FencePolygon,
    Flavour,
    MissionBuilder,
    MissionEnd,
    RallyPoint,
    mission_from_path,
)
from uavnav.mission.items import MISSION_TYPE_FENCE, MISSION_TYPE_RALLY, MissionItem
from uavnav.mission.mission import HomePosition, Mission

from .conftest import ORIGIN

C = mavlink
_LIFT = np.array([0.0, 0.0, 2001.0])  # keeps every point above home so the takeoff climbs


def test_px4_mission_is_takeoff_speed_waypoints_rtl(path_enu_m, origin):
    m = mission_from_path(path_enu_m, origin, flavour="px4")
    assert [it.command for it in m.items] == [C.MAV_CMD_NAV_TAKEOFF, C.MAV_CMD_DO_CHANGE_SPEED,
                                               C.MAV_CMD_NAV_WAYPOINT, C.MAV_CMD_NAV_WAYPOINT,
                                               C.MAV_CMD_NAV_WAYPOINT, C.MAV_CMD_NAV_RETURN_TO_LAUNCH]
    assert [it.seq for it in m.items] == list(range(6))
    assert m.items[0].frame == C.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT
    assert m.items[1].frame == C.MAV_FRAME_MISSION and m.items[1].param2 == 5.0
    assert m.items[-1].frame == C.MAV_FRAME_MISSION
    assert m.flavour is Flavour.PX4 and m.nav_items == m.items
    assert m.home == HomePosition(origin.lat_deg, origin.lon_deg, origin.alt_m)


def test_ardupilot_reserves_seq0_for_home_amsl(path_enu_m, origin):
    m = mission_from_path(path_enu_m, origin, flavour=Flavour.ARDUPILOT)
    home = m.items[0]
    assert (home.seq, home.command, home.frame) == (0, C.MAV_CMD_NAV_WAYPOINT, C.MAV_FRAME_GLOBAL)
    assert (home.x, home.y, home.z) == (473977420, 85455940, 488.0)
    px4 = mission_from_path(path_enu_m, origin, flavour=Flavour.PX4)
    assert [it.command for it in m.nav_items] == [it.command for it in px4.items]
    assert [it.seq for it in m.nav_items] == [it.seq + 1 for it in px4.items]


def test_waypoint_params_are_hold_acceptance_pass_yaw(path_enu_m, origin):
    m = mission_from_path(path_enu_m, origin, hold_time_s=3.5, acceptance_radius_m=1.5, yaw_deg=90.0)
    wp = [it for it in m.items if it.command == C.MAV_CMD_NAV_WAYPOINT]
    assert len(wp) == len(path_enu_m) - 1
    assert all(it.params() == (3.5, 1.5, 0.0, 90.0) for it in wp)
    takeoff = m.items[0]
    assert math.isnan(takeoff.param4) and takeoff.param1 == 0.0


def test_enu_up_is_altitude_above_home_up_to_curvature(path_enu_m, origin):
    m = mission_from_path(path_enu_m, origin, speed_m_s=None, end="land")
    positioned = [it for it in m.items if it.command in (C.MAV_CMD_NAV_TAKEOFF, C.MAV_CMD_NAV_WAYPOINT)]
    for it, p in zip(positioned, path_enu_m, strict=True):
        d2 = p[0] ** 2 + p[1] ** 2
        assert abs(it.z - p[2]) <= d2 / (2 * 6.356e6) + 1e-6  # curvature drop d^2/2R
    # and back through pymap3d: the horizontal error is the degE7 quantisation (< 1.2 cm)
    lla = np.array([[it.lat_deg, it.lon_deg, it.z + origin.alt_m] for it in positioned])
    assert np.abs(origin.to_enu(lla) - path_enu_m).max() < 0.012


def test_relative_altitude_is_measured_from_an_explicit_home(path_enu_m, origin):
    home = GeoOrigin(origin.lat_deg, origin.lon_deg, origin.alt_m - 7.0)
    m = mission_from_path(path_enu_m, origin, home=home)
    assert abs(m.items[0].z - (path_enu_m[0, 2] + 7.0)) < 1e-6
    assert m.home.alt_m == origin.alt_m - 7.0


def test_global_frame_altitude_is_amsl(path_enu_m, origin):
    m = mission_from_path(path_enu_m, origin, frame=C.MAV_FRAME_GLOBAL_INT)
    assert abs(m.items[0].z - (origin.alt_m + path_enu_m[0, 2])) < 1e-6
    assert m.items[0].frame == C.MAV_FRAME_GLOBAL_INT


@pytest.mark.parametrize(("end", "loiter_time_s", "command", "param1"), [
    (MissionEnd.RTL, None, C.MAV_CMD_NAV_RETURN_TO_LAUNCH, 0.0),
    ("land", None, C.MAV_CMD_NAV_LAND, 0.0),
    ("loiter", None, C.MAV_CMD_NAV_LOITER_UNLIM, 0.0),
    ("loiter", 30.0, C.MAV_CMD_NAV_LOITER_TIME, 30.0),
])
def test_configurable_end(path_enu_m, origin, end, loiter_time_s, command, param1):
    m = mission_from_path(path_enu_m, origin, end=end, loiter_time_s=loiter_time_s)
    last, prev = m.items[-1], m.items[-2]
    assert last.command == command and last.param1 == param1
    if command != C.MAV_CMD_NAV_RETURN_TO_LAUNCH:
        assert (last.x, last.y) == (prev.x, prev.y)  # at the last waypoint
    if command == C.MAV_CMD_NAV_LAND:
        assert last.z == 0.0
    elif command != C.MAV_CMD_NAV_RETURN_TO_LAUNCH:
        assert last.z == prev.z


def test_takeoff_altitude_override_and_single_point_path(origin):
    m = mission_from_path(np.array([[0.0, 0.0, 5.0]]), origin, takeoff_alt_m=25.0, speed_m_s=None)
    assert [it.command for it in m.items] == [C.MAV_CMD_NAV_TAKEOFF, C.MAV_CMD_NAV_RETURN_TO_LAUNCH]
    assert m.items[0].z == 25.0


@pytest.mark.parametrize("bad", [np.zeros((3, 2)), np.zeros((0, 3)), np.array([[0, 0, np.nan]]),
                                 np.zeros(3)])
def test_bad_path_is_a_mission_error(origin, bad):
    with pytest.raises(MissionError, match="path"):
        mission_from_path(bad, origin)


def test_takeoff_must_climb_and_speed_must_be_positive(origin):
    with pytest.raises(MissionError, match="takeoff altitude"):
        mission_from_path(np.array([[0.0, 0.0, 0.0], [5, 5, 5]]), origin)
    with pytest.raises(MissionError, match="speed"):
        mission_from_path(np.array([[0.0, 0.0, 5.0]]), origin, speed_m_s=0.0)
    with pytest.raises(MissionError, match="frame"):
        MissionBuilder(HomePosition(0, 0), frame=C.MAV_FRAME_LOCAL_NED)


def test_fence_and_rally_items_use_their_commands_and_mission_types(path_enu_m, origin):
    poly = FencePolygon(((47.39, 8.54), (47.40, 8.54), (47.40, 8.55), (47.39, 8.55)), inclusion=True)
    excl = FencePolygon(((47.395, 8.545), (47.396, 8.545), (47.396, 8.546)), inclusion=False)
    circle = FenceCircle(47.3977, 8.5456, 300.0, inclusion=False)
    rally = [RallyPoint(47.398, 8.546, 30.0), RallyPoint(47.399, 8.547, 35.5)]
    m = mission_from_path(path_enu_m, origin, geofence_polygons=[poly, excl], geofence_circles=[circle],
                          rally_points=rally)
    assert [it.command for it in m.fence_items] == (
        [C.MAV_CMD_NAV_FENCE_POLYGON_VERTEX_INCLUSION] * 4
        + [C.MAV_CMD_NAV_FENCE_POLYGON_VERTEX_EXCLUSION] * 3 + [C.MAV_CMD_NAV_FENCE_CIRCLE_EXCLUSION])
    assert [it.param1 for it in m.fence_items] == [4.0] * 4 + [3.0] * 3 + [300.0]
    assert [it.seq for it in m.fence_items] == list(range(8))
    assert {it.mission_type for it in m.fence_items} == {MISSION_TYPE_FENCE}
    assert [it.command for it in m.rally_items] == [C.MAV_CMD_NAV_RALLY_POINT] * 2
    assert {it.mission_type for it in m.rally_items} == {MISSION_TYPE_RALLY}
    assert m.items_of(MISSION_TYPE_RALLY) == m.rally_items
    # and the friendly forms come back out of the items
    assert m.fence_polygons() == [poly, excl] and m.fence_circles() == [circle]
    assert m.rally_points() == rally


def test_fence_polygon_needs_three_vertices():
    with pytest.raises(MissionError, match="3"):
        MissionBuilder(HomePosition(0, 0)).geofence([FencePolygon(((0.0, 0.0), (1.0, 1.0)))])


def test_mission_rejects_gapped_seq_and_wrong_mission_type():
    with pytest.raises(MissionError, match="seq"):
        Mission(items=(MissionItem(seq=1, frame=0, command=16),))
    with pytest.raises(MissionError, match="mission_type"):
        Mission(items=(), fence_items=(MissionItem(seq=0, frame=0, command=5001),))


@settings(max_examples=40, deadline=None)
@given(arrays(float, st.tuples(st.integers(1, 30), st.just(3)),
              elements=st.floats(-2000, 2000, allow_nan=False)).map(lambda a: a + _LIFT),
       st.sampled_from(list(Flavour)))
def test_every_path_point_becomes_one_positioned_item_within_a_centimetre(path, flavour):
    m = mission_from_path(path, ORIGIN, flavour=flavour, end="rtl")
    nav = [it for it in m.nav_items if it.command in (C.MAV_CMD_NAV_TAKEOFF, C.MAV_CMD_NAV_WAYPOINT)]
    assert len(nav) == len(path)
    lla = np.array([[it.lat_deg, it.lon_deg, it.z + ORIGIN.alt_m] for it in nav])
    assert np.abs(ORIGIN.to_enu(lla) - path).max() < 0.012
