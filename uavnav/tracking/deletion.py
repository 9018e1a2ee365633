"""Deletion of confirmed tracks, with a LOST (coasting) state in between so that a target which vanishes
and reappears is re-acquired under the same id.

A CONFIRMED track that misses ``lost_after_misses`` consecutive scans *while it is in the sensor's view*
becomes LOST: it keeps coasting on its motion model and stays in association, its gate widening with its
covariance. A LOST track is DELETED when it has not been updated for ``lost_timeout_s`` or when its
position uncertainty (largest one-sigma axis) exceeds ``max_pos_std_m``. A CONFIRMED track out of the
sensor's view gets no misses; it too is deleted after ``lost_timeout_s`` without an update. (The
covariance rule is not applied to CONFIRMED tracks: one long gap between scans — a slow planner at a
high simulator speed-up — swells a manoeuvre model's covariance without the target being lost.) At
that point a detection inside its gate says little about it being the same target (Stone Soup's
UpdateTimeDeleter and CovarianceBasedDeleter, combined).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol

import numpy as np

from uavnav.tracking.track import TrackRecord
from uavnav.tracking.types import TrackStatus


class Deleter(Protocol):
    """Moves confirmed tracks to LOST and LOST tracks to DELETED."""

    def review(self, track: TrackRecord, time_s: float) -> TrackStatus: ...


@dataclass(frozen=True)
class MissAndCovarianceDeleter:
    """Lose after misses in view; delete after a timeout or when the covariance has grown too large."""

    lost_after_misses: int = 3
    lost_timeout_s: float = 120.0
    max_pos_std_m: float = 60.0

    def review(self, track: TrackRecord, time_s: float) -> TrackStatus:
        status = track.status
        if status is TrackStatus.CONFIRMED and track.misses >= self.lost_after_misses:
            status = TrackStatus.LOST
        if status is TrackStatus.LOST:
            _, _, cov = track.filter.estimate()
            worst_std = float(np.sqrt(np.max(np.linalg.eigvalsh(cov))))
            if worst_std > self.max_pos_std_m:
                return TrackStatus.DELETED
        if time_s - track.last_update_s > self.lost_timeout_s:
            return TrackStatus.DELETED
        return status
