"""The loop's decisions on an in-process kinematic vehicle (deterministic clock): it captures every target,
judges captures from the vehicle's reports, and stops at the time budget."""

from __future__ import annotations

import dataclasses
import itertools

import numpy as np
import pytest

from uavnav.errors import CommandRejected, MissionError
from uavnav.geo import GeoOrigin
from uavnav.mission import mission_from_path
from uavnav.runner.loop import RunOptions, SearchAndCapture
from uavnav.runner.pathing import PlannedPath
from uavnav.runner.report import build_report
from uavnav.runner.vehicle import Telemetry

from ...integration.test_runner import small_scenario
from ..runner.fakes import FakeVehicle


def _vehicle(sc, cls: type[FakeVehicle] = FakeVehicle, **kw) -> FakeVehicle:
    """A ``cls`` fake with its home on the scenario's start cell."""
    start = sc.grid.cell_to_enu(sc.uav.start_cell)
    lat, lon, _ = sc.grid.origin.to_geodetic(np.array([start[0], start[1], 0.0]))
    return cls(GeoOrigin(float(lat), float(lon), sc.grid.origin.alt_m), dt_s=0.25, **kw)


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
    # the fence went up after take-off: the grid fenced in (the 28.5 m block is not fenced off: the
    # drifting target may take the search over it) and enabled (off again for a way home of its own)
    assert len(v.fence) == 4 and "FENCE_ENABLE" in v.params and v.params["FENCE_ALT_MAX"] > 28.5
    assert any(e[1] == "fence" and "0 obstacle(s) fenced off" in e[2] and "enforced" in e[2]
               for e in res.events)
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


class _Refuses(FakeVehicle):
    def arm_and_takeoff(self, alt_m: float) -> None:
        raise CommandRejected(400, 4, "vehicle refused arming: MAV_RESULT_FAILED: Preflight Fail: "
                                      "vertical velocity unstable")


def test_a_refused_arm_is_reported_as_a_refusal_with_the_vehicles_reason_not_a_lost_link() -> None:
    sc = small_scenario([{"id": "s", "kind": "static", "cell": [28, 28, 2]}])
    res = SearchAndCapture(sc, _vehicle(sc, _Refuses), RunOptions()).run()
    assert res.status == "error"
    assert "refused" in res.message and "vertical velocity unstable" in res.message
    assert "link" not in res.message.split(";")[0]


def _report_of(run: SearchAndCapture, pos, vel, t_s: float = 5.0) -> Telemetry:
    lat, lon, h = run.state.origin.to_geodetic(np.asarray(pos, dtype=float))
    return Telemetry(t_s, float(lat), float(lon), float(h), float(pos[2]), True, "GUIDED",
                     tuple(float(x) for x in vel))


def _mirror(run: SearchAndCapture) -> None:
    """The fake's newest report is the runner's state (nothing has come in since the step)."""
    run.vehicle.latest = lambda: _report_of(run, run.state.pos, run.state.vel)


def _runner_at(pos, vel, fio=None) -> SearchAndCapture:
    sc = small_scenario([{"id": "s", "kind": "static", "cell": [26, 24, 2]}], fio=fio)
    run = SearchAndCapture(sc, _vehicle(sc), RunOptions())
    run.flight.anchor(run.vehicle.latest())
    run.state.pos, run.state.vel = np.array(pos, dtype=float), np.array(vel, dtype=float)
    _mirror(run)
    return run


def _path(points) -> PlannedPath:
    pts = np.array(points, dtype=float)
    return PlannedPath(pts, True, "test", 0.0, 0, 0.0, pts[-1])


class _Recorder(FakeVehicle):
    def __init__(self, *a, **kw) -> None:
        super().__init__(*a, **kw)
        self.sent: list[tuple[float, float, float]] = []

    def goto(self, lat_deg: float, lon_deg: float, rel_alt_m: float) -> None:
        self.sent.append((lat_deg, lon_deg, rel_alt_m))
        super().goto(lat_deg, lon_deg, rel_alt_m)


def _recorded_runner_at(pos, vel, fio=None) -> tuple[SearchAndCapture, _Recorder]:
    sc = small_scenario([{"id": "s", "kind": "static", "cell": [26, 24, 2]}], fio=fio)
    start = sc.grid.cell_to_enu(sc.uav.start_cell)
    lat, lon, _ = sc.grid.origin.to_geodetic(np.array([start[0], start[1], 0.0]))
    v = _Recorder(GeoOrigin(float(lat), float(lon), sc.grid.origin.alt_m), dt_s=0.25)
    run = SearchAndCapture(sc, v, RunOptions())
    run.flight.anchor(v.latest())
    run.state.pos, run.state.vel = np.array(pos, dtype=float), np.array(vel, dtype=float)
    _mirror(run)
    return run, v


