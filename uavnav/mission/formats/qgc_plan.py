"""QGroundControl ``.plan`` files (JSON), read and written.

Layout (QGC dev guide "Plan File Format"; QGC's MissionController::_loadJsonMissionFileV2 and
MissionItem::load are what a file must satisfy)::

    {"fileType": "Plan", "version": 1, "groundStation": "...",
     "mission": {"version": 2, "firmwareType": 12|3, "vehicleType": 2, "cruiseSpeed", "hoverSpeed",
                 "plannedHomePosition": [lat, lon, alt_amsl],
                 "items": [{"type": "SimpleItem", "command", "frame", "params": [p1..p4, lat, lon, alt],
                            "autoContinue": bool, "doJumpId": 1.., "AltitudeMode", "Altitude",
                            "AMSLAltAboveTerrain"}]},
     "geoFence": {"version": 2, "polygons": [{"inclusion", "polygon": [[lat, lon], ...], "version": 1}],
                  "circles": [{"circle": {"center": [lat, lon], "radius"}, "inclusion", "version": 1}]},
     "rallyPoints": {"version": 2, "points": [[lat, lon, rel_alt], ...]}}

Conventions that matter for a round trip with a vehicle:
- QGC never stores ArduPilot's seq-0 home in ``items``: it is ``plannedHomePosition`` and QGC inserts it
  on upload. So for ArduPilot the first item is dropped on write and rebuilt from the home on read.
- ``params`` has 7 values, NaN written as null (JSON has no NaN). Lat/lon may not be null.
- Frames are written in their plain form (GLOBAL_RELATIVE_ALT, not ..._INT): QGC only recognises those
  (MissionItem::relativeAltitude checks frame == 3). ``current`` is vehicle state and is not stored.
- DO_JUMP's param1 is a ``doJumpId`` in the file and a seq on the wire; both are translated.
- Only SimpleItem is supported; ComplexItem (surveys) is refused with a clear error.
"""

from __future__ import annotations

import json
import math
from dataclasses import replace
from pathlib import Path
from typing import Any

from pymavlink.dialects.v20 import common as mavlink

from uavnav.errors import MissionError, MissionFileError
from uavnav.mission.formats._check import FieldReader
from uavnav.mission.items import (
    MissionItem,
    canonical_frame,
    deg_to_e7,
    has_position,
    wire_float,
)
from uavnav.mission.mission import (
    FenceCircle,
    FencePolygon,
    Flavour,
    HomePosition,
    Mission,
    RallyPoint,
    fence_to_items,
    items_to_fence,
    items_to_rally,
    rally_to_items,
)
from uavnav.mission.validate import validate_items
from uavnav.safe_parse import load_json, read_bounded

GROUND_STATION = "uavnav"
#: 65,535 items as QGC writes them (indented, ~700 bytes each) fit
MAX_FILE_BYTES = 64 * 1024 * 1024
# MissionItem field -> where a SimpleItem keeps it
_KEY_OF = {"param1": "params[0]", "param2": "params[1]", "param3": "params[2]", "param4": "params[3]",
           "x": "params[4]", "y": "params[5]", "z": "params[6]", "command": "command", "frame": "frame",
           "autocontinue": "autoContinue", "current": "(current)", "seq": "(seq)", "mission_type": "(type)"}
_HOME_KEY = {"x": "[0]", "y": "[1]", "z": "[2]"}
# QGroundControlQmlGlobal::AltMode: 1 relative, 2 absolute, 4 terrain frame.
_ALTITUDE_MODE = {mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT: 1, mavlink.MAV_FRAME_GLOBAL: 2,
                  mavlink.MAV_FRAME_GLOBAL_TERRAIN_ALT: 4}


def _null(x: float) -> float | None:
    return None if math.isnan(x) else wire_float(x)


def _home_of(mission: Mission) -> HomePosition:
    if mission.home is not None:
        return mission.home
    if mission.flavour.reserves_home and mission.items:
        h = mission.items[0]
        return HomePosition(h.lat_deg, h.lon_deg, h.z)
    return HomePosition(0.0, 0.0, 0.0)  # unknown home: QGC shows (0, 0) and lets the user move it


