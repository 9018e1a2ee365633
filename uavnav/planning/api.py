"""The planner's public entry points: :func:`plan` on a grid, :func:`plan_scenario` on a scenario.

``plan(occupancy, start, goal, algorithm="hgso", seed=0, *, hierarchical=None, **params) -> PlanResult``

* ``occupancy`` — numpy bool array (X, Y, Z), True = occupied; never modified (a read-only view is used).
* ``start``, ``goal`` — integer cell indices (x, y, z), inside the grid and free.
* ``algorithm`` — the optimizer ``gso``, ``iwo``, ``bbo`` (swarm planners), or a reference search:
  ``astar`` (26-connected grid optimum) or ``theta`` (Lazy Theta*, any-angle). The names ``hgso``,
  ``hiwo``, ``hbbo`` are the same optimizers with ``hierarchical=True``.
* ``hierarchical`` — swarm planners only: True runs the hierarchical planner (coarse seeds, the swarm,
  tightening, :func:`~uavnav.planning.seeded.plan_seeded`), False the optimizer alone on the full grid.
  None (default): as the name says (``hgso`` hierarchical, ``gso`` flat).
* ``seed`` — fixes every random choice: same input and seed, same result.
* ``params`` — planner settings (fields of :class:`~uavnav.planning.swarm.SwarmParams`), cost weights
  (``k1``, ``k2``, ``k3``, ``k_collision``, ``k_hit``) and the optimizer's own parameters (e.g.
  ``popsize``); ``population``/``iterations`` (the scenario files' names) set ``popsize`` and
  ``max_evals = population · iterations`` (the cap on the hierarchical planner's budget, which follows
  the difficulty of the query below it). An unknown name raises :class:`PlanningError`.

Invalid input raises :class:`~uavnav.errors.PlanningError` saying what is wrong. The outcome is
``PlanResult.status`` (:class:`PlanStatus`); a path that does not reach the goal is the collision-free
part of it up to where an obstacle stops it.

Counting (for the paper's "expanded nodes" column):

* ``expanded_nodes`` — A*/Lazy Theta*: the nodes taken off the open list and expanded, each at most
  once. Swarm planners: the distinct grid cells whose occupancy the planner examined while scoring
  candidate paths (every cell an evaluated segment's exact voxel traversal passed through), plus, for
  the hierarchical planner, the nodes its seed searches expanded.
* ``evaluations`` — swarm planners: objective evaluations (one per candidate path scored; 0 when the
  straight line is free). A*/Lazy Theta*: successor nodes whose cost improved (pushes onto the open list).
"""

from __future__ import annotations

import dataclasses
import enum
import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np

from uavnav.errors import PlanningError
from uavnav.planning.astar import astar
from uavnav.planning.cost import CostTerms, CostWeights, PathCost, count_turns, polyline_length
from uavnav.planning.optim import OPTIMIZERS, make_optimizer
from uavnav.planning.problem import PlanProblem
from uavnav.planning.swarm import SwarmParams, SwarmReport, plan_swarm
from uavnav.planning.theta import lazy_theta
from uavnav.planning.traversal import Padded, inside_length, path_blocked, segments_blocked

if TYPE_CHECKING:
    from uavnav.planning.smoothing import SmoothPath
    from uavnav.world import Scenario, World

# The exact grid searches by name: (grid, start, goal) -> a result with path, reached, expanded and
# generated. They take no parameters but the cost weights, and no swarm.
EXACT_SEARCHES: dict[str, Callable[[Padded, np.ndarray, np.ndarray], Any]] = {
    "astar": astar, "theta": lazy_theta}
REFERENCES = tuple(EXACT_SEARCHES)
# Every optimizer of the registry (uavnav.planning.optim.OPTIMIZERS) flat and hierarchical ("h" + name),
# then the exact searches: ("gso", "hgso", "iwo", "hiwo", "bbo", "hbbo", "astar", "theta").
ALGORITHMS = tuple(name for base in OPTIMIZERS for name in (base, "h" + base)) + REFERENCES


class PlanStatus(enum.Enum):
    """How a planning run ended."""

    REACHED = "reached the goal"
    STOPPED = "stopped short of the goal"   # a swarm planner's path ends where an obstacle stops it
    NO_PATH = "no path exists"              # an exact search (A*, Lazy Theta*) proved the goal unreachable


