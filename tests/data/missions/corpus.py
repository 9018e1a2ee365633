"""The mission corpus the storage conformance tests upload: generated here, written beside this file.

Per flavour, one mission with every command :data:`uavnav.mission.storage.RULES` knows for it, with
values that exercise each rule (fractional times, negative radii, NaN and out-of-range yaw, positions on
items that keep none), in both file formats: QGC WPL 110 (``<flavour>_commands.waypoints``) and QGC
``.plan`` (``<flavour>_commands.plan``, which also carries a fence and rally points). Plus the issue's
``medium.waypoints`` (120 items, 12 of them NAV_LOITER_TIME). Regenerate with
``python -m tests.data.missions.corpus``; tests/unit/mission/test_storage.py checks the files are current.
"""

from __future__ import annotations

import math
from pathlib import Path

from pymavlink.dialects.v20 import common as C

from uavnav.mission import FenceCircle, FencePolygon, Flavour, HomePosition, Mission, RallyPoint
from uavnav.mission.formats.qgc_plan import mission_to_plan_dict
from uavnav.mission.formats.wpl import mission_to_wpl_text
from uavnav.mission.items import MissionItem, deg_to_e7
from uavnav.mission.mission import fence_to_items, home_item, rally_to_items

HERE = Path(__file__).parent
# ArduPilot SITL's default home (CMAC, Canberra); PX4 SIH's default home is near Zurich
HOMES = {Flavour.ARDUPILOT: HomePosition(-35.363261, 149.165230, 584.0),
         Flavour.PX4: HomePosition(47.397742, 8.545594, 488.0)}
NAN = math.nan
REL, ABS, MIS = C.MAV_FRAME_GLOBAL_RELATIVE_ALT, C.MAV_FRAME_GLOBAL, C.MAV_FRAME_MISSION


def _rows(flavour: Flavour) -> list[tuple[int, int, tuple[float, float, float, float], float]]:
    """(command, frame, params, alt_m) per item; positions are filled in along a line."""
    yaw = (-90.0, NAN, 400.0, 2.0)  # out-of-range, unset, wrapped, the 2.0
    common = [
        (C.MAV_CMD_NAV_TAKEOFF, REL, (15.0, 0.0, 0.0, yaw[3]), 12.345),
        (C.MAV_CMD_DO_CHANGE_SPEED, MIS, (1.0, 4.3, -1.0, 0.0), 0.0),
        (C.MAV_CMD_NAV_WAYPOINT, REL, (2.7, 1.5, 0.5, yaw[0]), 20.07),
        (C.MAV_CMD_NAV_WAYPOINT, ABS, (0.0, 2.0, 0.0, yaw[1]), 600.129),
        (C.MAV_CMD_NAV_LOITER_TIME, REL, (10.9, 0.0, 0.0, 0.0), 21.999),  # the param3 0 -> 1
        (C.MAV_CMD_NAV_LOITER_TIME, REL, (3.0, 1.0, -25.0, 1.0), 22.5),
        (C.MAV_CMD_NAV_LOITER_UNLIM, REL, (3.0, 0.0, -12.6, yaw[1]), 23.0),
        (C.MAV_CMD_NAV_LOITER_TO_ALT, REL, (1.0, -20.5, 5.0, 0.5), 24.0),
        (C.MAV_CMD_CONDITION_DELAY, MIS, (2.5, 0.0, 0.0, 0.0), 0.0),
        (C.MAV_CMD_DO_SET_ROI_LOCATION, REL, (1.0, 0.0, 0.0, 0.0), 5.25),
        (C.MAV_CMD_DO_SET_ROI, REL, (3.0, 0.0, 0.0, 0.0), 6.5),  # MAV_ROI_LOCATION
        (C.MAV_CMD_DO_SET_ROI, MIS, (0.0, 0.0, 0.0, 0.0), 0.0),  # MAV_ROI_NONE
        (C.MAV_CMD_DO_SET_ROI_NONE, MIS, (0.0, 0.0, 0.0, 0.0), 0.0),
        (C.MAV_CMD_DO_JUMP, MIS, (3.0, 2.0, 0.0, 0.0), 0.0),
        (C.MAV_CMD_NAV_VTOL_TAKEOFF, REL, (0.0, 0.0, 0.0, 10.0), 15.0),
        (C.MAV_CMD_NAV_VTOL_LAND, REL, (0.0, 0.0, 0.0, yaw[1]), 0.0),
        (C.MAV_CMD_NAV_WAYPOINT, REL, (0.0, 0.0, 0.0, yaw[2]), 25.4321),
    ]
    if flavour is Flavour.ARDUPILOT:
        return [
            *common,
            (C.MAV_CMD_NAV_LOITER_TURNS, REL, (2.4, 0.0, 30.5, 0.0), 26.0),
            (C.MAV_CMD_NAV_LOITER_TURNS, REL, (0.5, 0.0, -400.0, 1.0), 27.0),
            (C.MAV_CMD_NAV_SPLINE_WAYPOINT, REL, (3.3, 0.0, 0.0, 0.0), 28.0),
            (C.MAV_CMD_NAV_PAYLOAD_PLACE, REL, (1.234, 0.0, 0.0, 0.0), 0.0),
            (C.MAV_CMD_CONDITION_DISTANCE, REL, (30.0, 0.0, 0.0, 0.0), 9.0),  # a position it drops
            (C.MAV_CMD_CONDITION_YAW, MIS, (90.5, 10.0, -1.0, 1.0), 0.0),
            (C.MAV_CMD_DO_LAND_START, REL, (0.0, 0.0, 0.0, 0.0), 30.0),
            (C.MAV_CMD_NAV_LAND, REL, (0.0, 0.0, 0.0, yaw[1]), 0.0),  # the NaN yaw -> 1
            (C.MAV_CMD_NAV_RETURN_TO_LAUNCH, MIS, (0.0, 0.0, 0.0, 0.0), 0.0),
        ]
    return [
        *common,
        (C.MAV_CMD_CONDITION_DISTANCE, MIS, (30.0, 2.5, 0.0, 0.0), 0.0),  # "Empty" param2: kept
        (C.MAV_CMD_DO_LAND_START, MIS, (0.0, 0.0, 0.0, 0.0), 0.0),
        (C.MAV_CMD_NAV_LAND, REL, (5.0, 1.0, 0.0, -45.0), 0.0),
        (C.MAV_CMD_NAV_RETURN_TO_LAUNCH, MIS, (1.0, 0.0, 0.0, 0.0), 0.0),
    ]


