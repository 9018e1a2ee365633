"""The one check between mission input (files, the builder, the API) and the wire.

Three layers, each a superset of the one before:

* :func:`check_wire_types` — every MISSION_ITEM_INT field fits its wire type: ``seq``/``command`` uint16,
  ``frame``/``current``/``autocontinue``/``mission_type`` uint8, ``x``/``y`` int32, params and ``z``
  float32 (NaN allowed here, ±inf and |v| > FLT_MAX not: pymavlink's ``struct.pack`` would raise
  mid-transfer, or silently round 1e39 to inf). At most 65,535 items per list (MISSION_COUNT is uint16).
  :class:`~uavnav.mission.mission.Mission` runs it on construction, so no Mission can crash the packer.
* :func:`check_semantics` — what the fields mean: ``command`` is in pymavlink's MAV_CMD table (the
  ardupilotmega dialect, a superset of common), ``frame`` is a MAV_FRAME a mission item may use,
  ``current``/``autocontinue`` 0 or 1, a param is NaN only where the MAV_CMD documentation says NaN
  means "unset / use the current mode", ``z`` is finite, a global frame's x/y are degE7 within ±90/±180,
  seqs run 0..n-1, a DO_JUMP lands on an item of the list. The link's upload entry runs this.
* :func:`validate_mission` — the above plus plausibility (:class:`Plausibility`): altitude, hold and
  loiter times, radii and speeds a real flight could use. The readers and the builder run it;
  ``allow_implausible=True`` (CLI ``--allow-implausible``) skips only this layer.

Every failure is one :class:`~uavnav.errors.MissionFileError` (exit 2) naming the source, where the item
is (a :data:`Locator` turns (mission_type, seq, field) into "line 7 (seq 5) ALTITUDE" or
"mission.items[3].params[6]"), the field, and what was expected.
"""

from __future__ import annotations

import math
import numbers
import re
import struct
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass, fields
from functools import cache
from typing import TYPE_CHECKING, Any

from pymavlink.dialects.v20 import common as _m

from uavnav.errors import MissionFileError
from uavnav.mission.items import ALTITUDE_FRAMES, GLOBAL_FRAMES, MissionItem, has_position

if TYPE_CHECKING:
    from uavnav.mission.mission import Mission

#: MAVLink float fields are IEEE 754 binary32: the largest finite value.
FLT_MAX = 3.4028234663852886e38
MAX_ITEMS = 0xFFFF  # MISSION_COUNT.count is uint16: seqs 0..65,534
UINT8, UINT16 = 0xFF, 0xFFFF
INT32_MIN, INT32_MAX = -(2**31), 2**31 - 1

#: (mission_type, seq, field) -> where that is in the input, e.g. "line 7 (seq 5) ALTITUDE".
Locator = Callable[[int, int, str], str]

_TYPE_NAMES = {0: "mission", 1: "fence", 2: "rally"}

#: Frames a mission item may use (the mission protocol's global, mission and local frames; the BODY_*
#: frames are for setpoints and commands, the RESERVED ones for nothing).
MISSION_FRAMES = frozenset({
    _m.MAV_FRAME_GLOBAL, _m.MAV_FRAME_LOCAL_NED, _m.MAV_FRAME_MISSION, _m.MAV_FRAME_GLOBAL_RELATIVE_ALT,
    _m.MAV_FRAME_LOCAL_ENU, _m.MAV_FRAME_GLOBAL_INT, _m.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT,
    _m.MAV_FRAME_GLOBAL_TERRAIN_ALT, _m.MAV_FRAME_GLOBAL_TERRAIN_ALT_INT,
})
_FRAME_NAMES = {k: v.name for k, v in _m.enums["MAV_FRAME"].items()}


@cache
def mav_cmd_table() -> dict[int, Any]:
    """MAV_CMD value -> pymavlink's EnumEntry (name, param descriptions), ardupilotmega dialect (a
    superset of common; imported on first use, the Mission type itself does not need it)."""
    from pymavlink.dialects.v20 import ardupilotmega

    return {k: v for k, v in ardupilotmega.enums["MAV_CMD"].items() if not v.name.endswith("_ENUM_END")}


