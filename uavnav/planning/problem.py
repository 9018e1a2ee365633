"""The planning problem and the path encoding the optimizers search over.

A path is ``start -> w_1 .. w_K -> goal``. The optimizers do not move free points anywhere in the cube:
each waypoint is encoded *relative to a corridor*, ``w_j = c_j + F_j · x_j``, where ``c_j`` is a
reference point (on the straight start–goal line on the coarsest level, on the coarser level's solution
below it), ``F_j`` a 3×3 frame and ``x_j`` the optimizer's 3 numbers for that waypoint, bounded by a
per-axis half width. ``x = 0`` is the reference path itself, so seeding an optimizer with zeros seeds it
with the coarser solution.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass

import numpy as np

from uavnav.errors import PlanningError
from uavnav.planning.traversal import Padded


@dataclass(frozen=True)
class PlanProblem:
    """A validated problem: occupancy (X, Y, Z) bool (never modified) and integer start/goal cells."""

    occupancy: np.ndarray
    start: np.ndarray
    goal: np.ndarray

    @functools.cached_property
    def grid(self) -> Padded:
        """The padded lookup of the occupancy, built once per problem."""
        return Padded(self.occupancy)

    @classmethod
    def create(cls, occupancy: object, start: object, goal: object) -> PlanProblem:
        """Check the input and raise :class:`PlanningError` naming what is wrong."""
        if not isinstance(occupancy, np.ndarray):
            raise PlanningError("occupancy must be a numpy bool array (X, Y, Z), got "
                                f"{type(occupancy).__name__}")
        if occupancy.dtype != np.bool_:
            raise PlanningError(f"occupancy must have dtype bool, got {occupancy.dtype}")
        if occupancy.ndim != 3 or min(occupancy.shape) < 1:
            raise PlanningError(f"occupancy must be 3-D (X, Y, Z) with every axis >= 1, got shape "
                                f"{occupancy.shape}")
        cells = []
        for name, value in (("start", start), ("goal", goal)):
            arr = np.asarray(value)
            if arr.shape != (3,):
                raise PlanningError(f"{name} must be 3 integer cell indices (x, y, z), got {value!r}")
            if not (np.issubdtype(arr.dtype, np.integer)
                    or (np.issubdtype(arr.dtype, np.floating) and np.all(np.isfinite(arr))
                        and np.all(arr == np.round(arr)))):
                raise PlanningError(f"{name} must be integer cell indices, got {value!r}")
            idx = arr.astype(np.int64)
            if np.any(idx < 0) or np.any(idx >= np.asarray(occupancy.shape)):
                raise PlanningError(f"{name} {tuple(int(v) for v in idx)} is outside the grid of shape "
                                    f"{occupancy.shape}")
            if occupancy[tuple(idx)]:
                raise PlanningError(f"{name} {tuple(int(v) for v in idx)} is inside an occupied cell")
            cells.append(idx)
        occ = occupancy.view()
        occ.flags.writeable = False  # a planner bug must not be able to modify the caller's map
        return cls(occ, cells[0], cells[1])


def _frame(direction: np.ndarray) -> np.ndarray:
    """Columns: unit tangent, and two unit normals spanning the plane perpendicular to it."""
    n = float(np.linalg.norm(direction))
    t = direction / n if n > 0 else np.array([1.0, 0.0, 0.0])
    helper = np.array([0.0, 0.0, 1.0]) if abs(t[2]) < 0.9 else np.array([1.0, 0.0, 0.0])
    n1 = np.cross(t, helper)
    n1 /= np.linalg.norm(n1)
    n2 = np.cross(t, n1)
    return np.stack([t, n1, n2], axis=1)


@dataclass(frozen=True)
class Corridor:
    """``w_j = clip(c_j + F_j · x_j)``; ``x`` is flat (3K,), bounded by ±``half_width`` (K, 3)."""

    centers: np.ndarray
    frames: np.ndarray
    half_width: np.ndarray
    shape: tuple[int, int, int]

    @property
    def dim(self) -> int:
        return 3 * len(self.centers)

    @property
    def bounds(self) -> np.ndarray:
        hw = self.half_width.reshape(-1)
        return np.stack([-hw, hw], axis=1)

    def decode(self, x: np.ndarray) -> np.ndarray:
        """(P, 3K) -> (P, K, 3) waypoints in cell coordinates, clipped into the grid."""
        x = np.asarray(x, dtype=float).reshape(len(x), -1, 3)
        w = self.centers[None] + np.einsum("kij,pkj->pki", self.frames, x)
        return np.clip(w, 0.0, np.asarray(self.shape, dtype=float) - 1.0)

    @classmethod
    def straight(cls, start: np.ndarray, goal: np.ndarray, k: int, shape: tuple[int, int, int],
                 lateral: float | None = None) -> Corridor:
        """K reference points evenly spaced on the start–goal line; lateral offsets may span the grid."""
        start = np.asarray(start, dtype=float)
        goal = np.asarray(goal, dtype=float)
        s = (np.arange(1, k + 1) / (k + 1))[:, None]
        centers = start + s * (goal - start)
        frame = _frame(goal - start)
        spacing = float(np.linalg.norm(goal - start)) / (k + 1)
        lat = float(max(shape)) if lateral is None else lateral
        hw = np.tile([max(0.5 * spacing, 0.5), lat, lat], (k, 1))
        return cls(centers, np.repeat(frame[None], k, axis=0), hw, tuple(shape))

    @classmethod
    def around(cls, path: np.ndarray, half_width: float, shape: tuple[int, int, int]) -> Corridor:
        """Reference = the interior vertices of ``path`` plus the midpoint of every segment."""
        path = np.asarray(path, dtype=float)
        mids = 0.5 * (path[:-1] + path[1:])
        pts = np.empty((2 * len(path) - 1, 3))
        pts[0::2] = path
        pts[1::2] = mids
        centers = pts[1:-1]
        k = len(centers)
        frames = np.repeat(np.eye(3)[None], k, axis=0)
        return cls(centers, frames, np.full((k, 3), float(half_width)), tuple(shape))
