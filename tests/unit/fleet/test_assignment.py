"""Targets to vehicles by time to intercept, with hysteresis."""

from __future__ import annotations

import itertools
import math

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from uavnav.fleet.assignment import (
    AssignmentPolicy,
    Chaser,
    assign,
    best_pairs,
    cost_matrix,
    intercept_time_s,
)
from uavnav.tracking import TrackSnapshot, TrackStatus


def track(tid: int, pos, vel=(0.0, 0.0, 0.0), t: float = 0.0) -> TrackSnapshot:
    return TrackSnapshot(tid, TrackStatus.CONFIRMED, t, np.array(pos, float), np.array(vel, float),
                         np.eye(3), 5, 0, t)


def chaser(vid, pos, speed: float = 8.0) -> Chaser:
    return Chaser(vid, np.array(pos, float), speed)


def test_intercept_time_is_distance_over_speed_for_a_still_target() -> None:
    assert intercept_time_s(np.zeros(3), 8.0, track(1, (80.0, 0.0, 0.0))) == 10.0
    # a target running away faster than the vehicle cannot be caught
    assert intercept_time_s(np.zeros(3), 2.0, track(1, (80.0, 0.0, 0.0), (3.0, 0.0, 0.0))) == math.inf


def test_each_vehicle_takes_the_target_it_reaches_soonest_and_the_rest_search() -> None:
    vs = [chaser("a", (0, 0, 10)), chaser("b", (100, 0, 10)), chaser("c", (50, 200, 10))]
    ts = [track(7, (95, 5, 10)), track(8, (5, 5, 10))]
    a = assign(vs, ts, 0.0)
    assert dict(a.pairs) == {"a": 8, "b": 7}
    assert a.searching(["a", "b", "c"]) == ["c"]
    assert a.cost_s["a"] == intercept_time_s(vs[0].pos_enu_m, 8.0, ts[1])


def test_a_target_no_one_can_catch_is_left_to_the_search() -> None:
    a = assign([chaser("a", (0, 0, 0), 2.0)], [track(1, (50, 0, 0), (3, 0, 0))], 0.0)
    assert dict(a.pairs) == {}
    far = assign([chaser("a", (0, 0, 0))], [track(1, (800, 0, 0))], 0.0,
                 policy=AssignmentPolicy(max_intercept_s=60.0))
    assert dict(far.pairs) == {}


def test_small_gains_do_not_swap_vehicles_but_large_ones_do_after_the_dwell() -> None:
    vs = [chaser("a", (0, 0, 0)), chaser("b", (100, 0, 0))]
    first = assign(vs, [track(1, (10, 0, 0)), track(2, (90, 0, 0))], 0.0)
    assert dict(first.pairs) == {"a": 1, "b": 2}
    # the estimates drift so that swapping would save a little (4 s of 14.5, under the 5 s margin): kept
    drift = [track(1, (58, 0, 0), t=20.0), track(2, (42, 0, 0), t=20.0)]
    kept = assign(vs, drift, 20.0, first)
    assert dict(kept.pairs) == {"a": 1, "b": 2} and kept.since_s["a"] == 0.0
    # the targets crossed over: a large saving, the dwell is over -> swapped
    crossed = [track(1, (95, 0, 0), t=30.0), track(2, (5, 0, 0), t=30.0)]
    swapped = assign(vs, crossed, 30.0, kept)
    assert dict(swapped.pairs) == {"a": 2, "b": 1} and swapped.since_s["a"] == 30.0
    # ... but not within the dwell of a fresh pair
    again = assign(vs, [track(1, (10, 0, 0), t=35.0), track(2, (90, 0, 0), t=35.0)], 35.0, swapped)
    assert dict(again.pairs) == dict(swapped.pairs)


def test_a_pair_whose_track_is_gone_is_dropped_and_the_vehicle_re_assigned() -> None:
    vs = [chaser("a", (0, 0, 0)), chaser("b", (100, 0, 0))]
    first = assign(vs, [track(1, (10, 0, 0)), track(2, (90, 0, 0))], 0.0)
    # track 1 captured; a new track 3 appears near a: a gets it at once (the dwell holds only pairs)
    nxt = assign(vs, [track(2, (90, 0, 0), t=1.0), track(3, (0, 30, 0), t=1.0)], 1.0, first)
    assert dict(nxt.pairs) == {"a": 3, "b": 2} and nxt.since_s["b"] == 0.0


def test_a_new_assignment_that_pairs_more_vehicles_is_taken_at_once() -> None:
    vs = [chaser("a", (0, 0, 0)), chaser("b", (10, 0, 0))]
    first = assign(vs, [track(1, (5, 0, 0))], 0.0)
    nxt = assign(vs, [track(1, (5, 0, 0), t=1.0), track(2, (200, 0, 0), t=1.0)], 1.0, first)
    assert len(nxt.pairs) == 2


@settings(max_examples=60, deadline=None)
@given(nv=st.integers(1, 4), nt=st.integers(1, 4), seed=st.integers(0, 2**16))
def test_without_history_the_assignment_is_the_brute_force_optimum(nv, nt, seed) -> None:
    rng = np.random.default_rng(seed)
    vs = [chaser(i, rng.uniform(-100, 100, 3), rng.uniform(3, 9)) for i in range(nv)]
    ts = [track(j, rng.uniform(-100, 100, 3), rng.uniform(-4, 4, 3)) for j in range(nt)]
    cost = cost_matrix(vs, ts)
    best = (0, 0.0)
    for perm in itertools.permutations(range(nt), min(nv, nt)):
        for rows in itertools.combinations(range(nv), len(perm)):
            c = [cost[r, k] for r, k in zip(rows, perm, strict=True)]
            fin = [x for x in c if math.isfinite(x)]
            key = (len(fin), -sum(fin))
            best = max(best, key)
    got = best_pairs(cost)
    assert len(got) == best[0]
    assert sum(cost[r, c] for r, c in got) <= -best[1] + 1e-6
    a = assign(vs, ts, 0.0)
    assert len(a.pairs) == best[0] and len(set(a.pairs.values())) == len(a.pairs)


def test_the_baseline_chases_the_nearest_confirmed_track_whoever_else_does() -> None:
    from uavnav.fleet.baseline import nearest_track

    tentative = TrackSnapshot(9, TrackStatus.TENTATIVE, 0.0, np.zeros(3), np.zeros(3), np.eye(3), 1, 0, 0.0)
    ts = [track(1, (50, 0, 0)), track(2, (10, 0, 0)), tentative]
    assert nearest_track(np.zeros(3), ts) == 2
    assert nearest_track(np.array([45.0, 0, 0]), ts) == 1
    assert nearest_track(np.zeros(3), [tentative]) is None
