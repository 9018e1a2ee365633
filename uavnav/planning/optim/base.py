"""The one optimizer interface that GSO, IWO and BBO implement (shaped after scipy.optimize).

An optimizer *minimises* an objective that scores a whole population in one vectorised call:
``objective(pop: (P, D) float array) -> (P,) float array``. Bounds are a (D, 2) array of [low, high];
every point an optimizer evaluates lies inside them. Randomness comes only from the ``rng`` passed in,
so a seed fixes the result. ``x0`` (an initial population, (P0, D)) seeds the first population: the
hierarchical planner uses it to start each level from the coarser level's solution.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Protocol, runtime_checkable

import numpy as np

Objective = Callable[[np.ndarray], np.ndarray]


@dataclass(frozen=True)
class IterState:
    """What a callback sees after each iteration."""

    nit: int
    nfev: int
    best_x: np.ndarray
    best_f: float


# A callback returns True to stop the run early.
Callback = Callable[[IterState], bool | None]


@dataclass(frozen=True)
class OptimizeResult:
    """Outcome of one run. ``x``/``fun`` are the best point and value ever evaluated."""

    x: np.ndarray
    fun: float
    nfev: int
    nit: int
    success: bool
    message: str
    elapsed_s: float
    population: np.ndarray = field(repr=False, default_factory=lambda: np.empty((0, 0)))
    fitness: np.ndarray = field(repr=False, default_factory=lambda: np.empty(0))


@runtime_checkable
class Optimizer(Protocol):
    """Minimise ``objective`` within ``bounds`` using at most ``max_evals`` objective evaluations."""

    name: str

    def minimize(
        self,
        objective: Objective,
        bounds: np.ndarray,
        *,
        rng: np.random.Generator,
        max_evals: int,
        x0: np.ndarray | None = None,
        callback: Callback | None = None,
    ) -> OptimizeResult: ...
