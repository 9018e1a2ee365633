"""Geodesy at the mission boundary: ENU metres <-> WGS84 through pymap3d.

Inside uavnav everything is ENU metres from a scenario's geodetic origin; only missions and the link
speak latitude/longitude. Altitudes here are ellipsoidal/AMSL metres as given by the origin.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pymap3d


@dataclass(frozen=True)
class GeoOrigin:
    """The geodetic point that is ENU (0, 0, 0)."""

    lat_deg: float
    lon_deg: float
    alt_m: float = 0.0

    def to_geodetic(self, enu_m: np.ndarray) -> np.ndarray:
        """ENU metres (..., 3) -> (lat_deg, lon_deg, alt_m) (..., 3)."""
        enu = np.asarray(enu_m, dtype=float)
        lat, lon, alt = pymap3d.enu2geodetic(enu[..., 0], enu[..., 1], enu[..., 2],
                                             self.lat_deg, self.lon_deg, self.alt_m)
        return np.stack([np.asarray(lat), np.asarray(lon), np.asarray(alt)], axis=-1)

    def to_enu(self, lla: np.ndarray) -> np.ndarray:
        """(lat_deg, lon_deg, alt_m) (..., 3) -> ENU metres (..., 3)."""
        g = np.asarray(lla, dtype=float)
        e, n, u = pymap3d.geodetic2enu(g[..., 0], g[..., 1], g[..., 2],
                                       self.lat_deg, self.lon_deg, self.alt_m)
        return np.stack([np.asarray(e), np.asarray(n), np.asarray(u)], axis=-1)
