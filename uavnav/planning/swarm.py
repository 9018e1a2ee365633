"""Path planning with a swarm optimizer, flat or hierarchical.

Flat (``gso``/``iwo``/``bbo``): the optimizer places K waypoints relative to the straight start–goal
line on the full-resolution grid, scored by :class:`~uavnav.planning.cost.PathCost`.

Hierarchical (``hgso``/``hiwo``/``hbbo``, the default ``pyramid="routes"``,
:func:`uavnav.planning.seeded.plan_seeded`, the whole planner in one file):

1. A free straight line is returned at once: it is the optimum of the paper's cost (shortest, no turn,
   nothing left), so no swarm is run (``evaluations = 0``).
2. Deterministic seeds: an exact search on the coarse level finds routes
   in up to three homotopy classes; each is refined to a strictly free level-0 path in a tube around it.
3. The swarm decides: the seeds, resampled to the same number K of waypoints (K follows the hardest
   seed: the difficulty), and noisy copies of them are its first population in one box that holds them
   all; it minimises the paper's exact cost on level 0 with a budget proportional to its dimension and
   to the number of seeds. The path is the cheapest *strictly free* path it evaluated.
4. Any-angle tightening (:func:`~uavnav.planning.shortcut.finish`) of that path, kept only if it does
   not raise the paper's cost. :class:`SwarmReport` gives the cost of the best seed, after the swarm,
   and the evaluations, so the swarm's own contribution is measured.

The earlier level-by-level swarm over the pyramid is still there (``pyramid="soft"`` or ``"any"``):
the stages are pyramid levels, coarsest first. The top level is the coarsest one on which start and goal
are still connected through free cells; there the optimizer decides the topology (which side of each
obstacle) with a few waypoints. Each finer level maps the coarser solution down (coarse ``c`` -> fine
``2c + 0.5``), shortcuts it, and lets the optimizer move its vertices and the midpoints of its legs
within a small corridor, seeded with the coarser solution itself (``x = 0``) plus noise. Because a
coarse cell is occupied when any of its children is, a coarse solution that is free stays free on
every finer level, so the finer levels can only improve it. Legs that are still blocked at the end are
repaired locally (:mod:`uavnav.planning.repair`).
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import numpy as np
from scipy import ndimage

from uavnav.planning.cost import CostWeights, DensityCost, PathCost, density_pyramid, geodesic_to_goal
from uavnav.planning.hierarchical import Hierarchical, Stage
from uavnav.planning.optim.base import Optimizer, OptimizeResult
from uavnav.planning.problem import Corridor, PlanProblem
from uavnav.planning.repair import repair_path
from uavnav.planning.shortcut import finish
from uavnav.planning.traversal import Padded, path_blocked, path_is_free
from uavnav.world.pyramid import build_pyramid

_SIX = ndimage.generate_binary_structure(3, 1)


@dataclass(frozen=True)
class SwarmParams:
    """Planner settings (documented defaults; every one can be passed to ``plan(**params)``)."""

    waypoints: int = 4            # K on the top level (flat: on the only level)
    max_evals: int = 4000         # objective evaluations over all levels (one per path scored)
    top_share: float = 0.4        # share of the budget for the top level
    corridor_half_width: float = 1.5  # cells of the finer level a vertex may move, per axis
    min_level_size: int = 4       # coarsest level keeps at least this many cells per axis
    max_top_occupancy: float = 0.35  # the top level must be at most this full
    max_levels: int | None = None  # cap on the pyramid depth (None: as deep as min_level_size allows)
    seed_noise: float = 0.3       # std of the noisy copies of the coarser solution, in half widths
    repair: bool = True           # repair still-blocked legs locally at the end
    repair_attempts: int = 4      # rounds of repair, each over longer blocked spans than the last
    geodesic_left: bool = True    # top level (if coarse): C_left measured around obstacles
    extra_passes: int = 0         # soft pyramid: more level-0 corridor passes around the finished path
    stall_fraction: float = 0.5   # a level stops after this share of its budget without improvement
    fallback_any: bool = True     # soft pyramid failed -> plan again on the any-child pyramid
    # "routes": seeded swarm (plan_seeded); "soft"/"any": the level-by-level swarm over the pyramid whose
    # coarse levels score occupied fractions / use the any-child rule
    pyramid: str = "routes"
    density_measure: str = "mean"  # soft pyramid: "mean", "mean+walls" or "lines" (density_pyramid)
    top_size: int = 16            # the coarse (top) level keeps at least this many cells per axis
    routes: int = 3               # "routes": homotopy classes seeded
    evals_per_dim: int = 12       # "routes": budget = this × dimension × seeds (capped by max_evals)
    min_evals: int = 120          # "routes": the smallest budget
    max_waypoints: int = 16       # "routes": K at most


@dataclass(frozen=True)
class SwarmReport:
    """What the swarm itself did (``pyramid="routes"``), in the paper's cost."""

    seeds: int            # seed paths (homotopy classes) it started from; 0: the straight line was free
    seed_cost: float      # the cheapest seed's cost
    swarm_cost: float     # the cheapest strictly free path it evaluated
    evaluations: int      # its objective evaluations
    tightened: bool       # the final any-angle tightening lowered the cost and was kept


