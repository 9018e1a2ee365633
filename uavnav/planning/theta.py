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

from uavnav.planning.gridsearch import flat_index, heap_pop, heap_push, move_ok, moves, trace, unflat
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
def _dist(strides: np.ndarray, u: int, v: int) -> float:
    dx = u // strides[0] - v // strides[0]
    dy = (u % strides[0]) // strides[1] - (v % strides[0]) // strides[1]
    dz = u % strides[1] - v % strides[1]
    return np.sqrt(float(dx * dx + dy * dy + dz * dz))


@njit(cache=True)
def _lazy_theta(flat: np.ndarray, strides: np.ndarray, shape: np.ndarray, s: int, g: int, off: np.ndarray,
                need: np.ndarray, n_need: np.ndarray,
                h_weight: float) -> tuple[np.ndarray, int, int, int, float]:
    n = flat.size
    free = ~flat
    # np.zeros and np.empty leave untouched pages unallocated (a 256³ grid is 17 M nodes); a node's g and
    # parent are set when it is first seen.
    g_cost = np.empty(n)
    parent = np.empty(n, dtype=np.int64)
    seen = np.zeros(n, dtype=np.bool_)
    closed = np.zeros(n, dtype=np.bool_)
    goal = np.empty(3)
    _centre(g, strides, goal)
    pa = np.empty(3)
    pb = np.empty(3)
    pv = np.empty(3)
    heap = np.empty((1024, 4))
    size, counter, expanded, generated, checks = 0, 0, 0, 0, 0
    g_cost[s] = 0.0
    seen[s] = True
    parent[s] = s  # the start is its own parent (line of sight to itself)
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
            _centre(p, strides, pa)
            _centre(u, strides, pb)
            if segment_blocked(flat, strides, shape, pa, pb):
                best, arg = np.inf, -1
                for m in range(26):
                    v = u + off[m]
                    if closed[v] and move_ok(free, u, m, off, need, n_need):
                        c = g_cost[v] + _dist(strides, u, v)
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
            gv = gp + _dist(strides, v, pu)  # path 2, assumed
            if not seen[v]:
                seen[v] = True
                g_cost[v] = np.inf
            if gv < g_cost[v]:
                generated += 1
                g_cost[v] = gv
                parent[v] = pu
                _centre(v, strides, pv)
                ex, ey, ez = pv[0] - goal[0], pv[1] - goal[1], pv[2] - goal[2]
                counter += 1
                f = gv + h_weight * np.sqrt(ex * ex + ey * ey + ez * ez)
                heap = heap_push(heap, size, f, -gv, float(counter), v)
                size += 1
    if not closed[g]:
        return np.empty(0, dtype=np.int64), expanded, generated, checks, np.inf
    return trace(parent, s, g), expanded, generated, checks, g_cost[g]


def lazy_theta(occ: np.ndarray | Padded, start: np.ndarray, goal: np.ndarray,
               allowed: np.ndarray | None = None, h_weight: float = 1.0) -> ThetaResult:
    """Lazy Theta* from ``start`` to ``goal`` (integer cells) on ``occ`` (True = occupied).

    ``allowed`` (bool, shaped like ``occ``), if given, restricts the search to those cells: the cells
    outside count as occupied for moves and for line of sight (a tube around a coarse route).
    ``h_weight`` > 1 inflates the heuristic (weighted A*'s ε): far fewer expansions, paths up to ε times
    longer; the reference planner (``algorithm="theta"``) uses 1."""
    pad = padded(occ)
    off, _, need, n_need = moves(pad)
    flat = pad.flat
    if allowed is not None:
        flat = flat | ~np.pad(np.asarray(allowed, dtype=bool), 1, constant_values=False).ravel()
    nodes, expanded, generated, checks, length = _lazy_theta(
        flat, pad.strides, pad.shape, flat_index(pad, start), flat_index(pad, goal), off, need, n_need,
        float(h_weight))
    if len(nodes) == 0:
        return ThetaResult(np.empty((0, 3), dtype=np.int64), False, expanded, float("inf"), generated, checks)
    return ThetaResult(unflat(pad, nodes), True, expanded, float(length), generated, checks)
