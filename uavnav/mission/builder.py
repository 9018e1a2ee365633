"""From a smoothed path to a mission: the friendly layer over MissionItem (MAVSDK style, units in names).

A path is ENU metres (N, 3) from the scenario origin (uavnav.geo.GeoOrigin, whose ``alt_m`` is AMSL).
Each point goes through pymap3d to WGS84 (lat, lon, h); lat/lon become integer degE7 and, in the default
frame MAV_FRAME_GLOBAL_RELATIVE_ALT_INT, the altitude is metres above the planned home:

    rel_alt_m = h(point) - home.alt_m        (with home = origin: rel_alt_m = up_m + d^2 / 2R)

so ENU up is altitude above home, up to the Earth's curvature that pymap3d accounts for (8 cm at 1 km).
With MAV_FRAME_GLOBAL(_INT) z is h itself (AMSL).

The mission is: [ArduPilot: seq-0 home slot] NAV_TAKEOFF over the first point to its altitude,
DO_CHANGE_SPEED, one NAV_WAYPOINT per further point (hold time, acceptance radius, yaw), then the end:
RTL, LAND at the last point, or loiter there (unlimited, or for a time).
"""

from __future__ import annotations

import enum
import math
from collections.abc import Sequence

import numpy as np
from pymavlink.dialects.v20 import common as mavlink

from uavnav.errors import MissionError
from uavnav.geo import GeoOrigin
from uavnav.mission.items import ALTITUDE_FRAMES, MissionItem, deg_to_e7
from uavnav.mission.mission import (
    FenceCircle,
    FencePolygon,
    Flavour,
    HomePosition,
    Mission,
    RallyPoint,
    fence_to_items,
    home_item,
    rally_to_items,
)
from uavnav.mission.validate import validate_mission

_RELATIVE_FRAMES = {mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT, mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT}
_ABSOLUTE_FRAMES = {mavlink.MAV_FRAME_GLOBAL, mavlink.MAV_FRAME_GLOBAL_INT}


class MissionEnd(enum.StrEnum):
    """What the vehicle does after the last waypoint."""

    RTL = "rtl"
    LAND = "land"
    LOITER = "loiter"


