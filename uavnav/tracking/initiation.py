"""M-of-N track initiation with unique ids.

Every detection that no existing track claims starts a TENTATIVE track. It is CONFIRMED once it has been
updated in M of its first N scans (the first detection counts as one), and dropped as soon as it can no
longer reach M within N (Blackman & Popoli 1999, §3.4). Ids come from one counter per tracker and are
never reused, so an id names one target for the life of a run.
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass, field
from typing import Protocol

from uavnav.errors import TrackingError
from uavnav.tracking.models.filters import FilterFactory
from uavnav.tracking.track import TrackRecord
from uavnav.tracking.types import Detection, TrackStatus


class Initiator(Protocol):
    """Starts tentative tracks and decides when they are confirmed or dropped."""

    def initiate(self, detection: Detection) -> TrackRecord: ...

    def review(self, track: TrackRecord) -> TrackStatus: ...


@dataclass
class MofNInitiator:
    """Confirm after ``m`` hits within the first ``n`` scans."""

    filter_factory: FilterFactory
    m: int = 3
    n: int = 5
    _ids: itertools.count = field(default_factory=lambda: itertools.count(1), repr=False)

    def __post_init__(self) -> None:
        if not 1 <= self.m <= self.n:
            raise TrackingError(f"M-of-N initiation needs 1 <= M <= N, got M={self.m}, N={self.n}")

    def initiate(self, detection: Detection) -> TrackRecord:
        status = TrackStatus.CONFIRMED if self.m == 1 else TrackStatus.TENTATIVE
        return TrackRecord(next(self._ids), self.filter_factory(detection), status, detection.time_s,
                           detection.time_s)

    def review(self, track: TrackRecord) -> TrackStatus:
        if track.status is not TrackStatus.TENTATIVE:
            return track.status
        if track.hits >= self.m:
            return TrackStatus.CONFIRMED
        if track.hits + (self.n - track.scans) < self.m:   # cannot reach M in the remaining scans
            return TrackStatus.DELETED
        return TrackStatus.TENTATIVE
