"""The hierarchical planner (``hgso``, ``hiwo``, ``hbbo``; ``SwarmParams.pyramid="routes"``) in one file:
:func:`plan_seeded`. docs/planning.md ("Hierarchical planners") has the measured behaviour.

1. **Free straight line**: returned at once, the optimum of the paper's cost; no swarm runs.
2. **Coarse level.** Level ``L`` of the pyramid (a coarse cell is ``f = 2^L`` fine cells per axis; the
   top keeps >= ``top_size`` cells per axis) stores the *occupied fraction* ``d`` of each coarse cell.
   A* on it (:func:`~uavnav.planning.astar.astar_weighted`) charges a step its length times
   ``1 + λ·d`` (mean of its two cells), so routes prefer sparse space without calling cluttered but
   passable space blocked; a coarse cell that is entirely occupied is blocked.
3. **Homotopy classes.** After each route its cells (and their neighbours) cost ``1 + penalty`` times
   more and the search is repeated: the next route goes round the other side of whatever the first
   passed, unless that is much longer (routes costing more than ``max_detour`` × the first are dropped).
4. **Refinement, bounded by the coarse corridor.** Each route's cells, dilated by ``tube`` cells, become
   the cells a Lazy Theta* (:mod:`uavnav.planning.theta`) may use on the next finer level kept (each
   level is 4× finer than the last, down to level 0), run on the box that holds them and guided by the
   coarse level's distance to the goal (ε = ``h_weight``). On level 0 the result passes the strict
   check. If a tube holds no path it is widened; the last resort is Lazy Theta* on the whole grid.
5. **The swarm decides** among the seeds (pulled taut first) by the paper's exact cost, starting from
   them; the cheapest strictly free path it evaluates is kept, and pulled taut if it changed.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import numpy as np

from uavnav.planning.astar import astar_weighted
from uavnav.planning.cost import CostWeights, PathCost
from uavnav.planning.gridsearch import distance_field, flat_index, moves
from uavnav.planning.optim.base import IterState, Optimizer
from uavnav.planning.problem import Corridor, PlanProblem
from uavnav.planning.shortcut import finish
from uavnav.planning.swarm import SwarmOutcome, SwarmParams, SwarmReport, full_paths
from uavnav.planning.theta import ThetaResult, lazy_theta
from uavnav.planning.traversal import Padded, path_is_free, segments_blocked
from uavnav.planning.voxel_kernels import crossings


@dataclass(frozen=True)
class SeedParams:
    top_size: int = 8          # the coarse level keeps at least this many cells per axis
    routes: int = 3            # homotopy classes tried
    density_weight: float = 4.0  # λ: a step through a half-full coarse cell costs 1 + λ/2 per cell
    penalty: float = 3.0       # cost factor added to a found route's cells before the next search
    max_detour: float = 1.5    # drop routes costing more than this × the first (coarse weighted cost)
    tube: int = 2              # cells either side of a route a finer search may use (on the route's level)
    h_weight: float = 1.1      # ε of the refining Lazy Theta* (the tube and the tightening keep the length)


@dataclass(frozen=True)
class Seeds:
    paths: tuple[np.ndarray, ...]  # level-0 float paths, start..goal, each strictly free
    coarse_factor: int
    expanded: int                  # nodes expanded by all the searches


def _fraction(occ: np.ndarray, f: int) -> np.ndarray:
    """Occupied fraction of every f×f×f block (the grid padded with free cells to a multiple of f).
    Summed by halving each axis in turn in small integers (much faster than a float mean on 256³)."""
    pad = [(0, (-s) % f) for s in occ.shape]
    o = np.pad(occ, pad, constant_values=False) if any(p for _, p in pad) else occ
    counts = o.view(np.uint8).astype(np.uint32) if f > 4 else o.view(np.uint8)
    k = 1
    while k < f:
        counts = counts[0::2] + counts[1::2]
        counts = counts[:, 0::2] + counts[:, 1::2]
        counts = counts[:, :, 0::2] + counts[:, :, 1::2]
        k *= 2
    return counts / float(f**3)


def _full_blocks(occ: np.ndarray, f: int) -> np.ndarray:
    """Which f×f×f blocks are entirely occupied (the grid padded with free cells to a multiple of f): the
    halves of every axis and-ed in turn (bool operations, cheaper than counting)."""
    pad = [(0, (-s) % f) for s in occ.shape]
    o = np.pad(occ, pad, constant_values=False) if any(p for _, p in pad) else occ
    k = 1
    while k < f:
        o = o[0::2] & o[1::2]
        o = o[:, 0::2] & o[:, 1::2]
        o = o[:, :, 0::2] & o[:, :, 1::2]
        k *= 2
    return o


def _expand(mask: np.ndarray, f: int, shape: tuple[int, ...]) -> np.ndarray:
    """A coarse mask at factor ``f`` as a mask on a grid ``shape`` (each coarse cell -> its f³ cells)."""
    fine = np.repeat(np.repeat(np.repeat(mask, f, axis=0), f, axis=1), f, axis=2)
    return fine[: shape[0], : shape[1], : shape[2]]


def _route_mask(cells: np.ndarray, shape: tuple[int, ...], radius: int) -> np.ndarray:
    """The cells within ``radius`` (per axis) of a route's cells: the dilation by a cube, done as
    ``radius`` one-cell shifts per axis (the cube is separable)."""
    mask = np.zeros(shape, dtype=bool)
    mask[tuple(np.asarray(cells, dtype=np.int64).T)] = True
    for ax in range(3):
        for _ in range(radius):
            lo = [slice(None)] * 3
            hi = [slice(None)] * 3
            lo[ax], hi[ax] = slice(None, -1), slice(1, None)
            grown = mask.copy()
            grown[tuple(lo)] |= mask[tuple(hi)]
            grown[tuple(hi)] |= mask[tuple(lo)]
            mask = grown
    return mask


def coarse_factor(shape: tuple[int, ...], top_size: int) -> int:
    f = 1
    while min(shape) // (2 * f) >= top_size:
        f *= 2
    return f


def find_seeds(pad: Padded, start: np.ndarray, goal: np.ndarray, params: SeedParams) -> Seeds:
    """Up to ``params.routes`` strictly free level-0 paths from different homotopy classes."""
    occ = np.asarray(pad.occ, dtype=bool)
    shape = occ.shape
    f = coarse_factor(shape, params.top_size)
    expanded = 0
    if f == 1:
        res = lazy_theta(pad, start, goal)
        paths = (res.path.astype(float),) if res.reached else ()
        return Seeds(paths, 1, res.expanded)
    dens = _fraction(occ, f)
    cs, cg = start // f, goal // f
    blocked = dens >= 1.0 - 1e-9
    blocked[tuple(cs)] = blocked[tuple(cg)] = False
    weight = 1.0 + params.density_weight * dens
    routes: list[np.ndarray] = []
    first_cost = np.inf
    for _ in range(params.routes):
        res = astar_weighted(blocked, cs, cg, weight)
        expanded += res.expanded
        if not res.reached or res.length > params.max_detour * first_cost:
            break
        first_cost = min(first_cost, res.length)
        routes.append(res.path)
        weight = weight + params.penalty * _route_mask(res.path, dens.shape, 1) * weight
    paths = []
    blocked_at = {f: dens >= 1.0 - 1e-9}  # the same as _full_blocks(occ, f)
    # The top level's distance to the goal guides every finer search. A 26-connected distance is at most
    # 1.128 times the straight one (direction ≈ (1, 2, 3)): divided by that it stays below the any-angle
    # distance.
    cpad = Padded(blocked)
    off, step, _ = moves(cpad)
    field = distance_field(cpad.flat, flat_index(cpad, cg), off, step)
    field = field.reshape(tuple(cpad.shape + 2))[1:-1, 1:-1, 1:-1] / 1.13
    for route in routes:
        path, n = _refine(occ, start, goal, route, f, params, blocked_at, field, params.tube)
        expanded += n
        if path is not None and not any(len(p) == len(path) and np.allclose(p, path) for p in paths):
            paths.append(path)
    if not paths:
        res = lazy_theta(pad, start, goal)
        expanded += res.expanded
        if res.reached:
            paths.append(res.path.astype(float))
    return Seeds(tuple(paths), f, expanded)


def _blocked(occ: np.ndarray, f: int, start: np.ndarray, goal: np.ndarray,
             blocked_at: dict[int, np.ndarray]) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The grid at factor f (a cell blocked when all its f³ cells are occupied; start's and goal's cells
    free), and start and goal on it."""
    if f == 1:
        return occ, start, goal
    if f not in blocked_at:
        blocked_at[f] = _full_blocks(occ, f)
    grid = blocked_at[f].copy()
    s, g = start // f, goal // f
    grid[tuple(s)] = grid[tuple(g)] = False
    return grid, s, g


