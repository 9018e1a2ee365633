"""The 3D search: layers, the shared coverage map, the partition and the sweeps."""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from uavnav.errors import ConfigError
from uavnav.fleet.coverage import CoverageMap, chunks_to_do, sweep_plan
from uavnav.fleet.layers import search_layers, target_band_m
from uavnav.fleet.partition import (
    Searcher,
    layers_for,
    partition,
    plan_sweeps,
    scenario_sweep_plan,
    sweep_waypoints,
)
from uavnav.geo import GeoOrigin
from uavnav.runner.geometry import segments_distance_m
from uavnav.runner.search import lawnmower
from uavnav.world import load_scenario
from uavnav.world.grid import GridSpec
from uavnav.world.sensing import SensorModel
from uavnav.world.targets import TargetSpec

ORIGIN = GeoOrigin(47.0, 8.0, 0.0)


def covered_by(points: np.ndarray, sweeps: list[np.ndarray]) -> np.ndarray:
    """Each point is within reach of some lane (a leg between consecutive lane points)."""
    d = np.full(len(points), np.inf)
    for w in sweeps:
        for a in range(0, len(w), 2):               # lane legs only: a transit between lanes is extra
            d = np.minimum(d, segments_distance_m(w[a:a + 2], points))
    return d


def test_a_band_on_the_ground_is_one_layer_at_the_search_altitude() -> None:
    lay = search_layers((0.0, 0.0), 45.0, 15.0, 90.0)
    assert lay.alts_m == (15.0,) and lay.half_width_m == pytest.approx(math.sqrt(45**2 - 15**2))


def test_a_fleet_of_one_on_one_layer_flies_the_runners_lawnmower() -> None:
    grid = GridSpec((64, 64, 64), 3.0, ORIGIN)
    lay = search_layers((0.0, 0.0), 45.0, 15.0, 180.0)
    w = plan_sweeps(sweep_plan(grid, lay), CoverageMap(grid), None, [Searcher("a", np.array([12., 12., 0.]))])
    np.testing.assert_allclose(w["a"], lawnmower(grid, 15.0, 45.0))


def test_targets_out_of_reach_from_one_altitude_give_several_layers() -> None:
    s = load_scenario("map5")                       # its T2 roams the whole height
    u = s.uav
    assert target_band_m(s.targets, s.grid) == (0.0, (s.grid.size_cells[2] - 1) * s.grid.cell_size_m)
    lay = layers_for(s.targets, s.grid, u.sensor_radius_m, u.takeoff_alt_m, u.safety_margin_m)
    assert scenario_sweep_plan(s).layers == lay
    assert len(lay.alts_m) > 1 and np.all(np.diff(lay.alts_m) > 0)
    assert np.all(np.diff(lay.alts_m) <= 2 * lay.vertical_reach_m + 1e-9)
    w = plan_sweeps(sweep_plan(s.grid, lay), CoverageMap(s.grid), None,
                    [Searcher(0, s.grid.cell_to_enu(u.start_cell))])[0]
    assert set(np.round(w[:, 2], 6)) == set(np.round(lay.alts_m, 6))


def test_an_unreachable_band_is_refused_naming_the_sensor() -> None:
    with pytest.raises(ConfigError, match=r"uav\.sensor_radius_m"):
        search_layers((0.0, 200.0), 20.0, 150.0, 150.0)   # one altitude allowed, 150 m from the ground


def test_target_bands_by_kind() -> None:
    grid = GridSpec((10, 10, 20), 2.0, ORIGIN)
    ts = (TargetSpec("s", "static", (1, 1, 3)),
          TargetSpec("w", "moving", (1, 1, 2), motion="waypoints", speed_m_s=1.0,
                     waypoints_cells=((2, 2, 9),)),
          TargetSpec("b", "moving", (1, 1, 4), motion="random_walk", speed_m_s=1.0,
                     altitude_band_cells=(1, 6)))
    assert target_band_m(ts, grid) == (2.0, 18.0)
    assert target_band_m(ts[:1], grid) == (6.0, 6.0)
    free = TargetSpec("f", "moving", (1, 1, 4), motion="random_walk", speed_m_s=1.0)
    assert target_band_m((free,), grid) == (0.0, 38.0)
    assert target_band_m((), grid) == (0.0, 0.0)


@settings(max_examples=25, deadline=None)
@given(nx=st.integers(6, 40), ny=st.integers(6, 40), nz=st.integers(4, 30),
       cell=st.sampled_from([1.0, 2.0, 3.0]),
       radius=st.floats(8.0, 50.0), lo=st.floats(0.0, 1.0), hi=st.floats(0.0, 1.0),
       n=st.integers(1, 4), seed=st.integers(0, 2**16))
