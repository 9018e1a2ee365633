"""A whole plan as the link uploads it: mission items, fence items and rally items, plus what the files keep.

``Mission.items`` are the MAV_MISSION_TYPE_MISSION items exactly as they go on the wire (seq 0..n-1).
For ArduPilot, seq 0 is the home position: the vehicle overwrites it with its own home, but the slot must
be uploaded, so the builder and the readers reserve it. PX4 has no such slot; its seq 0 is the first
mission item. Fence (mission_type 1) and rally (mission_type 2) items are their own lists, each numbered
from 0, so the link uploads each list with its own MISSION_COUNT.

Fences and rally points also have friendly forms (FencePolygon, FenceCircle, RallyPoint) and the
conversions both ways live here, because the builder and the .plan format both need them.
"""

from __future__ import annotations

import enum
from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field, replace

from pymavlink.dialects.v20 import common as mavlink

from uavnav.errors import MissionError
from uavnav.mission.items import (
    GLOBAL_FRAMES,
    MISSION_TYPE_FENCE,
    MISSION_TYPE_MISSION,
    MISSION_TYPE_RALLY,
    MissionItem,
    canonical_frame,
    deg_to_e7,
    has_position,
)
from uavnav.mission.validate import check_wire_types


class Flavour(enum.StrEnum):
    """Which autopilot's mission conventions the items follow."""

    ARDUPILOT = "ardupilot"
    PX4 = "px4"

    @property
    def reserves_home(self) -> bool:
        """True when seq 0 of the mission is the home position (ArduPilot)."""
        return self is Flavour.ARDUPILOT

    @property
    def firmware_type(self) -> int:
        """MAV_AUTOPILOT value, as QGroundControl's ``firmwareType``."""
        if self is Flavour.ARDUPILOT:
            return mavlink.MAV_AUTOPILOT_ARDUPILOTMEGA
        return mavlink.MAV_AUTOPILOT_PX4

    @classmethod
    def from_firmware_type(cls, firmware_type: int) -> Flavour:
        """MAV_AUTOPILOT -> flavour. Anything but ArduPilot (PX4, generic) has no home slot, as in QGC."""
        if firmware_type == mavlink.MAV_AUTOPILOT_ARDUPILOTMEGA:
            return cls.ARDUPILOT
        return cls.PX4


@dataclass(frozen=True)
class HomePosition:
    """The planned home: the reference of GLOBAL_RELATIVE_ALT altitudes. ``alt_m`` is AMSL."""

    lat_deg: float
    lon_deg: float
    alt_m: float = 0.0


@dataclass(frozen=True)
class FencePolygon:
    """A geofence polygon: vertices as (lat_deg, lon_deg); the vehicle must stay inside if ``inclusion``."""

    vertices_deg: tuple[tuple[float, float], ...]
    inclusion: bool = True


@dataclass(frozen=True)
class FenceCircle:
    """A geofence circle around (lat_deg, lon_deg)."""

    lat_deg: float
    lon_deg: float
    radius_m: float
    inclusion: bool = True


@dataclass(frozen=True)
class RallyPoint:
    """A safe point; ``rel_alt_m`` is metres above home (GLOBAL_RELATIVE_ALT), as QGC's rally points."""

    lat_deg: float
    lon_deg: float
    rel_alt_m: float


