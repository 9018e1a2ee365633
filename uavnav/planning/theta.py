"""Lazy Theta*: any-angle reference planner on the 26-connected grid (``algorithm="theta"``).

Nash, Koenig & Tovey, "Lazy Theta*: Any-angle path planning and path length analysis in 3D", AAAI 2010.
Vertices are cell centres; a path's legs may join any two vertices in line of sight, here the planner's
*strict* check (:func:`uavnav.planning.voxel_kernels.segment_blocked`: no point of the leg in the closed
cube of an occupied cell), so every returned path passes the same check as the swarm planners'. Moves
between neighbours obey A*'s no-corner-cutting rule (:mod:`uavnav.planning.gridsearch`).

Theta* gives a vertex ``s'`` reached from ``s`` the parent ``parent(s)`` if that is in line of sight
("path 2"), else ``s`` ("path 1"). Lazy Theta* assumes path 2 when ``s'`` is generated and checks the line
of sight only when ``s'`` is expanded (one check per expansion instead of one per generated neighbour):

    ComputeCost(s, s'):  if g(parent(s)) + c(parent(s), s') < g(s'):
                             parent(s') := parent(s);  g(s') := g(parent(s)) + c(parent(s), s')
    SetVertex(s):        if not LineOfSight(parent(s), s):        (path 1)
                             parent(s) := argmin_{s' ∈ nghbr(s) ∩ closed} g(s') + c(s', s);  g(s) := min

with ``c`` the Euclidean distance and the consistent heuristic ``h(s) = ‖s − goal‖``; the open list is
ordered by ``f = g + h``, ties to larger ``g``, then insertion order (deterministic).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numba import njit

from uavnav.planning.gridsearch import flat_index, heap_pop, heap_push, move_ok, moves, unflat
from uavnav.planning.traversal import Padded, padded
from uavnav.planning.voxel_kernels import segment_blocked


@dataclass(frozen=True)
class ThetaResult:
    path: np.ndarray   # (N, 3) int cells, start..goal (the any-angle vertices); empty when no path exists
    reached: bool
    expanded: int      # nodes taken off the open list and expanded
    length: float
    generated: int     # successors whose cost improved (pushes onto the open list)
    sight_checks: int  # line-of-sight tests (one per expansion at most, in SetVertex)


@njit(cache=True)
def _centre(u: int, strides: np.ndarray, out: np.ndarray) -> None:
    out[0] = u // strides[0] - 1
    out[1] = (u % strides[0]) // strides[1] - 1
    out[2] = u % strides[1] - 1


@njit(cache=True)
def _dist(pos: np.ndarray, u: int, v: int) -> float:
    dx, dy, dz = pos[u, 0] - pos[v, 0], pos[u, 1] - pos[v, 1], pos[u, 2] - pos[v, 2]
    return np.sqrt(dx * dx + dy * dy + dz * dz)


@njit(cache=True)
def _lazy_theta(flat: np.ndarray, strides: np.ndarray, shape: np.ndarray, s: int, g: int, off: np.ndarray,
                need: np.ndarray, n_need: np.ndarray) -> tuple[np.ndarray, int, int, int, float]:
    n = flat.size
    free = ~flat
    g_cost = np.full(n, np.inf)
    parent = np.full(n, -1, dtype=np.int64)
    closed = np.zeros(n, dtype=np.bool_)
    pos = np.empty((n, 3))  # cell centre of every node touched (filled lazily)
    seen = np.zeros(n, dtype=np.bool_)
    goal = np.empty(3)
    _centre(g, strides, goal)
    heap = np.empty((1024, 4))
    size, counter, expanded, generated, checks = 0, 0, 0, 0, 0
    _centre(s, strides, pos[s])
    seen[s] = True
    g_cost[s] = 0.0
    parent[s] = s
    heap = heap_push(heap, size, 0.0, 0.0, 0.0, s)
    size += 1
    while size > 0:
        size = heap_pop(heap, size)
        u = int(heap[size, 3])
        if closed[u]:
            continue
        p = parent[u]
        if p != u:
            # SetVertex: the lazily assumed line of sight from parent(u), else the best closed neighbour.
            checks += 1
            if segment_blocked(flat, strides, shape, pos[p], pos[u]):
                best, arg = np.inf, -1
                for m in range(26):
                    v = u + off[m]
                    if closed[v] and move_ok(free, u, m, off, need, n_need):
                        c = g_cost[v] + _dist(pos, u, v)
                        if c < best:
                            best, arg = c, v
                parent[u], g_cost[u] = arg, best
        closed[u] = True
        if u == g:
            break
        expanded += 1
        pu = parent[u]
        gp = g_cost[pu]
        for m in range(26):
            v = u + off[m]
            if closed[v] or not move_ok(free, u, m, off, need, n_need):
                continue
            if not seen[v]:
                _centre(v, strides, pos[v])
                seen[v] = True
            gv = gp + _dist(pos, v, pu)  # path 2, assumed
            if gv < g_cost[v]:
                generated += 1
                g_cost[v] = gv
                parent[v] = pu
                ex, ey, ez = pos[v, 0] - goal[0], pos[v, 1] - goal[1], pos[v, 2] - goal[2]
                counter += 1
                f = gv + np.sqrt(ex * ex + ey * ey + ez * ez)
                heap = heap_push(heap, size, f, -gv, float(counter), v)
                size += 1
    if not closed[g]:
        return np.empty(0, dtype=np.int64), expanded, generated, checks, np.inf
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
    return out, expanded, generated, checks, g_cost[g]


def lazy_theta(occ: np.ndarray | Padded, start: np.ndarray, goal: np.ndarray) -> ThetaResult:
    """Lazy Theta* from ``start`` to ``goal`` (integer cells) on ``occ`` (True = occupied)."""
    pad = padded(occ)
    off, _, need, n_need = moves(pad)
    nodes, expanded, generated, checks, length = _lazy_theta(
        pad.flat, pad.strides, pad.shape, flat_index(pad, start), flat_index(pad, goal), off, need, n_need)
    if len(nodes) == 0:
        return ThetaResult(np.empty((0, 3), dtype=np.int64), False, expanded, float("inf"), generated, checks)
    return ThetaResult(unflat(pad, nodes), True, expanded, float(length), generated, checks)