def _refine(occ: np.ndarray, start: np.ndarray, goal: np.ndarray, route: np.ndarray, f: int,
            params: SeedParams, blocked_at: dict[int, np.ndarray], field: np.ndarray,
            tube: int) -> tuple[np.ndarray | None, int]:
    """A coarse route (cells at factor f) -> a level-0 path through its tube, via factor f/4, f/16, ...;
    every search guided by ``field``, the coarse level's distance to the goal."""
    expanded = 0
    cells, level_f = route, f
    while level_f > 1:
        finer = max(1, level_f // 4)
        grid, s, g = _blocked(occ, finer, start, goal, blocked_at)
        tube_cells = _route_mask(cells, blocked_at[level_f].shape, tube)
        res = _tube_theta(grid, tube_cells, level_f // finer, s, g, params.h_weight, (field, f // finer))
        expanded += res.expanded
        if not res.reached:
            if tube < 4:
                return _refine(occ, start, goal, route, f, params, blocked_at, field, max(1, 2 * tube))
            return None, expanded
        # The any-angle path's legs, as the cells they pass at this level, are the next route.
        cells, level_f = _leg_cells(res.path), finer
        if finer == 1:
            return res.path.astype(float), expanded
    return None, expanded


def _tube_theta(grid: np.ndarray, tube: np.ndarray, r: int, s: np.ndarray, g: np.ndarray, eps: float,
                guide: tuple[np.ndarray, int]) -> ThetaResult:
    """Lazy Theta* on ``grid`` from s to g through the cells under the coarse cells ``tube`` (a coarse
    cell is r³ cells of ``grid``): the coarse level bounds the search. It runs on the box that holds the
    tube (its arrays are the box's, not the grid's); ``guide`` = (the top level's distance to the goal,
    a top cell in cells of ``grid``)."""
    proj = [tube.any(axis=ax) for ax in ((1, 2), (0, 2), (0, 1))]
    clo = np.array([int(np.argmax(p)) for p in proj])
    chi = np.array([len(p) - int(np.argmax(p[::-1])) for p in proj])
    lo = clo * r
    hi = np.minimum(chi * r, grid.shape)
    box = tuple(slice(a, b) for a, b in zip(lo, hi, strict=True))
    allowed = _expand(tube[tuple(slice(a, b) for a, b in zip(clo, chi, strict=True))], r, tuple(hi - lo))
    res = lazy_theta(grid[box] | ~allowed, s - lo, g - lo, h_weight=eps, guide=(*guide, lo))
    return dataclasses.replace(res, path=res.path + lo) if res.reached else res


def _leg_cells(path: np.ndarray) -> np.ndarray:
    """The cells within half a cell of an integer polyline's legs (sampled every quarter cell)."""
    path = np.asarray(path, dtype=float)
    if len(path) < 2:
        return path.astype(np.int64)
    a, d = path[:-1], np.diff(path, axis=0)
    n = np.maximum(1, np.ceil(4 * np.linalg.norm(d, axis=1)).astype(np.int64))
    leg = np.repeat(np.arange(len(n)), n)
    t = (np.arange(n.sum()) - np.repeat(np.cumsum(n) - n, n) + 1) / np.repeat(n, n)
    pts = np.concatenate([path[:1], a[leg] + t[:, None] * d[leg]])
    cells = np.floor(pts + 0.5).astype(np.int64)
    lo = cells.min(axis=0)
    span = cells.max(axis=0) - lo + 1
    key = np.unique(((cells[:, 0] - lo[0]) * span[1] + cells[:, 1] - lo[1]) * span[2] + cells[:, 2] - lo[2])
    return np.stack([key // (span[1] * span[2]) + lo[0], key // span[2] % span[1] + lo[1],
                     key % span[2] + lo[2]], axis=1)


def _resample(path: np.ndarray, k: int) -> np.ndarray:
    """K interior points on the polyline: its own interior vertices, plus points on its longest legs
    (the same polyline) until there are K."""
    pts = [p for p in np.asarray(path, dtype=float)]
    while len(pts) - 2 < k:
        legs = [np.linalg.norm(pts[i + 1] - pts[i]) for i in range(len(pts) - 1)]
        i = int(np.argmax(legs))
        pts.insert(i + 1, 0.5 * (pts[i] + pts[i + 1]))
    return np.array(pts[1:-1])


def _decimate(path: np.ndarray, k: int) -> np.ndarray:
    """At most K interior vertices, evenly chosen (ends kept)."""
    n = len(path) - 2
    if n <= k:
        return path
    idx = np.unique(np.round(np.linspace(1, n, k)).astype(int))
    return np.concatenate([path[:1], path[idx], path[-1:]])


def plan_seeded(problem: PlanProblem, optimizer: Optimizer, *, rng: np.random.Generator,
                weights: CostWeights, params: SwarmParams) -> SwarmOutcome:
    """The hierarchical planner: free-line exit, coarse seeds, the swarm on the paper's cost, tightening
    (module docs)."""
    pad = problem.grid
    s, g = problem.start.astype(float), problem.goal.astype(float)
    if not segments_blocked(pad, s[None], g[None])[0]:
        line = np.stack([s, g])
        c = weights.k1 * float(np.linalg.norm(g - s))  # the paper's cost of a free line: its length
        cells = len(crossings(s, g)) - 1  # the cells the check passed through
        return SwarmOutcome(line, 0, cells, (), 0, SwarmReport(0, c, c, 0, False))
    visited = np.zeros(pad.flat.size, dtype=bool)
    cost = PathCost(pad, g, weights, visited=visited)
    seeds = find_seeds(pad, problem.start, problem.goal, SeedParams(routes=params.routes))
    if not seeds.paths:
        return SwarmOutcome(s[None], 0, seeds.expanded, (), 0, None)
    # Each seed pulled taut first: the classes are then compared on their merit, not on the zig-zags of
    # a grid search.
    seeds = dataclasses.replace(seeds, paths=tuple(finish(pad, p) for p in seeds.paths))
    # The seeds themselves, scored exactly: the swarm has to beat the cheapest one.
    seed_costs = np.array([float(cost(p[None])[0]) for p in seeds.paths])
    best = int(np.argmin(seed_costs))
    k = int(np.clip(max(len(p) - 2 for p in seeds.paths), 1, params.max_waypoints))
    pts = np.stack([_resample(_decimate(p, k), k) for p in seeds.paths])
    centre = pts[best]
    half = np.abs(pts - centre).max(axis=0) + params.corridor_half_width
    corridor = Corridor(centre, np.repeat(np.eye(3)[None], k, axis=0), half, tuple(problem.occupancy.shape))
    lo, hi = corridor.bounds[:, 0], corridor.bounds[:, 1]
    x_seeds = (pts - centre).reshape(len(pts), -1)
    copies = max(1, 8 // len(pts))
    noise = rng.normal(0.0, params.seed_noise, (len(pts) * copies, corridor.dim))
    x0 = np.clip(np.concatenate([x_seeds, np.repeat(x_seeds, copies, axis=0) + noise]), lo, hi)
    budget = int(min(params.max_evals, max(params.min_evals, params.evals_per_dim * corridor.dim * len(pts))))
    keep = {"f": float(seed_costs[best]), "path": seeds.paths[best]}

    def objective(x: np.ndarray) -> np.ndarray:
        paths = full_paths(s, corridor.decode(x), g)
        t = cost.terms(paths)
        total = t["total"]
        # The cheapest strictly free path so far (zero inside length is not yet the strict check).
        cand = np.flatnonzero((t["collision"] == 0) & (t["left"] == 0) & (total < keep["f"]))
        for i in cand[np.argsort(total[cand], kind="stable")]:
            if path_is_free(pad, paths[i]):
                keep["f"], keep["path"] = float(total[i]), paths[i].copy()
                break
        return total

    stall = {"f": np.inf, "at": 0}
    stall_evals = max(1, int(params.stall_fraction * budget))

    def converged(state: IterState) -> bool:
        if state.best_f < stall["f"] - 1e-6 * (abs(stall["f"]) + 1.0):
            stall["f"], stall["at"] = state.best_f, state.nfev
        return state.nfev - stall["at"] >= stall_evals

    res = optimizer.minimize(objective, corridor.bounds, rng=rng, max_evals=budget, x0=x0, callback=converged)
    path, swarm_cost = keep["path"], keep["f"]
    tightened = False
    if path is not seeds.paths[best]:  # a seed is already taut
        taut = finish(pad, path)
        tightened = float(cost(taut[None])[0]) <= swarm_cost and path_is_free(pad, taut)
        if tightened:
            path = taut
    report = SwarmReport(len(pts), float(seed_costs[best]), swarm_cost, int(res.nfev), tightened)
    expanded = seeds.expanded + int(visited.sum())
    return SwarmOutcome(path, int(res.nfev), expanded, (int(np.log2(seeds.coarse_factor)), 0), 0, report)
