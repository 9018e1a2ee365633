"""Whole plans over the link: upload every item list a :class:`~uavnav.mission.Mission` has, verify it
(by read-back, or on PX4 by its plan id), download into a Mission.

Layering: this module sits above the wire-level :class:`~uavnav.link.client.MissionClient` and is the
link module that uses uavnav.mission's plan-level API (flavour conversion, ``compare_missions``);
uavnav.mission never imports uavnav.link.
"""

from __future__ import annotations

import hashlib
import logging
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, replace

from uavnav.errors import LinkTimeout, MissionRejected, MissionVerifyError
from uavnav.link.client import MissionClient
from uavnav.link.connection import MAV
from uavnav.link.wire import MISSION_TYPE_NAMES, ProgressCallback, px4_plan_id
from uavnav.mission.compare import compare_missions
from uavnav.mission.items import MISSION_TYPE_FENCE, MISSION_TYPE_MISSION, MISSION_TYPE_RALLY, MissionItem
from uavnav.mission.mission import Flavour, HomePosition, Mission, for_vehicle

log = logging.getLogger(__name__)


PlanProgress = Callable[[str, int, int], None]
"""``progress(phase, done, total)``, phase e.g. ``"upload mission"``, ``"verify fence"``."""


@dataclass(frozen=True)
class PlanUploadReport:
    """What ``upload_mission`` did. ``verified``: read back and found equal, or (``by_plan_id``) the
    vehicle's plan id proved it holds the items sent, or the upload was skipped because the vehicle's
    plan id showed it already holds this plan."""

    counts: dict[int, int]          # mission_type -> items uploaded
    opaque_ids: dict[int, int]      # mission_type -> the vehicle's plan id (0: not reported)
    verified: bool
    skipped: tuple[int, ...]        # mission types not uploaded: the vehicle already held them
    rounds: int                     # upload rounds (1 unless a read-back differed)
    elapsed_s: float
    flavour: Flavour
    by_plan_id: tuple[int, ...] = ()  # mission types verified by PX4's plan id instead of a read-back


def _phase(progress: PlanProgress | None, phase: str) -> ProgressCallback | None:
    if progress is None:
        return None
    return lambda done, total: progress(phase, done, total)


def _fingerprint(items: Sequence[MissionItem]) -> str:
    return hashlib.sha256(repr(tuple(items)).encode()).hexdigest()


def plan_flavour(identity_flavour: str) -> Flavour:
    """The mission-file flavour for a vehicle: ArduPilot keeps home at seq 0, everything else (PX4,
    generic MAVLink) does not."""
    return Flavour.ARDUPILOT if identity_flavour == Flavour.ARDUPILOT else Flavour.PX4


