"""The storage table: every kind of rule, the commands and frames of each flavour, refusals, the corpus."""

from __future__ import annotations

import math

import pytest
from pymavlink.dialects.v20 import common as C

from tests.data.missions import corpus
from uavnav.mission import Flavour, load_mission
from uavnav.mission.items import MISSION_TYPE_FENCE, MISSION_TYPE_MISSION, MISSION_TYPE_RALLY, MissionItem
from uavnav.mission.storage import (
    RULES,
    Keep,
    ParamRule,
    refusal,
    rule_for,
    stored_item,
    stored_param,
    supported_commands,
)

AP, PX4 = Flavour.ARDUPILOT, Flavour.PX4
NAN = math.nan
REL, ABS, MIS = C.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT, C.MAV_FRAME_GLOBAL, C.MAV_FRAME_MISSION


def _item(command: int, frame: int = REL, params=(0.0, 0.0, 0.0, 0.0), z: float = 20.0, seq: int = 1,
          mission_type: int = MISSION_TYPE_MISSION, **kw) -> MissionItem:
    return MissionItem(seq=seq, frame=frame, command=command, param1=params[0], param2=params[1],
                       param3=params[2], param4=params[3], x=473977420, y=85455940, z=z,
                       mission_type=mission_type, **kw)


@pytest.mark.parametrize(("rule", "sent", "read"), [
    (ParamRule(Keep.FLOAT), 4.3, 4.300000190734863),         # float32
    (ParamRule(Keep.FLOAT), NAN, NAN),
    (ParamRule(Keep.FIXED, 0.0), 2.7, 0.0),                  # not stored
    (ParamRule(Keep.UINT16), 2.7, 2.0),                      # truncated, not rounded
    (ParamRule(Keep.UINT16), 65536.0, 0.0),                  # modulo 2^16
    (ParamRule(Keep.UINT16), -1.0, 65535.0),                 # what a C cast does to a negative
    (ParamRule(Keep.INT16), -1.9, -1.0),
    (ParamRule(Keep.UINT8), 300.0, 44.0),
    (ParamRule(Keep.INT8), -1.0, -1.0),
    (ParamRule(Keep.ROUND_UINT16), 3.5, 4.0),                # (uint16_t)(x + 0.5f)
    (ParamRule(Keep.ROUND_UINT16), 3.4, 3.0),
    (ParamRule(Keep.BOOL), 0.5, 1.0),
    (ParamRule(Keep.BOOL), -3.0, 0.0),
    (ParamRule(Keep.BOOL), NAN, 0.0),
    (ParamRule(Keep.SIGN), 0.0, 1.0),                        # the issue's LOITER_TIME param3 0 -> 1
    (ParamRule(Keep.SIGN), -25.0, -1.0),
    (ParamRule(Keep.SIGN), NAN, 1.0),                        # the issue's NAV_LAND NaN yaw -> 1
    (ParamRule(Keep.SIGNED_UINT16), -12.6, -12.0),
    (ParamRule(Keep.SIGNED_UINT16), 12.6, 12.0),
    (ParamRule(Keep.CENTI_UINT16), 1.234, 1.2300000190734863),
    (ParamRule(Keep.TURNS), 2.4, 2.0),
    (ParamRule(Keep.TURNS), 0.5, 0.5),                       # below 1: stored in 1/256ths
    (ParamRule(Keep.TURNS), 300.0, 255.0),
    (ParamRule(Keep.TURNS_RADIUS), 30.5, 30.0),
    (ParamRule(Keep.TURNS_RADIUS), -400.0, -400.0),          # above 255 m: tens of metres
    (ParamRule(Keep.TURNS_RADIUS), 404.0, 400.0),
    (ParamRule(Keep.YAW_RADIANS), 2.0, 1.9999998807907104),  # the issue's PX4 yaw
    (ParamRule(Keep.YAW_RADIANS), -90.0, 270.0),             # wrapped to [0, 360)
    (ParamRule(Keep.YAW_RADIANS), 400.0, 39.9999885559082),   # as real PX4 reads it back
    (ParamRule(Keep.YAW_RADIANS), NAN, NAN),
])
def test_each_kind_of_param_rule(rule, sent, read):
    got = stored_param(rule, sent)
    assert (math.isnan(got) and math.isnan(read)) or got == read


def test_the_issues_false_failures_are_what_the_firmwares_store():
    loiter = stored_item(_item(C.MAV_CMD_NAV_LOITER_TIME, params=(5.0, 0.0, 0.0, 0.0)), AP)
    assert loiter.params() == (5.0, 0.0, 1.0, 0.0)
    land = stored_item(_item(C.MAV_CMD_NAV_LAND, params=(0.0, 0.0, 0.0, NAN), z=0.0), AP)
    assert land.param4 == 1.0
    takeoff = stored_item(_item(C.MAV_CMD_NAV_TAKEOFF, params=(15.0, 0.0, 0.0, 2.0)), PX4)
    assert (takeoff.param1, takeoff.param4) == (0.0, 1.9999998807907104)


