"""What one autopilot stores, the other accepts: a mission downloaded from ArduPilot (home at seq 0, its
DO_CHANGE_SPEED and RTL answered with frame 0) uploads to PX4 and verifies by read-back, through either
file format, and a PX4 download uploads to ArduPilot (issue 29: PX4 answered MAV_MISSION_UNSUPPORTED at
seq 1)."""

from __future__ import annotations

from pathlib import Path

import pytest

from tests.integration.link_helpers import mission_of, vehicle_on_mock
from uavnav.mission import load_mission, save_mission

pytestmark = pytest.mark.integration


@pytest.mark.parametrize(("source", "target"), [("ardupilot", "px4"), ("px4", "ardupilot")])
def test_a_download_from_one_flavour_uploads_to_the_other(source: str, target: str, tmp_path: Path) -> None:
    with vehicle_on_mock(source, speedup=50, gps_delay_s=0.2) as (v, _mock):
        v.upload_mission(mission_of(12, source))
        held = v.download_mission()
    files = [tmp_path / "back.plan", tmp_path / "back.waypoints"]
    for f in files:
        save_mission(held, f)
    with vehicle_on_mock(target, speedup=50, gps_delay_s=0.2) as (v, _mock):
        for f in files:
            report = v.upload_mission(load_mission(f), read_back=True)
            assert report.verified and report.flavour == target, f