def mission_to_plan_dict(mission: Mission) -> dict[str, Any]:
    """The .plan JSON document (a dict) for ``mission``."""
    nav = mission.nav_items
    offset = 0 if mission.flavour.reserves_home else 1  # doJumpId = wire seq + offset
    items = []
    for index, item in enumerate(nav):
        frame = canonical_frame(item.frame)
        p1 = item.param1
        if item.command == mavlink.MAV_CMD_DO_JUMP and math.isfinite(p1):
            p1 = p1 + offset
        entry: dict[str, Any] = {
            "type": "SimpleItem", "autoContinue": bool(item.autocontinue), "command": item.command,
            "doJumpId": index + 1, "frame": frame,
            "params": [_null(p1), _null(item.param2), _null(item.param3), _null(item.param4),
                       item.x / 1e7, item.y / 1e7, _null(item.z)],
        }
        if has_position(item.command) and frame in _ALTITUDE_MODE:
            entry.update(AltitudeMode=_ALTITUDE_MODE[frame], Altitude=_null(item.z),
                         AMSLAltAboveTerrain=None)
        items.append(entry)
    home = _home_of(mission)
    polygons, circles = items_to_fence(mission.fence_items)
    return {
        "fileType": "Plan", "version": 1, "groundStation": GROUND_STATION,
        "mission": {
            "version": 2, "firmwareType": mission.flavour.firmware_type,
            "vehicleType": mission.vehicle_type, "cruiseSpeed": mission.cruise_speed_m_s,
            "hoverSpeed": mission.hover_speed_m_s,
            "plannedHomePosition": [home.lat_deg, home.lon_deg, home.alt_m], "items": items,
        },
        "geoFence": {
            "version": 2,
            "polygons": [{"inclusion": p.inclusion, "polygon": [[lat, lon] for lat, lon in p.vertices_deg],
                          "version": 1} for p in polygons],
            "circles": [{"circle": {"center": [c.lat_deg, c.lon_deg], "radius": c.radius_m},
                         "inclusion": c.inclusion, "version": 1} for c in circles],
        },
        "rallyPoints": {"version": 2,
                        "points": [[r.lat_deg, r.lon_deg, r.rel_alt_m] for r in items_to_rally(
                            mission.rally_items)]},
    }


def write_plan(mission: Mission, path: str | Path) -> None:
    """Write ``mission`` as a QGroundControl .plan file."""
    text = json.dumps(mission_to_plan_dict(mission), indent=4, allow_nan=False)
    Path(path).write_text(text + "\n", encoding="utf-8")


def read_plan(path: str | Path, *, allow_implausible: bool = False) -> Mission:
    """Read a QGroundControl .plan file; malformed input and items that fail uavnav.mission.validate
    raise MissionFileError naming the JSON path of the field."""
    source = str(path)
    r = FieldReader(source)
    data = read_bounded(path, MAX_FILE_BYTES, what=".plan file", error=MissionFileError)
    try:
        text = data.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise r.fail("<file>", f"is not UTF-8 ({exc.reason} at byte {exc.start})",
                     "a UTF-8 .plan file") from None
    doc = load_json(text, source=source, error=MissionFileError)
    return plan_dict_to_mission(doc, source, allow_implausible=allow_implausible)