@dataclass(frozen=True)
class PlanResult:
    """One planning run. ``path`` is (N, 3) float in cell coordinates (integer = cell centre); the first
    point is the start and, when the status is REACHED, the last is the goal. Lengths are in cells.
    ``swarm`` (hierarchical planners) says what the swarm itself did; ``detail`` how the result came
    about (e.g. ``replan``'s "repaired locally")."""

    path: np.ndarray
    status: PlanStatus
    length: float
    turns: int
    cost: float
    expanded_nodes: int
    evaluations: int
    elapsed_s: float
    algorithm: str
    seed: int
    cost_terms: CostTerms
    levels: tuple[int, ...] = ()
    repaired_legs: int = 0
    detail: str = ""
    swarm: SwarmReport | None = None

    @property
    def reached(self) -> bool:
        """True when the path ends at the goal (status REACHED); kept for callers of the earlier API."""
        return self.status is PlanStatus.REACHED

    @property
    def message(self) -> str:
        """The status in words, with the detail and, when stopped, how far short."""
        text = self.status.value
        if self.status is PlanStatus.STOPPED:
            text = f"stopped {self.cost_terms.left:.1f} cells short of the goal"
        return f"{text} ({self.detail})" if self.detail else text


_WEIGHT_NAMES = {f.name for f in dataclasses.fields(CostWeights)}
_SWARM_NAMES = {f.name for f in dataclasses.fields(SwarmParams)}


def _split_params(algorithm: str, params: dict[str, Any]) -> tuple[CostWeights, SwarmParams, dict[str, Any]]:
    params = dict(params)
    pop = params.pop("population", None)
    iters = params.pop("iterations", None)
    if pop is not None and algorithm not in REFERENCES:
        # IWO's population grows from ``popsize`` seeds up to ``max_popsize``: the file's size is the cap.
        key = "max_popsize" if algorithm.endswith("iwo") else "popsize"
        params.setdefault(key, int(pop))
    if iters is not None:
        params.setdefault("max_evals", int(iters) * int(pop or 50))
    weights = CostWeights(**{k: float(params.pop(k)) for k in list(params) if k in _WEIGHT_NAMES})
    swarm = SwarmParams(**{k: params.pop(k) for k in list(params) if k in _SWARM_NAMES})
    if algorithm in REFERENCES and params:
        raise PlanningError(f"{algorithm} has no parameter(s) {', '.join(sorted(params))}")
    return weights, swarm, params


def _truncate(occ: Padded, path: np.ndarray) -> np.ndarray:
    """The collision-free prefix of ``path``: up to just before the first blocked leg enters an obstacle."""
    blocked = path_blocked(occ, path)
    if not blocked.any():
        return path
    i = int(np.argmax(blocked))
    a, b = path[i], path[i + 1]
    _, t_first = inside_length(occ, a[None], b[None])
    keep = path[: i + 1]
    seg = float(np.linalg.norm(b - a))
    if np.isfinite(t_first[0]) and seg > 0:
        # Back off half a cell from the entry point, then make sure the stub is strictly free.
        t = max(0.0, float(t_first[0]) - 0.5 / seg)
        stop = a + t * (b - a)
        if t > 0 and not segments_blocked(occ, a[None], stop[None])[0]:
            keep = np.vstack([keep, stop])
    return keep


def resolve_algorithm(algorithm: str, hierarchical: bool | None) -> tuple[str, bool]:
    """(optimizer or reference name, hierarchical) from a name and the ``hierarchical`` argument."""
    if algorithm not in ALGORITHMS:
        raise PlanningError(f"unknown algorithm {algorithm!r}, expected one of {', '.join(ALGORITHMS)}")
    if algorithm in REFERENCES:
        if hierarchical:
            raise PlanningError(f"{algorithm} is an exact search: hierarchical=True does not apply")
        return algorithm, False
    named = algorithm.startswith("h")
    base = algorithm[1:] if named else algorithm
    if named and hierarchical is False:
        raise PlanningError(f"{algorithm!r} is hierarchical; use {base!r} with hierarchical=False")
    return base, named if hierarchical is None else bool(hierarchical)


