"""Uniform random search: the baseline every optimizer in the contract suite must beat.

Each iteration draws ``popsize`` points uniformly inside the bounds, x ~ U(low, high), and evaluates
them in one call; the first batch starts with ``x0``'s rows. It keeps the best point ever seen.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

import numpy as np

from uavnav.planning.optim.base import (
    Callback,
    Objective,
    OptimizeResult,
    Run,
    initial_population,
    require,
    uniform,
)


@dataclass(frozen=True)
class RandomSearch:
    """Uniform sampling in batches of ``popsize`` (default 50)."""

    name: ClassVar[str] = "random_search"

    popsize: int = 50

    def __post_init__(self) -> None:
        require(self.popsize >= 1, "RandomSearch", "popsize", self.popsize, ">= 1")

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
        pop = initial_population(x0, self.popsize, run.low, run.high, rng)
        while True:
            pop = pop[: run.remaining]
            f = run.evaluate(pop)
            if run.end_iteration():
                return run.result(pop, f)
            pop = uniform(rng, self.popsize, run.low, run.high)