def test_ardupilot_location_whole_centimetres_and_frames():
    wp = stored_item(_item(C.MAV_CMD_NAV_WAYPOINT, params=(2.7, 1.5, 0.5, -90.0), z=12.3456), AP)
    assert (wp.frame, wp.z, wp.params()) == (C.MAV_FRAME_GLOBAL_RELATIVE_ALT, pytest.approx(12.34, abs=1e-6),
                                             (2.0, 0.0, 0.0, 0.0))
    assert stored_item(_item(C.MAV_CMD_NAV_WAYPOINT, z=-1.005), AP).z == pytest.approx(-1.0, abs=1e-6)
    assert stored_item(_item(C.MAV_CMD_NAV_WAYPOINT, frame=MIS), AP).frame == ABS  # MISSION is absolute
    terrain = stored_item(_item(C.MAV_CMD_NAV_WAYPOINT, frame=C.MAV_FRAME_GLOBAL_TERRAIN_ALT_INT), AP)
    assert terrain.frame == C.MAV_FRAME_GLOBAL_TERRAIN_ALT
    rtl = stored_item(_item(C.MAV_CMD_NAV_RETURN_TO_LAUNCH, frame=REL, z=30.0), AP)
    assert (rtl.frame, rtl.x, rtl.y, rtl.z) == (ABS, 0, 0, 0.0)  # no location stored
    assert stored_item(_item(C.MAV_CMD_NAV_WAYPOINT, autocontinue=0), AP).autocontinue == 1
    home = _item(C.MAV_CMD_NAV_WAYPOINT, seq=0, params=(3.0, 0, 0, 0))
    assert stored_item(home, AP) == home  # the vehicle answers seq 0 with its own home


def test_fence_and_rally_records():
    vertex = _item(C.MAV_CMD_NAV_FENCE_POLYGON_VERTEX_INCLUSION, frame=ABS, params=(4.0, 0, 0, 0), z=12.0,
                   mission_type=MISSION_TYPE_FENCE)
    assert (stored_item(vertex, AP).z, stored_item(vertex, AP).autocontinue) == (0.0, 0)  # no altitude
    assert (stored_item(vertex, PX4).z, stored_item(vertex, PX4).autocontinue) == (12.0, 0)
    rel_vertex = _item(C.MAV_CMD_NAV_FENCE_POLYGON_VERTEX_INCLUSION, params=(4.0, 0, 0, 0),
                       mission_type=MISSION_TYPE_FENCE)
    assert stored_item(rel_vertex, PX4).frame == ABS  # read back into a zeroed mission_item_s
    rally = _item(C.MAV_CMD_NAV_RALLY_POINT, z=30.6, mission_type=MISSION_TYPE_RALLY)
    assert (stored_item(rally, AP).z, stored_item(rally, AP).autocontinue) == (30.0, 0)  # int16 metres
    assert (stored_item(rally, PX4).z, stored_item(rally, PX4).autocontinue) == (
        pytest.approx(30.6), 1)


def test_px4_frame_mission_items_keep_params_and_float32_positions():
    jump = stored_item(_item(C.MAV_CMD_DO_JUMP, frame=MIS, params=(3.0, 2.0, 7.5, NAN), z=0.0), PX4)
    assert (jump.params()[:3], math.isnan(jump.param4), jump.frame) == ((3.0, 2.0, 7.5), True, MIS)
    land_start = stored_item(_item(C.MAV_CMD_DO_LAND_START, frame=MIS), PX4)
    assert (land_start.x, land_start.y) == (473977408, 85455936)  # params[4..5] are floats
    roi = stored_item(_item(C.MAV_CMD_DO_SET_ROI, params=(3.0, 0, 0, 0)), PX4)
    assert roi.param1 == 0.0  # in a global frame the ROI mode is not written back
    roi_none = stored_item(_item(C.MAV_CMD_DO_SET_ROI, frame=MIS, params=(0.0, 5.0, 0, 0)), PX4)
    assert roi_none.param2 == 5.0


