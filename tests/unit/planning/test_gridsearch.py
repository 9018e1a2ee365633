"""The grid searches' binary heap: entries come out in key order, through growth; and the exact
centre-to-centre line of sight agrees with the general strict segment check."""

from __future__ import annotations

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from uavnav.planning.gridsearch import heap_grow, heap_pop, heap_push
from uavnav.planning.traversal import Padded, segments_blocked
from uavnav.planning.voxel_kernels import centres_visible

keys = st.lists(st.integers(0, 40), min_size=1, max_size=3000)


@settings(max_examples=40, deadline=None)
@given(rows=keys)
def test_the_heap_pops_entries_in_key_order_through_its_growth(rows: list[int]) -> None:
    hk, hn = np.empty(4), np.empty(4, dtype=np.int64)  # small on purpose: pushes past it grow the heap
    n = 0
    for node, key in enumerate(rows):
        if n == len(hk):
            hk, hn = heap_grow(hk, hn)
        heap_push(hk, hn, n, float(key), node)
        n += 1
    out = []
    while n > 0:
        node = heap_pop(hk, hn, n)
        n -= 1
        out.append((rows[node], node))
    assert [k for k, _ in out] == sorted(rows)
    assert sorted(i for _, i in out) == list(range(len(rows)))   # every node once, none lost in a copy


@settings(max_examples=30, deadline=None)
@given(st.integers(0, 2**31 - 1), st.floats(0.0, 0.3))
def test_centre_line_of_sight_is_the_strict_check(seed: int, fill: float) -> None:
    rng = np.random.default_rng(seed)
    occ = rng.random((7, 8, 9)) < fill
    pad = Padded(occ)
    a = rng.integers(-1, [8, 9, 10], size=(60, 3))
    b = rng.integers(-1, [8, 9, 10], size=(60, 3))
    b[:10] = a[:10] + rng.integers(-1, 2, size=(10, 3))  # neighbours: the corner cases of the moves
    expected = segments_blocked(pad, a.astype(float), b.astype(float))
    sx, sy = int(pad.strides[0]), int(pad.strides[1])
    for p, q, blocked in zip(a, b, expected, strict=True):
        c = np.clip(p + 1, 0, pad.shape + 1)
        if not np.array_equal(c, p + 1) or np.any(q < -1) or np.any(q > pad.shape):
            continue  # both ends must lie in the padded grid
        u = int(c @ pad.strides)
        d = q - p
        assert centres_visible(pad.flat, sx, sy, u, int(d[0]), int(d[1]), int(d[2])) == (not blocked)