def _fence_and_rally(home: HomePosition) -> tuple[tuple[MissionItem, ...], tuple[MissionItem, ...]]:
    lat, lon = home.lat_deg, home.lon_deg
    d = 0.002
    fence = fence_to_items(
        [FencePolygon(((lat - d, lon - d), (lat - d, lon + d), (lat + d, lon + d), (lat + d, lon - d))),
         FencePolygon(((lat + 0.0005, lon), (lat + 0.0007, lon + 0.0002), (lat + 0.0007, lon - 0.0002)),
                      inclusion=False)],
        [FenceCircle(lat, lon, 300.5), FenceCircle(lat - 0.001, lon - 0.001, 20.25, inclusion=False)])
    rally = rally_to_items([RallyPoint(lat + 0.001, lon + 0.001, 30.6), RallyPoint(lat - 0.0012, lon, 45.2)])
    return fence, rally


def commands_mission(flavour: Flavour) -> Mission:
    """Every command of ``flavour``'s table, with fence and rally points."""
    home = HOMES[flavour]
    items: list[MissionItem] = [home_item(home)] if flavour.reserves_home else []
    for k, (command, frame, p, alt) in enumerate(_rows(flavour)):
        at = frame != MIS or (flavour is Flavour.PX4 and command == C.MAV_CMD_DO_LAND_START)
        # PX4 keeps a frame-MISSION item's x/y as float32: give one a value that float32 rounds
        x, y = ((deg_to_e7(home.lat_deg + 0.0001 * k), deg_to_e7(home.lon_deg + 0.00013 * k)) if at
                else (0, 0))
        if command == C.MAV_CMD_DO_JUMP:
            p = (float(len(items) - 3), *p[1:])  # back to an earlier waypoint
        items.append(MissionItem(seq=len(items), frame=frame, command=command, param1=p[0], param2=p[1],
                                 param3=p[2], param4=p[3], x=x, y=y, z=alt))
    fence, rally = _fence_and_rally(home)
    return Mission(items=tuple(items), flavour=flavour, home=home, fence_items=fence, rally_items=rally)


def medium_mission(flavour: Flavour = Flavour.ARDUPILOT) -> Mission:
    """The issue's medium.waypoints: 120 items (home included), 12 of them NAV_LOITER_TIME."""
    home = HOMES[flavour]
    items: list[MissionItem] = [home_item(home)] if flavour.reserves_home else []
    items.append(MissionItem(seq=len(items), frame=REL, command=C.MAV_CMD_NAV_TAKEOFF, param4=NAN,
                             x=deg_to_e7(home.lat_deg), y=deg_to_e7(home.lon_deg), z=15.0))
    n = 0
    while len(items) < (119 if flavour.reserves_home else 118):
        n += 1
        x, y = deg_to_e7(home.lat_deg + 0.0001 * (n % 11)), deg_to_e7(home.lon_deg + 0.0001 * (n // 11))
        if n % 9 == 0 and n <= 108:
            items.append(MissionItem(seq=len(items), frame=REL, command=C.MAV_CMD_NAV_LOITER_TIME,
                                     param1=5.0, x=x, y=y, z=20.0 + 0.01 * n))
        else:
            items.append(MissionItem(seq=len(items), frame=REL, command=C.MAV_CMD_NAV_WAYPOINT,
                                     param2=2.0, param4=NAN, x=x, y=y, z=20.0 + 0.01 * n))
    items.append(MissionItem(seq=len(items), frame=REL, command=C.MAV_CMD_NAV_LAND, param4=NAN,
                             x=deg_to_e7(home.lat_deg), y=deg_to_e7(home.lon_deg), z=0.0))
    return Mission(items=tuple(items), flavour=flavour, home=home)


def files() -> dict[str, str]:
    """File name -> text of every corpus file."""
    import json

    out = {}
    for flavour in Flavour:
        m = commands_mission(flavour)
        wpl = Mission(items=m.items, flavour=flavour, home=m.home)
        out[f"{flavour}_commands.waypoints"] = mission_to_wpl_text(wpl)
        plan = json.dumps(mission_to_plan_dict(m), indent=4, allow_nan=False)
        out[f"{flavour}_commands.plan"] = plan + "\n"
    out["medium.waypoints"] = mission_to_wpl_text(medium_mission())
    return out


def write(directory: Path = HERE) -> list[Path]:
    """Write every corpus file into ``directory``."""
    paths = []
    for name, text in files().items():
        path = directory / name
        path.write_text(text, encoding="utf-8")
        paths.append(path)
    return paths


if __name__ == "__main__":
    for p in write():
        print(p)
