"""The referee's safety minima are exact: the lower bounds that skip most distance computations never
change the result (checked against computing every distance on a random flight with cubes appearing
and cells becoming known)."""

from __future__ import annotations

import numpy as np

from uavnav.runner.geometry import distance_to_occupied_m
from uavnav.runner.referee import Referee
from uavnav.world.scenario import parse_scenario
from uavnav.world.sensing import KnownMap


def _world(seed: int):
    doc = {
        "name": "ref", "seed": seed, "time_budget_s": 100.0,
        "grid": {"size_cells": [24, 24, 10], "cell_size_m": 3.0,
                 "origin": {"lat_deg": 47.397742, "lon_deg": 8.545594, "alt_m": 488.0}},
        "uav": {"start_cell": [2, 2, 3], "speed_m_s": 8.0, "sensor_radius_m": 30.0,
                "sensor_noise_sigma_m": 1.0, "p_detect": 0.9, "capture_radius_m": 4.0,
                "safety_margin_m": 1.5, "takeoff_alt_m": 9.0},
        "obstacles": {"fio": [{"min_cell": [8, 8, 0], "size_cells": [4, 4, 6]}],
                      "fro": {"fraction": 0.03, "initial_share": 0.5, "appear_window_s": [5.0, 60.0],
                              "size_cells": [1, 2]},
                      "dynamic": {"count": 3, "speed_m_s": 2.0}},
        "targets": [{"id": "s", "kind": "static", "cell": [20, 20, 2]}],
    }
    return parse_scenario(doc, source="<test>").build_world(seed)


def test_minima_equal_the_distances_at_every_report() -> None:
    for seed in (1, 2):
        world = _world(seed)
        known = KnownMap.from_world(world)
        ref = Referee(world, 4.0, 30.0, prior=known.prior.copy())
        rng = np.random.default_rng(seed)
        centre = np.array([28.5, 28.5, 9.0])   # round the FIO block, in and out of its neighbourhood
        want = {"static": np.inf, "known": np.inf, "dynamic": np.inf}
        for i in range(700):
            t = 0.1 * i
            r, a = 12.0 + 6.0 * np.sin(0.05 * t), 0.4 * t
            pos = centre + np.array([r * np.cos(a), r * np.sin(a), 4.0 * np.sin(0.11 * t)])
            pos = pos + rng.normal(0, 0.3, 3)
            if i % 10 == 0:                  # the world moves on and the runner learns cells
                world.step(t - world.time_s, pos)
                cells = np.argwhere(world.static_occupancy & ~known.prior)
                near = np.argsort(np.linalg.norm(cells * world.cell_size_m - pos, axis=1))[:6]
                pick = cells[rng.choice(near, 3, replace=False)]   # the cells it would see first
                ref.note_known_change(t, pick, np.zeros((0, 3), int))
            ref.observe_uav(t, pos)
            occ = world.static_occupancy
            reach = 4.0 * world.cell_size_m
            want["static"] = min(want["static"], distance_to_occupied_m(occ, world.grid, pos, reach))
            kn = (ref.known_since_s <= t - ref.react_s) & occ
            want["known"] = min(want["known"], distance_to_occupied_m(kn, world.grid, pos, reach))
            dyn = world.dynamic_positions_enu_m(t)
            want["dynamic"] = min(want["dynamic"], float(np.linalg.norm(dyn - pos, axis=1).min()))
        assert ref.min_obstacle_m == want["static"]
        assert ref.min_known_obstacle_m == want["known"]
        assert ref.min_dynamic_m == want["dynamic"]
        assert want["static"] < reach and want["known"] < reach   # the bounds were exercised near obstacles


def test_a_captured_target_is_no_longer_scored_by_ospa() -> None:
    """Out of play once caught: no track for it is not a miss (OSPA 0 with no tracks), before it is."""
    world = _world(1)
    ref = Referee(world, 4.0, 30.0, prior=KnownMap.from_world(world).prior.copy())
    target = world.targets[0].position_enu_m(0.0)
    assert ref.observe_tracks(0.0, target, ()) == ref.ospa_c_m           # in range, untracked: c
    ref.observe_uav(0.1, target)                                         # within the capture radius
    assert "s" in ref.captures
    assert ref.observe_tracks(0.2, target, ()) == 0.0
