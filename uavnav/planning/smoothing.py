"""Smoothing a planned polyline into a flyable curve and then into mission waypoints.

1. **Centripetal Catmull-Rom** in 3-D (Catmull & Rom 1974; the centripetal parameterisation α = 1/2
   of Yuksel, Schaefer & Keyser, "Parameterization and applications of Catmull-Rom curves", CAD 2011,
   which has no cusps or self-intersections inside a span). For control points P_0..P_{n-1}, span i
   runs from P_i to P_{i+1} using P_{i-1}, P_{i+2}; knots t_{j+1} = t_j + |P_{j+1} − P_j|^α, and the
   point at t ∈ [t_1, t_2] is the Barry–Goldman pyramid

       A_k = ((t_{k+1} − t)·P_k + (t − t_k)·P_{k+1}) / (t_{k+1} − t_k),   k = 0, 1, 2
       B_k = ((t_{k+2} − t)·A_k + (t − t_k)·A_{k+1}) / (t_{k+2} − t_k),   k = 0, 1
       C   = ((t_2 − t)·B_0 + (t − t_1)·B_1) / (t_2 − t_1).

   The curve passes through every control point. The ends use mirrored phantom points
   (P_{-1} = 2P_0 − P_1), so two points give the straight segment. Repeated points are merged first
   (a zero-length span has no knot interval), and spans are joined without repeating the joint sample.
2. **Collision re-check** of the sampled curve (strict, exact traversal of every chord between samples).
   Where a span clips an obstacle, the midpoint of its control leg is inserted as a new control point
   (the control polyline is free, and the curve converges to it as control points are added); after
   ``max_rounds`` a span that still clips is replaced by its straight control leg.
3. **Thinning** into mission waypoints: walk the samples greedily, extending each straight leg while
   every skipped sample stays within ``tolerance_m`` of it and the leg itself is strictly free; so
   turns are kept and near-collinear samples are dropped.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numba import njit

from uavnav.planning.traversal import Padded, padded, path_blocked, path_is_free, segments_blocked

ALPHA = 0.5


@dataclass(frozen=True)
class SmoothPath:
    """The smoothed path: the dense checked curve and the thinned mission waypoints.

    ``*_cells`` are cell coordinates (integer = cell centre), ``*_enu_m`` ENU metres relative to the
    grid origin (cell (0, 0, 0) centre), ``enu = cells · cell_size_m``.
    """

    waypoints_cells: np.ndarray
    waypoints_enu_m: np.ndarray
    curve_cells: np.ndarray
    curve_enu_m: np.ndarray
    control_points_cells: np.ndarray
    cell_size_m: float
    length_m: float
    collision_free: bool


def _dedupe(points: np.ndarray, eps: float = 1e-9) -> np.ndarray:
    keep = np.ones(len(points), dtype=bool)
    keep[1:] = np.linalg.norm(np.diff(points, axis=0), axis=1) > eps
    return points[keep]


def catmull_rom_span(p: np.ndarray, samples: int, alpha: float = ALPHA) -> np.ndarray:
    """``samples`` points of the span P1 -> P2 of four control points (4, 3), P1 included, P2 excluded."""
    d = np.linalg.norm(np.diff(p, axis=0), axis=1)
    d = np.maximum(d, 1e-12)
    t = np.concatenate([[0.0], np.cumsum(d**alpha)])
    u = t[1] + (t[2] - t[1]) * (np.arange(samples) / samples)
    u = u[:, None]

    def lerp(pa: np.ndarray, pb: np.ndarray, ta: float, tb: float) -> np.ndarray:
        return ((tb - u) * pa + (u - ta) * pb) / (tb - ta)

    a0, a1, a2 = (lerp(p[k], p[k + 1], t[k], t[k + 1]) for k in range(3))
    b0 = lerp(a0, a1, t[0], t[2])
    b1 = lerp(a1, a2, t[1], t[3])
    return lerp(b0, b1, t[1], t[2])


def catmull_rom(points: np.ndarray, step: float = 0.25) -> tuple[np.ndarray, np.ndarray]:
    """Sample the centripetal Catmull-Rom curve through ``points`` about every ``step`` cells.

    Returns ``(curve (S, 3), span_of_sample (S,))``; the last sample is the last point (span n-2).
    """
    pts = _dedupe(np.asarray(points, dtype=float))
    if len(pts) == 1:
        return pts.copy(), np.zeros(1, dtype=int)
    ext = np.concatenate([2 * pts[:1] - pts[1:2], pts, 2 * pts[-1:] - pts[-2:-1]])
    out, span = [], []
    for i in range(len(pts) - 1):
        n = max(2, int(np.ceil(np.linalg.norm(pts[i + 1] - pts[i]) / step)))
        out.append(catmull_rom_span(ext[i:i + 4], n))
        span.append(np.full(n, i))
    out.append(pts[-1:])
    span.append(np.array([len(pts) - 2]))
    return np.concatenate(out), np.concatenate(span)


def _span_blocked(occ: Padded, curve: np.ndarray, span: np.ndarray, n_spans: int) -> np.ndarray:
    """Which spans' sampled chords touch an occupied cell (chord k joins sample k and k+1)."""
    legs = path_blocked(occ, curve)
    out = np.zeros(n_spans, dtype=bool)
    out[span[:-1][legs]] = True
    return out


