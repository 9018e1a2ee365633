"""Wire items through real pymavlink encoding, frame equivalence, flavour conversion."""

from __future__ import annotations

import math

import pytest
from pymavlink.dialects.v20 import common as mavlink

from uavnav.errors import MissionError
from uavnav.mission.items import MissionItem, canonical_frame, from_message, has_position, to_message
from uavnav.mission.mission import Flavour, HomePosition, Mission, convert_flavour, home_item

from .conftest import assert_same_items

C = mavlink


def test_item_survives_mission_item_int_encoding():
    item = MissionItem(seq=7, frame=C.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT, command=C.MAV_CMD_NAV_WAYPOINT,
                       current=0, autocontinue=1, param1=2.5, param2=1.0, param3=0.0, param4=math.nan,
                       x=-353632621, y=1491652374, z=42.25, mission_type=0)
    mav = mavlink.MAVLink(None, srcSystem=255, srcComponent=190)
    packed = to_message(item, 1, 1).pack(mav)
    decoded = mav.decode(bytearray(packed))
    assert decoded.get_type() == "MISSION_ITEM_INT"
    assert_same_items([from_message(decoded)], [item])


def test_int_frames_are_their_plain_twins():
    assert canonical_frame(C.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT) == C.MAV_FRAME_GLOBAL_RELATIVE_ALT
    assert canonical_frame(C.MAV_FRAME_GLOBAL_INT) == C.MAV_FRAME_GLOBAL
    assert canonical_frame(C.MAV_FRAME_GLOBAL_TERRAIN_ALT_INT) == C.MAV_FRAME_GLOBAL_TERRAIN_ALT
    assert canonical_frame(C.MAV_FRAME_MISSION) == C.MAV_FRAME_MISSION
    assert has_position(C.MAV_CMD_NAV_WAYPOINT) and not has_position(C.MAV_CMD_NAV_RETURN_TO_LAUNCH)


def _px4_with_jump() -> Mission:
    items = (MissionItem(0, C.MAV_FRAME_GLOBAL_RELATIVE_ALT, C.MAV_CMD_NAV_TAKEOFF, x=1, y=2, z=10),
             MissionItem(1, C.MAV_FRAME_GLOBAL_RELATIVE_ALT, C.MAV_CMD_NAV_WAYPOINT, x=3, y=4, z=10),
             MissionItem(2, C.MAV_FRAME_MISSION, C.MAV_CMD_DO_JUMP, param1=1.0, param2=3.0))
    return Mission(items=items, flavour=Flavour.PX4, home=HomePosition(1e-7, 2e-7, 400.0))


def test_convert_flavour_adds_and_drops_the_home_slot_and_shifts_jumps():
    px4 = _px4_with_jump()
    ap = convert_flavour(px4, "ardupilot")
    assert ap.items[0] == home_item(px4.home)
    assert [it.seq for it in ap.items] == [0, 1, 2, 3]
    assert ap.items[3].param1 == 2.0  # DO_JUMP still targets the waypoint
    back = convert_flavour(ap, Flavour.PX4)
    assert back == px4


def test_convert_to_ardupilot_needs_a_home():
    px4 = Mission(items=_px4_with_jump().items, flavour=Flavour.PX4, home=None)
    with pytest.raises(MissionError, match="home"):
        convert_flavour(px4, Flavour.ARDUPILOT)
    assert convert_flavour(px4, Flavour.ARDUPILOT, default_home=HomePosition(0, 0)).items[0].x == 0


def test_wire_floats_are_written_as_their_shortest_float32_decimal(tmp_path) -> None:
    """What a vehicle sends is float32: 27.61 arrives as 27.610000610351562 and the files say 27.61; an
    ArduCopter altitude read back as 27.60999870300293 (a float32 of its own arithmetic) is written as
    27.609999, the same float32 (issue 29)."""
    import struct

    from uavnav.mission.items import wire_float

    f32 = struct.unpack("<f", struct.pack("<f", 27.61))[0]
    assert f32 == 27.610000610351562 and wire_float(f32) == 27.61
    assert wire_float(27.60999870300293) == 27.609999
    assert wire_float(0.1) == 0.1 and wire_float(1e300) == 1e300       # not float32-exact: kept
    for x in (f32, 27.60999870300293, 1.5, -3.4e38, 1e-40, 16777216.0, 0.30000001192092896):
        assert struct.pack("<f", wire_float(x)) == struct.pack("<f", x)
