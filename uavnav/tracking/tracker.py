"""The multi-target tracker: predict → gate → associate → update → initiate → review, once per scan.

Components are passed in (Stone Soup's split): a :class:`FilterFactory` for each new track, a
:class:`Gater`, an :class:`Associator`, an :class:`Initiator` and a :class:`Deleter`. Association runs in
two passes so established tracks get first claim on the detections: first CONFIRMED and LOST tracks
(a LOST track that is claimed is re-acquired under its old id), then TENTATIVE tracks take what is left,
and what is still left starts new tentative tracks.

A scan in which a track's predicted position is outside the sensor's view is not a miss: ``in_view``
(a predicate on ENU positions) tells the tracker what the sensor could have seen.

Several sensors (a fleet's vehicles) feed one tracker through :meth:`Tracker.fuse` (centralised
fusion): each :class:`SensorScan` carries its own sensor position, time and view, and the scans are
taken in time order, one after the other (sequential updates: two sensors seeing one target at the
same time update its one track twice). A scan leaves the tracks outside its view alone altogether
(no miss, and for a tentative track no scan of its M-of-N window either), so one vehicle's looks
elsewhere never count against another's tracks.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence

import numpy as np

from uavnav.errors import TrackingError
from uavnav.tracking.association import Associator, GlobalNearestNeighbour, gnn_cost
from uavnav.tracking.deletion import Deleter, MissAndCovarianceDeleter
from uavnav.tracking.gating import ChiSquareGate, Gater
from uavnav.tracking.initiation import Initiator, MofNInitiator
from uavnav.tracking.models.filters import IMMFilterFactory
from uavnav.tracking.track import TrackRecord
from uavnav.tracking.types import Detection, SensorScan, TrackSnapshot, TrackStatus

InView = Callable[[np.ndarray], bool]


class Tracker:
    """Multi-target tracker over scans of position detections."""

    def __init__(self, initiator: Initiator, *, gater: Gater | None = None,
                 associator: Associator | None = None, deleter: Deleter | None = None) -> None:
        self.initiator = initiator
        self.gater = gater or ChiSquareGate()
        self.associator = associator or GlobalNearestNeighbour()
        self.deleter = deleter or MissAndCovarianceDeleter()
        self._tracks: list[TrackRecord] = []
        self.time_s: float | None = None

    @classmethod
    def default(cls, sigma_m: float, *, m: int = 3, n: int = 5, lost_after_misses: int = 3,
                lost_timeout_s: float = 120.0, max_pos_std_m: float = 60.0,
                gate_prob: float = 0.999) -> Tracker:
        """IMM filters, a 0.999 chi-square gate, GNN, 3-of-5 initiation, lose after 3 misses in view."""
        if not sigma_m > 0:
            raise TrackingError(f"sensor noise sigma must be > 0 m, got {sigma_m!r}")
        return cls(MofNInitiator(IMMFilterFactory(sigma_m), m=m, n=n),
                   gater=ChiSquareGate(gate_prob),
                   deleter=MissAndCovarianceDeleter(lost_after_misses, lost_timeout_s, max_pos_std_m))

    # -- one scan ---------------------------------------------------------------------------------
    def step(self, time_s: float, detections: Sequence[Detection],
             in_view: InView | None = None) -> tuple[TrackSnapshot, ...]:
        """Process one scan taken at ``time_s``; return the live (not deleted) tracks."""
        self._scan(time_s, detections, in_view, skip_out_of_view=False)
        return self.tracks()

    def fuse(self, scans: Sequence[SensorScan]) -> tuple[TrackSnapshot, ...]:
        """Process the scans of several sensors in time order (see the module docstring); return the
        live tracks."""
        for sc in sorted(scans, key=lambda sc: sc.time_s):
            self._scan(sc.time_s, sc.detections, None if sc.view_radius_m is None else sc.in_view,
                       skip_out_of_view=True)
        return self.tracks()

    def _scan(self, time_s: float, detections: Sequence[Detection], in_view: InView | None, *,
              skip_out_of_view: bool) -> None:
        if self.time_s is not None and time_s < self.time_s - 1e-9:
            raise TrackingError(f"scan at {time_s} s is older than the last scan at {self.time_s} s")
        for det in detections:
            if abs(det.time_s - time_s) > 1e-6:
                raise TrackingError(f"detection at {det.time_s} s in a scan at {time_s} s")
        self.time_s = float(time_s)
        for tr in self._tracks:
            tr.filter.predict(time_s)
        z = np.array([d.pos_enu_m for d in detections], dtype=float).reshape(-1, 3)
        free = np.ones(len(z), dtype=bool)
        updated: set[int] = set()

        established = [t for t in self._tracks if t.status in (TrackStatus.CONFIRMED, TrackStatus.LOST)]
        tentative = [t for t in self._tracks if t.status is TrackStatus.TENTATIVE]
        for group in (established, tentative):
            idx = np.flatnonzero(free)
            if not group or idx.size == 0:
                continue
            d2, logdet = self.gater.distances([t.filter.innovation_model() for t in group], z[idx])
            for ti, dj in self.associator.associate(gnn_cost(d2, logdet)):
                tr, j = group[ti], int(idx[dj])
                tr.filter.update(z[j])
                free[j] = False
                updated.add(tr.track_id)
                self._record_hit(tr, time_s)

        for tr in self._tracks:
            if tr.track_id in updated:
                continue
            pos, _, _ = tr.filter.estimate()
            seen = in_view is None or in_view(pos)
            if skip_out_of_view and not seen:
                continue                        # another sensor's look elsewhere
            tr.scans += 1
            tr.history.append(False)
            if tr.status is TrackStatus.TENTATIVE or seen:
                tr.misses += 1

        for tr in self._tracks:
            tr.status = self.initiator.review(tr) if tr.status is TrackStatus.TENTATIVE \
                else self.deleter.review(tr, time_s)
        self._tracks = [t for t in self._tracks if t.status is not TrackStatus.DELETED]
        for j in np.flatnonzero(free):
            self._tracks.append(self.initiator.initiate(detections[int(j)]))

    @staticmethod
    def _record_hit(tr: TrackRecord, time_s: float) -> None:
        if tr.status is TrackStatus.LOST:
            tr.status = TrackStatus.CONFIRMED
            tr.reacquisitions += 1
        tr.hits += 1
        tr.scans += 1
        tr.misses = 0
        tr.last_update_s = time_s
        tr.history.append(True)

    # -- queries ----------------------------------------------------------------------------------
    def tracks(self, *statuses: TrackStatus) -> tuple[TrackSnapshot, ...]:
        """Snapshots of the live tracks, optionally only those with the given statuses."""
        return tuple(t.snapshot() for t in self._tracks if not statuses or t.status in statuses)

    def confirmed(self) -> tuple[TrackSnapshot, ...]:
        """CONFIRMED and LOST tracks: the targets the tracker believes in."""
        return self.tracks(TrackStatus.CONFIRMED, TrackStatus.LOST)

    def drop(self, track_id: int) -> bool:
        """Delete a track now (its target is known to be gone, e.g. caught); True if it was live."""
        n = len(self._tracks)
        self._tracks = [t for t in self._tracks if t.track_id != track_id]
        return len(self._tracks) < n

    def filter_of(self, track_id: int):  # -> MotionFilter
        """The live filter of a track (for prediction and intercepts); TrackingError if there is none."""
        for t in self._tracks:
            if t.track_id == track_id:
                return t.filter
        raise TrackingError(f"no live track with id {track_id}")