def test_before_planning_it_brakes_and_the_new_path_starts_where_the_vehicle_has_got_to() -> None:
    # The planner takes wall time while the vehicle flies on: it is first sent braking to its stop
    # point, and the new path is flown from its newest report on that line through that point.
    run, v = _recorded_runner_at([20.0, 20.0, 12.0], [8.0, 0.0, 0.0])
    run.state.report_dt_s = 0.25
    # 8 m/s east: 2 m in the age of the report, then 12.8 m braking at 2.5 m/s²
    assert run.flight.stop_point(lag_s=0.5) == pytest.approx([36.8, 20.0, 12.0])
    stop = run.flight.brake()
    assert stop == pytest.approx([34.8, 20.0, 12.0], abs=1e-3)
    lat, lon, alt = v.sent[-1]
    sent = run.state.origin.to_enu(np.array([lat, lon, run.state.origin.alt_m]))
    assert np.array([sent[0], sent[1], alt]) == pytest.approx(stop, abs=1e-3)
    occ = run.ctx.margins.planning_occ()
    here = np.array([27.0, 20.0, 12.0])             # where the newest report puts it, on the way
    north = run.flight.lead_in(occ, stop, _path([stop, stop + np.array([0.0, 30.0, 0.0])]), here=here)
    assert north.path_enu_m[:2] == pytest.approx(np.array([here, stop]))
    # a point straight on needs no stop vertex; one off to the side keeps it
    on = run.flight.lead_in(occ, stop, _path([stop, stop + np.array([30.0, 1.0, 0.0])]), here=here)
    assert on.path_enu_m == pytest.approx(np.array([here, stop + np.array([30.0, 1.0, 0.0])]))
    side = run.flight.lead_in(occ, stop, _path([stop, stop + np.array([20.0, 20.0, 0.0])]), here=here)
    assert side.path_enu_m[:2] == pytest.approx(np.array([here, stop]))
    # braking again it keeps to the point it is braking to while it can stop there (not 6.25 m on)
    run.state.pos, run.state.vel = here, np.array([5.0, 0.0, 0.0])
    assert run.flight.brake() == pytest.approx(stop, abs=1e-3)
    # a GUIDED target nearer than it can stop at: it is braking to it already, so it rests 5 m on (the
    # braking distance at 5 m/s), not 6.25 m (a new command's lag: after a capture by a cube that put
    # the stop point 0.6 m from it); off its heading the target is not where it stops
    run.state.flight.guided_enu_m = here + np.array([4.0, 0.0, 0.0])
    assert run.flight.stop_point() == pytest.approx(here + np.array([5.0, 0.0, 0.0]))
    # but asked where a brake 0.5 s from now ends (a check of flying on, which would replace that
    # target), it is 2.5 m of flight plus the 5 m braking distance on, target or no target
    assert run.flight.stop_point(lag_s=0.5, physical=True) == pytest.approx(here + np.array([7.5, 0.0, 0.0]))
    run.state.flight.guided_enu_m = here + np.array([11.0, 2.0, 0.0])
    assert run.flight.stop_point() == pytest.approx(here + np.array([6.25, 0.0, 0.0]))
    # at rest it stops where it is
    run.state.vel = np.zeros(3)
    assert run.flight.stop_point() == pytest.approx(here)


def test_a_stop_point_behind_a_known_obstacle_is_not_planned_from() -> None:
    # a wall 6 m ahead (cells x = 10..11): the vehicle cannot be planned to pass it while braking
    run = _runner_at([24.0, 30.0, 12.0], [8.0, 0.0, 0.0],
                     fio=[{"min_cell": [10, 5, 0], "size_cells": [2, 10, 16]}])
    assert run.flight.stop_point() == pytest.approx(run.state.pos)


def test_missions_stop_at_corners_that_a_cut_would_take_into_the_margin() -> None:
    # a block over x 28.5-34.5 m, y 13.5-43.5 m; clearance 1.5 + 1 m, corner radius 2 m: hold nearer 4.5 m
    run = _runner_at([6.0, 11.0, 12.0], [0.0, 0.0, 0.0],
                     fio=[{"min_cell": [10, 5, 0], "size_cells": [2, 10, 16]}])
    path = np.array([[6.0, 11.0, 12.0],
                     [26.0, 11.0, 12.0],     # turns north 3.5 m from the block's corner: holds
                     [26.0, 50.0, 12.0],     # turns east 7 m from it: passes
                     [40.0, 50.0, 12.0],     # straight on: passes
                     [60.0, 50.0, 12.0]])    # the last waypoint (the mission loiters there)
    holds = run.flight.corner_holds(path)
    assert holds.tolist() == [1.0, 0.0, 0.0, 0.0]
    mission = mission_from_path(path, GeoOrigin(47.0, 8.0, 400.0), hold_time_s=holds, flavour="px4")
    assert [it.param1 for it in mission.items if it.command == 16] == [1.0, 0.0, 0.0, 0.0]
    with pytest.raises(MissionError, match="hold_time_s has 2 values for 4 waypoints"):
        mission_from_path(path, GeoOrigin(47.0, 8.0, 400.0), hold_time_s=[1.0, 0.0])