@dataclass(frozen=True)
class SwarmOutcome:
    path: np.ndarray              # level-0 cell coordinates, start first
    evaluations: int
    expanded_nodes: int
    levels_used: tuple[int, ...]
    repaired_legs: int
    report: SwarmReport | None = None


def level_point(p0: np.ndarray, level: int) -> np.ndarray:
    """A level-0 cell coordinate expressed on pyramid level ``level``."""
    return (np.asarray(p0, dtype=float) + 0.5) / 2.0**level - 0.5


def to_finer(path: np.ndarray) -> np.ndarray:
    return 2.0 * np.asarray(path, dtype=float) + 0.5


def _connected(occ: np.ndarray, a: np.ndarray, b: np.ndarray) -> bool:
    labels, _ = ndimage.label(~occ, structure=_SIX)
    la, lb = labels[tuple(a)], labels[tuple(b)]
    return bool(la != 0 and la == lb)


def top_level(levels: list[np.ndarray], start: np.ndarray, goal: np.ndarray,
              max_occupancy: float = 0.35) -> int:
    """Coarsest level that is open enough for a swarm (occupied fraction <= ``max_occupancy``) and on which
    the cells holding start and goal are face-connected through free cells (those two cells counted
    free: they are only partly blocked). A coarse level that is a maze is worse than a finer open one."""
    for lvl in range(len(levels) - 1, 0, -1):
        if levels[lvl].mean() > max_occupancy:
            continue
        occ = levels[lvl].copy()
        a = np.floor(level_point(start, lvl) + 0.5).astype(int)
        b = np.floor(level_point(goal, lvl) + 0.5).astype(int)
        occ[tuple(a)] = False
        occ[tuple(b)] = False
        if _connected(occ, a, b):
            return lvl
    return 0


def full_paths(start: np.ndarray, wps: np.ndarray, goal: np.ndarray) -> np.ndarray:
    """(P, K, 3) waypoints -> (P, K+2, 3) polylines."""
    p = len(wps)
    return np.concatenate([np.broadcast_to(start, (p, 1, 3)), wps, np.broadcast_to(goal, (p, 1, 3))], axis=1)


