"""One coordinator step: chasers out of the search, the search re-shared when the set changes."""

from __future__ import annotations

import numpy as np

from uavnav.fleet.coordinator import FleetVehicle, coordinate
from uavnav.fleet.coverage import sweep_plan
from uavnav.fleet.layers import search_layers
from uavnav.fleet.search import SharedSearch
from uavnav.geo import GeoOrigin
from uavnav.tracking import TrackSnapshot, TrackStatus
from uavnav.world.grid import GridSpec

GRID = GridSpec((60, 60, 12), 2.0, GeoOrigin(47.0, 8.0, 0.0))


def fleet(available=(True, True, True)) -> list[FleetVehicle]:
    return [FleetVehicle(k, np.array([10.0 + 40 * i, 10.0, 10.0]), 8.0, up)
            for i, (k, up) in enumerate(zip(("a", "b", "c"), available, strict=True))]


def track(tid: int, pos) -> TrackSnapshot:
    return TrackSnapshot(tid, TrackStatus.CONFIRMED, 0.0, np.array(pos, float), np.zeros(3), np.eye(3), 5,
                         0, 0.0)


def test_a_step_assigns_shares_and_re_shares_only_on_a_change() -> None:
    search = SharedSearch(GRID, sweep_plan(GRID, search_layers((0.0, 0.0), 16.0, 6.0, 20.0)))
    first = coordinate(0.0, fleet(), [], search)
    assert first.reshared and set(first.sweeps) == {"a", "b", "c"} and dict(first.assignment.pairs) == {}
    same = coordinate(1.0, fleet(), [], search, first.assignment)
    assert not same.reshared                              # nothing changed: everyone flies on
    # a track near "b": b chases it; for the grace it keeps its share (nothing re-cut)
    near_b = [track(7, (50.0, 15.0, 5.0))]
    chase = coordinate(2.0, fleet(), near_b, search, same.assignment, chase_grace_s=20.0)
    assert dict(chase.assignment.pairs) == {"b": 7} and chase.searching == ("a", "c")
    assert not chase.reshared and chase.sharing == ("a", "b", "c")
    # chasing longer than the grace: a and c share b's part of the search
    longer = coordinate(30.0, fleet(), near_b, search, chase.assignment, chase_grace_s=20.0)
    assert longer.reshared and set(longer.sweeps) == {"a", "c"} and longer.sharing == ("a", "c")
    # "c" is lost: a alone searches, b still chases
    lost = coordinate(31.0, fleet((True, True, False)), near_b, search, longer.assignment)
    assert dict(lost.assignment.pairs) == {"b": 7} and set(lost.sweeps) == {"a"}
    # the track is caught: b is back in the search
    back = coordinate(32.0, fleet((True, True, False)), [], search, lost.assignment)
    assert dict(back.assignment.pairs) == {} and set(back.sweeps) == {"a", "b"}
    assert coordinate(33.0, fleet((True, True, False)), [], search, back.assignment,
                      force_reshare=True).reshared
