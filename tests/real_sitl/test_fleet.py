"""A mixed real fleet on one ground-station port: 2 ArduCopter + 2 PX4 SITL (uavnav.sitl_fleet, in one
network namespace where allowed), each found with its own system id and home, each given its own
mission at once, verified, and read back holding exactly that mission."""

from __future__ import annotations

import os
import time
from typing import Any

import pytest

from tests.autopilots import ARDUPILOT_ENV, PX4_ENV, skip_reason
from uavnav.link import Vehicle
from uavnav.link.fleet import FleetConnection, upload_missions
from uavnav.mission import HomePosition, Mission, MissionBuilder
from uavnav.mission.compare import compare_missions
from uavnav.sitl_fleet import SitlFleet, netns_available

_missing = [env for env in (ARDUPILOT_ENV, PX4_ENV) if not os.environ.get(env)]
pytestmark = [pytest.mark.real_sitl, pytest.mark.integration,
              pytest.mark.skipif(bool(_missing), reason=skip_reason(" and ".join(_missing)))]


def own_mission(vehicle: Vehicle, home: tuple[float, float, float]) -> Mission:
    """A mission only this vehicle flies: its system id in the item count and the altitudes."""
    sysid = vehicle.identity.system_id
    h = HomePosition(*home)
    b = MissionBuilder(h, flavour=vehicle.flavour.value)
    b.takeoff(h.lat_deg, h.lon_deg, 10.0 + sysid)
    for i in range(8 + 3 * sysid):
        b.waypoint(h.lat_deg + 0.00005 * (i + 1), h.lon_deg, 10.0 + sysid + 0.5 * i)
    b.return_to_launch()
    return b.build()


def test_two_arducopter_and_two_px4_on_one_port_each_hold_their_own_mission() -> None:
    t0 = time.monotonic()
    # speed-up 5: PX4 times transfers out on its own clock when a loaded machine runs it at 10
    with SitlFleet.from_env(arducopter=2, px4=2, speedup=5, netns=netns_available()) as fleet:
        link: Any = fleet.call(FleetConnection.open, fleet.url)
        vehicles: list[Vehicle] = []
        try:
            found = link.vehicles(count=4, timeout_s=90)
            assert sorted(i.system_id for i in found) == sorted(m.system_id for m in fleet.members)
            assert len({i.system_id for i in found}) == 4
            assert sorted(i.flavour.value for i in found) == ["ardupilot", "ardupilot", "px4", "px4"]
            members = {m.system_id: m for m in fleet.members}
            for ident in found:
                assert ident.flavour.value == members[ident.system_id].flavour
            vehicles = [Vehicle.attach(link, i.system_id) for i in found]
            for v in vehicles:
                v.wait_ready(120)
            for v in vehicles:  # each reports the home it was started at (10 m apart; 5e-6 deg: 0.4-0.6 m)
                home, want = v.home(timeout_s=10), members[v.identity.system_id].home
                assert abs(home.lat_deg - want[0]) < 5e-6 and abs(home.lon_deg - want[1]) < 5e-6, \
                    f"system {v.identity.system_id}: home {home}, started at {want}"
            missions = [own_mission(v, members[v.identity.system_id].home) for v in vehicles]
            reports = upload_missions(list(zip(vehicles, missions, strict=True)), wait_ready_s=30)
            assert all(r.verified for r in reports)
            for v, sent in zip(vehicles, missions, strict=True):
                back = v.download_mission()
                assert compare_missions(list(sent.items), list(back.items), v.flavour) == [], \
                    f"system {v.identity.system_id}"
        finally:
            for v in vehicles:
                v.close()
            link.close()
    assert time.monotonic() - t0 < 180
