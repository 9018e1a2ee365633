"""One decision step of a mission coordinator, composed of the fleet's blocks: who chases which track
(uavnav.fleet.assignment) and, when the set of searching vehicles changes, who sweeps what
(uavnav.fleet.search). Pure apart from the :class:`~uavnav.fleet.search.SharedSearch` it is given
(its coverage and rounds), so a loop can call it every step and act only on what changed.

A vehicle takes part while ``available`` (airborne, its link alive, not landing); one that is lost,
lands or refuses drops out of both the assignment and the search, and what it was sweeping is shared
out among the others at once. A vehicle off chasing keeps its share for ``chase_grace_s`` (most chases
end sooner, and re-cutting every share for each chase sends every vehicle to a new piece); chasing
longer, its share goes to the others, and it gets one again when it is back.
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
    """What the step decided: the assignment, the vehicles searching now, the vehicles the search is
    shared among (those searching and those off on a chase shorter than the grace), and new sweeps for
    the latter (only when the search was re-shared; empty: everyone flies on with the sweep it has)."""

    assignment: Assignment
    searching: tuple[Hashable, ...]
    sweeps: Mapping[Hashable, np.ndarray] = field(default_factory=lambda: MappingProxyType({}))
    sharing: tuple[Hashable, ...] = ()

    @property
    def reshared(self) -> bool:
        return bool(self.sweeps)


def coordinate(t_s: float, vehicles: Sequence[FleetVehicle], tracks: Sequence[TrackSnapshot],
               search: SharedSearch, previous: Assignment | None = None, *,
               policy: AssignmentPolicy | None = None, known_occupied: np.ndarray | None = None,
               force_reshare: bool = False, chase_grace_s: float = 20.0) -> FleetStep:
    """One step (see the module docstring). ``tracks``: the ones worth chasing; ``force_reshare``: make
    new sweeps even if the sharing set is the same (a vehicle finished its share, the map changed)."""
    up = [v for v in vehicles if v.available]
    a = assign([Chaser(v.vehicle_id, v.pos_enu_m, v.speed_m_s) for v in up], tracks, t_s, previous, policy)
    searching = tuple(v.vehicle_id for v in up if v.vehicle_id not in a.pairs)
    sharing = [v for v in up if v.vehicle_id not in a.pairs
               or t_s - a.since_s.get(v.vehicle_id, t_s) < chase_grace_s]
    ids = tuple(v.vehicle_id for v in sharing)
    if not (force_reshare or search.needs_reshare(ids)):
        return FleetStep(a, searching, sharing=ids)
    sweeps = search.sweeps(t_s, [Searcher(v.vehicle_id, v.pos_enu_m, v.speed_m_s) for v in sharing],
                           known_occupied)
    return FleetStep(a, searching, MappingProxyType(dict(sweeps)), ids)
