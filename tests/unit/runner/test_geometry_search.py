"""Runner geometry: the margin-dilated planning map, distances to cells, turns, the lawnmower sweep."""

from __future__ import annotations

import itertools

import numpy as np
import pytest
from hypothesis import example, given, settings
from hypothesis import strategies as st

from uavnav.errors import ConfigError
from uavnav.geo import GeoOrigin
from uavnav.runner.geometry import (
    clearance_m,
    count_turns,
    distance_to_occupied_m,
    flown_length_m,
    free_cell_near,
    path_is_free,
    planning_occupancy,
    safe_point_near,
    segment_clearance_m,
    segments_distance_m,
)
from uavnav.runner.pathing import drop_spurs, path_ahead
from uavnav.runner.search import lawnmower, swath_half_width_m
from uavnav.world.grid import GridSpec

GRID = GridSpec((20, 20, 10), 3.0, GeoOrigin(47.0, 8.0, 400.0))


@settings(max_examples=60, deadline=None)
@given(st.lists(st.floats(0.0, 57.0), min_size=3, max_size=3), st.integers(0, 19), st.integers(0, 19),
       st.integers(0, 9))
def test_distance_to_an_occupied_cell_is_the_point_to_box_distance(p, i, j, k) -> None:
    occ = GRID.empty()
    occ[i, j, k] = True
    pos = np.array(p)
    lo = (np.array([i, j, k]) - 0.5) * 3.0
    expected = np.linalg.norm(np.maximum(np.maximum(lo - pos, 0), pos - (lo + 3.0)))
    got = distance_to_occupied_m(occ, GRID, pos, reach_m=100.0)
    assert got == pytest.approx(min(expected, 100.0), abs=1e-9)


def test_distance_is_capped_at_the_reach() -> None:
    occ = GRID.empty()
    occ[19, 19, 9] = True
    assert distance_to_occupied_m(occ, GRID, np.zeros(3), reach_m=6.0) == 6.0


@settings(max_examples=40, deadline=None)
@given(st.lists(st.lists(st.floats(-1.0, 58.0), min_size=3, max_size=3), min_size=1, max_size=20),
       st.integers(0, 2**32 - 1))
def test_clearance_of_many_points_is_the_distance_of_each(points, seed) -> None:
    occ = np.random.default_rng(seed).random(GRID.size_cells) < 0.02
    pts = np.array(points)
    got = clearance_m(occ, GRID, pts, reach_m=9.0)
    want = [distance_to_occupied_m(occ, GRID, q, 9.0) for q in pts]
    assert got == pytest.approx(want, abs=1e-9)


def test_segment_clearance_is_the_least_along_the_segment() -> None:
    occ = GRID.empty()
    occ[10, 10, 2] = True                 # box [28.5, 31.5] x [28.5, 31.5] x [4.5, 7.5]
    a, b = np.array([20.0, 33.5, 6.0]), np.array([40.0, 33.5, 6.0])   # passes 2 m north of it
    assert segment_clearance_m(occ, GRID, a, b, 10.0) == pytest.approx(2.0, abs=0.1)
    # moving away from the box: the least is at the start, sqrt(8.5² + 2²)
    north = a + np.array([0.0, 5.0, 0.0])
    assert segment_clearance_m(occ, GRID, a, north, 20.0) == pytest.approx(np.hypot(8.5, 2.0))
    assert segment_clearance_m(occ, GRID, a, b, 1.0) == 1.0          # capped at the reach


