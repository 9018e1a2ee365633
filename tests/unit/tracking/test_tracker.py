"""The composed tracker on synthetic scenes: crossing targets, missed detections, clutter, a target that
vanishes and comes back, deletion, and the sensor's field of view."""

from __future__ import annotations

import numpy as np

from uavnav.tracking import Detection, Tracker, TrackingScore, TrackStatus

from .synthetic import cv_truth, scans

SIGMA = 1.0


def _majority_source(history: dict[int, list[str | None]]) -> dict[int, str]:
    return {tid: max(set(srcs), key=srcs.count) for tid, srcs in history.items() if srcs}


def _nearest_truth(snapshot, present) -> str:
    return min(present, key=lambda k: np.linalg.norm(present[k] - snapshot.pos_enu_m))


def test_two_crossing_targets_keep_their_identities() -> None:
    # X-shaped crossing at t = 20 s, 8 m apart in height so the tracks stay resolvable at the crossing
    truths = {"a": cv_truth((-40.0, -40.0, 10.0), (2.0, 2.0, 0.0)),
              "b": cv_truth((40.0, -40.0, 18.0), (-2.0, 2.0, 0.0))}
    tracker = Tracker.default(SIGMA)
    owner: dict[int, str] = {}
    for t, dets, present in scans(truths, sigma_m=SIGMA, dt_s=0.5, n=80, seed=5):
        tracker.step(t, dets)
        for snap in tracker.confirmed():
            who = _nearest_truth(snap, present)
            owner.setdefault(snap.track_id, who)
            assert owner[snap.track_id] == who, f"track {snap.track_id} swapped at t={t}"
    assert len(owner) == 2 and set(owner.values()) == {"a", "b"}
    assert {s.track_id for s in tracker.confirmed()} == set(owner)


def test_two_targets_crossing_in_the_same_plane_do_not_swap() -> None:
    truths = {"a": cv_truth((-30.0, 0.0, 10.0), (3.0, 0.0, 0.0)),
              "b": cv_truth((0.0, -30.0, 10.0), (0.0, 3.0, 0.0))}
    tracker = Tracker.default(SIGMA)
    owner: dict[int, str] = {}
    for t, dets, present in scans(truths, sigma_m=SIGMA, dt_s=0.5, n=40, seed=2):
        tracker.step(t, dets)
        if t > 15.0:   # after the crossing at t = 10 s each track must still follow the target it started on
            for snap in tracker.confirmed():
                assert _nearest_truth(snap, present) == owner[snap.track_id]
        elif t < 8.0:
            for snap in tracker.confirmed():
                owner[snap.track_id] = _nearest_truth(snap, present)
    assert len(tracker.confirmed()) == 2


def test_missed_detections_keep_one_track_with_one_id() -> None:
    tracker = Tracker.default(SIGMA)
    ids = set()
    for t, dets, _ in scans({"a": cv_truth((0, 0, 10), (1.0, -2.0, 0))}, sigma_m=SIGMA, dt_s=0.5, n=200,
                            seed=7, p_detect=0.6):
        tracker.step(t, dets)
        ids |= {s.track_id for s in tracker.confirmed()}
    assert ids == {1}
    assert tracker.confirmed()[0].status is TrackStatus.CONFIRMED


def test_clutter_does_not_make_confirmed_tracks_and_the_target_is_tracked() -> None:
    tracker = Tracker.default(SIGMA)
    score = TrackingScore(c=10.0)
    false_confirmed = 0
    for t, dets, present in scans({"a": cv_truth((0, 0, 0), (1.0, 1.0, 0))}, sigma_m=SIGMA, dt_s=0.5,
                                  n=200, seed=9, p_detect=0.9, clutter_rate=3.0,
                                  clutter_box_m=(-100.0, 100.0)):
        tracker.step(t, dets)
        conf = tracker.confirmed()
        false_confirmed += sum(np.linalg.norm(s.pos_enu_m - present["a"]) > 10.0 for s in conf)
        if t >= 20.0:
            score.add([s.pos_enu_m for s in conf], list(present.values()))
    # 600 clutter points over 200 scans; M-of-N with a 0.999 gate keeps nearly all of them out
    assert false_confirmed <= 5
    assert score.rmse_m < 1.0 * SIGMA
    assert score.mean_ospa_m < 2.0


