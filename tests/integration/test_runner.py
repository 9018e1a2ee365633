"""The whole search-and-capture loop against the bundled SITL mock (a subprocess on 127.0.0.1, stopped by
PID): all targets captured and the report consistent with the mock's own record of the true flight;
and the bad cases — a target that never appears, an unreachable target, a vehicle that dies mid-run —
each ending with a clear report and exit code, never a hang.

The scenarios here are small (32 x 32 x 16 cells of 3 m) so that each run takes seconds at speed-up 20.
"""

from __future__ import annotations

import json
import math
import os
import signal
from pathlib import Path

import numpy as np
import pytest

from uavnav.cli import main
from uavnav.runner.loop import RunOptions
from uavnav.runner.session import run_session
from uavnav.world.scenario import parse_scenario

pytestmark = pytest.mark.integration

SPEEDUP = 20.0


def small_scenario(targets: list[dict], *, fio: list[dict] | None = None, budget_s: float = 400.0,
                   seed: int = 3, dynamic: bool = False):
    doc = {
        "name": "small_capture", "seed": seed, "time_budget_s": budget_s,
        "grid": {"size_cells": [32, 32, 16], "cell_size_m": 3.0,
                 "origin": {"lat_deg": 47.397742, "lon_deg": 8.545594, "alt_m": 488.0}},
        "uav": {"start_cell": [3, 3, 4], "speed_m_s": 8.0, "sensor_radius_m": 40.0,
                "sensor_noise_sigma_m": 1.0, "p_detect": 0.9, "capture_radius_m": 4.0,
                "safety_margin_m": 1.5, "takeoff_alt_m": 12.0},
        "planner": {"algorithm": "hgso", "k1": 1.0, "k2": 5.0, "k3": 100.0,
                    "params": {"population": 30, "iterations": 60}},
        "obstacles": {"fio": fio or []},
        "targets": targets,
    }
    if dynamic:
        doc["obstacles"]["dynamic"] = {"count": 2, "speed_m_s": 2.0}
    return parse_scenario(doc, source="<test>")


def _record(path: Path) -> list[dict]:
    return [json.loads(line) for line in path.read_text().splitlines() if line.strip()]


def test_all_targets_captured_and_report_agrees_with_the_mock_record(tmp_path: Path) -> None:
    sc = small_scenario([
        {"id": "s", "kind": "static", "cell": [26, 24, 2]},
        {"id": "m", "kind": "moving", "cell": [24, 8, 3], "motion": "constant_velocity",
         "velocity_m_s": [0.0, 0.8, 0.0]},
    ], fio=[{"min_cell": [12, 12, 0], "size_cells": [6, 6, 10]}], dynamic=True)
    rec = tmp_path / "record.jsonl"
    out = run_session(sc, speedup=SPEEDUP, out_dir=tmp_path, record=rec)
    rep = out.report
    assert out.exit_code == 0, rep["message"]
    assert rep["status"] == "completed"
    # report fields
    assert {g["id"] for g in rep["targets"]} == {"s", "m"}
    for g in rep["targets"]:
        assert g["captured"] and g["capture_time_s"] > 0
        assert math.dist(g["true_position_enu_m"], g["estimated_position_enu_m"]) < 5.0
        assert g["capture_distance_m"] <= 4.0
    tot = rep["totals"]
    for key in ("path_length_m", "turns", "replans", "uploads", "ospa_mean_m",
                "min_obstacle_distance_m", "min_known_obstacle_distance_m"):
        assert tot[key] is not None, key
    assert "tracker_rmse_m" in tot and "tracker_rmse_by_kind_m" in tot   # null when no track converged
    # the flown track (the vehicle's reports) kept the safety margin from every obstacle it knew of
    assert tot["min_known_obstacle_distance_m"] >= sc.uav.safety_margin_m, tot["min_known_obstacle_at"]
    assert tot["uploads"] >= 1 and (tmp_path / "last_mission.plan").exists()
    assert (tmp_path / "trajectory.png").stat().st_size > 10_000
    assert json.loads((tmp_path / "report.json").read_text())["status"] == "completed"
    # consistent with the mock's own record of the true flight (its ENU is from its home)
    states = [r for r in _record(rec) if "enu_m" in r]
    true_track = np.array([r["enu_m"] for r in states])
    true_len = float(np.linalg.norm(np.diff(true_track, axis=0), axis=1).sum())
    assert tot["path_length_m"] == pytest.approx(true_len, rel=0.1)
    home = sc.grid.cell_to_enu(sc.uav.start_cell) * np.array([1, 1, 0])
    t_rec = np.array([r["t_s"] for r in states])
    t0 = t_rec[0]
    for g in rep["targets"]:
        # the vehicle's true position near the capture time is within reach of the true target
        near = np.abs(t_rec - t_rec[0] - g["capture_time_s"]) < 30.0
        d = np.linalg.norm(true_track[near] + home - np.array(g["true_position_enu_m"]), axis=1)
        assert d.min() <= 4.0 + 1.0, (g["id"], d.min())
    assert rep["sim_time_s"] <= t_rec[-1] - t0 + 5.0


def test_a_target_that_never_appears_ends_at_the_time_budget_with_exit_1(tmp_path: Path) -> None:
    sc = small_scenario([{"id": "ghost", "kind": "time_varying", "cell": [20, 20, 2],
                          "windows_s": [[3_000.0, 6_000.0]]}], budget_s=60.0)
    out = run_session(sc, speedup=SPEEDUP, out_dir=tmp_path, picture=False)
    rep = out.report
    assert out.exit_code == 1
    assert rep["status"] == "time_budget_spent"
    assert "ghost" in rep["message"] and "60" in rep["message"]
    assert rep["targets"][0]["captured"] is False
    assert rep["sim_time_s"] >= 60.0
    assert json.loads((tmp_path / "report.json").read_text())["exit_code"] == 1