def test_the_sweeps_of_any_fleet_reach_every_point_of_the_band(nx, ny, nz, cell, radius, lo, hi, n,
                                                                seed) -> None:
    grid = GridSpec((nx, ny, nz), cell, ORIGIN)
    top = (nz - 1) * cell
    band = (min(lo, hi) * top, max(lo, hi) * top)
    try:
        lay = search_layers(band, radius, min(4.0, top), top)
    except ConfigError:
        return                                      # no layout reaches: refused, nothing to check
    rng = np.random.default_rng(seed)
    searchers = [Searcher(i, rng.uniform(0, 1, 3) * grid.extent_m) for i in range(n)]
    sweeps = plan_sweeps(sweep_plan(grid, lay), CoverageMap(grid), None, searchers)
    half = cell / 2
    pts = np.column_stack([rng.uniform(-half, nx * cell - half, 400),
                           rng.uniform(-half, ny * cell - half, 400), rng.uniform(band[0], band[1], 400)])
    assert covered_by(pts, list(sweeps.values())).max() <= radius + 1e-6


@settings(max_examples=25, deadline=None)
@given(n=st.integers(1, 6), seed=st.integers(0, 2**16), seen=st.floats(0.0, 1.0),
       speeds=st.lists(st.floats(1.0, 10.0), min_size=6, max_size=6))
def test_the_partition_gives_every_chunk_to_do_to_exactly_one_vehicle(n, seed, seen, speeds) -> None:
    grid = GridSpec((40, 30, 12), 2.0, ORIGIN)
    plan = sweep_plan(grid, search_layers((0.0, 20.0), 16.0, 4.0, 20.0))
    rng = np.random.default_rng(seed)
    todo = rng.random(len(plan.chunks)) >= seen
    searchers = [Searcher(i, rng.uniform(0, 1, 3) * grid.extent_m, speeds[i]) for i in range(n)]
    shares = partition(plan, todo, searchers)
    got = np.concatenate([shares[s.vehicle_id] for s in searchers])
    assert sorted(got) == list(np.flatnonzero(todo))


def route_s(start: np.ndarray, sweep: np.ndarray, speed: float) -> float:
    pts = np.vstack([start, sweep])
    return float(np.linalg.norm(np.diff(pts, axis=0), axis=1).sum()) / speed


