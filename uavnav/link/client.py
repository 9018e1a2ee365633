"""The mission client: upload / download / clear / set current over one link, with whole-transfer retries.

Wire level: lists of :class:`~uavnav.mission.items.MissionItem`; whole plans are uavnav.link.plan's.
"""

from __future__ import annotations

import logging
import time
from collections.abc import Callable, Sequence
from typing import Any

from uavnav.errors import LinkTimeout, MissionRejected, VehicleNotReady
from uavnav.link.clear_current import ClearMachine, SetCurrentMachine
from uavnav.link.connection import MAV
from uavnav.link.download import DownloadMachine, DownloadResult
from uavnav.link.machine import Machine, RttEstimator, TransferConfig, drive
from uavnav.link.upload import UploadMachine, UploadResult
from uavnav.link.wire import OPERATION_CANCELLED, ProgressCallback
from uavnav.mission.items import MISSION_TYPE_MISSION, MissionItem
from uavnav.mission.mission import Flavour
from uavnav.mission.validate import check_semantics

log = logging.getLogger(__name__)


class MissionClient:
    """Mission upload / download / clear / set current over one link, with whole-transfer retries.

    Wire level: lists of :class:`MissionItem`. The round-trip estimate is shared by all transfers on the
    link, so a transfer's retransmit timeout starts from what the previous ones measured. Build it on a
    :class:`MavConnection` (``MissionClient(conn)``) or, for tests, on any ``send`` / ``run`` pair
    (``MissionClient.on(send, run, target_system=..., ...)``).
    """

    def __init__(self, conn: Any = None, config: TransferConfig | None = None, *,
                 clock: Callable[[], float] = time.monotonic, sleep: Callable[[float], None] = time.sleep
                 ) -> None:
        self.conn = conn
        self.config = config or TransferConfig()
        self.rtt = RttEstimator()
        self.clock = clock
        self.sleep = sleep
        self._send: Callable[[Any], None] | None = conn.send if conn is not None else None
        self._send_many: Callable[[list[Any]], None] | None = getattr(conn, "send_many", None)
        self._runner: Callable[[Machine], Any] | None = (
            (lambda m: drive(conn, m, clock=clock)) if conn is not None else None)
        self._ids: dict[str, Any] = {}
        # requests ahead of the answers only where the vehicle serves each one on its own (ArduPilot;
        # see DownloadMachine._request_window)
        identity = getattr(conn, "identity", None)
        self.windowed_downloads = identity is not None and identity.flavour is Flavour.ARDUPILOT
        # on a troubled link, uploads answer each request with a burst (UploadMachine._send_burst): only
        # where the source says an unexpected item is dropped and an expected one taken unrequested
        self.upload_bursts = self.windowed_downloads
        # how many requests a download keeps out ahead (see DownloadMachine._request_window): the
        # config's on a network link; on a serial radio at most 8, so a burst of answers does not
        # overrun the vehicle's transmit buffer (ArduPilot drops a message it has no room for)
        url = str(getattr(conn, "url", "") or "")
        network = url.startswith(("udp", "tcp"))
        self.download_window = (self.config.download_window if network or conn is None
                                else min(8, self.config.download_window))
        # the same for the items an upload sends ahead of the requests
        self.upload_pipeline = (self.config.pipeline if network or conn is None
                                else min(4, self.config.pipeline))

    @classmethod
    def on(cls, send: Callable[[Any], None], run: Callable[[Machine], Any], *, target_system: int,
           target_component: int, own_system: int = 255, own_component: int = 190,
           config: TransferConfig | None = None, clock: Callable[[], float] = time.monotonic,
           sleep: Callable[[float], None] = time.sleep, link_name: str = "the link",
           windowed_downloads: bool = False,
           send_many: Callable[[list[Any]], None] | None = None) -> MissionClient:
        client = cls(None, config, clock=clock, sleep=sleep)
        client._send, client._runner, client._send_many = send, run, send_many
        client.windowed_downloads = client.upload_bursts = windowed_downloads
        client._ids = {"target_system": target_system, "target_component": target_component,
                       "own_system": own_system, "own_component": own_component, "link_name": link_name}
        return client

    def _kw(self) -> dict[str, Any]:
        conn = self.conn
        ids = self._ids or {"target_system": conn.target_system, "target_component": conn.target_component,
                            "own_system": conn.source_system, "own_component": conn.source_component,
                            "link_name": conn.url}
        return {**ids, "config": self.config, "rtt": self.rtt, "send_many": self._send_many}

    @property
    def link_name(self) -> str:
        """The vehicle's link, as errors name it (its URL)."""
        return str(self._kw()["link_name"])

    @property
    def target_system(self) -> int:
        """The vehicle's MAVLink system id."""
        return int(self._kw()["target_system"])

    def _run(self, machine: Machine) -> Any:
        assert self._runner is not None
        return self._runner(machine)

    def _cancel(self, mission_type: int) -> None:
        kw = self._kw()
        assert self._send is not None
        self._send(MAV.MAVLink_mission_ack_message(kw["target_system"], kw["target_component"],
                                                   OPERATION_CANCELLED, mission_type))

    def upload_items(self, items: Sequence[MissionItem], *, mission_type: int = MISSION_TYPE_MISSION,
                     progress: ProgressCallback | None = None, wait_ready_s: float = 0.0,
                     attempts: int = 3, check: bool = True) -> UploadResult:
        """Upload ``items``; returns when the vehicle ACKs ACCEPTED, raises otherwise.

        A transfer lost to the link (LinkTimeout before the last item, or the vehicle's
        OPERATION_CANCELLED after its own timeout) is cancelled and started again; it gives up after
        ``attempts`` consecutive rounds that got no further than the best one before. The vehicle keeps
        its previous plan until an upload completes. ``wait_ready_s``: how long to keep retrying while
        the vehicle says it is not ready (no home yet). ``check=False`` skips uavnav.mission.validate's
        check_semantics (only to test what a vehicle itself refuses).
        """
        assert self._send is not None
        if check:  # before the first byte: nothing unchecked on the wire (False: to test a vehicle's checks)
            check_semantics(items, source="upload")
        ready_deadline = self.clock() + wait_ready_s
        best, idle_rounds = -2, 0
        while True:
            machine = UploadMachine(self._send, items, mission_type=mission_type, progress=progress,
                                    bursts=self.upload_bursts, checked=check, pipeline=self.upload_pipeline,
                                    **self._kw())
            try:
                return self._run(machine)
            except VehicleNotReady:
                if self.clock() >= ready_deadline:
                    raise
                log.info("vehicle not ready for a mission yet; asking again")
                self.sleep(min(1.0, max(0.0, ready_deadline - self.clock())))
                continue
            except LinkTimeout as exc:
                if getattr(exc, "ack_missing", False):
                    raise
                error: Exception = exc
                self._cancel(mission_type)
            except MissionRejected as exc:
                # the vehicle's own timeout (cancelled, or dropped and answering ERROR), or a stall after
                # INVALID_SEQUENCE: all the link's doing
                if (exc.result != OPERATION_CANCELLED and not getattr(exc, "stalled", False)
                        and not getattr(exc, "dropped", False)):
                    raise
                error = exc
            idle_rounds = 0 if machine.max_requested > best else idle_rounds + 1
            best = max(best, machine.max_requested)
            if idle_rounds >= attempts:
                raise error
            log.warning("upload interrupted at item %d of %d (%s); starting again", machine.max_requested,
                        len(items), error)

    def download_items(self, mission_type: int = MISSION_TYPE_MISSION, *,
                       progress: ProgressCallback | None = None, attempts: int = 3,
                       expect_count: int | None = None) -> DownloadResult:
        """All items of ``mission_type`` as the vehicle holds them (ArduPilot: seq 0 is its home).

        When a download times out it is started again; from a vehicle that serves any seq (ArduPilot) it
        continues where it stopped if the vehicle still reports the same plan (count and opaque id).
        PX4 aborts a download on a request that is neither the next seq nor the last one again, so from
        it (and any other) a download starts again at seq 0, at once when the vehicle says it aborted.
        It gives up after ``attempts`` consecutive rounds that got no further than the best one before
        (rounds the vehicle said it aborted after answering excepted), or after ``10 * attempts`` rounds.
        ``expect_count``: a read-back; a MISSION_COUNT other than this ends the download at once (the
        result has that ``count`` and no items).
        """
        assert self._send is not None
        resume: DownloadResult | None = None
        best, idle_rounds, stuck_rounds, rounds, pace_s = -1, 0, 0, 0, 0.0
        window, copies = self.download_window, 1
        while True:
            rounds += 1
            machine = DownloadMachine(self._send, mission_type=mission_type, progress=progress,
                                      windowed=self.windowed_downloads, pace_s=pace_s, resume=resume,
                                      window=window, copies=copies, expect_count=expect_count,
                                      **self._kw())
            try:
                return self._run(machine)
            except LinkTimeout as exc:
                # a link that lost requests keeps losing them; one whose stragglers made the vehicle
                # abort is asked one copy at a time (see DownloadMachine._ask_first_missing)
                partial = getattr(exc, "partial", None)
                reached = len(partial.items) if partial is not None else -1
                # an abort on a request out of turn (not a drop on the vehicle's timeout, which our
                # silence caused, not our stragglers)
                aborted = (getattr(exc, "aborted", False) and not machine.window_closed
                           and not getattr(exc, "timed_out", False))
                copies = 1 if aborted else machine.copies
                # a round the vehicle aborted after answering is the link's doing (a late duplicate),
                # not a dead link; nor is one a strict vehicle (PX4) stopped answering after it had
                # answered: it aborted and the link lost its word of it. Neither counts as idle, but the
                # rounds stay bounded. (Every round from such a vehicle starts again at seq 0, so how
                # far one got says little about the link.)
                answered = (getattr(exc, "aborted", False) or machine.strict) and reached > 0
                if machine.strict:
                    window = 1  # e.g. a loss inside a PX4 window: one item at a time from now on
                if aborted:
                    # slow down: let late copies arrive before the next
                    pace_s = min(self.config.item_timeout_s, max(2 * pace_s, 0.02))
                idle_rounds = 0 if reached > best or answered else idle_rounds + 1
                # the very seq the best round ended at, and no word of an abort: a vehicle that stops
                # there (a lossy link ends its rounds here and there). Two more such rounds and it ends,
                # about 9 s in all, whatever the count it announced
                stuck_rounds = stuck_rounds + 1 if reached == best and not getattr(exc, "aborted", False) \
                    else 0
                best = max(best, reached)
                if idle_rounds >= attempts or stuck_rounds >= 2 or rounds >= 10 * attempts:
                    raise
                if self.windowed_downloads and partial is not None:
                    resume = partial
                log.warning("download interrupted (%s); asking again", exc)
                self._cancel(mission_type)

    def plan_id(self, mission_type: int = MISSION_TYPE_MISSION) -> tuple[int, int]:
        """(count, opaque_id) the vehicle reports for its current plan, without downloading it."""
        assert self._send is not None
        result = self._run(DownloadMachine(self._send, mission_type=mission_type, count_only=True,
                                           **self._kw()))
        return result.count, result.opaque_id

    def clear(self, mission_type: int = MISSION_TYPE_MISSION) -> None:
        """MISSION_CLEAR_ALL for ``mission_type`` (255: all types)."""
        assert self._send is not None
        self._run(ClearMachine(self._send, mission_type=mission_type, **self._kw()))

    def set_current(self, seq: int, *, reset_jumps: bool = False) -> bool:
        """Make ``seq`` the current mission item; True when the legacy MISSION_SET_CURRENT was needed."""
        assert self._send is not None
        machine = SetCurrentMachine(self._send, seq, reset_jumps=reset_jumps, **self._kw())
        self._run(machine)
        return machine.used_legacy
