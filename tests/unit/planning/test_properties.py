"""Hypothesis over random small worlds: returned paths never touch an occupied cell; reached => goal."""

from __future__ import annotations

import numpy as np
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from uavnav.planning import plan
from uavnav.planning.traversal import path_is_free

N = 10


@st.composite
def worlds(draw: st.DrawFn) -> tuple[np.ndarray, tuple[int, int, int], tuple[int, int, int]]:
    seed = draw(st.integers(0, 2**31 - 1))
    rng = np.random.default_rng(seed)
    occ = np.zeros((N, N, N), dtype=bool)
    for _ in range(draw(st.integers(0, 25))):
        lo = rng.integers(0, N, 3)
        size = rng.integers(1, 4, 3)
        occ[lo[0]:lo[0] + size[0], lo[1]:lo[1] + size[1], lo[2]:lo[2] + size[2]] = True
    free = np.argwhere(~occ)
    if len(free) < 2:
        occ[:] = False
        free = np.argwhere(~occ)
    i, j = rng.choice(len(free), 2, replace=False)
    return occ, tuple(int(v) for v in free[i]), tuple(int(v) for v in free[j])


@settings(max_examples=25, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(worlds(), st.sampled_from(["hgso", "hiwo", "hbbo", "gso", "astar", "theta"]), st.integers(0, 3))
def test_paths_are_free_start_at_start_and_end_at_goal_when_reached(world, algo, seed) -> None:
    occ, start, goal = world
    res = plan(occ, start, goal, algorithm=algo, seed=seed, max_evals=600)
    assert path_is_free(occ, res.path)
    np.testing.assert_array_equal(res.path[0], start)
    if res.reached:
        np.testing.assert_array_equal(res.path[-1], goal)
    assert np.isclose(res.length, np.linalg.norm(np.diff(res.path, axis=0), axis=1).sum())
