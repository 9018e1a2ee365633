"""Separation: exact space-time checks, layers, staggered take-off and landing, the run-time brake
check, and the referee's closest pair."""

from __future__ import annotations

import itertools

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from uavnav.errors import ConfigError, PlanningError, UavnavError
from uavnav.fleet.deconfliction import (
    Action,
    BrakeModel,
    braking_trajectory,
    landing_schedule,
    layer_altitudes_m,
    separation_check,
    takeoff_schedule,
    vertical_move,
)
from uavnav.fleet.referee import closest_pair
from uavnav.fleet.spacetime import (
    Trajectory,
    check_plan,
    clear_altitude_m,
    closest_approach,
    departure_delay_s,
    first_conflict,
    timed_path,
)
from uavnav.runner.kinematics import braking_distance_m

coord = st.floats(-50, 50, allow_nan=False)
point = st.tuples(coord, coord, coord)


@st.composite
def trajectories(draw) -> Trajectory:
    n = draw(st.integers(1, 5))
    dts = draw(st.lists(st.floats(0.01, 10.0), min_size=n - 1, max_size=n - 1))
    t0 = draw(st.floats(0.0, 10.0))
    return Trajectory(t0 + np.concatenate([[0.0], np.cumsum(dts)]), np.array(draw(
        st.lists(point, min_size=n, max_size=n))))


def sampled_min(a: Trajectory, b: Trajectory, t0: float, t1: float, n: int = 4001) -> float:
    t = np.linspace(t0, t1, n)
    return float(np.linalg.norm(a.at(t) - b.at(t), axis=1).min())


@settings(max_examples=80, deadline=None)
@given(a=trajectories(), b=trajectories())
def test_closest_approach_is_exact_and_never_above_any_sample(a, b) -> None:
    t0, t1 = min(a.t_s[0], b.t_s[0]), max(a.end_s, b.end_s)
    d, t = closest_approach(a, b)
    assert t0 - 1e-9 <= t <= t1 + 1e-9
    assert d == pytest.approx(float(np.linalg.norm(a.at(t) - b.at(t))), abs=1e-6)
    s = sampled_min(a, b, t0, t1)
    assert d <= s + 1e-6
    # between samples the separation changes by at most the relative speed times half a step
    vmax = max(np.max(np.linalg.norm(np.diff(x.pos_enu_m, axis=0), axis=1)
                      / np.maximum(np.diff(x.t_s), 1e-9), initial=0.0) for x in (a, b))
    assert s - d <= 2 * vmax * (t1 - t0) / 4000 + 1e-6


@settings(max_examples=80, deadline=None)
@given(a=trajectories(), b=trajectories(), sep=st.floats(0.5, 30.0))
def test_first_conflict_agrees_with_the_closest_approach(a, b, sep) -> None:
    d, _ = closest_approach(a, b)
    t = first_conflict(a, b, sep)
    if d >= sep + 1e-6:
        assert t is None
    elif d < sep - 1e-6:
        assert t is not None
        assert float(np.linalg.norm(a.at(t) - b.at(t))) <= sep + 1e-6
        t0 = min(a.t_s[0], b.t_s[0])
        if t > t0:                       # nowhere nearer than sep before it
            assert sampled_min(a, b, t0, t - 1e-9, 2001) >= sep - 1e-3


def test_crossing_paths_conflict_unless_one_waits_or_flies_another_layer() -> None:
    a = timed_path(np.array([[0, 0, 20], [100, 0, 20]]), 10.0)
    b = timed_path(np.array([[50, -50, 20], [50, 50, 20]]), 10.0)
    assert check_plan(a, {"b": b}, 5.0).other == "b"
    assert closest_approach(a, b)[0] == pytest.approx(0.0, abs=1e-9)
    delay = departure_delay_s(a, {"b": b}, 5.0)
    assert delay is not None and delay > 0
    assert check_plan(a.shifted(delay), {"b": b}, 5.0, 0.0) is None
    up = timed_path(np.array([[50, -50, 26], [50, 50, 26]]), 10.0)
    assert check_plan(a, {"b": up}, 5.0) is None
    # the same crossing resolved by a layer: the first of the candidate altitudes that is clear
    assert clear_altitude_m(a.pos_enu_m, 10.0, 0.0, {"b": b}, 5.0, [20.0, 23.0, 25.0, 30.0]) == 25.0
    assert clear_altitude_m(a.pos_enu_m, 10.0, 0.0, {"b": b}, 5.0, [20.0, 22.0]) is None