@dataclass(frozen=True)
class Mission:
    """Everything one plan uploads: mission items, fence items, rally items, and what the files keep.

    ``home`` is the planned home position (``None`` when unknown, e.g. downloaded from PX4).
    ``cruise_speed_m_s`` / ``hover_speed_m_s`` / ``vehicle_type`` are QGroundControl plan settings.
    """

    items: tuple[MissionItem, ...]
    flavour: Flavour = Flavour.PX4
    home: HomePosition | None = None
    fence_items: tuple[MissionItem, ...] = ()
    rally_items: tuple[MissionItem, ...] = ()
    cruise_speed_m_s: float = 15.0
    hover_speed_m_s: float = 5.0
    vehicle_type: int = mavlink.MAV_TYPE_QUADROTOR
    mission_type: int = field(default=MISSION_TYPE_MISSION, init=False)

    def __post_init__(self) -> None:
        object.__setattr__(self, "items", tuple(self.items))
        object.__setattr__(self, "fence_items", tuple(self.fence_items))
        object.__setattr__(self, "rally_items", tuple(self.rally_items))
        object.__setattr__(self, "flavour", Flavour(self.flavour))
        for name, items, mtype in (("items", self.items, MISSION_TYPE_MISSION),
                                   ("fence_items", self.fence_items, MISSION_TYPE_FENCE),
                                   ("rally_items", self.rally_items, MISSION_TYPE_RALLY)):
            # Every field fits its wire type, so packing can never raise mid-transfer (what the fields
            # mean is checked by the readers, the builder and the upload entry: uavnav.mission.validate).
            check_wire_types(items, source=f"Mission.{name}")
            for i, item in enumerate(items):
                if item.seq != i:
                    raise MissionError(f"Mission.{name}[{i}] has seq {item.seq}; seqs must run 0..n-1")
                if item.mission_type != mtype:
                    raise MissionError(f"Mission.{name}[{i}] has mission_type {item.mission_type}, "
                                       f"expected {mtype}")

    def items_of(self, mission_type: int) -> tuple[MissionItem, ...]:
        """The items the link uploads for one MAV_MISSION_TYPE."""
        by_type = {MISSION_TYPE_MISSION: self.items, MISSION_TYPE_FENCE: self.fence_items,
                   MISSION_TYPE_RALLY: self.rally_items}
        if mission_type not in by_type:
            raise MissionError(f"no items of mission_type {mission_type}; expected 0, 1 or 2")
        return by_type[mission_type]

    @property
    def nav_items(self) -> tuple[MissionItem, ...]:
        """The mission items without ArduPilot's seq-0 home slot."""
        return self.items[1:] if self.flavour.reserves_home and self.items else self.items

    def fence_polygons(self) -> list[FencePolygon]:
        """The fence polygons the fence items describe."""
        return items_to_fence(self.fence_items)[0]

    def fence_circles(self) -> list[FenceCircle]:
        """The fence circles the fence items describe."""
        return items_to_fence(self.fence_items)[1]

    def rally_points(self) -> list[RallyPoint]:
        """The rally points the rally items describe."""
        return items_to_rally(self.rally_items)


# --- fences and rally points <-> items ----------------------------------------------------------------
_VERTEX_CMD = {True: mavlink.MAV_CMD_NAV_FENCE_POLYGON_VERTEX_INCLUSION,
               False: mavlink.MAV_CMD_NAV_FENCE_POLYGON_VERTEX_EXCLUSION}
_CIRCLE_CMD = {True: mavlink.MAV_CMD_NAV_FENCE_CIRCLE_INCLUSION,
               False: mavlink.MAV_CMD_NAV_FENCE_CIRCLE_EXCLUSION}


def fence_to_items(polygons: Sequence[FencePolygon] = (), circles: Sequence[FenceCircle] = ()
                   ) -> tuple[MissionItem, ...]:
    """Fence items (mission_type 1): one item per polygon vertex (param1 = vertex count), then circles
    (param1 = radius m). Frame GLOBAL: fences have no altitude. Polygons before circles, as QGC sends."""
    out: list[MissionItem] = []
    for k, poly in enumerate(polygons):
        if len(poly.vertices_deg) < 3:
            raise MissionError(f"fence polygon {k} has {len(poly.vertices_deg)} vertices, expected >= 3")
        for lat, lon in poly.vertices_deg:
            out.append(MissionItem(seq=len(out), frame=mavlink.MAV_FRAME_GLOBAL,
                                   command=_VERTEX_CMD[bool(poly.inclusion)],
                                   param1=float(len(poly.vertices_deg)), x=deg_to_e7(lat),
                                   y=deg_to_e7(lon), mission_type=MISSION_TYPE_FENCE))
    for k, circle in enumerate(circles):
        if not circle.radius_m > 0:
            raise MissionError(f"fence circle {k} has radius {circle.radius_m} m, expected > 0")
        out.append(MissionItem(seq=len(out), frame=mavlink.MAV_FRAME_GLOBAL,
                               command=_CIRCLE_CMD[bool(circle.inclusion)], param1=float(circle.radius_m),
                               x=deg_to_e7(circle.lat_deg), y=deg_to_e7(circle.lon_deg),
                               mission_type=MISSION_TYPE_FENCE))
    return tuple(out)


def items_to_fence(items: Iterable[MissionItem]) -> tuple[list[FencePolygon], list[FenceCircle]]:
    """Fence items -> polygons and circles; a polygon is param1 consecutive vertices of one kind."""
    polygons: list[FencePolygon] = []
    circles: list[FenceCircle] = []
    items = list(items)
    i = 0
    while i < len(items):
        item = items[i]
        if item.command in _CIRCLE_CMD.values():
            circles.append(FenceCircle(item.lat_deg, item.lon_deg, item.param1,
                                       item.command == mavlink.MAV_CMD_NAV_FENCE_CIRCLE_INCLUSION))
            i += 1
        elif item.command in _VERTEX_CMD.values():
            n = int(item.param1)
            run = items[i:i + n]
            if n < 3 or len(run) < n or any(v.command != item.command for v in run):
                raise MissionError(f"fence item {item.seq}: polygon of {n} vertices is broken "
                                   f"(expected {n} consecutive vertex items, at least 3)")
            polygons.append(FencePolygon(tuple((v.lat_deg, v.lon_deg) for v in run),
                                         item.command == mavlink.MAV_CMD_NAV_FENCE_POLYGON_VERTEX_INCLUSION))
            i += n
        else:
            raise MissionError(f"fence item {item.seq} has command {item.command}; expected a "
                               "MAV_CMD_NAV_FENCE_POLYGON_VERTEX_* or MAV_CMD_NAV_FENCE_CIRCLE_* command")
    return polygons, circles


