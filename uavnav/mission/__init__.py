"""Missions: wire items and the one item <-> MISSION_ITEM_INT codec (items.py), the Mission container
(mission.py), the path -> mission builder (builder.py), path -> mission file in one call (export.py),
.plan / WPL files (formats/), readback comparison (compare.py) and the one check between input and the
wire (validate.py, docs/limits.md).

The names below are imported on first use (PEP 562), so ``uavnav.mission.items`` — all the link's wire
level needs — does not pull in numpy through the builder and the comparison.
"""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING, Any

_HOME = {
    "MissionBuilder": "builder", "MissionEnd": "builder", "mission_from_path": "builder",
    "Difference": "compare", "compare_missions": "compare", "write_path_mission": "export",
    "load_mission": "formats", "save_mission": "formats",
    "MissionItem": "items",
    "FenceCircle": "mission", "FencePolygon": "mission", "Flavour": "mission", "HomePosition": "mission",
    "Mission": "mission", "RallyPoint": "mission", "convert_flavour": "mission",
    "Plausibility": "validate", "validate_mission": "validate",
}

__all__ = [
    "Difference", "FenceCircle", "FencePolygon", "Flavour", "HomePosition", "Mission", "MissionBuilder",
    "MissionEnd", "MissionItem", "Plausibility", "RallyPoint", "compare_missions", "convert_flavour",
    "load_mission", "mission_from_path", "save_mission", "validate_mission", "write_path_mission",
]

if TYPE_CHECKING:
    from uavnav.mission.builder import MissionBuilder, MissionEnd, mission_from_path
    from uavnav.mission.compare import Difference, compare_missions
    from uavnav.mission.export import write_path_mission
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
    from uavnav.mission.validate import Plausibility, validate_mission


def __getattr__(name: str) -> Any:
    module = _HOME.get(name)
    if module is None:
        raise AttributeError(f"module 'uavnav.mission' has no attribute {name!r}")
    value = getattr(importlib.import_module(f"uavnav.mission.{module}"), name)
    globals()[name] = value  # once found, a plain module attribute
    return value


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(_HOME))
