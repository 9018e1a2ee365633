"""Shared fixtures and hypothesis strategies for the mission tests."""

from __future__ import annotations

import math
import struct

import numpy as np
import pytest
from hypothesis import strategies as st
from pymavlink.dialects.v20 import common as mavlink

from uavnav.geo import GeoOrigin
from uavnav.mission.items import MissionItem, canonical_frame
from uavnav.mission.mission import (
    FenceCircle,
    FencePolygon,
    Flavour,
    HomePosition,
    Mission,
    RallyPoint,
    fence_to_items,
    home_item,
    rally_to_items,
)
from uavnav.mission.validate import nan_params

ORIGIN = GeoOrigin(47.397742, 8.545594, 488.0)


@pytest.fixture
def origin() -> GeoOrigin:
    return ORIGIN


@pytest.fixture
def path_enu_m() -> np.ndarray:
    return np.array([[0.0, 0.0, 10.0], [50.0, 20.0, 15.0], [100.0, 80.0, 20.5], [140.0, 60.0, 12.0]])


def _f32(x: float) -> bytes | float:
    try:
        return struct.pack("<f", x)
    except OverflowError:
        return x


def same_item(a: MissionItem, b: MissionItem, *, compare_current: bool = True) -> bool:
    """Field-by-field equality with NaN == NaN, frames compared in their plain form and the float fields
    as the wire carries them (float32: the files write a float32 as its shortest decimal)."""
    def eq(x: float, y: float) -> bool:
        return (math.isnan(x) and math.isnan(y)) or x == y or _f32(x) == _f32(y)
    return (a.seq == b.seq and canonical_frame(a.frame) == canonical_frame(b.frame)
            and a.command == b.command and (not compare_current or a.current == b.current)
            and a.autocontinue == b.autocontinue
            and all(eq(x, y) for x, y in zip(a.params(), b.params(), strict=True))
            and a.x == b.x and a.y == b.y and eq(a.z, b.z) and a.mission_type == b.mission_type)


def assert_same_items(a, b, *, compare_current: bool = True) -> None:
    assert len(a) == len(b)
    for x, y in zip(a, b, strict=True):
        assert same_item(x, y, compare_current=compare_current), f"{x} != {y}"


# --- hypothesis strategies ------------------------------------------------------------------------
_f = st.floats(min_value=-1e6, max_value=1e6, allow_nan=False, allow_infinity=False)
param = st.one_of(_f, st.just(math.nan))
lat_e7 = st.integers(min_value=-900_000_000, max_value=900_000_000)
lon_e7 = st.integers(min_value=-1_800_000_000, max_value=1_800_000_000)
lat_deg = st.integers(min_value=-899_999_999, max_value=899_999_999).map(lambda v: v / 1e7)
lon_deg = st.integers(min_value=-1_799_999_999, max_value=1_799_999_999).map(lambda v: v / 1e7)
commands = st.sampled_from([mavlink.MAV_CMD_NAV_WAYPOINT, mavlink.MAV_CMD_NAV_TAKEOFF,
                            mavlink.MAV_CMD_NAV_LAND, mavlink.MAV_CMD_NAV_LOITER_UNLIM,
                            mavlink.MAV_CMD_NAV_LOITER_TIME, mavlink.MAV_CMD_NAV_RETURN_TO_LAUNCH,
                            mavlink.MAV_CMD_DO_CHANGE_SPEED, mavlink.MAV_CMD_CONDITION_DELAY])
frames = st.sampled_from([mavlink.MAV_FRAME_GLOBAL, mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT,
                          mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT, mavlink.MAV_FRAME_GLOBAL_INT,
                          mavlink.MAV_FRAME_GLOBAL_TERRAIN_ALT, mavlink.MAV_FRAME_MISSION])


@st.composite
def mission_items(draw, seq: int) -> MissionItem:
    """An item that passes uavnav.mission.validate's semantic checks (NaN only where the MAV_CMD docs
    give it a meaning, no negative hold / time / radius where those have minValue 0); values may be
    implausible (the round-trip tests load with allow_implausible=True)."""
    command = draw(commands)
    nan_ok = nan_params(command)
    ps = [draw(param if k in nan_ok else _f) for k in range(1, 5)]
    if command in (mavlink.MAV_CMD_NAV_WAYPOINT, mavlink.MAV_CMD_NAV_LOITER_TIME,
                   mavlink.MAV_CMD_CONDITION_DELAY):
        ps[0] = abs(ps[0])
    if command == mavlink.MAV_CMD_NAV_WAYPOINT:
        ps[1] = abs(ps[1])
    return MissionItem(seq=seq, frame=draw(frames), command=command, current=draw(st.integers(0, 1)),
                       autocontinue=draw(st.integers(0, 1)), param1=ps[0], param2=ps[1],
                       param3=ps[2], param4=ps[3], x=draw(lat_e7), y=draw(lon_e7),
                       z=draw(st.floats(-500, 10000)))


@st.composite
def missions(draw, *, with_fence_rally: bool = True) -> Mission:
    flavour = draw(st.sampled_from(list(Flavour)))
    home = HomePosition(draw(lat_deg), draw(lon_deg), draw(st.floats(-400, 5000)))
    n = draw(st.integers(0, 12))
    start = 1 if flavour.reserves_home else 0
    items = [home_item(home)] if flavour.reserves_home else []
    items += [draw(mission_items(seq)) for seq in range(start, start + n)]
    fence, rally = (), ()
    if with_fence_rally:
        polys = draw(st.lists(st.builds(
            FencePolygon, st.lists(st.tuples(lat_deg, lon_deg), min_size=3, max_size=6).map(tuple),
            st.booleans()), max_size=2))
        circles = draw(st.lists(st.builds(FenceCircle, lat_deg, lon_deg, st.floats(1, 1e5), st.booleans()),
                                max_size=2))
        fence = fence_to_items(polys, circles)
        rally = rally_to_items(draw(st.lists(st.builds(RallyPoint, lat_deg, lon_deg, st.floats(-100, 1000)),
                                             max_size=3)))
    return Mission(items=tuple(items), flavour=flavour, home=home, fence_items=fence, rally_items=rally,
                   cruise_speed_m_s=draw(st.floats(0.5, 50)), hover_speed_m_s=draw(st.floats(0.5, 20)))
