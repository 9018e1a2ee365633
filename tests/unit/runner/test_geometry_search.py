"""Runner geometry: the margin-dilated planning map, distances to cells, turns, the lawnmower sweep."""

from __future__ import annotations

import itertools

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from uavnav.errors import ConfigError
from uavnav.geo import GeoOrigin
from uavnav.runner.geometry import (
    count_turns,
    distance_to_occupied_m,
    flown_length_m,
    free_cell_near,
    path_is_free,
    planning_occupancy,
    segments_distance_m,
)
from uavnav.runner.pathing import path_ahead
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