def test_trajectory_input_is_checked() -> None:
    with pytest.raises(PlanningError):
        Trajectory(np.array([1.0, 0.0]), np.zeros((2, 3)))
    with pytest.raises(PlanningError):
        Trajectory(np.array([1.0, 1.0]), np.zeros((2, 3)))           # two places at once
    assert len(timed_path(np.array([[0, 0, 0], [0, 0, 0], [5, 0, 0]]), 5.0).t_s) == 2
    with pytest.raises(PlanningError):
        timed_path(np.zeros((2, 3)), 0.0)


def test_layers_are_the_separation_apart_and_bounded() -> None:
    alts = layer_altitudes_m(["a", "b", "c"], 20.0, 5.0)
    assert alts == {"a": 20.0, "b": 25.0, "c": 30.0}
    with pytest.raises(ConfigError, match=r"fleet\.min_separation_m"):
        layer_altitudes_m(range(10), 20.0, 10.0, max_alt_m=60.0)


@pytest.mark.parametrize("spacing_m", [9.0, 3.0])
def test_takeoff_and_landing_are_staggered_and_clear(spacing_m) -> None:
    homes = {i: np.array([spacing_m * (i % 2), spacing_m * (i // 2), 0.0]) for i in range(4)}
    alts = layer_altitudes_m(list(homes), 20.0, 5.0)
    up = takeoff_schedule(homes, alts, 5.0, climb_m_s=2.5, gap_s=2.0)
    assert sorted(up, key=up.get) == [3, 2, 1, 0]                     # highest layer first
    assert all(b - a >= 2.0 for a, b in itertools.pairwise(sorted(up.values())))
    climbs = {v: vertical_move(homes[v], 0.0, alts[v], 2.5, up[v]) for v in homes}
    for v in homes:           # from its take-off on, each is clear of those that took off before it
        before = {k: m for k, m in climbs.items() if up[k] < up[v]}
        assert check_plan(climbs[v], before, 5.0) is None
    down = landing_schedule(homes, alts, 5.0, descent_m_s=1.0)
    assert sorted(down, key=down.get) == [0, 1, 2, 3]                 # lowest layer first
    descents = {v: vertical_move(homes[v], alts[v], 0.0, 1.0, down[v]) for v in homes}
    for v in homes:           # clear of every vehicle still in the air
        for k in homes:
            if down[k] < down[v] and descents[k].end_s > down[v]:
                assert first_conflict(descents[v], descents[k], 5.0, down[v], descents[k].end_s) is None
    if spacing_m < 5.0:
        # pads nearer than the separation, a short gap: each waits until the one before is clear
        # above it (4 m up: sqrt(3² + 4²) = 5 m) instead of the 0.5 s gap alone
        quick = takeoff_schedule(homes, alts, 5.0, climb_m_s=2.5, gap_s=0.5)
        assert quick[2] - quick[3] >= 4.0 / 2.5


def test_braking_comes_to_rest_at_the_runners_braking_distance() -> None:
    m = BrakeModel(lag_s=0.3, accel_m_s2=2.5)
    tr = braking_trajectory(np.zeros(3), np.array([8.0, 0.0, 0.0]), m)
    assert tr.at(1e6)[0] == pytest.approx(braking_distance_m(8.0, 0.3, 2.5))
    on = braking_trajectory(np.zeros(3), np.array([8.0, 0.0, 0.0]), m, go_on_s=1.0)
    assert on.at(1e6)[0] == pytest.approx(8.0 + braking_distance_m(8.0, 0.3, 2.5))
    assert braking_trajectory(np.ones(3), np.zeros(3), m).at(5.0) == pytest.approx(np.ones(3))


def test_the_run_time_check_brakes_before_a_head_on_breach_and_not_otherwise() -> None:
    m = BrakeModel(0.3, 2.5)
    v = np.array([8.0, 0.0, 0.0])
    stop = braking_distance_m(8.0, 0.3, 2.5)
    # head on: each needs its braking distance plus one step of flight
    far = 2 * (stop + 8.0 * 0.5) + 5.0 + 1.0
    ok = separation_check(np.zeros(3), v, {"b": (np.array([far, 0, 0]), -v)}, m, 5.0, 0.5)
    assert ok.action is Action.CONTINUE and ok.closest_m >= 5.0
    near = far - 2.0
    c = separation_check(np.zeros(3), v, {"b": (np.array([near, 0, 0]), -v)}, m, 5.0, 0.5)
    assert c.action is Action.BRAKE and c.other == "b" and c.must_stop
    # braking now (what the check of one step before cleared) keeps the separation
    mine = braking_trajectory(np.zeros(3), v, m, go_on_s=0.5)
    theirs = braking_trajectory(np.array([far, 0, 0]), -v, m, go_on_s=0.5)
    assert closest_approach(mine, theirs)[0] >= 5.0
    # at rest, setting off towards another: hold
    h = separation_check(np.zeros(3), np.zeros(3), {"b": (np.array([8.0, 0, 0]), np.zeros(3))}, m, 5.0,
                         0.5, next_vel_enu_m_s=v)
    assert h.action is Action.HOLD
    # following 8 m behind at the same speed: if the one ahead brakes now, one more step closes 4 m
    f = separation_check(np.zeros(3), v, {"b": (np.array([8.0, 0, 0]), v)}, m, 5.0, 0.5)
    assert f.action is Action.BRAKE
    assert separation_check(np.zeros(3), v, {"b": (np.array([12.0, 0, 0]), v)}, m, 5.0, 0.5).action \
        is Action.CONTINUE
    # parallel, 10 m apart: go on
    p = separation_check(np.zeros(3), v, {"b": (np.array([0, 10.0, 0]), v)}, m, 5.0, 0.5)
    assert p.action is Action.CONTINUE


def test_inside_the_separation_only_moving_apart_is_allowed() -> None:
    m = BrakeModel(0.3, 2.5)
    away = separation_check(np.zeros(3), np.zeros(3), {"b": (np.array([3.0, 0, 0]), np.zeros(3))}, m, 5.0,
                            0.5, next_vel_enu_m_s=np.array([-2.0, 0, 0]))
    assert away.action is Action.CONTINUE
    towards = separation_check(np.zeros(3), np.zeros(3), {"b": (np.array([3.0, 0, 0]), np.zeros(3))}, m,
                               5.0, 0.5, next_vel_enu_m_s=np.array([2.0, 0, 0]))
    assert towards.action is Action.HOLD


def test_the_referee_finds_the_closest_pair_over_the_common_span() -> None:
    t = np.linspace(0, 10, 21)
    a = np.column_stack([t, t * 10, np.zeros_like(t), np.full_like(t, 20)])
    b = np.column_stack([t, 100 - t * 10, np.full_like(t, 3.0), np.full_like(t, 20)])
    late = np.array([[100.0, 50, 0, 20], [110.0, 50, 0, 20]])       # flies when the others have landed
    cp = closest_pair({"a": a, "b": b, "c": late}, dt_s=0.01)
    assert cp.pair == ("a", "b") and cp.distance_m == pytest.approx(3.0, abs=1e-3)
    assert cp.t_s == pytest.approx(5.0, abs=0.02)
    assert closest_pair({"a": a}).pair is None
    with pytest.raises(UavnavError, match="vehicle b"):
        closest_pair({"a": a, "b": b[:, :3]})
