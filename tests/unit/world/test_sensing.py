from __future__ import annotations

import numpy as np

from uavnav.world.obstacles import CuboidSpec, DynamicSpec, FroSpec, ObstacleSpec
from uavnav.world.pyramid import build_pyramid
from uavnav.world.sensing import KnownMap, SensorModel, sense
from uavnav.world.targets import TargetSpec

from .conftest import small_scenario


def test_sensor_sees_exactly_the_cells_within_its_radius() -> None:
    w = small_scenario().build_world(0)
    sensor = SensorModel(radius_m=7.0)
    pos = np.array([13.3, 9.1, 5.2])
    obs = sensor.sense(w, pos, np.random.default_rng(0))
    all_cells = np.argwhere(np.ones(w.shape, bool))
    d = np.linalg.norm(w.cell_to_enu(all_cells) - pos, axis=1)
    expected = {tuple(c) for c in all_cells[d <= 7.0]}
    assert {tuple(c) for c in obs.cells} == expected
    assert len(obs.cells) == len(expected)       # no duplicates


def test_targets_detected_only_within_the_radius_with_noise_and_without_identity() -> None:
    s = small_scenario(targets=(TargetSpec("near", "static", (4, 4, 2)),
                                TargetSpec("far", "static", (14, 14, 6))))
    w = s.build_world(0)
    sensor = SensorModel(radius_m=10.0, noise_sigma_m=0.5, p_detect=1.0)
    rng = np.random.default_rng(1)
    errs = []
    for _ in range(200):
        obs = sensor.sense(w, np.array([6.0, 6.0, 4.0]), rng)
        assert obs.truth_ids == ("near",)
        assert not hasattr(obs.detections[0], "id")
        errs.append(obs.detections[0].pos_enu_m - np.array([8.0, 8.0, 4.0]))
    errs = np.array(errs)
    assert abs(errs.std() - 0.5) < 0.08 and np.abs(errs.mean(axis=0)).max() < 0.15


def test_detection_probability_and_absent_targets() -> None:
    s = small_scenario(targets=(TargetSpec("A", "static", (4, 4, 2)),
                                TargetSpec("V", "time_varying", (5, 4, 2), windows_s=((50.0, 60.0),))))
    w = s.build_world(0)
    sensor = SensorModel(radius_m=10.0, p_detect=0.7)
    rng = np.random.default_rng(2)
    hits = [len(sensor.sense(w, np.array([8.0, 8.0, 4.0]), rng).detections) for _ in range(800)]
    assert abs(np.mean(hits) - 0.7) < 0.06       # only A: V is absent at t = 0 (0.06 is ~4 sigma)


def test_known_map_starts_from_the_fio_and_learns_fro_and_dynamic_obstacles() -> None:
    s = small_scenario(obstacles=ObstacleSpec(fio=(CuboidSpec((8, 8, 0), (2, 2, 4)),),
                                              fro=FroSpec(fraction=0.05, initial_share=1.0),
                                              dynamic=DynamicSpec(count=3, speed_m_s=3.0)))
    w = s.build_world(3)
    known = KnownMap.from_world(w)
    np.testing.assert_array_equal(known.occupancy, w.fio_occupancy)
    rng = np.random.default_rng(0)
    pos = w.start_enu_m
    obs = sense(w, pos, rng, SensorModel(radius_m=12.0))
    upd = known.integrate(obs)
    truth_in_range = obs.cells[w.occupancy[obs.cells[:, 0], obs.cells[:, 1], obs.cells[:, 2]]]
    new = {tuple(c) for c in upd.new_occupied}
    assert new == {tuple(c) for c in truth_in_range} - {tuple(c) for c in np.argwhere(w.fio_occupancy)}
    # outside the range nothing was learnt
    far = ~known.observed
    np.testing.assert_array_equal(known.occupancy[far], w.fio_occupancy[far])
    for k, lvl in enumerate(build_pyramid(known.occupancy)):
        np.testing.assert_array_equal(known.pyramid[k], lvl)


def test_known_map_clears_a_dynamic_obstacle_that_moved_on() -> None:
    s = small_scenario(obstacles=ObstacleSpec(dynamic=DynamicSpec(count=1, speed_m_s=4.0)))
    w = s.build_world(1)
    known = KnownMap.from_world(w, prior="none")
    sensor = SensorModel(radius_m=100.0)      # sees the whole grid
    rng = np.random.default_rng(0)
    c0 = tuple(w.enu_to_cell(w.dynamic_positions_enu_m()[0]))
    known.integrate(sensor.sense(w, w.start_enu_m, rng))
    assert known.occupancy[c0] and known.occupancy.sum() == 1
    w.step(3.0)
    c1 = tuple(w.enu_to_cell(w.dynamic_positions_enu_m()[0]))
    assert c1 != c0
    upd = known.integrate(sensor.sense(w, w.start_enu_m, rng))
    assert {tuple(c) for c in upd.cleared} == {c0} and {tuple(c) for c in upd.new_occupied} == {c1}
    assert not known.occupancy[c0] and known.occupancy[c1] and known.observed.all()
