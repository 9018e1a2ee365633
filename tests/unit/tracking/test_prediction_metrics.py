"""Intercept solver, track prediction, OSPA and RMSE."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import assume, given, settings
from hypothesis import strategies as st

from uavnav.errors import TrackingError
from uavnav.tracking import (
    CVFilterFactory,
    Detection,
    IMMFilterFactory,
    intercept_filter,
    ospa,
    rmse,
    solve_intercept_cv,
)

vec = st.lists(st.floats(-200, 200), min_size=3, max_size=3).map(np.array)
vel = st.lists(st.floats(-3, 3), min_size=3, max_size=3).map(np.array)


@settings(max_examples=200, deadline=None)
@given(vec, vec, vel, st.floats(6.0, 20.0))
def test_intercept_is_reached_by_both_at_the_same_time(pursuer, target, v, speed) -> None:
    sol = solve_intercept_cv(pursuer, speed, target, v, time_s=100.0)
    assert sol.feasible                      # |v| <= 3 sqrt(3) < 6 <= speed
    tau = sol.time_s - 100.0
    assert tau >= 0
    np.testing.assert_allclose(sol.point_enu_m, target + v * tau, atol=1e-6)
    assert np.linalg.norm(sol.point_enu_m - pursuer) == pytest.approx(speed * tau, rel=1e-6, abs=1e-6)


@settings(max_examples=100, deadline=None)
@given(vec, vec, vel)
def test_a_faster_target_moving_away_cannot_be_intercepted(pursuer, target, v) -> None:
    d = target - pursuer
    assume(np.linalg.norm(v) > 1.0 and np.linalg.norm(d) > 1.0 and d @ v > 0)
    sol = solve_intercept_cv(pursuer, 0.5 * np.linalg.norm(v), target, v)
    assert not sol.feasible


def test_intercept_refuses_a_non_positive_speed() -> None:
    with pytest.raises(TrackingError, match="speed"):
        solve_intercept_cv(np.zeros(3), 0.0, np.ones(3), np.zeros(3))


@pytest.mark.parametrize("factory", [CVFilterFactory(0.5), IMMFilterFactory(0.5)], ids=["cv", "imm"])
def test_intercept_from_a_track_matches_the_closed_form(factory) -> None:
    rng = np.random.default_rng(0)
    v = np.array([2.0, -1.0, 0.0])
    f = factory(Detection(0.0, [50.0, 50.0, 0.0]))
    for k in range(1, 80):
        f.predict(k * 0.5)
        f.update(np.array([50.0, 50.0, 0.0]) + v * k * 0.5 + rng.normal(0, 0.5, 3))
    t0 = f.time_s
    pursuer = np.array([0.0, 0.0, 0.0])
    sol = intercept_filter(f, pursuer, 8.0, t0)
    assert sol.feasible
    # self-consistent: the track's forecast (5 s, then straight on at today's velocity) is at the point
    # when the pursuer gets there
    p5, v0 = f.forecast(t0 + 5.0)[0], f.estimate()[1]
    np.testing.assert_allclose(p5 + v0 * (sol.time_s - t0 - 5.0), sol.point_enu_m, atol=0.05)
    assert np.linalg.norm(sol.point_enu_m - pursuer) == pytest.approx(8.0 * (sol.time_s - t0), abs=0.05)
    # and close to where the real target is then (a ~20 s extrapolation of a 40 s track)
    true_point = np.array([50.0, 50.0, 0.0]) + v * sol.time_s
    assert np.linalg.norm(sol.point_enu_m - true_point) < 4.0
    # the closed form on the track's current state agrees to within the model difference
    pos, vel_est, _ = f.estimate()
    ref = solve_intercept_cv(pursuer, 8.0, pos, vel_est, t0)
    assert sol.time_s == pytest.approx(ref.time_s, abs=0.5)


def test_an_estimated_acceleration_is_not_carried_to_a_far_intercept() -> None:
    # a target circling at 1.5 m/s (radius 10 m): the IMM's CA mode holds its centripetal acceleration
    # (0.225 m/s²); carried to an intercept a minute away it would put the target hundreds of metres
    # off, where a target that never goes faster than 1.5 m/s cannot be
    f = IMMFilterFactory(0.3)(Detection(0.0, [10.0, 0.0, 0.0]))
    rng = np.random.default_rng(1)
    w, r = 0.15, 10.0
    for k in range(1, 121):
        t = 0.5 * k
        f.predict(t)
        f.update(np.array([r * np.cos(w * t), r * np.sin(w * t), 0.0]) + rng.normal(0, 0.3, 3))
    now = f.estimate()[0]
    pursuer = now + np.array([-450.0, 0.0, 0.0])
    sol = intercept_filter(f, pursuer, 8.0, f.time_s)
    tau = sol.time_s - f.time_s
    assert tau > 40.0
    # 5 s of the manoeuvre, then straight on at today's speed: within reach of a 1.5 m/s target
    assert np.linalg.norm(sol.point_enu_m - now) < 1.5 * tau + 10.0


def test_ospa_known_values() -> None:
    x = np.array([[0.0, 0, 0], [10.0, 0, 0]])
    assert ospa(x, x) == 0.0
    assert ospa([], [], c=5.0) == 0.0
    assert ospa(x, [], c=5.0) == 5.0
    # one point matched at distance 3, one missing: ((3² + 5²) / 2)^(1/2)
    assert ospa(x[:1] + np.array([3.0, 0, 0]), x, c=5.0, p=2) == pytest.approx(np.sqrt((9 + 25) / 2))
    # p = 1, both matched: mean of min(c, d)
    y = x + np.array([[1.0, 0, 0], [0, 20.0, 0]])
    assert ospa(x, y, c=5.0, p=1) == pytest.approx((1 + 5) / 2)
    with pytest.raises(TrackingError):
        ospa(x, y, c=0.0)


pts = st.lists(st.lists(st.floats(-30, 30), min_size=3, max_size=3), min_size=0, max_size=4).map(
    lambda v: np.array(v, dtype=float).reshape(-1, 3))


@settings(max_examples=150, deadline=None)
@given(pts, pts, pts, st.floats(1.0, 50.0), st.sampled_from([1.0, 2.0, 3.0]))
def test_ospa_is_a_metric_bounded_by_c(a, b, c_set, c, p) -> None:
    dab = ospa(a, b, c, p)
    assert 0.0 <= dab <= c + 1e-9
    assert dab == pytest.approx(ospa(b, a, c, p))
    assert dab <= ospa(a, c_set, c, p) + ospa(c_set, b, c, p) + 1e-9


def test_rmse() -> None:
    assert rmse([[3.0, 4.0, 0.0], [0.0, 0.0, 0.0]]) == pytest.approx(np.sqrt(12.5))
    assert np.isnan(rmse([]))
