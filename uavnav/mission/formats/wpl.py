"""``QGC WPL 110`` text files (Mission Planner's .waypoints), read and written.

    QGC WPL 110
    <INDEX>\t<CURRENT>\t<FRAME>\t<COMMAND>\t<P1>\t<P2>\t<P3>\t<P4>\t<LAT>\t<LON>\t<ALT>\t<AUTOCONTINUE>

One line per item, tab-separated (QGroundControl splits on tabs, pymavlink's mavwp on any whitespace).
Line 0 is the home position by Mission Planner's convention, which is exactly ArduPilot's seq 0; QGC
reads line 0 of a 110 file as the planned home too. So the file is ArduPilot-numbered: a PX4 mission is
written with its home as line 0 and every seq (and DO_JUMP target) one higher, and read back the same way.
No fence or rally points: a mission with them is refused (use .plan) rather than silently cut.

Lat/lon are written as exact decimals of the degE7 integers, other numbers as the shortest text that
reads back to the same float, NaN as ``NaN`` (what Mission Planner writes; Python, Qt and .NET read it).
"""

from __future__ import annotations

import math
from dataclasses import replace
from pathlib import Path

from pymavlink.dialects.v20 import common as mavlink

from uavnav.errors import MissionError, MissionFileError
from uavnav.mission.items import MissionItem, canonical_frame, deg_to_e7, wire_float
from uavnav.mission.mission import Flavour, HomePosition, Mission, convert_flavour
from uavnav.mission.validate import MAX_ITEMS, validate_items
from uavnav.safe_parse import read_bounded

HEADER = "QGC WPL 110"
_COLUMNS = ("INDEX", "CURRENT", "FRAME", "COMMAND", "PARAM1", "PARAM2", "PARAM3", "PARAM4", "LATITUDE",
            "LONGITUDE", "ALTITUDE", "AUTOCONTINUE")
# MissionItem field -> the column that holds it (for errors naming the line and the column)
_COLUMN_OF = {"seq": "INDEX", "mission_type": "INDEX", "current": "CURRENT", "frame": "FRAME",
              "command": "COMMAND", "param1": "PARAM1", "param2": "PARAM2", "param3": "PARAM3",
              "param4": "PARAM4", "x": "LATITUDE", "y": "LONGITUDE", "z": "ALTITUDE",
              "autocontinue": "AUTOCONTINUE"}
#: 65,535 items of ~100 bytes, with room for comments and wide number formats
MAX_FILE_BYTES = 32 * 1024 * 1024


def _e7_text(v: int) -> str:
    sign = "-" if v < 0 else ""
    return f"{sign}{abs(v) // 10**7}.{abs(v) % 10**7:07d}"


def _num_text(x: float) -> str:
    if math.isnan(x):
        return "NaN"
    return repr(wire_float(float(x)))


def mission_to_wpl_text(mission: Mission) -> str:
    """The WPL 110 text for ``mission`` (home as line 0)."""
    if mission.fence_items or mission.rally_items:
        raise MissionError("a QGC WPL 110 file cannot hold geofence or rally points; "
                           "save the mission as a .plan file")
    ap = convert_flavour(mission, Flavour.ARDUPILOT, default_home=HomePosition(0.0, 0.0, 0.0))
    lines = [HEADER]
    for it in ap.items:
        lines.append("\t".join((
            str(it.seq), str(it.current), str(canonical_frame(it.frame)), str(it.command),
            _num_text(it.param1), _num_text(it.param2), _num_text(it.param3), _num_text(it.param4),
            _e7_text(it.x), _e7_text(it.y), _num_text(it.z), str(it.autocontinue))))
    return "\n".join(lines) + "\n"


def write_wpl(mission: Mission, path: str | Path) -> None:
    """Write ``mission`` as a QGC WPL 110 file."""
    Path(path).write_text(mission_to_wpl_text(mission), encoding="utf-8")


def read_wpl(path: str | Path, flavour: Flavour | str = Flavour.ARDUPILOT, *,
             allow_implausible: bool = False) -> Mission:
    """Read a QGC WPL 110 file as a ``flavour`` mission; malformed lines and items that fail
    uavnav.mission.validate raise MissionFileError naming the line and the column."""
    source = str(path)
    data = read_bounded(path, MAX_FILE_BYTES, what="QGC WPL 110 text file", error=MissionFileError)
    try:
        text = data.decode("utf-8-sig")
    except UnicodeDecodeError as exc:
        raise MissionFileError(f"is not UTF-8 text ({exc.reason} at byte {exc.start})", source=source,
                               field="<file>", expected="a QGC WPL 110 text file") from None
    return wpl_text_to_mission(text, source, flavour, allow_implausible=allow_implausible)