@cache
def nan_params(command: int) -> frozenset[int]:
    """The params (1..4) of ``command`` that may be NaN: those whose MAV_CMD description (pymavlink's
    copy of the XML) says what NaN means there, e.g. NAV_WAYPOINT param4 "NaN to use the current system
    yaw heading mode"."""
    entry = mav_cmd_table().get(command)
    if entry is None:
        return frozenset()
    return frozenset(k for k, text in entry.param.items() if k <= 4 and re.search(r"\bNaN\b", text))


def command_name(command: int) -> str:
    entry = mav_cmd_table().get(command)
    return entry.name if entry is not None else f"command {command}"


@dataclass(frozen=True)
class Plausibility:
    """Values the wire can carry but no real flight uses; refused unless overridden.

    Altitudes are z in the item's frame (above home, above terrain or AMSL): -500 m is below the Dead
    Sea shore, 10 km above any copter's ceiling. Times are seconds, radii metres, speeds m/s.
    """

    alt_min_m: float = -500.0
    alt_max_m: float = 10_000.0
    hold_max_s: float = 3_600.0
    loiter_time_max_s: float = 3_600.0
    loiter_turns_max: float = 255.0
    radius_max_m: float = 10_000.0
    fence_radius_max_m: float = 100_000.0
    speed_max_m_s: float = 100.0
    delay_max_s: float = 3_600.0


PLAUSIBLE = Plausibility()
_OVERRIDE = "--allow-implausible / allow_implausible=True to override"


class _Check:
    """Raises the one-line error for one item's field, located by the locator."""

    def __init__(self, source: str, locate: Locator | None) -> None:
        self.source = source
        self.locate = locate or _default_locator

    def fail(self, item: MissionItem, field: str, message: str, expected: str) -> MissionFileError:
        return MissionFileError(message, source=self.source,
                                field=self.locate(item.mission_type, item.seq, field), expected=expected)


def _default_locator(mission_type: int, seq: int, field: str) -> str:
    return f"{_TYPE_NAMES.get(mission_type, f'type {mission_type}')} item {seq} {field}"


def _show(v: object) -> str:
    """A value for an error line: short, even for a 300-digit integer."""
    text = repr(v)
    if len(text) <= 24:
        return text
    try:
        return f"{float(v):.6g} ({len(text)} characters)"  # type: ignore[arg-type]
    except (TypeError, ValueError, OverflowError):
        return f"{text[:20]}... ({len(text)} characters)"


def _is_f32(v: object) -> bool:
    """A real number a binary32 field can hold (NaN included; inf and beyond FLT_MAX not)."""
    if isinstance(v, float):  # the common case first: this runs for every field of 65,535 items
        return v != v or -FLT_MAX <= v <= FLT_MAX
    if isinstance(v, bool) or not isinstance(v, numbers.Real):
        return False
    try:
        f = float(v)
    except OverflowError:
        return False
    return f != f or -FLT_MAX <= f <= FLT_MAX


_INT_FIELDS = (("seq", 0, UINT16), ("command", 0, UINT16), ("frame", 0, UINT8), ("current", 0, UINT8),
               ("autocontinue", 0, UINT8), ("mission_type", 0, UINT8), ("x", INT32_MIN, INT32_MAX),
               ("y", INT32_MIN, INT32_MAX))
_FLOAT_FIELDS = ("param1", "param2", "param3", "param4", "z")
_WIRE_TYPE = {"seq": "uint16", "command": "uint16", "frame": "uint8", "current": "uint8",
              "autocontinue": "uint8", "mission_type": "uint8", "x": "int32", "y": "int32"}


# MissionItem's fields in declaration order, packed as their MISSION_ITEM_INT wire types
_ITEM_WIRE = struct.Struct("<HBHBBffffiifB")
_PLAIN_TYPES = frozenset({int, float})
_INF = math.inf


