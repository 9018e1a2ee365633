from __future__ import annotations

import numpy as np
import pytest

from uavnav.world.obstacles import CuboidSpec, ObstacleSpec
from uavnav.world.targets import JumpSpec, TargetSpec

from .conftest import small_scenario


def _world(*targets, **kw):
    return small_scenario(targets=tuple(targets), **kw).build_world(0)


def test_static_target_never_moves_and_is_always_present() -> None:
    w = _world(TargetSpec("S", "static", (10, 10, 2)))
    g = w.target("S")
    for t in (0.0, 5.0, 1000.0):
        np.testing.assert_allclose(g.position_enu_m(t), [20.0, 20.0, 4.0])
        assert g.present(t)


def test_constant_velocity_target_moves_straight_then_bounces_off_the_edge() -> None:
    w = _world(TargetSpec("C", "moving", (2, 8, 3), motion="constant_velocity", velocity_m_s=(1.0, 0.0, 0.0)))
    g = w.target("C")
    np.testing.assert_allclose(g.position_enu_m(10.0), [14.0, 16.0, 6.0], atol=1e-9)
    # grid spans x in [0, 30] m (cell centres 0..15): from 4 m it reaches 30 m at t = 26 s, then comes back
    p = g.position_enu_m(30.0)
    assert p[0] == pytest.approx(26.0, abs=0.3)
    assert p[1] == 16.0 and p[2] == 6.0


def test_constant_velocity_target_bounces_off_a_fixed_obstacle() -> None:
    wall = CuboidSpec((8, 0, 0), (1, 16, 8))
    w = _world(TargetSpec("C", "moving", (2, 8, 3), motion="constant_velocity", velocity_m_s=(2.0, 0.0, 0.0)),
               obstacles=ObstacleSpec(fio=(wall,)))
    g = w.target("C")
    xs = np.array([g.position_enu_m(t)[0] for t in np.arange(0, 40, 0.25)])
    assert xs.max() < 8 * 2.0 - 1.0          # never into the wall's cell (x centre 16 m, spans 15..17)
    assert xs.max() > 12.0 and xs[-20:].min() < 10.0   # reached it and came back


def test_random_walk_target_keeps_to_its_altitude_band() -> None:
    # climbing at the start; the band of z cells 2..4 (4-8 m) is its floor and ceiling all the same
    free = TargetSpec("R", "moving", (8, 8, 3), motion="random_walk", speed_m_s=1.5, turn_sigma_rad_s=0.8)
    banded = TargetSpec("R", "moving", (8, 8, 3), motion="random_walk", speed_m_s=1.5,
                        turn_sigma_rad_s=0.8, altitude_band_cells=(2, 4))
    ts = np.arange(0, 300, 0.5)
    heights = {}
    for name, spec in (("free", free), ("banded", banded)):
        g = _world(spec).target("R")
        heights[name] = np.array([g.position_enu_m(t)[2] for t in ts])
    assert heights["banded"].min() >= 4.0 and heights["banded"].max() <= 8.0
    assert np.ptp(heights["banded"]) > 2.0               # it does move up and down inside the band
    assert np.ptp(heights["free"]) > np.ptp(heights["banded"])


def test_random_walk_target_keeps_its_speed_stays_free_and_turns() -> None:
    w = _world(TargetSpec("R", "moving", (8, 8, 3), motion="random_walk", speed_m_s=1.5,
                          turn_sigma_rad_s=0.8),
               obstacles=ObstacleSpec(fio=(CuboidSpec((3, 3, 0), (3, 3, 8)),)))
    g = w.target("R")
    ts = np.arange(0, 120, 0.1)
    pos = np.array([g.position_enu_m(t) for t in ts])
    step = np.linalg.norm(np.diff(pos, axis=0), axis=1) / 0.1
    assert step.max() <= 1.5 + 1e-9
    cells = w.enu_to_cell(pos)
    assert w.in_bounds(cells).all() and not w.static_all[cells[:, 0], cells[:, 1], cells[:, 2]].any()
    heading = np.diff(pos, axis=0)
    cosines = (heading[:-1] * heading[1:]).sum(1) / (np.linalg.norm(heading[:-1], axis=1)
                                                      * np.linalg.norm(heading[1:], axis=1) + 1e-12)
    assert cosines.min() < 0.9               # it does change direction
    # the same question gives the same answer whatever was asked before (pure function of t)
    np.testing.assert_allclose(g.position_enu_m(33.3), pos[333])


def test_waypoint_target_follows_its_track_and_loops() -> None:
    spec = TargetSpec("W", "moving", (2, 2, 2), motion="waypoints", speed_m_s=2.0,
                      waypoints_cells=((12, 2, 2), (12, 12, 2)), loop=True)
    g = _world(spec).target("W")
    np.testing.assert_allclose(g.position_enu_m(0.0), [4, 4, 4])
    np.testing.assert_allclose(g.position_enu_m(10.0), [24, 4, 4], atol=1e-9)   # 20 m in 10 s
    np.testing.assert_allclose(g.position_enu_m(20.0), [24, 24, 4], atol=1e-9)
    loop_s = (20 + 20 + np.hypot(20, 20)) / 2.0
    np.testing.assert_allclose(g.position_enu_m(loop_s + 5.0), g.position_enu_m(5.0), atol=1e-6)
    stop = _world(TargetSpec("W", "moving", (2, 2, 2), motion="waypoints", speed_m_s=2.0,
                             waypoints_cells=((12, 2, 2),), loop=False)).target("W")
    np.testing.assert_allclose(stop.position_enu_m(100.0), [24, 4, 4])


def test_time_varying_target_is_present_only_in_its_windows_and_jumps() -> None:
    spec = TargetSpec("V", "time_varying", (3, 3, 2), windows_s=((0.0, 10.0), (20.0, 30.0)),
                      jumps=(JumpSpec(20.0, (12, 12, 4)),))
    g = _world(spec).target("V")
    assert [g.present(t) for t in (0, 9.9, 10.0, 15, 20.0, 29.9, 30.0, 100)] == \
        [True, True, False, False, True, True, False, False]
    np.testing.assert_allclose(g.position_enu_m(5.0), [6, 6, 4])
    np.testing.assert_allclose(g.position_enu_m(19.9), [6, 6, 4])
    np.testing.assert_allclose(g.position_enu_m(20.0), [24, 24, 8])
    assert g.kind == "time_varying"


def test_world_reports_target_truth_over_time() -> None:
    w = _world(TargetSpec("C", "moving", (2, 8, 3), motion="constant_velocity", velocity_m_s=(1.0, 0.0, 0.0)),
               TargetSpec("V", "time_varying", (3, 3, 2), windows_s=((0.0, 1.0),)))
    w.step(2.0)
    states = {s.id: s for s in w.target_states()}
    np.testing.assert_allclose(states["C"].pos_enu_m, [6.0, 16.0, 6.0])
    assert states["C"].present and not states["V"].present