def test_the_sweeps_go_up_through_the_layers_where_targets_can_be_and_back_down() -> None:
    # take-off 12 m, sensor radius 40 m (reaches 20 m up and down at 35 m to the side); a walker that
    # roams the grid's whole height (0-45 m): the layers 12 and 32 m
    sc = small_scenario([{"id": "w", "kind": "moving", "cell": [20, 20, 3], "motion": "random_walk",
                          "speed_m_s": 1.0}])
    run = SearchAndCapture(sc, _vehicle(sc), RunOptions())
    assert run.search.layers_m == [12.0, 32.0]
    alts = []
    for k in range(4):
        run.state.search.sweeps = k
        alts.append(run.search.sweep_alt_m())
    assert alts == [12.0, 32.0, 12.0, 32.0]
    run.state.search.sweeps = 1
    high = run.search.lawnmower()
    assert np.all(high[:, 2] == 32.0) and len(high) > 2
    # static targets on the ground only: one layer, every sweep at the take-off altitude
    assert _runner_at([6.0, 11.0, 12.0], [0.0, 0.0, 0.0]).search.layers_m == [12.0]


def test_a_target_roaming_a_tall_grid_is_searched_for_in_layers_a_sensor_radius_apart() -> None:
    from uavnav.runner.search import search_layers_m

    # map5's sensor (24 m) and height (0-126 m): layers 24 m apart from the take-off altitude, up and down
    layers = search_layers_m(12.0, 24.0, (0.0, 126.0), 124.0)
    assert layers == [12.0, 36.0, 60.0, 84.0, 108.0]
    assert all(b - a == 24.0 for a, b in itertools.pairwise(layers))


def test_a_target_beside_an_obstacle_is_approached_along_a_planned_path_not_directly() -> None:
    # block faces at x = 28.5 m; clearance 2.5 m: an aim 2 m off it is not flown at directly, 5 m off is
    run = _runner_at([6.0, 30.0, 12.0], [0.0, 0.0, 0.0],
                     fio=[{"min_cell": [10, 5, 0], "size_cells": [2, 10, 16]}])
    assert not run.pursuit.line_of_sight(np.array([26.5, 30.0, 12.0]))
    assert run.pursuit.line_of_sight(np.array([23.5, 30.0, 12.0]))
    # nor when the line it would brake along runs into the band: at 8 m/s east it stops 15.6 m on
    run.state.pos, run.state.vel = np.array([12.0, 30.0, 12.0]), np.array([8.0, 0.0, 0.0])
    assert not run.pursuit.line_of_sight(np.array([12.0, 40.0, 12.0]))
    run.state.pos = np.array([10.0, 30.0, 12.0])
    assert run.pursuit.line_of_sight(np.array([10.0, 40.0, 12.0]))


def test_a_replan_far_from_the_block_hands_over_to_a_start_along_the_old_path() -> None:
    # flying east at 8 m/s along a path that turns north at x = 60 m; the planner and the upload are
    # expected to take 3.5 s of flight: the new path starts 28 + 12.8 + 2 m along the old one, round
    # the corner; the vehicle flies straight there (that line keeps the margin) and on into the new path
    run, v = _recorded_runner_at([20.0, 20.0, 12.0], [8.0, 0.0, 0.0])
    run.state.flight.plan_s_ema = 3.5
    run.state.flight.upload_s_per_item = 0.0
    old = np.array([[10.0, 20.0, 12.0], [60.0, 20.0, 12.0], [60.0, 90.0, 12.0]])
    far = run.ctx.grid.enu_to_cell(np.array([[60.0, 85.0, 12.0]]))
    start = run.flight.start_point(old, far)
    assert start == pytest.approx([60.0, 22.8, 12.0])
    # no brake: it flies on to the start (the straight line there keeps the margin) and would wait
    # there if the plan took longer than expected
    assert len(v.sent) == 1 and run.state.flight.guided_enu_m == pytest.approx(start)
    occ = run.ctx.margins.planning_occ()
    new = _path([start, start + np.array([-20.0, 10.0, 0.0])])
    here = np.array([45.0, 21.0, 12.0])                        # on the line to the start
    lead = run.flight.lead_in(occ, start, new, here=here).path_enu_m
    # on along that line, not back to the old corner at (60, 20): a vertex within the braking distance
    # with a sharp turn after it is overshot
    assert lead[:2] == pytest.approx(np.array([here, start]))
    # further than expected: back to the start
    run.flight.start_point(old, far)
    here = np.array([60.0, 30.0, 12.0])
    lead = run.flight.lead_in(occ, start, new, here=here).path_enu_m
    assert lead[:2] == pytest.approx(np.array([here, start]))
    # a block within the hold range of that start: it brakes first
    near = run.ctx.grid.enu_to_cell(np.array([[60.0, 40.0, 12.0]]))
    sent = len(v.sent)
    stop = run.flight.start_point(old, near)
    assert len(v.sent) == sent + 1 and not run.state.flight.handover
    assert stop == pytest.approx(start)      # the GUIDED target it is already stopping at


