"""Grid geometry the runner needs: the planning map with its safety margin, line-of-sight, nearest free
cell, and the exact distance from a point to the nearest occupied cell.

A cell ``i`` spans ``[(i − ½) · s, (i + ½) · s)`` on each axis (s = cell size, see uavnav.world.grid), so
the distance from a point p to an occupied cell is the point-to-box distance

    d(p, cell) = ‖ max(0, |p − c| − s/2) ‖,   c = i · s.
"""

from __future__ import annotations

import itertools
import math

import numpy as np
from scipy import ndimage

from uavnav.world.grid import GridSpec


def margin_cells(safety_margin_m: float, cell_size_m: float) -> int:
    """Cells of dilation that keep a path through free cell interiors at least the margin away."""
    return max(0, math.ceil(safety_margin_m / cell_size_m - 1e-9))


def planning_occupancy(known: np.ndarray, safety_margin_m: float, cell_size_m: float) -> np.ndarray:
    """Known occupancy grown by the safety margin (26-neighbourhood dilation), for the planner.

    A path that never enters the interior of a dilated cell stays ≥ one cell (≥ the margin) away from
    every known obstacle.
    """
    k = margin_cells(safety_margin_m, cell_size_m)
    if k == 0:
        return known.copy()
    return ndimage.binary_dilation(known, structure=np.ones((3, 3, 3), bool), iterations=k)


def free_cell_near(occ: np.ndarray, cell: np.ndarray, max_radius_cells: int = 6) -> np.ndarray | None:
    """The free in-grid cell nearest to ``cell`` (Euclidean in cells), or None within the radius."""
    c = np.clip(np.asarray(cell, dtype=np.intp), 0, np.array(occ.shape) - 1)
    if not occ[tuple(c)]:
        return c
    r = np.arange(-max_radius_cells, max_radius_cells + 1)
    off = np.stack(np.meshgrid(r, r, r, indexing="ij"), -1).reshape(-1, 3)
    off = off[np.argsort((off**2).sum(1), kind="stable")]
    cand = c + off
    ok = np.all((cand >= 0) & (cand < np.array(occ.shape)), axis=1)
    cand = cand[ok]
    free = ~occ[cand[:, 0], cand[:, 1], cand[:, 2]]
    return cand[np.argmax(free)] if free.any() else None


def segment_is_free(occ: np.ndarray, grid: GridSpec, a_enu_m: np.ndarray, b_enu_m: np.ndarray,
                    step_cells: float = 0.1) -> bool:
    """No sample every ``step_cells`` along a→b lies in an occupied or out-of-grid cell."""
    a = grid.enu_to_fcell(a_enu_m)
    b = grid.enu_to_fcell(b_enu_m)
    n = max(2, int(np.linalg.norm(b - a) / step_cells) + 2)
    # (repeated cells are looked up twice: cheaper than np.unique over rows)
    pts = np.floor(a + np.linspace(0.0, 1.0, n)[:, None] * (b - a) + 0.5).astype(np.intp)
    if not np.all(grid.in_bounds(pts)):
        return False
    return not occ[pts[:, 0], pts[:, 1], pts[:, 2]].any()


def path_is_free(occ: np.ndarray, grid: GridSpec, path_enu_m: np.ndarray) -> bool:
    """Every segment of an ENU polyline is free (see :func:`segment_is_free`)."""
    return all(segment_is_free(occ, grid, a, b) for a, b in itertools.pairwise(path_enu_m))


def segments_distance_m(polyline_enu_m: np.ndarray, points_enu_m: np.ndarray) -> np.ndarray:
    """Distance from each point (M, 3) to the nearest segment of a polyline (N, 3), vectorised."""
    a = np.asarray(polyline_enu_m, dtype=float)[:-1]
    b = np.asarray(polyline_enu_m, dtype=float)[1:]
    p = np.asarray(points_enu_m, dtype=float).reshape(-1, 3)
    if len(a) == 0:
        return np.linalg.norm(p - np.asarray(polyline_enu_m, float)[0], axis=1)
    ab = b - a
    denom = np.maximum((ab**2).sum(1), 1e-12)
    u = np.clip(((p[:, None, :] - a[None]) * ab[None]).sum(-1) / denom[None], 0.0, 1.0)
    closest = a[None] + u[..., None] * ab[None]
    return np.linalg.norm(p[:, None, :] - closest, axis=-1).min(axis=1)


def distance_to_occupied_m(occ: np.ndarray, grid: GridSpec, pos_enu_m: np.ndarray,
                           reach_m: float) -> float:
    """Exact distance from a point to the nearest occupied cell box, capped at ``reach_m``.

    Only cells within ``reach_m`` are looked at, so the cost is bounded; ``reach_m`` is returned when
    none is that close. Points outside the grid count the grid's outside as free.
    """
    s = grid.cell_size_m
    p = np.asarray(pos_enu_m, dtype=float)
    c = grid.enu_to_cell(p)
    k = math.ceil(reach_m / s) + 1
    lo = np.maximum(c - k, 0)
    hi = np.minimum(c + k + 1, np.array(occ.shape))
    if np.any(hi <= lo):
        return float(reach_m)
    block = occ[lo[0]:hi[0], lo[1]:hi[1], lo[2]:hi[2]]
    cells = np.argwhere(block)
    if len(cells) == 0:
        return float(reach_m)
    centres = (cells + lo) * s
    gap = np.maximum(np.abs(p - centres) - s / 2.0, 0.0)
    return float(min(reach_m, np.sqrt((gap**2).sum(1)).min()))


