from __future__ import annotations

from pathlib import Path

import pytest

from uavnav.geo import GeoOrigin
from uavnav.world.grid import GridSpec
from uavnav.world.scenario import Scenario, UavSpec

ROOT = Path(__file__).resolve().parents[3]
MISSIONS = ROOT / "missions"
SHIPPED = sorted(MISSIONS.glob("*.toml"))


@pytest.fixture
def small_grid() -> GridSpec:
    return GridSpec((16, 16, 8), 2.0, GeoOrigin(47.397742, 8.545594, 488.0))


def small_scenario(**kw) -> Scenario:
    grid = kw.pop("grid", GridSpec((16, 16, 8), 2.0, GeoOrigin(47.397742, 8.545594, 488.0)))
    uav = kw.pop("uav", UavSpec(start_cell=(1, 1, 1), speed_m_s=8.0))
    return Scenario(name="small", grid=grid, uav=uav, **kw)
