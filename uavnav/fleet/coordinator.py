"""One decision step of a mission coordinator, composed of the fleet's blocks: who chases which track
(uavnav.fleet.assignment) and, when the set of searching vehicles changes, who sweeps what
(uavnav.fleet.search). Pure apart from the :class:`~uavnav.fleet.search.SharedSearch` it is given
(its coverage and rounds), so a loop can call it every step and act only on what changed.

A vehicle takes part while ``available`` (airborne, its link alive, not landing); one that is lost,
lands or refuses drops out of both the assignment and the search, and what it was sweeping is shared
out among the others at once.
"""

from __future__ import annotations

from collections.abc import Hashable, Mapping, Sequence
from dataclasses import dataclass, field
from types import MappingProxyType

import numpy as np

from uavnav.fleet.assignment import Assignment, AssignmentPolicy, Chaser, assign
from uavnav.fleet.partition import Searcher
from uavnav.fleet.search import SharedSearch
from uavnav.tracking import TrackSnapshot


@dataclass(frozen=True)
class FleetVehicle:
    """A vehicle as the coordinator sees it now."""

    vehicle_id: Hashable
    pos_enu_m: np.ndarray
    speed_m_s: float
    available: bool = True


@dataclass(frozen=True)
class FleetStep:
    """What the step decided: the assignment, the vehicles searching, and new sweeps (only for the
    searching vehicles, only when the search was re-shared; empty: everyone flies on as before)."""

    assignment: Assignment
    searching: tuple[Hashable, ...]
    sweeps: Mapping[Hashable, np.ndarray] = field(default_factory=lambda: MappingProxyType({}))

    @property
    def reshared(self) -> bool:
        return bool(self.sweeps)


def coordinate(t_s: float, vehicles: Sequence[FleetVehicle], tracks: Sequence[TrackSnapshot],
               search: SharedSearch, previous: Assignment | None = None, *,
               policy: AssignmentPolicy | None = None, known_occupied: np.ndarray | None = None,
               force_reshare: bool = False) -> FleetStep:
    """One step (see the module docstring). ``tracks``: the ones worth chasing; ``force_reshare``: make
    new sweeps even if the searching set is the same (a vehicle finished its share, the map changed)."""
    up = [v for v in vehicles if v.available]
    a = assign([Chaser(v.vehicle_id, v.pos_enu_m, v.speed_m_s) for v in up], tracks, t_s, previous, policy)
    searching = [v for v in up if v.vehicle_id not in a.pairs]
    ids = tuple(v.vehicle_id for v in searching)
    if not (force_reshare or search.needs_reshare(ids)):
        return FleetStep(a, ids)
    sweeps = search.sweeps(t_s, [Searcher(v.vehicle_id, v.pos_enu_m, v.speed_m_s) for v in searching],
                           known_occupied)
    return FleetStep(a, ids, MappingProxyType(dict(sweeps)))