@pytest.mark.parametrize(("item", "flavour", "why"), [
    (_item(C.MAV_CMD_NAV_WAYPOINT, params=(NAN, 0, 0, 0)), AP, "NaN in param1"),
    (_item(C.MAV_CMD_DO_CHANGE_SPEED, frame=MIS, params=(1, 5, -1, NAN)), AP, "NaN in param4"),
    (_item(C.MAV_CMD_NAV_WAYPOINT, z=90000.0), AP, "altitude"),
    (_item(C.MAV_CMD_NAV_RALLY_POINT, z=40000.0, mission_type=MISSION_TYPE_RALLY), AP, "int16"),
    (_item(C.MAV_CMD_CONDITION_YAW, frame=MIS), PX4, "does not store command 115"),
    (_item(C.MAV_CMD_NAV_RETURN_TO_LAUNCH, frame=REL), PX4, "in frame 6"),  # PX4: frame MISSION only
    (_item(C.MAV_CMD_NAV_WAYPOINT, frame=C.MAV_FRAME_GLOBAL_TERRAIN_ALT), PX4, "in frame 10"),
    (_item(C.MAV_CMD_DO_SET_SERVO, frame=MIS), AP, "does not store command 183"),  # not in the table
    (_item(C.MAV_CMD_DO_SET_ROI, params=(1.0, 0, 0, 0)), PX4, "param1"),  # global: ROI_LOCATION only
    (_item(C.MAV_CMD_DO_SET_ROI, frame=MIS, params=(3.0, 0, 0, 0)), PX4, "param1"),
    (_item(C.MAV_CMD_NAV_FENCE_POLYGON_VERTEX_INCLUSION, params=(2.0, 0, 0, 0),
           mission_type=MISSION_TYPE_FENCE), PX4, "param1"),  # fewer than 3 vertices
    (_item(C.MAV_CMD_NAV_FENCE_POLYGON_VERTEX_INCLUSION, params=(300.0, 0, 0, 0),
           mission_type=MISSION_TYPE_FENCE), AP, "param1"),  # more than a uint8 holds
])
def test_what_each_firmware_refuses(item, flavour, why):
    reason = refusal(item, flavour)
    assert reason is not None and why in reason
    assert rule_for(item, flavour) is None or why in ("param1", "int16", "altitude") or "NaN" in why


def test_accepted_items_have_no_refusal_and_px4_takes_nan_anywhere():
    assert refusal(_item(C.MAV_CMD_NAV_LAND, params=(0, 0, 0, NAN)), AP) is None
    assert refusal(_item(C.MAV_CMD_DO_CHANGE_SPEED, frame=MIS, params=(1, 5, -1, NAN)), PX4) is None
    assert refusal(_item(C.MAV_CMD_NAV_RETURN_TO_LAUNCH, frame=REL), AP) is None  # AP: any frame


def test_an_unknown_command_keeps_what_the_wire_carries():
    it = _item(C.MAV_CMD_DO_SET_SERVO, frame=REL, params=(9.0, 1500.1, 0, 0), z=3.3)
    got = stored_item(it, AP)
    assert (got.frame, got.param2, got.z, got.x) == (C.MAV_FRAME_GLOBAL_RELATIVE_ALT,
                                                     1500.0999755859375, 3.299999952316284, it.x)


def _corpus_commands(flavour: Flavour) -> dict[int, set[tuple[int, int]]]:
    """mission_type -> {(command, frame)} in the flavour's corpus files."""
    out: dict[int, set[tuple[int, int]]] = {0: set(), 1: set(), 2: set()}
    for name in (f"{flavour}_commands.waypoints", f"{flavour}_commands.plan"):
        m = load_mission(corpus.HERE / name)
        for mtype in (0, 1, 2):
            items = m.items_of(mtype)[1:] if mtype == 0 else m.items_of(mtype)
            out[mtype] |= {(it.command, it.frame) for it in items}
    return out


@pytest.mark.parametrize("flavour", list(Flavour))
def test_the_corpus_has_every_command_and_every_rule_of_the_table(flavour):
    have = _corpus_commands(flavour)
    for mtype in (MISSION_TYPE_MISSION, MISSION_TYPE_FENCE, MISSION_TYPE_RALLY):
        assert set(supported_commands(flavour, mtype)) == {c for c, _ in have[mtype]}
    for (mtype, command), rules in RULES[flavour].items():
        for rule in rules:  # each alternative (PX4's DO_SET_ROI: global or MISSION frame) is exercised
            assert any(c == command and f in rule.frames for c, f in have[mtype]), (command, rule.location)


def test_corpus_files_are_what_the_generator_writes():
    for name, text in corpus.files().items():
        assert (corpus.HERE / name).read_text(encoding="utf-8") == text, (
            f"{name} is stale: run python -m tests.data.missions.corpus")
    medium = load_mission(corpus.HERE / "medium.waypoints")
    assert len(medium.items) == 120
    assert sum(it.command == C.MAV_CMD_NAV_LOITER_TIME for it in medium.items) == 12
