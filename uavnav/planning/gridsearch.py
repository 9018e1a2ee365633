"""What the grid searches (:mod:`~uavnav.planning.astar`, :mod:`~uavnav.planning.theta`) share: the 26
moves with their no-corner-cutting rule, a binary heap and the flat padded indexing, all numba-compiled.

A node is a flat index into the occupancy padded with one occupied layer, so a neighbour never leaves
the array. A diagonal move is allowed only if every cell of the unit block it crosses is free; then the
move's segment passes the strict check (:func:`uavnav.planning.traversal.segments_blocked`).
"""

from __future__ import annotations

import functools
import itertools

import numpy as np
from numba import njit

from uavnav.planning.traversal import Padded


def moves(pad: Padded) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """The 26 moves on ``pad``: (flat offset (26,), step length (26,), cells of the crossed unit block
    that must also be free as flat offsets (26, 6), how many of those (26,))."""
    return _moves(int(pad.strides[0]), int(pad.strides[1]))


@functools.lru_cache(maxsize=64)
def _moves(sx: int, sy: int) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    off, step, need, n_need = [], [], np.zeros((26, 6), dtype=np.int64), []
    for d in itertools.product((-1, 0, 1), repeat=3):
        if d == (0, 0, 0):
            continue
        axes = [i for i in range(3) if d[i]]
        cells = []
        for sub in itertools.product((0, 1), repeat=len(axes)):
            if all(sub) or not any(sub):
                continue
            c = [0, 0, 0]
            for ax, on in zip(axes, sub, strict=True):
                c[ax] = d[ax] if on else 0
            cells.append(c[0] * sx + c[1] * sy + c[2])
        need[len(off), :len(cells)] = cells
        n_need.append(len(cells))
        off.append(d[0] * sx + d[1] * sy + d[2])
        step.append(float(np.sqrt(len(axes))))
    return np.array(off, dtype=np.int64), np.array(step), need, np.array(n_need, dtype=np.int64)


def flat_index(pad: Padded, cell: np.ndarray) -> int:
    c = np.asarray(cell, dtype=np.int64) + 1
    return int(c @ pad.strides)


def unflat(pad: Padded, nodes: np.ndarray) -> np.ndarray:
    """Flat padded indices -> (N, 3) int cells."""
    sx, sy, _ = (int(v) for v in pad.strides)
    x, rem = np.divmod(np.asarray(nodes, dtype=np.int64), sx)
    y, z = np.divmod(rem, sy)
    return np.stack([x - 1, y - 1, z - 1], axis=1)


@njit(cache=True)
def move_ok(free: np.ndarray, u: int, m: int, off: np.ndarray, need: np.ndarray, n_need: np.ndarray) -> bool:
    if not free[u + off[m]]:
        return False
    for j in range(n_need[m]):  # noqa: SIM110 (numba compiles the loop, not a generator)
        if not free[u + need[m, j]]:
            return False
    return True


@njit(cache=True)
def trace(parent: np.ndarray, s: int, g: int) -> np.ndarray:
    """The nodes from ``s`` to ``g`` following parent pointers back from ``g``."""
    count = 1
    u = g
    while u != s:
        count += 1
        u = parent[u]
    out = np.empty(count, dtype=np.int64)
    u = g
    for i in range(count - 1, -1, -1):
        out[i] = u
        u = parent[u]
    return out


# A min-heap of (key1, key2, key3, node) rows in a float array, keys compared lexicographically.

@njit(cache=True)
def _less(h: np.ndarray, i: int, j: int) -> bool:
    for k in range(3):
        if h[i, k] != h[j, k]:
            return h[i, k] < h[j, k]
    return False


@njit(cache=True)
def heap_push(h: np.ndarray, n: int, k1: float, k2: float, k3: float, node: int) -> np.ndarray:
    """Push into heap ``h`` holding ``n`` rows; returns ``h`` (a doubled copy when it was full)."""
    if n == len(h):
        bigger = np.empty((2 * len(h), 4))
        # element by element: numba's slice assignment compiles its broadcasting and error-message
        # machinery, 4-5 s of a cold start (docs/planning.md)
        for i in range(n):
            for k in range(4):
                bigger[i, k] = h[i, k]
        h = bigger
    h[n, 0], h[n, 1], h[n, 2], h[n, 3] = k1, k2, k3, node
    i = n
    while i > 0:
        p = (i - 1) // 2
        if _less(h, i, p):
            for k in range(4):
                h[i, k], h[p, k] = h[p, k], h[i, k]
            i = p
        else:
            break
    return h


@njit(cache=True)
def heap_pop(h: np.ndarray, n: int) -> int:
    """Remove the smallest row (moved to row ``n - 1``, where the caller reads it)."""
    last = n - 1
    for k in range(4):
        h[0, k], h[last, k] = h[last, k], h[0, k]
    i = 0
    while True:
        left, right, small = 2 * i + 1, 2 * i + 2, i
        if left < last and _less(h, left, small):
            small = left
        if right < last and _less(h, right, small):
            small = right
        if small == i:
            return last
        for k in range(4):
            h[i, k], h[small, k] = h[small, k], h[i, k]
        i = small
