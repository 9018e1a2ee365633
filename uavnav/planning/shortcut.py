"""Line-of-sight shortcutting: the cheap deterministic finish after the swarm.

The path is first resampled at about one point per cell along its legs, then walked greedily: from the
current point jump to the farthest later point that is in strict line of sight
(:func:`uavnav.planning.traversal.segments_blocked`), testing all candidates in one batched traversal.
Then :func:`tighten` pulls every remaining vertex towards the chord of its neighbours as far as both
legs stay free (a few passes), which makes the path taut around the obstacle corners it bends at.
Densifying first lets the result leave the swarm's vertices and hug obstacle corners, which is where
any-angle paths are shorter than grid paths. Segments that are blocked in the input stay as they are.
"""

from __future__ import annotations

import itertools

import numpy as np
from numba import njit

from uavnav.planning.traversal import Padded, padded, segments_blocked
from uavnav.planning.voxel_kernels import segment_blocked


def densify(path: np.ndarray, step: float = 1.0) -> np.ndarray:
    """Points every <= ``step`` cells along each leg (all original vertices kept)."""
    path = np.asarray(path, dtype=float)
    out = [path[:1]]
    for a, b in itertools.pairwise(path):
        n = max(1, int(np.ceil(np.linalg.norm(b - a) / step)))
        t = (np.arange(1, n + 1) / n)[:, None]
        out.append(a + t * (b - a))
    return np.concatenate(out)


def shortcut(occ: np.ndarray | Padded, path: np.ndarray, step: float = 1.0) -> np.ndarray:
    """Greedy farthest-visible shortcutting of a polyline on ``occ``; first and last points kept."""
    occ = padded(occ)
    path = np.asarray(path, dtype=float)
    if len(path) <= 2:
        return path.copy()
    pts = densify(path, step)
    n = len(pts)
    keep = [0]
    i = 0
    while i < n - 1:
        cand = np.arange(i + 1, n)
        blocked = segments_blocked(occ, np.repeat(pts[i][None], len(cand), axis=0), pts[cand])
        free = cand[~blocked]
        # The farthest visible point; if nothing is visible (we are in a blocked leg) step to the next.
        j = int(free.max()) if len(free) else i + 1
        keep.append(j)
        i = j
    return pts[keep]


_ALPHAS = np.array([1.0, 0.75, 0.5, 0.3, 0.15, 0.05])


@njit(cache=True)
def _drop(pts: np.ndarray, i: int, n: int) -> int:
    """Remove row i of the first n rows (element by element: numba compiles a slice assignment's
    broadcasting and error messages, seconds of a cold start, docs/planning.md)."""
    for r in range(i, n - 1):
        for k in range(3):
            pts[r, k] = pts[r + 1, k]
    return n - 1


@njit(cache=True)
def _tighten(flat: np.ndarray, strides: np.ndarray, shape: np.ndarray, path: np.ndarray, passes: int,
             alphas: np.ndarray) -> np.ndarray:
    pts = path.copy()
    n = len(pts)
    cand = np.empty(3)
    for _ in range(passes):
        moved = False
        i = 1
        while i < n - 1:
            a, v, b = pts[i - 1], pts[i], pts[i + 1]
            den = 0.0
            dot = 0.0
            for k in range(3):
                den += (b[k] - a[k]) * (b[k] - a[k])
                dot += (v[k] - a[k]) * (b[k] - a[k])
            t = min(max(dot / den, 0.0), 1.0) if den > 0 else 0.0
            off = 0.0
            for k in range(3):
                d = a[k] + t * (b[k] - a[k]) - v[k]
                off += d * d
            if off < 1e-18:  # already on the chord: drop the vertex
                n = _drop(pts, i, n)
                continue
            for j in range(len(alphas)):  # the first (largest) step whose two legs are free
                for k in range(3):
                    cand[k] = v[k] + alphas[j] * (a[k] + t * (b[k] - a[k]) - v[k])
                if segment_blocked(flat, strides, shape, a, cand) or segment_blocked(flat, strides, shape,
                                                                                      cand, b):
                    continue
                if j == 0:
                    n = _drop(pts, i, n)
                    i -= 1
                    moved = True
                else:
                    step = 0.0
                    for k in range(3):
                        step += (cand[k] - v[k]) * (cand[k] - v[k])
                    if step > 1e-6:
                        for k in range(3):
                            pts[i, k] = cand[k]
                        moved = True
                break
            i += 1
        if not moved:
            break
    out = np.empty((n, 3))
    for r in range(n):
        for k in range(3):
            out[r, k] = pts[r, k]
    return out


def tighten(occ: np.ndarray | Padded, path: np.ndarray, passes: int = 4) -> np.ndarray:
    """Move each interior vertex towards its neighbours' chord while both legs stay strictly free.

    Per vertex the steps 1, 0.75, 0.5, 0.3, 0.15, 0.05 of the way to the chord are tried, largest
    first; a vertex that can reach the chord is dropped. Up to ``passes`` passes, fewer once nothing
    moves. Only free paths should be passed in; a vertex whose legs are blocked stays where it is
    (compiled: :func:`_tighten`).
    """
    occ = padded(occ)
    path = np.ascontiguousarray(path, dtype=np.float64).reshape(-1, 3)
    if len(path) < 3:
        return path.copy()
    return _tighten(occ.flat, occ.strides, occ.shape, path, int(passes), _ALPHAS)


def finish(occ: np.ndarray | Padded, path: np.ndarray) -> np.ndarray:
    """The deterministic finish for a free path: shortcut, then tighten."""
    occ = padded(occ)
    return tighten(occ, shortcut(occ, path))
