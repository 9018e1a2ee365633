"""QGC .plan and WPL 110 files: layout QGC / MAVProxy expect, exact round trips, named errors."""

from __future__ import annotations

import dataclasses
import json
import math
import re
import struct
from pathlib import Path

import pytest
from hypothesis import HealthCheck, given, settings
from pymavlink import mavwp
from pymavlink.dialects.v20 import common as mavlink

from uavnav.errors import MissionError, MissionFileError
from uavnav.mission import (
    FenceCircle,
    FencePolygon,
    Flavour,
    RallyPoint,
    load_mission,
    mission_from_path,
    save_mission,
)
from uavnav.mission.formats.qgc_plan import mission_to_plan_dict, plan_dict_to_mission
from uavnav.mission.formats.wpl import mission_to_wpl_text, wpl_text_to_mission
from uavnav.mission.items import MissionItem
from uavnav.mission.mission import HomePosition, Mission, home_item

from .conftest import ORIGIN, assert_same_items, missions

C = mavlink
_HS = [HealthCheck.function_scoped_fixture, HealthCheck.too_slow]


@pytest.fixture
def full_mission(path_enu_m, origin):
    return mission_from_path(
        path_enu_m, origin, flavour="px4", hold_time_s=2.0, end="land",
        geofence_polygons=[FencePolygon(((47.39, 8.54), (47.40, 8.54), (47.40, 8.55)))],
        geofence_circles=[FenceCircle(47.3977, 8.5456, 300.0, inclusion=False)],
        rally_points=[RallyPoint(47.398, 8.546, 30.0)])


# --- .plan layout ---------------------------------------------------------------------------------
def test_plan_has_the_layout_qgc_loads(full_mission, tmp_path):
    save_mission(full_mission, tmp_path / "m.plan")
    doc = json.loads((tmp_path / "m.plan").read_text(), parse_constant=lambda c: pytest.fail(c))
    assert (doc["fileType"], doc["version"], doc["groundStation"]) == ("Plan", 1, "uavnav")
    m = doc["mission"]
    assert (m["version"], m["firmwareType"], m["vehicleType"]) == (2, 12, 2)
    assert (m["cruiseSpeed"], m["hoverSpeed"]) == (15.0, 5.0)
    assert m["plannedHomePosition"] == [47.397742, 8.545594, 488.0]
    items = m["items"]
    assert [it["doJumpId"] for it in items] == list(range(1, len(items) + 1))
    takeoff = items[0]
    assert takeoff["type"] == "SimpleItem" and takeoff["command"] == C.MAV_CMD_NAV_TAKEOFF
    assert takeoff["frame"] == C.MAV_FRAME_GLOBAL_RELATIVE_ALT  # the plain frame QGC recognises
    assert takeoff["autoContinue"] is True and len(takeoff["params"]) == 7
    assert takeoff["params"][3] is None  # NaN yaw as null
    assert (takeoff["AltitudeMode"], takeoff["AMSLAltAboveTerrain"]) == (1, None)
    assert takeoff["Altitude"] == takeoff["params"][6]
    speed = items[1]
    assert speed["command"] == C.MAV_CMD_DO_CHANGE_SPEED and "AltitudeMode" not in speed
    fence = doc["geoFence"]
    assert fence["version"] == 2
    assert fence["polygons"] == [{"inclusion": True, "version": 1,
                                  "polygon": [[47.39, 8.54], [47.40, 8.54], [47.40, 8.55]]}]
    assert fence["circles"] == [{"circle": {"center": [47.3977, 8.5456], "radius": 300.0},
                                 "inclusion": False, "version": 1}]
    assert doc["rallyPoints"] == {"version": 2, "points": [[47.398, 8.546, 30.0]]}


def test_ardupilot_plan_keeps_home_out_of_items(path_enu_m, origin):
    ap = mission_from_path(path_enu_m, origin, flavour="ardupilot")
    doc = mission_to_plan_dict(ap)
    assert doc["mission"]["firmwareType"] == 3
    assert len(doc["mission"]["items"]) == len(ap.items) - 1
    assert doc["mission"]["items"][0]["command"] == C.MAV_CMD_NAV_TAKEOFF
    back = plan_dict_to_mission(doc)
    assert back.flavour is Flavour.ARDUPILOT and back.items[0] == ap.items[0]