def _fits_plainly(it: MissionItem) -> bool:
    """The common case in one ``struct`` call: plain ints and floats (no bool, no numpy scalar) that
    pack, no infinity. False sends the item through the field-by-field check, which names the field."""
    values = tuple(it.__dict__.values())
    if not _PLAIN_TYPES.issuperset(map(type, values)):
        return False
    try:
        _ITEM_WIRE.pack(*values)
    except (struct.error, OverflowError):
        return False
    floats = values[5:9] + values[11:12]
    return _INF not in floats and -_INF not in floats


def check_wire_types(items: Sequence[MissionItem], *, source: str = "<mission>",
                     locate: Locator | None = None) -> None:
    """Every field of every item fits its MISSION_ITEM_INT wire type, and the list fits MISSION_COUNT."""
    c = _Check(source, locate)
    if len(items) > MAX_ITEMS:
        it = items[MAX_ITEMS]
        raise c.fail(it, "seq", f"is item {len(items):,} of the list",
                     f"at most {MAX_ITEMS:,} items (MISSION_COUNT.count is uint16)")
    for it in items:
        if _fits_plainly(it):
            continue
        for name, lo, hi in _INT_FIELDS:
            v = getattr(it, name)
            if isinstance(v, bool) or not isinstance(v, int) or not lo <= v <= hi:
                raise c.fail(it, name, f"is {_show(v)}", f"a {_WIRE_TYPE[name]} integer in [{lo}, {hi}]")
        for name in _FLOAT_FIELDS:
            v = getattr(it, name)
            if not _is_f32(v):
                raise c.fail(it, name, f"is {_show(v)}",
                             "a float32 value (finite, |v| <= 3.4e38, or NaN where the command allows it)")


def check_semantics(items: Sequence[MissionItem], mission_type: int | None = None, *,
                    source: str = "<mission>", locate: Locator | None = None) -> None:
    """What each field means on the wire (see the module docstring); implies :func:`check_wire_types`."""
    check_wire_types(items, source=source, locate=locate)
    c = _Check(source, locate)
    known = mav_cmd_table()
    for i, it in enumerate(items):
        if it.seq != i:
            raise c.fail(it, "seq", f"is {it.seq} at position {i}", "seqs numbered 0..n-1 in order")
        if mission_type is not None and it.mission_type != mission_type:
            raise c.fail(it, "mission_type", f"is {it.mission_type}", f"{mission_type} for this list")
        if it.mission_type not in _TYPE_NAMES:
            raise c.fail(it, "mission_type", f"is {it.mission_type}", "0 mission, 1 fence or 2 rally")
        if it.command not in known:
            raise c.fail(it, "command", f"{it.command} is not a known MAV_CMD",
                         "a command of the MAVLink MAV_CMD enum (common / ardupilotmega)")
        if it.frame not in MISSION_FRAMES:
            name = _FRAME_NAMES.get(it.frame)
            got = f"{it.frame} ({name})" if name else f"{it.frame}, not a MAV_FRAME"
            raise c.fail(it, "frame", f"is {got}", "a MAV_FRAME for mission items: "
                         + ", ".join(str(f) for f in sorted(MISSION_FRAMES)))
        for name in ("current", "autocontinue"):
            if getattr(it, name) not in (0, 1):
                raise c.fail(it, name, f"is {getattr(it, name)}", "0 or 1")
        nan_ok = nan_params(it.command)
        for k, v in enumerate(it.params(), start=1):
            if math.isnan(v) and k not in nan_ok:
                allowed = (f"NaN only in param{', param'.join(map(str, sorted(nan_ok)))}" if nan_ok
                           else "no NaN param")
                raise c.fail(it, f"param{k}", "is NaN",
                             f"a number: {command_name(it.command)} has {allowed}")
        if not math.isfinite(it.z):
            raise c.fail(it, "z", f"is {it.z}", "a finite altitude / z")
        if it.frame in GLOBAL_FRAMES and (has_position(it.command) or it.x or it.y):
            if not -900_000_000 <= it.x <= 900_000_000:
                raise c.fail(it, "x", f"latitude {it.x / 1e7} deg", "degrees in [-90, 90]")
            if not -1_800_000_000 <= it.y <= 1_800_000_000:
                raise c.fail(it, "y", f"longitude {it.y / 1e7} deg", "degrees in [-180, 180]")
        if it.command == _m.MAV_CMD_DO_JUMP:
            _check_jump(c, it, len(items))
        _check_meaning(c, it)


