"""The loop's pure kinematics, called directly: braking distance and stop point, GUIDED targets it stops
at, carrots, lead-ins (through the stop point and along the old path), corner holds, climbs split."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from uavnav.geo import GeoOrigin
from uavnav.runner.kinematics import (
    arc_points,
    braking_distance_m,
    braking_stop,
    carrot,
    corner_holds,
    cumulative_length_m,
    densify_climbs,
    rest_at_target,
    stop_lead_in,
    swing_m,
)
from uavnav.runner.pathing import PlannedPath
from uavnav.world.grid import GridSpec

GRID = GridSpec((32, 32, 16), 3.0, GeoOrigin(47.0, 8.0, 400.0))


def _path(points) -> PlannedPath:
    pts = np.array(points, dtype=float)
    return PlannedPath(pts, True, "test", 0.0, 0, 0.0, pts[-1])


def test_braking_distance_is_lag_flight_plus_v2_over_2a() -> None:
    assert braking_distance_m(8.0, 0.25, 2.5) == pytest.approx(2.0 + 12.8)
    assert braking_distance_m(0.0, 1.0, 2.5) == 0.0
    stop = braking_stop(np.array([20.0, 20.0, 12.0]), np.array([8.0, 0.0, 0.0]), 0.25, 2.5, GRID)
    assert stop == pytest.approx([34.8, 20.0, 12.0])
    # clipped into the grid and above the ground
    low = braking_stop(np.array([90.0, 20.0, 1.5]), np.array([8.0, 0.0, -2.0]), 0.0, 2.5, GRID)
    assert low[0] < GRID.extent_m[0] - 1.5 and low[2] == pytest.approx(1.0)


def test_flying_straight_at_a_guided_target_it_comes_to_rest_on_it_or_just_past_it() -> None:
    pos, v = np.array([10.0, 10.0, 12.0]), np.array([5.0, 0.0, 0.0])        # brakes in 5 m
    far = pos + np.array([20.0, 0.0, 0.0])
    assert rest_at_target(pos, v, far, 2.5) == pytest.approx(far)
    # nearer than it can stop: 5 m on (already braking to it, so no lag), not 5 m + v·lag
    near = rest_at_target(pos, v, pos + np.array([4.0, 0.0, 0.0]), 2.5)
    assert near == pytest.approx(pos + np.array([5.0, 0.0, 0.0]))
    assert rest_at_target(pos, v, pos + np.array([11.0, 2.0, 0.0]), 2.5) is None   # 10° off its heading
    there = pos + np.array([0.01, 0.0, 0.0])
    assert rest_at_target(pos, v, there, 2.5) == pytest.approx(there)


def test_a_command_that_takes_time_to_act_moves_the_rest_point_on_by_the_flight_meanwhile() -> None:
    pos, v = np.array([10.0, 10.0, 12.0]), np.array([5.0, 0.0, 0.0])        # brakes in 5 m
    near = rest_at_target(pos, v, pos + np.array([4.0, 0.0, 0.0]), 2.5, lag_s=0.4)
    assert near == pytest.approx(pos + np.array([7.0, 0.0, 0.0]))            # + 2 m flown meanwhile
    far = pos + np.array([20.0, 0.0, 0.0])
    assert rest_at_target(pos, v, far, 2.5, lag_s=0.4) == pytest.approx(far)


def test_the_swing_is_the_stop_distance_of_the_velocity_across_the_line() -> None:
    pos = np.array([24.7, 47.9, 11.5])
    west = np.array([-5.64, 0.0, 0.0])
    # flying along the line: no swing; due west sent due south: all of v^2 / 2a
    assert swing_m(pos, west, pos + np.array([-10.0, 0, 0]), 2.5) == pytest.approx(0.0, abs=1e-12)
    assert swing_m(pos, west, pos + np.array([0, -10.0, 0]), 2.5) == pytest.approx(5.64**2 / 5.0)
    # map5 seed 40: due west at 5.6 m/s, sent SSW 8.7 m: it swung 4-5 m off the line
    assert 4.0 < swing_m(pos, west, np.array([20.3, 40.4, 9.7]), 2.5) < 6.0


@settings(max_examples=50, deadline=None)
@given(st.lists(st.floats(-20, 20), min_size=3, max_size=3),
       st.lists(st.floats(-50, 50), min_size=3, max_size=3), st.floats(0.5, 8.0))
def test_the_swing_never_exceeds_the_whole_stop_distance_and_grows_with_speed(v, d, a) -> None:
    pos, v = np.zeros(3), np.array(v)
    target = np.array(d)
    full = float(v @ v) / (2 * a)
    s = swing_m(pos, v, target, a)
    assert 0.0 <= s <= full + 1e-9
    assert swing_m(pos, 2 * v, target, a) == pytest.approx(4 * s, rel=1e-9, abs=1e-12)


@settings(max_examples=50, deadline=None)
@given(st.lists(st.floats(-50, 50), min_size=3, max_size=3), st.floats(1.0, 30.0), st.floats(0.5, 10.0))
def test_a_carrot_is_on_the_line_and_within_its_limits(d, h_m, v_m) -> None:
    pos = np.array([40.0, 40.0, 20.0])
    target = pos + np.array(d)
    c = carrot(pos, target, h_m, v_m)
    step = c - pos
    assert np.linalg.norm(step[:2]) <= h_m + 1e-9 and abs(step[2]) <= v_m + 1e-9
    # on the segment to the target (below ~1e-6 m, pos + d - pos rounds d itself by parts in 1e5)
    if np.linalg.norm(d) > 1e-6:
        f = float(step @ np.array(d)) / float(np.array(d) @ np.array(d))
        assert 0.0 <= f <= 1.0 + 1e-9 and step == pytest.approx(f * np.array(d), abs=1e-9)


def test_the_stop_lead_in_drops_a_stop_vertex_that_is_straight_on() -> None:
    occ = GRID.empty()
    here, stop = np.array([27.0, 20.0, 12.0]), np.array([34.8, 20.0, 12.0])
    north = stop_lead_in(occ, GRID, here, stop, _path([stop, stop + np.array([0.0, 30.0, 0.0])]))
    assert north.path_enu_m[:2] == pytest.approx(np.array([here, stop]))
    on = stop_lead_in(occ, GRID, here, stop, _path([stop, stop + np.array([30.0, 1.0, 0.0])]))
    assert on.path_enu_m == pytest.approx(np.array([here, stop + np.array([30.0, 1.0, 0.0])]))
    assert on.length_m == pytest.approx(float(np.linalg.norm(on.path_enu_m[1] - here)))
    # straight on but the shortcut is not free: the stop vertex stays
    occ[GRID.enu_to_cell(stop + np.array([3.0, 0.5, 0.0]))[0], 7, 4] = True
    blocked = stop_lead_in(occ, GRID, here, stop, _path([stop, stop + np.array([30.0, 1.0, 0.0])]))
    assert len(blocked.path_enu_m) == 3


def test_arc_points_walk_a_polyline_forward_or_back() -> None:
    old = np.array([[20.0, 20.0, 12.0], [60.0, 20.0, 12.0], [60.0, 90.0, 12.0]])
    cum = cumulative_length_m(old)
    assert cum.tolist() == [0.0, 40.0, 110.0]
    assert arc_points(old, cum, 42.8, 42.8)[-1] == pytest.approx([60.0, 22.8, 12.0])
    # arc points backwards pass the vertices in reverse
    assert arc_points(old, cum, 50.0, 30.0) == pytest.approx(
        np.array([[60.0, 30.0, 12.0], [60.0, 20.0, 12.0], [50.0, 20.0, 12.0]]))


def test_corner_holds_only_at_turns_near_a_known_obstacle() -> None:
    occ = GRID.empty()
    occ[10:12, 5:15, :] = True                  # a block over x 28.5-34.5 m, y 13.5-43.5 m
    path = np.array([[6.0, 11.0, 12.0], [26.0, 11.0, 12.0], [26.0, 50.0, 12.0], [40.0, 50.0, 12.0],
                     [60.0, 50.0, 12.0]])
    holds = corner_holds(path, occ, GRID, clearance=2.5, corner_radius_m=2.0, hold_s=1.0)
    assert holds.tolist() == [1.0, 0.0, 0.0, 0.0]
    assert corner_holds(path[:2], occ, GRID, 2.5, 2.0, 1.0).tolist() == [0.0]


def test_climbs_are_split_into_legs_of_at_most_the_step() -> None:
    out = densify_climbs(np.array([[0.0, 0.0, 10.0], [30.0, 0.0, 20.0], [40.0, 0.0, 20.0]]), 3.0)
    assert len(out) == 1 + 4 + 1
    assert np.abs(np.diff(out[:, 2])).max() <= 3.0 + 1e-9
    assert out[-1] == pytest.approx([40.0, 0.0, 20.0]) and math.isclose(out[3][0], 22.5)