@pytest.mark.parametrize("flavour", list(Flavour))
def test_do_jump_is_a_doJumpId_in_the_file_and_a_seq_on_the_wire(flavour):
    home = HomePosition(47.0, 8.0, 400.0)
    start = 1 if flavour.reserves_home else 0
    wp = [MissionItem(seq=start + k, frame=C.MAV_FRAME_GLOBAL_RELATIVE_ALT, command=C.MAV_CMD_NAV_WAYPOINT,
                      x=470000000 + k, y=80000000, z=20.0) for k in range(3)]
    jump = MissionItem(seq=start + 3, frame=C.MAV_FRAME_MISSION, command=C.MAV_CMD_DO_JUMP,
                       param1=float(start + 1), param2=2.0)
    items = ([home_item(home)] if flavour.reserves_home else []) + wp + [jump]
    mission = Mission(items=tuple(items), flavour=flavour, home=home)
    doc = mission_to_plan_dict(mission)
    file_items = doc["mission"]["items"]
    assert file_items[3]["params"][0] == file_items[1]["doJumpId"] == 2
    assert plan_dict_to_mission(doc) == mission
    wpl_back = wpl_text_to_mission(mission_to_wpl_text(mission), flavour=flavour)
    assert_same_items(wpl_back.items, mission.items)


# --- WPL layout and third-party readers -----------------------------------------------------------
def test_wpl_lines_are_12_tab_separated_columns_with_home_first(path_enu_m, origin):
    m = mission_from_path(path_enu_m, origin, flavour="px4")
    lines = mission_to_wpl_text(m).splitlines()
    assert lines[0] == "QGC WPL 110"
    rows = [ln.split("\t") for ln in lines[1:]]
    assert all(len(r) == 12 for r in rows)
    assert rows[0][:4] == ["0", "0", "0", "16"] and rows[0][8:11] == ["47.3977420", "8.5455940", "488.0"]
    assert [int(r[0]) for r in rows] == list(range(len(m.items) + 1))
    assert rows[1][3] == str(C.MAV_CMD_NAV_TAKEOFF) and rows[1][7] == "NaN"


@pytest.mark.parametrize("flavour", list(Flavour))
def test_mavproxy_mavwp_loads_our_wpl(path_enu_m, origin, tmp_path, flavour):
    m = mission_from_path(path_enu_m, origin, flavour=flavour, end="loiter", loiter_time_s=10.0)
    save_mission(m, tmp_path / "m.waypoints")
    loader = mavwp.MAVWPLoader()
    ap_items = m.items if flavour.reserves_home else (None, *m.items)
    assert loader.load(str(tmp_path / "m.waypoints")) == len(ap_items)
    for k, ours in enumerate(ap_items):
        w = loader.wp(k)
        if ours is None:  # PX4: line 0 is the planned home
            assert (w.x, w.y, w.z) == pytest.approx((origin.lat_deg, origin.lon_deg, origin.alt_m), abs=1e-9)
            continue
        assert (w.seq, w.command, w.autocontinue) == (k, ours.command, ours.autocontinue)
        assert round(w.x * 1e7) == ours.x and round(w.y * 1e7) == ours.y
        assert w.z == pytest.approx(ours.z, abs=0.01)
        assert [w.param1, w.param2, w.param3, w.param4] == pytest.approx(list(ours.params()), nan_ok=True)


def test_we_read_what_mavwp_saves(path_enu_m, origin, tmp_path):
    m = mission_from_path(path_enu_m, origin, flavour="ardupilot")
    save_mission(m, tmp_path / "ours.waypoints")
    loader = mavwp.MAVWPLoader()
    loader.load(str(tmp_path / "ours.waypoints"))
    loader.save(str(tmp_path / "theirs.txt"))  # %f: 6 decimals, so ~0.1 m
    back = load_mission(tmp_path / "theirs.txt")
    assert [it.command for it in back.items] == [it.command for it in m.items]
    for a, b in zip(back.items, m.items, strict=True):
        assert abs(a.x - b.x) <= 5 and abs(a.y - b.y) <= 5 and abs(a.z - b.z) < 1e-5


