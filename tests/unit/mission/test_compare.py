"""Read-back comparison: what each autopilot stores is accepted, as is a faithful echo; every real change is
caught."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from pymavlink.dialects.v20 import common as mavlink

from tests.data.missions.corpus import HERE as CORPUS
from uavnav.mission import Flavour, RallyPoint, convert_flavour, load_mission, mission_from_path
from uavnav.mission.compare import Difference, compare_missions
from uavnav.mission.items import MISSION_TYPE_RALLY, MissionItem, from_message, has_position, to_message
from uavnav.mission.storage import stored_item

from .conftest import ORIGIN

C = mavlink
AP, PX4 = Flavour.ARDUPILOT, Flavour.PX4


def _wp(seq=1, **kw) -> MissionItem:
    base = dict(seq=seq, frame=C.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT, command=C.MAV_CMD_NAV_WAYPOINT,
                param1=2.0, param2=1.5, param3=0.0, param4=math.nan, x=473977420, y=85455940, z=20.0)
    base.update(kw)
    return MissionItem(**base)


def _home() -> MissionItem:
    return MissionItem(seq=0, frame=C.MAV_FRAME_GLOBAL, command=C.MAV_CMD_NAV_WAYPOINT, x=1, y=2, z=400.0)


def _over_the_wire(items):
    """What a faithful vehicle returns: every field through MISSION_ITEM_INT encoding (float32)."""
    mav = mavlink.MAVLink(None, srcSystem=1, srcComponent=1)
    return [from_message(mav.decode(bytearray(to_message(it, 255, 190).pack(mav)))) for it in items]


def _fields(diffs: list[Difference]) -> list[tuple[int | None, str]]:
    return [(d.seq, d.field) for d in diffs]


@pytest.mark.parametrize("flavour", list(Flavour))
def test_a_faithful_readback_verifies(flavour, path_enu_m):
    m = mission_from_path(path_enu_m, ORIGIN, flavour=flavour, hold_time_s=0.1, speed_m_s=4.3,
                          rally_points=[RallyPoint(47.4, 8.5, 30.0)])
    assert compare_missions(m.items, _over_the_wire(m.items), flavour) == []
    assert compare_missions(m, m, flavour, mission_type=MISSION_TYPE_RALLY) == []


def test_int_and_plain_frames_are_the_same():
    sent = [_wp(seq=0)]
    assert compare_missions(sent, [replace(sent[0], frame=C.MAV_FRAME_GLOBAL_RELATIVE_ALT)], PX4) == []
    absolute = [replace(sent[0], frame=C.MAV_FRAME_GLOBAL)]
    assert _fields(compare_missions(sent, absolute, PX4)) == [(0, "frame")]


def test_current_is_state_not_content():
    assert compare_missions([_wp(seq=0)], [_wp(seq=0, current=1)], PX4) == []


# --- ArduPilot normalisations, each accepted for ArduPilot and caught for PX4 -------------------------
def test_ardupilot_seq0_is_its_own_home():
    sent = [_home(), _wp()]
    received = [replace(_home(), x=-353632621, y=1491652374, z=584.1), _wp()]
    assert compare_missions(sent, received, AP) == []
    assert (0, "x") in _fields(compare_missions(sent, received, PX4))


def test_ardupilot_rtl_frame_becomes_0_and_location_is_not_stored():
    rtl = MissionItem(seq=1, frame=C.MAV_FRAME_GLOBAL_RELATIVE_ALT, command=C.MAV_CMD_NAV_RETURN_TO_LAUNCH,
                      x=5, y=6, z=30.0)
    back = replace(rtl, frame=C.MAV_FRAME_GLOBAL, x=0, y=0, z=0.0)
    assert compare_missions([_home(), rtl], [_home(), back], AP) == []
    assert _fields(compare_missions([rtl], [back], PX4)) == [(1, "frame"), (1, "x"), (1, "y"), (1, "z")]


def test_ardupilot_positional_item_frame_change_is_caught():
    sent = [_home(), _wp()]
    got = [_home(), _wp(frame=C.MAV_FRAME_GLOBAL)]
    assert _fields(compare_missions(sent, got, AP)) == [(1, "frame")]


def test_the_issues_false_failures_verify():
    """ArduCopter: LOITER_TIME param3 0 -> 1, NAV_LAND NaN yaw -> 1; PX4: yaw via float32 radians,
    NAV_TAKEOFF pitch dropped."""
    loiter = _wp(command=C.MAV_CMD_NAV_LOITER_TIME, param1=5.0, param2=0.0, param3=0.0, param4=0.0)
    land = _wp(seq=2, command=C.MAV_CMD_NAV_LAND, param1=0.0, param2=0.0, param4=math.nan, z=0.0)
    sent = [_home(), loiter, land]
    got = [_home(), replace(loiter, param3=1.0, frame=C.MAV_FRAME_GLOBAL_RELATIVE_ALT),
           replace(land, param4=1.0, frame=C.MAV_FRAME_GLOBAL_RELATIVE_ALT)]
    assert compare_missions(sent, got, AP) == []
    assert _fields(compare_missions(sent, got, PX4)) == [(1, "param3"), (2, "param4")]
    takeoff = _wp(seq=0, command=C.MAV_CMD_NAV_TAKEOFF, param1=15.0, param2=0.0, param4=2.0)
    wp = _wp(param4=2.0)
    got = [replace(takeoff, param1=0.0, param4=1.9999998807907104), replace(wp, param4=1.9999998807907104)]
    assert compare_missions([takeoff, wp], got, PX4) == []
    assert _fields(compare_missions([takeoff, wp], got, AP)) == [(1, "param4")]  # AP keeps no yaw: 0


def test_a_value_neither_sent_nor_stored_is_caught_and_the_reason_says_what_is_stored():
    loiter = _wp(command=C.MAV_CMD_NAV_LOITER_TIME, param1=5.0, param2=0.0, param3=0.0, param4=0.0)
    diffs = compare_missions([_home(), loiter], [_home(), replace(loiter, param3=2.0)], AP)
    assert _fields(diffs) == [(1, "param3")]
    assert "ardupilot keeps 1.0" in str(diffs[0])


@pytest.mark.parametrize(("command", "sent_s", "received_s", "ok"), [
    (C.MAV_CMD_NAV_WAYPOINT, 2.7, 2.0, True),   # uint16 cmd.p1: truncated
    (C.MAV_CMD_NAV_WAYPOINT, 2.7, 3.0, False),  # ... never rounded
    (C.MAV_CMD_NAV_WAYPOINT, 2.7, 2.7, True),   # a firmware that keeps more holds the same mission
    (C.MAV_CMD_NAV_LOITER_TIME, 10.9, 10.0, True),
    (C.MAV_CMD_NAV_TAKEOFF, 2.7, 2.0, True),    # minimum pitch is cmd.p1 too
])
def test_ardupilot_whole_seconds_for_hold_and_loiter(command, sent_s, received_s, ok):
    kw = dict(command=command, param2=0.0, param3=1.0 if command == C.MAV_CMD_NAV_LOITER_TIME else 0.0,
              param4=0.0)
    sent = [_home(), _wp(param1=sent_s, **kw)]
    received = [_home(), _wp(param1=received_s, **kw)]
    assert (compare_missions(sent, received, AP) == []) is ok


def test_altitude_to_one_centimetre_and_ardupilot_whole_centimetres():
    sent = [_home(), _wp(z=12.3456)]
    assert compare_missions(sent, [_home(), _wp(z=12.34)], AP) == []  # int32 cm, truncated
    assert compare_missions(sent, [_home(), _wp(z=12.35)], AP) == []  # within 1 cm of what was sent
    assert _fields(compare_missions(sent, [_home(), _wp(z=12.36)], AP)) == [(1, "z")]
    assert _fields(compare_missions(sent, [_home(), _wp(z=12.33)], PX4)) == [(1, "z")]


def test_nan_params():
    sent = [_home(), _wp(command=C.MAV_CMD_NAV_LAND, param1=0.0, param2=0.0, param4=math.nan, z=0.0)]
    received = [_home(), replace(sent[1], param4=1.0)]  # AP_Mission: only a direction bit
    assert compare_missions(sent, received, AP) == []
    assert _fields(compare_missions(sent, received, PX4)) == [(1, "param4")]
    assert compare_missions(sent, sent, PX4) == []  # NaN == NaN
    assert _fields(compare_missions(sent, [_home(), replace(received[1], param4=5.0)], AP)) == [(1, "param4")]


def test_ardupilot_rally_altitude_is_whole_metres():
    sent = [MissionItem(seq=0, frame=C.MAV_FRAME_GLOBAL_RELATIVE_ALT, command=C.MAV_CMD_NAV_RALLY_POINT,
                        x=1, y=2, z=30.6, mission_type=MISSION_TYPE_RALLY)]
    received = [replace(sent[0], z=30.0)]
    assert compare_missions(sent, received, AP, mission_type=MISSION_TYPE_RALLY) == []  # not a home slot
    assert _fields(compare_missions(sent, received, PX4)) == [(0, "z")]
    assert _fields(compare_missions(sent, [replace(sent[0], x=2)], AP)) == [(0, "x")]


# --- real differences are always caught ---------------------------------------------------------------
def test_count_and_command_and_autocontinue_differences():
    sent = [_home(), _wp(), _wp(seq=2)]
    assert _fields(compare_missions(sent, sent[:2], AP)) == [(None, "count")]
    assert _fields(compare_missions(sent, [_home(), _wp(command=C.MAV_CMD_NAV_LAND), sent[2]], AP)) == [
        (1, "command")]
    assert _fields(compare_missions(sent, [_home(), _wp(autocontinue=0), sent[2]], AP)) == [
        (1, "autocontinue")]
    assert "seq 1: command sent 16, received 21" in str(
        compare_missions(sent, [_home(), _wp(command=C.MAV_CMD_NAV_LAND), sent[2]], AP)[0])


def test_ardupilot_always_reads_back_autocontinue_1():
    sent = [_home(), _wp(autocontinue=0)]
    assert compare_missions(sent, [_home(), _wp(autocontinue=1)], AP) == []
    assert _fields(compare_missions(sent, [_home(), _wp(autocontinue=1)], PX4)) == [(1, "autocontinue")]


def test_fence_and_rally_autocontinue_is_ignored():
    fence = [MissionItem(seq=0, frame=C.MAV_FRAME_GLOBAL, command=C.MAV_CMD_NAV_FENCE_CIRCLE_INCLUSION,
                         param1=100.0, x=1, y=2, mission_type=1)]
    assert compare_missions(fence, [replace(fence[0], autocontinue=0)], PX4) == []
    assert _fields(compare_missions(fence, [replace(fence[0], param1=90.0)], PX4)) == [(0, "param1")]


def _stored_readback(items, flavour):
    """What the vehicle reads back, by the storage table, through MISSION_ITEM_INT encoding."""
    out = [stored_item(it, flavour) for it in items]
    if flavour.reserves_home:
        out[0] = replace(items[0], x=-353632621, y=1491652374, z=584.09)  # its own home
    return _over_the_wire(out)


_paths = st.lists(st.tuples(st.floats(-500, 500), st.floats(-500, 500), st.floats(2, 120)),
                  min_size=1, max_size=15).map(np.array)


@settings(max_examples=40, deadline=None)
@given(_paths, st.floats(0, 30), st.sampled_from(["rtl", "land", "loiter"]), st.sampled_from(list(Flavour)),
       st.floats(-720, 720) | st.just(math.nan))
def test_the_stored_readback_of_any_built_mission_verifies(path, hold_s, end, flavour, yaw_deg):
    m = mission_from_path(path, ORIGIN, flavour=flavour, hold_time_s=hold_s, end=end, loiter_time_s=hold_s,
                          yaw_deg=yaw_deg)
    assert compare_missions(m, _stored_readback(m.items, flavour), flavour) == []


def test_the_medium_corpus_mission_verifies_on_both():
    medium = load_mission(CORPUS / "medium.waypoints")
    for flavour in Flavour:
        m = convert_flavour(medium, flavour)
        assert compare_missions(m, _stored_readback(m.items, flavour), flavour) == []


@settings(max_examples=60, deadline=None)
@given(_paths, st.sampled_from(list(Flavour)), st.data())
def test_any_single_corruption_of_a_positioned_item_is_caught(path, flavour, data):
    m = mission_from_path(path, ORIGIN, flavour=flavour)
    positioned = [it for it in m.nav_items if has_position(it.command) and it.command != C.MAV_CMD_NAV_LAND]
    target = data.draw(st.sampled_from(positioned))
    corruption = data.draw(st.sampled_from([
        {"x": target.x + 1}, {"y": target.y - 1}, {"z": target.z + 0.02},
        {"command": C.MAV_CMD_NAV_LOITER_UNLIM}, {"autocontinue": 0}, {"param1": target.param1 + 1.0}]))
    if "autocontinue" in corruption and flavour is AP:
        corruption = {"frame": C.MAV_FRAME_GLOBAL}  # AP keeps no autocontinue: nothing to corrupt there
    received = [replace(it, **corruption) if it.seq == target.seq else it
                for it in _stored_readback(m.items, flavour)]
    diffs = compare_missions(m.items, received, flavour)
    assert [d.seq for d in diffs] == [target.seq]
