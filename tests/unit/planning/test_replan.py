"""replan(): a new obstacle, a dynamic obstacle or a moved goal changes only the affected part."""

from __future__ import annotations

import numpy as np
import pytest

from uavnav.errors import PlanningError
from uavnav.planning import plan, replan
from uavnav.planning.traversal import path_blocked, path_is_free


def _world() -> np.ndarray:
    occ = np.zeros((24, 24, 12), dtype=bool)
    occ[8:11, 0:14, 0:12] = True     # a building the path must go around
    return occ


def test_new_obstacle_on_the_path_is_repaired_and_the_rest_kept() -> None:
    occ = _world()
    first = plan(occ, (2, 2, 2), (21, 4, 3), seed=1)
    assert first.reached
    # Drop a block on the middle of the longest leg.
    legs = np.linalg.norm(np.diff(first.path, axis=0), axis=1)
    k = int(np.argmax(legs))
    mid = np.round(0.5 * (first.path[k] + first.path[k + 1])).astype(int)
    changed = occ.copy()
    changed[tuple(slice(max(0, c - 1), c + 2) for c in mid)] = True
    assert path_blocked(changed, first.path).sum() == 1
    res = replan(changed, first.path, seed=2)
    assert res.reached and path_is_free(changed, res.path)
    # Every vertex before and after the blocked leg is still there, unchanged.
    np.testing.assert_array_equal(res.path[: k + 1], first.path[: k + 1])
    np.testing.assert_array_equal(res.path[-(len(first.path) - k - 1):], first.path[k + 1:])
    assert res.repaired_legs == 1


def test_moved_goal_and_moved_start() -> None:
    occ = _world()
    first = plan(occ, (2, 2, 2), (21, 4, 3), seed=1)
    res = replan(occ, first.path, goal=(20, 20, 8), seed=0)
    assert res.reached and path_is_free(occ, res.path)
    np.testing.assert_array_equal(res.path[-1], [20, 20, 8])
    now = np.round(first.path[1]).astype(int)
    res2 = replan(occ, first.path, start=now, seed=0)
    np.testing.assert_array_equal(res2.path[0], now)
    assert res2.reached and res2.length < first.length


def test_unchanged_map_leaves_the_path_alone() -> None:
    occ = _world()
    first = plan(occ, (2, 2, 2), (21, 4, 3), seed=1)
    res = replan(occ, first.path)
    np.testing.assert_array_equal(res.path, first.path)
    assert res.evaluations == 0


def test_replan_bad_input() -> None:
    occ = _world()
    with pytest.raises(PlanningError, match="previous_path"):
        replan(occ, np.zeros((3, 2)))
    with pytest.raises(PlanningError, match="swarm algorithm"):
        replan(occ, np.array([[2.0, 2, 2], [21, 4, 3]]), algorithm="astar")
    with pytest.raises(PlanningError, match=r"goal .* inside an occupied cell"):
        replan(occ, np.array([[2.0, 2, 2], [21, 4, 3]]), goal=(9, 2, 2))
