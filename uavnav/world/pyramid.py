"""Resolution pyramid of an occupancy grid (the paper's multi-resolution abstract levels).

Level 0 is the grid itself; level k+1 halves every axis (rounding up), and a coarse cell is occupied
exactly when any of its up to 2×2×2 children is. The hierarchical planners plan on the coarse levels.
"""

from __future__ import annotations

import numpy as np


def coarsen(occ: np.ndarray) -> np.ndarray:
    """One level up: (X, Y, Z) bool -> (ceil(X/2), ceil(Y/2), ceil(Z/2)) bool, any-child-occupied."""
    occ = np.asarray(occ, dtype=bool)
    pad = [(0, s % 2) for s in occ.shape]
    if any(p for _, p in pad):
        occ = np.pad(occ, pad, constant_values=False)
    x, y, z = (s // 2 for s in occ.shape)
    return occ.reshape(x, 2, y, 2, z, 2).any(axis=(1, 3, 5))


def build_pyramid(occ: np.ndarray, min_size: int = 4, max_levels: int | None = None) -> list[np.ndarray]:
    """Levels [fine, ..., coarse]; stops before any axis would drop below ``min_size`` cells."""
    levels = [np.asarray(occ, dtype=bool)]
    while max_levels is None or len(levels) < max_levels:
        nxt_shape = tuple((s + 1) // 2 for s in levels[-1].shape)
        if min(nxt_shape) < min_size:
            break
        levels.append(coarsen(levels[-1]))
    return levels
