"""The fleet's shared coverage map and the search's units of work.

:class:`CoverageMap` holds, per grid cell, when any vehicle's sensor last saw it (the sensor model of
uavnav.world.sensing: every cell whose centre is within the radius). :func:`sweep_plan` lays the
lawnmower lanes of every search layer (uavnav.fleet.layers) over the grid and cuts each lane into
chunks about one lane spacing long; a chunk answers for the box of cells its stretch of lane sees in
full (the lane's strip, the layer's slab of heights). :func:`chunks_to_do` says which chunks still hold
free cells not seen since a given time: what one vehicle saw while chasing, another need not sweep.

Lane geometry (as uavnav.runner.search): lanes run east-west, ``2 · r · overlap`` apart, the first and
last half a spacing in from the edges, their ends in from the side edges by half of
√(r² − (spacing/2)²) so that the corners are covered too.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from uavnav.fleet.layers import SearchLayers
from uavnav.world.grid import GridSpec
from uavnav.world.sensing import Observation, SensorModel


class CoverageMap:
    """When each cell was last seen by any sensor (``-inf``: never)."""

    def __init__(self, grid: GridSpec) -> None:
        self.grid = grid
        self.last_seen_s = np.full(grid.size_cells, -np.inf, dtype=np.float64)

    def add_cells(self, cells: np.ndarray, time_s: float) -> None:
        """Cells (N, 3) seen at ``time_s`` (a later time never goes back to an earlier one)."""
        c = np.asarray(cells, dtype=np.intp).reshape(-1, 3)
        if len(c) == 0:
            return
        idx = (c[:, 0], c[:, 1], c[:, 2])
        self.last_seen_s[idx] = np.maximum(self.last_seen_s[idx], float(time_s))

    def add_observation(self, obs: Observation) -> None:
        """What one sensor sweep saw (any vehicle's)."""
        self.add_cells(obs.cells, obs.time_s)

    def add_view(self, sensor: SensorModel, pos_enu_m: np.ndarray, time_s: float) -> None:
        """What ``sensor`` sees from ``pos_enu_m`` at ``time_s``."""
        self.add_cells(sensor.cells_in_range(self.grid, pos_enu_m), time_s)

    def seen(self, since_s: float = -math.inf) -> np.ndarray:
        """(X, Y, Z) bool: seen (ever, and at or after ``since_s``)."""
        return (self.last_seen_s >= since_s) & (self.last_seen_s > -np.inf)


@dataclass(frozen=True)
class SweepChunk:
    """A stretch of one lane in one layer: flown from ``a_enu_m`` to ``b_enu_m`` (west to east), it sees
    every cell of ``box`` (index slices x, y, z, half-open)."""

    layer: int
    lane: int
    index: int                     # along the lane, west to east
    a_enu_m: np.ndarray
    b_enu_m: np.ndarray
    box: tuple[slice, slice, slice]

    @property
    def length_m(self) -> float:
        return float(np.linalg.norm(self.b_enu_m - self.a_enu_m))


@dataclass(frozen=True)
class SweepPlan:
    """Every chunk of every lane of every layer; ``lane_y_m`` the lanes' north coordinates."""

    layers: SearchLayers
    lane_y_m: np.ndarray
    spacing_m: float
    chunks: tuple[SweepChunk, ...]
    n_along: int                   # chunks per lane

    def column(self, k: int) -> tuple[int, int]:
        """(lane, index along the lane) of chunk ``k``."""
        c = self.chunks[k]
        return c.lane, c.index


def lane_geometry(grid: GridSpec, half_width_m: float, overlap: float = 0.8
                  ) -> tuple[np.ndarray, float, float, float]:
    """-> (lane north coordinates, spacing, west end, east end) for lanes seeing ``half_width_m`` either
    side (see the module docstring)."""
    ext = grid.extent_m
    half = grid.cell_size_m / 2.0
    x_lo, y_lo = -half, -half
    x_hi, y_hi = ext[0] - half, ext[1] - half
    r = half_width_m
    spacing = 2.0 * r * overlap
    corner = math.sqrt(max(r**2 - (spacing / 2.0) ** 2, 0.0))
    inset = min(0.5 * corner, (x_hi - x_lo) / 2.0)
    edge = min(spacing / 2, (y_hi - y_lo) / 2)
    n_lanes = max(1, math.ceil((y_hi - y_lo - 2 * edge) / spacing) + 1)
    ys = np.linspace(y_lo + edge, y_hi - edge, n_lanes)
    return ys, spacing, x_lo + inset, x_hi - inset


def _index_range(lo_m: float, hi_m: float, s: float, n: int, last: bool) -> slice:
    """Cells whose centre lies in [lo, hi) ([lo, hi] for the last piece), clipped to 0..n."""
    a = max(0, math.ceil(lo_m / s - 1e-9))
    b = math.floor(hi_m / s + 1e-9) + 1 if last else math.ceil(hi_m / s - 1e-9)
    return slice(a, max(a, min(n, b)))


def sweep_plan(grid: GridSpec, layers: SearchLayers, *, overlap: float = 0.8,
               chunk_m: float | None = None) -> SweepPlan:
    """The chunks of the layered sweep over the whole grid (see the module docstring); ``chunk_m``:
    about how long a chunk is (default: one lane spacing)."""
    s = grid.cell_size_m
    nx, ny, nz = grid.size_cells
    ys, spacing, xa, xb = lane_geometry(grid, layers.half_width_m, overlap)
    n_along = max(1, round((xb - xa) / (chunk_m or spacing)))
    xs = np.linspace(xa, xb, n_along + 1)
    # the strips between lanes split at the midpoints; the outer ones reach the grid's edges
    y_cuts = [-s / 2, *((ys[:-1] + ys[1:]) / 2), grid.extent_m[1] - s / 2]
    x_cuts = [-s / 2, *xs[1:-1], grid.extent_m[0] - s / 2]
    # each layer answers for the cell layers whose centres lie in its slab of the band
    iz = np.arange(max(0, round(layers.band_m[0] / s)), min(nz - 1, round(layers.band_m[1] / s)) + 1)
    mids = [(a + b) / 2 for a, b in zip(layers.alts_m, layers.alts_m[1:], strict=False)]
    layer_of = np.searchsorted(np.array(mids), iz * s, side="right")
    chunks = []
    for k, alt in enumerate(layers.alts_m):
        mine = iz[layer_of == k]
        zs = slice(int(mine[0]), int(mine[-1]) + 1) if len(mine) else slice(0, 0)
        for j, y in enumerate(ys):
            yb = _index_range(y_cuts[j], y_cuts[j + 1], s, ny, j == len(ys) - 1)
            for i in range(n_along):
                xbox = _index_range(x_cuts[i], x_cuts[i + 1], s, nx, i == n_along - 1)
                chunks.append(SweepChunk(k, j, i, np.array([xs[i], y, alt]), np.array([xs[i + 1], y, alt]),
                                         (xbox, yb, zs)))
    return SweepPlan(layers, ys, spacing, tuple(chunks), n_along)


def chunks_to_do(plan: SweepPlan, coverage: CoverageMap, known_occupied: np.ndarray | None = None, *,
                 since_s: float = -math.inf, done_fraction: float = 0.95) -> np.ndarray:
    """(len(chunks),) bool: the chunk's box still has free cells (not known occupied: a building hides
    no target) of which less than ``done_fraction`` were seen at or after ``since_s``."""
    seen = coverage.seen(since_s)
    free = np.ones(coverage.grid.size_cells, bool) if known_occupied is None else ~known_occupied
    out = np.zeros(len(plan.chunks), dtype=bool)
    for k, c in enumerate(plan.chunks):
        f = free[c.box]
        n = int(f.sum())
        if n:
            out[k] = int((seen[c.box] & f).sum()) < done_fraction * n
    return out


NEVER_S = -1e9       # "never seen" as a time: older than any, and arithmetic still works


def chunk_seen_s(plan: SweepPlan, coverage: CoverageMap) -> np.ndarray:
    """(len(chunks),) when each chunk's box was seen: the median over its cells (``NEVER_S`` if most were
    never seen)."""
    t = np.where(np.isfinite(coverage.last_seen_s), coverage.last_seen_s, NEVER_S)
    return np.array([float(np.median(t[c.box])) if t[c.box].size else NEVER_S for c in plan.chunks])