class PlanTransfer:
    """Whole :class:`~uavnav.mission.Mission` plans over a :class:`MissionClient`: upload every item list
    the plan has, verify by read-back (``compare_missions``, with the flavour's known normalisations),
    download into a Mission. Never reports success for a plan the vehicle does not hold."""

    def __init__(self, client: MissionClient, flavour: str | Flavour, *,
                 home: Callable[[], HomePosition | None] | None = None) -> None:
        self.client = client
        self.flavour = plan_flavour(flavour)
        self._home = home or (lambda: None)
        self._held: dict[int, tuple[str, int]] = {}  # mission_type -> (fingerprint, opaque_id) we uploaded

    def _for_vehicle(self, mission: Mission) -> Mission:
        if mission.flavour is not self.flavour:
            log.info("converting a %s plan to %s numbering", mission.flavour, self.flavour)
        return for_vehicle(mission, self.flavour,
                           default_home=None if mission.flavour is self.flavour else self._home())

    def upload_mission(self, mission: Mission, *, verify: bool = True, progress: PlanProgress | None = None,
                       wait_ready_s: float = 0.0, skip_unchanged: bool = False,
                       mission_types: Sequence[int] | None = None, rounds: int = 2,
                       read_back: bool = False) -> PlanUploadReport:
        """Upload ``mission`` (its mission items, and its fence / rally items if it has any).

        With ``verify`` each list is checked: on a PX4 whose plan id proves it received exactly these
        items (:meth:`_proved_by_plan_id`), by that id; otherwise, or with ``read_back``, it is read back
        and compared. A difference triggers one more upload round, then :class:`MissionVerifyError`.
        ``skip_unchanged`` skips a list whose plan id (``opaque_id``) on the vehicle is the one it
        reported when we uploaded these same items.
        """
        t0 = time.monotonic()
        mission = self._for_vehicle(mission)
        if mission_types is None:
            mission_types = [MISSION_TYPE_MISSION] + [t for t in (MISSION_TYPE_FENCE, MISSION_TYPE_RALLY)
                                                      if mission.items_of(t)]
        counts, ids, skipped, by_plan_id = {}, {}, [], []
        round_no = 0
        for mtype in mission_types:
            items = list(mission.items_of(mtype))
            name = MISSION_TYPE_NAMES[mtype]
            fp = _fingerprint(items)
            counts[mtype] = len(items)
            if skip_unchanged and self._held.get(mtype, ("", 0))[0] == fp:
                _, opaque = self.client.plan_id(mtype)
                if opaque and opaque == self._held[mtype][1]:
                    log.info("vehicle already holds this %s (plan id %#x): not uploading", name, opaque)
                    skipped.append(mtype)
                    ids[mtype] = opaque
                    continue
            for round_no in range(1, rounds + 1):
                ack_missing = False
                try:
                    result = self.client.upload_items(items, mission_type=mtype,
                                                      progress=_phase(progress, f"upload {name}"),
                                                      wait_ready_s=wait_ready_s)
                    ids[mtype] = result.opaque_id
                except LinkTimeout as exc:
                    if not (verify and getattr(exc, "ack_missing", False)):
                        raise
                    log.warning("%s; checking by read-back", exc)
                    ack_missing = True
                if not verify:
                    break
                if not (read_back or ack_missing) and self._proved_by_plan_id(items, mtype, ids[mtype]):
                    by_plan_id.append(mtype)
                    if progress:
                        progress(f"verify {name}", len(items), len(items))
                    break
                try:
                    got = self.client.download_items(mtype, progress=_phase(progress, f"verify {name}"),
                                                     expect_count=len(items))
                except MissionRejected as exc:
                    if not ack_missing:
                        raise
                    # the vehicle is still in our upload (its ACK was not lost, it never finished):
                    # it refuses a download meanwhile; upload again
                    diffs = [f"read-back refused ({exc})"]
                else:
                    diffs = ([f"the vehicle reports {got.count} items, {len(items)} were sent"]
                             if got.count != len(items) else
                             compare_missions(items, list(got.items), self.flavour, mission_type=mtype))
                if not diffs:
                    ids.setdefault(mtype, got.opaque_id)
                    break
                shown = "; ".join(str(d) for d in diffs[:3]) + (" …" if len(diffs) > 3 else "")
                if round_no == rounds:
                    what = "after a lost final ACK " if ack_missing else ""
                    raise MissionVerifyError(
                        f"the {name} read back {what}from system {self.client.target_system} on "
                        f"{self.client.link_name} "
                        f"differs from the one sent ({len(diffs)} differences: {shown})", diffs)
                log.warning("%s read-back differs (%s); uploading again", name, shown)
            self._held[mtype] = (fp, ids.get(mtype, 0))
        return PlanUploadReport(counts, ids, verify, tuple(skipped), max(round_no, 1),
                                time.monotonic() - t0, self.flavour, tuple(by_plan_id))

    # PX4 answers an upload with MISSION_ACK(ACCEPTED, opaque_id = a CRC-32 of every item it received)
    # and reports that id for its plan in MISSION_COUNT (wire.px4_plan_id). An ACK whose id is the CRC of
    # what we sent, then a MISSION_COUNT with our count and the same id, say the vehicle's current plan
    # is the one made of exactly our items, in order: what a read-back would show, PX4's storage rules
    # applied to them (the same items are always stored alike). One round trip instead of one per item,
    # which on a lossy link is most of a verified upload's time (a PX4 download is one request at a
    # time, and aborts on a late copy of an old request). Anything else (no id, another id, another
    # count, no answer) falls back to the read-back.
    def _proved_by_plan_id(self, items: Sequence[MissionItem], mission_type: int, ack_id: int) -> bool:
        if self.flavour is not Flavour.PX4 or not items or ack_id != px4_plan_id(items):
            return False
        try:
            count, plan_id = self.client.plan_id(mission_type)
        except (LinkTimeout, MissionRejected) as exc:
            log.warning("%s; checking by read-back", exc)
            return False
        if (count, plan_id) != (len(items), ack_id):
            log.warning("the vehicle reports %d %s items with plan id %#x after accepting %d with %#x; "
                        "checking by read-back", count, MISSION_TYPE_NAMES[mission_type], plan_id,
                        len(items), ack_id)
            return False
        log.info("%s verified by the vehicle's plan id %#x (%d items)", MISSION_TYPE_NAMES[mission_type],
                 ack_id, count)
        return True

    def download_mission(self, *, mission_types: Sequence[int] = (MISSION_TYPE_MISSION,),
                         progress: PlanProgress | None = None, tolerate_unsupported: bool = True
                         ) -> Mission:
        """The vehicle's plan as a Mission (ArduPilot: seq 0 is its home, reported as ``home``)."""
        lists: dict[int, tuple[MissionItem, ...]] = {}
        for mtype in mission_types:
            name = MISSION_TYPE_NAMES[mtype]
            try:
                got = self.client.download_items(mtype, progress=_phase(progress, f"download {name}"))
            except MissionRejected as exc:
                if (tolerate_unsupported and mtype != MISSION_TYPE_MISSION
                        and exc.result == MAV.MAV_MISSION_UNSUPPORTED):
                    log.warning("vehicle does not support %s plans", name)
                    lists[mtype] = ()
                    continue
                raise
            lists[mtype] = tuple(replace(it, current=0) for it in got.items)
        items = lists.get(MISSION_TYPE_MISSION, ())
        home = None
        if self.flavour.reserves_home and items:
            h = items[0]
            home = HomePosition(h.lat_deg, h.lon_deg, h.z)
        return Mission(items=items, flavour=self.flavour, home=home,
                           fence_items=lists.get(MISSION_TYPE_FENCE, ()),
                           rally_items=lists.get(MISSION_TYPE_RALLY, ()))
