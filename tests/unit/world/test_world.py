from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from uavnav.errors import ConfigError, WorldError
from uavnav.world import load_scenario
from uavnav.world.obstacles import FRO_CAP, CuboidSpec, DensitySpec, DynamicSpec, FroSpec, ObstacleSpec
from uavnav.world.pyramid import build_pyramid

from .conftest import MISSIONS, SHIPPED, small_scenario

NAMES = ["map1", "map2", "map3", "map4", "map5", "map5_density20", "map5_density25", "map5_density30",
         "search_and_capture", "search_and_capture_fleet"]


def test_all_nine_paper_scenarios_and_the_loops_are_shipped() -> None:
    assert sorted(p.stem for p in SHIPPED) == sorted(NAMES)


@pytest.mark.parametrize("path", SHIPPED, ids=lambda p: p.stem)
def test_shipped_scenario_builds_a_consistent_world(path) -> None:
    s = load_scenario(path)
    assert s.size_cells == (64, 64, 64) or path.stem == "search_and_capture_fleet"
    w = s.build_world()
    assert w.occupancy.shape == s.size_cells and w.occupancy.dtype == bool
    assert not any(w.occupancy[u.start_cell] for u in s.uavs)
    for t in s.targets:
        assert not w.static_all[t.cell]
    assert w.fro_fraction() <= FRO_CAP


def test_paper_maps_have_the_obstacle_kinds_of_their_names() -> None:
    kinds = {}
    for name in NAMES[:5]:
        o = load_scenario(MISSIONS / f"{name}.toml").obstacles
        kinds[name] = (bool(o.fio), o.fro is not None, o.dynamic is not None)
    assert kinds == {"map1": (False, False, False), "map2": (True, False, False), "map3": (True, True, False),
                     "map4": (False, True, True), "map5": (True, True, True)}


@pytest.mark.parametrize("frac", [0.2, 0.25, 0.3])
def test_density_maps_reach_the_requested_static_fraction(frac) -> None:
    s = load_scenario(MISSIONS / f"map5_density{int(frac * 100)}.toml")
    assert s.obstacles.density.occupied_fraction == pytest.approx(frac)
    w = s.build_world(seed=11)
    assert abs(w.static_all.mean() - frac) <= 0.001 + 1e-9


def test_world_is_reproducible_from_the_seed() -> None:
    s = load_scenario(MISSIONS / "map5.toml")
    a, b, c = s.build_world(3), s.build_world(3), s.build_world(4)
    np.testing.assert_array_equal(a.static_all, b.static_all)
    assert not np.array_equal(a.static_all, c.static_all)
    np.testing.assert_allclose(a.dynamic[0].position_enu_m(42.0), b.dynamic[0].position_enu_m(42.0))


def test_fro_never_exceed_the_cap_even_when_more_is_asked() -> None:
    from uavnav.world.obstacles import generate_fro
    s = small_scenario()
    g = s.grid
    cubes = generate_fro(g, g.empty(), FroSpec(fraction=0.5, size_cells=(1, 2)), g.empty(),
                         np.random.default_rng(1))
    occ = g.empty()
    for c in cubes:
        occ[c.cube.slices()] = True
    assert 0.07 <= occ.mean() <= FRO_CAP
    with pytest.raises(ConfigError, match=r"obstacles\.fro\.fraction"):
        small_scenario(obstacles=ObstacleSpec(fro=FroSpec(fraction=0.5))).build_world(1)


def test_scenarios_built_in_code_are_checked_like_files() -> None:
    s = small_scenario(obstacles=ObstacleSpec(fio=(CuboidSpec((0, 0, 0), (3, 3, 3)),)))
    with pytest.raises(ConfigError, match=r"uav\.start_cell.*inside obstacle"):
        s.build_world(0)


