"""The bundled mock's mission handler, ArduPilot flavour, against items uavnav would never send: the home
slot (seq 0) is validated like every other item and an absurd x never makes a handler raise; each
transfer ends with the MAV_MISSION_RESULT ArduPilot gives (MissionItemProtocol::handle_mission_item ->
AP_Mission::convert_MISSION_ITEM_to_MISSION_ITEM_INT / mavlink_int_to_mission_cmd), and the stored plan
is untouched. Driven in process: real pymavlink messages, no sockets."""

from __future__ import annotations

import math
from types import SimpleNamespace

import pytest
from pymavlink.dialects.v20 import ardupilotmega as mavlink

from sitl_mock.flavors import get_flavor
from sitl_mock.mission_server import MissionServer, WireItem, plan_id

C = mavlink
HOME = WireItem(seq=0, frame=C.MAV_FRAME_GLOBAL, command=C.MAV_CMD_NAV_WAYPOINT, x=473977420, y=85455940,
                z=488.0)
REL = C.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT


def _decoded(msg) -> object:
    """``msg`` as the mock receives it: packed by a GCS (sysid 255) and parsed back."""
    tx = mavlink.MAVLink(None, srcSystem=255, srcComponent=190)
    rx = mavlink.MAVLink(None)
    return rx.decode(bytearray(msg.pack(tx)))


class _Vehicle:
    def __init__(self) -> None:
        self.sent: list = []
        self.server = MissionServer(get_flavor("ardupilot"), lambda link, m: self.sent.append(m),
                                    home_item=lambda: HOME)
        self.link = SimpleNamespace(id=1)

    def acks(self) -> list[int]:
        return [m.type for m in self.sent if m.get_type() == "MISSION_ACK"]

    def upload(self, items: list[tuple[bool, tuple]]) -> list[int]:
        """Send MISSION_COUNT then each (use_int, fields) item; returns the MISSION_ACK results."""
        s = self.server
        s.handle_count(self.link, _decoded(C.MAVLink_mission_count_message(1, 1, len(items), 0)), 0.0)
        for seq, (use_int, f) in enumerate(items):
            cls = C.MAVLink_mission_item_int_message if use_int else C.MAVLink_mission_item_message
            s.handle_item(self.link, _decoded(cls(1, 1, seq, *f, 0)), 0.0, use_int)
        return self.acks()


def _wp(x: float, y: float, z: float, frame: int = REL, command: int = C.MAV_CMD_NAV_WAYPOINT,
        p: tuple = (0.0, 0.0, 0.0, 0.0)) -> tuple:
    return (frame, command, 0, 1, *p, x, y, z)


GOOD = [(True, _wp(0, 0, 0, C.MAV_FRAME_GLOBAL)), (True, _wp(473977420, 85455940, 20.0))]


@pytest.mark.parametrize(("home", "result"), [
    ((False, _wp(1e30, 8.5, 0.0, C.MAV_FRAME_GLOBAL)), C.MAV_MISSION_INVALID_PARAM5_X),  # the issue's
    ((False, _wp(47.4, math.nan, 0.0, C.MAV_FRAME_GLOBAL)), C.MAV_MISSION_INVALID_PARAM6_Y),
    ((False, _wp(1e30, 0.0, 0.0, C.MAV_FRAME_MISSION)), C.MAV_MISSION_INVALID_PARAM5_X),  # any frame
    ((True, _wp(950000000, 0, 0.0, C.MAV_FRAME_GLOBAL)), C.MAV_MISSION_INVALID_PARAM5_X),
    ((True, _wp(0, 0, math.nan, C.MAV_FRAME_GLOBAL)), C.MAV_MISSION_INVALID_PARAM7),
    ((True, _wp(0, 0, 0.0, C.MAV_FRAME_BODY_FRD)), C.MAV_MISSION_UNSUPPORTED_FRAME),
    ((True, _wp(0, 0, 0.0, C.MAV_FRAME_GLOBAL, C.MAV_CMD_DO_SET_SERVO)), C.MAV_MISSION_UNSUPPORTED),
    ((True, _wp(0, 0, 0.0, C.MAV_FRAME_GLOBAL, p=(math.nan, 0, 0, 0))), C.MAV_MISSION_INVALID_PARAM1),
])
def test_the_home_slot_is_validated_and_answered_like_any_item(home, result) -> None:
    v = _Vehicle()
    assert v.upload(GOOD) == [C.MAV_MISSION_ACCEPTED]
    before = (list(v.server.plans[0].items), v.server.plans[0].opaque_id)
    v.sent.clear()
    assert v.upload([home, GOOD[1]]) == [result]  # answered at once, nothing raised
    assert not v.server.transfers  # the transfer is over, not left half-answered
    assert (list(v.server.plans[0].items), v.server.plans[0].opaque_id) == before


def test_a_huge_x_later_in_the_mission_is_refused_too_and_the_plan_id_never_overflows() -> None:
    v = _Vehicle()
    assert v.upload([GOOD[0], (False, _wp(1e30, 1e30, 10.0))]) == [C.MAV_MISSION_INVALID_PARAM5_X]
    # a digicam item keeps x / y as they are: converted as C does (INT32_MIN), committed, plan id computed
    cam = (False, _wp(1e30, -1e30, 0.0, C.MAV_FRAME_MISSION, C.MAV_CMD_DO_DIGICAM_CONTROL))
    v.sent.clear()
    acks = v.upload([*GOOD, cam])
    assert acks[-1:] in ([C.MAV_MISSION_ACCEPTED], [C.MAV_MISSION_UNSUPPORTED])
    assert plan_id(list(v.server.plans[0].items)) == v.server.plans[0].opaque_id
    assert plan_id([WireItem(seq=0, frame=2, command=16, x=2**40, y=-(2**40))]) > 0  # never struct.error
