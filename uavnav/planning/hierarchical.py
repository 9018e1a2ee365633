"""The hierarchical wrapper: one meta-optimizer that drives *any* optimizer coarse to fine.

It drives the level-by-level swarm planners (``SwarmParams.pyramid="soft"`` or ``"any"``; the default
hierarchical planner since 2026-12-17 is :func:`uavnav.planning.seeded.plan_seeded`), and as
``Hierarchical(GSO())`` etc. it joins the optimizer contract suite. The wrapper runs its inner
optimizer over a coarse-to-fine sequence of *stages*; each stage gets an
objective, bounds, a share of the evaluation budget and an initial population built from the previous
stage's solution. The path planner's stages are the levels of the resolution pyramid (coarse level
decides the topology, finer levels adjust inside the coarser solution's corridor, see
:mod:`uavnav.planning.swarm`). As a plain :class:`~uavnav.planning.optim.base.Optimizer` on a box
(:meth:`Hierarchical.minimize`) the stages are boxes shrinking around the best point so far — the same
coarse-to-fine idea in the search space — so the wrapper also passes the optimizer contract suite.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from uavnav.planning.optim.base import Callback, IterState, Objective, Optimizer, OptimizeResult


@dataclass(frozen=True)
class Stage:
    """One level of a hierarchical run."""

    objective: Objective
    bounds: np.ndarray
    max_evals: int
    x0: np.ndarray | None = None
    stall_evals: int | None = None  # end the stage early after this many evaluations without progress


# Called with (stage index, the previous stage's result or None); returns the next stage or None to stop.
StageSource = Callable[[int, OptimizeResult | None], Stage | None]


class Hierarchical:
    """Coarse-to-fine meta-optimizer around ``inner``.

    ``levels``/``shrink`` only matter for :meth:`minimize` (the generic box version): stage ``l`` searches
    a box of ``shrink**l`` times the full half width around the best point so far.
    """

    def __init__(self, inner: Optimizer, levels: int = 2, shrink: float = 0.5) -> None:
        self.inner = inner
        self.levels = int(levels)
        self.shrink = float(shrink)
        self.name = "h" + inner.name

    def run(self, stages: StageSource, *, rng: np.random.Generator,
            callback: Callback | None = None) -> list[OptimizeResult]:
        """Run stages until the source returns None or the callback stops; one result per stage run."""
        results: list[OptimizeResult] = []
        nfev0 = 0
        nit0 = 0
        prev: OptimizeResult | None = None
        best = {"f": np.inf, "x": np.empty(0)}  # best over all stages so far
        index = 0
        while True:
            stage = stages(index, prev)
            if stage is None or stage.max_evals <= 0:
                return results
            stopped = False
            stall = {"f": np.inf, "at": 0}

            def inner_cb(state: IterState, _n0: int = nfev0, _i0: int = nit0,
                         _stage: Stage = stage, _stall: dict = stall) -> bool:
                nonlocal stopped
                if callback is not None:
                    bx, bf = ((state.best_x, state.best_f) if state.best_f < best["f"]
                              else (best["x"], best["f"]))
                    if callback(IterState(_i0 + state.nit, _n0 + state.nfev, bx, float(bf))):
                        stopped = True
                        return True
                if _stage.stall_evals is not None:
                    if state.best_f < _stall["f"] - 1e-6 * (abs(_stall["f"]) + 1.0):
                        _stall["f"], _stall["at"] = state.best_f, state.nfev
                    elif state.nfev - _stall["at"] >= _stage.stall_evals:
                        return True  # this stage has converged; go on with the next one
                return False

            res = self.inner.minimize(stage.objective, stage.bounds, rng=rng, max_evals=stage.max_evals,
                                      x0=stage.x0, callback=inner_cb)
            results.append(res)
            nfev0 += res.nfev
            nit0 += res.nit
            if res.fun < best["f"]:
                best["f"], best["x"] = res.fun, res.x
            prev = res
            index += 1
            if stopped:
                return results

    def minimize(self, objective: Objective, bounds: np.ndarray, *, rng: np.random.Generator,
                 max_evals: int, x0: np.ndarray | None = None,
                 callback: Callback | None = None) -> OptimizeResult:
        """The generic Optimizer protocol: shrinking boxes around the best point, budget split evenly."""
        t0 = time.perf_counter()
        bounds = np.asarray(bounds, dtype=float)
        lo, hi = bounds[:, 0], bounds[:, 1]
        half = 0.5 * (hi - lo)
        n_stages = max(1, min(self.levels, int(max_evals)))
        budgets = [max_evals // n_stages + (1 if i < max_evals % n_stages else 0) for i in range(n_stages)]
        best: dict[str, object] = {"x": None, "f": np.inf}

        def source(i: int, prev: OptimizeResult | None) -> Stage | None:
            if i >= n_stages:
                return None
            budget = budgets[i]
            if prev is None:
                return Stage(objective, bounds, budget, x0)
            if prev.fun < best["f"] or best["x"] is None:
                best["x"], best["f"] = prev.x, prev.fun
            centre = np.asarray(best["x"])
            w = half * self.shrink ** i
            box = np.stack([np.maximum(lo, centre - w), np.minimum(hi, centre + w)], axis=1)
            seeds = [centre[None]]
            if prev.population.size:
                order = np.argsort(prev.fitness)[: max(1, len(prev.fitness) // 4)]
                seeds.append(np.clip(prev.population[order], box[:, 0], box[:, 1]))
            return Stage(objective, box, budget, np.concatenate(seeds))

        results = self.run(source, rng=rng, callback=callback)
        i = int(np.argmin([r.fun for r in results]))  # the first stage when every value is inf
        last = results[-1]
        stopped = last.message == "stopped by callback"
        return OptimizeResult(
            x=results[i].x, fun=float(results[i].fun), nfev=sum(r.nfev for r in results),
            nit=sum(r.nit for r in results), success=all(r.success for r in results),
            message=last.message if stopped else f"{len(results)} coarse-to-fine stages: {last.message}",
            elapsed_s=time.perf_counter() - t0, population=last.population, fitness=last.fitness)
