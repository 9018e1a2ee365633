"""The paper's path cost, evaluated for a whole population of polylines at once.

Verma, Saxena & Tiwari, "Robot navigation and target capturing using nature-inspired approaches in a
dynamic environment", eq. (7):

    C_total = k1 · C_length + k2 · C_turns + k3 · C_left

* ``C_length`` — the polyline's Euclidean length (in finest-level cells).
* ``C_turns``  — the sum of the turning angles at the interior vertices, in radians (the paper leaves the
  measure open; an angle sum is continuous, so the swarm can follow it; ``turns`` in a result counts the
  vertices turning by more than :data:`TURN_TOL_RAD`).
* ``C_left``   — the distance still to go when an obstacle stops the path: from the point where the path
  first enters an occupied cell to the goal (0 for a collision-free path).

To these we add ``k_collision · C_collision``, the length of the path inside occupied cells from an exact
voxel traversal of every segment (:mod:`uavnav.planning.traversal`). The paper's ``C_left`` alone is
flat almost everywhere for a swarm; the inside-length term gives it a slope out of the obstacles.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from uavnav.planning.traversal import inside_length, padded

TURN_TOL_RAD = np.deg2rad(1.0)


@dataclass(frozen=True)
class CostWeights:
    """k1, k2, k3 of the paper plus the collision weight. Lengths are in finest-level cells."""

    k1: float = 1.0
    k2: float = 0.5
    k3: float = 2.0
    k_collision: float = 50.0


@dataclass(frozen=True)
class CostTerms:
    """The separate terms of one path's cost, and the total."""

    length: float
    turns_rad: float
    left: float
    collision: float
    total: float


def turn_angles(paths: np.ndarray) -> np.ndarray:
    """Turning angle (rad) at each interior vertex: (P, N, 3) -> (P, N-2). Zero-length legs turn 0."""
    d = np.diff(paths, axis=1)
    n = np.linalg.norm(d, axis=2)
    u = d / np.where(n > 0, n, 1.0)[..., None]
    cos = np.clip((u[:, :-1] * u[:, 1:]).sum(axis=2), -1.0, 1.0)
    ang = np.arccos(cos)
    return np.where((n[:, :-1] > 0) & (n[:, 1:] > 0), ang, 0.0)


def count_turns(path: np.ndarray) -> int:
    """Vertices of a polyline where the direction changes by more than TURN_TOL_RAD."""
    path = np.asarray(path, dtype=float)
    if len(path) < 3:
        return 0
    return int((turn_angles(path[None])[0] > TURN_TOL_RAD).sum())


def polyline_length(path: np.ndarray) -> float:
    path = np.asarray(path, dtype=float)
    return float(np.linalg.norm(np.diff(path, axis=0), axis=1).sum()) if len(path) > 1 else 0.0


class PathCost:
    """Scores polylines ``start -> waypoints -> goal`` on one occupancy level.

    ``scale`` converts this level's cell lengths into finest-level cells (2**level), so the weights mean
    the same on every level of the pyramid.
    """

    def __init__(self, occ: np.ndarray, goal: np.ndarray, weights: CostWeights, scale: float = 1.0,
                 visited: np.ndarray | None = None) -> None:
        self.occ = padded(occ)
        self.visited = visited
        self.goal = np.asarray(goal, dtype=float)
        self.w = weights
        self.scale = float(scale)

    def terms(self, paths: np.ndarray) -> dict[str, np.ndarray]:
        """Cost terms for (P, N, 3) polylines -> dict of (P,) arrays (finest-level cell units)."""
        paths = np.asarray(paths, dtype=float)
        p, n, _ = paths.shape
        a = paths[:, :-1].reshape(-1, 3)
        b = paths[:, 1:].reshape(-1, 3)
        inside, t_first = inside_length(self.occ, a, b, self.visited)
        inside = inside.reshape(p, n - 1)
        t_first = t_first.reshape(p, n - 1)
        seg = np.linalg.norm(paths[:, 1:] - paths[:, :-1], axis=2)
        length = seg.sum(axis=1)
        hit = np.isfinite(t_first)
        first_seg = np.where(hit.any(axis=1), np.argmax(hit, axis=1), -1)
        rows = np.arange(p)
        fs = np.maximum(first_seg, 0)
        tf = np.where(first_seg >= 0, t_first[rows, fs], 0.0)
        stop = paths[rows, fs] + tf[:, None] * (paths[rows, fs + 1] - paths[rows, fs])
        left = np.where(first_seg >= 0, np.linalg.norm(self.goal - stop, axis=1), 0.0)
        turns = turn_angles(paths).sum(axis=1) if n > 2 else np.zeros(p)
        s = self.scale
        total = (self.w.k1 * length * s + self.w.k2 * turns + self.w.k3 * left * s
                 + self.w.k_collision * inside.sum(axis=1) * s)
        return {"length": length * s, "turns_rad": turns, "left": left * s,
                "collision": inside.sum(axis=1) * s, "total": total}

    def __call__(self, paths: np.ndarray) -> np.ndarray:
        return self.terms(paths)["total"]

    def single(self, path: np.ndarray) -> CostTerms:
        """All terms of one polyline (N, 3)."""
        t = self.terms(np.asarray(path, dtype=float)[None])
        return CostTerms(*(float(t[k][0]) for k in ("length", "turns_rad", "left", "collision", "total")))
