"""The search pattern: a boustrophedon ("lawnmower") sweep over the area at the search altitude.

Lanes run east–west. For a range sensor of radius R flown at height h above the ground a target on the
ground is seen out to r = √(R² − h²) either side of the lane; lanes are ``2 · r · overlap`` apart (overlap
< 1 so that swaths overlap and a target near a swath edge is seen for several scans, as M-of-N
initiation needs). The first and last lanes are half a spacing in from the edges, and the lane ends are
in from the side edges by half of √(r² − (spacing/2)²), so that the corners are covered too.
"""

from __future__ import annotations

import math

import numpy as np

from uavnav.errors import ConfigError
from uavnav.world.grid import GridSpec


def swath_half_width_m(sensor_radius_m: float, height_m: float) -> float:
    """r = √(R² − h²): how far to the side a ground target is still in range."""
    if height_m >= sensor_radius_m:
        raise ConfigError(f"the sensor radius {sensor_radius_m} m does not reach the ground from the search "
                          f"altitude {height_m} m", field="uav.sensor_radius_m",
                          expected="a radius larger than uav.takeoff_alt_m")
    return math.sqrt(sensor_radius_m**2 - height_m**2)


def lawnmower(grid: GridSpec, alt_m: float, sensor_radius_m: float, *, overlap: float = 0.8,
              inset_m: float | None = None) -> np.ndarray:
    """Lane end points (N, 3) ENU metres at ``alt_m``, in flying order."""
    ext = grid.extent_m
    half = grid.cell_size_m / 2.0
    x_lo, y_lo = -half, -half
    x_hi, y_hi = ext[0] - half, ext[1] - half
    r = swath_half_width_m(sensor_radius_m, alt_m)
    spacing = 2.0 * r * overlap
    # lane ends in from the edges by at most what keeps the corners in range: √(a² + (spacing/2)²) ≤ r
    corner = math.sqrt(max(r**2 - (spacing / 2.0) ** 2, 0.0))
    inset = min(0.5 * corner, (x_hi - x_lo) / 2.0) if inset_m is None else inset_m
    n_lanes = max(1, math.ceil((y_hi - y_lo - 2 * min(spacing / 2, (y_hi - y_lo) / 2)) / spacing) + 1)
    ys = np.linspace(y_lo + min(spacing / 2, (y_hi - y_lo) / 2), y_hi - min(spacing / 2, (y_hi - y_lo) / 2),
                     n_lanes)
    pts = []
    for k, y in enumerate(ys):
        xs = (x_lo + inset, x_hi - inset)
        if k % 2:
            xs = xs[::-1]
        pts += [(xs[0], y, alt_m), (xs[1], y, alt_m)]
    return np.array(pts, dtype=float)
