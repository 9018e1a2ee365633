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

from uavnav.planning.traversal import Padded, padded, segments_blocked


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


def tighten(occ: np.ndarray | Padded, path: np.ndarray, passes: int = 4) -> np.ndarray:
    """Move each interior vertex towards its neighbours' chord while both legs stay strictly free.

    A vertex that reaches the chord is dropped. Only free paths should be passed in; a vertex whose
    legs are blocked stays where it is.
    """
    occ = padded(occ)
    pts = [p for p in np.asarray(path, dtype=float)]
    for _ in range(passes):
        moved = False
        i = 1
        while i < len(pts) - 1:
            a, v, b = pts[i - 1], pts[i], pts[i + 1]
            ab = b - a
            den = float(ab @ ab)
            c = a + (min(max(float((v - a) @ ab) / den, 0.0), 1.0) if den > 0 else 0.0) * ab
            off = c - v
            if float(off @ off) < 1e-18:
                del pts[i]
                continue
            cand = v + _ALPHAS[:, None] * (c - v)
            n = len(cand)
            blocked = segments_blocked(occ, np.concatenate([np.repeat(a[None], n, 0), cand]),
                                       np.concatenate([cand, np.repeat(b[None], n, 0)]))
            ok = ~(blocked[:n] | blocked[n:])
            if ok.any():
                k = int(np.argmax(ok))
                if k == 0:
                    del pts[i]
                    moved = True
                    continue
                step = cand[k] - v
                if float(step @ step) > 1e-6:
                    pts[i] = cand[k]
                    moved = True
            i += 1
        if not moved:
            break
    return np.array(pts)


def finish(occ: np.ndarray | Padded, path: np.ndarray) -> np.ndarray:
    """The deterministic finish for a free path: shortcut, then tighten."""
    occ = padded(occ)
    return tighten(occ, shortcut(occ, path))