def test_target_that_vanishes_and_reappears_is_reacquired_with_the_same_id() -> None:
    base = cv_truth((0.0, 0.0, 5.0), (0.5, 0.0, 0.0))

    def blinking(t: float):
        return None if 30.0 <= t < 45.0 else base(t)

    tracker = Tracker.default(SIGMA)
    statuses = []
    for t, dets, _ in scans({"a": blinking}, sigma_m=SIGMA, dt_s=0.5, n=140, seed=4):
        tracker.step(t, dets)
        statuses.append([(s.track_id, s.status) for s in tracker.confirmed()])
    assert statuses[-1] == [(1, TrackStatus.CONFIRMED)]
    assert (1, TrackStatus.LOST) in statuses[75]          # t = 37.5 s: gone, coasting
    snap = tracker.confirmed()[0]
    assert snap.reacquisitions == 1
    assert all(tid == 1 for row in statuses for tid, _ in row)


def test_a_target_that_never_comes_back_is_deleted() -> None:
    base = cv_truth((0.0, 0.0, 5.0), (1.0, 0.0, 0.0))
    tracker = Tracker.default(SIGMA, lost_timeout_s=10.0)
    for t, dets, _ in scans({"a": lambda t: base(t) if t < 20.0 else None}, sigma_m=SIGMA, dt_s=0.5,
                            n=70, seed=4):
        tracker.step(t, dets)
        if 26.0 < t < 30.0:
            assert [s.status for s in tracker.confirmed()] == [TrackStatus.LOST]
    assert tracker.tracks() == ()


def test_out_of_view_scans_are_not_misses() -> None:
    base = cv_truth((0.0, 0.0, 5.0), (0.0, 0.0, 0.0))
    tracker = Tracker.default(SIGMA)
    for t, dets, _ in scans({"a": base}, sigma_m=SIGMA, dt_s=0.5, n=20, seed=1):
        tracker.step(t, dets)
    for k in range(20, 60):   # the sensor looks elsewhere: nothing seen, nothing could have been
        tracker.step(k * 0.5, [], in_view=lambda pos: bool(np.linalg.norm(pos - [500, 0, 0]) < 30))
    snap = tracker.confirmed()[0]
    assert snap.status is TrackStatus.CONFIRMED and snap.misses == 0


def test_ids_are_unique_and_never_reused() -> None:
    tracker = Tracker.default(SIGMA, lost_timeout_s=2.0)
    seen = []
    for round_ in range(3):
        start = round_ * 20.0
        rng = np.random.default_rng(round_)
        for k in range(10):
            t = start + k * 0.5
            tracker.step(t, [Detection(t, np.array([round_ * 100.0, 0, 0]) + rng.normal(0, SIGMA, 3))])
        seen += [s.track_id for s in tracker.confirmed() if s.status is TrackStatus.CONFIRMED]
    assert len(set(seen)) == 3


def test_a_dropped_track_takes_no_more_detections() -> None:
    """After drop (its target caught at t = 10 s), another target's detections start a track of their
    own instead of going to the caught target's coasting track."""
    a = cv_truth((0.0, 0.0, 5.0), (0.5, 0.0, 0.0))
    b = cv_truth((20.0, 0.0, 5.0), (0.0, 0.0, 0.0))
    truths = {"a": lambda t: a(t) if t < 10.0 else None, "b": lambda t: b(t) if t >= 10.0 else None}
    tracker = Tracker.default(SIGMA)
    caught = None
    for t, dets, _ in scans(truths, sigma_m=SIGMA, dt_s=0.5, n=40, seed=4):
        if caught is None and t >= 10.0:
            (caught,) = tracker.confirmed()
            assert tracker.drop(caught.track_id) and not tracker.drop(caught.track_id)
        tracker.step(t, dets)
    (new,) = tracker.confirmed()
    assert new.track_id != caught.track_id and np.linalg.norm(new.pos_enu_m - b(19.5)) < 3.0
