"""Exact voxel traversal of straight segments, batched over many segments with numpy.

Coordinates are *cell coordinates*: cell ``i`` along an axis spans ``[i - 0.5, i + 0.5]``, so an integer
coordinate is a cell centre. A segment ``a -> b`` crosses the cell boundary planes ``k + 0.5``; the
parameters ``t`` of those crossings, sorted, split it into intervals that each lie inside exactly one cell
(the cell of the interval's midpoint). This is Amanatides & Woo's traversal ("A fast voxel traversal
algorithm for ray tracing", Eurographics 1987) written as a sort instead of a stepping loop, so that all
segments of a whole population are traversed in one call.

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

_EPS = 1e-9


def _crossings(a: np.ndarray, b: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """All boundary-crossing parameters of all segments, flat and sorted by (segment, t).

    Returns ``(seg, t)``: segment index and parameter of every crossing, with t = 0 and t = 1 added for
    every segment. Ragged (no padding), so one long segment does not cost all the others.
    """
    n_seg = len(a)
    d = b - a
    ca = np.floor(a + 0.5)
    cb = np.floor(b + 0.5)
    n = np.abs(cb - ca).astype(np.int64)  # planes crossed per segment and axis
    segs = [np.arange(n_seg), np.arange(n_seg)]
    ts = [np.zeros(n_seg), np.ones(n_seg)]
    for ax in range(3):
        cnt = n[:, ax]
        total = int(cnt.sum())
        if total == 0:
            continue
        seg = np.repeat(np.arange(n_seg), cnt)
        first = np.cumsum(cnt) - cnt
        k = np.arange(total) - np.repeat(first, cnt)
        plane = np.minimum(ca[seg, ax], cb[seg, ax]) + k + 0.5
        segs.append(seg)
        ts.append((plane - a[seg, ax]) / d[seg, ax])
    seg = np.concatenate(segs)
    t = np.clip(np.concatenate(ts), 0.0, 1.0)
    order = np.argsort(seg * 2.0 + t, kind="stable")
    return seg[order], t[order]


class Padded:
    """An occupancy grid padded with one occupied layer, for flat lookups that treat outside as occupied."""

    def __init__(self, occ: np.ndarray) -> None:
        self.occ = occ
        self.shape = np.asarray(occ.shape)
        self.flat = np.pad(np.asarray(occ, dtype=bool), 1, constant_values=True).ravel()
        self.strides = np.array([(occ.shape[1] + 2) * (occ.shape[2] + 2), occ.shape[2] + 2, 1])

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
    ``visited`` (a bool array shaped like ``occ``), if given, gets every traversed in-grid cell set True.
    """
    a = np.asarray(a, dtype=float)
    b = np.asarray(b, dtype=float)
    n_seg = len(a)
    if n_seg == 0:
        return np.zeros(0), np.zeros(0)
    seg, t = _crossings(a, b)
    same = seg[1:] == seg[:-1]
    s = seg[1:][same]
    t0, t1 = t[:-1][same], t[1:][same]
    tm = 0.5 * (t0 + t1)
    cells = np.floor(a[s] + tm[:, None] * (b[s] - a[s]) + 0.5)
    pad = padded(occ)
    idx = pad.index(cells)
    hit = pad.flat[idx] & (t1 > t0)
    if visited is not None:
        vis = np.zeros(pad.flat.size, dtype=bool)
        vis[idx] = True
        visited |= vis.reshape(tuple(pad.shape + 2))[1:-1, 1:-1, 1:-1]
    seg_len = np.linalg.norm(b - a, axis=1)
    length = np.bincount(s, weights=(t1 - t0) * hit, minlength=n_seg) * seg_len
    t_first = np.full(n_seg, np.inf)
    np.minimum.at(t_first, s[hit], t0[hit])
    # A zero-length segment has no intervals: it collides iff its point is in an occupied cell.
    point_hit = pad(np.floor(a + 0.5)) & (seg_len == 0)
    t_first = np.where(point_hit, 0.0, t_first)
    return length, t_first


class PaddedField:
    """A float field (e.g. occupied fraction per coarse cell) padded with ``outside``."""

    def __init__(self, values: np.ndarray, outside: float = 1.0) -> None:
        self.shape = np.asarray(values.shape)
        self.flat = np.pad(np.asarray(values, dtype=float), 1, constant_values=outside).ravel()
        self.strides = np.array([(values.shape[1] + 2) * (values.shape[2] + 2), values.shape[2] + 2, 1])

    index = Padded.index


def weighted_length(field: PaddedField, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Integral of the field along each segment (exact: piecewise constant per cell), (N,)."""
    a = np.asarray(a, dtype=float)
    b = np.asarray(b, dtype=float)
    n_seg = len(a)
    if n_seg == 0:
        return np.zeros(0)
    seg, t = _crossings(a, b)
    same = seg[1:] == seg[:-1]
    s = seg[1:][same]
    t0, t1 = t[:-1][same], t[1:][same]
    cells = np.floor(a[s] + (0.5 * (t0 + t1))[:, None] * (b[s] - a[s]) + 0.5)
    w = field.flat[field.index(cells)]
    return np.bincount(s, weights=(t1 - t0) * w, minlength=n_seg) * np.linalg.norm(b - a, axis=1)


def segments_blocked(occ: np.ndarray | Padded, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Strict check: True where a segment touches the closed cube of an occupied (or outside) cell."""
    a = np.asarray(a, dtype=float)
    b = np.asarray(b, dtype=float)
    n_seg = len(a)
    if n_seg == 0:
        return np.zeros(0, dtype=bool)
    seg, t = _crossings(a, b)
    same = seg[1:] == seg[:-1]
    # Sample points: every crossing (segment ends included) and the midpoint of every interval.
    s = np.concatenate([seg, seg[1:][same]])
    params = np.concatenate([t, 0.5 * (t[:-1][same] + t[1:][same])])
    pts = a[s] + params[:, None] * (b[s] - a[s])
    lo = np.floor(pts + 0.5 - _EPS)
    hi = np.floor(pts + 0.5 + _EPS)
    pad = padded(occ)
    hit = pad(lo)
    # Only points on a cell face/edge/corner (lo != hi on some axis) touch more than one cell; look up
    # the other up-to-7 cells for those points only.
    differ = lo != hi
    edge = np.flatnonzero(differ.any(axis=1))
    if len(edge):
        lo_e, hi_e, d_e = lo[edge], hi[edge], differ[edge]
        for mask in range(1, 8):
            sel = np.array([(mask >> ax) & 1 for ax in range(3)], dtype=bool)
            rows = np.flatnonzero(np.all(d_e[:, sel], axis=1))
            if len(rows):
                hit[edge[rows]] |= pad(np.where(sel, hi_e[rows], lo_e[rows]))
    return np.bincount(s[hit], minlength=n_seg) > 0


def path_blocked(occ: np.ndarray | Padded, path: np.ndarray) -> np.ndarray:
    """Strict check of each segment of a polyline (N, 3) -> (N-1,) bool."""
    path = np.asarray(path, dtype=float)
    if len(path) < 2:
        return segments_blocked(occ, path, path)
    return segments_blocked(occ, path[:-1], path[1:])


def path_is_free(occ: np.ndarray | Padded, path: np.ndarray) -> bool:
    """True when no point of the polyline lies in the closed cube of an occupied cell."""
    return not bool(path_blocked(occ, path).any())