def test_wpl_refuses_fence_and_rally_rather_than_dropping_them(full_mission, tmp_path):
    with pytest.raises(MissionError, match="plan"):
        save_mission(full_mission, tmp_path / "m.waypoints")


# --- round trips ----------------------------------------------------------------------------------
@settings(max_examples=60, deadline=None, suppress_health_check=_HS)
@given(missions())
def test_plan_round_trip_is_exact(tmp_path, mission):
    save_mission(mission, tmp_path / "rt.plan")
    back = load_mission(tmp_path / "rt.plan", allow_implausible=True)
    assert back.flavour is mission.flavour and back.home == mission.home
    assert_same_items(back.items, mission.items, compare_current=False)  # .plan does not store current
    assert back.fence_items == mission.fence_items and back.rally_items == mission.rally_items
    assert back.cruise_speed_m_s == mission.cruise_speed_m_s
    assert back.hover_speed_m_s == mission.hover_speed_m_s


@settings(max_examples=60, deadline=None, suppress_health_check=_HS)
@given(missions(with_fence_rally=False))
def test_wpl_round_trip_is_exact(tmp_path, mission):
    save_mission(mission, tmp_path / "rt.waypoints")
    back = load_mission(tmp_path / "rt.waypoints", flavour=mission.flavour, allow_implausible=True)
    # home is line 0's item: its altitude is a float32 on the wire, as every z
    assert (back.home is None) == (mission.home is None)
    if mission.home is not None:
        assert (back.home.lat_deg, back.home.lon_deg) == (mission.home.lat_deg, mission.home.lon_deg)
        assert struct.pack("<f", back.home.alt_m) == struct.pack("<f", mission.home.alt_m)
    assert_same_items(back.items, mission.items)


def test_round_trip_meets_1e7_deg_and_1_cm_from_a_built_mission(full_mission, tmp_path):
    save_mission(full_mission, tmp_path / "a.plan")
    back = load_mission(tmp_path / "a.plan")
    for a, b in zip(back.items, full_mission.items, strict=True):
        assert a.x == b.x and a.y == b.y  # degE7 exactly = 1e-7 deg
        assert abs(a.z - b.z) <= 0.01
    no_fence = dataclasses.replace(full_mission, fence_items=(), rally_items=())
    save_mission(no_fence, tmp_path / "a.txt")
    assert_same_items(load_mission(tmp_path / "a.txt", flavour="px4").items, no_fence.items)


# --- malformed files ------------------------------------------------------------------------------
def _plan(tmp_path: Path, mutate) -> Path:
    m = mission_from_path([[0, 0, 10], [10, 10, 10]], ORIGIN)
    doc = mission_to_plan_dict(m)
    mutate(doc)
    p = tmp_path / "bad.plan"
    p.write_text(json.dumps(doc) if not isinstance(doc, str) else doc)
    return p


def _expect(path: Path, *fragments: str) -> MissionFileError:
    with pytest.raises(MissionFileError) as info:
        load_mission(path)
    text = str(info.value)
    assert str(path) in text
    for frag in fragments:
        assert frag in text, text
    assert info.value.exit_code == 2
    return info.value


def test_bad_json_names_line_and_column(tmp_path):
    p = tmp_path / "bad.plan"
    p.write_text('{\n  "fileType": "Plan",\n  "version": 1,,\n}')
    _expect(p, "line 3 column", "not valid JSON")


def test_nan_token_is_refused(tmp_path):
    p = tmp_path / "bad.plan"
    p.write_text('{"fileType": "Plan", "version": NaN}')
    _expect(p, "NaN", "null")


def _set(path_keys, value):
    def mutate(doc):
        d = doc
        for k in path_keys[:-1]:
            d = d[k]
        d[path_keys[-1]] = value
    return mutate


