"""The per-track filters on synthetic truth: CV converges below half the sensor noise, the IMM follows a
turn that a quiet CV filter loses."""

from __future__ import annotations

import numpy as np
import pytest

from uavnav.errors import TrackingError
from uavnav.tracking import CVFilterFactory, Detection, IMMFilterFactory, Tracker, rmse
from uavnav.tracking.models.filters import ConstantAcceleration, ConstantVelocity

from .synthetic import cv_truth, scans, turning_truth

SIGMA = 2.0


def _run_single(factory, truth, *, n: int, dt: float = 0.5, seed: int = 3, after_s: float = 30.0):
    filt = None
    errors, mode_probs = [], []
    for t, dets, present in scans({"a": truth}, sigma_m=SIGMA, dt_s=dt, n=n, seed=seed):
        if filt is None:
            filt = factory(dets[0])
        else:
            filt.predict(t)
            filt.update(dets[0].pos_enu_m)
        if t >= after_s:
            errors.append(filt.estimate()[0] - present["a"])
        if hasattr(filt, "mode_probabilities"):
            mode_probs.append(filt.mode_probabilities)
    return rmse(errors), np.array(mode_probs)


@pytest.mark.parametrize("factory", [CVFilterFactory(SIGMA, accel_var_m2_s4=1e-4), IMMFilterFactory(SIGMA)],
                         ids=["cv", "imm"])
def test_constant_velocity_target_rmse_after_convergence_is_below_half_sigma(factory) -> None:
    err, _ = _run_single(factory, cv_truth((10.0, -5.0, 30.0), (2.0, 1.0, 0.0)), n=300)
    assert err <= 0.5 * SIGMA   # 3D Euclidean RMSE, while a single measurement's is sigma * sqrt(3)


def test_tracker_on_constant_velocity_target_meets_rmse_bound_with_one_confirmed_track() -> None:
    tracker = Tracker.default(SIGMA)
    errors = []
    for t, dets, present in scans({"a": cv_truth((0.0, 0.0, 10.0), (-1.5, 2.5, 0.0))}, sigma_m=SIGMA,
                                  dt_s=0.5, n=300, seed=11):
        tracker.step(t, dets)
        conf = tracker.confirmed()
        assert len(conf) <= 1
        if t >= 30.0:
            errors.append(conf[0].pos_enu_m - present["a"])
    assert rmse(errors) <= 0.5 * SIGMA
    assert [s.track_id for s in tracker.confirmed()] == [1]


def test_imm_follows_a_turn_that_a_quiet_cv_filter_loses_and_switches_mode() -> None:
    truth = turning_truth()
    imm_err, probs = _run_single(IMMFilterFactory(SIGMA), truth, n=400, after_s=45.0)
    cv_err, _ = _run_single(CVFilterFactory(SIGMA, accel_var_m2_s4=1e-4), truth, n=400, after_s=45.0)
    assert imm_err < 1.5 * SIGMA
    assert cv_err > 3 * imm_err
    # the manoeuvre (CA) mode gains weight once the turn starts (t > 40 s is scan 80)
    assert probs[100:, 1].mean() > probs[40:80, 1].mean()


def test_forecast_does_not_change_the_filter_and_extrapolates_velocity() -> None:
    for factory in (CVFilterFactory(SIGMA), IMMFilterFactory(SIGMA)):
        f = None
        for t, dets, _ in scans({"a": cv_truth((0, 0, 0), (3, 0, 0))}, sigma_m=0.1, dt_s=0.5, n=60, seed=1):
            if f is None:
                f = factory(dets[0])
            else:
                f.predict(t)
                f.update(dets[0].pos_enu_m)
        before = f.estimate()[0].copy()
        pos, _, cov = f.forecast(f.time_s + 10.0)
        np.testing.assert_allclose(f.estimate()[0], before)
        np.testing.assert_allclose(pos, before + np.array([30.0, 0, 0]), atol=1.0)
        assert np.all(np.linalg.eigvalsh(cov) > 0)


