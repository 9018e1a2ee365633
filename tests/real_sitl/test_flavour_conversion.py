"""What one real autopilot stores, the other accepts: ArduCopter's download (home at seq 0, DO_CHANGE_SPEED
and RTL in frame 0) uploads to the real PX4 and reads back equal, and PX4's download goes back to
ArduCopter (issue 29: PX4 answered MAV_MISSION_UNSUPPORTED at seq 1)."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import pytest

from tests.integration.link_helpers import mission_of
from uavnav.link.vehicle import Vehicle
from uavnav.mission import Mission, load_mission, save_mission

pytestmark = pytest.mark.integration


def _upload_and_download(url: str, mission: Mission) -> tuple[Any, Mission]:
    with Vehicle.connect(url, timeout_s=30) as v:
        report = v.upload_mission(mission, wait_ready_s=90, read_back=True)
        return report, v.download_mission()


def test_an_arducopter_download_flies_on_px4_and_back(real_ardupilot: Any, real_px4: Any,
                                                      tmp_path: Path) -> None:
    _rep, held = real_ardupilot.call(_upload_and_download, real_ardupilot.url, mission_of(12, "ardupilot"))
    assert {it.frame for it in held.items if it.command in (178, 20)} == {0}   # as ArduCopter answers
    save_mission(held, tmp_path / "from_ardupilot.plan")
    report, px4_held = real_px4.call(_upload_and_download, real_px4.url,
                                     load_mission(tmp_path / "from_ardupilot.plan"))
    assert report.verified and report.flavour == "px4" and len(px4_held.items) == 11
    save_mission(px4_held, tmp_path / "from_px4.waypoints")
    report, _ = real_ardupilot.call(_upload_and_download, real_ardupilot.url,
                                    load_mission(tmp_path / "from_px4.waypoints"))
    assert report.verified and report.flavour == "ardupilot"
