"""Invasive Weed Optimization (IWO), vectorised over the colony.

Source: A. R. Mehrabian and C. Lucas, "A novel numerical optimization algorithm inspired from weed
colonization", Ecological Informatics 1(4):355-366, 2006.

A colony of weeds (points) reproduces, disperses and competes. Per iteration:

    reproduction  seeds_i = ⌊ s_min + (s_max − s_min)·(f_worst − f_i)/(f_worst − f_best) ⌋
                  (linear in fitness: the best weed gets s_max seeds, the worst s_min)
    dispersal     seed = x_parent + N(0, σ_iter²)   per coordinate, with
                  σ_iter = ((iter_max − iter)/iter_max)^n · (σ_initial − σ_final) + σ_final
    exclusion     weeds ∪ seeds, sorted by f, cut to the p_max best (competitive exclusion)

``iter/iter_max`` is derived from ``max_evals``: it is the fraction of the budget used after the
initial colony, (nfev − N0)/(max_evals − N0). It equals iter/iter_max whenever the colony produces the
same number of seeds every iteration (it does once it has p_max weeds) and makes σ reach σ_final
exactly when the budget ends.

Scaling to the bounds: σ is a fraction of each coordinate's range width (high − low). Defaults:
N0 = 10 initial weeds, p_max = 20, s_min = 0, s_max = 5, n = 3 (Mehrabian & Lucas' values for
s_min, s_max and n); σ_initial = 0.3 and σ_final = 1e-4 of the range width (the paper gives σ in
absolute units, 3 and 0.001; these are those values on a domain of width 10). Seeds are clipped into
the bounds. Non-finite f count as the worst finite value when seeds are allotted.
All seeds of an iteration are drawn with one ``np.repeat`` and scored in one objective call.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

import numpy as np

from uavnav.planning.optim.base import Callback, Objective, OptimizeResult, Run, initial_population, require


@dataclass(frozen=True)
class IWO:
    """Invasive Weed Optimization; see the module docstring for the equations and defaults."""

    name: ClassVar[str] = "iwo"

    popsize: int = 10          # N0, the initial colony (the size of x0 that is used)
    max_popsize: int = 20      # p_max
    seeds_min: int = 0         # s_min
    seeds_max: int = 5         # s_max
    modulation: float = 3.0    # n, the nonlinear modulation index
    sigma_initial: float = 0.3   # fraction of the range width
    sigma_final: float = 1e-4    # fraction of the range width

    def __post_init__(self) -> None:
        require(self.popsize >= 1, "IWO", "popsize", self.popsize, "an integer >= 1")
        require(self.max_popsize >= self.popsize, "IWO", "max_popsize", self.max_popsize, ">= popsize")
        require(self.seeds_min >= 0, "IWO", "seeds_min", self.seeds_min, "an integer >= 0")
        require(self.seeds_max >= max(1, self.seeds_min), "IWO", "seeds_max", self.seeds_max,
                ">= max(1, seeds_min)")
        require(self.modulation > 0.0, "IWO", "modulation", self.modulation, "> 0")
        require(self.sigma_initial >= self.sigma_final > 0.0, "IWO", "sigma_initial/sigma_final",
                (self.sigma_initial, self.sigma_final), "sigma_initial >= sigma_final > 0")

    def sigma(self, tau: float) -> float:
        """σ_iter as a fraction of the range width, at budget fraction τ = iter/iter_max in [0, 1]."""
        tau = min(max(tau, 0.0), 1.0)
        return (1.0 - tau) ** self.modulation * (self.sigma_initial - self.sigma_final) + self.sigma_final

    def seed_counts(self, f: np.ndarray) -> np.ndarray:
        """Seeds per weed, linear in fitness between s_min (worst) and s_max (best)."""
        finite = np.isfinite(f)
        if not finite.any():
            return np.full(f.size, self.seeds_max)
        g = np.where(finite, f, f[finite].max())
        best, worst = g.min(), g.max()
        ratio = np.ones(f.size) if worst == best else (worst - g) / (worst - best)
        ratio[~finite] = 0.0
        return np.floor(self.seeds_min + (self.seeds_max - self.seeds_min) * ratio + 1e-9).astype(int)

    def minimize(
        self,
        objective: Objective,
        bounds: np.ndarray,
        *,
        rng: np.random.Generator,
        max_evals: int,
        x0: np.ndarray | None = None,
        callback: Callback | None = None,
    ) -> OptimizeResult:
        run = Run(objective, bounds, max_evals, callback)
        width = run.high - run.low

        x = initial_population(x0, self.popsize, run.low, run.high, rng)[: run.remaining]
        f = run.evaluate(x)
        n0 = run.nfev
        if run.remaining <= 0:
            return run.result(x, f)

        while True:
            tau = (run.nfev - n0) / max(run.max_evals - n0, 1)
            counts = self.seed_counts(f)
            parents = np.repeat(np.arange(x.shape[0]), counts)[: run.remaining]
            seeds = run.clip(x[parents] + rng.standard_normal((parents.size, run.dim))
                             * (self.sigma(tau) * width))
            f_seeds = run.evaluate(seeds)

            # Competitive exclusion: the p_max best of weeds and seeds survive (stable sort: ties keep
            # the older weed first, so the run is reproducible).
            x = np.vstack([x, seeds])
            f = np.concatenate([f, f_seeds])
            order = np.argsort(f, kind="stable")[: self.max_popsize]
            x, f = x[order], f[order]

            if run.end_iteration():
                return run.result(x, f)