def plan_dict_to_mission(doc: Any, source: str = "<plan>", *, allow_implausible: bool = False) -> Mission:
    """A parsed .plan document -> Mission (validated like QGC's loader, then by uavnav.mission.validate,
    with named errors)."""
    r = FieldReader(source)
    doc = r.obj(doc, "<document>")
    file_type = r.key(doc, "fileType", "")
    if file_type != "Plan":
        raise r.fail("fileType", f"is {file_type!r}", '"Plan"')
    r.version(doc, "", 1)
    m = r.obj(r.key(doc, "mission", ""), "mission")
    r.version(m, "mission", 2)
    flavour = Flavour.from_firmware_type(r.int_(r.key(m, "firmwareType", "mission"),
                                                "mission.firmwareType"))
    vehicle_type = r.int_(r.key(m, "vehicleType", "mission", mavlink.MAV_TYPE_QUADROTOR),
                          "mission.vehicleType")
    cruise = r.num(r.key(m, "cruiseSpeed", "mission", 15.0), "mission.cruiseSpeed")
    hover = r.num(r.key(m, "hoverSpeed", "mission", 5.0), "mission.hoverSpeed")
    hp = r.arr(r.key(m, "plannedHomePosition", "mission"), "mission.plannedHomePosition", 3)
    home = HomePosition(r.lat(hp[0], "mission.plannedHomePosition[0]"),
                        r.lon(hp[1], "mission.plannedHomePosition[1]"),
                        r.num(hp[2], "mission.plannedHomePosition[2]"))
    raw_items = r.arr(r.key(m, "items", "mission"), "mission.items")

    items: list[MissionItem] = []
    if flavour.reserves_home:
        items.append(MissionItem(seq=0, frame=mavlink.MAV_FRAME_GLOBAL, command=mavlink.MAV_CMD_NAV_WAYPOINT,
                                 x=deg_to_e7(home.lat_deg), y=deg_to_e7(home.lon_deg), z=home.alt_m))
    paths = ["mission.plannedHomePosition"] if flavour.reserves_home else []  # seq -> JSON path
    jump_ids: dict[int, int] = {}
    jumps: list[tuple[int, str]] = []
    if len(raw_items) + len(paths) > 0xFFFF:
        raise r.fail("mission.items", f"has {len(raw_items):,} items",
                     f"at most {0xFFFF - len(paths):,} (MISSION_COUNT is uint16)")
    for i, raw in enumerate(raw_items):
        f = f"mission.items[{i}]"
        obj = r.obj(raw, f)
        kind = r.key(obj, "type", f)
        if kind != "SimpleItem":
            raise r.fail(f"{f}.type", f"is {kind!r}", '"SimpleItem" (ComplexItem is not supported)')
        command = r.int_(r.key(obj, "command", f), f"{f}.command")
        frame = r.int_(r.key(obj, "frame", f), f"{f}.frame")
        auto = r.bool_(r.key(obj, "autoContinue", f), f"{f}.autoContinue")
        params = r.arr(r.key(obj, "params", f), f"{f}.params", 7)
        p = [r.num(params[k], f"{f}.params[{k}]", nullable=True) for k in range(4)]
        lat = r.lat(params[4], f"{f}.params[4]")
        lon = r.lon(params[5], f"{f}.params[5]")
        z = r.num(params[6], f"{f}.params[6]", nullable=True)
        for key in ("AltitudeMode", "Altitude", "AMSLAltAboveTerrain"):
            if key in obj:
                r.num(obj[key], f"{f}.{key}", nullable=key != "AltitudeMode")
        seq = len(items)
        if "doJumpId" in obj:
            jump_ids.setdefault(r.int_(obj["doJumpId"], f"{f}.doJumpId"), seq)
        if command == mavlink.MAV_CMD_DO_JUMP:
            jumps.append((seq, f))
        items.append(MissionItem(seq=seq, frame=frame, command=command, autocontinue=int(auto),
                                 param1=p[0], param2=p[1], param3=p[2], param4=p[3],
                                 x=deg_to_e7(lat), y=deg_to_e7(lon), z=z))
        paths.append(f)
    for seq, f in jumps:  # DO_JUMP param1: doJumpId in the file -> seq on the wire
        target = items[seq].param1
        if not math.isfinite(target) or int(target) not in jump_ids:
            raise r.fail(f"{f}.params[0]", f"DO_JUMP target doJumpId {target} is not in the file",
                         "the doJumpId of another item")
        items[seq] = replace(items[seq], param1=float(jump_ids[int(target)]))

    fence_items: tuple[MissionItem, ...] = ()
    rally_items: tuple[MissionItem, ...] = ()
    fence_paths: list[str] = []
    if "geoFence" in doc:
        fence_items, fence_paths = _read_fence(r, doc["geoFence"])
    if "rallyPoints" in doc:
        rally_items = _read_rally(r, doc["rallyPoints"])

    def locate(mission_type: int, seq: int, field: str) -> str:
        if mission_type == 1:
            return f"{fence_paths[seq]} ({field})"
        if mission_type == 2:
            return f"rallyPoints.points[{seq}]{_HOME_KEY.get(field, f' ({field})')}"
        if paths[seq] == "mission.plannedHomePosition":
            return f"{paths[seq]}{_HOME_KEY.get(field, f' ({field})')}"
        return f"{paths[seq]}.{_KEY_OF.get(field, field)}"

    for mtype, its in ((0, items), (1, fence_items), (2, rally_items)):
        validate_items(its, mtype, source=source, locate=locate, allow_implausible=allow_implausible)
    try:
        return Mission(items=tuple(items), flavour=flavour, home=home, fence_items=fence_items,
                       rally_items=rally_items, cruise_speed_m_s=cruise, hover_speed_m_s=hover,
                       vehicle_type=vehicle_type)
    except MissionError as exc:
        raise r.fail("mission", str(exc)) from exc


