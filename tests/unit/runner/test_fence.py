"""The autopilot's fence (runner.fence): what is fenced off and how high the ceiling is."""

from __future__ import annotations

import numpy as np

from uavnav.geo import GeoOrigin
from uavnav.runner.fence import plan_fence
from uavnav.world.grid import GridSpec
from uavnav.world.obstacles import CuboidSpec

ORIGIN = GeoOrigin(47.397742, 8.545594, 488.0)
GRID = GridSpec((32, 32, 16), 3.0, ORIGIN)


def _enu(poly) -> np.ndarray:
    return np.array([ORIGIN.to_enu(np.array([lat, lon, ORIGIN.alt_m]))[:2] for lat, lon in poly.vertices_deg])


def test_the_grid_is_fenced_in_and_only_ground_obstacles_the_run_never_overflies_are_fenced_off() -> None:
    tall = CuboidSpec((10, 10, 0), (4, 4, 14))      # 40.5 m high
    low = CuboidSpec((20, 20, 0), (2, 2, 4))        # 10.5 m: flown over at 21 m
    hanging = CuboidSpec((5, 20, 6), (2, 2, 9))     # not on the ground: flown under
    plan = plan_fence(GRID, ORIGIN, [tall, low, hanging], max_alt_m=21.0, margin_m=1.5)
    inclusion, *exclusions = plan.polygons
    assert inclusion.inclusion and plan.excluded == 1 and len(exclusions) == 1
    # the inclusion polygon is outside every cell of the grid; the exclusion round the tall block grown
    # by the margin
    e = _enu(inclusion)
    assert e.min() < -1.5 and e.max() > 32 * 3.0 - 1.5
    x = _enu(exclusions[0])
    assert not exclusions[0].inclusion
    np.testing.assert_allclose(x.min(0), [10 * 3.0 - 1.5 - 1.5] * 2, atol=0.01)
    np.testing.assert_allclose(x.max(0), [14 * 3.0 - 1.5 + 1.5] * 2, atol=0.01)
    assert 21.0 < plan.ceiling_m <= 21.0 + 1.5 + 5.0


def test_the_ceiling_lets_the_vehicles_own_return_fly_and_nothing_it_overflies_is_fenced_off() -> None:
    tall = CuboidSpec((10, 10, 0), (4, 4, 14))      # 40.5 m: below a 60 m RTL
    plan = plan_fence(GRID, ORIGIN, [tall], max_alt_m=21.0, margin_m=1.5, rtl_alt_m=60.0)
    assert plan.excluded == 0 and plan.ceiling_m >= 60.0 + 5.0
    assert plan.params("px4")[0] == ("GF_MAX_VER_DIST", plan.ceiling_m, False)
    assert [p[0] for p in plan.params("ardupilot")] == ["FENCE_TYPE", "FENCE_ALT_MAX", "FENCE_ACTION",
                                                        "FENCE_ENABLE"]