def _del(path_keys):
    def mutate(doc):
        d = doc
        for k in path_keys[:-1]:
            d = d[k]
        del d[path_keys[-1]]
    return mutate


@pytest.mark.parametrize(("mutate", "fragments"), [
    (_set(["fileType"], "Mission"), ["fileType", "'Mission'", '"Plan"']),
    (_set(["version"], 2), ["version", "expected 1"]),
    (_set(["mission", "version"], 1), ["mission.version", "expected 2"]),
    (_del(["mission", "items"]), ["mission.items", "missing"]),
    (_del(["mission", "firmwareType"]), ["mission.firmwareType", "missing"]),
    (_del(["mission", "items", 0, "command"]), ["mission.items[0].command", "missing"]),
    (_set(["mission", "items", 1, "frame"], "2"), ["mission.items[1].frame", "a string", "a number"]),
    (_set(["mission", "items", 0, "autoContinue"], 1), ["mission.items[0].autoContinue", "true or false"]),
    (_set(["mission", "items", 0, "command"], 16.5), ["mission.items[0].command", "an integer"]),
    (_set(["mission", "items", 0, "params"], [0, 0, 0, 0, 47.0, 8.0]), ["mission.items[0].params",
                                                                        "6 values", "exactly 7"]),
    (_set(["mission", "items", 0, "params"], "0,0"), ["mission.items[0].params", "a JSON array"]),
    (_set(["mission", "items", 0, "params", 4], None), ["mission.items[0].params[4]", "NaN is not allowed"]),
    (_set(["mission", "items", 0, "params", 5], 200.0), ["mission.items[0].params[5]", "[-180, 180]"]),
    (_set(["mission", "plannedHomePosition"], [47.0, None, 3.0]), ["plannedHomePosition[1]", "null"]),
    (_set(["mission", "plannedHomePosition"], [47.0, 8.0]), ["plannedHomePosition", "exactly 3"]),
    (_set(["mission", "cruiseSpeed"], None), ["mission.cruiseSpeed", "NaN is not allowed"]),
    (_set(["mission", "items", 0, "type"], "ComplexItem"), ["mission.items[0].type", "SimpleItem"]),
    (_set(["mission", "items", 0], []), ["mission.items[0]", "a JSON object"]),
    (_set(["geoFence", "version"], 1), ["geoFence.version", "expected 2"]),
    (_set(["geoFence", "polygons"], [{"inclusion": True, "version": 1, "polygon": [[1, 2], [3, 4]]}]),
     ["geoFence.polygons[0].polygon", "at least 3"]),
    (_set(["geoFence", "circles"], [{"inclusion": True, "version": 1, "circle": {"center": [1, 2]}}]),
     ["geoFence.circles[0].circle.radius", "missing"]),
    (_set(["rallyPoints", "points"], [[47.0, 8.0]]), ["rallyPoints.points[0]", "exactly 3"]),
    (_set(["mission", "items", 1], {"type": "SimpleItem", "command": C.MAV_CMD_DO_JUMP, "frame": 2,
                                    "autoContinue": True, "params": [99, 1, 0, 0, 0, 0, 0]}),
     ["mission.items[1].params[0]", "DO_JUMP target doJumpId 99.0"]),
])
def test_malformed_plan_names_the_field(tmp_path, mutate, fragments):
    _expect(_plan(tmp_path, mutate), *fragments)


def _wpl(tmp_path: Path, text: str, name: str = "bad.waypoints") -> Path:
    p = tmp_path / name
    p.write_text(text)
    return p


GOOD_ROW = "0\t0\t0\t16\t0\t0\t0\t0\t47.3977420\t8.5455940\t488.0\t1"