class _DeafToTheFirstStart(FakeVehicle):
    """Accepts the first mission start but never flies it (a lost command, a mode the pilot took)."""

    def __init__(self, *a, **kw) -> None:
        super().__init__(*a, **kw)
        self.starts = 0

    def start_mission(self) -> None:
        self.starts += 1
        if self.starts > 1:
            super().start_mission()


def test_a_sweep_that_gets_nowhere_is_flown_anew() -> None:
    sc = small_scenario([{"id": "s", "kind": "static", "cell": [26, 24, 2]}])
    start = sc.grid.cell_to_enu(sc.uav.start_cell)
    lat, lon, _ = sc.grid.origin.to_geodetic(np.array([start[0], start[1], 0.0]))
    v = _DeafToTheFirstStart(GeoOrigin(float(lat), float(lon), sc.grid.origin.alt_m), dt_s=0.25)
    res = SearchAndCapture(sc, v, RunOptions()).run()
    assert any("no progress for 20 s" in text for _, _, text in res.events)
    assert res.status == "completed", res.message


def test_paths_keep_off_the_ground() -> None:
    # a wall across the whole grid from 6 m up to 30 m: the short way is under it, at 0 m, where the
    # real PX4 touched down mid-mission; the planning map closes the ground's layer, so it goes over
    sc = small_scenario([{"id": "s", "kind": "static", "cell": [16, 28, 4]}],
                        fio=[{"min_cell": [0, 14, 2], "size_cells": [32, 3, 9]}])
    run = SearchAndCapture(sc, _vehicle(sc), RunOptions())
    occ = run.ctx.margins.planning_occ()
    assert occ[:, :, 0].all()
    path = run.planner.plan(occ, run.ctx.known.occupancy, np.array([48.0, 20.0, 9.0]),
                            np.array([48.0, 75.0, 9.0]))
    assert path.reached, path.message
    assert path.path_enu_m[:, 2].min() >= 1.5
    assert path.path_enu_m[:, 2].max() > 30.0          # over the wall


class _SlowPlanner(FakeVehicle):
    """Planning and the upload take 25 s of the vehicle's time, which it spends holding (a busy machine
    at speed-up 10): the reports of that wait arrive after the mission has started."""

    def upload_mission(self, mission):
        for _ in range(int(25.0 / self.dt)):
            self._advance()
            self._pending.append(self._report())
        return super().upload_mission(mission)


def test_a_slow_plan_is_not_taken_for_a_stalled_sweep() -> None:
    sc = small_scenario([{"id": "ghost", "kind": "time_varying", "cell": [20, 20, 2],
                          "windows_s": [[5000.0, 6000.0]]}], budget_s=200.0)
    start = sc.grid.cell_to_enu(sc.uav.start_cell)
    lat, lon, _ = sc.grid.origin.to_geodetic(np.array([start[0], start[1], 0.0]))
    v = _SlowPlanner(GeoOrigin(float(lat), float(lon), sc.grid.origin.alt_m), dt_s=0.25)
    res = SearchAndCapture(sc, v, RunOptions()).run()
    stalls = [e for e in res.events if "no progress" in e[2]]
    assert not stalls, stalls
    flown = np.array([p for _, p in res.referee.flown])
    assert np.linalg.norm(np.diff(flown, axis=0), axis=1).sum() > 500.0   # it swept, not just held


