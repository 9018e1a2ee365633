"""Lazy Theta*: any-angle reference planner on the 26-connected grid (``algorithm="theta"``).

Nash, Koenig & Tovey, "Lazy Theta*: Any-angle path planning and path length analysis in 3D", AAAI 2010.
Vertices are cell centres; a path's legs may join any two vertices in line of sight, here the planner's
*strict* check (no point of the leg in the closed cube of an occupied cell), computed exactly between
cell centres by :func:`uavnav.planning.voxel_kernels.centres_visible`, so every returned path passes the
same check as the swarm planners'. Moves between neighbours obey A*'s no-corner-cutting rule
(:mod:`uavnav.planning.gridsearch`).

Theta* gives a vertex ``s'`` reached from ``s`` the parent ``parent(s)`` if that is in line of sight
("path 2"), else ``s`` ("path 1"). Lazy Theta* assumes path 2 when ``s'`` is generated and checks the line
of sight only when ``s'`` is expanded (one check per expansion instead of one per generated neighbour):

    ComputeCost(s, s'):  if g(parent(s)) + c(parent(s), s') < g(s'):
                             parent(s') := parent(s);  g(s') := g(parent(s)) + c(parent(s), s')
    SetVertex(s):        if not LineOfSight(parent(s), s):        (path 1)
                             parent(s) := argmin_{s' ∈ nghbr(s) ∩ closed} g(s') + c(s', s);  g(s) := min

with ``c`` the Euclidean distance and the consistent heuristic ``h(s) = ‖s − goal‖``; the open list is
ordered by ``f = g + h``, ties to larger ``g`` (deterministic).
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
from uavnav.planning.voxel_kernels import centres_visible


@dataclass(frozen=True)
class ThetaResult:
    path: np.ndarray   # (N, 3) int cells, start..goal (the any-angle vertices); empty when no path exists
    reached: bool
    expanded: int      # nodes taken off the open list and expanded
    length: float
    generated: int     # successors whose cost improved (pushes onto the open list)
    sight_checks: int  # line-of-sight tests (one per expansion at most, in SetVertex)


@njit(cache=True)
def _lazy_theta(flat: np.ndarray, strides: np.ndarray, s: int, g: int, off: np.ndarray, dirs: np.ndarray,
                step: np.ndarray, need: np.ndarray, h_weight: float, guide: np.ndarray, r: int,
                gsx: int, gsy: int, go: np.ndarray) -> tuple[np.ndarray, int, int, int, float]:
    n = flat.size
    sx, sy = strides[0], strides[1]
    guided = guide.size > 0
    # A node in guide cell c is at least r · (guide[c] − √3) from the goal (the half diagonals of its own
    # cell and of the goal's): the heuristic is the larger of that and the straight line.
    slack = np.sqrt(3.0)
    # np.empty and np.zeros leave untouched pages unallocated (a 256³ grid is 17 M nodes): a node's g and
    # parent are set when it is first seen. state: 0 unseen, 1 open, 2 closed.
    g_cost = np.empty(n)
    parent = np.empty(n, dtype=np.int64)
    state = np.zeros(n, dtype=np.uint8)
    hk, hn = np.empty(4096), np.empty(4096, dtype=np.int64)
    gx, gy, gz = g // sx, (g % sx) // sy, g % sy
    size, expanded, generated, checks = 0, 0, 0, 0
    g_cost[s], parent[s], state[s] = 0.0, s, 1  # the start is its own parent (line of sight to itself)
    heap_push(hk, hn, size, 0.0, s)
    size += 1
    while size > 0:
        u = heap_pop(hk, hn, size)
        size -= 1
        if state[u] == 2:
            continue
        ux, uy, uz = u // sx, (u % sx) // sy, u % sy
        p = parent[u]
        if p != u:
            # SetVertex: the lazily assumed line of sight from parent(u), else the best closed neighbour.
            checks += 1
            if not centres_visible(flat, sx, sy, p, ux - p // sx, uy - (p % sx) // sy, uz - p % sy):
                best, arg = np.inf, -1
                for m in range(26):
                    v = u + off[m]
                    if state[v] == 2 and move_ok(flat, u, m, off, need):
                        c = g_cost[v] + step[m]
                        if c < best:
                            best, arg = c, v
                parent[u], g_cost[u] = arg, best
        state[u] = 2
        if u == g:
            break
        expanded += 1
        pu = parent[u]
        gp = g_cost[pu]
        # v - parent(u) = (u - parent(u)) + move
        qx, qy, qz = ux - pu // sx, uy - (pu % sx) // sy, uz - pu % sy
        for m in range(26):
            v = u + off[m]
            if state[v] == 2 or not move_ok(flat, u, m, off, need):
                continue
            ex, ey, ez = qx + dirs[m, 0], qy + dirs[m, 1], qz + dirs[m, 2]
            gv = gp + np.sqrt(float(ex * ex + ey * ey + ez * ez))  # path 2, assumed
            if state[v] == 0 or gv < g_cost[v]:
                state[v] = 1
                generated += 1
                g_cost[v] = gv
                parent[v] = pu
                ex, ey, ez = ux + dirs[m, 0] - gx, uy + dirs[m, 1] - gy, uz + dirs[m, 2] - gz
                if size == len(hk):
                    hk, hn = heap_grow(hk, hn)
                h = np.sqrt(float(ex * ex + ey * ey + ez * ez))
                if guided:
                    vx = ux + dirs[m, 0] - 1 + go[0]
                    vy = uy + dirs[m, 1] - 1 + go[1]
                    vz = uz + dirs[m, 2] - 1 + go[2]
                    hc = r * (guide[(vx // r) * gsx + (vy // r) * gsy + vz // r] - slack)
                    if hc > h and hc < np.inf:
                        h = hc
                f = gv + h_weight * h
                heap_push(hk, hn, size, f - TIE * gv, v)
                size += 1
    if state[g] != 2:
        return np.empty(0, dtype=np.int64), expanded, generated, checks, np.inf
    return trace(parent, s, g), expanded, generated, checks, g_cost[g]


def lazy_theta(occ: np.ndarray | Padded, start: np.ndarray, goal: np.ndarray,
               allowed: np.ndarray | None = None, h_weight: float = 1.0,
               guide: tuple[np.ndarray, int, np.ndarray] | None = None) -> ThetaResult:
    """Lazy Theta* from ``start`` to ``goal`` (integer cells) on ``occ`` (True = occupied).

    ``allowed`` (bool, shaped like ``occ``), if given, restricts the search to those cells: the cells
    outside count as occupied for moves and for line of sight (a tube around a coarse route).
    ``h_weight`` > 1 inflates the heuristic (weighted A*'s ε): far fewer expansions, paths up to ε times
    longer; the reference planner (``algorithm="theta"``) uses 1. ``guide`` = (distances, r, offset): a
    coarser grid's distance to the goal of every coarse cell (in coarse cells, no more than the straight
    distance; a coarse cell = r³ cells of ``occ``, whose cell ``c`` lies in coarse cell
    ``(c + offset) // r``; inf where unknown) raises the heuristic where the straight line to the goal is
    blocked: the search goes round obstacles instead of behind them (the hierarchical planners' fine
    searches)."""
    pad = padded(occ)
    off, step, need = moves(pad)
    flat = pad.flat
    if allowed is not None:
        flat = flat | ~np.pad(np.asarray(allowed, dtype=bool), 1, constant_values=False).ravel()
    field, r, go = (np.zeros((0, 0, 0)), 1, np.zeros(3)) if guide is None else guide
    field = np.ascontiguousarray(field, dtype=np.float64)
    nodes, expanded, generated, checks, length = _lazy_theta(
        flat, pad.strides, flat_index(pad, start), flat_index(pad, goal), off, DIRS, step, need,
        float(h_weight), field.ravel(), int(r), field.shape[1] * field.shape[2], field.shape[2],
        np.asarray(go, dtype=np.int64))
    if len(nodes) == 0:
        return ThetaResult(np.empty((0, 3), dtype=np.int64), False, expanded, float("inf"), generated, checks)
    return ThetaResult(unflat(pad, nodes), True, expanded, float(length), generated, checks)
