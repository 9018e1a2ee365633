"""Pre-flight: is the mission where the vehicle is? A mission planned on a scenario in Zürich, flown by a
vehicle whose home is in Canberra, is a well-formed upload and a 16,000 km flight; ``fly`` and ``run``
refuse it before arming, ``upload`` warns (issue 29).
"""

from __future__ import annotations

import math
from typing import Any

from uavnav.errors import ConfigError
from uavnav.mission.items import GLOBAL_FRAMES, has_position

DEFAULT_MAX_HOME_DISTANCE_M = 1000.0
OPTION = "--max-home-distance-m"
EARTH_RADIUS_M = 6_371_008.8   # mean radius: a great-circle distance to a few metres in 1000 m is plenty


def ground_distance_m(lat1_deg: float, lon1_deg: float, lat2_deg: float, lon2_deg: float) -> float:
    """Great-circle (haversine) distance in metres."""
    p1, p2 = math.radians(lat1_deg), math.radians(lat2_deg)
    dp, dl = p2 - p1, math.radians(lon2_deg - lon1_deg)
    a = math.sin(dp / 2) ** 2 + math.cos(p1) * math.cos(p2) * math.sin(dl / 2) ** 2
    return 2 * EARTH_RADIUS_M * math.asin(min(1.0, math.sqrt(a)))


def distance_text(dist_m: float) -> str:
    """``16,512.3 km`` or ``1,104 m``."""
    return f"{dist_m / 1000:,.1f} km" if dist_m >= 10_000 else f"{dist_m:,.0f} m"


def first_position(mission: Any) -> tuple[int, float, float] | None:
    """(seq, lat, lon) of the mission's first item with a geographic position (a takeoff at 0, 0 means
    "here" on both autopilots and is skipped), or None when it has none."""
    for item in mission.nav_items:
        if has_position(item.command) and item.frame in GLOBAL_FRAMES and (item.x, item.y) != (0, 0):
            return item.seq, item.lat_deg, item.lon_deg
    return None


def home_distance_m(mission: Any, home_lat_deg: float, home_lon_deg: float) -> tuple[int, float] | None:
    """(seq, metres) from the vehicle's home to the mission's first positioned item."""
    first = first_position(mission)
    if first is None:
        return None
    seq, lat, lon = first
    return seq, ground_distance_m(home_lat_deg, home_lon_deg, lat, lon)


def far_from_home(mission: Any, home: Any, max_m: float, source: str | None) -> str | None:
    """The one-line complaint when the mission starts more than ``max_m`` from ``home`` (None if not)."""
    found = home_distance_m(mission, home.lat_deg, home.lon_deg)
    if found is None or found[1] <= max_m:
        return None
    seq, dist_m = found
    return (f"{source or 'the mission'}: its first position (seq {seq}) is {distance_text(dist_m)} from "
            f"the vehicle's home ({home.lat_deg:.6f}, {home.lon_deg:.6f})")


def check_home_distance(mission: Any, home: Any, max_m: float, source: str | None) -> None:
    """ConfigError (exit 2) when the mission starts more than ``max_m`` from the vehicle's home."""
    text = far_from_home(mission, home, max_m, source)
    if text is not None:
        raise ConfigError(text, expected=f"a mission within {OPTION} {max_m:g} of home; start the vehicle "
                                         f"where the mission is, or pass a larger {OPTION}")