@settings(max_examples=40, deadline=None)
@given(st.floats(3.0, 54.0), st.floats(3.0, 54.0), st.floats(0.0, 24.0), st.floats(0.5, 3.0))
@example(25.0, 25.0, 0.0, 1.0)            # inside the block at the ground: the way out is not downwards
def test_a_safe_point_keeps_the_margin_and_is_the_nearest_such_lattice_point(x, y, z, margin) -> None:
    occ = GRID.empty()
    occ[8:11, 8:11, 0:5] = True           # a block: many points near it are inside the band
    pos = np.array([x, y, z])             # inside the grid, with room for the 4 m search
    got = safe_point_near(occ, GRID, pos, margin, max_shift_m=4.0)
    here = distance_to_occupied_m(occ, GRID, pos, margin + 3.0)
    if here >= margin:
        assert got is not None and np.allclose(got, pos)       # outside the band: the point itself
        return
    if got is None:      # nothing within 4 m: then the point is deep in the block or the band
        assert here < margin
        return
    assert distance_to_occupied_m(occ, GRID, got, margin + 3.0) >= margin - 1e-9
    assert np.linalg.norm(got - pos) <= 4.0 + 1e-9
    # no point of the lattice nearer to p keeps the margin
    r = np.arange(-4.0, 4.0 + 1e-9, 0.5)
    off = np.stack(np.meshgrid(r, r, r, indexing="ij"), -1).reshape(-1, 3)
    nearer = pos + off[np.linalg.norm(off, axis=1) < np.linalg.norm(got - pos) - 1e-9]
    half = GRID.cell_size_m / 2
    nearer = nearer[np.all((nearer > -half) & (nearer < np.asarray(GRID.extent_m) - half), axis=1)]
    assert (clearance_m(occ, GRID, nearer, margin + 3.0) < margin).all()    # (inside the grid)


def test_a_free_path_on_the_planning_map_keeps_the_margin_from_known_obstacles() -> None:
    occ = GRID.empty()
    occ[8:12, 8:12, 0:6] = True
    plan = planning_occupancy(occ, safety_margin_m=1.5, cell_size_m=3.0)
    assert plan[7, 7, 6] and not plan[6, 6, 7] and plan.sum() > occ.sum()
    path = np.array([[6.0, 3.0, 6.0], [6.0, 45.0, 6.0], [45.0, 45.0, 24.0]])
    assert path_is_free(plan, GRID, path)
    pts = np.vstack([a + (b - a) * u for a, b in itertools.pairwise(path)
                     for u in np.linspace(0, 1, 200)])
    assert min(distance_to_occupied_m(occ, GRID, q, 20.0) for q in pts) >= 1.5
    assert not path_is_free(plan, GRID, np.array([[6.0, 3.0, 6.0], [45.0, 45.0, 6.0]]))


def test_free_cell_near_snaps_out_of_the_band() -> None:
    occ = GRID.empty()
    occ[5:8, 5:8, 0:4] = True
    c = free_cell_near(occ, np.array([6, 6, 2]))
    assert c is not None and not occ[tuple(c)] and np.abs(c - [6, 6, 2]).max() == 2
    assert free_cell_near(np.ones((4, 4, 4), bool), np.array([1, 1, 1]), 2) is None


def test_segments_distance_and_path_ahead() -> None:
    poly = np.array([[0.0, 0, 0], [10.0, 0, 0], [10.0, 10.0, 0]])
    d = segments_distance_m(poly, np.array([[5.0, 2.0, 0.0], [12.0, 5.0, 0.0], [-3.0, 0.0, 4.0]]))
    np.testing.assert_allclose(d, [2.0, 2.0, 5.0])
    ahead = path_ahead(poly, np.array([9.0, 1.0, 0.0]))
    np.testing.assert_allclose(ahead, [[9.0, 1.0, 0.0], [10.0, 0.0, 0.0], [10.0, 10.0, 0.0]])
    ahead = path_ahead(poly, np.array([11.0, 4.0, 0.0]))
    np.testing.assert_allclose(ahead, [[11.0, 4.0, 0.0], [10.0, 10.0, 0.0]])


def test_turns_and_length_of_a_flown_track() -> None:
    square = np.array([[0.0, 0, 5], [30.0, 0, 5], [30.0, 30.0, 5], [0.0, 30.0, 5]])
    dense = np.vstack([a + (b - a) * u for a, b in itertools.pairwise(square)
                       for u in np.linspace(0, 1, 40, endpoint=False)] + [square[-1:]])
    assert flown_length_m(dense) == pytest.approx(90.0)
    assert count_turns(dense, spacing_m=3.0) == 2
    hover = np.repeat(dense, 3, axis=0)          # hovering (repeated reports) adds no turns
    assert count_turns(hover, spacing_m=3.0) == 2


