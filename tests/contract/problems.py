"""Test objectives for the optimizer contract, and the judge of "beats random search"."""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from uavnav.planning.optim import Optimizer, RandomSearch


def sphere(x: np.ndarray) -> np.ndarray:
    return np.sum(x * x, axis=1)


def rastrigin(x: np.ndarray) -> np.ndarray:
    return 10.0 * x.shape[1] + np.sum(x * x - 10.0 * np.cos(2.0 * np.pi * x), axis=1)


BENCHMARKS: dict[str, tuple[Callable[[np.ndarray], np.ndarray], float]] = {
    "sphere": (sphere, 5.12),
    "rastrigin": (rastrigin, 5.12),
}


class Recorder:
    """An objective wrapper that checks every row is inside the bounds and records every call."""

    def __init__(self, f: Callable[[np.ndarray], np.ndarray], bounds: np.ndarray) -> None:
        self.f = f
        self.bounds = np.asarray(bounds, dtype=float)
        self.calls: list[np.ndarray] = []

    @property
    def rows(self) -> int:
        return sum(c.shape[0] for c in self.calls)

    def __call__(self, pop: np.ndarray) -> np.ndarray:
        assert pop.ndim == 2 and pop.shape[1] == self.bounds.shape[0]
        outside = (pop < self.bounds[:, 0]) | (pop > self.bounds[:, 1])
        assert not outside.any(), f"evaluated {int(outside.any(axis=1).sum())} rows outside the bounds"
        self.calls.append(pop.copy())
        return self.f(pop)


def median_best(make: Callable[[], Optimizer], f: Callable[[np.ndarray], np.ndarray], bounds: np.ndarray,
                max_evals: int, seeds: range) -> float:
    """Median over seeds of the best value found (always scored with the true ``f``)."""
    best = [float(f(make().minimize(f, bounds, rng=np.random.default_rng(s), max_evals=max_evals)
                    .x[None, :])[0]) for s in seeds]
    return float(np.median(best))


# The optimizer's median must be below this fraction of random search's median at the same budget.
# Random search against itself gives ~1.0 and a maximiser far more; at the suite's budgets every
# optimizer here is at <= 0.08 (sphere) and <= 0.2 (Rastrigin), so the margin is not met by luck.
MARGIN = {"sphere": 0.2, "rastrigin": 0.5}


def beats_random_search(make: Callable[[], Optimizer], problem: str, dim: int, max_evals: int,
                        seeds: range = range(5)) -> tuple[bool, float, float]:
    f, b = BENCHMARKS[problem]
    bounds = np.tile([-b, b], (dim, 1))
    opt = median_best(make, f, bounds, max_evals, seeds)
    # Random search gets other seeds than the optimizer so the two never share a stream.
    base = median_best(RandomSearch, f, bounds, max_evals, range(1000, 1000 + len(seeds)))
    return opt < MARGIN[problem] * base, opt, base
