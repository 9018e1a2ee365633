"""Compiled (numba) per-segment loops behind :mod:`uavnav.planning.traversal` and the grid searches.

Each kernel walks one segment ``a -> b`` (cell coordinates, integer = cell centre) through the cell
boundary planes ``k + 0.5`` it crosses: the crossing parameters ``t = (k + 0.5 − a_i) / (b_i − a_i)`` of
the three axes plus ``t = 0`` and ``t = 1``, sorted, cut the segment into intervals that each lie in one
cell (the cell of the interval's midpoint) — the cells Amanatides & Woo's traversal steps through. The
arithmetic is that of the earlier numpy version term for term, so results are the same.

Grids are flat and padded with one occupied layer (``traversal.Padded``): a cell ``c`` is at
``(c + 1) · strides`` after clipping to the padding, so anything outside the grid reads as occupied.
``cache=True`` keeps the machine code on disk: the first import compiles (docs/planning.md has the
cost), later processes load it.
"""

from __future__ import annotations

import numpy as np
from numba import njit

EPS = 1e-9


@njit(cache=True)
def _index(x: float, y: float, z: float, strides: np.ndarray, shape: np.ndarray) -> int:
    """Flat padded index of the cell holding the point (its floor(p + 0.5)), clipped to the padding."""
    out = 0
    for ax in range(3):
        v = x if ax == 0 else (y if ax == 1 else z)
        c = int(np.floor(v + 0.5)) + 1
        if c < 0:
            c = 0
        elif c > shape[ax] + 1:
            c = shape[ax] + 1
        out += c * strides[ax]
    return out


@njit(cache=True)
def _axis_t(a: float, b: float, lo: float, j: int, n: int, rising: bool) -> float:
    """The j-th crossing parameter along one axis in increasing t (inf once all n are used)."""
    if j >= n:
        return np.inf
    k = j if rising else n - 1 - j
    return min(max((lo + k + 0.5 - a) / (b - a), 0.0), 1.0)