class _LevelRun:
    """The stage source for :class:`Hierarchical`: builds each pyramid level from the previous one."""

    def __init__(self, problem: PlanProblem, levels: list[np.ndarray], order: list[int],
                 optimizer: Optimizer, weights: CostWeights, params: SwarmParams,
                 rng: np.random.Generator, repair: bool, soft: list[np.ndarray] | None = None) -> None:
        self.problem = problem
        self.levels = levels
        # Levels >= 1 scored on the occupied fraction instead of the any-child rule ("soft").
        self.soft = soft
        self.order = order
        self.opt = optimizer
        self.w = weights
        self.p = params
        self.rng = rng
        self.repair = repair
        self.visited = [np.zeros(o.shape, dtype=bool) for o in levels]
        self._grids: dict[int, Padded] = {}
        self.corridor: Corridor | None = None
        self.reference: np.ndarray | None = None  # the path that x = 0 stands for on the current level
        self.path: np.ndarray | None = None       # best path so far, on level path_level
        self.path_level = 0
        self.spent = 0
        self.repair_evals = 0
        self.repaired_legs = 0

    def _ends(self, lvl: int) -> tuple[np.ndarray, np.ndarray]:
        return level_point(self.problem.start, lvl), level_point(self.problem.goal, lvl)

    def _occ(self, lvl: int) -> Padded:
        if lvl not in self._grids:
            occ = self.levels[lvl]
            if lvl > 0:
                # Start and goal cells are only partly blocked on coarse levels; do not charge every path.
                occ = occ.copy()
                for p in self._ends(lvl):
                    occ[tuple(np.floor(p + 0.5).astype(int))] = False
            self._grids[lvl] = Padded(occ)
        return self._grids[lvl]

    def _is_soft(self, lvl: int) -> bool:
        return self.soft is not None and lvl >= 1

    def _finish_level(self, lvl: int, res: OptimizeResult) -> None:
        """Decode the level's best; fall back to the reference if that is free and the best is not;
        repair what is still blocked on this level; shortcut."""
        s, g = self._ends(lvl)
        best = full_paths(s, self.corridor.decode(res.x[None]), g)[0]
        if self._is_soft(lvl):
            self.path, self.path_level = drop_collinear(best, 0.25), lvl
            return
        occ = self._occ(lvl)
        if not path_is_free(occ, best) and self.reference is not None and path_is_free(occ, self.reference):
            best = self.reference
        attempt = 0
        while self.repair and not path_is_free(occ, best) and attempt < self.p.repair_attempts:
            if attempt > 0:
                best = widen_blocked(occ, best)
            rep = repair_path(occ, best, self.opt, rng=self.rng, weights=self.w, scale=2.0**lvl,
                              visited=self.visited[lvl])
            best = rep.path
            self.repair_evals += rep.evaluations
            self.repaired_legs += rep.repaired_legs
            attempt += 1
        if path_is_free(occ, best):
            best = finish(occ, best)
        self.path, self.path_level = best, lvl

    def __call__(self, i: int, prev: OptimizeResult | None) -> Stage | None:
        if prev is not None:
            self.spent += prev.nfev  # a level that converged early leaves its budget to the next
            self._finish_level(self.order[i - 1], prev)
        if i >= len(self.order):
            return None
        lvl = self.order[i]
        s, g = self._ends(lvl)
        if self._is_soft(lvl):
            cost = DensityCost(self.soft[lvl], self.w, scale=2.0**lvl)
        else:
            occ = self._occ(lvl)
            field = None
            if i == 0 and self.p.geodesic_left and lvl >= 1:
                field = geodesic_to_goal(occ.occ, np.floor(g + 0.5).astype(int))
            cost = PathCost(occ, g, self.w, scale=2.0**lvl, visited=self.visited[lvl], left_field=field)
        if i == 0:
            share = self.p.top_share if len(self.order) > 1 else 1.0
            budget = int(self.p.max_evals * share)
            self.corridor = Corridor.straight(s, g, self.p.waypoints, self.levels[lvl].shape)
            self.reference = None
            x0 = np.zeros((1, self.corridor.dim))
        else:
            budget = (self.p.max_evals - self.spent) // (len(self.order) - i)
            ref = self.path
            for _ in range(self.path_level - lvl):
                ref = to_finer(ref)
            ref = ref.copy()
            ref[0], ref[-1] = s, g
            self.reference = ref
            self.corridor = Corridor.around(ref, self.p.corridor_half_width, self.levels[lvl].shape)
            noise = self.rng.normal(0.0, self.p.seed_noise * self.p.corridor_half_width,
                                    (8, self.corridor.dim))
            x0 = np.clip(np.concatenate([np.zeros((1, self.corridor.dim)), noise]),
                         self.corridor.bounds[:, 0], self.corridor.bounds[:, 1])
        corridor = self.corridor

        def objective(x: np.ndarray) -> np.ndarray:
            return cost(full_paths(s, corridor.decode(x), g))

        stall = max(1, int(self.p.stall_fraction * budget)) if self.p.stall_fraction > 0 else None
        return Stage(objective, corridor.bounds, budget, x0, stall_evals=stall)


