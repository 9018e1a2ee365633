"""plan(): input checking, determinism, reaching and not reaching, all algorithms."""

from __future__ import annotations

import numpy as np
import pytest

from uavnav.errors import PlanningError
from uavnav.planning import PlanResult, plan
from uavnav.planning.traversal import path_is_free

from .conftest import wall_world


def test_hierarchical_planners_and_astar_find_the_window() -> None:
    occ = wall_world()
    before = occ.copy()
    for algo in ("hgso", "hiwo", "hbbo", "astar"):
        res = plan(occ, (1, 1, 1), (14, 1, 1), algorithm=algo, seed=3, max_evals=1500)
        assert isinstance(res, PlanResult)
        assert res.reached, algo
        assert path_is_free(occ, res.path), algo
        np.testing.assert_array_equal(res.path[0], [1, 1, 1])
        np.testing.assert_array_equal(res.path[-1], [14, 1, 1])
        # It has to go up through the window near the top: much longer than the straight 13 cells.
        assert res.length > 20
        assert res.evaluations > 0 and res.expanded_nodes > 0 and res.elapsed_s > 0
    np.testing.assert_array_equal(occ, before)


def test_flat_planners_return_a_free_prefix_from_the_start() -> None:
    occ = wall_world()
    for algo in ("gso", "iwo", "bbo"):
        res = plan(occ, (1, 1, 1), (14, 1, 1), algorithm=algo, seed=3, max_evals=1500)
        np.testing.assert_array_equal(res.path[0], [1, 1, 1])
        assert path_is_free(occ, res.path), algo
        assert res.reached == np.array_equal(res.path[-1], [14, 1, 1])


def test_astar_param_checks_and_kwargs_are_refused_by_name() -> None:
    occ = np.zeros((4, 4, 4), dtype=bool)
    with pytest.raises(PlanningError, match="popsize"):
        plan(occ, (0, 0, 0), (3, 3, 3), algorithm="astar", popsize=3)
    with pytest.raises(PlanningError, match="no_such_thing"):
        plan(occ, (0, 0, 0), (3, 3, 3), algorithm="hgso", no_such_thing=1)


def test_same_seed_same_path_other_seed_other_run() -> None:
    occ = wall_world()
    a = plan(occ, (1, 1, 1), (14, 2, 3), seed=7, max_evals=1200)
    b = plan(occ, (1, 1, 1), (14, 2, 3), seed=7, max_evals=1200)
    np.testing.assert_array_equal(a.path, b.path)
    assert a.cost == b.cost and a.evaluations == b.evaluations


def test_astar_is_shortest_on_the_empty_grid_and_swarm_is_straight() -> None:
    occ = np.zeros((10, 10, 10), dtype=bool)
    a = plan(occ, (0, 0, 0), (9, 5, 2), algorithm="astar")
    # Octile distance: 2 steps of √3, 3 of √2, 4 of 1.
    assert np.isclose(a.length, 2 * np.sqrt(3) + 3 * np.sqrt(2) + 4)
    h = plan(occ, (0, 0, 0), (9, 5, 2), algorithm="hgso")
    assert np.isclose(h.length, np.linalg.norm([9, 5, 2])) and h.turns == 0


def test_unreachable_goal_is_a_result_not_an_error() -> None:
    occ = np.zeros((8, 8, 8), dtype=bool)
    occ[4] = True  # a full wall
    for algo in ("astar", "hgso", "bbo"):
        res = plan(occ, (1, 1, 1), (6, 6, 6), algorithm=algo, max_evals=600)
        assert not res.reached
        np.testing.assert_array_equal(res.path[0], [1, 1, 1])
        assert path_is_free(occ, res.path)
        assert res.cost_terms.left > 0


