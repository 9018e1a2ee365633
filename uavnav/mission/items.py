"""Wire-level mission item: the fields of MAVLink MISSION_ITEM_INT, nothing friendlier.

Positions are integer degE7 (``x`` latitude, ``y`` longitude) because float MISSION_ITEM loses ~0.6 m;
``z`` is altitude in metres in ``frame``'s reference. The builder (builder.py) makes these from a path;
the file formats and the link read and write them.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

# MAV_MISSION_TYPE
MISSION_TYPE_MISSION, MISSION_TYPE_FENCE, MISSION_TYPE_RALLY, MISSION_TYPE_ALL = 0, 1, 2, 255


@dataclass(frozen=True)
class MissionItem:
    """One MISSION_ITEM_INT. ``param1..4`` may be NaN (meaning "unset" / "keep current")."""

    seq: int
    frame: int
    command: int
    current: int = 0
    autocontinue: int = 1
    param1: float = 0.0
    param2: float = 0.0
    param3: float = 0.0
    param4: float = 0.0
    x: int = 0
    y: int = 0
    z: float = 0.0
    mission_type: int = MISSION_TYPE_MISSION

    @property
    def lat_deg(self) -> float:
        return self.x / 1e7

    @property
    def lon_deg(self) -> float:
        return self.y / 1e7

    def with_seq(self, seq: int) -> MissionItem:
        return replace(self, seq=seq)

    def params(self) -> tuple[float, float, float, float]:
        return (self.param1, self.param2, self.param3, self.param4)


def deg_to_e7(deg: float) -> int:
    """Degrees -> the nearest integer degE7 (MISSION_ITEM_INT x/y)."""
    if not math.isfinite(deg):
        raise ValueError(f"latitude/longitude must be finite, got {deg}")
    return round(deg * 1e7)
