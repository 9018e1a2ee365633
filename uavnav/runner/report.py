"""The run report (report.json), the 3D picture and the last mission, written into ``--out-dir``.

report.json, schema 2 (all positions ENU metres from the scenario origin, times world seconds from the
start of the run, i.e. the vehicle's clock):

    schema_version    2
    status            completed | time_budget_spent | unsafe | interrupted | link_lost | error
    exit_code         0 completed, 130 interrupted, 1 otherwise (2 is bad input, refused before a run)
    message           what happened, and what the vehicle was commanded to do at the end
    scenario, source  its name; its file (a shipped scenario by name, else relative to the working dir)
    uavnav_version, scenario_sha256, options    what a replay needs (uavnav.runner.replay)
    seed, algorithm, vehicle {url, flavour, bundled_mock, clock: lockstep | free-running | vehicle,
                      nominal_speedup}
    sim_time_s, wall_time_s, speedup (world seconds per wall second, measured)
    wall              plan_s, upload_s: machine time (the only figures two lockstep runs differ in)
    targets[]         id, kind, captured, capture_time_s, true_position_enu_m and
                      estimated_position_enu_m at capture (null if not captured), capture_distance_m,
                      track_id, tracker_rmse_m (converged track vs truth)
    totals            captured, targets, path_length_m (flown, from the vehicle's reports), turns (of the
                      flown track: direction changes > 30° at cell-size spacing), planned_path_length_m,
                      planned_turns, plans, plan_failures, plan_world_s, replans, replan_reasons, uploads,
                      upload_items, upload_world_s, repositions, tracker_rmse_m, tracker_rmse_by_kind_m,
                      ospa_mean_m, ospa_c_m, ospa_p, sensor_sigma_m, min_obstacle_distance_m (to static
                      obstacles present at the time: FIO, fill, appeared FRO; below safety_margin_m the
                      status is unsafe) and min_obstacle_at, min_known_obstacle_distance_m (to those the
                      runner had known for known_react_s or more) and min_known_obstacle_at,
                      min_dynamic_obstacle_distance_m, safety_margin_m,
                      reports (position reports received), max_report_gap_s and max_report_gap_m (the
                      longest silence between two airborne reports, in world time and in straight-line
                      distance flown, and the time of the report that ended it: max_report_gap_at; the
                      margin is judged on reports, so it is blind inside that gap)
    given_up          track id -> why the runner stopped chasing it
    events[]          {time_s, kind, text}: the run's log
    files             report, picture, mission (names inside the out dir; null if not written)
"""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any

import numpy as np

from uavnav.runner.geometry import count_turns, flown_length_m
from uavnav.runner.loop import RunResult
from uavnav.tracking import rmse

REPORT_NAME, PICTURE_NAME, MISSION_NAME = "report.json", "trajectory.png", "last_mission.plan"


def exit_code_for(status: str) -> int:
    """0 completed, 130 interrupted (as a shell reports Ctrl-C), 1 every other outcome."""
    return 0 if status == "completed" else 130 if status == "interrupted" else 1


def _largest_report_gap(flown: list[tuple[float, np.ndarray]]) -> dict[str, Any]:
    """The longest world-time silence between two airborne reports (the referee sees nothing inside it:
    on a starved machine the mock at speed-up 10 went 19 s of flight without a report)."""
    air = [(t, p) for t, p in flown if p[2] > 1.0]
    if len(air) < 2:
        return {"max_report_gap_s": None, "max_report_gap_m": None, "max_report_gap_at": None}
    t = np.array([a[0] for a in air])
    k = int(np.argmax(np.diff(t)))
    return {"max_report_gap_s": _num(t[k + 1] - t[k]),
            "max_report_gap_m": _num(float(np.linalg.norm(air[k + 1][1] - air[k][1]))),
            "max_report_gap_at": {"time_s": _num(t[k + 1]), "uav_enu_m": _vec(air[k + 1][1])}}


def _num(x: float | None) -> float | None:
    if x is None or not math.isfinite(x):
        return None
    return round(float(x), 4)


def _vec(v: np.ndarray | None) -> list[float] | None:
    return None if v is None else [round(float(a), 3) for a in v]