def wpl_text_to_mission(text: str, source: str = "<wpl>",
                        flavour: Flavour | str = Flavour.ARDUPILOT, *,
                        allow_implausible: bool = False) -> Mission:
    """WPL 110 text -> Mission (ArduPilot numbering in the file, converted to ``flavour``)."""
    lines = text.splitlines()
    if not lines or lines[0].strip() != HEADER:
        got = lines[0].strip() if lines else "an empty file"
        raise MissionFileError(f"header is {got!r}", source=source, field="line 1",
                               expected=f"{HEADER!r} as the first line")
    items: list[MissionItem] = []
    line_of: list[int] = []
    for lineno, line in enumerate(lines[1:], start=2):
        stripped = line.strip()
        if not stripped or stripped.startswith("#"):  # blank lines and mavwp-style comments
            continue
        if len(items) == MAX_ITEMS:
            raise MissionFileError(f"is item {MAX_ITEMS + 1:,}", source=source, field=f"line {lineno}",
                                   expected=f"at most {MAX_ITEMS:,} items (MISSION_COUNT is uint16)")
        item = _parse_line(stripped, len(items), source, lineno)
        line_of.append(lineno)
        if item.seq == 0 and item.command == 0:
            # Mission Planner may write its home line with command 0; mavwp reads it as a waypoint too
            item = replace(item, command=mavlink.MAV_CMD_NAV_WAYPOINT)
        items.append(item)

    def locate(mission_type: int, seq: int, field: str) -> str:
        return f"line {line_of[seq]} (seq {seq}) {_COLUMN_OF.get(field, field)}"

    validate_items(items, 0, source=source, locate=locate, allow_implausible=allow_implausible)
    home = HomePosition(items[0].lat_deg, items[0].lon_deg, items[0].z) if items else None
    mission = Mission(items=tuple(items), flavour=Flavour.ARDUPILOT, home=home)
    return convert_flavour(mission, flavour)


def _parse_line(line: str, seq: int, source: str, lineno: int) -> MissionItem:
    cols = line.split("\t") if "\t" in line else line.split()
    cols = [c.strip() for c in cols]
    field = f"line {lineno} (seq {seq})"
    if len(cols) != len(_COLUMNS):
        raise MissionFileError(f"has {len(cols)} columns", source=source, field=field,
                               expected=f"{len(_COLUMNS)} tab-separated columns ({' '.join(_COLUMNS)})")

    def bad(k: int, expected: str) -> MissionFileError:
        text = cols[k] if len(cols[k]) <= 24 else f"{cols[k][:20]}... ({len(cols[k])} characters)"
        return MissionFileError(f"{_COLUMNS[k]} is {text!r}", source=source, field=field, expected=expected)

    def integer(k: int) -> int:
        if len(cols[k]) > 20:  # nothing on the wire is wider than 20 digits; int() of 5,000 raises
            raise bad(k, "an integer of at most 20 digits")
        try:
            return int(cols[k])
        except ValueError:
            raise bad(k, "an integer") from None

    def number(k: int, *, finite: bool = False) -> float:
        try:
            x = float(cols[k])
        except ValueError:
            raise bad(k, "a number") from None
        if finite and not math.isfinite(x):
            raise bad(k, "a finite number")
        return x

    index = integer(0)
    if index != seq:
        raise MissionFileError(f"INDEX is {index}", source=source, field=field,
                               expected=f"{seq} (items numbered 0, 1, 2, ... from line 0 = home)")
    lat, lon = number(8, finite=True), number(9, finite=True)
    if not (-90 <= lat <= 90 and -180 <= lon <= 180):
        raise MissionFileError(f"LATITUDE/LONGITUDE is {lat}, {lon}", source=source, field=field,
                               expected="degrees in [-90, 90] and [-180, 180]")
    return MissionItem(seq=seq, current=integer(1), frame=integer(2), command=integer(3),
                       param1=number(4), param2=number(5), param3=number(6), param4=number(7),
                       x=deg_to_e7(lat), y=deg_to_e7(lon), z=number(10), autocontinue=integer(11))