def test_the_brake_is_aimed_from_the_newest_report() -> None:
    # the step's state is from before sensing and tracking; at speed-up 10 on a busy machine the
    # vehicle has flown on 10 s by the time the brake goes out
    run, v = _recorded_runner_at([40.0, 40.0, 12.0], [0.0, 0.0, 0.0])
    v.latest = lambda: _report_of(run, [60.0, 40.0, 12.0], [8.0, 0.0, 0.0], t_s=15.0)
    stop = run.flight.brake()
    assert stop == pytest.approx([60.0 + 0.8 + 12.8, 40.0, 12.0], abs=0.05)   # 8 m/s: lag + braking
    lat, lon, alt = v.sent[-1]
    sent = run.state.origin.to_enu(np.array([lat, lon, run.state.origin.alt_m]))
    assert np.array([sent[0], sent[1], alt]) == pytest.approx(stop, abs=1e-3)


class _SlowCommands(_Recorder):
    """On its own clock, as a real vehicle at speed-up 10 on a loaded machine: a reposition takes
    ``lag_s`` of world time from the loop's report to its acknowledgement."""

    lag_s = 0.75                      # whole steps of the fake (0.25 s)

    @property
    def lockstep(self) -> bool:
        return False

    def goto(self, lat_deg: float, lon_deg: float, rel_alt_m: float) -> None:
        super().goto(lat_deg, lon_deg, rel_alt_m)
        self.spend(self.lag_s)


def _slow_runner(flavour: str = "ardupilot") -> tuple[SearchAndCapture, _SlowCommands]:
    sc = small_scenario([{"id": "s", "kind": "static", "cell": [26, 24, 2]}])
    v = _vehicle(sc, _SlowCommands)
    run = SearchAndCapture(sc, v, RunOptions(flavour=flavour))
    run.flight.anchor(v.latest())
    run.state.t = v.latest().time_boot_s - run.state.t_boot0
    run.state.pos, run.state.vel = np.array([20.0, 20.0, 12.0]), np.array([5.0, 0.0, 0.0])
    return run, v


def test_on_the_vehicles_clock_the_stop_point_counts_the_time_a_command_takes_to_act() -> None:
    # the real PX4 at speed-up 10 came to rest 3 m past a stop point that counted 0.1 s for it
    run, v = _slow_runner()
    f, opt = run.state.flight, run.opt
    assert f.command_lag_s == opt.command_lag_first_s        # counted before any is measured
    lag = run.state.report_dt_s + opt.command_lag_first_s
    assert run.flight.stop_point() == pytest.approx([20.0 + 5.0 * lag + 5.0, 20.0, 12.0])
    run.flight.goto(np.array([60.0, 20.0, 12.0]))
    assert f.command_lag_s == pytest.approx(v.lag_s)          # a longer lag counts at once
    v.lag_s = 0.25
    run.state.t = v.latest().time_boot_s - run.state.t_boot0
    run.flight.goto(np.array([60.0, 20.0, 12.0]))
    assert f.command_lag_s == pytest.approx(0.8 * 0.75 + 0.2 * 0.25)   # a shorter one slowly
    # flying straight at its target it still flies on for the command's lag before braking
    f.guided_enu_m = np.array([22.0, 20.0, 12.0])
    assert run.flight.stop_point() == pytest.approx([20.0 + 5.0 * f.command_lag_s + 5.0, 20.0, 12.0])
    # the watchdog's brake is not a measure of it: its step is as old as the loop's silence
    before = f.command_lag_s
    run.state.t -= 5.0
    run.flight.brake(learn_lag=False)
    assert f.command_lag_s == before


def test_in_lockstep_no_world_time_passes_for_a_command() -> None:
    run, _ = _recorded_runner_at([20.0, 20.0, 12.0], [5.0, 0.0, 0.0])
    run.flight.goto(np.array([60.0, 20.0, 12.0]))
    assert run.state.flight.command_lag_s == 0.0


def test_px4_is_counted_to_brake_softer_than_its_acceleration_limit() -> None:
    assert RunOptions().brake_a_m_s2 == 2.5 and RunOptions(flavour="px4").brake_a_m_s2 == 1.6
    assert RunOptions(flavour="px4", brake_accel_m_s2=3.0).brake_a_m_s2 == 3.0
    run, _ = _slow_runner("px4")
    lag = run.state.report_dt_s + run.opt.command_lag_first_s
    assert run.flight.stop_point() == pytest.approx([20.0 + 5.0 * lag + 25.0 / 3.2, 20.0, 12.0])


class _NoFixYet(FakeVehicle):
    """Reports 0°, 0° until it is ready to arm, as ArduCopter does before its EKF has an origin."""

    ready = False

    def _report(self) -> Telemetry:
        rep = super()._report()
        return rep if self.ready else dataclasses.replace(rep, lat_deg=0.0, lon_deg=0.0)

    def arm_and_takeoff(self, alt_m: float) -> None:
        self.ready = True
        super().arm_and_takeoff(alt_m)


