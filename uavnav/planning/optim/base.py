"""The one optimizer interface that GSO, IWO and BBO implement (shaped after scipy.optimize).

An optimizer *minimises* an objective that scores a whole population in one vectorised call:
``objective(pop: (P, D) float array) -> (P,) float array``. Bounds are a (D, 2) array of [low, high];
every point an optimizer evaluates lies inside them. Randomness comes only from the ``rng`` passed in,
so a seed fixes the result. ``x0`` (an initial population, (P0, D)) seeds the first population: the
hierarchical planner uses it to start each level from the coarser level's solution.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Protocol, runtime_checkable

import numpy as np

from uavnav.errors import PlanningError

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


# --------------------------------------------------------------------------------------------------
# Shared machinery for the implementations: input checks, the initial population, and one object that
# owns the evaluation budget, the best-ever point, the iteration count and the callback. Every
# optimizer evaluates only through ``Run.evaluate`` so bounds, ``max_evals`` and ``nfev`` are enforced
# in one place.
# --------------------------------------------------------------------------------------------------


def require(ok: bool, owner: str, field: str, value: object, expected: str) -> None:
    """Raise PlanningError naming the optimizer, the parameter, its value and what was expected."""
    if not ok:
        raise PlanningError(f"{owner} parameter {field}={value!r} is invalid, expected {expected}")


def check_bounds(bounds: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Validate a (D, 2) bounds array and return (low, high), each (D,)."""
    b = np.asarray(bounds, dtype=float)
    if b.ndim != 2 or b.shape[1] != 2 or b.shape[0] < 1:
        raise PlanningError(f"bounds has shape {b.shape}, expected (D, 2) with D >= 1")
    if not np.all(np.isfinite(b)):
        raise PlanningError("bounds contain NaN or infinite values, expected finite [low, high] rows")
    low, high = b[:, 0].copy(), b[:, 1].copy()
    bad = np.flatnonzero(low > high)
    if bad.size:
        raise PlanningError(f"bounds row {int(bad[0])} has low > high ({low[bad[0]]} > {high[bad[0]]})")
    return low, high


def check_max_evals(max_evals: int) -> int:
    if isinstance(max_evals, bool) or not isinstance(max_evals, int | np.integer) or max_evals < 1:
        raise PlanningError(f"max_evals is {max_evals!r}, expected an integer >= 1")
    return int(max_evals)


def uniform(rng: np.random.Generator, n: int, low: np.ndarray, high: np.ndarray) -> np.ndarray:
    """``n`` points drawn uniformly inside the bounds, shape (n, D)."""
    return low + rng.random((n, low.size)) * (high - low)


def initial_population(
    x0: np.ndarray | None, size: int, low: np.ndarray, high: np.ndarray, rng: np.random.Generator
) -> np.ndarray:
    """The first population of ``size`` rows: ``x0``'s rows first (as given; clipped into the bounds),
    topped up with uniform random points if ``x0`` is smaller, truncated if it is larger."""
    if x0 is None:
        return uniform(rng, size, low, high)
    x = np.atleast_2d(np.asarray(x0, dtype=float))
    if x.ndim != 2 or x.shape[1] != low.size:
        raise PlanningError(f"x0 has shape {np.shape(x0)}, expected (P0, {low.size}) or ({low.size},)")
    if not np.all(np.isfinite(x)):
        raise PlanningError("x0 contains NaN or infinite values")
    x = np.clip(x[:size], low, high)
    if x.shape[0] < size:
        x = np.vstack([x, uniform(rng, size - x.shape[0], low, high)])
    return x


class Run:
    """Budget, bookkeeping and stopping for one ``minimize`` call.

    ``evaluate(pop)`` calls the objective once for all rows of ``pop`` (which must not exceed
    ``remaining``), counts them, keeps the best ever seen and returns the values with NaN mapped to
    +inf (so NaN never wins a comparison). ``end_iteration()`` counts an iteration, calls the callback
    and says whether to stop.
    """

    def __init__(self, objective: Objective, bounds: np.ndarray, max_evals: int,
                 callback: Callback | None) -> None:
        self.low, self.high = check_bounds(bounds)
        self.max_evals = check_max_evals(max_evals)
        self.objective = objective
        self.callback = callback
        self.nfev = 0
        self.nit = 0
        self.best_x = np.full(self.low.size, np.nan)
        self.best_f = np.inf
        self._has_best = False
        self.stopped_by_callback = False
        self._t0 = time.perf_counter()

    @property
    def dim(self) -> int:
        return int(self.low.size)

    @property
    def remaining(self) -> int:
        return self.max_evals - self.nfev

    @property
    def progress(self) -> float:
        """Fraction of the evaluation budget used, in [0, 1]."""
        return self.nfev / self.max_evals

    def clip(self, pop: np.ndarray) -> np.ndarray:
        return np.clip(pop, self.low, self.high)

    def evaluate(self, pop: np.ndarray) -> np.ndarray:
        n = pop.shape[0]
        if n > self.remaining:
            raise ValueError(f"asked to evaluate {n} points with {self.remaining} evaluations left")
        if n == 0:
            return np.empty(0)
        # Defensive: the algorithms clip already, so this is a no-op that guarantees the contract.
        pop = self.clip(pop)
        f = np.asarray(self.objective(pop), dtype=float)
        if f.shape != (n,):
            raise PlanningError(f"objective returned shape {f.shape} for a ({n}, {self.dim}) population, "
                                f"expected ({n},)")
        self.nfev += n
        f = np.where(np.isnan(f), np.inf, f)
        i = int(np.argmin(f))
        if f[i] < self.best_f or not self._has_best:  # the first point counts even if f = inf
            self.best_f = float(f[i])
            self.best_x = pop[i].copy()
            self._has_best = True
        return f

    def end_iteration(self) -> bool:
        """Count one iteration; True when the run must stop (budget spent or the callback asked)."""
        self.nit += 1
        if self.callback is not None and self.callback(
            IterState(nit=self.nit, nfev=self.nfev, best_x=self.best_x.copy(), best_f=self.best_f)
        ):
            self.stopped_by_callback = True
            return True
        return self.remaining <= 0

    def result(self, population: np.ndarray, fitness: np.ndarray, message: str | None = None
               ) -> OptimizeResult:
        if message is None:
            message = ("stopped by callback" if self.stopped_by_callback
                       else "maximum number of evaluations reached")
        return OptimizeResult(
            x=self.best_x.copy(), fun=self.best_f, nfev=self.nfev, nit=self.nit,
            success=bool(self.nfev > 0 and np.isfinite(self.best_f)), message=message,
            elapsed_s=time.perf_counter() - self._t0, population=population.copy(),
            fitness=fitness.copy(),
        )
