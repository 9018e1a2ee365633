"""Mission files: QGroundControl ``.plan`` (JSON) and ``QGC WPL 110`` text (``.waypoints`` / ``.txt``).

``load_mission`` / ``save_mission`` pick the format from the suffix. A malformed file raises
uavnav.errors.MissionFileError naming the file, the line or field, and what was expected (CLI exit 2).
"""

from __future__ import annotations

from pathlib import Path

from uavnav.errors import MissionFileError
from uavnav.mission.formats.qgc_plan import read_plan, write_plan
from uavnav.mission.formats.wpl import read_wpl, write_wpl
from uavnav.mission.mission import Flavour, Mission, convert_flavour

PLAN_SUFFIXES = (".plan",)
WPL_SUFFIXES = (".waypoints", ".txt", ".mission")
_EXPECTED = "a .plan (QGroundControl) or .waypoints / .txt / .mission (QGC WPL 110) file"


def _kind(path: Path) -> str:
    suffix = path.suffix.lower()
    if suffix in PLAN_SUFFIXES:
        return "plan"
    if suffix in WPL_SUFFIXES:
        return "wpl"
    raise MissionFileError(f"unknown mission file suffix {path.suffix!r}", source=str(path),
                           expected=_EXPECTED)


def load_mission(path: str | Path, *, flavour: Flavour | str | None = None,
                 allow_implausible: bool = False) -> Mission:
    """Read a mission file. ``flavour`` converts the numbering (ArduPilot's home slot) after reading;
    by default a .plan keeps its firmwareType's flavour and a WPL file is ArduPilot-numbered.

    Every item is checked by uavnav.mission.validate (wire types, MAV_CMD / MAV_FRAME, NaN rules and,
    unless ``allow_implausible``, plausible altitudes, times and radii): MissionFileError names the file,
    the line or JSON path, the field and what was expected."""
    path = Path(path)
    if _kind(path) == "plan":
        mission = read_plan(path, allow_implausible=allow_implausible)
        return mission if flavour is None else convert_flavour(mission, flavour)
    return read_wpl(path, Flavour.ARDUPILOT if flavour is None else flavour,
                    allow_implausible=allow_implausible)


def mission_format(path: str | Path) -> str:
    """``"plan"`` or ``"wpl"`` for ``path``'s suffix; MissionFileError (exit 2) for any other. Callers
    that write a mission check it before any work (a download before it connects)."""
    return _kind(Path(path))


def save_mission(mission: Mission, path: str | Path) -> None:
    """Write ``mission`` in the format its suffix names."""
    path = Path(path)
    if _kind(path) == "plan":
        write_plan(mission, path)
    else:
        write_wpl(mission, path)


__all__ = ["load_mission", "mission_format", "read_plan", "read_wpl", "save_mission", "write_plan",
           "write_wpl"]
