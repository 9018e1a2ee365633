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


# The 8 child offsets of a coarse cell, (8, 3).
_CHILD_OFFSETS = np.array([[i, j, k] for i in (0, 1) for j in (0, 1) for k in (0, 1)], dtype=np.intp)


class IncrementalPyramid:
    """A resolution pyramid kept in step with its level-0 grid at the cost of the changed cells only.

    ``levels[0]`` is the fine grid (owned by the pyramid: change it through :meth:`set_cells` or call
    :meth:`update` with the cells you changed in place). A change at fine cell ``c`` can only affect coarse
    cell ``c >> k`` at level ``k``, so each level recomputes just the parents of the changed cells from
    their (up to 8) children: O(changed cells × levels), not O(grid).
    """

    def __init__(self, occ: np.ndarray, min_size: int = 4, max_levels: int | None = None) -> None:
        self.levels: list[np.ndarray] = [np.array(lvl, dtype=bool) for lvl in
                                         build_pyramid(occ, min_size=min_size, max_levels=max_levels)]

    def __len__(self) -> int:
        return len(self.levels)

    def __getitem__(self, level: int) -> np.ndarray:
        return self.levels[level]

    @property
    def fine(self) -> np.ndarray:
        return self.levels[0]

    def set_cells(self, cells: np.ndarray, value: bool | np.ndarray) -> None:
        """Set level-0 ``cells`` ((N, 3) int) to ``value`` (scalar or (N,) bool); update the coarse levels."""
        cells = np.asarray(cells, dtype=np.intp).reshape(-1, 3)
        if len(cells) == 0:
            return
        self.levels[0][cells[:, 0], cells[:, 1], cells[:, 2]] = value
        self.update(cells)

    def update(self, cells: np.ndarray) -> None:
        """Recompute the coarse cells above the given changed level-0 ``cells`` ((N, 3) int)."""
        changed = np.asarray(cells, dtype=np.intp).reshape(-1, 3)
        for k in range(1, len(self.levels)):
            if len(changed) == 0:
                return
            # (unique flat indices: np.unique over rows sorts structured views, several times slower)
            shape = self.levels[k].shape
            up = changed >> 1
            flat = np.unique(np.ravel_multi_index((up[:, 0], up[:, 1], up[:, 2]), shape))
            parents = np.stack(np.unravel_index(flat, shape), axis=1)
            child = self.levels[k - 1]
            kids = parents[:, None, :] * 2 + _CHILD_OFFSETS[None, :, :]          # (P, 8, 3)
            inside = np.all(kids < np.array(child.shape), axis=2)                # odd sizes: no child
            kids = np.minimum(kids, np.array(child.shape) - 1)
            vals = child[kids[..., 0], kids[..., 1], kids[..., 2]] & inside
            new = vals.any(axis=1)
            lvl = self.levels[k]
            old = lvl[parents[:, 0], parents[:, 1], parents[:, 2]]
            lvl[parents[:, 0], parents[:, 1], parents[:, 2]] = new
            changed = parents[old != new]                                         # stop where nothing moved
