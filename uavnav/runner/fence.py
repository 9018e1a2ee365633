"""Defence in depth: a geofence on the autopilot for what the loop already keeps out of.

The loop keeps the vehicle inside the grid and out of every known obstacle's margin, but only while it
is talking to the vehicle. A fence makes the autopilot keep out by itself when the link is lost or the
loop dies: an inclusion polygon around the grid (a little outside it, so that no planned flight
breaches it), an exclusion polygon around every known obstacle that stands on the ground and rises above
the highest altitude the run flies (one the loop never flies over, so a breach is never legitimate),
and a ceiling. The fence goes up once, after take-off, and is verified by read-back like a mission;
then it is enabled with the autopilot's own parameters and action, which is to stop, not to return:

    ArduCopter: FENCE_TYPE = 1 | 4 (altitude maximum and polygons), FENCE_ALT_MAX, FENCE_ACTION = 4
                (brake, or land), FENCE_ENABLE = 1          (AC_Fence, libraries/AC_Fence/AC_Fence.cpp)
    PX4:        GF_ACTION = 2 (hold), GF_MAX_VER_DIST       (src/modules/navigator/geofence_params.c)

A parameter the vehicle does not answer leaves the fence uploaded but not enforced; the run goes on and
its events say so (docs/runner.md, "The safety monitor").
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from uavnav.geo import GeoOrigin
from uavnav.mission import FencePolygon
from uavnav.world.grid import GridSpec
from uavnav.world.obstacles import CuboidSpec

GRID_SLACK_M = 5.0      # the inclusion polygon this far outside the grid's cells


@dataclass(frozen=True)
class FencePlan:
    """The fence of a run: polygons (geodetic) and the ceiling above home."""

    polygons: tuple[FencePolygon, ...]
    ceiling_m: float
    excluded: int           # obstacles fenced off

    def params(self, flavour: str) -> list[tuple[str, float, bool]]:
        """(name, value, integer) to set, in order; the one that enables the fence last."""
        if flavour == "px4":
            return [ceiling_param(flavour, self.ceiling_m), ("GF_ACTION", 2, True)]
        return [("FENCE_TYPE", 1 | 4, True), ceiling_param(flavour, self.ceiling_m),
                ("FENCE_ACTION", 4, True), ("FENCE_ENABLE", 1, True)]


def ceiling_param(flavour: str, ceiling_m: float) -> tuple[str, float, bool]:
    """The parameter that sets the fence's ceiling above home."""
    return ("GF_MAX_VER_DIST" if flavour == "px4" else "FENCE_ALT_MAX", float(ceiling_m), False)


def _rect(origin: GeoOrigin, lo_enu_m: np.ndarray, hi_enu_m: np.ndarray, inclusion: bool) -> FencePolygon:
    corners = np.array([[lo_enu_m[0], lo_enu_m[1], 0.0], [hi_enu_m[0], lo_enu_m[1], 0.0],
                        [hi_enu_m[0], hi_enu_m[1], 0.0], [lo_enu_m[0], hi_enu_m[1], 0.0]])
    lla = origin.to_geodetic(corners)
    return FencePolygon(tuple((float(a), float(b)) for a, b, _ in lla), inclusion=inclusion)


def plan_fence(grid: GridSpec, origin: GeoOrigin, obstacles: tuple[CuboidSpec, ...] | list[CuboidSpec],
               *, max_alt_m: float, margin_m: float, rtl_alt_m: float = 0.0) -> FencePlan:
    """The fence for a run flying at most ``max_alt_m`` over ``grid``: see the module docstring.
    ``obstacles`` are the known ones (e.g. the scenario's FIO); each excluded footprint is grown by
    ``margin_m`` (the vehicle keeps that margin already, so the fence is never nearer than the loop).
    The vehicle's own RTL altitude ``rtl_alt_m`` is flown too (a failsafe's return): the ceiling is above
    it, and an obstacle it may overfly there is not fenced off."""
    max_alt_m = max(max_alt_m, rtl_alt_m)
    s = grid.cell_size_m
    top_m = (grid.size_cells[2] - 0.5) * s
    lo = np.array([-0.5 * s - GRID_SLACK_M] * 2)
    hi = np.asarray(grid.extent_m[:2], dtype=float) - 0.5 * s + GRID_SLACK_M
    polygons = [_rect(origin, lo, hi, inclusion=True)]
    for c in obstacles:
        if c.min_cell[2] > 0:
            continue                       # not standing on the ground: the vehicle may pass under it
        if (c.min_cell[2] + c.size_cells[2] - 0.5) * s < max_alt_m + margin_m:
            continue                       # the run may fly over it
        c_lo = (np.array(c.min_cell[:2], dtype=float) - 0.5) * s - margin_m
        c_hi = (np.array(c.min_cell[:2], dtype=float) + np.array(c.size_cells[:2]) - 0.5) * s + margin_m
        polygons.append(_rect(origin, c_lo, c_hi, inclusion=False))
    ceiling = max(min(max_alt_m + margin_m + GRID_SLACK_M, top_m + GRID_SLACK_M), rtl_alt_m + GRID_SLACK_M)
    return FencePlan(tuple(polygons), float(ceiling), len(polygons) - 1)