@pytest.mark.parametrize(("text", "fragments"), [
    ("QGC WPL 100\n" + GOOD_ROW + "\n", ["line 1", "'QGC WPL 100'", "QGC WPL 110"]),
    ("", ["line 1", "empty file"]),
    ("QGC WPL 110\n" + GOOD_ROW + "\t9\n", ["line 2", "13 columns", "12 tab-separated"]),
    ("QGC WPL 110\n" + GOOD_ROW + "\n1\t0\t3\t16\t0\t0\t0\n", ["line 3", "7 columns"]),
    ("QGC WPL 110\n" + GOOD_ROW.replace("47.3977420", "north") + "\n", ["line 2", "LATITUDE", "'north'",
                                                                         "a number"]),
    ("QGC WPL 110\n" + GOOD_ROW.replace("\t16\t", "\tWP\t") + "\n", ["line 2", "COMMAND", "an integer"]),
    ("QGC WPL 110\n" + GOOD_ROW.replace("47.3977420", "NaN") + "\n", ["line 2", "LATITUDE", "finite"]),
    ("QGC WPL 110\n" + GOOD_ROW.replace("47.3977420", "97.0") + "\n", ["line 2", "[-90, 90]"]),
    ("QGC WPL 110\n" + GOOD_ROW + "\n" + GOOD_ROW + "\n", ["line 3", "INDEX is 0", "expected 1"]),
])
def test_malformed_wpl_names_the_line(tmp_path, text, fragments):
    _expect(_wpl(tmp_path, text), *fragments)


def test_wpl_tolerates_comments_blank_lines_crlf_and_spaces(tmp_path):
    text = ("QGC WPL 110\r\n# home\r\n" + GOOD_ROW + "\r\n\r\n"
            + "1 0 3 16 0 0 0 0 47.3977420 8.5455940 20.0 1\r\n")
    m = load_mission(_wpl(tmp_path, text))
    assert [it.seq for it in m.items] == [0, 1] and m.items[1].z == 20.0


def test_mission_planner_command_0_home_line_reads_as_a_waypoint(tmp_path):
    m = load_mission(_wpl(tmp_path, "QGC WPL 110\n" + GOOD_ROW.replace("\t16\t", "\t0\t", 1) + "\n"))
    assert m.items[0].command == C.MAV_CMD_NAV_WAYPOINT
    assert m.home == HomePosition(47.397742, 8.545594, 488.0)


def test_unknown_suffix_and_missing_file(tmp_path):
    with pytest.raises(MissionFileError, match=r"\.kml.*expected a \.plan"):
        load_mission(tmp_path / "m.kml")
    with pytest.raises(MissionFileError, match="cannot be read"):
        load_mission(tmp_path / "absent.plan")
    with pytest.raises(MissionFileError, match="cannot be read"):
        load_mission(tmp_path / "absent.waypoints")


def test_nan_params_survive_both_formats(tmp_path):
    item = MissionItem(seq=0, frame=C.MAV_FRAME_GLOBAL_RELATIVE_ALT, command=C.MAV_CMD_NAV_WAYPOINT,
                       param4=math.nan, x=1, y=2, z=10.0)  # NAV_WAYPOINT param4: "NaN = current yaw mode"
    m = Mission(items=(item,), flavour=Flavour.PX4, home=HomePosition(0.0, 0.0, 0.0))
    for name in ("n.plan", "n.waypoints"):
        save_mission(m, tmp_path / name)
        back = load_mission(tmp_path / name, flavour="px4")
        assert_same_items(back.items, m.items)


@pytest.mark.parametrize(("field", "where"), [("param1", ("params[0]", "PARAM1")),
                                             ("z", ("params[6]", "ALTITUDE"))])
def test_nan_where_the_command_gives_it_no_meaning_is_refused(tmp_path, field, where):
    item = MissionItem(seq=0, frame=C.MAV_FRAME_GLOBAL_RELATIVE_ALT, command=C.MAV_CMD_NAV_WAYPOINT,
                       x=1, y=2, **{"z": 10.0, field: math.nan})
    m = Mission(items=(item,), flavour=Flavour.PX4, home=HomePosition(0.0, 0.0, 0.0))
    for name, fragment in zip(("n.plan", "n.waypoints"), where, strict=True):
        save_mission(m, tmp_path / name)
        with pytest.raises(MissionFileError, match=rf"{name}: .*{re.escape(fragment)}"):
            load_mission(tmp_path / name, flavour="px4")