def test_imm_forecast_is_a_deep_copy_predicted_and_touches_no_state() -> None:
    # the forecast's twin shares arrays with the filter: nothing of the filter may move, and the
    # answer must be the deep copy's to the bit (the closed loop's replays depend on it)
    import copy
    f = None
    for t, dets, _ in scans({"a": turning_truth()}, sigma_m=SIGMA, dt_s=0.5, n=120, seed=4):
        if f is None:
            f = IMMFilterFactory(SIGMA)(dets[0])
        else:
            f.predict(t)
            f.update(dets[0].pos_enu_m)
    arrays = lambda g: [g.imm.x, g.imm.P, g.imm.mu, g.imm.omega,  # noqa: E731
                        *[a for kf in g.imm.filters for a in (kf.x, kf.P, kf.F, kf.Q)]]
    before = [a.copy() for a in arrays(f)]
    twin = copy.deepcopy(f)
    twin.predict(f.time_s + 7.5)
    want = twin.estimate()
    for _ in range(2):
        got = f.forecast(f.time_s + 7.5)
        for g, w in zip(got, want, strict=True):
            assert np.array_equal(g, w)
    for a, b in zip(arrays(f), before, strict=True):
        assert np.array_equal(a, b)
    assert f.time_s == twin.time_s - 7.5


def test_predicting_backwards_in_time_is_refused() -> None:
    f = CVFilterFactory(SIGMA)(Detection(5.0, [0, 0, 0]))
    with pytest.raises(TrackingError, match="backwards"):
        f.predict(4.0)


def test_models_have_the_textbook_transition_matrices() -> None:
    f, q = ConstantVelocity(accel_var_m2_s4=2.0).matrices(0.5)
    x = np.array([1.0, 2, 3, 4, 5, 6])
    np.testing.assert_allclose(f @ x, [3.0, 4.5, 6, 4, 5, 6])
    np.testing.assert_allclose(q[0, 0], 2.0 * 0.5**4 / 4)
    np.testing.assert_allclose(q[0, 3], 2.0 * 0.5**3 / 2)
    f9, _ = ConstantVelocity(with_acceleration=True).matrices(1.0)
    np.testing.assert_allclose(f9 @ np.r_[x, 1, 1, 1], [5, 7, 9, 4, 5, 6, 0, 0, 0])
    fa, qa = ConstantAcceleration(jerk_var=1.0).matrices(2.0)
    np.testing.assert_allclose(fa @ np.r_[np.zeros(6), 1, 0, 0], [2, 0, 0, 2, 0, 0, 1, 0, 0])
    assert np.all(np.linalg.eigvalsh(qa) > -1e-12)


def test_detection_refuses_non_finite_positions() -> None:
    with pytest.raises(TrackingError, match="pos_enu_m"):
        Detection(0.0, [0.0, np.nan, 1.0])
    with pytest.raises(TrackingError, match="pos_enu_m"):
        Detection(0.0, [0.0, 1.0])


def _static_rmse(factory, *, runs: int = 30, n: int = 24, dt: float = 0.5, sigma: float = 1.0) -> float:
    """3D RMSE of a static target's estimate over updates 10..n, pooled over ``runs`` noise draws."""
    rng = np.random.default_rng(5)
    truth = np.array([40.0, -20.0, 6.0])
    errors = []
    for _ in range(runs):
        filt = factory(Detection(0.0, truth + rng.normal(0.0, sigma, 3)))
        for k in range(1, n):
            filt.predict(k * dt)
            filt.update(truth + rng.normal(0.0, sigma, 3))
            if k + 1 >= 10:
                errors.append(filt.estimate()[0] - truth)
    return rmse(errors)


def test_static_target_at_the_loops_rate_and_update_count_reaches_half_sigma() -> None:
    # search-and-capture: 2 Hz scans, σ = 1 m, ~10-25 updates before the capture. Estimating a velocity
    # costs position accuracy (end point of a line fit: ≈ 4σ²/n per axis), so the two-mode IMM stays far
    # above σ/2 this early; the stationary mode brings it close to the σ/√n of averaging a fixed point.
    with_stationary = _static_rmse(IMMFilterFactory(1.0))
    two_mode = _static_rmse(IMMFilterFactory(1.0, initial_stationary_prob=0.0))
    assert with_stationary <= 0.5
    assert two_mode > 0.7
