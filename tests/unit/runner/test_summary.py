"""The console summary of a run: units in every header, two decimals, and plain aligned lines that do
not wrap when the output is piped."""

from __future__ import annotations

from pathlib import Path

from uavnav.cli.run_cmds import _summary, summary_lines

REPORT = {
    "scenario": "map5", "status": "unsafe", "seed": 1, "algorithm": "hgso", "vehicle": {"clock": "lockstep"},
    "message": "time budget of 600 s spent with 1 target(s) not captured: T2; commanded the vehicle to "
               "return to launch; margin broken: closest approach 0.84 m to an obstacle at t = 131.6 s, "
               "(20, 44, 20) m (margin 1 m; 0.84 m to those known >= 5 s)",
    "targets": [
        {"id": "T1", "kind": "static", "captured": True, "capture_time_s": 297.9,
         "true_position_enu_m": [116.0, 116.0, 40.0], "estimated_position_enu_m": [116.2, 116.0, 40.2],
         "capture_distance_m": 2.9116},
        {"id": "T2", "kind": "moving", "captured": False, "capture_time_s": None, "true_position_enu_m": None,
         "estimated_position_enu_m": None, "capture_distance_m": None},
    ],
    "totals": {"path_length_m": 2009.89, "plans": 32, "replans": 27, "uploads": 28,
               "min_obstacle_distance_m": 0.8414, "min_known_obstacle_distance_m": 0.8414,
               "known_react_s": 5.0,
               "min_dynamic_obstacle_distance_m": 3.9617, "safety_margin_m": 1.0, "tracker_rmse_m": 0.2714,
               "ospa_mean_m": 1.0213, "sensor_sigma_m": 0.5},
    "sim_time_s": 600.0, "wall_time_s": 433.46, "speedup": 1.3842,
    "files": {"report": "report.json", "picture": None, "mission": "last_mission.plan"},
}


def test_the_summary_has_units_and_the_capture_distance_apart_from_the_tracker_error() -> None:
    rows, lines = summary_lines(REPORT, Path("out"))
    assert rows[0] == ["target", "kind", "captured", "time [s]", "capture distance [m]", "tracker error [m]"]
    assert rows[1] == ["T1", "static", "yes", "297.9", "2.91", "0.28"]
    assert rows[2][2:] == ["no", "-", "-", "-"]
    assert "closest approach 0.84 m to a static obstacle" in lines[3] and "safety margin 1 m" in lines[3]
    assert "world time 600.0 s in 433.5 s of wall time (1.4x)" in lines
    assert lines[-1] == "outputs in out/: report.json, last_mission.plan"


def test_piped_the_summary_is_one_unwrapped_line_per_item(capsys) -> None:
    _summary(REPORT, Path("out"))
    out = capsys.readouterr().out.splitlines()
    assert out[0].startswith("map5: unsafe (seed 1, hgso, lockstep clock)")
    assert REPORT["message"] in out                      # the long message on one line
    header = next(line for line in out if line.startswith("target"))
    t1 = next(line for line in out if line.startswith("T1"))
    assert header.index("time [s]") == t1.index("297.9")   # aligned columns


def test_a_run_without_a_scored_track_says_n_a_not_a_dash_with_a_unit() -> None:
    rep = {**REPORT, "totals": {**REPORT["totals"], "tracker_rmse_m": None, "ospa_mean_m": None,
                                "watchdog_brakes": 2}}
    _, lines = summary_lines(rep, Path("out"))
    assert "tracker RMSE n/a, OSPA n/a (sensor sigma 0.5 m)" in lines
    assert lines[2].endswith("28 uploads, 2 watchdog brakes")
