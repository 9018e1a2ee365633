"""Several vehicles on one link, on single-vehicle mocks that all send to one ground-station port: each
vehicle is found, hears only its own telemetry, receives only what is addressed to it, and gets its
own mission (uploaded at once, each verified); two vehicles with one system id are refused."""

from __future__ import annotations

import concurrent.futures
import contextlib
import socket
import time
from collections.abc import Iterator

import pytest

from sitl_mock.process import MockProcess
from uavnav.errors import DuplicateSystemId, FleetUploadError
from uavnav.link import Vehicle
from uavnav.link.connection import MAV
from uavnav.link.fleet import FleetConnection, upload_missions
from uavnav.mission import HomePosition

from .link_helpers import HOME, mission_of


def free_udp_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def home_of(sysid: int) -> HomePosition:
    """Homes 10 m apart along the east axis, as on one launch pad."""
    return HomePosition(HOME.lat_deg, HOME.lon_deg + 10.0 * sysid / 75_000.0, HOME.alt_m)


@contextlib.contextmanager
def mocks_sending_to(port: int, fleet: list[tuple[str, int]]) -> Iterator[list[MockProcess]]:
    """One mock per (flavour, sysid), each pushing to udp ``port`` (as SITLs push to 14550)."""
    started: list[MockProcess] = []
    try:
        for flavour, sysid in fleet:
            h = home_of(sysid)
            started.append(MockProcess(flavor=flavour, sysid=sysid, speedup=20, gps_delay_s=0.5,
                                       endpoint=f"udpout:127.0.0.1:{port}",
                                       home=(h.lat_deg, h.lon_deg, h.alt_m)).start())
        yield started
    finally:
        for mock in started:
            mock.stop()


def test_one_link_three_vehicles_each_with_its_own_telemetry_and_mission() -> None:
    port = free_udp_port()
    fleet = [("ardupilot", 1), ("ardupilot", 2), ("px4", 3)]
    with mocks_sending_to(port, fleet), FleetConnection.open(f"udpin:127.0.0.1:{port}") as link:
        found = link.vehicles(count=3, timeout_s=15)
        assert [(i.system_id, i.flavour.value) for i in found] == [(k, f) for f, k in fleet]
        vehicles = [Vehicle.attach(link, i.system_id) for i in found]
        try:
            for v in vehicles:
                v.wait_ready(20)
                home = v.home()
                want = home_of(v.identity.system_id)
                assert abs(home.lon_deg - want.lon_deg) < 2e-6  # its own home, not a neighbour's
            missions = {v.identity.system_id: mission_of(40 + 5 * v.identity.system_id, v.flavour.value,
                                                         home=home_of(v.identity.system_id))
                        for v in vehicles}
            reports = upload_missions([(v, missions[v.identity.system_id]) for v in vehicles])
            assert all(r.verified for r in reports)
            # commands at once, each answered to its own vehicle: every one ends in its own flavour's HOLD
            with concurrent.futures.ThreadPoolExecutor(len(vehicles)) as pool:
                list(pool.map(lambda v: v.set_mode("HOLD"), vehicles))
            assert [v.mode for v in vehicles] == ["LOITER", "LOITER", "AUTO.LOITER"]
            for v in vehicles:
                back = v.download_mission()
                sent = missions[v.identity.system_id]
                assert len(back.items) == len(sent.items)
                assert back.items[-2].lon_deg == pytest.approx(sent.items[-2].lon_deg, abs=1e-6)
        finally:
            for v in vehicles:
                v.close()
        assert not link.closed  # detaching the vehicles leaves the shared link open


