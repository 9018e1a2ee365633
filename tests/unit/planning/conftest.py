"""Small worlds for the planner tests (tiny grids keep the suite fast)."""

from __future__ import annotations

import numpy as np
import pytest


def wall_world(n: int = 16) -> np.ndarray:
    """An n³ grid with a wall at x = n/2 open only in its far top quarter (y, z >= n/2)."""
    occ = np.zeros((n, n, n), dtype=bool)
    occ[n // 2, :, :] = True
    occ[n // 2, n // 2:, n // 2:] = False
    return occ


@pytest.fixture
def wall() -> np.ndarray:
    return wall_world()