def _check_jump(c: _Check, it: MissionItem, count: int) -> None:
    target, repeat = it.param1, it.param2
    if target != int(target) or not 0 <= target < count:
        raise c.fail(it, "param1", f"DO_JUMP target {target}",
                     f"the seq of an item, an integer in [0, {count})")
    if repeat != int(repeat) or not -1 <= repeat <= 32_767:
        raise c.fail(it, "param2", f"DO_JUMP repeat count {repeat}",
                     "an integer in [-1, 32767] (-1 = forever)")


_VERTEX_COMMANDS = (_m.MAV_CMD_NAV_FENCE_POLYGON_VERTEX_INCLUSION,
                    _m.MAV_CMD_NAV_FENCE_POLYGON_VERTEX_EXCLUSION)


def _check_meaning(c: _Check, it: MissionItem) -> None:
    """Signs and integer-ness the MAV_CMD docs give (minValue 0, "Number of ...")."""
    cmd, p = it.command, it.params()
    nonneg: tuple[int, ...] = ()
    if cmd in (_m.MAV_CMD_NAV_WAYPOINT, _m.MAV_CMD_NAV_SPLINE_WAYPOINT):
        nonneg = (1, 2) if cmd == _m.MAV_CMD_NAV_WAYPOINT else (1,)
    elif cmd in (_m.MAV_CMD_NAV_LOITER_TIME, _m.MAV_CMD_NAV_LOITER_TURNS, _m.MAV_CMD_CONDITION_DELAY,
                 _m.MAV_CMD_CONDITION_DISTANCE):
        nonneg = (1,)
    elif cmd in (_m.MAV_CMD_NAV_FENCE_CIRCLE_INCLUSION, _m.MAV_CMD_NAV_FENCE_CIRCLE_EXCLUSION):
        if not p[0] > 0:
            raise c.fail(it, "param1", f"fence circle radius {p[0]} m", "a radius > 0 m")
    elif cmd in _VERTEX_COMMANDS and (p[0] != int(p[0]) or not 3 <= p[0] <= UINT8):
        raise c.fail(it, "param1", f"polygon vertex count {p[0]}", "an integer in [3, 255]")
    for k in nonneg:
        if p[k - 1] < 0:
            raise c.fail(it, f"param{k}", f"is {p[k - 1]}", f"{_PARAM_MEANING.get((cmd, k), 'a value')} >= 0")


_PARAM_MEANING = {
    (_m.MAV_CMD_NAV_WAYPOINT, 1): "a hold time in s",
    (_m.MAV_CMD_NAV_WAYPOINT, 2): "an acceptance radius in m",
    (_m.MAV_CMD_NAV_SPLINE_WAYPOINT, 1): "a hold time in s",
    (_m.MAV_CMD_NAV_LOITER_TIME, 1): "a loiter time in s",
    (_m.MAV_CMD_NAV_LOITER_TURNS, 1): "a number of turns",
    (_m.MAV_CMD_CONDITION_DELAY, 1): "a delay in s",
    (_m.MAV_CMD_CONDITION_DISTANCE, 1): "a distance in m",
}