def _read_fence(r: FieldReader, raw: Any) -> tuple[tuple[MissionItem, ...], list[str]]:
    """The fence items and, per item, the JSON path it came from."""
    fence = r.obj(raw, "geoFence")
    paths: list[str] = []
    r.version(fence, "geoFence", 2)
    polygons = []
    for i, raw_poly in enumerate(r.arr(r.key(fence, "polygons", "geoFence", []), "geoFence.polygons")):
        f = f"geoFence.polygons[{i}]"
        poly = r.obj(raw_poly, f)
        inclusion = r.bool_(r.key(poly, "inclusion", f), f"{f}.inclusion")
        verts = r.arr(r.key(poly, "polygon", f), f"{f}.polygon")
        if len(verts) < 3:
            raise r.fail(f"{f}.polygon", f"has {len(verts)} vertices", "at least 3")
        vs = []
        for k, v in enumerate(verts):
            v = r.arr(v, f"{f}.polygon[{k}]", 2)
            vs.append((r.lat(v[0], f"{f}.polygon[{k}][0]"), r.lon(v[1], f"{f}.polygon[{k}][1]")))
            paths.append(f"{f}.polygon[{k}]")
        polygons.append(FencePolygon(tuple(vs), inclusion))
    circles = []
    for i, raw_circle in enumerate(r.arr(r.key(fence, "circles", "geoFence", []), "geoFence.circles")):
        f = f"geoFence.circles[{i}]"
        c = r.obj(raw_circle, f)
        inclusion = r.bool_(r.key(c, "inclusion", f), f"{f}.inclusion")
        body = r.obj(r.key(c, "circle", f), f"{f}.circle")
        center = r.arr(r.key(body, "center", f"{f}.circle"), f"{f}.circle.center", 2)
        radius = r.num(r.key(body, "radius", f"{f}.circle"), f"{f}.circle.radius")
        if radius <= 0:
            raise r.fail(f"{f}.circle.radius", f"is {radius}", "a radius > 0 m")
        circles.append(FenceCircle(r.lat(center[0], f"{f}.circle.center[0]"),
                                   r.lon(center[1], f"{f}.circle.center[1]"), radius, inclusion))
    circle_paths = [f"geoFence.circles[{i}].circle" for i in range(len(circles))]
    if len(paths) + len(circle_paths) > 0xFFFF:
        raise r.fail("geoFence", f"has {len(paths) + len(circle_paths):,} vertices and circles",
                     "at most 65,535 fence items (MISSION_COUNT is uint16)")
    return fence_to_items(polygons, circles), paths + circle_paths


def _read_rally(r: FieldReader, raw: Any) -> tuple[MissionItem, ...]:
    rally = r.obj(raw, "rallyPoints")
    r.version(rally, "rallyPoints", 2)
    points = []
    for i, raw_pt in enumerate(r.arr(r.key(rally, "points", "rallyPoints", []), "rallyPoints.points")):
        f = f"rallyPoints.points[{i}]"
        pt = r.arr(raw_pt, f, 3)
        points.append(RallyPoint(r.lat(pt[0], f"{f}[0]"), r.lon(pt[1], f"{f}[1]"), r.num(pt[2], f"{f}[2]")))
    return rally_to_items(points)


__all__ = ["mission_to_plan_dict", "plan_dict_to_mission", "read_plan", "write_plan"]