def test_a_message_for_one_system_reaches_only_its_address() -> None:
    """Two fake vehicles (plain sockets) announce themselves; a command for system 2 reaches only the
    socket system 2 sends from, our HEARTBEAT reaches both."""
    port = free_udp_port()
    with FleetConnection.open(f"udpin:127.0.0.1:{port}", heartbeat_hz=0) as link:
        socks = {}
        for sysid in (1, 2):
            s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
            s.bind(("127.0.0.1", 0))
            s.settimeout(0.3)
            mav = MAV.MAVLink(None, srcSystem=sysid, srcComponent=1)
            hb = MAV.MAVLink_heartbeat_message(MAV.MAV_TYPE_QUADROTOR, MAV.MAV_AUTOPILOT_ARDUPILOTMEGA,
                                               0, 0, 4, 3)
            s.sendto(hb.pack(mav), ("127.0.0.1", port))
            socks[sysid] = s
        try:
            assert link.roster.wait(lambda r: r.systems() == [1, 2], 3.0)
            link.send(MAV.MAVLink_command_long_message(2, 1, MAV.MAV_CMD_REQUEST_MESSAGE, 0, 148,
                                                       0, 0, 0, 0, 0, 0))
            assert socks[2].recv(300)
            with pytest.raises(TimeoutError):
                socks[1].recv(300)
            link.send(MAV.MAVLink_heartbeat_message(MAV.MAV_TYPE_GCS, MAV.MAV_AUTOPILOT_INVALID, 0, 0, 4, 3))
            assert socks[1].recv(300) and socks[2].recv(300)
        finally:
            for s in socks.values():
                s.close()


def test_two_vehicles_with_one_system_id_are_refused_naming_both() -> None:
    port = free_udp_port()
    url = f"udpin:127.0.0.1:{port}"
    with mocks_sending_to(port, [("ardupilot", 1), ("ardupilot", 1)]):
        t0 = time.monotonic()
        with FleetConnection.open(url) as link, pytest.raises(DuplicateSystemId) as info:
            link.vehicles(timeout_s=10)
        assert time.monotonic() - t0 < 5
        err = info.value
        assert err.system_id == 1 and len(set(err.sources)) == 2
        assert "system 1" in str(err) and all("127.0.0.1:" in s for s in err.sources)
        # connected as one vehicle: nothing arms it, and nothing is uploaded to it
        with Vehicle.connect(url, system_id=1, timeout_s=10) as v:
            v.wait_ready(20)
            with pytest.raises(DuplicateSystemId):
                v.arm()
            with pytest.raises(FleetUploadError) as failed:
                upload_missions([(v, mission_of(10, "ardupilot"))])
            assert [type(e) for e in failed.value.errors.values()] == [DuplicateSystemId]


def test_vehicles_of_one_url_share_one_link_closed_with_the_last() -> None:
    port = free_udp_port()
    url = f"udpin:127.0.0.1:{port}"
    with mocks_sending_to(port, [("ardupilot", 1), ("px4", 2)]):
        a = Vehicle.connect(url, system_id=1, timeout_s=10, pump=True)  # (the loop's pumped socket)
        b = Vehicle.connect(url, system_id=2, timeout_s=10)
        assert a.conn.fleet is b.conn.fleet
        link = a.conn.fleet
        assert link.routed is not None and link.routed.routes.keys() >= {1, 2}  # learned through the pump
        a.close()
        assert not link.closed
        b.wait_ready(20)
        assert b.upload_mission(mission_of(12, "px4", home=home_of(2))).verified
        b.close()
        assert link.closed


def test_one_link_per_vehicle_uploads_run_at_once() -> None:
    """The other shape: each vehicle on a link of its own (its own port), uploaded to concurrently."""
    mocks = [MockProcess(flavor=f, sysid=1, speedup=20, gps_delay_s=0.5).start()
             for f in ("ardupilot", "px4")]
    try:
        vehicles = [Vehicle.connect(m.gcs_url, timeout_s=10) for m in mocks]
        try:
            for v in vehicles:
                v.wait_ready(20)
            reports = upload_missions([(v, mission_of(60, v.flavour.value)) for v in vehicles])
            assert [r.counts for r in reports] == [{0: 60}, {0: 60}]
        finally:
            for v in vehicles:
                v.close()
    finally:
        for m in mocks:
            m.stop()