def check_plausible(items: Iterable[MissionItem], limits: Plausibility = PLAUSIBLE, *,
                    source: str = "<mission>", locate: Locator | None = None) -> None:
    """Values a real flight could use (:class:`Plausibility`); run after :func:`check_semantics`."""
    c = _Check(source, locate)
    L = limits

    def within(it: MissionItem, field: str, v: float, lo: float, hi: float, what: str) -> None:
        if not lo <= v <= hi:
            raise c.fail(it, field, f"{what} {v:g} is implausible", f"{lo:g} to {hi:g}; {_OVERRIDE}")

    for it in items:
        cmd, p = it.command, it.params()
        if has_position(cmd) and it.frame in ALTITUDE_FRAMES and it.mission_type != 1:
            within(it, "z", it.z, L.alt_min_m, L.alt_max_m, "altitude (m)")
        if cmd in (_m.MAV_CMD_NAV_WAYPOINT, _m.MAV_CMD_NAV_SPLINE_WAYPOINT):
            within(it, "param1", p[0], 0, L.hold_max_s, "hold time (s)")
        if cmd == _m.MAV_CMD_NAV_WAYPOINT:
            within(it, "param2", p[1], 0, L.radius_max_m, "acceptance radius (m)")
            within(it, "param3", p[2], -L.radius_max_m, L.radius_max_m, "pass radius (m)")
        elif cmd == _m.MAV_CMD_NAV_LOITER_TIME:
            within(it, "param1", p[0], 0, L.loiter_time_max_s, "loiter time (s)")
        elif cmd == _m.MAV_CMD_NAV_LOITER_TURNS:
            within(it, "param1", p[0], 0, L.loiter_turns_max, "loiter turns")
        elif cmd == _m.MAV_CMD_CONDITION_DELAY:
            within(it, "param1", p[0], 0, L.delay_max_s, "delay (s)")
        elif cmd == _m.MAV_CMD_DO_CHANGE_SPEED and p[1] not in (-1.0, -2.0):  # -1 no change, -2 default
            within(it, "param2", p[1], 0, L.speed_max_m_s, "speed (m/s)")
        elif cmd in (_m.MAV_CMD_NAV_FENCE_CIRCLE_INCLUSION, _m.MAV_CMD_NAV_FENCE_CIRCLE_EXCLUSION):
            within(it, "param1", p[0], 0, L.fence_radius_max_m, "fence radius (m)")
        if cmd in (_m.MAV_CMD_NAV_LOITER_UNLIM, _m.MAV_CMD_NAV_LOITER_TIME, _m.MAV_CMD_NAV_LOITER_TURNS):
            within(it, "param3", p[2], -L.radius_max_m, L.radius_max_m, "loiter radius (m)")
        elif cmd == _m.MAV_CMD_NAV_LOITER_TO_ALT:
            within(it, "param2", p[1], -L.radius_max_m, L.radius_max_m, "loiter radius (m)")


def validate_items(items: Sequence[MissionItem], mission_type: int | None = None, *,
                   source: str = "<mission>", locate: Locator | None = None,
                   allow_implausible: bool = False, limits: Plausibility = PLAUSIBLE) -> None:
    """:func:`check_semantics` and, unless ``allow_implausible``, :func:`check_plausible`."""
    check_semantics(items, mission_type, source=source, locate=locate)
    if not allow_implausible:
        check_plausible(items, limits, source=source, locate=locate)


def validate_mission(mission: Mission, *, source: str = "<mission>", locate: Locator | None = None,
                     allow_implausible: bool = False, limits: Plausibility = PLAUSIBLE) -> Mission:
    """Check every list of ``mission`` (mission, fence, rally); returns it unchanged when it passes."""
    for mtype in (0, 1, 2):
        validate_items(mission.items_of(mtype), mtype, source=source, locate=locate,
                       allow_implausible=allow_implausible, limits=limits)
    return mission


def plausibility_table() -> list[tuple[str, float]]:
    """(name, value) of every plausibility limit, for the docs and ``--help``."""
    return [(f.name, getattr(PLAUSIBLE, f.name)) for f in fields(Plausibility)]


__all__ = ["FLT_MAX", "MAX_ITEMS", "MISSION_FRAMES", "PLAUSIBLE", "Locator", "Plausibility",
           "check_plausible", "check_semantics", "check_wire_types", "nan_params", "validate_items",
           "validate_mission"]