def test_the_scenario_is_anchored_where_the_ready_vehicle_is() -> None:
    sc = small_scenario([{"id": "s", "kind": "static", "cell": [12, 10, 3]}])
    start = sc.grid.cell_to_enu(sc.uav.start_cell)
    lat, lon, _ = sc.grid.origin.to_geodetic(np.array([start[0], start[1], 0.0]))
    v = _NoFixYet(GeoOrigin(float(lat), float(lon), sc.grid.origin.alt_m), dt_s=0.25)
    v._pending = [v._report()]
    res = SearchAndCapture(sc, v, RunOptions()).run()
    assert res.status == "completed", res.message
    assert not [e for e in res.events if e[1] == "anchor"]      # its home is the start cell
    flown = np.array([p for _, p in res.referee.flown])
    assert np.abs(flown[:, :2]).max() < 100.0                    # inside the 96 m world


def test_a_track_estimated_outside_the_world_is_not_chased() -> None:
    from uavnav.tracking import TrackSnapshot, TrackStatus

    run = _runner_at([40.0, 40.0, 12.0], [0.0, 0.0, 0.0])

    def snap(track_id: int, pos) -> TrackSnapshot:
        return TrackSnapshot(track_id, TrackStatus.CONFIRMED, run.state.t, np.array(pos, dtype=float),
                             np.zeros(3), np.eye(3), 10, 0, run.state.t)

    far = snap(7, [784.0, -76.0, -576.0])       # what a diverged filter reported on the real ArduCopter
    near = snap(8, [80.0, 60.0, 6.0])
    assert run.pursuit.choose_target((far,)) is None
    assert run.pursuit.choose_target((far, near)) is near


class _CountingSensor:
    """The runner's sensor, noting every position it looks from."""

    def __init__(self, sensor, looks: list) -> None:
        self._sensor, self.looks = sensor, looks

    def sense(self, world, pos_enu_m, rng):
        self.looks.append(np.array(pos_enu_m, dtype=float))
        return self._sensor.sense(world, pos_enu_m, rng)

    def __getattr__(self, name: str):
        return getattr(self._sensor, name)


def test_what_the_vehicle_flew_past_between_two_steps_is_sensed() -> None:
    # A plan and an upload on a busy machine hold the loop for tens of seconds of flight (25-130 s of
    # world time were measured on the mock at speed-up 10). A cube that appears meanwhile beside the
    # track, 20 m from it but 52 m (beyond the 40 m sensor) from the newest report, is what the sensor
    # saw on the way: the next step knows it (sensing only from the newest report, the vehicle flew
    # through such a cube on the mock and was later planned back through it).
    from uavnav.world.obstacles import CuboidSpec, FroCube

    run = _runner_at([10.0, 10.0, 12.0], [8.0, 0.0, 0.0])
    cube = FroCube(CuboidSpec((12, 10, 3), (2, 2, 2)), appear_s=0.5)
    run.ctx.world._fro_pending.append(cube)
    cells = tuple(np.argwhere(np.ones((2, 2, 2), bool)).T + np.array([[12], [10], [3]]))
    run.vehicle._pending = [_report_of(run, [10.0 + 8.0 * k, 10.0, 12.0], [8.0, 0.0, 0.0], t_s=float(k))
                            for k in range(1, 11)]
    run._ingest()
    assert run.state.pos == pytest.approx([90.0, 10.0, 12.0], abs=1e-3)
    _, upd = run.senses.sense()
    assert run.ctx.world.static_occupancy[cells].all()          # it appeared ...
    assert run.ctx.known.occupancy[cells].all()                 # ... and was seen from the track
    assert {tuple(c) for c in upd.new_occupied} >= set(zip(*cells, strict=True))
    assert run.ctx.world.time_s == pytest.approx(10.0)          # the world is at the newest report
    # the step after senses from there on only (nothing new flown: one look, from the newest report)
    looks: list[np.ndarray] = []
    run.ctx.sensor = _CountingSensor(run.ctx.sensor, looks)     # type: ignore[assignment]
    run.vehicle._pending = [_report_of(run, [92.0, 10.0, 12.0], [8.0, 0.0, 0.0], t_s=10.25)]
    run._ingest()
    run.senses.sense()
    assert len(looks) == 1 and looks[0] == pytest.approx([92.0, 10.0, 12.0], abs=1e-3)