def test_an_unreachable_target_is_given_up_with_a_reason(tmp_path: Path) -> None:
    # a closed box (a 1-cell slot in one wall at floor level) around the target: connected for the world,
    # closed for a UAV that keeps its safety margin
    box = [{"min_cell": [18, 18, 0], "size_cells": [9, 1, 8]},
           {"min_cell": [18, 26, 0], "size_cells": [9, 1, 8]},
           {"min_cell": [18, 19, 0], "size_cells": [1, 7, 8]},
           {"min_cell": [26, 19, 1], "size_cells": [1, 7, 7]},
           {"min_cell": [26, 19, 0], "size_cells": [1, 3, 1]},
           {"min_cell": [26, 23, 0], "size_cells": [1, 3, 1]},
           {"min_cell": [19, 19, 7], "size_cells": [7, 7, 1]}]
    sc = small_scenario([{"id": "boxed", "kind": "static", "cell": [22, 22, 2]}], fio=box, budget_s=90.0)
    out = run_session(sc, speedup=SPEEDUP, out_dir=tmp_path, picture=False,
                      options=RunOptions(max_plan_failures=2))
    rep = out.report
    assert out.exit_code == 1
    assert rep["status"] == "time_budget_spent"
    assert rep["targets"][0]["captured"] is False
    assert any("unreachable" in why for why in rep["given_up"].values()), rep["given_up"]


def test_a_vehicle_that_dies_mid_run_ends_the_run_with_link_lost(tmp_path: Path) -> None:
    sc = small_scenario([{"id": "far", "kind": "static", "cell": [28, 28, 2]}], budget_s=600.0)
    killed: list[int] = []
    mocks: list = []

    def on_progress(p) -> None:      # kill the vehicle by PID once it is flying the search
        if p.time_s > 8.0 and not killed:
            killed.append(mocks[0].pid)
            os.kill(mocks[0].pid, signal.SIGKILL)

    out = run_session(sc, speedup=SPEEDUP, out_dir=tmp_path, picture=False, on_mock=mocks.append,
                      progress=on_progress)
    rep = out.report
    assert killed
    assert out.exit_code == 1
    assert rep["status"] == "link_lost"
    assert "link" in rep["message"].lower() or "heartbeat" in rep["message"].lower()
    assert json.loads((tmp_path / "report.json").read_text())["status"] == "link_lost"


def test_cli_run_refuses_bad_input_with_exit_2(tmp_path: Path, capsys) -> None:
    assert main(["run", str(tmp_path / "nope.toml"), "--out-dir", str(tmp_path)]) == 2
    assert "no such file" in capsys.readouterr().err
    assert main(["run", "search_and_capture", "--speedup", "0", "--out-dir", str(tmp_path)]) == 2
    assert "--speedup" in capsys.readouterr().err


ONE_TARGET_TOML = """
name = "one_target"
seed = 3
time_budget_s = 120.0

[grid]
size_cells = [32, 32, 16]
cell_size_m = 3.0
origin = { lat_deg = 47.397742, lon_deg = 8.545594, alt_m = 488.0 }

[uav]
start_cell = [3, 3, 4]
speed_m_s = 8.0
sensor_radius_m = 40.0
sensor_noise_sigma_m = 1.0
p_detect = 0.9
capture_radius_m = 4.0
safety_margin_m = 1.5
takeoff_alt_m = 12.0

[planner]
algorithm = "hgso"
params = { population = 30, iterations = 60 }

[obstacles]
fio = [{ min_cell = [12, 12, 0], size_cells = [6, 6, 10] }]

[[targets]]
id = "s"
kind = "static"
cell = [26, 24, 2]
"""


def test_a_run_replays_from_its_report_to_the_same_run(tmp_path: Path, capsys, monkeypatch) -> None:
    # lockstep: the scenario, the seed and the options determine the run, so the report replays it
    from uavnav.runner.replay import same_run

    monkeypatch.chdir(tmp_path)
    (tmp_path / "one.toml").write_text(ONE_TARGET_TOML)
    assert main(["run", "one.toml", "--out-dir", "a", "--no-live", "--no-picture"]) == 0
    first = json.loads((tmp_path / "a" / "report.json").read_text())
    assert first["schema_version"] == 2 and first["source"] == "one.toml"
    assert first["options"]["seed"] == 3 and first["vehicle"]["clock"] == "lockstep"
    assert first["events"][0]["kind"] == "takeoff" and first["speedup"] > 0
    capsys.readouterr()
    assert main(["run", "--replay", "a/report.json", "--out-dir", "b", "--no-live", "--no-picture"]) == 0
    assert "the same run" in capsys.readouterr().out
    again = json.loads((tmp_path / "b" / "report.json").read_text())
    assert same_run(first, again) == []
    assert again["targets"] == first["targets"] and again["totals"] == first["totals"]
    # a changed scenario is refused, in one line
    (tmp_path / "one.toml").write_text(ONE_TARGET_TOML.replace("budget_s = 120.0", "budget_s = 99.0"))
    assert main(["run", "--replay", "a/report.json", "--out-dir", "c"]) == 2
    err = capsys.readouterr().err
    assert "has changed since the run" in err and len(err.strip().splitlines()) == 1
