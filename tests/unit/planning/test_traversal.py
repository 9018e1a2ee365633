"""The exact voxel traversal against brute-force dense sampling."""

from __future__ import annotations

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from uavnav.planning.traversal import inside_length, path_is_free, segments_blocked

N = 6
coord = st.floats(min_value=-0.49, max_value=N - 0.51, allow_nan=False)
point = st.tuples(coord, coord, coord)
grid = st.lists(st.booleans(), min_size=N**3, max_size=N**3).map(lambda b: np.array(b).reshape(N, N, N))


def _dense_inside(occ: np.ndarray, a: np.ndarray, b: np.ndarray, n: int = 20000) -> float:
    t = (np.arange(n) + 0.5) / n
    pts = a + t[:, None] * (b - a)
    cells = np.floor(pts + 0.5).astype(int)
    return float(occ[cells[:, 0], cells[:, 1], cells[:, 2]].mean() * np.linalg.norm(b - a))


@settings(max_examples=60, deadline=None)
@given(grid, point, point)
def test_inside_length_matches_dense_sampling(occ, a, b) -> None:
    a, b = np.array(a), np.array(b)
    length, t_first = inside_length(occ, a[None], b[None])
    seg = float(np.linalg.norm(b - a))
    assert abs(length[0] - _dense_inside(occ, a, b)) <= 1e-3 * max(seg, 1.0) + 2 * seg / 20000
    assert (length[0] > 1e-9) <= np.isfinite(t_first[0])


@settings(max_examples=60, deadline=None)
@given(grid, point, point)
def test_strict_check_never_misses_a_sampled_occupied_cell(occ, a, b) -> None:
    a, b = np.array(a), np.array(b)
    t = np.linspace(0.0, 1.0, 4001)
    cells = np.floor(a + t[:, None] * (b - a) + 0.5).astype(int)
    sampled_hit = bool(occ[cells[:, 0], cells[:, 1], cells[:, 2]].any())
    blocked = bool(segments_blocked(occ, a[None], b[None])[0])
    assert blocked or not sampled_hit
    # The strict check blocks whenever the interior is crossed.
    assert blocked or inside_length(occ, a[None], b[None])[0][0] == 0.0


def test_diagonal_squeeze_between_two_blocks_is_blocked() -> None:
    occ = np.zeros((2, 2, 1), dtype=bool)
    occ[1, 0, 0] = occ[0, 1, 0] = True
    a, b = np.array([[0.0, 0.0, 0.0]]), np.array([[1.0, 1.0, 0.0]])
    assert inside_length(occ, a, b)[0][0] == 0.0      # no interior crossed ...
    assert segments_blocked(occ, a, b)[0]             # ... but it touches both blocks' edge


def test_outside_the_grid_counts_as_occupied() -> None:
    occ = np.zeros((3, 3, 3), dtype=bool)
    assert segments_blocked(occ, np.array([[0.0, 0, 0]]), np.array([[3.0, 0, 0]]))[0]
    assert path_is_free(occ, np.array([[0.0, 0, 0], [2.0, 2, 2]]))


def test_inside_length_of_a_segment_through_one_cell() -> None:
    occ = np.zeros((5, 1, 1), dtype=bool)
    occ[2] = True
    length, t_first = inside_length(occ, np.array([[0.0, 0, 0]]), np.array([[4.0, 0, 0]]))
    assert np.isclose(length[0], 1.0) and np.isclose(t_first[0], 1.5 / 4)
