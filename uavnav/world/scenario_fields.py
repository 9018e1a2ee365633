"""The reader under scenario files: the documented range of every field and ``_Table``, a TOML table
read with typed getters that name the source and the dotted field path (see uavnav.world.scenario).
"""

from __future__ import annotations

import math
import re
from typing import Any

from uavnav.errors import ConfigError
from uavnav.world.obstacles import FRO_CAP, MAX_DENSITY

# ---------------------------------------------------------------------------------------------------
# The documented range of every scenario field (docs/limits.md lists this table). Keys are dotted field
# paths with ``[]`` for any array index; values (lo, hi, lo_open). ``_Table.number`` / ``vector`` take
# their bounds from here. Grid-dependent bounds (cells inside the grid, block sizes up to the grid's
# side) are checked where the grid is known. The upper bounds keep work bounded: a world is built and
# stepped in time proportional to time_budget_s (``show --time 7200`` takes ~12 s), and per target.

MAX_TIME_BUDGET_S = 7_200.0   # 2 h: longer than any multicopter flies on one battery
MAX_LIST = 1_000              # entries of any array of tables or cells (targets, fio, waypoints, ...)
MAX_TARGETS = 256
MAX_VEHICLES = 64             # a fleet's vehicles ([[uav]] entries or fleet.count)
_CELL = (-(2**31), 2**31 - 1, False)  # int32; validate() then names a cell outside the grid as such

SCENARIO_RANGES: dict[str, tuple[float | None, float | None, bool]] = {
    "seed": (0, 2**63 - 1, False),
    "time_budget_s": (0, MAX_TIME_BUDGET_S, True),
    "grid.size_cells": (4, 1024, False),
    "grid.cell_size_m": (0, 1000, True),
    "grid.origin.lat_deg": (-90, 90, False),
    "grid.origin.lon_deg": (-180, 180, False),
    "grid.origin.alt_m": (-500, 9000, False),
    "uav.start_cell": _CELL,
    "uav.speed_m_s": (0, 100, True),
    "uav.sensor_radius_m": (0, 10_000, True),
    "uav.sensor_noise_sigma_m": (0, 1000, False),
    "uav.p_detect": (0, 1, True),
    "uav.capture_radius_m": (0, 10_000, True),
    "uav.safety_margin_m": (0, 1000, False),
    "uav.takeoff_alt_m": (0, 10_000, True),
    "fleet.count": (1, MAX_VEHICLES, False),
    "fleet.min_separation_m": (0, 1000, False),
    "fleet.start_area_cells[]": _CELL,
    "obstacles.fio[].min_cell": _CELL,
    "obstacles.fio[].size_cells": (1, 1024, False),
    "obstacles.density.occupied_fraction": (0, MAX_DENSITY, False),
    "obstacles.fro.appear_window_s": (0, MAX_TIME_BUDGET_S, False),
    "obstacles.fro.fraction": (0, FRO_CAP, False),
    "obstacles.fro.initial_share": (0, 1, False),
    "obstacles.fro.min_uav_distance_m": (0, 10_000, False),
    "obstacles.dynamic.count": (0, MAX_LIST, False),
    "obstacles.dynamic.speed_m_s": (0, 100, True),
    "obstacles.dynamic.turn_sigma_rad_s": (0, 10, False),
    "targets[].cell": _CELL,
    "targets[].velocity_m_s": (-100, 100, False),
    "targets[].speed_m_s": (0, 100, True),
    "targets[].turn_sigma_rad_s": (0, 10, False),
    "targets[].waypoints_cells[]": _CELL,
    "targets[].windows_s[]": (0, MAX_TIME_BUDGET_S, False),
    "targets[].jumps[].t_s": (0, MAX_TIME_BUDGET_S, False),
    "targets[].jumps[].cell": _CELL,
    "planner.k1": (0, 1e6, False),
    "planner.k2": (0, 1e6, False),
    "planner.k3": (0, 1e6, False),
}
#: Arrays and their most entries.
SCENARIO_LIST_LIMITS = {"uav": MAX_VEHICLES, "targets": MAX_TARGETS, "obstacles.fio": MAX_LIST,
                        "targets[].waypoints_cells": MAX_LIST, "targets[].windows_s": MAX_LIST,
                        "targets[].jumps": MAX_LIST}
_INDEX = re.compile(r"\[\d+\]")
_UAV_ENTRY = re.compile(r"^uav\[\d+\]\.")     # each [[uav]] entry has the ranges of [uav]


def _range_of(fld: str) -> tuple[float | None, float | None, bool] | None:
    return SCENARIO_RANGES.get(_INDEX.sub("[]", _UAV_ENTRY.sub("uav.", fld)))


def _list_limit(fld: str) -> int | None:
    return SCENARIO_LIST_LIMITS.get(_INDEX.sub("[]", fld))


# ---------------------------------------------------------------------------------------------------
# Reading and checking


