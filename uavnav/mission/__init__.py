"""Missions: wire items (items.py), the Mission container (mission.py), the path -> mission builder
(builder.py), .plan / WPL files (formats/), and readback comparison (compare.py)."""

from uavnav.mission.builder import MissionBuilder, MissionEnd, mission_from_path
from uavnav.mission.compare import Difference, compare_missions
from uavnav.mission.formats import load_mission, save_mission
from uavnav.mission.items import MissionItem
from uavnav.mission.mission import (
    FenceCircle,
    FencePolygon,
    Flavour,
    HomePosition,
    Mission,
    RallyPoint,
    convert_flavour,
)

__all__ = [
    "Difference",
    "FenceCircle",
    "FencePolygon",
    "Flavour",
    "HomePosition",
    "Mission",
    "MissionBuilder",
    "MissionEnd",
    "MissionItem",
    "RallyPoint",
    "compare_missions",
    "convert_flavour",
    "load_mission",
    "mission_from_path",
    "save_mission",
]
