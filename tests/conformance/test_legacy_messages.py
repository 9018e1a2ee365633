"""The legacy float mission messages on a fresh link, the same session on the mock and the real firmware.

A ground station that uploads with the float MISSION_ITEM (degrees as float32) gets its positions
converted by the firmware's own arithmetic: ArduCopter's ``packet.x * 1.0e7f`` is a float32 product
(47.3977419 degrees -> 473977440), PX4 keeps the float as a double and rounds it back (-> 473977432).
And the request the vehicle sends first: ArduPilot always the legacy MISSION_REQUEST; PX4 MISSION_REQUEST
on a fresh link, MISSION_REQUEST_INT once the ground station has used the INT messages. This module has
targets of its own (module-scoped fixtures), so the links are fresh.
"""

from __future__ import annotations

from dataclasses import replace
from typing import Any

import pytest
from pymavlink import mavutil

from tests.data.missions.corpus import HOMES
from uavnav.mission import Flavour
from uavnav.mission.items import MissionItem
from uavnav.mission.mission import home_item

from .sessions import raw_upload, read_back

pytestmark = pytest.mark.integration

M = mavutil.mavlink
LAT_E7, LON_E7 = 473977419, 85455938  # 47.3977419, 8.5455938 degrees; float32 47.39774322509766, ...
STORED = {  # what each firmware keeps of those floats, in degE7
    Flavour.ARDUPILOT: (473977440, 85455944),  # float32(float32(x) * 1e7), truncated to int32
    Flavour.PX4: (473977432, 85455942),  # round(double(float32(x)) * 1e7)
}


def _items(flavour: Flavour) -> tuple[list[MissionItem], int]:
    """Two waypoints at the position above (ArduPilot: after a seq-0 home), and where they start."""
    lead = [home_item(HOMES[flavour])] if flavour.reserves_home else []
    wp = MissionItem(seq=0, frame=M.MAV_FRAME_GLOBAL_RELATIVE_ALT, command=M.MAV_CMD_NAV_WAYPOINT,
                     x=LAT_E7, y=LON_E7, z=20.0)
    items = [*lead, wp, replace(wp, z=30.0)]
    return [replace(it, seq=k) for k, it in enumerate(items)], len(lead)


def _session(target: Any, flavour: Flavour) -> None:
    items, start = _items(flavour)
    legacy_requests: list[str] = []
    ack = target.call(raw_upload, target.url, target.sysid, items, 0, legacy=True, requests=legacy_requests)
    assert ack == M.MAV_MISSION_ACCEPTED
    assert set(legacy_requests) == {"MISSION_REQUEST"}  # both: a fresh link is asked the legacy way
    got = target.call(read_back, target.url, target.sysid, 0)  # with MISSION_REQUEST_INT
    assert [(g.x, g.y) for g in got[start:]] == [STORED[flavour]] * 2
    assert [g.z for g in got[start:]] == [20.0, 30.0]

    # the ground station has used the INT messages now: PX4 switches to them, ArduPilot does not
    int_requests: list[str] = []
    ack = target.call(raw_upload, target.url, target.sysid, items, 0, requests=int_requests)
    assert ack == M.MAV_MISSION_ACCEPTED
    assert set(int_requests) == {"MISSION_REQUEST_INT" if flavour is Flavour.PX4 else "MISSION_REQUEST"}
    got = target.call(read_back, target.url, target.sysid, 0)
    assert [(g.x, g.y) for g in got[start:]] == [(LAT_E7, LON_E7)] * 2  # no float on the way: exact


def test_ardupilot_legacy_float_items(ardupilot_vehicle: Any) -> None:
    _session(ardupilot_vehicle, Flavour.ARDUPILOT)


def test_px4_legacy_float_items_and_request_type(px4_vehicle: Any) -> None:
    _session(px4_vehicle, Flavour.PX4)
