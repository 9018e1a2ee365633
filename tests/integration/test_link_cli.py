"""``uavnav upload / download / clear`` as a user runs them: subprocesses against sitl_mock."""

from __future__ import annotations

import json
import socket
import subprocess
import sys
from pathlib import Path

import pytest

from tests.integration.link_helpers import fence_and_rally, mission_of
from uavnav.mission import compare_missions, load_mission, save_mission

pytestmark = [pytest.mark.integration, pytest.mark.timeout(120)]
ROOT = Path(__file__).resolve().parents[2]


def uavnav(*args: str, timeout_s: float = 60) -> subprocess.CompletedProcess[str]:
    return subprocess.run([sys.executable, "-m", "uavnav", *args], cwd=ROOT, capture_output=True, text=True,
                          timeout=timeout_s)


@pytest.fixture(scope="module")
def mock():
    from sitl_mock.process import MockProcess

    m = MockProcess(flavor="ardupilot", speedup=10, capacity=200, gps_delay_s=0.2).start()
    yield m
    m.stop()


def test_upload_download_clear_round_trip_with_json(mock, tmp_path: Path) -> None:
    plan = tmp_path / "m.plan"
    mission = fence_and_rally(mission_of(40, "ardupilot"))
    save_mission(mission, plan)

    r = uavnav("upload", str(plan), "--connect", mock.gcs_url, "--json", "--wait-ready", "20")
    assert r.returncode == 0, r.stderr
    out = json.loads(r.stdout)
    assert out["ok"] and out["verified"] and out["counts"] == {"mission": 40, "fence": 5, "rally": 2}
    assert out["home_slot"]  # the 40 on the wire are home + 39 mission items

    back = tmp_path / "back.plan"
    r = uavnav("download", "--connect", mock.gcs_url, "--out", str(back), "--json")
    assert r.returncode == 0, r.stderr
    got = load_mission(back)
    for t in (0, 1, 2):
        assert compare_missions(mission, got, "ardupilot", mission_type=t) == []

    wpl = tmp_path / "back.waypoints"
    r = uavnav("download", "--connect", mock.gcs_url, "--out", str(wpl))
    assert r.returncode == 0 and "39 mission items" in r.stdout  # 40 on the wire: seq 0 is home
    assert compare_missions(mission, load_mission(wpl), "ardupilot") == []

    r = uavnav("clear", "--connect", mock.gcs_url, "--mission-type", "all", "--json")
    assert r.returncode == 0, r.stderr
    assert json.loads(r.stdout)["cleared"] == ["mission", "fence", "rally"]


def test_mavsdk_backend_from_the_cli(mock, tmp_path: Path) -> None:
    plan = tmp_path / "m.plan"
    save_mission(mission_of(20, "ardupilot"), plan)
    r = uavnav("upload", str(plan), "--connect", mock.gcs_url, "--backend", "mavsdk", "--json")
    assert r.returncode == 0, r.stderr
    assert json.loads(r.stdout)["backend"] == "mavsdk"


def test_rejection_exits_1_naming_the_code(mock, tmp_path: Path) -> None:
    plan = tmp_path / "big.plan"
    save_mission(mission_of(250, "ardupilot"), plan)  # the mock holds 200
    r = uavnav("upload", str(plan), "--connect", mock.gcs_url)
    assert r.returncode == 1
    assert "MAV_MISSION_NO_SPACE" in r.stderr and "Only 200 items are supported" in r.stderr
    assert "Traceback" not in r.stderr
    r = uavnav("upload", str(plan), "--connect", mock.gcs_url, "--json")
    assert r.returncode == 1
    out = json.loads(r.stdout)
    assert (out["ok"], out["error_type"], out["result"]) == (False, "MissionRejected", 4)


def test_no_vehicle_exits_1_naming_the_url(tmp_path: Path) -> None:
    plan = tmp_path / "m.plan"
    save_mission(mission_of(5, "px4"), plan)
    s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    s.bind(("127.0.0.1", 0))
    url = f"udpout:127.0.0.1:{s.getsockname()[1]}"
    try:
        r = uavnav("upload", str(plan), "--connect", url, "--connect-timeout", "0.5")
    finally:
        s.close()
    assert r.returncode == 1 and url in r.stderr and "HEARTBEAT" in r.stderr
    assert "is the autopilot running" in r.stderr and "tcp:127.0.0.1:5760" in r.stderr  # what to check


