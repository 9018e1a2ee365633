"""What we write loads in MAVSDK's own QGroundControl importer, for both flavours, fence and rally too.

MAVSDK's MissionRaw plugin needs a discovered system, so a pymavlink heartbeat stands in for the
autopilot on a loopback UDP port; MAVSDK picks the home-slot convention from that heartbeat's autopilot.
"""

from __future__ import annotations

import socket
import threading
from dataclasses import replace

import numpy as np
import pytest
from mavsdk import ComponentType, Configuration, Mavsdk
from mavsdk.plugins.mission_raw.mission_raw import MissionRaw
from pymavlink import mavutil

from uavnav.geo import GeoOrigin
from uavnav.mission import FenceCircle, FencePolygon, Flavour, RallyPoint, mission_from_path, save_mission
from uavnav.mission.compare import compare_missions
from uavnav.mission.items import MISSION_TYPE_FENCE, MISSION_TYPE_RALLY, from_message

pytestmark = [pytest.mark.integration, pytest.mark.timeout(60)]

ORIGIN = GeoOrigin(47.397742, 8.545594, 488.0)


def _free_udp_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@pytest.fixture
def mavsdk_mission_raw(request):
    """A MAVSDK MissionRaw bound to a fake autopilot of the parametrised flavour."""
    flavour: Flavour = request.param
    port = _free_udp_port()
    sdk = Mavsdk(Configuration.create_with_component_type(ComponentType.GROUND_STATION))
    sdk.add_any_connection(f"udpin://127.0.0.1:{port}")
    vehicle = mavutil.mavlink_connection(f"udpout:127.0.0.1:{port}", source_system=1, source_component=1)
    autopilot = (mavutil.mavlink.MAV_AUTOPILOT_ARDUPILOTMEGA if flavour.reserves_home
                 else mavutil.mavlink.MAV_AUTOPILOT_PX4)
    stop = threading.Event()

    def heartbeat() -> None:
        while not stop.is_set():
            vehicle.mav.heartbeat_send(mavutil.mavlink.MAV_TYPE_QUADROTOR, autopilot, 0, 0, 0)
            stop.wait(0.2)

    beat = threading.Thread(target=heartbeat, daemon=True)
    beat.start()
    plugin = None
    try:
        system = sdk.first_autopilot(10.0)
        assert system is not None, "MAVSDK did not discover the loopback heartbeat"
        plugin = MissionRaw(system)
        yield flavour, plugin
    finally:
        stop.set()
        beat.join(timeout=2)
        vehicle.close()
        if plugin is not None:
            plugin.destroy()
        sdk.destroy()


@pytest.mark.parametrize("mavsdk_mission_raw", list(Flavour), indirect=True, ids=str)
def test_mavsdk_imports_our_plan_as_the_same_mission(mavsdk_mission_raw, tmp_path):
    flavour, plugin = mavsdk_mission_raw
    path = np.array([[0.0, 0.0, 10.0], [60.0, 25.0, 15.5], [120.0, 90.0, 22.25], [80.0, 140.0, 18.0]])
    mission = mission_from_path(
        path, ORIGIN, flavour=flavour, hold_time_s=2.0, end="loiter", loiter_time_s=15.0,
        geofence_polygons=[FencePolygon(((47.39, 8.54), (47.40, 8.54), (47.40, 8.55)))],
        geofence_circles=[FenceCircle(47.3977, 8.5456, 300.0, inclusion=False)],
        rally_points=[RallyPoint(47.398, 8.546, 30.0)])
    save_mission(mission, tmp_path / "m.plan")
    imported = plugin.import_qgroundcontrol_mission(str(tmp_path / "m.plan"))
    theirs = [from_message(it) for it in imported.mission_items]
    # strict PX4 rules for both: MAVSDK changes nothing but the frame spelling and seq 0's frame
    assert compare_missions(mission.items, theirs, flavour) == []
    assert compare_missions(mission.nav_items, theirs[len(theirs) - len(mission.nav_items):], "px4") == []
    fence = [from_message(it) for it in imported.geofence_items]
    rally = [from_message(it) for it in imported.rally_items]
    assert compare_missions(mission.fence_items, fence, "px4", mission_type=MISSION_TYPE_FENCE) == []
    assert compare_missions(mission.rally_items, rally, "px4", mission_type=MISSION_TYPE_RALLY) == []
    if flavour.reserves_home:  # MAVSDK inserts ArduPilot's home slot from plannedHomePosition
        assert (theirs[0].x, theirs[0].y, theirs[0].z) == (mission.items[0].x, mission.items[0].y, 488.0)


@pytest.mark.parametrize("mavsdk_mission_raw", list(Flavour), indirect=True, ids=str)
def test_mavsdk_imports_our_wpl_with_line_0_as_an_extra_item(mavsdk_mission_raw, tmp_path):
    """MAVSDK 4.1's Mission Planner importer keeps line 0 (home) as a mission item, and for ArduPilot
    also prepends its own home slot; Mission Planner, QGC and mavwp read line 0 as home. Everything after
    those leading home items is our mission, item for item."""
    flavour, plugin = mavsdk_mission_raw
    path = np.array([[0.0, 0.0, 10.0], [60.0, 25.0, 15.5], [120.0, 90.0, 22.25]])
    mission = mission_from_path(path, ORIGIN, flavour=flavour, hold_time_s=1.0, end="land")
    save_mission(mission, tmp_path / "m.waypoints")
    imported = plugin.import_mission_planner_mission(str(tmp_path / "m.waypoints"))
    theirs = [from_message(it) for it in imported.mission_items]
    nav = mission.nav_items
    lead, tail = theirs[:len(theirs) - len(nav)], theirs[len(theirs) - len(nav):]
    assert len(lead) == (2 if flavour.reserves_home else 1)
    assert all((it.x, it.y, it.z) == (473977420, 85455940, 488.0) for it in lead)
    renumbered = [replace(it, seq=n.seq) for it, n in zip(tail, nav, strict=True)]
    assert compare_missions(nav, renumbered, "px4") == []