def smooth_curve(occ: np.ndarray | Padded, control: np.ndarray, step: float = 0.25,
                 max_rounds: int = 6) -> tuple[np.ndarray, np.ndarray, bool]:
    """Catmull-Rom through ``control`` (a free polyline), repaired until the samples are clear.

    Returns ``(curve, control points used, collision_free)``.
    """
    occ = padded(occ)
    ctrl = _dedupe(np.asarray(control, dtype=float))
    if len(ctrl) < 2:
        return ctrl.copy(), ctrl.copy(), path_is_free(occ, ctrl)
    for _ in range(max_rounds):
        curve, span = catmull_rom(ctrl, step)
        bad = _span_blocked(occ, curve, span, len(ctrl) - 1)
        if not bad.any():
            return curve, ctrl, True
        # Insert the midpoint of every clipping span's control leg (that leg is free).
        new = [ctrl[0]]
        for i in range(len(ctrl) - 1):
            if bad[i]:
                new.append(0.5 * (ctrl[i] + ctrl[i + 1]))
            new.append(ctrl[i + 1])
        ctrl = np.array(new)
    curve, span = catmull_rom(ctrl, step)
    bad = _span_blocked(occ, curve, span, len(ctrl) - 1)
    if bad.any():
        # Last resort: clipping spans become their straight control legs.
        pieces = [curve[span == i] if not bad[i] else ctrl[i:i + 1] for i in range(len(ctrl) - 1)]
        pieces.append(ctrl[-1:])
        curve = _dedupe(np.concatenate(pieces))
    return curve, ctrl, path_is_free(occ, curve)


@njit(cache=True)
def _fitting_prefix(curve: np.ndarray, i: int, hi: int, tolerance: float) -> int:
    """The last j in (i, hi] such that for every j' in i+1..j the samples i..j' stay within
    ``tolerance`` of the chord i->j' (0 when already i+1 does not): only a prefix counts, so a far
    chord that happens to fit is not used past a bend."""
    ax, ay, az = curve[i, 0], curve[i, 1], curve[i, 2]
    tol2 = tolerance * tolerance
    for j in range(i + 1, hi + 1):
        bx, by, bz = curve[j, 0] - ax, curve[j, 1] - ay, curve[j, 2] - az
        den = max(bx * bx + by * by + bz * bz, 1e-12)
        for k in range(i + 1, j):
            rx, ry, rz = curve[k, 0] - ax, curve[k, 1] - ay, curve[k, 2] - az
            t = min(max((rx * bx + ry * by + rz * bz) / den, 0.0), 1.0)
            dx, dy, dz = rx - t * bx, ry - t * by, rz - t * bz
            if dx * dx + dy * dy + dz * dz > tol2:
                return j - 1
    return hi


def thin(occ: np.ndarray | Padded, curve: np.ndarray, tolerance: float,
         max_lookahead: int = 400) -> np.ndarray:
    """Greedy thinning of dense samples: keep a point only where a straight leg would deviate more than
    ``tolerance`` (cells) from the samples it skips, or would not be strictly free.

    The deviation test is compiled: vectorised over every candidate at once it built (400, 401, 3)
    arrays per kept point and took most of a replan's time (docs/autopilots.md)."""
    occ = padded(occ)
    curve = np.ascontiguousarray(curve, dtype=float)
    n = len(curve)
    if n <= 2:
        return curve.copy()
    keep = [0]
    i = 0
    while i < n - 1:
        hi = min(n - 1, i + max_lookahead)
        best = i + 1
        last = _fitting_prefix(curve, i, hi, float(tolerance))
        if last > i:
            js = np.arange(i + 1, last + 1)
            free = ~segments_blocked(occ, np.repeat(curve[i][None], len(js), 0), curve[js])
            if free.any():
                best = int(js[np.flatnonzero(free).max()])
        keep.append(best)
        i = best
    return curve[keep]


def smooth_path(occ: np.ndarray | Padded, path: np.ndarray, *, cell_size_m: float = 1.0,
                tolerance_m: float | None = None, step_cells: float = 0.25) -> SmoothPath:
    """Smooth a free planned polyline (cell coordinates) and thin it into mission waypoints.

    ``tolerance_m`` (default: a quarter cell) is how far a mission leg may stray from the smooth curve.
    """
    occ = padded(occ)
    tol_cells = 0.25 if tolerance_m is None else tolerance_m / cell_size_m
    curve, ctrl, ok = smooth_curve(occ, path, step=step_cells)
    wps = thin(occ, curve, tol_cells)
    ok = ok and path_is_free(occ, wps)
    length = float(np.linalg.norm(np.diff(curve, axis=0), axis=1).sum()) * cell_size_m
    c = float(cell_size_m)
    return SmoothPath(wps, wps * c, curve, curve * c, ctrl, c, length, ok)
