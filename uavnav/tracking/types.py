"""Data passed between the tracker's stages: detections in, track snapshots out.

Frozen dataclasses only; the algorithms live in their own modules (Stone Soup's split of data types and
algorithms). Positions are ENU metres from the scenario origin, times seconds of world time.
"""

from __future__ import annotations

import enum
from dataclasses import dataclass, field

import numpy as np


def _vec3(value: object, name: str) -> np.ndarray:
    arr = np.asarray(value, dtype=float).reshape(-1)
    if arr.shape != (3,) or not np.all(np.isfinite(arr)):
        from uavnav.errors import TrackingError

        raise TrackingError(f"{name} must be 3 finite numbers (ENU metres), got {value!r}")
    arr.setflags(write=False)
    return arr


@dataclass(frozen=True)
class Detection:
    """One noisy position measurement of something the sensor saw at ``time_s``.

    ``source_id`` is ground truth for tests and metrics only (None for clutter or unknown); the tracker
    never reads it. ``sensor_pos_enu_m``: where the sensor that made it was (several vehicles' sensors
    feed one tracker, see :class:`SensorScan`); None when there is one sensor.
    """

    time_s: float
    pos_enu_m: np.ndarray
    source_id: str | None = field(default=None, compare=False)
    sensor_pos_enu_m: np.ndarray | None = field(default=None, compare=False)

    def __post_init__(self) -> None:
        object.__setattr__(self, "pos_enu_m", _vec3(self.pos_enu_m, "Detection.pos_enu_m"))
        if self.sensor_pos_enu_m is not None:
            object.__setattr__(self, "sensor_pos_enu_m", _vec3(self.sensor_pos_enu_m,
                                                               "Detection.sensor_pos_enu_m"))
        if not np.isfinite(self.time_s):
            from uavnav.errors import TrackingError

            raise TrackingError(f"Detection.time_s must be finite, got {self.time_s!r}")


@dataclass(frozen=True)
class SensorScan:
    """One look of one sensor: where it was at ``time_s``, what it detected, and how far it sees
    (``view_radius_m``; None: everything is in view). An empty ``detections`` is a look that saw
    nothing, which counts against the tracks in view."""

    time_s: float
    sensor_pos_enu_m: np.ndarray
    detections: tuple[Detection, ...] = ()
    view_radius_m: float | None = None

    def __post_init__(self) -> None:
        object.__setattr__(self, "sensor_pos_enu_m", _vec3(self.sensor_pos_enu_m,
                                                           "SensorScan.sensor_pos_enu_m"))
        object.__setattr__(self, "detections", tuple(self.detections))

    def in_view(self, pos_enu_m: np.ndarray) -> bool:
        if self.view_radius_m is None:
            return True
        d = np.asarray(pos_enu_m, dtype=float) - self.sensor_pos_enu_m
        return float(d @ d) <= self.view_radius_m**2


class TrackStatus(enum.Enum):
    """Life cycle of a track: TENTATIVE -> CONFIRMED <-> LOST -> DELETED."""

    TENTATIVE = "tentative"   # fewer than M hits in the first N scans so far
    CONFIRMED = "confirmed"   # updated recently
    LOST = "lost"             # coasting on prediction; re-acquired with the same id if it comes back
    DELETED = "deleted"


@dataclass(frozen=True)
class TrackSnapshot:
    """What the tracker believes about one track at ``time_s``."""

    track_id: int
    status: TrackStatus
    time_s: float
    pos_enu_m: np.ndarray
    vel_enu_m_s: np.ndarray
    pos_cov_m2: np.ndarray
    hits: int
    misses: int
    last_update_s: float
    reacquisitions: int = 0

    @property
    def pos_std_m(self) -> float:
        """Root of the largest eigenvalue of the position covariance (one-sigma radius, worst axis)."""
        return float(np.sqrt(np.max(np.linalg.eigvalsh(self.pos_cov_m2))))
