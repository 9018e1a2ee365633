"""The coordinator's search state: the sweep plan, the one coverage map every sensor feeds, the round of
sweeps under way, and who searches what.

A round is one coverage of the whole target band: a chunk is done once seen since the round began.
When every chunk is done the next round begins (moving and time-varying targets may be where the last
one looked): everything is to do again, and each vehicle starts its share at the end seen longest ago
(a moving target has had longest to come there). The shares are made anew (uavnav.fleet.partition)
whenever the set of searching vehicles changes (:meth:`SharedSearch.needs_reshare`) or a new round begins.
"""

from __future__ import annotations

import math
from collections.abc import Hashable, Sequence

import numpy as np

from uavnav.fleet.coverage import CoverageMap, SweepPlan, chunk_seen_s, chunks_to_do
from uavnav.fleet.partition import Searcher, partition, sweep_waypoints
from uavnav.world.grid import GridSpec
from uavnav.world.sensing import Observation


class SharedSearch:
    """See the module docstring."""

    def __init__(self, grid: GridSpec, plan: SweepPlan, *, done_fraction: float = 0.95) -> None:
        self.plan = plan
        self.coverage = CoverageMap(grid)
        self.done_fraction = done_fraction
        self.round_start_s = -math.inf
        self.rounds = 1
        self.early_start_s: float | None = None      # when vehicles began the next round early
        self.searching: frozenset[Hashable] = frozenset()

    def observe(self, obs: Observation) -> None:
        """Any vehicle's sensor sweep."""
        self.coverage.add_observation(obs)

    def to_do(self, known_occupied: np.ndarray | None = None) -> np.ndarray:
        """Which chunks the current round still needs."""
        return chunks_to_do(self.plan, self.coverage, known_occupied, since_s=self.round_start_s,
                            done_fraction=self.done_fraction)

    def needs_reshare(self, vehicle_ids: Sequence[Hashable]) -> bool:
        """Has the set of searching vehicles changed since the last :meth:`sweeps`?"""
        return frozenset(vehicle_ids) != self.searching

    def sweeps(self, t_s: float, searchers: Sequence[Searcher],
               known_occupied: np.ndarray | None = None) -> dict[Hashable, np.ndarray]:
        """vehicle id -> its sweep waypoints (N, 3) over its share of the round; a new round first when
        this one is done. Vehicles left without a share while others finish the round start the next
        round early, on what this round has done (stalest first); the next round then counts from when
        they started."""
        todo = self.to_do(known_occupied)
        if not todo.any():
            self.round_start_s = float(t_s) if self.early_start_s is None else self.early_start_s
            self.early_start_s = None
            self.rounds += 1
            todo = self.to_do(known_occupied)
        self.searching = frozenset(s.vehicle_id for s in searchers)
        shares = partition(self.plan, todo, searchers)
        idle = [s for s in searchers if len(shares.get(s.vehicle_id, ())) == 0]
        if idle and len(idle) < len(searchers):
            if self.early_start_s is None:
                self.early_start_s = float(t_s)
            ahead = chunks_to_do(self.plan, self.coverage, known_occupied, since_s=self.early_start_s,
                                 done_fraction=self.done_fraction) & ~todo
            shares.update(partition(self.plan, ahead, idle))
        seen = chunk_seen_s(self.plan, self.coverage)
        return {s.vehicle_id: sweep_waypoints(self.plan, shares.get(s.vehicle_id, np.zeros(0, int)),
                                              s.pos_enu_m, seen) for s in searchers}
