"""Upload verification by read-back: does the vehicle hold the mission we sent?

An autopilot reads back what it stored, not what it was sent: it drops fields, rounds others (whole
seconds, centimetres, float32 via radians) and rewrites frames and autocontinue, per command and per
firmware. So the sent items are first put through the autopilot's storage rules
(:func:`uavnav.mission.storage.stored_item`, one table for every command) and only then compared with
what came back. A difference is then a mission the vehicle really holds differently:

- seq, mission_type and command exactly (a different command makes the rest meaningless);
- frames in their plain form (GLOBAL_RELATIVE_ALT_INT == GLOBAL_RELATIVE_ALT);
- lat/lon (x, y) as integer degE7, exactly;
- altitude z to 1 cm (plus float32 spacing), params as float32, NaN == NaN;
- ``current`` is vehicle state (which item is active), not content: ignored;
- ``autocontinue`` of fence and rally items means nothing (they are not executed): ignored;
- ArduPilot's seq 0 is the vehicle's own home: not compared.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from uavnav.mission.items import MISSION_TYPE_MISSION, MissionItem, canonical_frame
from uavnav.mission.mission import Flavour, Mission
from uavnav.mission.storage import refusal, stored_item

ALT_TOLERANCE_M = 0.01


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
    picks the list). ``flavour`` selects the autopilot's storage rules (uavnav.mission.storage).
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
    if flavour.reserves_home and s.mission_type == MISSION_TYPE_MISSION and s.seq == 0:
        return []  # ArduPilot answers seq 0 with its own home
    out: list[Difference] = []

    def diff(field: str, a: Any, b: Any, reason: str = "") -> None:
        out.append(Difference(s.seq, field, a, b, reason))

    for name in ("seq", "mission_type", "command"):
        if getattr(s, name) != getattr(r, name):
            diff(name, getattr(s, name), getattr(r, name))
    if out:
        return out  # a different command makes the rest meaningless
    # a field is right when it reads back as the autopilot stores it, or as sent (a firmware that
    # keeps more than the table says still holds the same mission)
    kept = stored_item(s, flavour)
    note = f"{flavour} keeps {{}}" if refusal(s, flavour) is None else ""

    if (s.mission_type == MISSION_TYPE_MISSION
            and r.autocontinue not in (kept.autocontinue, s.autocontinue)):
        diff("autocontinue", s.autocontinue, r.autocontinue,
             note.format(kept.autocontinue) if kept.autocontinue != s.autocontinue else "")
    if canonical_frame(r.frame) not in (canonical_frame(kept.frame), canonical_frame(s.frame)):
        diff("frame", s.frame, r.frame, note.format(kept.frame) if kept.frame != s.frame else "")
    for name in ("x", "y"):
        a, b = getattr(kept, name), getattr(r, name)
        if b not in (a, getattr(s, name)):
            diff(name, getattr(s, name), b, "degE7 must match exactly")
    if not (_alt_equal(kept.z, r.z) or _alt_equal(s.z, r.z)):
        kept_z = note.format(f"{kept.z!r}; ") if kept.z != s.z and note else ""
        diff("z", s.z, r.z, f"{kept_z}altitude differs by more than {ALT_TOLERANCE_M * 100:.0f} cm")
    for k, (a, b, sent) in enumerate(zip(kept.params(), r.params(), s.params(), strict=True), start=1):
        if not (_f32_equal(a, b) or _f32_equal(sent, b)):
            diff(f"param{k}", sent, b, note.format(a) if not _f32_equal(a, sent) else "")
    return out
