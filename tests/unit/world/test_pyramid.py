from __future__ import annotations

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from uavnav.world.pyramid import IncrementalPyramid, build_pyramid


def _expected_level(fine: np.ndarray, k: int) -> np.ndarray:
    """Brute force: coarse cell (i, j, l) at level k is occupied iff any fine cell in its 2^k block is."""
    f = 2**k
    shape = tuple(-(-s // f) for s in fine.shape)
    out = np.zeros(shape, bool)
    for i, j, k in np.argwhere(fine):
        out[i // f, j // f, k // f] = True
    return out


shapes = st.tuples(*(st.integers(4, 21) for _ in range(3)))


@settings(max_examples=40, deadline=None)
@given(shape=shapes, seed=st.integers(0, 2**32 - 1), density=st.floats(0.0, 0.2))
def test_coarse_cell_occupied_exactly_when_a_child_is(shape, seed, density) -> None:
    rng = np.random.default_rng(seed)
    fine = rng.random(shape) < density
    levels = build_pyramid(fine, min_size=2)
    assert len(levels) >= 2
    for k, lvl in enumerate(levels):
        np.testing.assert_array_equal(lvl, _expected_level(fine, k))


@settings(max_examples=40, deadline=None)
@given(shape=shapes, seed=st.integers(0, 2**32 - 1), n_updates=st.integers(1, 6))
def test_incremental_updates_match_a_rebuild(shape, seed, n_updates) -> None:
    rng = np.random.default_rng(seed)
    fine = rng.random(shape) < 0.1
    pyr = IncrementalPyramid(fine, min_size=2)
    for _ in range(n_updates):
        n = int(rng.integers(1, 30))
        cells = np.stack([rng.integers(0, s, n) for s in shape], axis=1)
        values = rng.random(n) < 0.5        # set and clear: cells appear and vanish at run time
        pyr.set_cells(cells, values)
        rebuilt = build_pyramid(pyr.fine, min_size=2)
        assert len(rebuilt) == len(pyr)
        for k in range(len(pyr)):
            np.testing.assert_array_equal(pyr[k], _expected_level(pyr.fine, k))


def test_update_after_in_place_change_of_level0() -> None:
    pyr = IncrementalPyramid(np.zeros((8, 8, 8), bool), min_size=2)
    pyr.fine[7, 7, 7] = True
    assert not pyr[1][3, 3, 3]
    pyr.update(np.array([[7, 7, 7]]))
    assert pyr[1][3, 3, 3] and pyr[2][1, 1, 1]
    pyr.set_cells(np.array([[7, 7, 7]]), False)
    assert not pyr[1].any() and not pyr[2].any()
