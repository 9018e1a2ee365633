"""Trajectories of moving things (dynamic obstacles, moving targets) as pure functions of time.

Each motion is sampled at a fixed step, lazily extended as later times are asked for, and linearly
interpolated between samples. So ``position_enu_m(t)`` is deterministic for a given seed whatever order
the times are asked in (the world's ``step``, the evaluator and the tests see the same track), and the
speed between samples never exceeds the motion's speed (tested).

Random and constant-velocity motions stay inside the grid and out of the *static* occupancy they are
given (FIO, density fill and every FRO cube, also those that appear later): a step that would enter an
occupied cell or leave the grid reflects the velocity component(s) responsible instead.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from uavnav.world.grid import GridSpec


class Motion:
    """Base: sampled track, lazily extended. Subclasses implement :meth:`_advance`."""

    speed_m_s: float

    def __init__(self, start_enu_m: Sequence[float], dt_s: float) -> None:
        self.dt_s = float(dt_s)
        self._pts: list[tuple[float, float, float]] = [tuple(float(v) for v in start_enu_m)]

    def _advance(self) -> tuple[float, float, float]:
        raise NotImplementedError

    def _extend_to(self, t_s: float) -> None:
        need = math.ceil(t_s / self.dt_s) + 1
        while len(self._pts) <= need:
            self._pts.append(self._advance())

    def position_enu_m(self, t_s: float) -> np.ndarray:
        """ENU position (3,) at time ``t_s`` (clamped at 0)."""
        t = max(0.0, float(t_s))
        self._extend_to(t)
        u = t / self.dt_s
        i = int(u)
        f = u - i
        a, b = self._pts[i], self._pts[i + 1]
        return np.array([a[0] + f * (b[0] - a[0]), a[1] + f * (b[1] - a[1]), a[2] + f * (b[2] - a[2])])

    def velocity_enu_m_s(self, t_s: float) -> np.ndarray:
        """Velocity (3,) of the sample interval containing ``t_s``."""
        t = max(0.0, float(t_s))
        self._extend_to(t)
        i = int(t / self.dt_s)
        a, b = np.array(self._pts[i]), np.array(self._pts[i + 1])
        return (b - a) / self.dt_s


class ReflectingMotion(Motion):
    """Constant speed along a heading; the heading random-walks (``turn_sigma`` > 0) or stays fixed.

    ``turn_sigma_rad_s`` is the heading noise per sqrt(second); ``vertical_scale`` damps the vertical
    part of the random turns (things mostly move level), and ``z_band_m`` (lo, hi) bounds the height
    (a car, a boat, a walker or a low-flying drone keeps to its band; a free 3D random walk drifts up
    and down the whole grid). On a blocked step the offending velocity components flip (a bounce); if
    every bounce is blocked it waits one sample, reversed.
    """

    def __init__(self, grid: GridSpec, blocked: np.ndarray, start_enu_m: Sequence[float],
                 velocity_enu_m_s: Sequence[float], *, turn_sigma_rad_s: float = 0.0,
                 vertical_scale: float = 0.3, z_band_m: tuple[float, float] | None = None,
                 rng: np.random.Generator | None = None, dt_s: float | None = None) -> None:
        v = [float(x) for x in velocity_enu_m_s]
        self.speed_m_s = math.sqrt(sum(x * x for x in v))
        cs = grid.cell_size_m
        # Half a cell per sample at most, so no step jumps over an occupied cell.
        dt = dt_s if dt_s is not None else min(0.25, 0.5 * cs / max(self.speed_m_s, 1e-9))
        super().__init__(start_enu_m, dt)
        self._grid = grid
        self._blocked = blocked
        self._lo = [0.0, 0.0, 0.0]
        self._hi = [(n - 1) * cs for n in grid.size_cells]
        if z_band_m is not None:
            self._lo[2], self._hi[2] = max(0.0, float(z_band_m[0])), min(self._hi[2], float(z_band_m[1]))
        self._cs = cs
        self._v = v
        self._sigma = float(turn_sigma_rad_s)
        self._vscale = float(vertical_scale)
        self._rng = rng if rng is not None else np.random.default_rng(0)

    def _free(self, p: Sequence[float]) -> bool:
        cs = self._cs
        idx = []
        for a in range(3):
            if p[a] < self._lo[a] or p[a] > self._hi[a]:
                return False
            idx.append(math.floor(p[a] / cs + 0.5))
        return not self._blocked[idx[0], idx[1], idx[2]]

    def _turn(self) -> None:
        if self._sigma <= 0.0 or self.speed_m_s == 0.0:
            return
        s = self._sigma * math.sqrt(self.dt_s)
        n = self._rng.normal(0.0, s, 3)
        h = [self._v[a] / self.speed_m_s for a in range(3)]
        h = [h[0] + n[0], h[1] + n[1], h[2] + self._vscale * n[2]]
        norm = math.sqrt(sum(x * x for x in h)) or 1.0
        self._v = [self.speed_m_s * x / norm for x in h]

    def _step_free(self, p: Sequence[float], nxt: Sequence[float]) -> bool:
        """The step's end and every corner of its box are free: a diagonal step between two free cells
        cuts no blocked cell's corner (positions between samples are interpolated along the step).
        (:meth:`_free` of each corner, with each coordinate's cell worked out once.)"""
        cs, lo, hi = self._cs, self._lo, self._hi
        cells = [[None if x < lo[a] or x > hi[a] else math.floor(x / cs + 0.5) for x in (p[a], nxt[a])]
                 for a in range(3)]
        xs, ys, zs = cells
        blocked = self._blocked
        for mask in range(1, 8):
            i, j, k = xs[mask & 1], ys[mask >> 1 & 1], zs[mask >> 2 & 1]
            if i is None or j is None or k is None or blocked[i, j, k]:
                return False
        return True

    def _advance(self) -> tuple[float, float, float]:
        self._turn()
        p = self._pts[-1]
        dt = self.dt_s
        nxt = tuple(p[a] + self._v[a] * dt for a in range(3))
        if self._step_free(p, nxt):
            return nxt
        # Flip each component whose motion alone would enter a blocked cell or leave the grid.
        for a in range(3):
            probe = list(p)
            probe[a] += self._v[a] * dt
            if not self._free(probe):
                self._v[a] = -self._v[a]
        nxt = tuple(p[a] + self._v[a] * dt for a in range(3))
        if self._step_free(p, nxt):
            return nxt
        self._v = [-x for x in self._v]
        return p


class WaypointMotion(Motion):
    """Along a polyline of ENU waypoints at constant speed; loops back to the first or stops at the last."""

    def __init__(self, waypoints_enu_m: np.ndarray, speed_m_s: float, *, loop: bool = True,
                 dt_s: float = 0.25) -> None:
        wp = np.asarray(waypoints_enu_m, dtype=float).reshape(-1, 3)
        super().__init__(wp[0], dt_s)
        self.speed_m_s = float(speed_m_s)
        self._wp = np.vstack([wp, wp[:1]]) if loop and len(wp) > 1 else wp
        seg = np.linalg.norm(np.diff(self._wp, axis=0), axis=1)
        self._cum = np.concatenate([[0.0], np.cumsum(seg)])
        self._loop = loop

    def _at_distance(self, s: float) -> tuple[float, float, float]:
        total = self._cum[-1]
        if total == 0.0:
            return tuple(self._wp[0])
        s = s % total if self._loop else min(s, total)
        i = min(np.searchsorted(self._cum, s, side="right") - 1, len(self._wp) - 2)
        f = (s - self._cum[i]) / max(self._cum[i + 1] - self._cum[i], 1e-12)
        return tuple(self._wp[i] + f * (self._wp[i + 1] - self._wp[i]))

    def _advance(self) -> tuple[float, float, float]:
        return self._at_distance(len(self._pts) * self.dt_s * self.speed_m_s)