def test_fro_appear_at_run_time_and_keep_the_pyramid_exact() -> None:
    s = small_scenario(obstacles=ObstacleSpec(fro=FroSpec(fraction=0.06, initial_share=0.3,
                                                          appear_window_s=(1.0, 5.0)),
                                              dynamic=DynamicSpec(count=3, speed_m_s=2.0)))
    w = s.build_world(2)
    late = [c for c in w.fro if c.appear_s > 0]
    assert late and all(not w.occupancy[c.cube.slices()].all() for c in late)
    appeared = []
    for _ in range(24):
        ch = w.step(0.25)
        appeared.extend(ch.appeared)
        for k, lvl in enumerate(build_pyramid(w.occupancy)):
            np.testing.assert_array_equal(w.pyramid[k], lvl)
    assert len(appeared) == len(late)
    assert all(w.occupancy[c.cube.slices()].all() for c in w.fro)


def test_fro_cube_waits_while_the_uav_is_in_its_place() -> None:
    s = small_scenario(obstacles=ObstacleSpec(fro=FroSpec(fraction=0.06, initial_share=0.0,
                                                          appear_window_s=(1.0, 1.0))))
    w = s.build_world(5)
    cube = w.fro[0].cube
    inside = w.cell_to_enu(np.array(cube.min_cell))
    w.step(2.0, uav_pos_enu_m=inside)
    assert not w.occupancy[cube.slices()].any()
    w.step(0.1, uav_pos_enu_m=w.start_enu_m)
    assert w.occupancy[cube.slices()].all()


def test_fro_cube_waits_while_the_uav_is_nearer_than_its_minimum_distance() -> None:
    s = small_scenario(obstacles=ObstacleSpec(fro=FroSpec(fraction=0.06, initial_share=0.0,
                                                          appear_window_s=(1.0, 1.0),
                                                          min_uav_distance_m=12.0)))
    w = s.build_world(5)
    cube = w.fro[0].cube
    cs = w.cell_size_m
    # 10 m beyond the cube's face along x (its box ends half a cell past the last cell centre)
    face_x = (cube.max_cell[0] - 0.5) * cs
    centre = w.cell_to_enu(np.array(cube.min_cell))
    near = np.array([face_x + 10.0, centre[1], centre[2]])
    w.step(2.0, uav_pos_enu_m=near)
    assert not w.occupancy[cube.slices()].any()
    w.step(0.1, uav_pos_enu_m=near + np.array([3.0, 0.0, 0.0]))      # 13 m: it appears
    assert w.occupancy[cube.slices()].all()


def test_fro_min_uav_distance_is_read_from_the_scenario_file() -> None:
    s = load_scenario(MISSIONS / "search_and_capture.toml")
    assert s.obstacles.fro is not None and s.obstacles.fro.min_uav_distance_m == 20.0


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_dynamic_obstacles_are_always_slower_than_the_uav(seed) -> None:
    s = small_scenario(obstacles=ObstacleSpec(fio=(CuboidSpec((6, 6, 0), (4, 4, 6)),),
                                              dynamic=DynamicSpec(count=5, speed_m_s=7.9)))
    w = s.build_world(seed)
    dt = 0.1
    ts = np.arange(0, 60, dt)
    for d in w.dynamic:
        pos = np.array([d.position_enu_m(t) for t in ts])
        speed = np.linalg.norm(np.diff(pos, axis=0), axis=1) / dt
        assert speed.max() <= 7.9 + 1e-9 < s.uav.speed_m_s
        assert speed.mean() > 0.5 * 0.5 * 7.9           # they do move
        cells = w.enu_to_cell(pos)
        assert w.in_bounds(cells).all()
        assert not w.static_all[cells[:, 0], cells[:, 1], cells[:, 2]].any()


def test_dynamic_obstacles_occupy_the_cell_they_are_in() -> None:
    s = small_scenario(obstacles=ObstacleSpec(dynamic=DynamicSpec(count=4, speed_m_s=3.0)))
    w = s.build_world(0)
    for _ in range(10):
        w.step(0.5)
        cells = w.enu_to_cell(w.dynamic_positions_enu_m())
        assert w.occupancy[cells[:, 0], cells[:, 1], cells[:, 2]].all()
        assert w.occupancy.sum() == len(np.unique(cells, axis=0))


