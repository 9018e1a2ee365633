from __future__ import annotations

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from uavnav.geo import GeoOrigin
from uavnav.world.grid import GridSpec

origins = st.builds(GeoOrigin, st.floats(-80, 80), st.floats(-179.9, 179.9), st.floats(-100, 3000))
cells = st.tuples(st.integers(0, 2500), st.integers(0, 2500), st.integers(0, 300))


@settings(max_examples=60, deadline=None)
@given(origin=origins, cell=cells, cell_size=st.sampled_from([0.5, 1.0, 2.0, 3.0]))
def test_cell_enu_wgs84_round_trip_within_1_cm_at_5_km(origin, cell, cell_size) -> None:
    grid = GridSpec((2501, 2501, 301), cell_size, origin)
    enu = grid.cell_to_enu(np.array(cell))
    lla = grid.enu_to_lla(enu)
    back = grid.lla_to_enu(lla)
    assert np.linalg.norm(back - enu) <= 0.01
    assert tuple(grid.lla_to_cell(lla)) == cell
    assert tuple(grid.enu_to_cell(enu)) == cell


@settings(max_examples=60, deadline=None)
@given(origin=origins, e=st.floats(-5000, 5000), n=st.floats(-5000, 5000), u=st.floats(-200, 2000))
def test_enu_wgs84_round_trip_anywhere_within_5_km(origin, e, n, u) -> None:
    grid = GridSpec((8, 8, 8), 2.0, origin)
    enu = np.array([e, n, u])
    assert np.linalg.norm(grid.lla_to_enu(grid.enu_to_lla(enu)) - enu) <= 0.01


@settings(max_examples=100, deadline=None)
@given(p=st.tuples(*(st.floats(-0.49, 63.49) for _ in range(3))))
def test_a_point_maps_to_the_cell_whose_centre_is_nearest(p) -> None:
    grid = GridSpec((64, 64, 64), 2.0, GeoOrigin(47.0, 8.0, 400.0))
    enu = np.array(p) * 2.0
    c = grid.enu_to_cell(enu)
    assert grid.in_bounds(c)
    assert np.all(np.abs(grid.cell_to_enu(c) - enu) <= 1.0 + 1e-9)


def test_cell_zero_is_the_origin_and_axes_are_east_north_up() -> None:
    o = GeoOrigin(47.397742, 8.545594, 488.0)
    grid = GridSpec((64, 64, 64), 2.0, o)
    lat0, lon0, alt0 = grid.cell_to_lla(np.array([0, 0, 0]))
    assert (round(lat0, 9), round(lon0, 9), round(alt0, 6)) == (o.lat_deg, o.lon_deg, o.alt_m)
    lat_e, lon_e, _ = grid.cell_to_lla(np.array([10, 0, 0]))
    lat_n, lon_n, _ = grid.cell_to_lla(np.array([0, 10, 0]))
    _, _, alt_u = grid.cell_to_lla(np.array([0, 0, 10]))
    assert lon_e > lon0 and abs(lat_e - lat0) < 1e-6
    assert lat_n > lat0 and abs(lon_n - lon0) < 1e-9
    assert abs(alt_u - (alt0 + 20.0)) < 1e-3
    assert not grid.in_bounds(np.array([64, 0, 0])) and not grid.in_bounds(np.array([0, -1, 0]))
