"""The closed loop on the real firmware: take off, find and capture a target, return and land, with the
safety margin kept on the vehicle's own reported track.

A small world (32 x 32 x 16 cells of 3 m, one building, one static target 40 m from the start) keeps
each flight to a few tens of seconds at speed-up 10. The three-target scenario on both firmwares is
``benchmarks/real_loop.py``.
"""

from __future__ import annotations

import time

import pytest

from uavnav.link.vehicle import Vehicle
from uavnav.runner.loop import RunOptions
from uavnav.runner.session import run_session
from uavnav.world.scenario import parse_scenario

pytestmark = [pytest.mark.real_sitl, pytest.mark.integration]


def one_target_scenario():
    doc = {
        "name": "one_target", "seed": 3, "time_budget_s": 300.0,
        "grid": {"size_cells": [32, 32, 16], "cell_size_m": 3.0,
                 "origin": {"lat_deg": 47.397742, "lon_deg": 8.545594, "alt_m": 488.0}},
        "uav": {"start_cell": [4, 4, 4], "speed_m_s": 8.0, "sensor_radius_m": 40.0,
                "sensor_noise_sigma_m": 1.0, "p_detect": 0.9, "capture_radius_m": 4.0,
                "safety_margin_m": 1.5, "takeoff_alt_m": 12.0},
        "planner": {"algorithm": "hgso", "k1": 1.0, "k2": 5.0, "k3": 100.0,
                    "params": {"population": 30, "iterations": 60}},
        "obstacles": {"fio": [{"min_cell": [10, 10, 0], "size_cells": [4, 4, 8]}]},
        "targets": [{"id": "s", "kind": "static", "cell": [17, 16, 2]}],
    }
    return parse_scenario(doc, source="<test>")


def _landed(url: str, timeout_s: float) -> bool:
    with Vehicle.connect(url, telemetry=None) as v:
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            if v.telemetry.custom_mode is not None and not v.armed:
                return True
            time.sleep(0.2)
        return False


# the parameter's name is what tests/conftest.py reads to skip a test whose firmware is not named
@pytest.mark.parametrize("real_firmware", ["px4", "ardupilot"])
def test_the_loop_captures_a_target_keeps_the_margin_and_lands(real_firmware: str,
                                                               request: pytest.FixtureRequest) -> None:
    kind = real_firmware
    ap = request.getfixturevalue(f"real_{kind}")
    sc = one_target_scenario()
    out = ap.call(run_session, sc, connect=ap.url, options=RunOptions(), picture=False)
    rep = out.report
    assert out.exit_code == 0, (rep["message"], rep.get("events"))
    assert rep["vehicle"]["flavour"] == kind
    assert rep["vehicle"]["clock"] == "vehicle" and rep["status"] == "completed"   # not lockstep; kept margin
    (target,) = rep["targets"]
    assert target["captured"] and target["capture_distance_m"] <= sc.uav.capture_radius_m
    tot = rep["totals"]
    # judged on every position the vehicle reported (GLOBAL_POSITION_INT), not on the plan
    assert tot["reports"] > 50
    assert tot["min_known_obstacle_distance_m"] >= sc.uav.safety_margin_m, tot["min_known_obstacle_at"]
    assert tot["min_obstacle_distance_m"] >= sc.uav.safety_margin_m, tot["min_obstacle_at"]
    # the run ends with RTL: the vehicle flies home, lands and disarms
    assert ap.call(_landed, ap.url, 90.0), ("the vehicle did not land and disarm after RTL", rep["message"])
