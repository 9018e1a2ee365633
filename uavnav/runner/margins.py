"""The safety margin against the known map: the planning map (known obstacles grown by the clearance,
the ground closed, a ceiling), whether newly seen cells block a path, where a target by a wall is aimed
at, and whether straight flight to it keeps the clearance.

The clearance is the scenario's safety margin plus the tracking allowance (how far the vehicle may stray
from a straight leg). Every check is against the *known* map (what the runner has seen), never the
world's truth (that is the referee's).
"""

from __future__ import annotations

import itertools
import math

import numpy as np

from uavnav.runner.geometry import (
    clearance_m,
    margin_cells,
    planning_occupancy,
    safe_point_near,
    segment_clearance_m,
    segments_distance_m,
)
from uavnav.runner.pathing import path_ahead
from uavnav.world.grid import GridSpec
from uavnav.world.sensing import KnownMap


class Margins:
    """The known map with the run's margins (see the module docstring)."""

    def __init__(self, known: KnownMap, grid: GridSpec, safety_margin_m: float,
                 tracking_allowance_m: float) -> None:
        self.known = known
        self.grid = grid
        self.safety_margin_m = safety_margin_m
        self.clear_m = safety_margin_m + tracking_allowance_m
        self._plan_occ: np.ndarray | None = None
        self._ceiling_cache: dict[int, np.ndarray] = {}

    def invalidate(self) -> None:
        """The known map changed: the planning map is built anew when next asked for."""
        self._plan_occ = None

    def planning_occ(self, ceiling_m: float | None = None) -> np.ndarray:
        """The known map grown by the clearance, and the ground's layer closed; with ``ceiling_m`` also
        everything above it closed.

        The ceiling keeps paths in the band where the sensor sees the ground: an optimizer left free in
        3D happily climbs over a building, and from 100 m up a 45 m sensor sees nothing.
        """
        if self._plan_occ is None:
            self._plan_occ = planning_occupancy(self.known.occupancy, self.clear_m, self.grid.cell_size_m)
            # the ground is an obstacle too: the lowest layer's cells are centred on it, and a path
            # through them flies at 0 m (the real PX4 touched down there mid-mission)
            self._plan_occ[:, :, :max(1, margin_cells(self.clear_m, self.grid.cell_size_m))] = True
            self._ceiling_cache = {}
        if ceiling_m is None:
            return self._plan_occ
        kz = int(np.clip(np.floor(ceiling_m / self.grid.cell_size_m + 0.5) + 1, 1, self.grid.size_cells[2]))
        occ = self._ceiling_cache.get(kz)
        if occ is None:
            occ = self._plan_occ.copy()
            occ[:, :, kz:] = True
            self._ceiling_cache = {kz: occ}
        return occ

    def new_cell_reach_m(self) -> float:
        """How near a newly occupied cell's centre must come to a path to block it: the safety margin
        plus half a cell diagonal."""
        return self.safety_margin_m + self.grid.cell_size_m * math.sqrt(3) / 2

    def near_new_cells(self, polyline_enu_m: np.ndarray, new_cells: np.ndarray | None) -> bool:
        """Does any newly occupied cell lie within :meth:`new_cell_reach_m` of the polyline?"""
        if new_cells is None or len(new_cells) == 0:
            return False
        centres = self.grid.cell_to_enu(new_cells)
        return bool((segments_distance_m(polyline_enu_m, centres) <= self.new_cell_reach_m()).any())

    def blocks_ahead(self, path_enu_m: np.ndarray, pos_enu_m: np.ndarray,
                     new_cells: np.ndarray | None) -> bool:
        """Does a newly occupied cell block the part of the path still ahead of ``pos``? Cells that were
        never near the path do not trigger a replan."""
        if new_cells is None or len(new_cells) == 0:
            return False
        return self.near_new_cells(path_ahead(path_enu_m, pos_enu_m), new_cells)

    def aim_point(self, goal_enu_m: np.ndarray, max_shift_m: float) -> np.ndarray | None:
        """Where to fly to catch a target at ``goal``: the goal itself when it lies outside the band, else
        the nearest point at the band's edge within ``max_shift_m`` (a target next to a wall is caught
        from the open side without entering the margin); None if there is none. The clearance first,
        then half the allowance, then the bare safety margin."""
        m = self.safety_margin_m
        for clear in (self.clear_m, 0.5 * (self.clear_m + m), m):
            aim = safe_point_near(self.known.occupancy, self.grid, goal_enu_m, clear, max_shift_m)
            if aim is not None:
                return aim
        return None

    def legs_keep_margin(self, polyline_enu_m: np.ndarray, tolerance_m: float = 0.1) -> bool:
        """Does every leg of the polyline keep the safety margin from known obstacles, or, for a leg that
        starts inside the margin, come no nearer than its start (it can only be left)? Sampled every
        0.5 m."""
        known = self.known.occupancy
        m = self.safety_margin_m
        pts = np.asarray(polyline_enu_m, dtype=float)
        for a, b in itertools.pairwise(pts):
            need = min(m, float(clearance_m(known, self.grid, a, m + 1.0)[0])) - tolerance_m
            if segment_clearance_m(known, self.grid, a, b, m + 1.0, step_m=0.5) < need:
                return False
        return True

    def straight_flight_is_clear(self, pos_enu_m: np.ndarray, stop_enu_m: np.ndarray,
                                 aim_enu_m: np.ndarray) -> bool:
        """The aim point keeps the clearance from known obstacles, and so do the line to it from the UAV,
        the line the UAV would brake along (to ``stop``: it cannot turn at once) and the line from that
        stop point to the aim point (sampled every 0.5 m)."""
        known = self.known.occupancy
        clear = self.clear_m
        if clearance_m(known, self.grid, aim_enu_m, clear)[0] < clear:
            return False
        return all(segment_clearance_m(known, self.grid, a, b, clear + 1.0, step_m=0.5) >= clear
                   for a, b in ((pos_enu_m, aim_enu_m), (pos_enu_m, stop_enu_m), (stop_enu_m, aim_enu_m)))