class MissionBuilder:
    """Appends friendly items and numbers them; ``build()`` returns the frozen Mission.

    Altitudes are ``alt_m`` in the builder's frame (relative to home by default). For ArduPilot the
    builder reserves seq 0 for home (an AMSL NAV_WAYPOINT at the planned home).
    """

    def __init__(self, home: HomePosition, *, flavour: Flavour | str = Flavour.PX4,
                 frame: int = mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT,
                 cruise_speed_m_s: float = 15.0, hover_speed_m_s: float = 5.0,
                 vehicle_type: int = mavlink.MAV_TYPE_QUADROTOR, allow_implausible: bool = False) -> None:
        if frame not in _RELATIVE_FRAMES | _ABSOLUTE_FRAMES:
            raise MissionError(f"builder frame {frame} is not supported; expected "
                               "MAV_FRAME_GLOBAL_RELATIVE_ALT(_INT) or MAV_FRAME_GLOBAL(_INT)")
        self.home = home
        self.flavour = Flavour(flavour)
        self.frame = frame
        self._settings = dict(cruise_speed_m_s=cruise_speed_m_s, hover_speed_m_s=hover_speed_m_s,
                              vehicle_type=vehicle_type)
        self.allow_implausible = allow_implausible
        self._items: list[MissionItem] = []
        self._fence: tuple[MissionItem, ...] = ()
        self._rally: tuple[MissionItem, ...] = ()
        if self.flavour.reserves_home:
            self._items.append(home_item(home))

    def _append(self, command: int, *, frame: int | None = None, params: Sequence[float] = (0, 0, 0, 0),
                lat_deg: float = 0.0, lon_deg: float = 0.0, alt_m: float = 0.0) -> MissionBuilder:
        p = [float(v) for v in params]
        self._items.append(MissionItem(seq=len(self._items), frame=self.frame if frame is None else frame,
                                       command=command, param1=p[0], param2=p[1], param3=p[2],
                                       param4=p[3], x=deg_to_e7(lat_deg), y=deg_to_e7(lon_deg),
                                       z=float(alt_m)))
        return self

    def takeoff(self, lat_deg: float, lon_deg: float, alt_m: float, *, pitch_deg: float = 0.0,
                yaw_deg: float = math.nan) -> MissionBuilder:
        """NAV_TAKEOFF: climb to ``alt_m`` (param1 pitch for planes, param4 yaw; NaN = keep heading)."""
        if self.frame in _RELATIVE_FRAMES and not alt_m > 0:
            raise MissionError(f"takeoff altitude {alt_m} m above home; expected > 0")
        return self._append(mavlink.MAV_CMD_NAV_TAKEOFF, params=(pitch_deg, 0, 0, yaw_deg),
                            lat_deg=lat_deg, lon_deg=lon_deg, alt_m=alt_m)

    def change_speed(self, speed_m_s: float, *, ground_speed: bool = True) -> MissionBuilder:
        """DO_CHANGE_SPEED (param1 speed type, param2 m/s, param3 throttle -1 = no change)."""
        if not speed_m_s > 0:
            raise MissionError(f"speed {speed_m_s} m/s; expected > 0")
        kind = mavlink.SPEED_TYPE_GROUNDSPEED if ground_speed else mavlink.SPEED_TYPE_AIRSPEED
        return self._append(mavlink.MAV_CMD_DO_CHANGE_SPEED, frame=mavlink.MAV_FRAME_MISSION,
                            params=(kind, speed_m_s, -1, 0))

    def waypoint(self, lat_deg: float, lon_deg: float, alt_m: float, *, hold_time_s: float = 0.0,
                 acceptance_radius_m: float = 2.0, pass_radius_m: float = 0.0,
                 yaw_deg: float = math.nan) -> MissionBuilder:
        """NAV_WAYPOINT (param1 hold s, param2 acceptance radius m, param3 pass radius, param4 yaw)."""
        if hold_time_s < 0 or acceptance_radius_m < 0:
            raise MissionError(f"waypoint hold {hold_time_s} s / acceptance radius "
                               f"{acceptance_radius_m} m; expected >= 0")
        return self._append(mavlink.MAV_CMD_NAV_WAYPOINT,
                            params=(hold_time_s, acceptance_radius_m, pass_radius_m, yaw_deg),
                            lat_deg=lat_deg, lon_deg=lon_deg, alt_m=alt_m)

    def return_to_launch(self) -> MissionBuilder:
        """NAV_RETURN_TO_LAUNCH (no position)."""
        return self._append(mavlink.MAV_CMD_NAV_RETURN_TO_LAUNCH, frame=mavlink.MAV_FRAME_MISSION)

    def land(self, lat_deg: float, lon_deg: float, *, yaw_deg: float = math.nan) -> MissionBuilder:
        """NAV_LAND at a point (z 0: the vehicle descends to the ground)."""
        return self._append(mavlink.MAV_CMD_NAV_LAND, params=(0, 0, 0, yaw_deg), lat_deg=lat_deg,
                            lon_deg=lon_deg, alt_m=0.0)

    def loiter(self, lat_deg: float, lon_deg: float, alt_m: float, *, time_s: float | None = None,
               radius_m: float = 0.0, yaw_deg: float = math.nan) -> MissionBuilder:
        """NAV_LOITER_UNLIM, or NAV_LOITER_TIME for ``time_s`` seconds."""
        if time_s is None:
            return self._append(mavlink.MAV_CMD_NAV_LOITER_UNLIM, params=(0, 0, radius_m, yaw_deg),
                                lat_deg=lat_deg, lon_deg=lon_deg, alt_m=alt_m)
        if time_s < 0:
            raise MissionError(f"loiter time {time_s} s; expected >= 0")
        # LOITER_TIME param4 is the exit xtrack location for planes, 0 = centre.
        return self._append(mavlink.MAV_CMD_NAV_LOITER_TIME, params=(time_s, 0, radius_m, 0),
                            lat_deg=lat_deg, lon_deg=lon_deg, alt_m=alt_m)

    def geofence(self, polygons: Sequence[FencePolygon] = (),
                 circles: Sequence[FenceCircle] = ()) -> MissionBuilder:
        """Set the fence (mission_type 1) items."""
        self._fence = fence_to_items(polygons, circles)
        return self

    def rally(self, points: Sequence[RallyPoint]) -> MissionBuilder:
        """Set the rally (mission_type 2) items."""
        self._rally = rally_to_items(points)
        return self

    def build(self) -> Mission:
        """The frozen Mission, checked by uavnav.mission.validate (plausibility too, unless the builder
        was made with ``allow_implausible=True``)."""
        mission = Mission(items=tuple(self._items), flavour=self.flavour, home=self.home,
                          fence_items=self._fence, rally_items=self._rally, **self._settings)
        return validate_mission(mission, source="<builder>", allow_implausible=self.allow_implausible)


