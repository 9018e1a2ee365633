"""The same mission upload / download / clear through MAVSDK (the native mavsdk >= 4 binding, MissionRaw).

``--backend mavsdk`` in the CLI. MAVSDK 4 is a ctypes binding of the C++ library, not the old gRPC
MAVSDK-Python: ``from mavsdk.asyncio import Mavsdk, Configuration``, ``Mavsdk.add_any_connection(url)``,
``first_autopilot(timeout_s)``, and ``MissionRawAsync(system)`` whose items are MISSION_ITEM_INT fields.
This class runs its own event loop so callers stay synchronous like :class:`~uavnav.link.vehicle.Vehicle`;
verification uses the same ``compare_missions`` as the pymavlink path.
"""

from __future__ import annotations

import asyncio
import logging
import time
from collections.abc import Sequence
from dataclasses import replace
from typing import Any

from uavnav.errors import (
    LinkError,
    LinkTimeout,
    MissionError,
    MissionRejected,
    MissionVerifyError,
)
from uavnav.link import urls
from uavnav.link.connection import MAV
from uavnav.link.plan import PlanProgress, PlanUploadReport, plan_flavour
from uavnav.link.wire import MISSION_TYPE_NAMES
from uavnav.mission.items import (
    MISSION_TYPE_FENCE,
    MISSION_TYPE_MISSION,
    MISSION_TYPE_RALLY,
    MissionItem,
    from_message,
)
from uavnav.mission.mission import Flavour

log = logging.getLogger(__name__)


def mavsdk_url(url: str) -> str:
    """``url`` in pymavlink or MAVSDK spelling as MAVSDK takes it (``udpout:H:P`` → ``udpout://H:P``,
    ``tcp:H:P`` → ``tcpout://H:P``, ``/dev/ttyUSB0,57600`` → ``serial:///dev/ttyUSB0:57600``)."""
    return urls.mavsdk_url(url)


def _route_mavsdk_log() -> None:
    """MAVSDK's C++ log into Python logging (logger ``mavsdk``) instead of coloured lines on stdout,
    which would corrupt ``--json`` output."""
    from mavsdk import LogLevel, log_subscribe

    levels = {LogLevel.DEBUG: logging.DEBUG, LogLevel.INFO: logging.INFO, LogLevel.WARN: logging.WARNING,
              LogLevel.ERROR: logging.ERROR}
    mlog = logging.getLogger("mavsdk")

    def handler(level: Any, message: str, file: str | None, line: int) -> bool:
        mlog.log(levels.get(level, logging.INFO), "%s", message)
        return True

    log_subscribe(handler)


def _to_mavsdk(item: MissionItem) -> Any:
    from mavsdk.plugins.mission_raw import MissionItem as RawItem

    return RawItem(item.seq, item.frame, item.command, item.current, item.autocontinue, item.param1,
                   item.param2, item.param3, item.param4, item.x, item.y, item.z, item.mission_type)


def _from_mavsdk(raw: Any) -> MissionItem:
    return replace(from_message(raw), current=0)  # "current" is vehicle state, not content


def _translate(exc: Exception, what: str, url: str) -> Exception:
    """MAVSDK's MissionRawResult → our error tree (MAV_MISSION_RESULT where there is one)."""
    from mavsdk.plugins.mission_raw import MissionRawResult as R

    result = getattr(exc, "result", None)
    codes = {R.TOO_MANY_MISSION_ITEMS: MAV.MAV_MISSION_NO_SPACE, R.DENIED: MAV.MAV_MISSION_DENIED,
             R.BUSY: MAV.MAV_MISSION_DENIED, R.INVALID_SEQUENCE: MAV.MAV_MISSION_INVALID_SEQUENCE,
             R.UNSUPPORTED: MAV.MAV_MISSION_UNSUPPORTED,
             R.TRANSFER_CANCELLED: MAV.MAV_MISSION_OPERATION_CANCELLED, R.ERROR: MAV.MAV_MISSION_ERROR}
    name = getattr(result, "name", str(result))
    if result == R.TIMEOUT:
        return LinkTimeout(f"MAVSDK {what} on {url}: timeout")
    if result in codes:
        return MissionRejected(codes[result], None, f"MAVSDK {what} on {url} failed: {name}")
    return MissionError(f"MAVSDK {what} on {url} failed: {name}")