def test_the_report_names_the_longest_silence_between_airborne_reports() -> None:
    # the margin is judged on reports only; on a starved machine the mock went 19 s of flight without
    # one, and the report says so (ground reports before take-off do not count)
    from uavnav.runner.report import _largest_report_gap

    flown = [(t, np.array(p, dtype=float)) for t, p in
             [(0.0, [0, 0, 0.2]), (9.0, [0, 0, 0.5]), (11.0, [0, 0, 5]), (11.5, [4, 0, 5]),
              (30.5, [156, 0, 5]), (31.0, [160, 0, 5])]]
    gap = _largest_report_gap(flown)
    assert gap["max_report_gap_s"] == pytest.approx(19.0)
    assert gap["max_report_gap_m"] == pytest.approx(152.0)
    assert gap["max_report_gap_at"]["time_s"] == pytest.approx(30.5)
    assert _largest_report_gap(flown[:3])["max_report_gap_s"] is None     # one airborne report


class _InterruptedAt(FakeVehicle):
    """Ctrl-C (KeyboardInterrupt) arrives while the runner waits for a report at ``at_s``."""

    def __init__(self, *a, at_s: float, error: type[BaseException] = KeyboardInterrupt, **kw) -> None:
        super().__init__(*a, **kw)
        self.at_s, self.error = at_s, error

    def wait_newer(self, time_boot_s: float, timeout_wall_s: float) -> Telemetry:
        if self.t >= self.at_s:
            raise self.error("stop")
        return super().wait_newer(time_boot_s, timeout_wall_s)


@pytest.mark.parametrize(("on_abort", "mode"), [("hold", "LOITER"), ("land", "LAND")])
def test_an_interrupted_run_makes_the_vehicle_safe_and_says_so(on_abort: str, mode: str) -> None:
    sc = small_scenario([{"id": "s", "kind": "static", "cell": [28, 28, 2]}])
    v = _vehicle(sc, _InterruptedAt, at_s=8.0)
    res = SearchAndCapture(sc, v, RunOptions(on_abort=on_abort)).run()
    assert res.status == "interrupted" and v.mode == mode
    assert "interrupted at t = " in res.message and "commanded the vehicle to" in res.message
    rep = build_report(res, scenario_name=sc.name, source=sc.source, seed=sc.seed, algorithm="hgso",
                       vehicle={"url": "fake"})
    assert rep["exit_code"] == 130 and rep["status"] == "interrupted"
    assert rep["events"][-1] == {"time_s": pytest.approx(res.sim_time_s, abs=0.01), "kind": on_abort,
                                 "text": rep["events"][-1]["text"]}
    assert rep["totals"]["path_length_m"] > 0          # the partial run is reported


def test_an_internal_error_ends_the_run_as_error_after_making_the_vehicle_safe() -> None:
    sc = small_scenario([{"id": "s", "kind": "static", "cell": [28, 28, 2]}])
    v = _vehicle(sc, _InterruptedAt, at_s=10.0, error=ZeroDivisionError)
    res = SearchAndCapture(sc, v, RunOptions()).run()
    assert res.status == "error" and "internal error: ZeroDivisionError" in res.message
    assert v.mode == "RTL" and "commanded the vehicle to return to launch" in res.message


class _OneReportInTheBlock(FakeVehicle):
    """One position report from inside a block (a vehicle that cut a corner into it)."""

    def _report(self) -> Telemetry:
        rep = super()._report()
        if 15.0 <= self.t < 15.1:         # ENU (61.5, 10.5, 12) m, home is at (9, 9, 0) m
            lat, lon, _ = self.home.to_geodetic(np.array([52.5, 1.5, 12.0]))
            return dataclasses.replace(rep, lat_deg=float(lat), lon_deg=float(lon), relative_alt_m=12.0)
        return rep


def test_a_broken_margin_is_an_unsafe_run_with_its_closest_approach() -> None:
    sc = small_scenario([{"id": "s", "kind": "static", "cell": [26, 24, 2]}],
                        fio=[{"min_cell": [20, 3, 0], "size_cells": [2, 2, 8]}])
    v = _vehicle(sc, _OneReportInTheBlock)
    res = SearchAndCapture(sc, v, RunOptions()).run()
    assert res.status == "unsafe", res.message
    assert "all 1 targets captured" in res.message
    assert "margin broken: closest approach 0.00 m to an obstacle at t = " in res.message
    rep = build_report(res, scenario_name=sc.name, source=sc.source, seed=sc.seed, algorithm="hgso",
                       vehicle={"url": "fake"})
    assert rep["exit_code"] == 1 and rep["totals"]["min_obstacle_distance_m"] == 0.0


