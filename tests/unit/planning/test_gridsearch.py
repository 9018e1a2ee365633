"""The grid searches' binary heap: rows come out in lexicographic key order, through growth."""

from __future__ import annotations

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from uavnav.planning.gridsearch import heap_pop, heap_push

keys = st.lists(st.tuples(st.integers(0, 20), st.integers(-5, 5), st.integers(0, 3)), min_size=1,
                max_size=3000)


@settings(max_examples=40, deadline=None)
@given(rows=keys)
def test_the_heap_pops_rows_in_key_order_through_its_growth(rows: list[tuple[int, int, int]]) -> None:
    h = np.empty((4, 4))           # small on purpose: pushes past it double the heap (copied by hand)
    n = 0
    for node, (k1, k2, k3) in enumerate(rows):
        h = heap_push(h, n, float(k1), float(k2), float(k3), node)
        n += 1
    out = []
    while n > 0:
        n = heap_pop(h, n)
        out.append((h[n, 0], h[n, 1], h[n, 2], int(h[n, 3])))
    expected = sorted((float(a), float(b), float(c), i) for i, (a, b, c) in enumerate(rows))
    assert [r[:3] for r in out] == [r[:3] for r in expected]
    assert sorted(r[3] for r in out) == list(range(len(rows)))   # every node once, none lost in a copy
