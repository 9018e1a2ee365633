"""The loop's decisions on an in-process kinematic vehicle (deterministic clock): it captures every target,
judges captures from the vehicle's reports, and stops at the time budget."""

from __future__ import annotations

import numpy as np

from uavnav.geo import GeoOrigin
from uavnav.runner.loop import RunOptions, SearchAndCapture
from uavnav.runner.report import build_report

from ...integration.test_runner import small_scenario
from ..runner.fakes import FakeVehicle


def _vehicle(sc, **kw) -> FakeVehicle:
    start = sc.grid.cell_to_enu(sc.uav.start_cell)
    lat, lon, _ = sc.grid.origin.to_geodetic(np.array([start[0], start[1], 0.0]))
    return FakeVehicle(GeoOrigin(float(lat), float(lon), sc.grid.origin.alt_m), dt_s=0.25, **kw)


def test_captures_a_static_and_a_moving_target_and_reports_them() -> None:
    sc = small_scenario([
        {"id": "s", "kind": "static", "cell": [26, 24, 2]},
        {"id": "m", "kind": "moving", "cell": [24, 8, 3], "motion": "constant_velocity",
         "velocity_m_s": [0.0, 0.8, 0.0]},
    ], fio=[{"min_cell": [12, 12, 0], "size_cells": [6, 6, 10]}])
    v = _vehicle(sc)
    res = SearchAndCapture(sc, v, RunOptions()).run()
    assert res.status == "completed", res.message
    assert set(res.referee.captures) == {"s", "m"}
    for cap in res.referee.captures.values():
        assert cap.distance_m <= sc.uav.capture_radius_m
        # judged on a position the vehicle reported, at that report's time
        assert any(abs(t - cap.time_s) < 1e-9 and np.allclose(p, cap.uav_pos_enu_m)
                   for t, p in res.referee.flown)
    assert v.mode == "RTL"
    rep = build_report(res, scenario_name=sc.name, source=sc.source, seed=sc.seed, algorithm="hgso",
                       vehicle={"url": "fake"})
    assert rep["exit_code"] == 0 and rep["totals"]["captured"] == 2
    assert rep["totals"]["min_obstacle_distance_m"] >= sc.uav.safety_margin_m


def test_stops_at_the_time_budget_when_a_target_never_shows() -> None:
    sc = small_scenario([{"id": "ghost", "kind": "time_varying", "cell": [20, 20, 2],
                          "windows_s": [[5000.0, 6000.0]]}], budget_s=90.0)
    res = SearchAndCapture(sc, _vehicle(sc), RunOptions()).run()
    assert res.status == "time_budget_spent"
    assert 90.0 <= res.sim_time_s < 92.0
    assert "ghost" in res.message and not res.referee.captures


def test_a_dead_link_ends_the_run_as_link_lost() -> None:
    sc = small_scenario([{"id": "s", "kind": "static", "cell": [28, 28, 2]}])
    res = SearchAndCapture(sc, _vehicle(sc, die_at_s=20.0), RunOptions()).run()
    assert res.status == "link_lost"
    assert "link" in res.message
