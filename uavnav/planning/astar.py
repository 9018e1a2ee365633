"""Deterministic 26-connected A* on the occupancy grid: the reference planner (``algorithm="astar"``).

Hart, Nilsson & Raphael, "A formal basis for the heuristic determination of minimum cost paths" (1968).
Moves go to any of the 26 neighbours with Euclidean step cost 1, √2 or √3. A diagonal move is allowed
only if every cell of the unit block it crosses is free (no corner cutting), so each move passes the
planner's strict segment check. The heuristic is the 3-D octile distance — the exact cost to go on an
empty 26-connected grid, hence admissible and consistent:

    h = √3·d1 + √2·(d2 − d1) + (d3 − d2),   d1 ≤ d2 ≤ d3 the sorted |Δx|, |Δy|, |Δz|.

Ties in f are broken towards larger g (deeper nodes), then by insertion order, so the result is
deterministic. ``expanded`` counts the nodes taken off the open list and expanded (each at most once).
"""

from __future__ import annotations

import heapq
import itertools
from dataclasses import dataclass

import numpy as np

_SQ2 = np.sqrt(2.0)
_SQ3 = np.sqrt(3.0)


@dataclass(frozen=True)
class AStarResult:
    path: np.ndarray   # (N, 3) int cells, start..goal; empty when no path exists
    reached: bool
    expanded: int
    length: float
    generated: int = 0   # successors whose cost was computed and pushed onto the open list


def _moves() -> list[tuple[tuple[int, int, int], float, list[tuple[int, int, int]]]]:
    """(offset, step cost, cells of the crossed unit block that must be free besides the target)."""
    out = []
    for d in itertools.product((-1, 0, 1), repeat=3):
        if d == (0, 0, 0):
            continue
        axes = [i for i in range(3) if d[i]]
        need = []
        for sub in itertools.product((0, 1), repeat=len(axes)):
            if all(sub) or not any(sub):
                continue
            c = [0, 0, 0]
            for ax, on in zip(axes, sub, strict=True):
                c[ax] = d[ax] if on else 0
            need.append(tuple(c))
        out.append((d, (1.0, _SQ2, _SQ3)[len(axes) - 1], need))
    return out


_MOVES = _moves()


def octile(a: np.ndarray, b: np.ndarray) -> float:
    d = np.sort(np.abs(np.asarray(b, dtype=float) - np.asarray(a, dtype=float)))
    return float(_SQ3 * d[0] + _SQ2 * (d[1] - d[0]) + (d[2] - d[1]))


def astar(occ: np.ndarray, start: np.ndarray, goal: np.ndarray) -> AStarResult:
    """Shortest 26-connected, corner-cut-free path from ``start`` to ``goal`` (integer cells)."""
    # Pad with an occupied border so neighbours never leave the array.
    pad = np.pad(np.asarray(occ, dtype=bool), 1, constant_values=True)
    free = ~pad.ravel()
    sy, sz = pad.shape[1] * pad.shape[2], pad.shape[2]
    flat = lambda c: (int(c[0]) + 1) * sy + (int(c[1]) + 1) * sz + (int(c[2]) + 1)  # noqa: E731
    moves = [(d[0] * sy + d[1] * sz + d[2], cost, [n[0] * sy + n[1] * sz + n[2] for n in need])
             for d, cost, need in _MOVES]
    s, g = flat(start), flat(goal)
    gx, gy, gz = (int(v) + 1 for v in goal)
    g_cost = {s: 0.0}
    parent = {s: -1}
    closed: set[int] = set()
    counter = itertools.count()
    open_heap = [(octile(start, goal), 0.0, next(counter), s)]
    expanded = 0
    generated = 0
    while open_heap:
        u = heapq.heappop(open_heap)[3]
        if u in closed:
            continue
        closed.add(u)
        if u == g:
            break
        expanded += 1
        gu = g_cost[u]
        for off, step, need in moves:
            v = u + off
            if not free[v] or v in closed:
                continue
            if need and not all(free[u + n] for n in need):
                continue
            gv = gu + step
            if gv < g_cost.get(v, np.inf):
                generated += 1
                g_cost[v] = gv
                parent[v] = u
                vx, rem = divmod(v, sy)
                vy, vz = divmod(rem, sz)
                d = sorted((abs(vx - gx), abs(vy - gy), abs(vz - gz)))
                h = _SQ3 * d[0] + _SQ2 * (d[1] - d[0]) + (d[2] - d[1])
                heapq.heappush(open_heap, (gv + h, -gv, next(counter), v))
    if g not in closed:
        return AStarResult(np.empty((0, 3), dtype=np.int64), False, expanded, float("inf"), generated)
    cells = []
    u = g
    while u != -1:
        x, rem = divmod(u, sy)
        y, z = divmod(rem, sz)
        cells.append((x - 1, y - 1, z - 1))
        u = parent[u]
    path = np.array(cells[::-1], dtype=np.int64)
    return AStarResult(path, True, expanded, g_cost[g], generated)
