"""Deterministic 26-connected A* on the occupancy grid: the grid reference planner (``algorithm="astar"``).

Hart, Nilsson & Raphael, "A formal basis for the heuristic determination of minimum cost paths" (1968).
Moves go to any of the 26 neighbours with Euclidean step cost 1, √2 or √3. A diagonal move is allowed
only if every cell of the unit block it crosses is free (no corner cutting), so each move passes the
planner's strict segment check. The heuristic is the 3-D octile distance — the exact cost to go on an
empty 26-connected grid, hence admissible and consistent:

    h = √3·d1 + √2·(d2 − d1) + (d3 − d2),   d1 ≤ d2 ≤ d3 the sorted |Δx|, |Δy|, |Δz|.

Ties in f are broken towards larger g (deeper nodes), then by insertion order, so the result is
deterministic. ``expanded`` counts the nodes taken off the open list and expanded (each at most once).

:func:`astar_weighted` is the same search with a per-cell cost factor ``w >= 1`` (a step costs its
length times the mean factor of its two cells; the heuristic stays admissible) on an explicit free mask:
the hierarchical planners' coarse route search (:mod:`uavnav.planning.seeds`).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numba import njit

from uavnav.planning.gridsearch import flat_index, heap_pop, heap_push, move_ok, moves, trace, unflat
from uavnav.planning.traversal import Padded, padded

_SQ2 = np.sqrt(2.0)
_SQ3 = np.sqrt(3.0)


@dataclass(frozen=True)
class AStarResult:
    path: np.ndarray   # (N, 3) int cells, start..goal; empty when no path exists
    reached: bool
    expanded: int
    length: float
    generated: int = 0   # successors whose cost was computed and pushed onto the open list


def octile(a: np.ndarray, b: np.ndarray) -> float:
    d = np.sort(np.abs(np.asarray(b, dtype=float) - np.asarray(a, dtype=float)))
    return float(_SQ3 * d[0] + _SQ2 * (d[1] - d[0]) + (d[2] - d[1]))


@njit(cache=True)
def _search(free: np.ndarray, weight: np.ndarray, strides: np.ndarray, s: int, g: int, off: np.ndarray,
            step: np.ndarray, need: np.ndarray, n_need: np.ndarray) -> tuple[np.ndarray, int, int, float]:
    n = free.size
    # np.zeros and np.empty leave untouched pages unallocated (a 256³ grid is 17 M nodes); a node's g and
    # parent are set when it is first seen.
    g_cost = np.empty(n)
    parent = np.empty(n, dtype=np.int64)
    seen = np.zeros(n, dtype=np.bool_)
    closed = np.zeros(n, dtype=np.bool_)
    weighted = weight.size > 0
    sx, sy = strides[0], strides[1]
    gx, gy, gz = g // sx, (g % sx) // sy, g % sy
    heap = np.empty((1024, 4))
    size = 0
    counter = 0
    g_cost[s] = 0.0
    seen[s] = True
    parent[s] = -1
    heap = heap_push(heap, size, 0.0, 0.0, 0.0, s)
    size += 1
    expanded = 0
    generated = 0
    while size > 0:
        size = heap_pop(heap, size)
        u = int(heap[size, 3])
        if closed[u]:
            continue
        closed[u] = True
        if u == g:
            break
        expanded += 1
        gu = g_cost[u]
        for m in range(26):
            v = u + off[m]
            if closed[v] or not move_ok(free, u, m, off, need, n_need):
                continue
            c = step[m] * (0.5 * (weight[u] + weight[v]) if weighted else 1.0)
            gv = gu + c
            if not seen[v]:
                seen[v] = True
                g_cost[v] = np.inf
            if gv < g_cost[v]:
                generated += 1
                g_cost[v] = gv
                parent[v] = u
                d0 = abs(v // sx - gx)
                d1 = abs((v % sx) // sy - gy)
                d2 = abs(v % sy - gz)
                lo = min(d0, d1, d2)
                hi = max(d0, d1, d2)
                mid = d0 + d1 + d2 - lo - hi
                h = 1.7320508075688772 * lo + 1.4142135623730951 * (mid - lo) + (hi - mid)
                counter += 1
                heap = heap_push(heap, size, gv + h, -gv, float(counter), v)
                size += 1
    if not closed[g]:
        return np.empty(0, dtype=np.int64), expanded, generated, np.inf
    return trace(parent, s, g), expanded, generated, g_cost[g]


def _run(pad: Padded, free: np.ndarray, weight: np.ndarray, start: np.ndarray,
         goal: np.ndarray) -> AStarResult:
    off, step, need, n_need = moves(pad)
    nodes, expanded, generated, cost = _search(free, weight, pad.strides, flat_index(pad, start),
                                               flat_index(pad, goal), off, step, need, n_need)
    if len(nodes) == 0:
        return AStarResult(np.empty((0, 3), dtype=np.int64), False, expanded, float("inf"), generated)
    return AStarResult(unflat(pad, nodes), True, expanded, float(cost), generated)


def astar(occ: np.ndarray | Padded, start: np.ndarray, goal: np.ndarray) -> AStarResult:
    """Shortest 26-connected, corner-cut-free path from ``start`` to ``goal`` (integer cells)."""
    pad = padded(occ)
    return _run(pad, ~pad.flat, np.zeros(0), np.asarray(start), np.asarray(goal))


def astar_weighted(occ: np.ndarray | Padded, start: np.ndarray, goal: np.ndarray, weight: np.ndarray,
                   allowed: np.ndarray | None = None) -> AStarResult:
    """A* where a step costs its length times the mean of ``weight`` (shaped like ``occ``, >= 1) at its two
    cells; only cells that are free and ``allowed`` (a bool array like ``occ``, default all) are used.
    ``length`` is then the weighted cost."""
    pad = padded(occ)
    free = ~pad.flat
    if allowed is not None:
        free &= np.pad(np.asarray(allowed, dtype=bool), 1, constant_values=False).ravel()
    w = np.pad(np.asarray(weight, dtype=float), 1, constant_values=1.0).ravel()
    return _run(pad, free, w, np.asarray(start), np.asarray(goal))
