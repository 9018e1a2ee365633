"""Upload verification by readback: does the vehicle hold the mission we sent?

A byte-for-byte comparison would fail on every real autopilot, a loose one would pass a corrupted upload.
So compare what the wire can carry, and accept only the normalisations the autopilots are known to make:

Always (both flavours)
- lat/lon (x, y) as integer degE7, exactly;
- altitude z to 1 cm (plus float32 spacing: z is a float on the wire);
- param1..4 as float32 (the wire type), NaN == NaN;
- frames in their plain form (GLOBAL_RELATIVE_ALT_INT == GLOBAL_RELATIVE_ALT: MISSION_ITEM_INT carries
  degE7 whatever the frame says);
- ``current`` is vehicle state (which item is active), not content: ignored;
- ``autocontinue`` of fence and rally items means nothing (they are not executed; MAVSDK's importer
  writes 0, QGC and we write 1): ignored.

ArduPilot (MAVLINK_NOTES.md, seen on ArduCopter SITL; AP_Mission / AP_Rally storage types)
- seq 0 comes back as the vehicle's own home: not compared;
- ``autocontinue`` always reads back 1 (MissionItemProtocol_Waypoints::get_item sets it);
- items with no position (RTL, DO_*, CONDITION_*) may come back in frame 0 (GLOBAL) with x/y/z 0:
  their location is not stored;
- NAV_WAYPOINT's acceptance radius (param2) and yaw (param4) are dropped (read back 0);
- hold / loiter times (NAV_WAYPOINT and NAV_LOITER_TIME param1) are whole seconds (uint16 storage);
- altitude is whole centimetres (int32 cm), within the 1 cm tolerance;
- a NaN param ("unset") reads back as 0: ArduPilot stores no NaN (inferred from its integer/float
  storage; not in the notes' list);
- rally altitude is whole metres (AP_Rally RallyLocation.alt is int16 metres).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from pymavlink.dialects.v20 import common as mavlink

from uavnav.mission.items import (
    MISSION_TYPE_MISSION,
    MISSION_TYPE_RALLY,
    MissionItem,
    canonical_frame,
    has_position,
)
from uavnav.mission.mission import Flavour, Mission

ALT_TOLERANCE_M = 0.01

_WHOLE_SECONDS_P1 = {mavlink.MAV_CMD_NAV_WAYPOINT, mavlink.MAV_CMD_NAV_LOITER_TIME}


@dataclass(frozen=True)
class Difference:
    """One way the received mission is not the one sent. ``seq`` is None for whole-mission fields."""

    seq: int | None
    field: str
    sent: Any
    received: Any
    reason: str = ""

    def __str__(self) -> str:
        where = "mission" if self.seq is None else f"seq {self.seq}"
        text = f"{where}: {self.field} sent {self.sent!r}, received {self.received!r}"
        return f"{text} ({self.reason})" if self.reason else text


def _f32_equal(a: float, b: float) -> bool:
    if math.isnan(a) or math.isnan(b):
        return math.isnan(a) and math.isnan(b)
    return bool(np.float32(a) == np.float32(b))


def _alt_equal(a: float, b: float) -> bool:
    if math.isnan(a) or math.isnan(b):
        return math.isnan(a) and math.isnan(b)
    slack = 2 * float(np.spacing(np.float32(max(abs(a), abs(b)))))
    return abs(a - b) <= ALT_TOLERANCE_M + slack


def _items(m: Mission | Sequence[MissionItem], mission_type: int) -> Sequence[MissionItem]:
    return m.items_of(mission_type) if isinstance(m, Mission) else m


def compare_missions(sent: Mission | Sequence[MissionItem], received: Mission | Sequence[MissionItem],
                     flavour: Flavour | str, *, mission_type: int = MISSION_TYPE_MISSION
                     ) -> list[Difference]:
    """Every meaningful difference between the items sent and those read back (empty: verified).

    ``sent`` / ``received`` are item lists of one mission type, or Missions (then ``mission_type``
    picks the list). ``flavour`` selects the autopilot's known normalisations (module docstring).
    """
    flavour = Flavour(flavour)
    s_items, r_items = _items(sent, mission_type), _items(received, mission_type)
    diffs: list[Difference] = []
    if len(s_items) != len(r_items):
        diffs.append(Difference(None, "count", len(s_items), len(r_items), "item count differs"))
    for s, r in zip(s_items, r_items, strict=False):
        diffs.extend(_compare_item(s, r, flavour))
    return diffs


def _compare_item(s: MissionItem, r: MissionItem, flavour: Flavour) -> list[Difference]:
    ap = flavour is Flavour.ARDUPILOT
    if ap and s.mission_type == MISSION_TYPE_MISSION and s.seq == 0:
        return []  # ArduPilot answers seq 0 with its own home
    out: list[Difference] = []

    def diff(field: str, a: Any, b: Any, reason: str = "") -> None:
        out.append(Difference(s.seq, field, a, b, reason))

    for name in ("seq", "mission_type", "command"):
        if getattr(s, name) != getattr(r, name):
            diff(name, getattr(s, name), getattr(r, name))
    if out:
        return out  # a different command makes the rest meaningless
    if s.autocontinue != r.autocontinue and s.mission_type == MISSION_TYPE_MISSION and not (
            ap and r.autocontinue == 1):
        diff("autocontinue", s.autocontinue, r.autocontinue)

    positionless = not has_position(s.command)
    if canonical_frame(s.frame) != canonical_frame(r.frame) and not (
            ap and positionless and r.frame == mavlink.MAV_FRAME_GLOBAL):
        diff("frame", s.frame, r.frame)
    for name in ("x", "y"):
        a, b = getattr(s, name), getattr(r, name)
        if a != b and not (ap and positionless and b == 0):
            diff(name, a, b, "degE7 must match exactly")
    if not _alt_equal(s.z, r.z) and not (ap and positionless and r.z == 0):
        if ap and s.mission_type == MISSION_TYPE_RALLY and _whole_within_one(s.z, r.z):
            pass  # AP_Rally stores whole metres
        else:
            diff("z", s.z, r.z, f"altitude differs by more than {ALT_TOLERANCE_M * 100:.0f} cm")

    for k, (a, b) in enumerate(zip(s.params(), r.params(), strict=True), start=1):
        if _f32_equal(a, b):
            continue
        if ap and _ardupilot_param_ok(s.command, k, a, b):
            continue
        diff(f"param{k}", a, b)
    return out


def _whole_within_one(a: float, b: float) -> bool:
    return math.isfinite(a) and float(b).is_integer() and abs(a - b) < 1.0


def _ardupilot_param_ok(command: int, k: int, sent: float, received: float) -> bool:
    if math.isnan(sent) and received == 0:
        return True  # no NaN in ArduPilot's storage
    if command == mavlink.MAV_CMD_NAV_WAYPOINT and k in (2, 4) and received == 0:
        return True  # acceptance radius and yaw are not stored for waypoints
    if command in _WHOLE_SECONDS_P1 and k == 1:
        return _whole_within_one(sent, received)  # hold / loiter time in whole seconds
    return False