# A plan in the shape QGroundControl 4.x saves (keys we do not write included: globalPlanAltitudeMode,
# breachReturn, a DO_JUMP by doJumpId, a terrain-calculated altitude, an exclusion polygon).
QGC_SAVED = """{
    "fileType": "Plan",
    "geoFence": {
        "breachReturn": [47.3975, 8.5452, 30],
        "circles": [{"circle": {"center": [47.3980, 8.5460], "radius": 120.5}, "inclusion": true,
                     "version": 1}],
        "polygons": [{"inclusion": false, "polygon": [[47.3970, 8.5450], [47.3972, 8.5450],
                                                      [47.3972, 8.5453], [47.3970, 8.5453]],
                      "version": 1}],
        "version": 2
    },
    "groundStation": "QGroundControl",
    "mission": {
        "cruiseSpeed": 15,
        "firmwareType": 12,
        "globalPlanAltitudeMode": 1,
        "hoverSpeed": 5,
        "items": [
            {"AMSLAltAboveTerrain": null, "Altitude": 50, "AltitudeMode": 1, "autoContinue": true,
             "command": 22, "doJumpId": 1, "frame": 3,
             "params": [0, 0, 0, null, 47.3977419, 8.5455938, 50], "type": "SimpleItem"},
            {"AMSLAltAboveTerrain": 536.2, "Altitude": 48.2, "AltitudeMode": 3, "autoContinue": true,
             "command": 16, "doJumpId": 2, "frame": 0,
             "params": [0, 0, 0, null, 47.3982, 8.5461, 536.2], "type": "SimpleItem"},
            {"autoContinue": true, "command": 177, "doJumpId": 3, "frame": 2,
             "params": [2, 3, 0, 0, 0, 0, 0], "type": "SimpleItem"},
            {"autoContinue": true, "command": 20, "doJumpId": 4, "frame": 2,
             "params": [0, 0, 0, 0, 0, 0, 0], "type": "SimpleItem"}
        ],
        "plannedHomePosition": [47.3977419, 8.5455938, 487.9],
        "vehicleType": 2,
        "version": 2
    },
    "rallyPoints": {"points": [[47.3979, 8.5449, 40]], "version": 2},
    "version": 1
}
"""


def test_reads_a_plan_as_qgroundcontrol_saves_it(tmp_path):
    p = tmp_path / "qgc.plan"
    p.write_text(QGC_SAVED)
    m = load_mission(p)
    assert m.flavour is Flavour.PX4 and m.home == HomePosition(47.3977419, 8.5455938, 487.9)
    assert [it.command for it in m.items] == [22, 16, C.MAV_CMD_DO_JUMP, 20]
    assert (m.items[0].x, m.items[0].y, m.items[0].z) == (473977419, 85455938, 50.0)
    assert math.isnan(m.items[0].param4)
    assert m.items[1].frame == C.MAV_FRAME_GLOBAL and m.items[1].z == 536.2  # params[6] is the wire value
    assert m.items[2].param1 == 1.0 and m.items[2].param2 == 3.0  # doJumpId 2 -> PX4 seq 1
    assert m.fence_polygons() == [FencePolygon(((47.3970, 8.5450), (47.3972, 8.5450), (47.3972, 8.5453),
                                                (47.3970, 8.5453)), inclusion=False)]
    assert m.fence_circles() == [FenceCircle(47.3980, 8.5460, 120.5, inclusion=True)]
    assert m.rally_points() == [RallyPoint(47.3979, 8.5449, 40.0)]
    ap = load_mission(p, flavour="ardupilot")  # the same plan for ArduPilot: home slot added, jump shifted
    assert ap.items[0].command == C.MAV_CMD_NAV_WAYPOINT and ap.items[3].param1 == 2.0
    # and what we write from it is what we read
    save_mission(m, tmp_path / "again.plan")
    again = load_mission(tmp_path / "again.plan")
    assert_same_items(again.items, m.items)
    assert again.fence_items == m.fence_items and again.rally_items == m.rally_items
