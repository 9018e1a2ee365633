"""Deterministic 26-connected A* on the occupancy grid: the grid reference planner (``algorithm="astar"``).

Hart, Nilsson & Raphael, "A formal basis for the heuristic determination of minimum cost paths" (1968).
Moves go to any of the 26 neighbours with Euclidean step cost 1, √2 or √3. A diagonal move is allowed
only if every cell of the unit block it crosses is free (no corner cutting), so each move passes the
planner's strict segment check. The heuristic is the 3-D octile distance — the exact cost to go on an
empty 26-connected grid, hence admissible and consistent:

    h = √3·d1 + √2·(d2 − d1) + (d3 − d2),   d1 ≤ d2 ≤ d3 the sorted |Δx|, |Δy|, |Δz|.

Ties in f are broken towards larger g (deeper nodes), so the result is deterministic. ``expanded``
counts the nodes taken off the open list and expanded (each at most once).

:func:`astar_weighted` is the same search with a per-cell cost factor ``w >= 1`` (a step costs its
length times the mean factor of its two cells; the heuristic stays admissible) on an explicit free mask:
the hierarchical planners' coarse route search (:mod:`uavnav.planning.seeded`).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numba import njit

from uavnav.planning.gridsearch import (
    DIRS,
    TIE,
    flat_index,
    heap_grow,
    heap_pop,
    heap_push,
    move_ok,
    moves,
    trace,
    unflat,
)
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
def _search(blocked: np.ndarray, weight: np.ndarray, strides: np.ndarray, s: int, g: int, off: np.ndarray,
            dirs: np.ndarray, step: np.ndarray, need: np.ndarray) -> tuple[np.ndarray, int, int, float]:
    n = blocked.size
    # np.empty and np.zeros leave untouched pages unallocated (a 256³ grid is 17 M nodes): a node's g and
    # parent are set when it is first seen. state: 0 unseen, 1 open, 2 closed.
    g_cost = np.empty(n)
    parent = np.empty(n, dtype=np.int64)
    state = np.zeros(n, dtype=np.uint8)
    weighted = weight.size > 0
    sx, sy = strides[0], strides[1]
    gx, gy, gz = g // sx, (g % sx) // sy, g % sy
    hk, hn = np.empty(4096), np.empty(4096, dtype=np.int64)
    size = 0
    g_cost[s], parent[s], state[s] = 0.0, -1, 1
    heap_push(hk, hn, size, 0.0, s)
    size += 1
    expanded = 0
    generated = 0
    while size > 0:
        u = heap_pop(hk, hn, size)
        size -= 1
        if state[u] == 2:
            continue
        state[u] = 2
        if u == g:
            break
        expanded += 1
        gu = g_cost[u]
        ux, uy, uz = u // sx - gx, (u % sx) // sy - gy, u % sy - gz
        for m in range(26):
            v = u + off[m]
            if state[v] == 2 or not move_ok(blocked, u, m, off, need):
                continue
            c = step[m] * (0.5 * (weight[u] + weight[v]) if weighted else 1.0)
            gv = gu + c
            if state[v] == 0 or gv < g_cost[v]:
                state[v] = 1
                generated += 1
                g_cost[v] = gv
                parent[v] = u
                d0, d1, d2 = abs(ux + dirs[m, 0]), abs(uy + dirs[m, 1]), abs(uz + dirs[m, 2])
                lo = min(d0, d1, d2)
                hi = max(d0, d1, d2)
                mid = d0 + d1 + d2 - lo - hi
                h = 1.7320508075688772 * lo + 1.4142135623730951 * (mid - lo) + (hi - mid)
                if size == len(hk):
                    hk, hn = heap_grow(hk, hn)
                heap_push(hk, hn, size, gv + h - TIE * gv, v)
                size += 1
    if state[g] != 2:
        return np.empty(0, dtype=np.int64), expanded, generated, np.inf
    return trace(parent, s, g), expanded, generated, g_cost[g]


def _run(pad: Padded, blocked: np.ndarray, weight: np.ndarray, start: np.ndarray,
         goal: np.ndarray) -> AStarResult:
    off, step, need = moves(pad)
    nodes, expanded, generated, cost = _search(blocked, weight, pad.strides, flat_index(pad, start),
                                               flat_index(pad, goal), off, DIRS, step, need)
    if len(nodes) == 0:
        return AStarResult(np.empty((0, 3), dtype=np.int64), False, expanded, float("inf"), generated)
    return AStarResult(unflat(pad, nodes), True, expanded, float(cost), generated)


def astar(occ: np.ndarray | Padded, start: np.ndarray, goal: np.ndarray) -> AStarResult:
    """Shortest 26-connected, corner-cut-free path from ``start`` to ``goal`` (integer cells)."""
    pad = padded(occ)
    return _run(pad, pad.flat, np.zeros(0), np.asarray(start), np.asarray(goal))


def astar_weighted(occ: np.ndarray | Padded, start: np.ndarray, goal: np.ndarray, weight: np.ndarray,
                   allowed: np.ndarray | None = None) -> AStarResult:
    """A* where a step costs its length times the mean of ``weight`` (shaped like ``occ``, >= 1) at its two
    cells; only cells that are free and ``allowed`` (a bool array like ``occ``, default all) are used.
    ``length`` is then the weighted cost."""
    pad = padded(occ)
    blocked = pad.flat
    if allowed is not None:
        blocked = blocked | ~np.pad(np.asarray(allowed, dtype=bool), 1, constant_values=False).ravel()
    w = np.pad(np.asarray(weight, dtype=float), 1, constant_values=1.0).ravel()
    return _run(pad, blocked, w, np.asarray(start), np.asarray(goal))
