"""A second ground station replaces the mission while ``fly`` follows it: ``fly`` notices (the vehicle's
MISSION_CURRENT total is no longer its count), says so and exits 1 (issue 29: it printed "mission
completed", exit 0)."""

from __future__ import annotations

import threading
import time
from pathlib import Path

import pytest

from sitl_mock.process import MockProcess
from tests.integration.link_helpers import mission_of
from uavnav.cli import main
from uavnav.link.vehicle import Vehicle
from uavnav.mission import save_mission

pytestmark = pytest.mark.integration


@pytest.mark.parametrize("flavor", ["ardupilot"])   # PX4: the same count, no home slot (3 s more)
def test_fly_reports_a_mission_replaced_by_another_station(flavor: str, tmp_path: Path, capsys) -> None:
    plan = tmp_path / "m.plan"
    save_mission(mission_of(40, flavor), plan)
    m = MockProcess(flavor=flavor, speedup=10, gps_delay_s=0.2).start()
    replaced: list[BaseException | None] = []

    def other_station() -> None:
        try:
            with Vehicle.connect(m.gcs_url, timeout_s=10) as other:
                other.telemetry.wait_for(lambda t: t.armed, 30.0, "the vehicle armed by fly")
                time.sleep(0.5)
                other.upload_mission(mission_of(20, flavor))
            replaced.append(None)
        except BaseException as exc:
            replaced.append(exc)

    station = threading.Thread(target=other_station)
    try:
        station.start()
        t0 = time.monotonic()
        code = main(["fly", str(plan), "--connect", m.gcs_url, "--wait-ready", "20", "--max-time", "60"])
        took = time.monotonic() - t0
        station.join(10)
    finally:
        m.stop()
    assert replaced == [None]
    err = capsys.readouterr().err
    n = 39 if flavor == "ardupilot" else 40
    assert code == 1 and took < 30, (took, err)
    assert f"holds {19 if flavor == 'ardupilot' else 20} mission items, not the {n} flown" in err


def test_fly_ends_in_a_verdict_when_the_vehicle_falls_silent(tmp_path: Path, capsys) -> None:
    """The vehicle vanishes mid-flight (its process killed): fly says the link is lost within seconds and
    that the abort command failed, instead of waiting out --max-time."""
    plan = tmp_path / "m.plan"
    save_mission(mission_of(40, "ardupilot"), plan)
    m = MockProcess(flavor="ardupilot", speedup=10, gps_delay_s=0.2).start()

    def kill_when_flying() -> None:
        with Vehicle.connect(m.gcs_url, timeout_s=10) as watcher:
            watcher.telemetry.wait_for(lambda t: t.armed and (t.current_seq or 0) >= 2, 30.0,
                                       "the vehicle flying fly's mission")
        assert m.proc is not None
        m.proc.kill()

    killer = threading.Thread(target=kill_when_flying)
    try:
        killer.start()
        t0 = time.monotonic()
        code = main(["fly", str(plan), "--connect", m.gcs_url, "--wait-ready", "20", "--max-time", "120",
                     "--timeout", "0.3"])
        took = time.monotonic() - t0
        killer.join(10)
    finally:
        m.stop()
    err = capsys.readouterr().err
    assert code == 1 and took < 20, (took, err)
    assert "lost: no HEARTBEAT from the vehicle for" in err and "commanding RTL FAILED" in err, err