def build_report(result: RunResult, *, scenario_name: str, source: str, seed: int, algorithm: str,
                 vehicle: dict[str, Any], replay: dict[str, Any] | None = None) -> dict[str, Any]:
    """The report as a JSON-ready dict (schema in the module docstring); ``replay`` is
    uavnav.runner.replay.replay_fields (version, scenario hash, options)."""
    from uavnav.runner.replay import SCHEMA_VERSION, portable_source

    ref = result.referee
    world = result.world
    rm = ref.rmse_by_target()
    targets = []
    by_kind: dict[str, list[np.ndarray]] = {}
    for g in world.targets:
        cap = ref.captures.get(g.id)
        est = result.estimates_at_capture.get(g.id)
        targets.append({
            "id": g.id, "kind": g.kind, "captured": cap is not None,
            "capture_time_s": _num(cap.time_s) if cap else None,
            "true_position_enu_m": _vec(cap.true_pos_enu_m) if cap else None,
            "estimated_position_enu_m": _vec(est),
            "capture_distance_m": _num(cap.distance_m) if cap else None,
            "track_id": result.track_at_capture.get(g.id),
            "tracker_rmse_m": _num(rm.get(g.id)),
        })
        by_kind.setdefault(g.kind, []).extend(ref.errors_by_target.get(g.id, []))
    flown = ref.flown_track()
    airborne = flown[flown[:, 2] > 1.0] if len(flown) else flown
    st = result.stats
    totals = {
        "captured": len(ref.captures), "targets": len(world.targets),
        "path_length_m": _num(flown_length_m(flown)),
        "turns": count_turns(airborne, world.cell_size_m),
        "planned_path_length_m": _num(st["planned_length_m"]), "planned_turns": st["planned_turns"],
        "plans": st["plans"], "plan_failures": st["plan_failures"], "plan_world_s": _num(st["plan_world_s"]),
        "replans": st["replans"], "replan_reasons": st["replan_reasons"],
        "uploads": st["uploads"], "upload_items": st["upload_items"],
        "upload_world_s": _num(st["upload_world_s"]),
        "repositions": st["repositions"], "watchdog_brakes": st.get("watchdog_brakes", 0),
        "monitor": {k: st.get(f"monitor_{k}", 0) for k in ("refusals", "waits", "rejects", "replans")},
        "tracker_rmse_m": _num(ref.rmse_all()),
        "tracker_rmse_by_kind_m": {k: _num(rmse(np.array(v)) if v else None) for k, v in by_kind.items()},
        "ospa_mean_m": _num(ref.score.mean_ospa_m), "ospa_c_m": ref.ospa_c_m, "ospa_p": ref.ospa_p,
        "sensor_sigma_m": world.scenario.uav.sensor_noise_sigma_m,
        "min_obstacle_distance_m": _num(ref.min_obstacle_m),
        "min_obstacle_at": None if ref.min_obstacle_at is None else
        {"time_s": _num(ref.min_obstacle_at[0]), "uav_enu_m": _vec(ref.min_obstacle_at[1])},
        "min_known_obstacle_distance_m": _num(ref.min_known_obstacle_m),
        "known_react_s": ref.react_s,
        "min_known_obstacle_at": None if ref.min_known_obstacle_at is None else
        {"time_s": _num(ref.min_known_obstacle_at[0]), "uav_enu_m": _vec(ref.min_known_obstacle_at[1])},
        "min_dynamic_obstacle_distance_m": _num(ref.min_dynamic_m),
        "safety_margin_m": world.scenario.uav.safety_margin_m,
        "reports": len(flown),
        **_largest_report_gap(ref.flown),
    }
    wall = result.wall_time_s
    return {
        "schema_version": SCHEMA_VERSION,
        "status": str(result.status), "exit_code": exit_code_for(result.status), "message": result.message,
        "scenario": scenario_name, "source": portable_source(source), **(replay or {}),
        "seed": seed, "algorithm": algorithm, "vehicle": vehicle,
        "sim_time_s": _num(result.sim_time_s), "wall_time_s": _num(wall),
        "speedup": _num(result.sim_time_s / wall) if wall > 0 else None,   # world s per wall s, measured
        "wall": {"plan_s": _num(st["plan_wall_s"]), "upload_s": _num(st["upload_wall_s"])},
        "targets": targets, "totals": totals, "given_up": result.given_up,
        "events": [{"time_s": t, "kind": k, "text": m} for t, k, m in result.events],
    }


def write_outputs(result: RunResult, report: dict[str, Any], out_dir: Path, *, picture: bool = True) -> dict:
    """Write report.json, the picture and the last mission; returns the report with ``files`` filled."""
    from uavnav.mission import save_mission

    out_dir.mkdir(parents=True, exist_ok=True)
    files: dict[str, str | None] = {"report": REPORT_NAME, "picture": None, "mission": None}
    if result.last_mission is not None:
        save_mission(result.last_mission, out_dir / MISSION_NAME)
        files["mission"] = MISSION_NAME
    # the report first: drawing takes seconds, and a second Ctrl-C then must not leave none
    (out_dir / REPORT_NAME).write_text(json.dumps({**report, "files": files}, indent=2) + "\n")
    if picture:
        save_picture(result, out_dir / PICTURE_NAME)
        files["picture"] = PICTURE_NAME
        (out_dir / REPORT_NAME).write_text(json.dumps({**report, "files": files}, indent=2) + "\n")
    return {**report, "files": files}


def save_picture(result: RunResult, path: Path) -> Path:
    """3D PNG: the world, the flown trajectory, true target tracks and estimated tracks (uavnav.viz)."""
    from uavnav.viz import save_world_png

    flown = result.referee.flown_track()
    paths = {"flown (vehicle reports)": flown} if len(flown) > 1 else {}
    tracks: dict[str, np.ndarray] = {}
    for tid, arr in result.true_tracks.items():
        if len(arr) > 1:
            tracks[f"{tid} true"] = arr[:, 1:]
    for tid, arr in result.est_tracks.items():
        if len(arr) > 1:
            tracks[f"track {tid} estimate"] = arr[:, 1:]
    title = f"{result.world.scenario.name}: {len(result.referee.captures)}/{len(result.world.targets)} " \
            f"captured, t = {result.sim_time_s:.0f} s"
    caps = list(result.referee.captures.values())
    points = {"capture": np.array([c.uav_pos_enu_m for c in caps])} if caps else None
    return save_world_png(result.world, path, paths=paths, tracks=tracks, title=title, points=points,
                          t_s=result.sim_time_s)
