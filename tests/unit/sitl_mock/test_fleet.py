"""The mock as a fleet: several vehicles in one process, on one shared link or one endpoint each, each
with its own system id, home and mission store, stepped together in lockstep, in one record."""

from __future__ import annotations

import json
import time
from pathlib import Path

import pymap3d
import pytest
from pymavlink import mavutil
from pymavlink.dialects.v20 import ardupilotmega as mavlink

from sitl_mock.__main__ import main
from sitl_mock.fleet import own_endpoints, pad_home, sitl_endpoints
from sitl_mock.process import start_fleet
from sitl_mock.server import MAV_CMD_SIM_STEP, MockConfig
from tests.integration.link_helpers import HOME, mission_of
from uavnav.link.vehicle import Vehicle

C = mavlink


def _conn(url: str) -> mavutil.mavfile:
    conn = mavutil.mavlink_connection(url, source_system=255, source_component=190, dialect="ardupilotmega")
    conn.mav.heartbeat_send(C.MAV_TYPE_GCS, C.MAV_AUTOPILOT_INVALID, 0, 0, 0)
    return conn


def _recv(conn: mavutil.mavfile, types: list[str], cond, timeout_s: float = 3.0):
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        m = conn.recv_match(type=types, blocking=True, timeout=0.2)
        if m is not None and cond(m):
            return m
    return None


def _heartbeat_sources(conn: mavutil.mavfile, duration_s: float = 1.5) -> dict[int, int]:
    """System id -> MAV_AUTOPILOT of every vehicle heard on ``conn`` within ``duration_s``."""
    seen: dict[int, int] = {}
    deadline = time.monotonic() + duration_s
    while time.monotonic() < deadline:
        conn.mav.heartbeat_send(C.MAV_TYPE_GCS, C.MAV_AUTOPILOT_INVALID, 0, 0, 0)
        m = conn.recv_match(type="HEARTBEAT", blocking=True, timeout=0.2)
        if m is not None:
            seen[m.get_srcSystem()] = m.autopilot
    return seen


def _command(conn: mavutil.mavfile, sysid: int, command: int, *p: float, timeout_s: float = 3.0):
    """COMMAND_LONG to ``sysid``; every COMMAND_ACK for it that arrives within the time, by sender."""
    q = list(p) + [0.0] * (7 - len(p))
    conn.mav.command_long_send(sysid, 1, command, 0, *q)
    acks: dict[int, object] = {}
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        m = conn.recv_match(type="COMMAND_ACK", blocking=True, timeout=0.2)
        if m is not None and m.command == command:
            acks[m.get_srcSystem()] = m
            if sysid != 0 or len(acks) >= 2:
                deadline = min(deadline, time.monotonic() + 0.3)  # anyone else would answer now too
    return acks


def test_two_vehicles_on_one_link_each_keep_their_own_mission(tmp_path: Path) -> None:
    record = tmp_path / "fleet.jsonl"
    with start_fleet(["ardupilot", "px4"], speedup=20, gps_delay_s=0.2, record=record) as fleet:
        assert [(v.sysid, v.flavor) for v in fleet.vehicles] == [(1, "ardupilot"), (2, "px4")]
        url = fleet.vehicles[0].gcs_url
        assert fleet.vehicles[1].gcs_url == url  # one endpoint carries both
        conn = _conn(url)
        try:  # both heartbeat on the one link, each as its firmware
            assert _heartbeat_sources(conn) == {1: C.MAV_AUTOPILOT_ARDUPILOTMEGA, 2: C.MAV_AUTOPILOT_PX4}
            # a command to one is answered by that one only
            acks = _command(conn, 2, C.MAV_CMD_REQUEST_MESSAGE, C.MAVLINK_MSG_ID_AUTOPILOT_VERSION)
            assert list(acks) == [2]
            # each has its own home, ~10 m apart on the pad (vehicle 2 east of vehicle 1)
            homes = {}
            for sysid in (1, 2):
                conn.mav.command_long_send(sysid, 1, C.MAV_CMD_GET_HOME_POSITION, 0, 0, 0, 0, 0, 0, 0, 0)
                h = _recv(conn, ["HOME_POSITION"], lambda m, s=sysid: m.get_srcSystem() == s)
                assert h is not None
                homes[sysid] = (h.latitude / 1e7, h.longitude / 1e7, h.altitude / 1e3)
        finally:
            conn.close()
        e, n, _ = pymap3d.geodetic2enu(*homes[2], *homes[1])
        assert e == pytest.approx(10.0, abs=0.05) and abs(n) < 0.05

        # uavnav's client, one connection per vehicle on the same endpoint: different missions
        missions = {1: mission_of(6, "ardupilot"), 2: mission_of(9, "px4")}
        for sysid, mission in missions.items():
            with Vehicle.connect(url, target_system=sysid, timeout_s=10) as v:
                assert v.identity.system_id == sysid
                v.upload_mission(mission, wait_ready_s=10)  # verified (read back or PX4's plan id)
        for sysid, mission in missions.items():
            with Vehicle.connect(url, target_system=sysid, timeout_s=10) as v:
                got = v.download_mission()
                start = 1 if sysid == 1 else 0  # ArduPilot's seq 0 is its own home
                assert [(it.command, it.x, it.y) for it in got.items[start:]] == [
                    (it.command, it.x, it.y) for it in mission.items[start:]
                ]
    stats = fleet.stats
    assert stats is not None and [v["mission"]["uploads_accepted"] for v in stats["vehicles"]] == [1, 1]
    lines = [json.loads(line) for line in record.read_text().splitlines()]
    assert {line["sysid"] for line in lines} == {1, 2}
    committed = {line["sysid"]: line["count"] for line in lines if line.get("event") == "plan_committed"}
    assert committed == {1: 6, 2: 9}