def test_vehicles_finish_together_and_beat_fixed_stripes_from_one_pad() -> None:
    from uavnav.fleet.baseline import stripe_sweeps

    grid = GridSpec((128, 128, 32), 3.0, ORIGIN)
    plan = sweep_plan(grid, search_layers((3.0, 93.0), 45.0, 15.0, 90.0))
    pad = {i: np.array([12.0 + 9 * (i % 2), 12.0 + 9 * (i // 2), 15.0]) for i in range(4)}
    sweeps = plan_sweeps(plan, CoverageMap(grid), None, [Searcher(i, p, 8.0) for i, p in pad.items()])
    t = [route_s(pad[i], sweeps[i], 8.0) for i in pad]
    assert max(t) <= 1.2 * min(t)
    base = stripe_sweeps(plan, pad)
    assert max(t) < max(route_s(pad[i], base[i], 8.0) for i in pad)
    one = route_s(pad[0], plan_sweeps(plan, CoverageMap(grid), None, [Searcher(0, pad[0], 8.0)])[0], 8.0)
    assert one / (4 * max(t)) >= 0.8                 # scaling efficiency T1 / (N · TN) of the sweep


def test_each_vehicle_gets_the_share_near_it() -> None:
    grid = GridSpec((128, 128, 32), 3.0, ORIGIN)
    plan = sweep_plan(grid, search_layers((3.0, 93.0), 45.0, 15.0, 90.0))
    todo = np.ones(len(plan.chunks), bool)
    far_north = Searcher("n", np.array([190.0, 380.0, 20.0]))
    south = [Searcher(i, np.array([12.0 + 9 * i, 12.0, 0.0])) for i in range(3)]
    shares = partition(plan, todo, [*south, far_north])
    north_y = np.mean([plan.chunks[c].a_enu_m[1] for c in shares["n"]])
    assert all(north_y > np.mean([plan.chunks[c].a_enu_m[1] for c in shares[i]]) for i in range(3))


def test_a_faster_vehicle_gets_more_work() -> None:
    grid = GridSpec((60, 60, 10), 2.0, ORIGIN)
    plan = sweep_plan(grid, search_layers((0.0, 0.0), 20.0, 5.0, 15.0))
    shares = partition(plan, np.ones(len(plan.chunks), bool),
                       [Searcher("slow", np.zeros(3), 2.0),
                        Searcher("fast", np.array([100.0, 100.0, 5.0]), 6.0)])
    work = {k: sum(plan.chunks[c].length_m for c in v) for k, v in shares.items()}
    assert work["fast"] > 2.0 * work["slow"]


def test_shared_coverage_skips_what_another_sensor_saw_and_a_lost_vehicle_is_reshared() -> None:
    grid = GridSpec((64, 64, 20), 3.0, ORIGIN)
    sensor = SensorModel(30.0)
    plan = sweep_plan(grid, search_layers((0.0, 30.0), 30.0, 10.0, 50.0))
    cov = CoverageMap(grid)
    assert chunks_to_do(plan, cov).all()
    # vehicle "b" flies its whole share (its sensor seen every 2 m along the sweep)
    a, b = Searcher("a", np.array([10.0, 10.0, 0.0])), Searcher("b", np.array([10.0, 180.0, 0.0]))
    sweeps = plan_sweeps(plan, cov, None, [a, b])
    wb = sweeps["b"]
    for p, q in itertools.pairwise(wb):
        for f in np.linspace(0, 1, max(2, int(np.linalg.norm(q - p) / 2.0))):
            cov.add_view(sensor, p + f * (q - p), 5.0)
    left = chunks_to_do(plan, cov)
    assert 0 < left.sum() < len(plan.chunks)
    # "a" is lost: "b" alone gets what is left, and nothing of what it saw
    again = partition(plan, left, [b])
    assert sorted(again["b"]) == list(np.flatnonzero(left))
    # seen before a new round's start counts as not seen
    assert chunks_to_do(plan, cov, since_s=6.0).all()


def test_known_obstacles_hold_no_work() -> None:
    grid = GridSpec((40, 40, 10), 2.0, ORIGIN)
    plan = sweep_plan(grid, search_layers((0.0, 0.0), 12.0, 4.0, 10.0))
    occ = np.zeros(grid.size_cells, bool)
    occ[:, :20, :] = True                            # the south half is one building
    todo = chunks_to_do(plan, CoverageMap(grid), occ)
    assert todo.any() and not todo.all()
    assert all(plan.chunks[k].box[1].start >= 15 for k in np.flatnonzero(todo))


def test_nothing_to_sweep_is_an_empty_sweep() -> None:
    grid = GridSpec((20, 20, 10), 2.0, ORIGIN)
    plan = sweep_plan(grid, search_layers((0.0, 0.0), 12.0, 4.0, 10.0))
    assert sweep_waypoints(plan, np.zeros(0, int), np.zeros(3)).shape == (0, 3)
    assert partition(plan, np.ones(len(plan.chunks), bool), []) == {}


def test_the_baseline_stripes_are_fixed_cover_everything_and_share_nothing() -> None:
    from uavnav.fleet.baseline import fixed_stripes, stripe_sweeps

    grid = GridSpec((64, 64, 20), 3.0, ORIGIN)
    lay = search_layers((0.0, 50.0), 30.0, 10.0, 50.0)
    plan = sweep_plan(grid, lay)
    stripes = fixed_stripes(plan, ["a", "b", "c"])
    got = np.sort(np.concatenate(list(stripes.values())))
    np.testing.assert_array_equal(got, np.arange(len(plan.chunks)))
    starts = {"a": np.zeros(3), "b": np.array([90.0, 90.0, 0.0]), "c": np.array([180.0, 180.0, 0.0])}
    sweeps = stripe_sweeps(plan, starts)
    moved = stripe_sweeps(plan, {k: p[::-1].copy() for k, p in starts.items()})
    for k in starts:                                 # the same stripe wherever the vehicle is
        assert {tuple(np.round(p, 6)) for p in sweeps[k]} == {tuple(np.round(p, 6)) for p in moved[k]}
    rng = np.random.default_rng(0)
    pts = np.column_stack([rng.uniform(-1.5, 190.5, 500), rng.uniform(-1.5, 190.5, 500),
                           rng.uniform(0.0, 50.0, 500)])
    assert covered_by(pts, list(sweeps.values())).max() <= 30.0 + 1e-6


def test_the_shared_search_re_shares_on_a_change_and_starts_a_new_round_when_done() -> None:
    from uavnav.fleet.search import SharedSearch

    grid = GridSpec((30, 30, 10), 2.0, ORIGIN)
    sensor = SensorModel(14.0)
    plan = sweep_plan(grid, search_layers((0.0, 0.0), 14.0, 5.0, 15.0))
    ss = SharedSearch(grid, plan)
    world = grid_world(grid)
    a, b = Searcher("a", np.zeros(3)), Searcher("b", np.array([58.0, 58.0, 0.0]))
    assert ss.needs_reshare(["a", "b"])
    both = ss.sweeps(0.0, [a, b])
    assert not ss.needs_reshare(["b", "a"]) and ss.needs_reshare(["b"])
    # "a" flies its share; "b" is then alone with what is left
    w = both["a"]
    for p, q in itertools.pairwise(w):
        for f in np.linspace(0, 1, 20):
            ss.observe(sensor.sense(world, p + f * (q - p), np.random.default_rng(0)))
    alone = ss.sweeps(10.0, [b])
    assert 0 < len(alone["b"]) < len(plan.chunks) * 2 and ss.rounds == 1
    # "b" flies that too: the round is done, the next one has everything to do again
    for p, q in itertools.pairwise(alone["b"]):
        for f in np.linspace(0, 1, 20):
            ss.observe(sensor.sense(world, p + f * (q - p), np.random.default_rng(0)))
    assert not ss.to_do().any()
    again = ss.sweeps(20.0, [b])
    assert ss.rounds == 2 and ss.to_do().all() and len(again["b"]) > len(alone["b"])



def grid_world(grid: GridSpec):
    """An empty world on the grid."""
    from uavnav.world.scenario import Scenario, UavSpec

    return Scenario(name="empty", grid=grid, uav=UavSpec((1, 1, 1))).build_world()


def test_a_fleet_of_one_on_map5_passes_within_reach_of_every_place_t2_goes() -> None:
    s = load_scenario("map5")
    world = s.build_world()
    t2 = next(t for t in world.targets if t.kind == "moving")
    places = np.array([t2.position_enu_m(float(t)) for t in range(0, 600, 2)])
    assert places[:, 2].max() > 12.0 + 24.0           # above what a 12 m sweep with 24 m reaches
    u = s.uav
    sweep = plan_sweeps(scenario_sweep_plan(s), CoverageMap(s.grid), None,
                        [Searcher(0, s.grid.cell_to_enu(u.start_cell))])[0]
    assert covered_by(places, [sweep]).max() <= u.sensor_radius_m
    one_layer = lawnmower(s.grid, u.takeoff_alt_m, u.sensor_radius_m)
    assert covered_by(places, [one_layer]).max() > u.sensor_radius_m


def test_a_repeat_sweep_starts_where_it_looked_longest_ago() -> None:
    from uavnav.fleet.coverage import chunk_seen_s

    grid = GridSpec((60, 60, 10), 2.0, ORIGIN)
    plan = sweep_plan(grid, search_layers((0.0, 0.0), 14.0, 5.0, 15.0))
    cov = CoverageMap(grid)
    south = np.zeros(grid.size_cells, bool)
    south[:, :30] = True
    cov.last_seen_s[south] = 10.0                  # the south seen long ago, the north just now
    cov.last_seen_s[~south] = 100.0
    seen = chunk_seen_s(plan, cov)
    here = np.array([60.0, 115.0, 5.0])             # in the north
    ids = np.arange(len(plan.chunks))
    stale = sweep_waypoints(plan, ids, here, seen)
    near = sweep_waypoints(plan, ids, here)
    assert stale[0][1] < 60.0 < near[0][1]          # south first, where the nearest rule starts north
    # first round (mostly never seen): the nearest end, as without ages
    fresh = chunk_seen_s(plan, CoverageMap(grid))
    np.testing.assert_allclose(sweep_waypoints(plan, ids, here, fresh), near)


def test_a_vehicle_without_a_share_starts_the_next_round_early() -> None:
    from uavnav.fleet.search import SharedSearch

    grid = GridSpec((40, 40, 10), 2.0, ORIGIN)
    plan = sweep_plan(grid, search_layers((0.0, 0.0), 14.0, 5.0, 15.0))
    ss = SharedSearch(grid, plan)
    ss.coverage.last_seen_s[:] = 50.0
    last = plan.chunks[0]
    ss.coverage.last_seen_s[last.box] = -np.inf               # one chunk of the round left
    a, b = Searcher("a", last.a_enu_m.copy()), Searcher("b", np.array([70.0, 70.0, 5.0]))
    got = ss.sweeps(60.0, [a, b])
    assert len(got["a"]) == 2 and len(got["b"]) > 2            # b sweeps ahead instead of waiting
    assert ss.early_start_s == 60.0 and ss.rounds == 1
    ss.coverage.last_seen_s[last.box] = 70.0                   # a finishes the round
    ss.sweeps(71.0, [a, b])
    assert ss.rounds == 2 and ss.round_start_s == 60.0 and ss.early_start_s is None
