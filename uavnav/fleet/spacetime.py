"""Planned paths in space and time, and how near two of them come.

A :class:`Trajectory` is piecewise linear in time (ENU points at non-decreasing times); before its
first time the vehicle is at the first point, after its last at the last (it holds). Between two
breakpoints of either of two trajectories both are linear, so their separation r(t) = r₀ + ṙ·τ is the
distance of a point moving on a line from the origin: its least value is at τ* = −r₀·ṙ / |ṙ|²
(clipped to the interval), and it first falls below d where |r₀ + ṙ·τ|² = d², a quadratic. Both are
exact; nothing is sampled.
"""

from __future__ import annotations

import math
from collections.abc import Hashable, Mapping, Sequence
from dataclasses import dataclass

import numpy as np

from uavnav.errors import PlanningError

MIN_DT_S = 1e-6


@dataclass(frozen=True)
class Trajectory:
    """Positions (N, 3) ENU metres at increasing times (N,) seconds (at least ``MIN_DT_S`` apart: a
    vehicle is never at two places at once), linear in between, held outside."""

    t_s: np.ndarray
    pos_enu_m: np.ndarray

    def __post_init__(self) -> None:
        t = np.asarray(self.t_s, dtype=float).reshape(-1)
        p = np.asarray(self.pos_enu_m, dtype=float).reshape(-1, 3)
        if len(t) == 0 or len(t) != len(p) or np.any(np.diff(t) < MIN_DT_S) or not np.all(np.isfinite(t)) \
                or not np.all(np.isfinite(p)):
            raise PlanningError(f"a trajectory needs N >= 1 finite points at increasing times, got "
                                f"{len(t)} times and {len(p)} points")
        object.__setattr__(self, "t_s", t)
        object.__setattr__(self, "pos_enu_m", p)

    def at(self, t_s: float | np.ndarray) -> np.ndarray:
        """Position(s) at ``t_s`` (held before the first and after the last time)."""
        t = np.asarray(t_s, dtype=float)
        return np.stack([np.interp(t, self.t_s, self.pos_enu_m[:, k]) for k in range(3)], axis=-1)

    def shifted(self, dt_s: float) -> Trajectory:
        """The same path ``dt_s`` later (held at its start meanwhile)."""
        return Trajectory(self.t_s + dt_s, self.pos_enu_m)

    @property
    def end_s(self) -> float:
        return float(self.t_s[-1])


def timed_path(path_enu_m: np.ndarray, speed_m_s: float, t0_s: float = 0.0) -> Trajectory:
    """A polyline flown at constant ``speed_m_s`` from ``t0_s`` (the planner's path with its times)."""
    p = np.asarray(path_enu_m, dtype=float).reshape(-1, 3)
    if not speed_m_s > 0:
        raise PlanningError(f"speed must be > 0 m/s, got {speed_m_s!r}")
    seg = np.linalg.norm(np.diff(p, axis=0), axis=1)
    keep = np.concatenate([[True], seg > speed_m_s * MIN_DT_S])      # repeated points: one
    p, seg = p[keep], seg[keep[1:]]
    return Trajectory(t0_s + np.concatenate([[0.0], np.cumsum(seg)]) / speed_m_s, p)


def _breaks(a: Trajectory, b: Trajectory, t0: float, t1: float) -> np.ndarray:
    t = np.union1d(a.t_s, b.t_s)
    return np.union1d([t0, t1], t[(t > t0) & (t < t1)])


def closest_approach(a: Trajectory, b: Trajectory, t0_s: float | None = None,
                     t1_s: float | None = None) -> tuple[float, float]:
    """(least distance, when) between two trajectories over [t0, t1] (default: from the earlier start
    to the later end), exact."""
    t0 = min(a.t_s[0], b.t_s[0]) if t0_s is None else float(t0_s)
    t1 = max(a.end_s, b.end_s) if t1_s is None else float(t1_s)
    ts = _breaks(a, b, t0, max(t0, t1))
    r = a.at(ts) - b.at(ts)
    best_d, best_t = float(np.linalg.norm(r[0])), float(ts[0])
    for k in range(len(ts) - 1):
        dt = ts[k + 1] - ts[k]
        r0, dr = r[k], (r[k + 1] - r[k]) / dt if dt > 0 else np.zeros(3)
        vv = float(dr @ dr)
        tau = 0.0 if vv < 1e-18 else min(max(-float(r0 @ dr) / vv, 0.0), dt)
        for tt in (tau, dt):
            d = float(np.linalg.norm(r0 + dr * tt))
            if d < best_d:
                best_d, best_t = d, float(ts[k] + tt)
    return best_d, best_t


