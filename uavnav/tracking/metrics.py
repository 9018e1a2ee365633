"""Tracking quality: position RMSE and OSPA.

OSPA (Schuhmacher, Vo & Vo 2008, "A consistent metric for performance evaluation of multi-object
filters", IEEE TSP 56(8)). For finite sets X = {x₁…x_m}, Y = {y₁…y_n} with m ≤ n, cut-off c > 0 and order
1 ≤ p < ∞, with d⁽ᶜ⁾(x, y) = min(c, ‖x − y‖):

    d_p⁽ᶜ⁾(X, Y) = ( (1/n) · ( min_π Σᵢ₌₁ᵐ d⁽ᶜ⁾(xᵢ, y_π(i))ᵖ + cᵖ · (n − m) ) )^(1/p)

(swap X and Y when m > n); d = 0 when both sets are empty and c when exactly one is. The minimum over
assignments π is found with scipy.optimize.linear_sum_assignment on the matrix of d⁽ᶜ⁾ᵖ.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np
from scipy.optimize import linear_sum_assignment

from uavnav.errors import TrackingError


def _points(a: object) -> np.ndarray:
    arr = np.asarray(a, dtype=float)
    if arr.size == 0:
        return np.zeros((0, 3 if arr.ndim < 2 else arr.shape[-1]))
    return arr.reshape(-1, arr.shape[-1]) if arr.ndim >= 2 else arr.reshape(1, -1)


def ospa(x: object, y: object, c: float = 10.0, p: float = 2.0) -> float:
    """OSPA distance between two point sets (rows are points), cut-off ``c`` metres, order ``p``."""
    if not c > 0 or not 1 <= p < np.inf:
        raise TrackingError(f"OSPA needs c > 0 and 1 <= p < inf, got c={c!r}, p={p!r}")
    xs, ys = _points(x), _points(y)
    m, n = len(xs), len(ys)
    if m == 0 and n == 0:
        return 0.0
    if m == 0 or n == 0:
        return float(c)
    if m > n:
        xs, ys, m, n = ys, xs, n, m
    dist = np.linalg.norm(xs[:, None, :] - ys[None, :, :], axis=-1)
    cost = np.minimum(dist, c) ** p
    rows, cols = linear_sum_assignment(cost)
    total = cost[rows, cols].sum() + c**p * (n - m)
    return float((total / n) ** (1.0 / p))


def rmse(errors_m: Sequence[np.ndarray] | np.ndarray) -> float:
    """Root-mean-square of Euclidean error vectors (rows); NaN for no errors."""
    e = np.atleast_2d(np.asarray(errors_m, dtype=float))
    if e.size == 0:
        return float("nan")
    return float(np.sqrt(np.mean(np.sum(e**2, axis=1))))


@dataclass
class TrackingScore:
    """Accumulates OSPA per scan and position errors of tracks paired with truth, over a run.

    Pairs come from the same optimal assignment OSPA uses; a pair farther apart than ``c`` is a miss,
    not an error sample. ``after_s`` drops samples before convergence from the RMSE (not from OSPA).
    """

    c: float = 10.0
    p: float = 2.0
    ospa_values: list[float] = field(default_factory=list)
    errors_m: list[np.ndarray] = field(default_factory=list)

    def add(self, estimates_enu_m: object, truths_enu_m: object, *, count_error: bool = True) -> float:
        est, tru = _points(estimates_enu_m), _points(truths_enu_m)
        value = ospa(est, tru, self.c, self.p)
        self.ospa_values.append(value)
        if count_error and len(est) and len(tru):
            dist = np.linalg.norm(est[:, None, :] - tru[None, :, :], axis=-1)
            rows, cols = linear_sum_assignment(np.minimum(dist, self.c))
            for r, k in zip(rows, cols, strict=True):
                if dist[r, k] < self.c:
                    self.errors_m.append(est[r] - tru[k])
        return value

    @property
    def rmse_m(self) -> float:
        return rmse(np.array(self.errors_m).reshape(-1, 3))

    @property
    def mean_ospa_m(self) -> float:
        return float(np.mean(self.ospa_values)) if self.ospa_values else float("nan")
