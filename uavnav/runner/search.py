"""The search pattern: a boustrophedon ("lawnmower") sweep over the area, at each of the search layers.

Lanes run east–west. For a range sensor of radius R flown at height h above the ground a target on the
ground is seen out to r = √(R² − h²) either side of the lane; lanes are ``2 · r · overlap`` apart (overlap
< 1 so that swaths overlap and a target near a swath edge is seen for several scans, as M-of-N
initiation needs). The first and last lanes are half a spacing in from the edges, and the lane ends are
in from the side edges by half of √(r² − (spacing/2)²), so that the corners are covered too.

The search is 3D where the targets are: a sphere of radius R flown at height h sees the heights h ± Δ
out to √(R² − Δ²) to the side, so the heights the scenario's targets can take (:func:`target_heights_m`)
are covered by layers 2Δ apart, Δ = R/2, the lowest at the take-off altitude (:func:`search_layers_m`).
A target roaming the whole height of the grid is then found by one of the layers' sweeps, not only
if it comes down to the search altitude.
"""

from __future__ import annotations

import math

import numpy as np

from uavnav.errors import ConfigError
from uavnav.world.grid import GridSpec
from uavnav.world.targets import TargetSpec


def swath_half_width_m(sensor_radius_m: float, height_m: float) -> float:
    """r = √(R² − h²): how far to the side a ground target is still in range."""
    if height_m >= sensor_radius_m:
        raise ConfigError(f"the sensor radius {sensor_radius_m} m does not reach the ground from the search "
                          f"altitude {height_m} m", field="uav.sensor_radius_m",
                          expected="a radius larger than uav.takeoff_alt_m")
    return math.sqrt(sensor_radius_m**2 - height_m**2)


def target_heights_m(targets: tuple[TargetSpec, ...] | list[TargetSpec],
                     grid: GridSpec) -> tuple[float, float]:
    """(lowest, highest) height above the ground any of the targets can be at: the cells of static and
    time-varying targets (and their jumps), a moving target's waypoints or altitude band, and the
    grid's whole height for a walk or a drift with no band."""
    cs = grid.cell_size_m
    top = (grid.size_cells[2] - 1) * cs
    zs: list[float] = []
    for t in targets:
        zs.append(t.cell[2] * cs)
        zs += [j.cell[2] * cs for j in t.jumps]
        if t.kind != "moving":
            continue
        if t.motion == "waypoints":
            zs += [w[2] * cs for w in t.waypoints_cells]
        elif t.altitude_band_cells is not None:
            zs += [t.altitude_band_cells[0] * cs, t.altitude_band_cells[1] * cs]
        else:
            zs += [0.0, top]
    return (min(zs), max(zs)) if zs else (0.0, 0.0)


def search_layers_m(takeoff_alt_m: float, sensor_radius_m: float, heights_m: tuple[float, float],
                    ceiling_m: float) -> list[float]:
    """The search altitudes, lowest first (see the module docstring): the take-off altitude, then one
    layer per 2Δ of the target heights above what the layers below see; a last layer that would add
    less than Δ/2 is left out (its targets are still seen, nearer the lane), and a second layer is kept
    in any case (targets that climbed out of the first band)."""
    h, r = takeoff_alt_m, sensor_radius_m
    delta = r / 2.0
    layers = [h]
    covered = h + delta
    while covered < heights_m[1] and (heights_m[1] - covered > delta / 2.0 or len(layers) == 1):
        c = min(covered + delta, max(heights_m[1] - delta, covered), ceiling_m)
        if c <= layers[-1] + 1.0:
            break
        layers.append(c)
        covered = c + delta
    return layers


def lawnmower(grid: GridSpec, alt_m: float, sensor_radius_m: float, *, overlap: float = 0.8,
              inset_m: float | None = None, ground: bool = True) -> np.ndarray:
    """Lane end points (N, 3) ENU metres at ``alt_m``, in flying order. The ground layer's lanes are
    spaced for the ground (√(R² − h²) to the side; a sensor that cannot reach it is refused); a layer
    above (``ground=False``) below 0.9 R the same, higher for the heights h ± R/2 (√(R² − R²/4))."""
    ext = grid.extent_m
    half = grid.cell_size_m / 2.0
    x_lo, y_lo = -half, -half
    x_hi, y_hi = ext[0] - half, ext[1] - half
    r = swath_half_width_m(sensor_radius_m, alt_m if ground or alt_m < 0.9 * sensor_radius_m
                           else sensor_radius_m / 2)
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
