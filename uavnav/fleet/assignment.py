"""Targets to vehicles: who chases which track.

The cost of a pair is the time the vehicle needs to intercept the track flying straight at its speed
(the constant-velocity intercept of uavnav.tracking.prediction; a track it cannot catch costs ∞ and is
never given to it). The assignment is the one of least total time among those that pair as many
vehicles with tracks as can be (scipy's ``linear_sum_assignment``, Kuhn-Munkres); vehicles left over
keep searching.

Hysteresis keeps vehicles from swapping back and forth as the tracks' estimates move: a pair stands
for at least ``min_dwell_s``, and the assignment changes only when the new one pairs more vehicles or
saves more than ``switch_margin_s`` and ``switch_fraction`` of the time of keeping the standing pairs
(the standing pairs kept, the free vehicles and tracks paired at their best). A pair whose vehicle or
track is gone, or that can no longer intercept, is dropped at once.
"""

from __future__ import annotations

import math
from collections.abc import Hashable, Mapping, Sequence
from dataclasses import dataclass, field
from types import MappingProxyType

import numpy as np
from scipy.optimize import linear_sum_assignment

from uavnav.tracking import TrackSnapshot, solve_intercept_cv

_BIG = 1e12                  # stands for ∞ inside linear_sum_assignment (it refuses infinite costs)


@dataclass(frozen=True)
class Chaser:
    """A vehicle that may chase: its id, where it is, its speed."""

    vehicle_id: Hashable
    pos_enu_m: np.ndarray
    speed_m_s: float


@dataclass(frozen=True)
class AssignmentPolicy:
    switch_margin_s: float = 5.0      # a change must save at least this much time ...
    switch_fraction: float = 0.2      # ... and this share of keeping the standing pairs
    min_dwell_s: float = 10.0         # a pair stands at least this long
    max_intercept_s: float = math.inf  # tracks farther than this (in time) are left to the search


@dataclass(frozen=True)
class Assignment:
    """vehicle id -> track id, when each pair was made, and its intercept time (s) when last costed."""

    pairs: Mapping[Hashable, int] = field(default_factory=lambda: MappingProxyType({}))
    since_s: Mapping[Hashable, float] = field(default_factory=lambda: MappingProxyType({}))
    cost_s: Mapping[Hashable, float] = field(default_factory=lambda: MappingProxyType({}))

    @property
    def total_s(self) -> float:
        return float(sum(self.cost_s.values()))

    def searching(self, vehicle_ids: Sequence[Hashable]) -> list[Hashable]:
        """The vehicles of ``vehicle_ids`` with no track: they keep searching."""
        return [v for v in vehicle_ids if v not in self.pairs]


def intercept_time_s(pos_enu_m: np.ndarray, speed_m_s: float, track: TrackSnapshot) -> float:
    """Seconds from the track's time until a vehicle at ``pos`` flying straight at ``speed`` meets it
    (constant velocity); ∞ when it cannot."""
    i = solve_intercept_cv(pos_enu_m, speed_m_s, track.pos_enu_m, track.vel_enu_m_s, track.time_s)
    return float(i.time_s - track.time_s) if i.feasible else math.inf


def cost_matrix(chasers: Sequence[Chaser], tracks: Sequence[TrackSnapshot],
                max_intercept_s: float = math.inf) -> np.ndarray:
    """(vehicles, tracks) intercept times, ∞ where it cannot or takes longer than ``max_intercept_s``."""
    c = np.array([[intercept_time_s(v.pos_enu_m, v.speed_m_s, t) for t in tracks] for v in chasers],
                 dtype=float).reshape(len(chasers), len(tracks))
    c[c > max_intercept_s] = math.inf
    return c


def best_pairs(cost: np.ndarray) -> list[tuple[int, int]]:
    """(row, column) pairs of least total cost among those pairing the most rows with finite cost."""
    if cost.size == 0:
        return []
    finite = np.isfinite(cost)
    # ∞ replaced by a cost larger than any sum of finite ones: fewer ∞ pairs before a lower total
    big = _BIG if not finite.any() else max(_BIG, 10.0 * float(np.abs(cost[finite]).sum()) + 1.0)
    rows, cols = linear_sum_assignment(np.where(finite, cost, big))
    return [(int(r), int(c)) for r, c in zip(rows, cols, strict=True) if finite[r, c]]


def _complete(cost: np.ndarray, fixed: dict[int, int]) -> dict[int, int]:
    """``fixed`` (row -> column) and the best pairs of the rows and columns it leaves free."""
    rows = [r for r in range(cost.shape[0]) if r not in fixed]
    cols = [c for c in range(cost.shape[1]) if c not in fixed.values()]
    out = dict(fixed)
    for r, c in best_pairs(cost[np.ix_(rows, cols)]):
        out[rows[r]] = cols[c]
    return out


def assign(chasers: Sequence[Chaser], tracks: Sequence[TrackSnapshot], t_s: float,
           previous: Assignment | None = None, policy: AssignmentPolicy | None = None) -> Assignment:
    """The assignment at ``t_s`` (see the module docstring). ``tracks``: the ones worth chasing (the
    caller leaves out tentative, captured or diverged tracks)."""
    pol = policy or AssignmentPolicy()
    cost = cost_matrix(chasers, tracks, pol.max_intercept_s)
    vrow = {v.vehicle_id: i for i, v in enumerate(chasers)}
    tcol = {t.track_id: j for j, t in enumerate(tracks)}
    prev = previous or Assignment()
    standing = {vrow[v]: tcol[k] for v, k in prev.pairs.items()
                if v in vrow and k in tcol and math.isfinite(cost[vrow[v], tcol[k]])}
    locked = {r: c for r, c in standing.items()
              if t_s - prev.since_s.get(chasers[r].vehicle_id, -math.inf) < pol.min_dwell_s}
    keep = _complete(cost, standing)
    new = _complete(cost, locked)

    def total(p: dict[int, int]) -> float:
        return float(sum(cost[r, c] for r, c in p.items()))

    saving = total(keep) - total(new)
    better = len(new) > len(keep) or (len(new) == len(keep) and saving > max(
        pol.switch_margin_s, pol.switch_fraction * total(keep)))
    chosen = new if better else keep
    pairs, since, costs = {}, {}, {}
    for r, c in sorted(chosen.items()):
        v, k = chasers[r].vehicle_id, tracks[c].track_id
        pairs[v] = k
        since[v] = prev.since_s[v] if prev.pairs.get(v) == k and v in prev.since_s else float(t_s)
        costs[v] = float(cost[r, c])
    return Assignment(MappingProxyType(pairs), MappingProxyType(since), MappingProxyType(costs))
