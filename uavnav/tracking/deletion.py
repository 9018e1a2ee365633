"""Deletion of confirmed tracks, with a LOST (coasting) state in between so that a target which vanishes
and reappears is re-acquired under the same id.

A CONFIRMED track that misses ``lost_after_misses`` consecutive scans *while it is in the sensor's view*
becomes LOST: it keeps coasting on its motion model and stays in association, its gate widening with its
covariance. A LOST track is DELETED when it has not been updated for ``lost_timeout_s`` or when its
position uncertainty (largest one-sigma axis) exceeds ``max_pos_std_m``; the covariance rule also ends a
CONFIRMED track that has coasted out of view for too long — at that point a detection
inside its gate says little about it being the same target (Stone Soup's UpdateTimeDeleter and
CovarianceBasedDeleter, combined).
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
        if status in (TrackStatus.CONFIRMED, TrackStatus.LOST):
            _, _, cov = track.filter.estimate()
            worst_std = float(np.sqrt(np.max(np.linalg.eigvalsh(cov))))
            if worst_std > self.max_pos_std_m:
                return TrackStatus.DELETED
        if status is TrackStatus.LOST and time_s - track.last_update_s > self.lost_timeout_s:
            return TrackStatus.DELETED
        return status