def plan_swarm(problem: PlanProblem, optimizer: Optimizer, *, hierarchical: bool,
               rng: np.random.Generator, weights: CostWeights, params: SwarmParams) -> SwarmOutcome:
    """Plan with ``optimizer`` flat or ``Hierarchical(optimizer)`` over the pyramid.

    The flat variant is the optimizer alone on the full grid (plus the shortcut finish); level repair is
    part of the hierarchical planner.
    """
    occ = problem.occupancy
    soft = None
    if hierarchical and params.pyramid == "routes":
        from uavnav.planning.seeded import plan_seeded  # (it builds on this module's types)

        return plan_seeded(problem, optimizer, rng=rng, weights=weights, params=params)
    if hierarchical and params.pyramid == "soft":
        # Small grids still get a coarse level or two: the top keeps >= 4 cells and a quarter of the grid.
        min_size = min(params.top_size, max(4, min(occ.shape) // 4))
        levels = build_pyramid(occ, min_size=min_size, max_levels=params.max_levels)
        soft = density_pyramid(occ, len(levels), params.density_measure)
        order = list(range(len(levels) - 1, -1, -1)) + [0] * params.extra_passes
    elif hierarchical:
        levels = build_pyramid(occ, min_size=params.min_level_size, max_levels=params.max_levels)
        top = top_level(levels, problem.start, problem.goal, params.max_top_occupancy)
        order = list(range(top, -1, -1))
    else:
        levels, order = [occ], [0]
    run = _LevelRun(problem, levels, order, optimizer, weights, params, rng,
                    repair=hierarchical and params.repair, soft=soft)
    results = Hierarchical(optimizer).run(run, rng=rng)
    path = run.path.copy()
    path[0], path[-1] = problem.start, problem.goal
    evaluations = sum(r.nfev for r in results) + run.repair_evals
    expanded = int(sum(v.sum() for v in run.visited))
    out = SwarmOutcome(path, evaluations, expanded, tuple(order), run.repaired_legs)
    if soft is not None and params.fallback_any and not path_is_free(occ, path):
        # The soft levels cannot see thin walls (a 1-cell wall is a small fraction of a coarse cell).
        # Escalate to the conservative any-child pyramid, whose coarse levels keep walls closed.
        again = plan_swarm(problem, optimizer, hierarchical=True, rng=rng, weights=weights,
                           params=dataclasses.replace(params, pyramid="any"))
        if path_is_free(occ, again.path):
            out = dataclasses.replace(again, evaluations=again.evaluations + evaluations,
                                      expanded_nodes=again.expanded_nodes + expanded)
    return out


def widen_blocked(occ: Padded, path: np.ndarray) -> np.ndarray:
    """Drop the interior ends of every blocked leg, so the next repair round works on a longer span
    (a leg that could not be cleared often ends in a pocket)."""
    blocked = path_blocked(occ, path)
    drop = np.zeros(len(path), dtype=bool)
    drop[:-1] |= blocked
    drop[1:] |= blocked
    drop[0] = drop[-1] = False
    return path[~drop]


def drop_collinear(path: np.ndarray, tol: float) -> np.ndarray:
    """Drop interior vertices closer than ``tol`` to the chord of their neighbours (one greedy pass)."""
    path = np.asarray(path, dtype=float)
    keep = [path[0]]
    for i in range(1, len(path) - 1):
        a, v, b = keep[-1], path[i], path[i + 1]
        ab = b - a
        den = float(ab @ ab)
        t = np.clip((v - a) @ ab / den, 0.0, 1.0) if den > 0 else 0.0
        if np.linalg.norm(a + t * ab - v) > tol:
            keep.append(v)
    keep.append(path[-1])
    return np.array(keep)


def first_blocked(occ: np.ndarray, path: np.ndarray) -> int | None:
    """Index of the first strictly blocked leg, or None."""
    b = path_blocked(occ, path)
    return int(np.argmax(b)) if b.any() else None