@njit(cache=True)
def crossings(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Crossing parameters of the segment a -> b in increasing order, with 0 first and 1 last."""
    lo = np.empty(3)
    n = np.empty(3, dtype=np.int64)
    for ax in range(3):
        ca, cb = np.floor(a[ax] + 0.5), np.floor(b[ax] + 0.5)
        lo[ax] = min(ca, cb)
        n[ax] = int(abs(cb - ca))
    out = np.empty(n[0] + n[1] + n[2] + 2)
    out[0] = 0.0
    j0 = j1 = j2 = 0
    t0 = _axis_t(a[0], b[0], lo[0], 0, n[0], b[0] > a[0])
    t1 = _axis_t(a[1], b[1], lo[1], 0, n[1], b[1] > a[1])
    t2 = _axis_t(a[2], b[2], lo[2], 0, n[2], b[2] > a[2])
    for k in range(1, len(out) - 1):
        if t0 <= t1 and t0 <= t2:
            out[k] = t0
            j0 += 1
            t0 = _axis_t(a[0], b[0], lo[0], j0, n[0], b[0] > a[0])
        elif t1 <= t2:
            out[k] = t1
            j1 += 1
            t1 = _axis_t(a[1], b[1], lo[1], j1, n[1], b[1] > a[1])
        else:
            out[k] = t2
            j2 += 1
            t2 = _axis_t(a[2], b[2], lo[2], j2, n[2], b[2] > a[2])
    out[len(out) - 1] = 1.0
    return out


@njit(cache=True)
def _point_blocked(flat: np.ndarray, strides: np.ndarray, shape: np.ndarray, px: float, py: float,
                   pz: float) -> bool:
    """Does the point touch the closed cube of an occupied cell? On a face, edge or corner every cell
    sharing it is looked up."""
    lx, hx = int(np.floor(px + 0.5 - EPS)), int(np.floor(px + 0.5 + EPS))
    ly, hy = int(np.floor(py + 0.5 - EPS)), int(np.floor(py + 0.5 + EPS))
    lz, hz = int(np.floor(pz + 0.5 - EPS)), int(np.floor(pz + 0.5 + EPS))
    for cx in range(lx, hx + 1):
        for cy in range(ly, hy + 1):
            for cz in range(lz, hz + 1):
                if flat[_index(float(cx), float(cy), float(cz), strides, shape)]:
                    return True
    return False


@njit(cache=True)
def segment_blocked(flat: np.ndarray, strides: np.ndarray, shape: np.ndarray, a: np.ndarray,
                    b: np.ndarray) -> bool:
    """Strict check of one segment: does any crossing point or interval midpoint touch the closed cube
    of an occupied cell? The crossings are merged on the fly (no allocation, early exit)."""
    lo0, lo1, lo2 = min(np.floor(a[0] + 0.5), np.floor(b[0] + 0.5)), min(
        np.floor(a[1] + 0.5), np.floor(b[1] + 0.5)), min(np.floor(a[2] + 0.5), np.floor(b[2] + 0.5))
    n0 = int(abs(np.floor(b[0] + 0.5) - np.floor(a[0] + 0.5)))
    n1 = int(abs(np.floor(b[1] + 0.5) - np.floor(a[1] + 0.5)))
    n2 = int(abs(np.floor(b[2] + 0.5) - np.floor(a[2] + 0.5)))
    r0, r1, r2 = b[0] > a[0], b[1] > a[1], b[2] > a[2]
    d0, d1, d2 = b[0] - a[0], b[1] - a[1], b[2] - a[2]
    j0 = j1 = j2 = 0
    t0 = _axis_t(a[0], b[0], lo0, 0, n0, r0)
    t1 = _axis_t(a[1], b[1], lo1, 0, n1, r1)
    t2 = _axis_t(a[2], b[2], lo2, 0, n2, r2)
    prev = 0.0
    if _point_blocked(flat, strides, shape, a[0], a[1], a[2]):
        return True
    for _ in range(n0 + n1 + n2 + 1):
        if t0 <= t1 and t0 <= t2 and j0 < n0:
            t = t0
            j0 += 1
            t0 = _axis_t(a[0], b[0], lo0, j0, n0, r0)
        elif t1 <= t2 and j1 < n1:
            t = t1
            j1 += 1
            t1 = _axis_t(a[1], b[1], lo1, j1, n1, r1)
        elif j2 < n2:
            t = t2
            j2 += 1
            t2 = _axis_t(a[2], b[2], lo2, j2, n2, r2)
        else:
            t = 1.0
        m = 0.5 * (prev + t)
        if _point_blocked(flat, strides, shape, a[0] + m * d0, a[1] + m * d1, a[2] + m * d2):
            return True
        if _point_blocked(flat, strides, shape, a[0] + t * d0, a[1] + t * d1, a[2] + t * d2):
            return True
        prev = t
    return False


@njit(cache=True)
def centres_visible(flat: np.ndarray, sx: int, sy: int, u: int, dx: int, dy: int, dz: int) -> bool:
    """The strict check between two cell *centres*, exactly, in integers: is the segment from the padded
    flat node ``u`` to ``u + (dx, dy, dz)`` clear of every occupied cell's closed cube?

    Amanatides & Woo's walk: axis i's k-th crossing is at t = (2k + 1) / (2|d_i|), compared across axes
    as (2k + 1) · (the product of the other |d|s). Where two or three crossings coincide the segment
    passes an edge or a corner, and every cell sharing it is tested. The same answer as
    :func:`segment_blocked` (whose tolerance ``EPS`` cannot confuse crossings of centre-to-centre
    segments: on a grid under 10⁴ cells they are at least 10⁻⁸ apart) at a fraction of its cost, and
    what the grid searches use for line of sight."""
    nx, ny, nz = abs(dx), abs(dy), abs(dz)
    stx = sx if dx > 0 else -sx
    sty = sy if dy > 0 else -sy
    stz = 1 if dz > 0 else -1
    px, py, pz = max(ny, 1) * max(nz, 1), max(nx, 1) * max(nz, 1), max(nx, 1) * max(ny, 1)
    big = 1 << 62
    tx = px if nx > 0 else big
    ty = py if ny > 0 else big
    tz = pz if nz > 0 else big
    if flat[u]:
        return False
    for _ in range(nx + ny + nz):
        t = min(tx, ty, tz)
        if t == big:
            break
        mx, my, mz = tx == t, ty == t, tz == t
        ox = stx if mx else 0
        oy = sty if my else 0
        oz = stz if mz else 0
        if mx + my + mz == 1:
            u += ox + oy + oz
            if flat[u]:
                return False
        else:
            if (flat[u + ox] or flat[u + oy] or flat[u + oz] or flat[u + ox + oy] or flat[u + ox + oz]
                    or flat[u + oy + oz] or flat[u + ox + oy + oz]):
                return False
            u += ox + oy + oz
        if mx:
            nx -= 1
            tx = tx + 2 * px if nx > 0 else big
        if my:
            ny -= 1
            ty = ty + 2 * py if ny > 0 else big
        if mz:
            nz -= 1
            tz = tz + 2 * pz if nz > 0 else big
    return True


@njit(cache=True)
def blocked_batch(flat: np.ndarray, strides: np.ndarray, shape: np.ndarray, a: np.ndarray, b: np.ndarray,
                  out: np.ndarray) -> None:
    for s in range(len(a)):
        out[s] = segment_blocked(flat, strides, shape, a[s], b[s])


@njit(cache=True)
def inside_batch(flat: np.ndarray, strides: np.ndarray, shape: np.ndarray, a: np.ndarray, b: np.ndarray,
                 length: np.ndarray, t_first: np.ndarray, visited: np.ndarray) -> None:
    """Per segment: length inside occupied cells and the first entry parameter (inf if none); marks the
    traversed cells in ``visited`` (flat padded) unless it is empty."""
    mark = visited.size > 0
    for s in range(len(a)):
        ax_, ay, az = a[s, 0], a[s, 1], a[s, 2]
        dx, dy, dz = b[s, 0] - ax_, b[s, 1] - ay, b[s, 2] - az
        seg_len = np.sqrt(dx * dx + dy * dy + dz * dz)
        if seg_len == 0.0:
            if flat[_index(ax_, ay, az, strides, shape)]:
                t_first[s] = 0.0
            continue
        t = crossings(a[s], b[s])
        acc = 0.0
        first = np.inf
        for i in range(len(t) - 1):
            t0, t1 = t[i], t[i + 1]
            tm = 0.5 * (t0 + t1)
            idx = _index(ax_ + tm * dx, ay + tm * dy, az + tm * dz, strides, shape)
            if mark:
                visited[idx] = True
            if flat[idx] and t1 > t0:
                acc += t1 - t0
                if t0 < first:
                    first = t0
        length[s] = acc * seg_len
        t_first[s] = first


@njit(cache=True)
def weighted_batch(field: np.ndarray, strides: np.ndarray, shape: np.ndarray, a: np.ndarray,
                   b: np.ndarray, out: np.ndarray) -> None:
    """Per segment: the integral of a piecewise-constant per-cell field along it."""
    for s in range(len(a)):
        ax_, ay, az = a[s, 0], a[s, 1], a[s, 2]
        dx, dy, dz = b[s, 0] - ax_, b[s, 1] - ay, b[s, 2] - az
        t = crossings(a[s], b[s])
        acc = 0.0
        for i in range(len(t) - 1):
            t0, t1 = t[i], t[i + 1]
            tm = 0.5 * (t0 + t1)
            acc += (t1 - t0) * field[_index(ax_ + tm * dx, ay + tm * dy, az + tm * dz, strides, shape)]
        out[s] = acc * np.sqrt(dx * dx + dy * dy + dz * dz)