def test_lawnmower_covers_the_area_with_overlapping_swaths() -> None:
    grid = GridSpec((64, 64, 64), 3.0, GeoOrigin(47.0, 8.0, 400.0))
    pts = lawnmower(grid, 15.0, 45.0)
    assert swath_half_width_m(45.0, 15.0) == pytest.approx(np.sqrt(45.0**2 - 15.0**2))
    assert len(pts) % 2 == 0 and np.all(pts[:, 2] == 15.0)
    # every ground point of the area is within r of some lane
    xs, ys = np.meshgrid(np.linspace(0, 189, 40), np.linspace(0, 189, 40))
    ground = np.stack([xs.ravel(), ys.ravel(), np.zeros(xs.size)], 1)
    lanes = np.vstack([np.linspace(a, b, 60) for a, b in zip(pts[::2], pts[1::2], strict=True)])
    d = np.linalg.norm(ground[:, None, :] - lanes[None], axis=-1).min(1)
    assert d.max() <= 45.0
    # consecutive lanes alternate direction (boustrophedon)
    assert np.sign(pts[1, 0] - pts[0, 0]) == -np.sign(pts[3, 0] - pts[2, 0])


def test_a_sensor_that_cannot_see_the_ground_is_refused() -> None:
    with pytest.raises(ConfigError, match="sensor_radius_m"):
        lawnmower(GRID, 40.0, 30.0)


def test_a_goal_inside_the_margin_band_is_reached_at_the_band_edge() -> None:
    from uavnav.runner.pathing import PathPlanner

    occ = GRID.empty()
    occ[10:12, 8:12, 0:6] = True          # a block with its west face at x = 28.5 m
    plan = planning_occupancy(occ, 2.5, 3.0)
    goal = np.array([28.0, 30.0, 9.0])    # 0.5 m from the face: inside the 2.5 m band
    pp = PathPlanner(GRID, "astar", margin_m=2.5, goal_shift_m=3.2)
    res = pp.plan(plan, occ, np.array([6.0, 30.0, 9.0]), goal)
    assert res.reached
    end = res.path_enu_m[-1]
    assert distance_to_occupied_m(occ, GRID, end, 10.0) >= 2.5
    assert np.linalg.norm(end - goal) <= 3.2
    pts = np.vstack([a + (b - a) * u for a, b in itertools.pairwise(res.path_enu_m)
                     for u in np.linspace(0, 1, 100)])
    assert min(distance_to_occupied_m(occ, GRID, q, 10.0) for q in pts) >= 2.5 - 1e-6
    # without a margin the exact goal is kept (the old behaviour a target next to a wall relied on)
    bare = PathPlanner(GRID, "astar").plan(plan, occ, np.array([6.0, 30.0, 9.0]), goal)
    assert np.allclose(bare.path_enu_m[-1], goal)


points = st.lists(st.tuples(*[st.integers(0, 3)] * 3), min_size=2, max_size=12)


@settings(max_examples=200, deadline=None)
@given(pts=points)
@example(pts=[(0, 0, 0), (1, 0, 0), (2, 1, 0), (1, 0, 0), (3, 0, 0)])
def test_drop_spurs_leaves_no_out_and_back_and_keeps_the_ends(pts: list[tuple[int, int, int]]) -> None:
    p = np.array(pts, dtype=float)
    out = drop_spurs(p)
    assert np.array_equal(out[0], p[0]) and np.linalg.norm(out[-1] - p[-1]) <= 0.05
    assert all(any(np.array_equal(q, r) for r in p) for q in out)        # only points of the input
    if len(out) > 3:
        assert all(np.linalg.norm(out[i + 1] - out[i - 1]) > 0.05 for i in range(1, len(out) - 1))
    if len(p) >= 5 and np.array_equal(p[1], p[3]) and not np.array_equal(p[1], p[2]):
        assert len(out) < len(p)                                          # a spur is taken out