def first_conflict(a: Trajectory, b: Trajectory, min_sep_m: float, t0_s: float | None = None,
                   t1_s: float | None = None) -> float | None:
    """The first time in [t0, t1] at which the two are nearer than ``min_sep_m``, or None."""
    t0 = min(a.t_s[0], b.t_s[0]) if t0_s is None else float(t0_s)
    t1 = max(a.end_s, b.end_s) if t1_s is None else float(t1_s)
    ts = _breaks(a, b, t0, max(t0, t1))
    r = a.at(ts) - b.at(ts)
    d2 = min_sep_m**2
    for k in range(len(ts) - 1):
        if float(r[k] @ r[k]) < d2:           # (inside at a breakpoint: a root lost to rounding)
            return float(ts[k])
        dt = ts[k + 1] - ts[k]
        if dt <= 0:
            continue
        r0, dr = r[k], (r[k + 1] - r[k]) / dt
        # |r0 + dr τ|² = d²: qa τ² + qb τ + qc = 0, entering the disc at the smaller root
        qa, qb, qc = float(dr @ dr), 2.0 * float(r0 @ dr), float(r0 @ r0) - d2
        if qa < 1e-18:
            continue
        disc = qb * qb - 4 * qa * qc
        if disc <= 0:
            continue
        tau = (-qb - math.sqrt(disc)) / (2 * qa)
        if 0.0 <= tau <= dt and (-qb + math.sqrt(disc)) / (2 * qa) > tau:
            return float(ts[k] + tau)
    return float(ts[-1]) if float(r[-1] @ r[-1]) < d2 else None


@dataclass(frozen=True)
class Conflict:
    """``plan`` comes nearer than the separation to ``other``'s plan, first at ``t_s``."""

    other: Hashable
    t_s: float
    closest_m: float


def check_plan(plan: Trajectory, others: Mapping[Hashable, Trajectory], min_sep_m: float,
               t0_s: float | None = None) -> Conflict | None:
    """The earliest conflict of ``plan`` with any of the others' planned trajectories (from ``t0_s``,
    default the plan's start, to the last end), or None."""
    first: Conflict | None = None
    start = plan.t_s[0] if t0_s is None else t0_s
    for k, o in others.items():
        end = max(plan.end_s, o.end_s)
        t = first_conflict(plan, o, min_sep_m, start, end)
        if t is not None and (first is None or t < first.t_s):
            first = Conflict(k, t, closest_approach(plan, o, start, end)[0])
    return first


def departure_delay_s(plan: Trajectory, others: Mapping[Hashable, Trajectory], min_sep_m: float, *,
                      step_s: float = 1.0, max_delay_s: float = 120.0) -> float | None:
    """The least delay (a multiple of ``step_s``) after which ``plan``, held at its start meanwhile, is
    clear of the others' plans; None when none up to ``max_delay_s`` is."""
    t0 = float(plan.t_s[0])
    for k in range(int(max_delay_s / step_s) + 1):
        if check_plan(plan.shifted(k * step_s), others, min_sep_m, t0) is None:
            return k * step_s
    return None


def clear_altitude_m(path_enu_m: np.ndarray, speed_m_s: float, t0_s: float,
                     others: Mapping[Hashable, Trajectory], min_sep_m: float,
                     alts_m: Sequence[float]) -> float | None:
    """The first of ``alts_m`` (e.g. the vehicle's own layer, then the others) at which the path, flown
    level at that altitude from ``t0_s``, is clear of the others' plans; None if none is. The climb
    to it is the caller's (straight up where it stands)."""
    p = np.asarray(path_enu_m, dtype=float).reshape(-1, 3)
    for alt in alts_m:
        level = p.copy()
        level[:, 2] = alt
        if check_plan(timed_path(level, speed_m_s, t0_s), others, min_sep_m) is None:
            return float(alt)
    return None
