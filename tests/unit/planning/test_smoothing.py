"""Centripetal Catmull-Rom smoothing, its collision repair and the thinning into waypoints."""

from __future__ import annotations

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from uavnav.planning.smoothing import catmull_rom, smooth_curve, smooth_path
from uavnav.planning.traversal import path_is_free

pts = st.lists(st.tuples(*(st.floats(0, 20, allow_nan=False),) * 3), min_size=2, max_size=7).map(np.array)


def _min_dist(curve: np.ndarray, p: np.ndarray) -> float:
    return float(np.linalg.norm(curve - p, axis=1).min())


@settings(max_examples=60, deadline=None)
@given(pts)
def test_curve_passes_through_every_control_point_without_repeated_joints(points) -> None:
    curve, _ = catmull_rom(points, step=0.25)
    for p in points:
        assert _min_dist(curve, p) < 1e-9
    assert np.all(np.linalg.norm(np.diff(curve, axis=0), axis=1) > 0)  # no duplicated joint samples
    np.testing.assert_allclose(curve[0], points[0], atol=1e-9)
    np.testing.assert_allclose(curve[-1], points[-1], atol=1e-9)


def test_two_points_give_the_straight_segment() -> None:
    a, b = np.array([0.0, 0, 0]), np.array([4.0, 2, 1])
    curve, _ = catmull_rom(np.stack([a, b]))
    rel = curve - a
    cross = np.linalg.norm(np.cross(rel, b - a), axis=1)
    assert cross.max() < 1e-9 and len(curve) > 2


def test_no_cusp_at_a_sharp_corner() -> None:
    # Centripetal parameterisation: a hairpin gives a smooth turn, never a reversal between samples.
    corner = np.array([[0.0, 0, 0], [10, 0, 0], [10.5, 0.5, 0], [0, 1, 0]])
    curve, _ = catmull_rom(corner, step=0.05)
    d = np.diff(curve, axis=0)
    u = d / np.linalg.norm(d, axis=1)[:, None]
    assert np.min((u[1:] * u[:-1]).sum(axis=1)) > 0.0  # < 90° between consecutive sample chords


def test_curve_that_clips_a_corner_is_repaired_until_clear() -> None:
    occ = np.zeros((12, 12, 3), dtype=bool)
    occ[3:12, 0:9, :] = True            # an L-shaped corridor: go up x = 0..2, then along y = 10..11
    control = np.array([[1.0, 0, 1], [1.0, 10, 1], [11.0, 10, 1]])
    assert path_is_free(occ, control)
    raw, _ = catmull_rom(control, step=0.25)
    curve, ctrl, ok = smooth_curve(occ, control)
    assert ok and path_is_free(occ, curve)
    assert len(ctrl) >= len(control)
    for p in control:
        assert _min_dist(curve, p) < 1e-9
    del raw


def test_thinning_keeps_turns_and_drops_collinear_points() -> None:
    occ = np.zeros((30, 30, 3), dtype=bool)
    control = np.array([[0.0, 0, 1], [10, 0, 1], [20, 0, 1], [20, 20, 1]])
    sp = smooth_path(occ, control, cell_size_m=2.0, tolerance_m=0.5)
    assert sp.collision_free
    assert len(sp.waypoints_cells) < len(sp.curve_cells) / 5
    np.testing.assert_allclose(sp.waypoints_cells[0], control[0])
    np.testing.assert_allclose(sp.waypoints_cells[-1], control[-1])
    # Every curve sample is within the tolerance of the thinned legs.
    w = sp.waypoints_cells
    for p in sp.curve_cells:
        a, b = w[:-1], w[1:]
        t = np.clip(((p - a) * (b - a)).sum(1) / np.maximum(((b - a) ** 2).sum(1), 1e-12), 0, 1)
        assert np.min(np.linalg.norm(a + t[:, None] * (b - a) - p, axis=1)) <= 0.25 + 1e-9
    np.testing.assert_allclose(sp.waypoints_enu_m, sp.waypoints_cells * 2.0)