def path_to_geodetic(path_enu_m: np.ndarray, origin: GeoOrigin) -> np.ndarray:
    """ENU (N, 3) -> (lat_deg, lon_deg, h_m) (N, 3), validating the shape and finiteness."""
    path = np.asarray(path_enu_m, dtype=float)
    if path.ndim != 2 or path.shape[1] != 3 or len(path) == 0:
        raise MissionError(f"path has shape {path.shape}; expected (N, 3) ENU metres with N >= 1")
    if not np.isfinite(path).all():
        raise MissionError("path has non-finite coordinates; expected finite ENU metres")
    return origin.to_geodetic(path)


def mission_from_path(path_enu_m: np.ndarray, origin: GeoOrigin, *,
                      flavour: Flavour | str = Flavour.PX4, home: GeoOrigin | None = None,
                      frame: int = mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT,
                      takeoff_alt_m: float | None = None, speed_m_s: float | None = 5.0,
                      acceptance_radius_m: float = 2.0, hold_time_s: float | Sequence[float] = 0.0,
                      yaw_deg: float = math.nan, end: MissionEnd | str = MissionEnd.RTL,
                      loiter_time_s: float | None = None,
                      geofence_polygons: Sequence[FencePolygon] = (),
                      geofence_circles: Sequence[FenceCircle] = (),
                      rally_points: Sequence[RallyPoint] = (),
                      cruise_speed_m_s: float = 15.0, hover_speed_m_s: float = 5.0,
                      allow_implausible: bool = False) -> Mission:
    """A smoothed ENU path from ``origin`` -> Mission (see the module docstring for the items).

    ``home`` (default: the origin) is the planned home and the reference of relative altitudes.
    ``takeoff_alt_m`` defaults to the first point's altitude; ``speed_m_s=None`` omits DO_CHANGE_SPEED.
    ``hold_time_s`` is one hold for every waypoint or one per waypoint (the path's points after the first).
    The mission is checked by uavnav.mission.validate (``allow_implausible`` skips the plausibility part).
    """
    lla = path_to_geodetic(path_enu_m, origin)
    home_pos = home or origin
    planned_home = HomePosition(home_pos.lat_deg, home_pos.lon_deg, home_pos.alt_m)
    if frame not in ALTITUDE_FRAMES:
        raise MissionError(f"frame {frame} has no altitude; expected a GLOBAL frame")
    alt = lla[:, 2] - planned_home.alt_m if frame in _RELATIVE_FRAMES else lla[:, 2]
    b = MissionBuilder(planned_home, flavour=flavour, frame=frame, cruise_speed_m_s=cruise_speed_m_s,
                       hover_speed_m_s=hover_speed_m_s, allow_implausible=allow_implausible)
    b.takeoff(lla[0, 0], lla[0, 1], float(alt[0]) if takeoff_alt_m is None else takeoff_alt_m)
    if speed_m_s is not None:
        b.change_speed(speed_m_s)
    holds = np.broadcast_to(np.asarray(hold_time_s, dtype=float), (len(lla) - 1,)) \
        if np.ndim(hold_time_s) == 0 else np.asarray(hold_time_s, dtype=float)
    if holds.shape != (len(lla) - 1,):
        raise MissionError(f"hold_time_s has {holds.size} values for {len(lla) - 1} waypoints; expected one "
                           "per waypoint (the path's points after the first) or a single value")
    for (lat, lon, _), a, hold in zip(lla[1:], alt[1:], holds, strict=True):
        b.waypoint(lat, lon, float(a), hold_time_s=float(hold), acceptance_radius_m=acceptance_radius_m,
                   yaw_deg=yaw_deg)
    last_lat, last_lon, last_alt = lla[-1, 0], lla[-1, 1], float(alt[-1])
    match MissionEnd(end):
        case MissionEnd.RTL:
            b.return_to_launch()
        case MissionEnd.LAND:
            b.land(last_lat, last_lon)
        case MissionEnd.LOITER:
            b.loiter(last_lat, last_lon, last_alt, time_s=loiter_time_s)
    if geofence_polygons or geofence_circles:
        b.geofence(geofence_polygons, geofence_circles)
    if rally_points:
        b.rally(rally_points)
    return b.build()
