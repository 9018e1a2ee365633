"""Global nearest-neighbour association: one detection per track at most, minimum total cost.

The cost of pairing track i with detection j is the negative log-likelihood up to a constant,

    c_ij = d²_ij + ln det S_i        (d² from the gate; +inf outside it)

so a coasting track with a swollen covariance does not steal a detection from a sharp one. The optimal
assignment is found with the Hungarian / Jonker–Volgenant solver, scipy.optimize.linear_sum_assignment;
gated-out pairs are given a large finite cost and dropped from the answer.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol

import numpy as np
from scipy.optimize import linear_sum_assignment


class Associator(Protocol):
    """Pairs tracks with detections from a cost matrix (+inf = not allowed)."""

    def associate(self, cost: np.ndarray) -> list[tuple[int, int]]: ...


@dataclass(frozen=True)
class GlobalNearestNeighbour:
    """GNN by linear_sum_assignment over finite costs."""

    def associate(self, cost: np.ndarray) -> list[tuple[int, int]]:
        cost = np.asarray(cost, dtype=float)
        if cost.size == 0:
            return []
        finite = np.isfinite(cost)
        if not finite.any():
            return []
        big = 1e6 + 2.0 * np.abs(cost[finite]).max() * cost.size  # larger than any sum of real costs
        rows, cols = linear_sum_assignment(np.where(finite, cost, big))
        return [(int(r), int(c)) for r, c in zip(rows, cols, strict=True) if finite[r, c]]


def gnn_cost(d2: np.ndarray, logdet: np.ndarray) -> np.ndarray:
    """c_ij = d²_ij + ln det S_i, +inf where the gate said no."""
    return d2 + logdet[:, None]
