"""MAVSDK (the native mavsdk >= 4 binding) treats the mock as an autopilot of either flavour: connect,
MissionRaw upload and download, arm, take off, start, follow progress to the last item."""

from __future__ import annotations

import asyncio
import math

import pytest
from mavsdk.asyncio import ComponentType, Configuration, Mavsdk
from mavsdk.asyncio.plugins.action import ActionAsync
from mavsdk.asyncio.plugins.mission_raw import MissionItem, MissionRawAsync
from mavsdk.asyncio.plugins.telemetry import TelemetryAsync

from uavnav.mission.items import canonical_frame

pytestmark = pytest.mark.integration

LAT0, LON0 = 47.397742, 8.545594
REL, NAV_WAYPOINT, NAV_TAKEOFF = 3, 16, 22


def _items(ardupilot: bool) -> list[MissionItem]:
    raw = []
    if ardupilot:  # ArduPilot keeps home in slot 0
        raw.append((0, NAV_WAYPOINT, LAT0, LON0, 0.0))
    raw.append((REL, NAV_TAKEOFF, LAT0, LON0, 10.0))
    raw += [(REL, NAV_WAYPOINT, LAT0 + 0.0003 * i, LON0 + 0.0002 * i, 10.0 + i) for i in range(1, 4)]
    return [
        MissionItem(
            seq,
            frame,
            cmd,
            1 if seq == 0 else 0,
            1,
            0.0,
            0.0,
            0.0,
            math.nan,
            round(lat * 1e7),
            round(lon * 1e7),
            z,
            0,
        )
        for seq, (frame, cmd, lat, lon, z) in enumerate(raw)
    ]


async def _fly(url: str, ardupilot: bool) -> list[tuple[int, int]]:
    config = Configuration.create_with_component_type(ComponentType.GROUND_STATION)
    async with Mavsdk(config) as mavsdk:
        await mavsdk.add_any_connection(url)
        system = await mavsdk.first_autopilot(timeout_s=10.0)
        assert system is not None
        mission, action, telemetry = MissionRawAsync(system), ActionAsync(system), TelemetryAsync(system)
        for _ in range(100):  # home first: ArduPilot refuses missions before it has one
            health = await telemetry.health()
            if health.is_home_position_ok:
                break
            await asyncio.sleep(0.1)
        assert health.is_home_position_ok
        items = _items(ardupilot)
        await mission.upload_mission(items)
        got = await mission.download_mission()
        assert len(got) == len(items)
        for sent, back in zip(items[1:], got[1:], strict=True):  # (ArduPilot's slot 0 is its home)
            # PX4 answers in the *_INT frame of the reference stored (RELATIVE_ALT -> RELATIVE_ALT_INT)
            assert (back.command, canonical_frame(back.frame), back.x, back.y) == (
                sent.command, canonical_frame(sent.frame), sent.x, sent.y)
            assert back.z == pytest.approx(sent.z)
        await action.arm()
        await action.takeoff()
        for _ in range(200):  # bounded: 10 s wall
            if await telemetry.in_air():
                break
            await asyncio.sleep(0.05)
        await mission.start_mission()
        progress: list[tuple[int, int]] = []
        for _ in range(600):  # bounded: 30 s wall
            p = await mission.mission_progress()
            if not progress or progress[-1] != (p.current, p.total):
                progress.append((p.current, p.total))
            # the last item reached ends it (ArduPilot's MISSION_CURRENT never says "finished" to
            # MAVSDK's is_mission_finished, which waited out the whole bound)
            if p.current == p.total:
                break
            await asyncio.sleep(0.05)
        return progress


@pytest.mark.parametrize("flavor", ["px4", "ardupilot"])
def test_mavsdk_uploads_flies_and_follows_progress(sitl_mock, flavor):
    mock = sitl_mock(flavor=flavor, speedup=40, gps_delay_s=0.5)
    progress = asyncio.run(asyncio.wait_for(_fly(mock.mavsdk_url, flavor == "ardupilot"), timeout=60))
    total = 5 if flavor == "ardupilot" else 4
    assert progress[-1] == (total, total), progress  # MAVSDK saw the last item reached
    currents = [c for c, _ in progress]
    assert currents == sorted(currents) and len(set(currents)) >= total - 1, progress
