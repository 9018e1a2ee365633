"""Both backends leave the same mission on the vehicle: MAVSDK uploads, pymavlink reads back, and the
other way round, both flavours, with fence and rally points."""

from __future__ import annotations

import pytest

from tests.integration.link_helpers import fence_and_rally, mission_of
from uavnav.errors import MissionRejected
from uavnav.link.mavsdk_backend import MavsdkMissions, mavsdk_url
from uavnav.link.vehicle import Vehicle
from uavnav.mission import compare_missions

pytestmark = [pytest.mark.integration, pytest.mark.timeout(120)]


@pytest.fixture(params=["px4", "ardupilot"])
def mock(request, sitl_mock):
    return sitl_mock(flavor=request.param, speedup=10, capacity=1000, gps_delay_s=0.2)


def _equal(flavour: str, sent, got) -> None:
    for t in (0, 1, 2):
        assert compare_missions(sent, got, flavour, mission_type=t) == [], t


def test_mavsdk_upload_reads_back_the_same_with_pymavlink(mock) -> None:
    with Vehicle.connect(mock.gcs_url) as vehicle:
        vehicle.wait_ready(20)
        mission = fence_and_rally(mission_of(150, vehicle.flavour))
        with MavsdkMissions.connect(mock.gcs_url) as ms:
            assert ms.flavour == vehicle.flavour
            report = ms.upload_mission(mission)
            assert report.verified
        _equal(vehicle.flavour, mission, vehicle.download_mission(mission_types=(0, 1, 2)))


def test_pymavlink_upload_reads_back_the_same_with_mavsdk(mock) -> None:
    with Vehicle.connect(mock.gcs_url) as vehicle:
        vehicle.wait_ready(20)
        mission = fence_and_rally(mission_of(150, vehicle.flavour))
        vehicle.upload_mission(mission)
    with MavsdkMissions.connect(mock.gcs_url) as ms:
        _equal(ms.flavour, mission, ms.download_mission(mission_types=(0, 1, 2)))
        ms.clear(0)
        assert ms.download_mission().nav_items == ()


def test_mavsdk_refusal_is_translated(sitl_mock) -> None:
    mock = sitl_mock(flavor="px4", speedup=10, capacity=10, gps_delay_s=0.2)
    with MavsdkMissions.connect(mock.gcs_url) as ms, pytest.raises(MissionRejected) as info:
        ms.upload_mission(mission_of(20, "px4"))
    assert info.value.result == 4  # MAVSDK's TOO_MANY_MISSION_ITEMS is NO_SPACE on the wire


@pytest.mark.parametrize(("url", "expected"), [
    ("udpout:127.0.0.1:14550", "udpout://127.0.0.1:14550"), ("udpin:0.0.0.0:14540", "udpin://0.0.0.0:14540"),
    ("tcp:127.0.0.1:5760", "tcpout://127.0.0.1:5760"), ("tcpin:127.0.0.1:5760", "tcpin://127.0.0.1:5760"),
    ("/dev/ttyUSB0,921600", "serial:///dev/ttyUSB0:921600"), ("udpin://:14540", "udpin://0.0.0.0:14540"),
])
def test_mavsdk_urls(url: str, expected: str) -> None:
    assert mavsdk_url(url) == expected