def plan(occupancy: np.ndarray, start: Any, goal: Any, algorithm: str = "hgso", seed: int = 0, *,
         hierarchical: bool | None = None, **params: Any) -> PlanResult:
    """Plan a collision-free path from ``start`` to ``goal`` on ``occupancy`` (see the module docs)."""
    t0 = time.perf_counter()
    base, hier = resolve_algorithm(algorithm, hierarchical)
    algorithm = ("h" if hier else "") + base
    if not isinstance(seed, int | np.integer) or isinstance(seed, bool):
        raise PlanningError(f"seed must be an integer, got {seed!r}")
    problem = PlanProblem.create(occupancy, start, goal)
    weights, swarm_params, opt_params = _split_params(algorithm, params)
    occ = problem.grid
    levels: tuple[int, ...] = ()
    repaired = 0
    report = None
    search = EXACT_SEARCHES.get(algorithm)
    if search is not None:
        res = search(occ, problem.start, problem.goal)
        path = res.path.astype(float) if res.reached else problem.start[None].astype(float)
        expanded, evaluations = res.expanded, res.generated
    else:
        if base not in OPTIMIZERS:
            raise PlanningError(f"no optimizer {base!r} registered for {algorithm!r}")
        optimizer = make_optimizer(base, **opt_params)
        out = plan_swarm(problem, optimizer, hierarchical=hier, rng=np.random.default_rng(int(seed)),
                         weights=weights, params=swarm_params)
        path = out.path
        expanded, evaluations = out.expanded_nodes, out.evaluations
        levels, repaired, report = out.levels_used, out.repaired_legs, out.report
    return finish_result(problem, path, weights, algorithm=algorithm, seed=int(seed), expanded=expanded,
                         evaluations=evaluations, t0=t0, levels=levels, repaired=repaired, swarm=report)


def finish_result(problem: PlanProblem, path: np.ndarray, weights: CostWeights, *, algorithm: str, seed: int,
                  expanded: int, evaluations: int, t0: float, levels: tuple[int, ...] = (),
                  repaired: int = 0, detail: str = "", swarm: SwarmReport | None = None) -> PlanResult:
    """Score a final path (truncated to its free prefix if needed) into a PlanResult."""
    occ = problem.grid
    path = _truncate(occ, np.asarray(path, dtype=float))
    reached = bool(len(path) >= 1 and np.array_equal(path[-1], problem.goal.astype(float))
                   and not path_blocked(occ, path).any())
    terms = PathCost(occ, problem.goal, weights).single(path if len(path) > 1 else np.vstack([path, path]))
    if not reached:
        # The paper's C_left for a stopped path: the distance still to go from where it stopped.
        left = float(np.linalg.norm(problem.goal - path[-1]))
        total = terms.total - weights.k3 * terms.left + weights.k3 * left
        terms = dataclasses.replace(terms, left=left, total=total)
    status = PlanStatus.REACHED if reached else (
        PlanStatus.NO_PATH if algorithm in REFERENCES else PlanStatus.STOPPED)
    return PlanResult(path=path, status=status, length=polyline_length(path), turns=count_turns(path),
                      cost=terms.total, expanded_nodes=int(expanded), evaluations=int(evaluations),
                      elapsed_s=time.perf_counter() - t0, algorithm=algorithm, seed=int(seed),
                      cost_terms=terms, levels=levels, repaired_legs=repaired, detail=detail, swarm=swarm)


@dataclass(frozen=True)
class ScenarioPlan:
    """A plan for a scenario: the raw result, its smoothed form, and where it went."""

    scenario: str
    result: PlanResult
    smooth: SmoothPath | None
    start_cell: tuple[int, int, int]
    goal_cell: tuple[int, int, int]
    cell_size_m: float


def scenario_params(scenario: Scenario) -> dict[str, Any]:
    """The planner parameters a scenario file asks for, with its k1..k3 converted from metres to cells."""
    spec = scenario.planner
    c = scenario.cell_size_m
    return {"k1": spec.k1 * c, "k2": spec.k2, "k3": spec.k3 * c, **dict(spec.params)}


def plan_scenario(scenario: Scenario, *, world: World | None = None, algorithm: str | None = None,
                  seed: int | None = None, start: Any = None, goal: Any = None, smooth: bool = True,
                  hierarchical: bool | None = None, **params: Any) -> ScenarioPlan:
    """Plan on a scenario's world (built from its seed unless given) from the UAV start to the goal
    target, with the scenario's planner settings (``params`` override them), then smooth the path."""
    from uavnav.planning.smoothing import smooth_path

    world = world if world is not None else scenario.build_world()
    s = tuple(int(v) for v in (start if start is not None else scenario.uav.start_cell))
    g = tuple(int(v) for v in (goal if goal is not None else scenario.goal_cell))
    merged = {**scenario_params(scenario), **params}
    algo = algorithm or scenario.planner.algorithm
    if algo in REFERENCES:
        merged = {k: v for k, v in merged.items() if k in _WEIGHT_NAMES}
    occ = np.array(world.occupancy, dtype=bool)
    res = plan(occ, s, g, algorithm=algo, seed=scenario.seed if seed is None else int(seed),
               hierarchical=hierarchical, **merged)
    sm = smooth_path(occ, res.path, cell_size_m=world.cell_size_m) if smooth and len(res.path) > 1 else None
    return ScenarioPlan(scenario.name, res, sm, s, g, float(world.cell_size_m))
