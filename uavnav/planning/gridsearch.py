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


def moves(pad: Padded) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The 26 moves on ``pad``: (flat offset (26,), step length (26,), cells of the crossed unit block
    that must also be free as flat offsets (26, 6); unused slots hold 0, the node itself, which is free,
    so the check is a fixed loop of six that numba unrolls)."""
    return _moves(int(pad.strides[0]), int(pad.strides[1]))


@functools.lru_cache(maxsize=64)
def _moves(sx: int, sy: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    off, step, need = [], [], np.zeros((26, 6), dtype=np.int64)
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
        off.append(d[0] * sx + d[1] * sy + d[2])
        step.append(float(np.sqrt(len(axes))))
    return np.array(off, dtype=np.int64), np.array(step), need


# The 26 moves' (dx, dy, dz), in the order of :func:`moves`.
DIRS = np.array([d for d in itertools.product((-1, 0, 1), repeat=3) if d != (0, 0, 0)], dtype=np.int64)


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
def move_ok(blocked: np.ndarray, u: int, m: int, off: np.ndarray, need: np.ndarray) -> bool:
    """May the search step from the free node ``u`` along move ``m``? (``blocked``: the padded flat grid.)"""
    if blocked[u + off[m]]:
        return False
    for j in range(6):  # noqa: SIM110 (numba compiles the loop, not a generator)
        if blocked[u + need[m, j]]:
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


# The open list: a binary min-heap of (key, node) in two parallel arrays; entries are moved, not swapped,
# while sifting. The searches push key = f − TIE·g, so ties in f go to the larger g (deeper nodes first)
# without a second key to compare: that costs at most TIE·g ≈ 10⁻⁶ cells of optimality on a 256³ grid.
TIE = 1e-9


@njit(cache=True)
def heap_push(hk: np.ndarray, hn: np.ndarray, n: int, key: float, node: int) -> None:
    """Insert into a heap holding ``n`` entries (the caller keeps ``n < len(hk)``, see :func:`heap_grow`)."""
    i = n
    while i > 0:
        p = (i - 1) >> 1
        if hk[p] <= key:
            break
        hk[i], hn[i] = hk[p], hn[p]
        i = p
    hk[i], hn[i] = key, node


@njit(cache=True)
def heap_pop(hk: np.ndarray, hn: np.ndarray, n: int) -> int:
    """Remove the smallest of ``n`` entries and return its node (the heap then holds ``n - 1``)."""
    top = hn[0]
    n -= 1
    key, node = hk[n], hn[n]
    i = 0
    while True:
        c = 2 * i + 1
        if c >= n:
            break
        if c + 1 < n and hk[c + 1] < hk[c]:
            c += 1
        if key <= hk[c]:
            break
        hk[i], hn[i] = hk[c], hn[c]
        i = c
    hk[i], hn[i] = key, node
    return top


@njit(cache=True)
def heap_grow(hk: np.ndarray, hn: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The heap's arrays at twice the capacity (copied element by element: numba's slice assignment
    compiles its broadcasting and error-message machinery, seconds of a cold start, docs/planning.md)."""
    n = len(hk)
    k2, n2 = np.empty(2 * n), np.empty(2 * n, dtype=np.int64)
    for i in range(n):
        k2[i], n2[i] = hk[i], hn[i]
    return k2, n2


@njit(cache=True)
def distance_field(blocked: np.ndarray, g: int, off: np.ndarray, step: np.ndarray) -> np.ndarray:
    """Dijkstra from node ``g`` over the free nodes of a padded flat grid, all 26 moves allowed (no corner
    rule: the distances are then a lower bound for any path that stays in free-or-partly-free cells):
    the 26-connected distance of every node to ``g``, inf where unreachable or blocked."""
    dist = np.full(blocked.size, np.inf)
    done = np.zeros(blocked.size, dtype=np.bool_)
    hk, hn = np.empty(4096), np.empty(4096, dtype=np.int64)
    dist[g] = 0.0
    heap_push(hk, hn, 0, 0.0, g)
    size = 1
    while size > 0:
        u = heap_pop(hk, hn, size)
        size -= 1
        if done[u]:
            continue
        done[u] = True
        du = dist[u]
        for m in range(26):
            v = u + off[m]
            if blocked[v] or done[v]:
                continue
            dv = du + step[m]
            if dv < dist[v]:
                dist[v] = dv
                if size == len(hk):
                    hk, hn = heap_grow(hk, hn)
                heap_push(hk, hn, size, dv, v)
                size += 1
    return dist
