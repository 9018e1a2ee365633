"""A mission planned where the vehicle is not: ``fly`` refuses it before anything is sent or armed,
naming the distance; ``upload`` warns (issue 29: Zürich's scenarios flown from ArduPilot's default home
at Canberra)."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from sitl_mock.process import MockProcess
from tests.integration.link_helpers import mission_of
from uavnav.cli import main
from uavnav.mission import save_mission

pytestmark = pytest.mark.integration
CANBERRA = (-35.363261, 149.165230, 584.0)     # ArduPilot SITL's default home


@pytest.mark.parametrize("flavor", ["ardupilot", "px4"])
def test_fly_refuses_a_mission_16000_km_from_home_before_arming(flavor: str, tmp_path: Path,
                                                                capsys) -> None:
    plan = tmp_path / "m.plan"
    save_mission(mission_of(12, flavor), plan)          # in Zürich
    record = tmp_path / "truth.jsonl"
    m = MockProcess(flavor=flavor, speedup=10, gps_delay_s=0.2, record=record,   # "=": a negative latitude
                    extra_args=["--home=" + ",".join(map(str, CANBERRA))]).start()
    try:
        code = main(["fly", str(plan), "--connect", m.gcs_url, "--wait-ready", "20", "--max-time", "30"])
        err = capsys.readouterr().err
        assert code == 2, err
        assert "16,5" in err and "km from the vehicle's home (-35.363261, 149.165230)" in err
        assert "--max-home-distance-m" in err
        # upload warns, and still uploads (exit 0), with the warning in its JSON too
        assert main(["upload", str(plan), "--connect", m.gcs_url, "--wait-ready", "20", "--json"]) == 0
        out, err = capsys.readouterr()
        assert "warning:" in err and "km from the vehicle's home" in err
        assert json.loads(out)["warnings"]
    finally:
        m.stop()
    events = [json.loads(line) for line in record.read_text().splitlines() if '"event"' in line]
    assert not [e for e in events if e["event"] == "armed_changed"]
    # the refused fly sent nothing: the only mission the vehicle ever committed is upload's
    assert len([e for e in events if e["event"] == "plan_committed"]) == 1


def test_a_larger_limit_lets_it_through(tmp_path: Path, capsys) -> None:
    plan = tmp_path / "m.plan"
    save_mission(mission_of(6, "ardupilot"), plan)
    m = MockProcess(flavor="ardupilot", speedup=50, gps_delay_s=0.2, home=(47.40, 8.56, 488.0)).start()
    try:    # about 1.1 km away: refused at the default, flown with a larger limit
        base = ["fly", str(plan), "--connect", m.gcs_url, "--wait-ready", "20", "--max-time", "1"]
        assert main(base) == 2
        assert "1,1" in capsys.readouterr().err
        assert main([*base, "--max-home-distance-m", "2000"]) == 1     # flies; --max-time ends it
        assert "commanded RTL" in capsys.readouterr().err
    finally:
        m.stop()


def test_run_with_connect_refuses_a_vehicle_far_from_the_scenario(tmp_path: Path, capsys) -> None:
    m = MockProcess(flavor="ardupilot", speedup=10, gps_delay_s=0.2,
                    extra_args=["--home=" + ",".join(map(str, CANBERRA))]).start()
    try:
        code = main(["run", "search_and_capture", "--connect", m.gcs_url, "--out-dir", str(tmp_path / "o"),
                     "--no-live", "--no-picture"])
        err = capsys.readouterr().err
        assert code == 2, err
        assert "search_and_capture: the scenario's start is 16,5" in err
        assert "km from the vehicle's home" in err
    finally:
        m.stop()