def rally_to_items(points: Sequence[RallyPoint],
                   frame: int = mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT) -> tuple[MissionItem, ...]:
    """Rally items (mission_type 2, MAV_CMD_NAV_RALLY_POINT), altitude relative to home."""
    return tuple(MissionItem(seq=i, frame=frame, command=mavlink.MAV_CMD_NAV_RALLY_POINT,
                             x=deg_to_e7(p.lat_deg), y=deg_to_e7(p.lon_deg), z=float(p.rel_alt_m),
                             mission_type=MISSION_TYPE_RALLY) for i, p in enumerate(points))


def items_to_rally(items: Iterable[MissionItem]) -> list[RallyPoint]:
    """Rally items -> rally points (only relative-altitude frames are meaningful to QGC's file)."""
    out = []
    for item in items:
        if item.command != mavlink.MAV_CMD_NAV_RALLY_POINT:
            raise MissionError(f"rally item {item.seq} has command {item.command}; "
                               "expected MAV_CMD_NAV_RALLY_POINT")
        if canonical_frame(item.frame) != mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT:
            raise MissionError(f"rally item {item.seq} has frame {item.frame}; "
                               "expected MAV_FRAME_GLOBAL_RELATIVE_ALT(_INT)")
        out.append(RallyPoint(item.lat_deg, item.lon_deg, item.z))
    return out


def home_item(home: HomePosition) -> MissionItem:
    """ArduPilot's seq-0 slot: NAV_WAYPOINT at the home position, AMSL (frame GLOBAL)."""
    return MissionItem(seq=0, frame=mavlink.MAV_FRAME_GLOBAL, command=mavlink.MAV_CMD_NAV_WAYPOINT,
                       x=deg_to_e7(home.lat_deg), y=deg_to_e7(home.lon_deg), z=float(home.alt_m))


def convert_flavour(mission: Mission, flavour: Flavour | str, *,
                    default_home: HomePosition | None = None) -> Mission:
    """The same mission under another flavour's numbering: adds or drops ArduPilot's seq-0 home slot,
    shifting every seq and every DO_JUMP target by one. Adding the slot needs a home (``mission.home``,
    else ``default_home``). For upload, :func:`for_vehicle`."""
    flavour = Flavour(flavour)
    if flavour is mission.flavour:
        return mission
    if flavour.reserves_home:
        home = mission.home or default_home
        if home is None:
            raise MissionError("cannot add ArduPilot's seq-0 home slot: the mission has no planned home")
        items = (home_item(home), *(_shift(it, +1) for it in mission.items))
    else:
        home = mission.home
        if home is None and mission.items:
            h = mission.items[0]
            home = HomePosition(h.lat_deg, h.lon_deg, h.z)
        items = tuple(_shift(it, -1) for it in mission.items[1:])
    return replace(mission, items=items, flavour=flavour, home=home)


def for_vehicle(mission: Mission, flavour: Flavour | str, *,
                default_home: HomePosition | None = None) -> Mission:
    """``mission`` as a vehicle of ``flavour`` takes it: its numbering (:func:`convert_flavour`) and, for
    PX4, every item that carries no location (its command none, its x / y 0) in MAV_FRAME_MISSION.
    ArduPilot stores DO_CHANGE_SPEED, RTL, ... with frame 0 and answers them so in a download; PX4 takes
    them only in MAV_FRAME_MISSION and answers MAV_MISSION_UNSUPPORTED otherwise, so an ArduPilot
    download could not go to a PX4."""
    flavour = Flavour(flavour)
    converted = convert_flavour(mission, flavour, default_home=default_home)
    if flavour.reserves_home:
        return converted
    items = tuple(_px4_frame(it) for it in converted.items)
    return converted if items == converted.items else replace(converted, items=items)


def _px4_frame(item: MissionItem) -> MissionItem:
    # no location in x / y either: DO_SET_ROI (201) keeps its global frame when it carries one
    if not has_position(item.command) and item.frame in GLOBAL_FRAMES and item.x == item.y == 0:
        return replace(item, frame=mavlink.MAV_FRAME_MISSION)
    return item


def _shift(item: MissionItem, by: int) -> MissionItem:
    if item.command == mavlink.MAV_CMD_DO_JUMP:
        return replace(item, seq=item.seq + by, param1=item.param1 + by)
    return replace(item, seq=item.seq + by)
