"""An independent check of the referee's safety figure: the closest approach to the static obstacles,
recomputed from the mock's own record of the true flight (``--record``) and the world's obstacles, with
nothing of the runner's geometry (geodetic to ENU with pymap3d, point-to-box distances written out
here), must agree with what report.json says.
"""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path

import numpy as np
import pymap3d
import pytest

from uavnav.runner.options import RunOptions
from uavnav.runner.session import run_session
from uavnav.world import load_scenario

pytestmark = pytest.mark.integration


def _boxes_m(world) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(lo, hi, appear_s): the corners in ENU metres of every static box (a cell i spans
    [(i - 1/2) s, (i + 1/2) s)) and the world time it is there from."""
    s = world.grid.cell_size_m
    fixed = list(world.fio) + list(world.fill_blocks)
    cubes = fixed + [c.cube for c in world.fro]
    appear = np.array([0.0] * len(fixed) + [c.appear_s for c in world.fro])
    lo = np.array([c.min_cell for c in cubes], dtype=float)
    size = np.array([c.size_cells for c in cubes], dtype=float)
    return (lo - 0.5) * s, (lo + size - 0.5) * s, appear


def test_the_referees_closest_approach_agrees_with_the_mocks_record(tmp_path: Path) -> None:
    sc = load_scenario("search_and_capture")
    # the cubes appear when their time comes, not postponed while the vehicle is near (that rule is the
    # world's, and the record does not say when it applied)
    fro = dataclasses.replace(sc.obstacles.fro, min_uav_distance_m=0.0)
    sc = dataclasses.replace(sc, time_budget_s=150.0, obstacles=dataclasses.replace(sc.obstacles, fro=fro))
    rec = tmp_path / "record.jsonl"
    out = run_session(sc, options=RunOptions(seed=11), out_dir=tmp_path, record=rec, picture=False)
    rep = out.report
    assert rep["status"] in ("completed", "time_budget_spent", "unsafe"), rep["message"]
    t_boot0 = rep["vehicle"]["time_boot_s_at_t0"]

    world = sc.build_world(11)
    o = sc.grid.origin
    lines = [json.loads(x) for x in rec.read_text().splitlines() if x.strip()]
    states = [r for r in lines if "lat_deg" in r and r["armed"] and r["alt_rel_m"] > 1.0]
    assert len(states) > 100
    t = np.array([r["t_s"] for r in states]) - t_boot0
    e, n, _ = pymap3d.geodetic2enu(np.array([r["lat_deg"] for r in states]),
                                   np.array([r["lon_deg"] for r in states]), o.alt_m, o.lat_deg,
                                   o.lon_deg, o.alt_m)
    pts = np.column_stack([e, n, [r["alt_rel_m"] for r in states]])
    keep = t <= rep["sim_time_s"]          # the referee judges until the run's end (the RTL after it is not)
    lo, hi, appear = _boxes_m(world)
    gap = np.maximum(np.maximum(lo[None] - pts[keep][:, None], pts[keep][:, None] - hi[None]), 0.0)
    dist = np.sqrt((gap**2).sum(-1))
    dist[appear[None] > t[keep][:, None]] = np.inf        # a box not there yet
    ours = float(dist.min())
    theirs = rep["totals"]["min_obstacle_distance_m"]
    # the record samples every 0.2 s of the true flight, the referee every report (0.1 s): within a
    # sample's flight of each other
    assert abs(ours - theirs) <= 0.3, (ours, theirs)
