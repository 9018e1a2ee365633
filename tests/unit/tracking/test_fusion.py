"""Several sensors, one tracker: each scan with its own sensor position, time and view."""

from __future__ import annotations

import numpy as np
import pytest

from uavnav.errors import TrackingError
from uavnav.tracking import Detection, SensorScan, Tracker, TrackStatus

A = np.array([0.0, 0.0, 20.0])          # vehicle A's sensor
B = np.array([500.0, 0.0, 20.0])        # vehicle B's, far away
R = 40.0


def det(t: float, p, sensor) -> Detection:
    return Detection(t, np.asarray(p, float), sensor_pos_enu_m=sensor)


def test_a_target_only_one_sensor_sees_is_confirmed_and_kept_despite_the_others_looks() -> None:
    tr = Tracker.default(1.0, m=3, n=3)
    target = np.array([10.0, 5.0, 2.0])
    for k in range(6):
        t = float(k)
        scans = [SensorScan(t, B, (), R), SensorScan(t, A, (det(t, target, A),) if k < 3 else (), R)]
        if k >= 3:
            # the target has moved out of A's view too (A flew on): nobody looks at it
            scans = [SensorScan(t, B, (), R), SensorScan(t, A + np.array([200.0, 0, 0]), (), R)]
        tr.fuse(scans)
    (x,) = tr.confirmed()
    assert x.status is TrackStatus.CONFIRMED and x.hits == 3 and x.misses == 0


def test_the_old_single_sensor_step_counts_every_scan_against_a_tentative_track() -> None:
    # what fuse() avoids: B's empty scans, given to step(), drop A's tentative track (3 of 3 needed)
    tr = Tracker.default(1.0, m=3, n=3)
    target = np.array([10.0, 5.0, 2.0])
    for k in range(3):
        t = float(k)
        tr.step(t, [Detection(t, target)], in_view=lambda p: bool(np.linalg.norm(p - A) <= R))
        tr.step(t, [], in_view=lambda p: bool(np.linalg.norm(p - B) <= R))
    assert tr.confirmed() == ()


def test_two_sensors_seeing_one_target_update_one_track() -> None:
    tr = Tracker.default(1.0, m=2, n=3)
    B2 = np.array([30.0, 0.0, 20.0])
    target = np.array([15.0, 0.0, 2.0])
    rng = np.random.default_rng(1)
    for k in range(4):
        t = float(k)
        tr.fuse([SensorScan(t, s, (det(t, target + rng.normal(0, 1.0, 3), s),), R) for s in (A, B2)])
    (x,) = tr.confirmed()
    assert x.hits == 8 and np.linalg.norm(x.pos_enu_m - target) < 2.0


def test_a_target_in_view_but_not_detected_is_missed_and_lost() -> None:
    tr = Tracker.default(1.0, m=2, n=3, lost_after_misses=3)
    target = np.array([10.0, 0.0, 2.0])
    for k in range(3):
        tr.fuse([SensorScan(float(k), A, (det(float(k), target, A),), R)])
    for k in range(3, 6):
        tr.fuse([SensorScan(float(k), A, (), R)])                # A looks there and sees nothing
    (x,) = tr.confirmed()
    assert x.status is TrackStatus.LOST


def test_scans_are_taken_in_time_order_and_old_ones_refused() -> None:
    tr = Tracker.default(1.0, m=1, n=1)
    tr.fuse([SensorScan(2.0, B, (), R), SensorScan(1.0, A, (det(1.0, [5, 0, 0], A),), R)])
    assert tr.time_s == 2.0 and len(tr.confirmed()) == 1
    with pytest.raises(TrackingError, match="older"):
        tr.fuse([SensorScan(1.5, A, (), R)])
    with pytest.raises(TrackingError):
        SensorScan(3.0, np.array([np.nan, 0, 0]))
    with pytest.raises(TrackingError):
        Detection(3.0, np.zeros(3), sensor_pos_enu_m=np.zeros(2))


def test_a_scan_without_a_radius_sees_everything() -> None:
    assert SensorScan(0.0, A).in_view(np.array([1e6, 0, 0]))
    assert not SensorScan(0.0, A, (), R).in_view(A + np.array([R + 1, 0, 0]))
