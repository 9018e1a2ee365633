"""The planner contract, over every algorithm ``plan()`` offers (swarm planners flat and hierarchical,
A* and Lazy Theta*): a strictly free path from the start, ending at the goal exactly when the status
says REACHED; the map untouched; the same seed, the same result; an unreachable goal is a status."""

from __future__ import annotations

import numpy as np
import pytest

from uavnav.planning import ALGORITHMS, PlanStatus, plan
from uavnav.planning.api import REFERENCES
from uavnav.planning.traversal import path_is_free

# Every name, and the hierarchy chosen by the parameter instead of the name.
CASES = [(a, None) for a in ALGORITHMS] + [("gso", True), ("bbo", True)]


def _world() -> np.ndarray:
    occ = np.zeros((12, 12, 12), dtype=bool)
    occ[6, :, :] = True
    occ[6, 8:, 8:] = False          # a window in the wall
    occ[2:4, 2:9, 0:5] = True       # and a block near the start
    return occ


@pytest.mark.parametrize(("algorithm", "hierarchical"), CASES)
def test_free_path_start_goal_status_and_determinism(algorithm: str, hierarchical: bool | None) -> None:
    occ = _world()
    before = occ.copy()
    kw = {} if algorithm in REFERENCES else {"max_evals": 400}
    a = plan(occ, (1, 1, 1), (10, 2, 2), algorithm=algorithm, seed=5, hierarchical=hierarchical, **kw)
    b = plan(occ, (1, 1, 1), (10, 2, 2), algorithm=algorithm, seed=5, hierarchical=hierarchical, **kw)
    np.testing.assert_array_equal(occ, before)
    assert path_is_free(occ, a.path)
    np.testing.assert_array_equal(a.path[0], [1, 1, 1])
    assert a.reached == (a.status is PlanStatus.REACHED) == np.array_equal(a.path[-1], [10, 2, 2])
    np.testing.assert_array_equal(a.path, b.path)
    assert a.cost == b.cost and a.evaluations == b.evaluations
    if algorithm in REFERENCES or algorithm.startswith("h") or hierarchical:
        assert a.status is PlanStatus.REACHED  # exact searches and the hierarchical planners always arrive


@pytest.mark.parametrize(("algorithm", "hierarchical"), CASES)
def test_unreachable_goal_is_a_status_not_an_error(algorithm: str, hierarchical: bool | None) -> None:
    occ = np.zeros((8, 8, 8), dtype=bool)
    occ[4] = True
    kw = {} if algorithm in REFERENCES else {"max_evals": 200}
    res = plan(occ, (1, 1, 1), (6, 6, 6), algorithm=algorithm, hierarchical=hierarchical, **kw)
    expected = PlanStatus.NO_PATH if algorithm in REFERENCES else PlanStatus.STOPPED
    assert res.status is expected and not res.reached
    assert path_is_free(occ, res.path)
    assert ("no path exists" if algorithm in REFERENCES else "cells short of the goal") in res.message
