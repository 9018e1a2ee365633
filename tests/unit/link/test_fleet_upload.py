"""upload_missions runs every upload at once, with timeouts fitted to the transfers sharing a link, and
reports every failure by vehicle without hiding the uploads that succeeded."""

from __future__ import annotations

import threading
from dataclasses import dataclass, field
from typing import Any

import pytest

from uavnav.errors import FleetUploadError, MissionVerifyError
from uavnav.link.connection import VehicleIdentity
from uavnav.link.fleet import upload_missions
from uavnav.link.machine import TransferConfig


@dataclass
class FakeLink:
    url: str


@dataclass
class FakeClient:
    config: TransferConfig = field(default_factory=TransferConfig)


class FakeVehicle:
    """What upload_missions uses of a Vehicle; its upload waits until all have started (so they overlap)."""

    def __init__(self, sysid: int, link: FakeLink, started: threading.Barrier, fail: bool = False) -> None:
        self.identity = VehicleIdentity(sysid, 1, 3, 2)
        self.conn = link
        self.missions = FakeClient()
        self.started, self.fail = started, fail
        self.seen_floor_s: float | None = None

    def upload_mission(self, mission: Any, **kw: Any) -> str:
        self.seen_floor_s = self.missions.config.min_timeout_s
        self.started.wait(5)
        if self.fail:
            raise MissionVerifyError(f"system {self.identity.system_id}: read-back differs")
        return f"report {mission}"


def test_uploads_overlap_and_the_floor_grows_with_the_transfers_on_one_link() -> None:
    shared, own = FakeLink("udpin:127.0.0.1:14550"), FakeLink("udpout:127.0.0.1:5000")
    barrier = threading.Barrier(4)
    fleet = [FakeVehicle(k, shared, barrier) for k in (1, 2, 3)] + [FakeVehicle(1, own, barrier)]
    reports = upload_missions([(v, f"m{i}") for i, v in enumerate(fleet)])
    assert reports == ["report m0", "report m1", "report m2", "report m3"]
    floor = TransferConfig().min_timeout_s
    assert [v.seen_floor_s for v in fleet] == pytest.approx([3 * floor, 3 * floor, 3 * floor, floor])
    assert all(v.missions.config.min_timeout_s == floor for v in fleet)  # restored


def test_every_failure_is_named_and_the_successes_kept() -> None:
    link = FakeLink("udpin:127.0.0.1:14550")
    barrier = threading.Barrier(3)
    fleet = [FakeVehicle(1, link, barrier), FakeVehicle(2, link, barrier, fail=True),
             FakeVehicle(3, link, barrier, fail=True)]
    with pytest.raises(FleetUploadError) as info:
        upload_missions([(v, "m") for v in fleet])
    err = info.value
    assert sorted(err.errors) == ["system 2 on udpin:127.0.0.1:14550", "system 3 on udpin:127.0.0.1:14550"]
    assert list(err.reports) == ["system 1 on udpin:127.0.0.1:14550"]
    assert str(err).startswith("2 of 3 uploads failed: system 2 on udpin:127.0.0.1:14550: ")
