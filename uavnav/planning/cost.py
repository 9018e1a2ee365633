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

import itertools
from dataclasses import dataclass

import numpy as np

from uavnav.planning.traversal import PaddedField, inside_length, padded, weighted_length

TURN_TOL_RAD = np.deg2rad(1.0)


@dataclass(frozen=True)
class CostWeights:
    """k1, k2, k3 of the paper plus the collision weight. Lengths are in finest-level cells."""

    k1: float = 1.0
    k2: float = 0.5
    k3: float = 2.0
    # The planner's own terms are multiples of k1 (cost per cell of length), so they keep their meaning
    # whatever unit the scenario's k1 is given in.
    k_collision: float = 50.0  # × k1 per cell of path inside obstacles
    k_hit: float = 20.0        # × k1 per blocked segment: no collision is ever worth a shortcut
    k_density: float = 1.0     # × k1 per cell of length per unit occupied fraction (coarse soft levels)
    k_solid: float = 0.0       # × k1 per cell of length through a fully blocked coarse cell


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
    the same on every level of the pyramid. ``left_field``, if given, is the distance to the goal through
    free cells (:func:`geodesic_to_goal`); C_left then measures the distance still to go around the
    obstacles instead of straight through them, which tells the swarm which way round is shorter.
    """

    def __init__(self, occ: np.ndarray, goal: np.ndarray, weights: CostWeights, scale: float = 1.0,
                 visited: np.ndarray | None = None, left_field: np.ndarray | None = None) -> None:
        self.occ = padded(occ)
        self.left_field = left_field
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
        euclid = np.linalg.norm(self.goal - stop, axis=1)
        if self.left_field is not None:
            # Distance to go through the known free space: the cell just before the entry point.
            a, b = paths[rows, fs], paths[rows, fs + 1]
            seg_len = np.maximum(np.linalg.norm(b - a, axis=1), 1e-12)
            back = a + np.maximum(tf - 1e-3 / seg_len, 0.0)[:, None] * (b - a)
            cells = np.clip(np.floor(back + 0.5).astype(np.intp), 0, np.asarray(self.left_field.shape) - 1)
            geo = self.left_field[cells[:, 0], cells[:, 1], cells[:, 2]]
            cut_off = 2.0 * euclid + max(self.left_field.shape)
            euclid = np.where(np.isfinite(geo), np.maximum(geo, euclid), cut_off)
        left = np.where(first_seg >= 0, euclid, 0.0)
        turns = turn_angles(paths).sum(axis=1) if n > 2 else np.zeros(p)
        s = self.scale
        n_hit = (inside > 0).sum(axis=1)
        total = (self.w.k1 * length * s + self.w.k2 * turns + self.w.k3 * left * s
                 + self.w.k1 * (self.w.k_collision * inside.sum(axis=1) * s + self.w.k_hit * n_hit))
        return {"length": length * s, "turns_rad": turns, "left": left * s,
                "collision": inside.sum(axis=1) * s, "total": total}

    def __call__(self, paths: np.ndarray) -> np.ndarray:
        return self.terms(paths)["total"]

    def single(self, path: np.ndarray) -> CostTerms:
        """All terms of one polyline (N, 3)."""
        t = self.terms(np.asarray(path, dtype=float)[None])
        return CostTerms(*(float(t[k][0]) for k in ("length", "turns_rad", "left", "collision", "total")))


def geodesic_to_goal(occ: np.ndarray, goal_cell: np.ndarray) -> np.ndarray:
    """Shortest 26-connected distance (cells) from every free cell to ``goal_cell``; inf where blocked
    or cut off. Dijkstra (scipy.sparse.csgraph) on the free cells; meant for small coarse levels."""
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import dijkstra

    shape = occ.shape
    n = occ.size
    idx = np.arange(n).reshape(shape)
    free = ~np.asarray(occ, dtype=bool)
    goal_cell = tuple(int(v) for v in goal_cell)
    free[goal_cell] = True
    rows, cols, w = [], [], []
    for d in itertools.product((-1, 0, 1), repeat=3):
        if d <= (0, 0, 0):  # each undirected edge once
            continue
        sa = tuple(slice(max(0, -k), s - max(0, k)) for k, s in zip(d, shape, strict=True))
        sb = tuple(slice(max(0, k), s - max(0, -k)) for k, s in zip(d, shape, strict=True))
        m = free[sa] & free[sb]
        rows.append(idx[sa][m])
        cols.append(idx[sb][m])
        w.append(np.full(int(m.sum()), np.sqrt(float(sum(abs(k) for k in d)))))
    g = coo_matrix((np.concatenate(w), (np.concatenate(rows), np.concatenate(cols))), shape=(n, n)).tocsr()
    dist = dijkstra(g, directed=False, indices=int(np.ravel_multi_index(goal_cell, shape)))
    return dist.reshape(shape)


class DensityCost:
    """Cost on a coarse *soft* level: ``k1·length + k2·turns + ∫ (k_density·d + k_solid·[d = 1]) ds``.

    A soft level holds, per coarse cell, the fraction of its fine cells that are occupied (mean
    pooling, not the any-child rule), so a coarse plan is drawn towards sparse space and around solid
    buildings without declaring cluttered-but-passable space blocked. Units as in :class:`PathCost`.
    """

    def __init__(self, density: np.ndarray, weights: CostWeights, scale: float = 1.0) -> None:
        # A fully blocked coarse cell (a wall or solid across it) is charged as a collision would be.
        d = np.asarray(density, dtype=float)
        per_cell = weights.k1 * (weights.k_density * d + weights.k_solid * (d >= 1.0 - 1e-9))
        self.field = PaddedField(per_cell, outside=weights.k1 * (weights.k_density + weights.k_solid))
        self.w = weights
        self.scale = float(scale)

    def __call__(self, paths: np.ndarray) -> np.ndarray:
        paths = np.asarray(paths, dtype=float)
        p, n, _ = paths.shape
        dens = weighted_length(self.field, paths[:, :-1].reshape(-1, 3), paths[:, 1:].reshape(-1, 3))
        dens = dens.reshape(p, n - 1).sum(axis=1)
        length = np.linalg.norm(np.diff(paths, axis=1), axis=2).sum(axis=1)
        turns = turn_angles(paths).sum(axis=1) if n > 2 else np.zeros(p)
        s = self.scale
        return self.w.k1 * length * s + self.w.k2 * turns + dens * s


def density_pyramid(occ: np.ndarray, levels: int, measure: str = "mean") -> list[np.ndarray]:
    """Per-cell "how blocked" value in [0, 1] on levels 0..levels-1 (level 0 is occ as 0/1).

    ``"mean"`` (default): the occupied fraction of the fine cells in the block. ``"mean+walls"``: the
    same, except 1 where a wall blocks every line along some axis. ``"lines"``: for each axis, the
    fraction of the block's axis-parallel lines of fine cells that hit an occupied cell, maximised over
    the three axes — a thin wall across a block counts as 1 (no line gets through), where its mean
    would be a small 1/2**level; scattered clutter counts about as its shadow.
    """
    occ = np.asarray(occ, dtype=bool)
    out = [occ.astype(float)]
    for lvl in range(1, levels):
        b = 2**lvl
        pad = [(0, (-s) % b) for s in occ.shape]
        o = np.pad(occ, pad, constant_values=False) if any(p for _, p in pad) else occ
        x, y, z = (s // b for s in o.shape)
        blocks = o.reshape(x, b, y, b, z, b)
        mean = blocks.mean(axis=(1, 3, 5))
        if measure == "mean":
            out.append(mean)
            continue
        lx = blocks.any(axis=1).mean(axis=(2, 4))   # lines along x: any over x, fraction over (y, z)
        ly = blocks.any(axis=3).mean(axis=(1, 4))
        lz = blocks.any(axis=5).mean(axis=(1, 3))
        lines = np.maximum(np.maximum(lx, ly), lz)
        if measure == "lines":
            out.append(lines)
        else:  # "mean+walls": the occupied fraction, but 1 where no line gets through (a wall)
            out.append(np.where(lines >= 1.0, 1.0, mean))
    return out
