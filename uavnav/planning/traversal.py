"""Exact voxel traversal of straight segments, batched over many segments.

Coordinates are *cell coordinates*: cell ``i`` along an axis spans ``[i - 0.5, i + 0.5]``, so an integer
coordinate is a cell centre. A segment ``a -> b`` crosses the cell boundary planes ``k + 0.5``; the
parameters ``t`` of those crossings, sorted, split it into intervals that each lie inside exactly one cell
(the cell of the interval's midpoint). These are the cells Amanatides & Woo's traversal ("A fast voxel
traversal algorithm for ray tracing", Eurographics 1987) steps through. The per-segment loop is compiled
(:mod:`uavnav.planning.voxel_kernels`, numba): the planner's time goes here (docs/planning.md, profile).

Two questions are answered:

* :func:`inside_length` — how much of each segment lies in the *interior* of occupied cells (and where it
  first enters one). This is the planner's collision term: it grows smoothly as a path moves into an
  obstacle, so an optimizer has a slope to follow.
* :func:`segments_blocked` — the *strict* check: does the segment touch the *closed* cube of any occupied
  cell (faces, edges and corners included)? Returned paths must pass it. It is stricter than "no interior
  crossed": a path may not squeeze through the zero-width gap where two obstacles meet at an edge.

Cells outside the grid count as occupied.
"""

from __future__ import annotations

import numpy as np

from uavnav.planning import voxel_kernels as _k

_NO_VISIT = np.zeros(0, dtype=np.bool_)


class Padded:
    """An occupancy grid padded with one occupied layer, for flat lookups that treat outside as occupied."""

    def __init__(self, occ: np.ndarray) -> None:
        self.occ = occ
        self.shape = np.asarray(occ.shape, dtype=np.int64)
        grid = np.ones(tuple(s + 2 for s in occ.shape), dtype=bool)  # faster than np.pad
        grid[1:-1, 1:-1, 1:-1] = occ
        self.flat = grid.ravel()
        self.strides = np.array([(occ.shape[1] + 2) * (occ.shape[2] + 2), occ.shape[2] + 2, 1],
                                dtype=np.int64)

    def index(self, cells: np.ndarray) -> np.ndarray:
        c = cells.astype(np.intp)
        c += 1
        np.maximum(c, 0, out=c)
        np.minimum(c, self.shape + 1, out=c)
        # Integer matmul is not BLAS; two multiply-adds are much faster.
        return c[..., 0] * self.strides[0] + c[..., 1] * self.strides[1] + c[..., 2]

    def __call__(self, cells: np.ndarray) -> np.ndarray:
        return self.flat[self.index(cells)]


def padded(occ: np.ndarray | Padded) -> Padded:
    """The padded lookup for ``occ`` (build it once when one grid is queried many times)."""
    return occ if isinstance(occ, Padded) else Padded(occ)


def _occupied(occ: np.ndarray | Padded, cells: np.ndarray) -> np.ndarray:
    """occ at integer cells (..., 3); outside the grid counts as occupied."""
    shape = np.asarray(occ.shape)
    inside = np.all((cells >= 0) & (cells < shape), axis=-1)
    c = np.where(inside[..., None], cells, 0).astype(np.intp)
    grid = occ.occ if isinstance(occ, Padded) else occ
    return ~inside | grid[c[..., 0], c[..., 1], c[..., 2]]


def inside_length(occ: np.ndarray | Padded, a: np.ndarray, b: np.ndarray,
                  visited: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Length of each segment inside occupied cells' interiors, and the first entry parameter.

    ``a``, ``b``: (N, 3) float segment ends. Returns ``(length (N,), t_first (N,))`` where ``t_first`` is
    the segment parameter in [0, 1] where it first enters an occupied cell, ``inf`` if it never does.
    ``visited`` (a bool array shaped like ``occ``, or flat and shaped like the padded grid, which is
    faster), if given, gets every traversed in-grid cell set True.
    """
    a, b = _ends(a, b)
    pad = padded(occ)
    length = np.zeros(len(a))
    t_first = np.full(len(a), np.inf)
    if len(a) == 0:
        return length, t_first
    if visited is None or (visited.ndim == 1 and visited.size == pad.flat.size):
        _k.inside_batch(pad.flat, pad.strides, pad.shape, a, b, length, t_first,
                        _NO_VISIT if visited is None else visited)
        return length, t_first
    vis = np.zeros(pad.flat.size, dtype=np.bool_)
    _k.inside_batch(pad.flat, pad.strides, pad.shape, a, b, length, t_first, vis)
    visited |= vis.reshape(tuple(pad.shape + 2))[1:-1, 1:-1, 1:-1]
    return length, t_first


class PaddedField:
    """A float field (e.g. occupied fraction per coarse cell) padded with ``outside``."""

    def __init__(self, values: np.ndarray, outside: float = 1.0) -> None:
        self.shape = np.asarray(values.shape, dtype=np.int64)
        self.flat = np.pad(np.asarray(values, dtype=float), 1, constant_values=outside).ravel()
        self.strides = np.array([(values.shape[1] + 2) * (values.shape[2] + 2), values.shape[2] + 2, 1],
                                dtype=np.int64)


def weighted_length(field: PaddedField, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Integral of the field along each segment (exact: piecewise constant per cell), (N,)."""
    a, b = _ends(a, b)
    out = np.zeros(len(a))
    if len(a):
        _k.weighted_batch(field.flat, field.strides, field.shape, a, b, out)
    return out


def segments_blocked(occ: np.ndarray | Padded, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Strict check: True where a segment touches the closed cube of an occupied (or outside) cell."""
    a, b = _ends(a, b)
    out = np.zeros(len(a), dtype=np.bool_)
    if len(a):
        pad = padded(occ)
        _k.blocked_batch(pad.flat, pad.strides, pad.shape, a, b, out)
    return out


def _ends(a: np.ndarray, b: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    a = np.ascontiguousarray(a, dtype=np.float64).reshape(-1, 3)
    b = np.ascontiguousarray(b, dtype=np.float64).reshape(-1, 3)
    return a, b


def path_blocked(occ: np.ndarray | Padded, path: np.ndarray) -> np.ndarray:
    """Strict check of each segment of a polyline (N, 3) -> (N-1,) bool."""
    path = np.asarray(path, dtype=float)
    if len(path) < 2:
        return segments_blocked(occ, path, path)
    return segments_blocked(occ, path[:-1], path[1:])


def path_is_free(occ: np.ndarray | Padded, path: np.ndarray) -> bool:
    """True when no point of the polyline lies in the closed cube of an occupied cell."""
    return not bool(path_blocked(occ, path).any())
