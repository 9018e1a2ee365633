"""The 3D grid: cell indices <-> ENU metres <-> WGS84.

Convention: integer cell index ``i`` is the cell *centre*, at ENU ``i * cell_size_m`` on each axis, so
cell (0, 0, 0) is centred on the geodetic origin and cell ``i`` spans ``[(i - 0.5), (i + 0.5)) *
cell_size_m``. Axis order is (east, north, up); z = 0 is the ground layer at the origin's altitude.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from uavnav.geo import GeoOrigin


@dataclass(frozen=True)
class GridSpec:
    """Shape, resolution and geodetic anchor of a grid."""

    size_cells: tuple[int, int, int]
    cell_size_m: float
    origin: GeoOrigin

    @property
    def shape(self) -> tuple[int, int, int]:
        return self.size_cells

    @property
    def n_cells(self) -> int:
        x, y, z = self.size_cells
        return x * y * z

    @property
    def extent_m(self) -> np.ndarray:
        """Size of the grid in metres along (E, N, U)."""
        return np.array(self.size_cells, dtype=float) * self.cell_size_m

    def cell_to_enu(self, cells: np.ndarray) -> np.ndarray:
        """Cell indices (..., 3) (int or fractional) -> ENU metres of the cell centre (..., 3)."""
        return np.asarray(cells, dtype=float) * self.cell_size_m

    def enu_to_cell(self, enu_m: np.ndarray) -> np.ndarray:
        """ENU metres (..., 3) -> index of the containing cell (..., 3) int (may lie outside the grid)."""
        return np.floor(np.asarray(enu_m, dtype=float) / self.cell_size_m + 0.5).astype(np.intp)

    def enu_to_fcell(self, enu_m: np.ndarray) -> np.ndarray:
        """ENU metres -> fractional cell coordinates (the inverse of :meth:`cell_to_enu`)."""
        return np.asarray(enu_m, dtype=float) / self.cell_size_m

    def cell_to_lla(self, cells: np.ndarray) -> np.ndarray:
        """Cell indices (..., 3) -> (lat_deg, lon_deg, alt_m) of the centre."""
        return self.origin.to_geodetic(self.cell_to_enu(cells))

    def lla_to_cell(self, lla: np.ndarray) -> np.ndarray:
        """(lat_deg, lon_deg, alt_m) (..., 3) -> containing cell index (..., 3) int."""
        return self.enu_to_cell(self.origin.to_enu(lla))

    def enu_to_lla(self, enu_m: np.ndarray) -> np.ndarray:
        return self.origin.to_geodetic(enu_m)

    def lla_to_enu(self, lla: np.ndarray) -> np.ndarray:
        return self.origin.to_enu(lla)

    def in_bounds(self, cells: np.ndarray) -> np.ndarray:
        """(..., 3) int -> (...,) bool: the cell lies inside the grid."""
        c = np.asarray(cells)
        return np.all((c >= 0) & (c < np.array(self.size_cells)), axis=-1)

    def enu_in_bounds(self, enu_m: np.ndarray) -> np.ndarray:
        """(..., 3) ENU metres -> (...,) bool: the point lies inside some cell of the grid."""
        return self.in_bounds(self.enu_to_cell(enu_m))

    def empty(self) -> np.ndarray:
        """An all-free occupancy array of this grid's shape."""
        return np.zeros(self.size_cells, dtype=bool)