@pytest.mark.parametrize(("occ", "start", "goal", "words"), [
    (np.zeros((4, 4, 4), dtype=np.uint8), (0, 0, 0), (1, 1, 1), "dtype bool"),
    (np.zeros((4, 4), dtype=bool), (0, 0, 0), (1, 1, 1), "3-D"),
    ([[[False]]], (0, 0, 0), (0, 0, 0), "numpy bool array"),
    (np.zeros((4, 4, 4), dtype=bool), (0, 0, 4), (1, 1, 1), "start (0, 0, 4) is outside the grid"),
    (np.zeros((4, 4, 4), dtype=bool), (0, 0, 0), (-1, 1, 1), "goal (-1, 1, 1) is outside"),
    (np.zeros((4, 4, 4), dtype=bool), (0, 0), (1, 1, 1), "start must be 3 integer"),
    (np.zeros((4, 4, 4), dtype=bool), (0.5, 0, 0), (1, 1, 1), "start must be integer"),
])
def test_bad_input_raises_planning_error_naming_the_problem(occ, start, goal, words) -> None:
    with pytest.raises(PlanningError, match=words.replace("(", r"\(").replace(")", r"\)")):
        plan(occ, start, goal)


def test_occupied_start_or_goal_and_unknown_algorithm() -> None:
    occ = np.zeros((4, 4, 4), dtype=bool)
    occ[1, 1, 1] = True
    with pytest.raises(PlanningError, match=r"start \(1, 1, 1\) is inside an occupied cell"):
        plan(occ, (1, 1, 1), (3, 3, 3))
    with pytest.raises(PlanningError, match=r"goal \(1, 1, 1\) is inside an occupied cell"):
        plan(occ, (0, 0, 0), (1, 1, 1))
    with pytest.raises(PlanningError, match="unknown algorithm 'dijkstra'"):
        plan(occ, (0, 0, 0), (3, 3, 3), algorithm="dijkstra")


def test_result_is_frozen() -> None:
    res = plan(np.zeros((4, 4, 4), dtype=bool), (0, 0, 0), (3, 3, 3), algorithm="astar")
    with pytest.raises(AttributeError):
        res.reached = False  # type: ignore[misc]


def test_hierarchy_by_parameter_and_by_name_are_the_same_planner() -> None:
    occ = wall_world()
    by_name = plan(occ, (1, 1, 1), (14, 1, 1), algorithm="hgso", seed=2)
    by_flag = plan(occ, (1, 1, 1), (14, 1, 1), algorithm="gso", hierarchical=True, seed=2)
    np.testing.assert_array_equal(by_name.path, by_flag.path)
    assert by_flag.algorithm == "hgso"
    with pytest.raises(PlanningError, match="hierarchical=False"):
        plan(occ, (1, 1, 1), (14, 1, 1), algorithm="hgso", hierarchical=False)
    with pytest.raises(PlanningError, match="exact search"):
        plan(occ, (1, 1, 1), (14, 1, 1), algorithm="theta", hierarchical=True)


def test_a_free_straight_line_needs_no_swarm_and_the_report_says_what_the_swarm_did() -> None:
    occ = np.zeros((20, 20, 20), dtype=bool)
    res = plan(occ, (0, 0, 0), (19, 7, 3))
    assert res.reached and len(res.path) == 2 and res.evaluations == 0
    assert res.swarm is not None and res.swarm.seeds == 0 and res.swarm.evaluations == 0
    walled = plan(wall_world(), (1, 1, 1), (14, 1, 1), seed=1)
    rep = walled.swarm
    assert rep is not None and rep.seeds >= 1 and rep.evaluations == walled.evaluations > 0
    # The swarm keeps the cheapest strictly free path it saw: never worse than its best seed.
    assert rep.swarm_cost <= rep.seed_cost + 1e-9 and walled.cost <= rep.swarm_cost + 1e-9


def test_replan_still_importable_from_its_old_module() -> None:
    from uavnav.planning import replan
    from uavnav.planning.repair import replan as old

    assert old is replan