class _FreeRunning(FakeVehicle):
    """The fake on its own clock, as a real vehicle: the world does not wait for the loop."""

    @property
    def lockstep(self) -> bool:
        return False


def _run_with_a_hung_step(options: RunOptions):
    """The small scenario on the free-running fake, with one step that takes 12 s of flight (a starved
    machine) while a sweep mission is flown; -> (result, metres flown during that step)."""
    import time

    sc = small_scenario([{"id": "s", "kind": "static", "cell": [26, 24, 2]}])
    v = _vehicle(sc, _FreeRunning)
    run = SearchAndCapture(sc, v, options)
    sense, hung = run.senses.sense, {}

    def slow_sense():
        if not hung and run.state.t > 6.0 and v.mode == "AUTO":
            hung["from"] = v.pos.copy()
            for _ in range(48):           # 12 s of world time over >= 0.24 s of wall time
                v.spend(v.dt)
                time.sleep(0.005)
            hung["to"] = v.pos.copy()
        return sense()

    run.senses.sense = slow_sense
    res = run.run()
    assert hung, "the sweep never flew a mission"
    return res, float(np.linalg.norm(hung["to"][:2] - hung["from"][:2]))


def test_the_watchdog_brakes_a_mission_the_loop_stopped_watching() -> None:
    # braked ~2 s into the silence, not flown on 96 m; the next step plans the sweep again from there
    res, flown = _run_with_a_hung_step(RunOptions())
    assert flown < 8.0 * (RunOptions().watchdog_s + 1.5), flown
    assert res.stats["watchdog_brakes"] == 1
    assert [e for e in res.events if e[1] == "watchdog"]
    assert res.status == "completed", res.message


def test_without_the_watchdog_the_vehicle_flies_on_through_the_silence() -> None:
    # the same run with the watchdog off: the test above measures the watchdog, not the fake
    _, flown = _run_with_a_hung_step(RunOptions(watchdog_s=0.0))
    assert flown > 8.0 * (RunOptions().watchdog_s + 1.5), flown


def test_a_mission_flown_from_the_air_never_climbs_back_for_its_takeoff_item() -> None:
    # ArduCopter climbs to a takeoff item's altitude where it is (it never descends for one): at the first
    # point's altitude, a vehicle descending along the first leg was climbed back up under a cube
    from pymavlink.dialects.v20 import common as mav

    run, v = _recorded_runner_at([20.0, 20.0, 16.7], [-3.0, 0.0, -1.5])
    run.flight.fly_mission(np.array([[20.0, 20.0, 16.7], [17.5, 20.0, 15.5], [10.0, 20.0, 14.0]]))
    takeoff = next(it for it in v.items if it.command == mav.MAV_CMD_NAV_TAKEOFF)
    assert takeoff.z == pytest.approx(15.5, abs=0.01)


def test_the_watchdog_counts_from_the_later_of_the_last_step_and_the_mission_start() -> None:
    # a step that planned for 8 s of flight (braked meanwhile) and then started the mission: that
    # mission was checked at its start, so the silence counts from there
    run, v = _recorded_runner_at([40.0, 40.0, 12.0], [0.0, 0.0, 0.0])
    wd = run.watchdog
    run.state.flight.guided_enu_m = None               # flying a mission
    wd._last_step_s = 10.0
    v.latest = lambda: _report_of(run, [40.0, 40.0, 12.0], [0.0, 0.0, 0.0], t_s=19.0)
    run.state.flight.mission_started_s = 18.0
    assert not wd.poll() and wd.fired is None          # 1 s since the start: not due
    run.state.flight.mission_started_s = 8.0           # started before the step: 9 s unwatched
    assert wd.poll() and wd.fired == (19.0, 9.0)
    assert run.state.flight.guided_enu_m is not None   # braked: GUIDED to its stop point
    assert not wd.poll()                               # once, until the loop has seen it


def test_the_watchdog_does_not_brake_along_a_line_that_cuts_the_margin() -> None:
    # flying at 8 m/s towards a building 12 m ahead (a mission corner just before it): the straight
    # brake would end in it; the mission, checked, turns away first
    run, v = _recorded_runner_at([40.0, 40.0, 12.0], [8.0, 0.0, 0.0],
                                 fio=[{"min_cell": [18, 10, 0], "size_cells": [4, 8, 10]}])
    wd = run.watchdog
    run.state.flight.guided_enu_m = None
    wd._last_step_s = 10.0
    v.latest = lambda: _report_of(run, [40.0, 40.0, 12.0], [8.0, 0.0, 0.0], t_s=19.0)
    assert not wd.poll() and wd.fired is None and run.state.flight.guided_enu_m is None