def test_lockstep_steps_every_vehicle_together() -> None:
    with start_fleet(["ardupilot", "px4", "ardupilot"], lockstep=True) as fleet:
        conn = _conn(fleet.vehicles[0].gcs_url)
        try:
            assert set(_heartbeat_sources(conn, 1.0)) == {1, 2, 3}
            acks = _command(conn, 1, MAV_CMD_SIM_STEP, 2.0)  # one vehicle asked: every one runs
            assert list(acks) == [1] and acks[1].result_param2 == 2000
            for sysid in (2, 3):  # already there: nothing to run, the same time
                acks = _command(conn, sysid, MAV_CMD_SIM_STEP, 2.0)
                assert acks[sysid].result == C.MAV_RESULT_ACCEPTED and acks[sysid].result_param2 == 2000
            acks = _command(conn, 0, MAV_CMD_SIM_STEP, 3.5)  # broadcast: each answers, at the same time
            assert {s: a.result_param2 for s, a in acks.items()} == {1: 3500, 2: 3500, 3: 3500}
        finally:
            conn.close()


def test_one_endpoint_each_carries_only_its_vehicle() -> None:
    with start_fleet(["px4", "ardupilot"], shared=False, speedup=5) as fleet:
        urls = [v.gcs_url for v in fleet.vehicles]
        assert len(set(urls)) == 2
        for v in fleet.vehicles:
            conn = _conn(v.gcs_url)
            try:
                assert set(_heartbeat_sources(conn, 1.2)) == {v.sysid}
            finally:
                conn.close()


def test_ports_and_homes_follow_the_firmwares_instances() -> None:
    assert sitl_endpoints("ardupilot", 0) == ["tcpin:127.0.0.1:5760"]
    assert sitl_endpoints("ardupilot", 2) == ["tcpin:127.0.0.1:5780"]  # arducopter -I2: +10 per instance
    assert sitl_endpoints("px4", 3) == ["udpin:127.0.0.1:18573", "udpout:127.0.0.1:14543"]
    assert own_endpoints(["udpin:127.0.0.1:0"], "px4", 5) == ["udpin:127.0.0.1:0"]  # a free port each
    assert own_endpoints(["tcpin:127.0.0.1:6000", "sitl"], "ardupilot", 1) == [
        "tcpin:127.0.0.1:6010",
        "tcpin:127.0.0.1:5770",
    ]
    cfg = MockConfig(fleet=["ardupilot", "px4", "px4"], sysid=1, pad_spacing_m=12.0)
    specs = cfg.vehicle_specs()
    assert [(s.sysid, s.flavor) for s in specs] == [(1, "ardupilot"), (2, "px4"), (3, "px4")]
    assert specs[2].endpoints == ("udpin:127.0.0.1:18572", "udpout:127.0.0.1:14542")  # no --endpoint
    e, n, _ = pymap3d.geodetic2enu(*specs[2].home, HOME.lat_deg, HOME.lon_deg, HOME.alt_m)
    assert (e, n) == (pytest.approx(24.0, abs=0.01), pytest.approx(0.0, abs=0.01))
    assert pad_home(cfg.home, 0, 12.0) == cfg.home
    assert MockConfig(fleet=["px4"] * 2, endpoints=["udpin:127.0.0.1:0"]).vehicle_specs()[1].endpoints == ()
    with pytest.raises(ValueError, match=r"system ids 250\.\.257"):
        MockConfig(fleet=["px4"] * 8, sysid=250).vehicle_specs()


def test_bad_fleet_options_exit_2(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["--vehicles", "0"]) == 2
    assert "--vehicles 0: expected 1..255" in capsys.readouterr().err
    assert main(["--fleet", "px4,px4", "--sysid", "255", "--endpoint", "udpin:127.0.0.1:0"]) == 2
    assert "system ids 255..256" in capsys.readouterr().err
