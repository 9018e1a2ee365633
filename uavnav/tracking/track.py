"""The tracker's own record of one track (mutable, owned by the tracker; the outside sees snapshots)."""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass, field

from uavnav.tracking.models.filters import MotionFilter
from uavnav.tracking.types import TrackSnapshot, TrackStatus


@dataclass
class TrackRecord:
    """One track: its filter, life-cycle status and hit/miss history."""

    track_id: int
    filter: MotionFilter
    status: TrackStatus
    born_s: float
    last_update_s: float
    hits: int = 1
    misses: int = 0                 # consecutive scans in view without an associated detection
    scans: int = 1                  # scans since birth (for M-of-N)
    reacquisitions: int = 0
    history: deque[bool] = field(default_factory=lambda: deque([True], maxlen=64))

    def snapshot(self) -> TrackSnapshot:
        pos, vel, cov = self.filter.estimate()
        for a in (pos, vel, cov):
            a.setflags(write=False)
        return TrackSnapshot(self.track_id, self.status, self.filter.time_s, pos, vel, cov, self.hits,
                             self.misses, self.last_update_s, self.reacquisitions)
