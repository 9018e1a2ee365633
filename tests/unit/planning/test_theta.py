"""Lazy Theta* and the compiled A*: any-angle paths that pass the strict check, the grid optimum."""

from __future__ import annotations

import numpy as np
from hypothesis import example, given, settings
from hypothesis import strategies as st

from uavnav.planning import plan
from uavnav.planning.astar import astar
from uavnav.planning.theta import lazy_theta
from uavnav.planning.traversal import path_is_free

from .conftest import wall_world


def test_theta_is_straight_on_an_empty_grid_and_shorter_than_astar_through_the_window() -> None:
    empty = np.zeros((10, 10, 10), dtype=bool)
    res = plan(empty, (0, 0, 0), (9, 5, 2), algorithm="theta")
    assert res.reached and len(res.path) == 2 and np.isclose(res.length, np.linalg.norm([9, 5, 2]))
    occ = wall_world()
    t = plan(occ, (1, 1, 1), (14, 1, 1), algorithm="theta")
    a = plan(occ, (1, 1, 1), (14, 1, 1), algorithm="astar")
    assert t.reached and path_is_free(occ, t.path) and t.length < a.length
    assert t.expanded_nodes > 0 and t.evaluations > 0


def test_theta_reports_an_unreachable_goal() -> None:
    occ = np.zeros((8, 8, 8), dtype=bool)
    occ[4] = True
    res = lazy_theta(occ, np.array([1, 1, 1]), np.array([6, 6, 6]))
    assert not res.reached and len(res.path) == 0
    assert not plan(occ, (1, 1, 1), (6, 6, 6), algorithm="theta").reached


@settings(max_examples=30, deadline=None)
@given(st.integers(0, 2**31 - 1), st.floats(0.0, 0.35))
@example(3000, 0.2890625)   # Lazy Theta* 3.41 cells where A* needs 2.83
def test_on_random_worlds_both_agree_on_reachability_and_theta_is_free(seed: int, fill: float) -> None:
    rng = np.random.default_rng(seed)
    occ = rng.random((9, 9, 9)) < fill
    free = np.argwhere(~occ)
    if len(free) < 2:
        return
    i, j = rng.choice(len(free), 2, replace=False)
    a = astar(occ, free[i], free[j])
    t = lazy_theta(occ, free[i], free[j])
    assert a.reached == t.reached
    if t.reached:
        assert path_is_free(occ, t.path.astype(float))
        np.testing.assert_array_equal(t.path[[0, -1]], [free[i], free[j]])
        assert np.isclose(t.length, np.linalg.norm(np.diff(t.path, axis=0), axis=1).sum())
        # Any-angle paths are not always shorter than the grid optimum: Lazy Theta* expands a vertex
        # whose assumed line of sight failed at its corrected cost without queueing it again, so now and
        # then it ends a little longer (40,000 random 9³ worlds: 1.8 % longer than A*, by at most 1.19
        # cells or 23 %; CI's draw once found 2.83 -> 3.41). On these worlds never by a cell and a half.
        assert t.length <= a.length + 1.5
