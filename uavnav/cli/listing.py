"""Missions as people read them: item counts without ArduPilot's home slot, one-line summaries, and the
``wp list``-style table ``uavnav download --out -`` prints on a terminal."""

from __future__ import annotations

import math
from collections import Counter
from typing import Any

from pymavlink.dialects.v20 import common as mavlink

from uavnav.mission.items import MissionItem
from uavnav.mission.mission import Mission

_SHORT = {mavlink.MAV_CMD_NAV_WAYPOINT: "waypoint", mavlink.MAV_CMD_NAV_TAKEOFF: "takeoff",
          mavlink.MAV_CMD_DO_CHANGE_SPEED: "speed", mavlink.MAV_CMD_NAV_RETURN_TO_LAUNCH: "RTL",
          mavlink.MAV_CMD_NAV_LAND: "land", mavlink.MAV_CMD_NAV_LOITER_UNLIM: "loiter",
          mavlink.MAV_CMD_NAV_LOITER_TIME: "loiter (timed)"}
_PLURAL_OK = {"waypoint", "takeoff", "speed", "land", "loiter"}


def count_text(n: int, noun: str) -> str:
    """``1 mission item``, ``0 mission items``."""
    return f"{n} {noun}" + ("" if n == 1 else "s")


def command_name(command: int) -> str:
    """``MAV_CMD_NAV_WAYPOINT`` -> ``NAV_WAYPOINT`` (the number for commands pymavlink does not know)."""
    entry = mavlink.enums["MAV_CMD"].get(command)
    return entry.name.removeprefix("MAV_CMD_") if entry is not None else str(command)


def mission_summary(mission: Mission) -> str:
    """``19 mission items (takeoff, speed, 16 waypoints, RTL)``; the home slot is not counted (it is
    ArduPilot's numbering, not something the mission does)."""
    items = mission.nav_items
    if not items:
        return "0 mission items (empty)"
    kinds = Counter(_SHORT.get(i.command, command_name(i.command)) for i in items)
    parts = [f"{n} {k}s" if n > 1 and k in _PLURAL_OK else (k if n == 1 else f"{n} x {k}")
             for k, n in kinds.items()]
    text = f"{count_text(len(items), 'mission item')} ({', '.join(parts)})"
    for noun, extra in (("fence item", mission.fence_items), ("rally point", mission.rally_items)):
        if extra:
            text += f", {count_text(len(extra), noun)}"
    return text


_FRAMES = {mavlink.MAV_FRAME_GLOBAL: "AMSL", mavlink.MAV_FRAME_GLOBAL_INT: "AMSL",
           mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT: "rel", mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT: "rel",
           mavlink.MAV_FRAME_GLOBAL_TERRAIN_ALT: "terrain",
           mavlink.MAV_FRAME_GLOBAL_TERRAIN_ALT_INT: "terrain"}


def _position(item: MissionItem) -> tuple[str, str, str]:
    if item.x == 0 and item.y == 0:  # DO_CHANGE_SPEED, RTL...: no position
        return "", "", ""
    return f"{item.lat_deg:.7f}", f"{item.lon_deg:.7f}", f"{item.z:.1f} {_FRAMES.get(item.frame, '')}".strip()


# What param1..4 mean for the common commands (MAVLink's MAV_CMD definitions), so the table can say so.
_PARAM_NAMES = {
    mavlink.MAV_CMD_NAV_WAYPOINT: ("hold_s", "accept_m", "pass_m", "yaw_deg"),
    mavlink.MAV_CMD_NAV_TAKEOFF: ("pitch_deg", "", "", "yaw_deg"),
    mavlink.MAV_CMD_DO_CHANGE_SPEED: ("speed_type", "speed_m_s", "throttle_pct", ""),
    mavlink.MAV_CMD_NAV_LOITER_TIME: ("time_s", "", "radius_m", ""),
    mavlink.MAV_CMD_NAV_LOITER_UNLIM: ("", "", "radius_m", "yaw_deg"),
    mavlink.MAV_CMD_NAV_LAND: ("abort_alt_m", "", "", "yaw_deg"),
}


def _params(item: MissionItem) -> str:
    """The params that say something (not 0, not NaN = unchanged), named where the command is known:
    ``speed_m_s=8``, else ``p3=-1``."""
    names = _PARAM_NAMES.get(item.command, ("", "", "", ""))
    return " ".join(f"{names[i] or f'p{i + 1}'}={v:g}" for i, v in enumerate(item.params())
                    if v and not math.isnan(v))


def mission_table(mission: Mission, title: str) -> Any:
    """A rich Table of every item as the vehicle numbers them (ArduPilot's home slot marked), then the
    fence and rally items: MAVProxy's ``wp list``, readable. Altitudes say their frame (rel = above
    home, AMSL, terrain)."""
    from rich.table import Table

    t = Table(title=title, title_justify="left")
    for col, justify in (("seq", "right"), ("command", "left"), ("lat (deg)", "right"),
                         ("lon (deg)", "right"), ("alt (m)", "right"), ("params", "left")):
        t.add_column(col, justify=justify, no_wrap=col != "params")  # type: ignore[arg-type]
    home_slot = mission.flavour.reserves_home and bool(mission.items)
    for kind, items in (("mission", mission.items), ("fence", mission.fence_items),
                        ("rally", mission.rally_items)):
        for item in items:
            if kind == "mission" and home_slot and item.seq == 0:
                name = "home (slot 0)"
            else:
                name = _SHORT.get(item.command, command_name(item.command))
            seq = str(item.seq) if kind == "mission" else f"{kind} {item.seq}"
            t.add_row(seq, name, *_position(item), _params(item))
    return t