def test_dynamic_obstacle_as_fast_as_the_uav_is_refused() -> None:
    from uavnav.world.obstacles import make_dynamic_obstacles
    s = small_scenario()
    with pytest.raises(WorldError, match=r"obstacles\.dynamic\.speed_m_s"):
        make_dynamic_obstacles(s.grid, s.grid.empty(), DynamicSpec(count=1, speed_m_s=8.0), s.grid.empty(),
                               8.0, np.random.default_rng(0))


def test_with_changes_builds_the_benchmark_densities_over_seeds() -> None:
    base = load_scenario(MISSIONS / "map5.toml")
    for frac in (0.2, 0.3):
        s = base.with_changes(density=frac)
        w = s.build_world(seed=123)
        assert abs(w.static_all.mean() - frac) <= 0.001 + 1e-9


def test_impossible_density_is_a_world_error_naming_the_field() -> None:
    from uavnav.geo import GeoOrigin
    from uavnav.world.grid import GridSpec
    # On a 5x5x5 grid the start's keep-out (2 cells around it) leaves too little room for 50 %.
    s = small_scenario(grid=GridSpec((5, 5, 5), 2.0, GeoOrigin(0.0, 0.0, 0.0)),
                       obstacles=ObstacleSpec(density=DensitySpec(0.5)))
    with pytest.raises(WorldError, match=r"obstacles\.density\.occupied_fraction.*impossible"):
        s.build_world(0)


@settings(max_examples=15, deadline=None)
@given(seed=st.integers(0, 2**31), dts=st.lists(st.floats(0.0, 3.0), min_size=1, max_size=12))
def test_truth_and_pyramid_stay_exact_over_random_steps(seed, dts) -> None:
    s = small_scenario(obstacles=ObstacleSpec(fio=(CuboidSpec((6, 6, 0), (3, 3, 5)),),
                                              fro=FroSpec(fraction=0.06, initial_share=0.4,
                                                          appear_window_s=(0.5, 8.0)),
                                              dynamic=DynamicSpec(count=4, speed_m_s=5.0)))
    w = s.build_world(seed)
    for dt in dts:
        w.step(dt)
        dyn = w.enu_to_cell(w.dynamic_positions_enu_m())
        expected = w.static_occupancy.copy()
        expected[dyn[:, 0], dyn[:, 1], dyn[:, 2]] = True
        np.testing.assert_array_equal(w.occupancy, expected)
        present = [c for c in w.fro if c.appear_s <= w.time_s]
        assert all(w.static_occupancy[c.cube.slices()].all() for c in present)
        for k, lvl in enumerate(build_pyramid(w.occupancy)):
            np.testing.assert_array_equal(w.pyramid[k], lvl)


def test_generated_obstacles_keep_clear_of_the_take_off_column() -> None:
    # The vehicle climbs straight up from the ground under its start cell before the runner steers:
    # a cube beside that column (map5 seed 24 once had one in it) breaks the margin at take-off.
    from uavnav.geo import GeoOrigin
    from uavnav.world.grid import GridSpec
    from uavnav.world.scenario import UavSpec
    from uavnav.world.state import KEEP_OUT_CELLS

    s = small_scenario(grid=GridSpec((12, 12, 10), 2.0, GeoOrigin(0.0, 0.0, 0.0)),
                       uav=UavSpec(start_cell=(2, 2, 3), speed_m_s=8.0, takeoff_alt_m=12.0),
                       obstacles=ObstacleSpec(density=DensitySpec(0.3, block_size_cells=(1, 3)),
                                              fro=FroSpec(fraction=0.06)))
    k = KEEP_OUT_CELLS
    for seed in range(4):
        w = s.build_world(seed)
        # x, y within k cells of the column, from the ground to k cells above the take-off cell (6)
        assert not w.static_all[:2 + k + 1, :2 + k + 1, :6 + k + 1].any(), seed
        assert w.static_all.mean() > 0.25