class _Table:
    """One TOML table being read: typed getters that name ``source`` and the dotted field path, and an
    unknown-key check at the end."""

    def __init__(self, data: Any, source: str, path: str) -> None:
        self.source, self.path = source, path
        if not isinstance(data, dict):
            raise self.error(path, f"is a {type(data).__name__}", "a table")
        self.data = data
        self.used: set[str] = set()

    def f(self, key: str) -> str:
        return f"{self.path}.{key}" if self.path else key

    def error(self, fld: str, message: str, expected: str) -> ConfigError:
        return ConfigError(message, source=self.source, field=fld or "<top level>", expected=expected)

    def has(self, key: str) -> bool:
        return key in self.data

    def raw(self, key: str, default: Any = ..., expected: str = "a value") -> Any:
        self.used.add(key)
        if key not in self.data:
            if default is ...:
                raise self.error(self.f(key), "missing", expected)
            return default
        return self.data[key]

    def number(self, key: str, default: Any = ..., *, lo: float | None = None, hi: float | None = None,
               lo_open: bool = False, hi_open: bool = False, integer: bool = False) -> Any:
        kind = "an integer" if integer else "a number"
        if (known := _range_of(self.f(key))) is not None:
            lo, hi, lo_open = known
        rng = _range_text(lo, hi, lo_open, hi_open)
        expected = f"{kind}{rng}"
        v = self.raw(key, default, expected)
        if v is default and default is not ...:
            return v
        return _check_number(v, self.f(key), expected, self, lo, hi, lo_open, hi_open, integer)

    def string(self, key: str, default: Any = ..., choices: tuple[str, ...] | None = None,
               pattern: str | None = None) -> Any:
        expected = f"one of {', '.join(choices)}" if choices else "a string"
        v = self.raw(key, default, expected)
        if v is default and default is not ...:
            return v
        if not isinstance(v, str):
            raise self.error(self.f(key), f"is {v!r}", expected)
        if choices and v not in choices:
            raise self.error(self.f(key), f"is {v!r}", expected)
        if pattern and not re.fullmatch(pattern, v):
            raise self.error(self.f(key), f"is {v!r}", f"a name matching {pattern}")
        return v

    def boolean(self, key: str, default: Any = ...) -> Any:
        v = self.raw(key, default, "true or false")
        if not isinstance(v, bool):
            raise self.error(self.f(key), f"is {v!r}", "true or false")
        return v

    def vector(self, key: str, n: int, default: Any = ..., *, integer: bool = False,
               lo: float | None = None, hi: float | None = None) -> Any:
        kind = "integers" if integer else "numbers"
        if (known := _range_of(self.f(key))) is not None:
            lo, hi, _ = known
        shown = "" if (lo, hi, False) == _CELL else _range_text(lo, hi, False, False)
        expected = f"an array of {n} {kind}{shown}"
        v = self.raw(key, default, expected)
        if v is default and default is not ...:
            return v
        return _vector(v, n, self.f(key), expected, self, integer, lo, hi)

    def table(self, key: str, required: bool = False) -> _Table | None:
        v = self.raw(key, ... if required else None, "a table")
        if v is None:
            return None
        return _Table(v, self.source, self.f(key))

    def tables(self, key: str) -> list[_Table]:
        v = self.raw(key, [], "an array of tables ([[...]])")
        if not isinstance(v, list):
            raise self.error(self.f(key), f"is a {type(v).__name__}", "an array of tables ([[...]])")
        check_length(v, self.f(key), self)
        return [_Table(item, self.source, f"{self.f(key)}[{i}]") for i, item in enumerate(v)]

    def done(self) -> None:
        unknown = sorted(set(self.data) - self.used)
        if unknown:
            known = ", ".join(sorted(self.used))
            raise self.error(self.f(unknown[0]), "unknown key", f"one of: {known}")


def check_length(v: list, fld: str, t: _Table) -> None:
    """Arrays are bounded (SCENARIO_LIST_LIMITS): 10^6 targets is refused before any is read."""
    limit = _list_limit(fld)
    if limit is not None and len(v) > limit:
        raise t.error(fld, f"has {len(v):,} entries", f"at most {limit:,}")


def _range_text(lo: float | None, hi: float | None, lo_open: bool, hi_open: bool) -> str:
    if lo is None and hi is None:
        return ""
    if hi is None:
        return f" {'>' if lo_open else '>='} {lo}"
    if lo is None:
        return f" {'<' if hi_open else '<='} {hi}"
    return f" in {'(' if lo_open else '['}{lo}, {hi}{')' if hi_open else ']'}"


def _check_number(v: Any, fld: str, expected: str, t: _Table, lo: float | None, hi: float | None,
                  lo_open: bool, hi_open: bool, integer: bool) -> Any:
    if isinstance(v, bool) or not isinstance(v, int | float) or (integer and not isinstance(v, int)):
        raise t.error(fld, f"is {v!r} ({type(v).__name__})", expected)
    if isinstance(v, float) and not math.isfinite(v):
        raise t.error(fld, f"is {v!r}, not a finite number", expected)
    if ((lo is not None and (v < lo or (lo_open and v == lo)))
            or (hi is not None and (v > hi or (hi_open and v == hi)))):
        raise t.error(fld, f"{v!r} is out of range", expected)
    return v


def _vector(v: Any, n: int, fld: str, expected: str, t: _Table, integer: bool,
            lo: float | None = None, hi: float | None = None) -> tuple:
    if (known := _range_of(fld)) is not None and lo is None and hi is None:
        lo, hi, _ = known
        if known != _CELL:
            expected += _range_text(lo, hi, False, False)
    if not isinstance(v, list) or len(v) != n:
        raise t.error(fld, f"is {v!r}", expected)
    return tuple(_check_number(x, fld, expected, t, lo, hi, False, False, integer) for x in v)