@pytest.mark.parametrize(("args", "needle"), [
    (["upload", "{dir}/nope.plan", "--connect", "udpout:127.0.0.1:9"], "no such file"),
    (["upload", "{dir}/bad.plan", "--connect", "udpout:127.0.0.1:9"], "bad.plan"),
    (["upload", "{dir}/m.plan", "--connect", "carrier-pigeon"], "unknown connection string"),
    (["upload", "{dir}/m.plan", "--connect", "udpout:127.0.0.1:9", "--retries", "-2"], "--retries"),
    (["download", "--connect", "udpout:127.0.0.1:9", "--out", "{dir}/no/such/dir/x.plan"], "does not exist"),
    (["clear", "--connect", "udpout:127.0.0.1:9", "--mission-type", "geofence"], "--mission-type"),
])
def test_bad_input_exits_2_with_a_clear_message(tmp_path: Path, args: list[str], needle: str) -> None:
    (tmp_path / "bad.plan").write_text('{"fileType": "Plan", "version": 1, "mission": {"items": 7}}')
    save_mission(mission_of(5, "px4"), tmp_path / "m.plan")
    r = uavnav(*[a.format(dir=tmp_path) for a in args])
    assert r.returncode == 2, (r.stdout, r.stderr)
    assert needle in r.stderr and "Traceback" not in r.stderr


@pytest.mark.parametrize(("args", "needle"), [
    (["upload", "{dir}/x.plan", "--connect", "udpout:127.0.0.1:9", "--mission-type", "fence"],
     "no fence items"),
    (["download", "--connect", "udpout:127.0.0.1:99999", "--out", "{dir}/x.plan"], "port '99999'"),
    (["download", "--connect", "udpout://:14550", "--out", "{dir}/x.plan"], "no host"),
    (["upload", "{dir}/x.plan", "--connect", "tcp://127.0.0.1:70000"], "port '70000'"),
    (["plan", "map5", "--out", "{dir}/p.plan"], "--mission {dir}/p.plan"),
    (["plan", "map5", "--mission", "{dir}/p.json"], "--mission"),
])
def test_bad_input_in_process_is_one_line_exit_2(tmp_path: Path, capsys, args: list[str],
                                                  needle: str) -> None:
    from uavnav.cli import main

    save_mission(mission_of(5, "px4"), tmp_path / "x.plan")
    assert main([a.format(dir=tmp_path) for a in args]) == 2
    err = capsys.readouterr().err
    assert needle.format(dir=tmp_path) in err and len(err.strip().splitlines()) == 1


def test_plan_to_mission_to_vehicle_and_back(tmp_path: Path, capsys) -> None:
    """The walkthrough: plan a mission file, upload it, list it (WPL on a pipe), fly it to the end."""
    from sitl_mock.process import MockProcess
    from uavnav.cli import main

    plan = tmp_path / "m.plan"
    assert main(["-q", "plan", "map5", "--mission", str(plan)]) == 0
    mission = load_mission(plan)
    assert [i.command for i in mission.nav_items][:2] == [22, 178] and mission.nav_items[-1].command == 20
    n = len(mission.nav_items)
    m = MockProcess(flavor="ardupilot", speedup=100, gps_delay_s=0.2).start()
    try:
        url = m.gcs_url.replace("udpout:", "udpout://")  # the MAVSDK spelling works on pymavlink too
        assert main(["upload", str(plan), "--connect", url, "--wait-ready", "20"]) == 0
        assert f"uploaded {n} mission items (+ home slot 0)" in capsys.readouterr().out
        assert main(["download", "--connect", m.gcs_url, "--out", "-"]) == 0
        out, err = capsys.readouterr()
        lines = out.splitlines()
        assert lines[0] == "QGC WPL 110" and len(lines) == 1 + 1 + n  # header, home, the items
        assert f"downloaded {n} mission items" in err
        assert main(["fly", "--connect", m.gcs_url, "--max-time", "60"]) == 0
        assert "mission completed, landed and disarmed" in capsys.readouterr().err
    finally:
        m.stop()


@pytest.mark.parametrize(("flavor", "hold_mode"), [("ardupilot", "LOITER"), ("px4", "AUTO.LOITER")])
def test_fly_that_runs_out_of_time_holds_where_it_is(flavor: str, hold_mode: str, tmp_path: Path,
                                                      capsys) -> None:
    """``--on-abort hold`` puts either autopilot in its own position-hold mode, not the other's name."""
    from sitl_mock.process import MockProcess
    from uavnav.cli import main
    from uavnav.link.vehicle import Vehicle

    plan = tmp_path / "m.plan"
    save_mission(mission_of(30, flavor), plan)
    m = MockProcess(flavor=flavor, speedup=10, gps_delay_s=0.2).start()
    try:
        code = main(["fly", str(plan), "--connect", m.gcs_url, "--wait-ready", "20", "--max-time", "3",
                     "--on-abort", "hold"])
        assert code == 1
        assert "not completed within --max-time 3 s; commanded HOLD" in capsys.readouterr().err
        with Vehicle.connect(m.gcs_url, timeout_s=10) as v:
            v.telemetry.wait_for(lambda t: t.custom_mode is not None, 5.0, "a heartbeat")
            assert v.mode == hold_mode
    finally:
        m.stop()