class MavsdkMissions:
    """Mission transfers through MAVSDK's MissionRaw, synchronous. Use :meth:`connect` and ``with``."""

    def __init__(self, url: str, loop: asyncio.AbstractEventLoop, mavsdk: Any, system: Any,
                 flavour: str | Flavour) -> None:
        self.url = url
        self._loop = loop
        self._mavsdk = mavsdk
        self._system = system
        self.flavour = plan_flavour(flavour)
        from mavsdk.asyncio.plugins.mission_raw import MissionRawAsync

        self._raw = MissionRawAsync(system)

    @classmethod
    def connect(cls, url: str, *, timeout_s: float = 10.0) -> MavsdkMissions:
        """Connect MAVSDK to ``url`` (pymavlink or MAVSDK syntax) and wait for the first autopilot."""
        from mavsdk.asyncio import ComponentType, Configuration, Mavsdk

        murl = mavsdk_url(url)
        _route_mavsdk_log()
        loop = asyncio.new_event_loop()
        mavsdk = Mavsdk(Configuration.create_with_component_type(ComponentType.GROUND_STATION))
        try:
            async def _connect() -> tuple[Any, str]:
                await mavsdk.add_any_connection(murl)
                system = await mavsdk.first_autopilot(timeout_s=timeout_s)
                if system is None:
                    raise LinkTimeout(f"MAVSDK found no autopilot on {murl} within {timeout_s:g} s; "
                                      f"{urls.no_answer_hint(murl)}")
                autopilot = await system.autopilot_type()
                name = str(getattr(autopilot, "name", autopilot)).upper()
                return system, Flavour.ARDUPILOT if "ARDU" in name else Flavour.PX4

            system, flavour = loop.run_until_complete(_connect())
        except LinkTimeout:
            mavsdk.destroy()
            loop.close()
            raise
        except Exception as exc:
            mavsdk.destroy()
            loop.close()
            raise LinkError(f"MAVSDK cannot connect to {murl}: {exc}") from exc
        log.info("MAVSDK connected to %s (%s)", murl, flavour)
        return cls(murl, loop, mavsdk, system, flavour)

    def close(self) -> None:
        if self._loop.is_closed():
            return
        self._raw = None
        self._mavsdk.destroy()
        self._loop.close()

    def __enter__(self) -> MavsdkMissions:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def _run(self, coro: Any, what: str) -> Any:
        try:
            return self._loop.run_until_complete(coro)
        except Exception as exc:
            if type(exc).__name__ == "MissionRawError":
                raise _translate(exc, what, self.url) from exc
            raise

    # ------------------------------------------------------------------ wire level
    def upload_items(self, items: Sequence[MissionItem], *, mission_type: int = MISSION_TYPE_MISSION) -> None:
        from uavnav.mission.validate import check_semantics

        check_semantics(items, source="upload")  # before the first byte: nothing unchecked on the wire
        # MAVSDK insists that exactly one item is marked current (CURRENT_INVALID otherwise): the first,
        # as QGroundControl does; the vehicle treats it as vehicle state, not content
        first_current = not any(it.current for it in items) or sum(1 for it in items if it.current) > 1
        raw = [_to_mavsdk(replace(it, mission_type=mission_type,
                                  current=int(i == 0) if first_current else it.current))
               for i, it in enumerate(items)]
        op = {MISSION_TYPE_MISSION: self._raw.upload_mission, MISSION_TYPE_FENCE: self._raw.upload_geofence,
              MISSION_TYPE_RALLY: self._raw.upload_rally_points}[mission_type]
        self._run(op(raw), f"{MISSION_TYPE_NAMES[mission_type]} upload")

    def download_items(self, mission_type: int = MISSION_TYPE_MISSION) -> list[MissionItem]:
        op = {MISSION_TYPE_MISSION: self._raw.download_mission,
              MISSION_TYPE_FENCE: self._raw.download_geofence,
              MISSION_TYPE_RALLY: self._raw.download_rallypoints}[mission_type]
        got = self._run(op(), f"{MISSION_TYPE_NAMES[mission_type]} download")
        return [_from_mavsdk(r) for r in got]

    def clear(self, mission_type: int = MISSION_TYPE_MISSION) -> None:
        if mission_type == MISSION_TYPE_MISSION:
            self._run(self._raw.clear_mission(), "mission clear")
        else:  # MissionRaw clears fence / rally by uploading an empty list
            self.upload_items([], mission_type=mission_type)

    # ------------------------------------------------------------------ whole plans
    def upload_mission(self, mission: Any, *, verify: bool = True, progress: PlanProgress | None = None,
                       mission_types: Sequence[int] | None = None) -> PlanUploadReport:
        """Upload a Mission (converted to the vehicle's flavour) and, unless ``verify=False``, read it back
        with MAVSDK and compare it as the pymavlink path does."""
        from uavnav.mission import compare_missions
        from uavnav.mission.mission import for_vehicle

        t0 = time.monotonic()
        mission = for_vehicle(mission, self.flavour)
        if mission_types is None:
            mission_types = [MISSION_TYPE_MISSION] + [t for t in (MISSION_TYPE_FENCE, MISSION_TYPE_RALLY)
                                                      if mission.items_of(t)]
        counts = {}
        for mtype in mission_types:
            items = list(mission.items_of(mtype))
            name = MISSION_TYPE_NAMES[mtype]
            counts[mtype] = len(items)
            if progress:
                progress(f"upload {name}", 0, len(items))
            self.upload_items(items, mission_type=mtype)
            if progress:
                progress(f"upload {name}", len(items), len(items))
            if verify:
                got = self.download_items(mtype)
                diffs = compare_missions(items, got, self.flavour, mission_type=mtype)
                if diffs:
                    shown = "; ".join(str(d) for d in diffs[:3])
                    raise MissionVerifyError(f"the {name} read back through MAVSDK differs from the one sent "
                                             f"({len(diffs)} differences: {shown})", diffs)
                if progress:
                    progress(f"verify {name}", len(items), len(items))
        return PlanUploadReport(counts, dict.fromkeys(counts, 0), verify, (), 1, time.monotonic() - t0,
                                self.flavour)

    def download_mission(self, *, mission_types: Sequence[int] = (MISSION_TYPE_MISSION,),
                         progress: PlanProgress | None = None) -> Any:
        from uavnav.mission import HomePosition, Mission

        lists: dict[int, tuple[MissionItem, ...]] = {}
        for mtype in mission_types:
            lists[mtype] = tuple(self.download_items(mtype))
            if progress:
                progress(f"download {MISSION_TYPE_NAMES[mtype]}", len(lists[mtype]), len(lists[mtype]))
        items = lists.get(MISSION_TYPE_MISSION, ())
        home = None
        if self.flavour.reserves_home and items:
            home = HomePosition(items[0].lat_deg, items[0].lon_deg, items[0].z)
        return Mission(items=items, flavour=self.flavour, home=home,
                       fence_items=lists.get(MISSION_TYPE_FENCE, ()),
                       rally_items=lists.get(MISSION_TYPE_RALLY, ()))