def clearance_m(occ: np.ndarray, grid: GridSpec, points_enu_m: np.ndarray, reach_m: float) -> np.ndarray:
    """:func:`distance_to_occupied_m` for many points at once (M, 3) -> (M,), each capped at ``reach_m``.

    The occupied cells are taken from the block around the points' bounding box, so the cost is
    (points × occupied cells in that block).
    """
    s = grid.cell_size_m
    p = np.asarray(points_enu_m, dtype=float).reshape(-1, 3)
    out = np.full(len(p), float(reach_m))
    if len(p) == 0:
        return out
    k = math.ceil(reach_m / s) + 1
    cells = grid.enu_to_cell(p)
    lo = np.maximum(cells.min(0) - k, 0)
    hi = np.minimum(cells.max(0) + k + 1, np.array(occ.shape))
    if np.any(hi <= lo):
        return out
    occupied = np.argwhere(occ[lo[0]:hi[0], lo[1]:hi[1], lo[2]:hi[2]])
    if len(occupied) == 0:
        return out
    centres = (occupied + lo) * s
    for i in range(0, len(p), 512):            # bounded memory: 512 points × cells at a time
        gap = np.maximum(np.abs(p[i:i + 512, None, :] - centres[None]) - s / 2.0, 0.0)
        out[i:i + 512] = np.minimum(reach_m, np.sqrt((gap**2).sum(-1)).min(1))
    return out


def segment_clearance_m(occ: np.ndarray, grid: GridSpec, a_enu_m: np.ndarray, b_enu_m: np.ndarray,
                        reach_m: float, step_m: float = 0.2) -> float:
    """Least distance from the segment a→b to an occupied cell, sampled every ``step_m`` (so it
    is exact to within ``step_m / 2``), capped at ``reach_m``."""
    a = np.asarray(a_enu_m, dtype=float)
    b = np.asarray(b_enu_m, dtype=float)
    n = max(2, int(np.linalg.norm(b - a) / step_m) + 2)
    pts = a + np.linspace(0.0, 1.0, n)[:, None] * (b - a)
    return float(clearance_m(occ, grid, pts, reach_m).min())


def safe_point_near(occ: np.ndarray, grid: GridSpec, p_enu_m: np.ndarray, margin_m: float,
                    max_shift_m: float, step_m: float = 0.5) -> np.ndarray | None:
    """The point nearest to ``p`` (on a lattice of ``step_m``) that is at least ``margin_m`` from every
    occupied cell and inside the grid, no farther than ``max_shift_m``; None if there is none.

    A target or a lane point inside the margin band is reached from the open side at the band's edge,
    not at the nearest free cell centre (that is a whole cell farther out).
    """
    p = np.asarray(p_enu_m, dtype=float)
    r = np.arange(-max_shift_m, max_shift_m + 1e-9, step_m)
    off = np.stack(np.meshgrid(r, r, r, indexing="ij"), -1).reshape(-1, 3)
    dist = np.linalg.norm(off, axis=1)
    keep = dist <= max_shift_m + 1e-9
    off, dist = off[keep], dist[keep]
    order = np.argsort(dist, kind="stable")
    cand = p + off[order]
    half = grid.cell_size_m / 2.0
    inside = np.all((cand > -half) & (cand < np.asarray(grid.extent_m) - half), axis=1)
    cand = cand[inside]
    if len(cand) == 0:
        return None
    ok = clearance_m(occ, grid, cand, margin_m + grid.cell_size_m) >= margin_m
    return cand[np.argmax(ok)].copy() if ok.any() else None


def flown_length_m(track_enu_m: np.ndarray) -> float:
    """Length of a polyline."""
    t = np.asarray(track_enu_m, dtype=float).reshape(-1, 3)
    return float(np.linalg.norm(np.diff(t, axis=0), axis=1).sum()) if len(t) > 1 else 0.0


def count_turns(track_enu_m: np.ndarray, spacing_m: float, min_angle_deg: float = 30.0) -> int:
    """Direction changes of more than ``min_angle_deg`` in a track resampled every ``spacing_m``.

    Resampling by arc length first makes the count independent of the telemetry rate and of hovering.
    """
    t = np.asarray(track_enu_m, dtype=float).reshape(-1, 3)
    if len(t) < 3:
        return 0
    seg = np.linalg.norm(np.diff(t, axis=0), axis=1)
    s = np.concatenate([[0.0], np.cumsum(seg)])
    if s[-1] < 2 * spacing_m:
        return 0
    q = np.arange(0.0, s[-1], spacing_m)
    res = np.stack([np.interp(q, s, t[:, i]) for i in range(3)], axis=1)
    d = np.diff(res, axis=0)
    n = np.linalg.norm(d, axis=1)
    d = d[n > 1e-9] / n[n > 1e-9, None]
    cosang = np.clip((d[:-1] * d[1:]).sum(1), -1.0, 1.0)
    return int((cosang < math.cos(math.radians(min_angle_deg))).sum())
