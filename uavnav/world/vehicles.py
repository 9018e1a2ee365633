"""The vehicles of a scenario: one ``[uav]`` table (one vehicle, as always), an array of ``[[uav]]``
tables (one per vehicle, each with its own start cell and optional flavour), or one ``[uav]`` table as
the template of ``[fleet] count`` vehicles placed in ``[fleet] start_area_cells``. Format:
missions/README.md.

Vehicles placed in a start area take the free cells of the area in order (lowest layer first, then
north, then east), each at least ``min_separation_m`` from those placed before: the same scenario
always gives the same starts.
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass, replace
from typing import Any

import numpy as np

from uavnav.world.grid import GridSpec
from uavnav.world.scenario_fields import _Table, _vector

FLAVOURS = ("ardupilot", "px4")
DEFAULT_MIN_SEPARATION_M = 5.0


@dataclass(frozen=True)
class UavSpec:
    """One UAV: where it starts and what it can do. ``flavour`` (``"ardupilot"`` or ``"px4"``) is the
    autopilot it flies as on the mock; None leaves it to the command line."""

    start_cell: tuple[int, int, int]
    speed_m_s: float = 8.0
    sensor_radius_m: float = 30.0
    sensor_noise_sigma_m: float = 0.0
    p_detect: float = 1.0
    capture_radius_m: float = 3.0
    safety_margin_m: float = 1.0
    takeoff_alt_m: float = 10.0
    flavour: str | None = None


@dataclass(frozen=True)
class FleetSpec:
    """Several vehicles. ``uavs`` empty: the scenario's one ``uav``. ``layout`` says how the file gave
    them (``"uav"``: one table, ``"uav_list"``: ``[[uav]]``, ``"start_area"``: ``[fleet] count``), so
    that an error names the field the user wrote."""

    uavs: tuple[UavSpec, ...] = ()
    min_separation_m: float = DEFAULT_MIN_SEPARATION_M
    layout: str = "uav"
    start_area_cells: tuple[tuple[int, int, int], tuple[int, int, int]] | None = None

    def start_field(self, i: int) -> str:
        """The field an error about vehicle ``i``'s start names."""
        if self.layout == "uav_list":
            return f"uav[{i}].start_cell"
        if self.layout == "start_area":
            return "fleet.start_area_cells"
        return "uav.start_cell"


def _cell(v: tuple) -> tuple[int, int, int]:
    return (int(v[0]), int(v[1]), int(v[2]))


def parse_uav(u: _Table, *, start: bool = True) -> UavSpec:
    """One ``[uav]`` table (or ``[[uav]]`` entry); ``start=False``: the start cell is not given here (it
    comes from ``[fleet] start_area_cells``)."""
    cell = _cell(u.vector("start_cell", 3, integer=True)) if start else (0, 0, 0)
    spec = UavSpec(
        start_cell=cell,
        speed_m_s=float(u.number("speed_m_s", 8.0)),
        sensor_radius_m=float(u.number("sensor_radius_m", 30.0)),
        sensor_noise_sigma_m=float(u.number("sensor_noise_sigma_m", 0.0)),
        p_detect=float(u.number("p_detect", 1.0)),
        capture_radius_m=float(u.number("capture_radius_m", 3.0)),
        safety_margin_m=float(u.number("safety_margin_m", 1.0)),
        takeoff_alt_m=float(u.number("takeoff_alt_m", 10.0)),
        flavour=u.string("flavour", None, choices=FLAVOURS),
    )
    u.done()
    return spec


def parse_vehicles(top: _Table, grid: GridSpec, fio: np.ndarray) -> tuple[UavSpec, FleetSpec]:
    """``uav`` (a table or an array of tables) and ``fleet`` of a scenario -> (the first UAV, the fleet).
    ``fio``: the fixed obstacles' occupancy (a start area's vehicles are placed on free cells)."""
    raw: Any = top.raw("uav", expected="a [uav] table or [[uav]] tables")
    fl = top.table("fleet")
    min_sep = DEFAULT_MIN_SEPARATION_M if fl is None else float(fl.number("min_separation_m",
                                                                          DEFAULT_MIN_SEPARATION_M))
    count = None if fl is None or not fl.has("count") else int(fl.number("count", integer=True))
    if isinstance(raw, list):
        entries = top.tables("uav")
        if not entries:
            raise top.error("uav", "is an empty array", "at least one [[uav]] table")
        if count is not None and count != len(entries):
            assert fl is not None
            raise fl.error(fl.f("count"), f"is {count} with {len(entries)} [[uav]] tables",
                           "the number of [[uav]] tables, or no count")
        if fl is not None and fl.has("start_area_cells"):
            raise fl.error(fl.f("start_area_cells"), "is given with [[uav]] tables (each has its start)",
                           "a start area only with a single [uav] table and fleet.count")
        uavs = tuple(parse_uav(e) for e in entries)
        if fl is not None:
            fl.used.add("count")
            fl.done()
        return uavs[0], FleetSpec(uavs, min_sep, "uav_list")
    u = top.table("uav", required=True)
    assert u is not None
    if count is None:
        if fl is not None and fl.has("start_area_cells"):
            raise fl.error(fl.f("count"), "missing", "how many vehicles to place in fleet.start_area_cells")
        uav = parse_uav(u)
        if fl is not None:
            fl.done()
        # no list of its own: Scenario.uavs is then (Scenario.uav,), whatever replaces uav later
        return uav, FleetSpec((), min_sep, "uav")
    assert fl is not None
    if u.has("start_cell"):
        raise u.error(u.f("start_cell"), "is given with fleet.count", "no start cell: the vehicles are "
                      "placed in fleet.start_area_cells")
    area = fl.raw("start_area_cells", expected="[[x, y, z], [x, y, z]]: two corner cells")
    if not isinstance(area, list) or len(area) != 2:
        raise fl.error(fl.f("start_area_cells"), f"is {area!r}", "[[x, y, z], [x, y, z]]: two corner cells")
    lo, hi = (_cell(_vector(area[i], 3, f"{fl.f('start_area_cells')}[{i}]", "an array of 3 integers",
                            fl, True)) for i in (0, 1))
    fl.done()
    if any(a > b for a, b in zip(lo, hi, strict=True)):
        raise fl.error(fl.f("start_area_cells"), f"is {[list(lo), list(hi)]}",
                       "[lowest corner, highest corner] with lowest <= highest on every axis")
    template = parse_uav(u, start=False)
    starts = place_in_area(grid, fio, lo, hi, count, min_sep)
    if len(starts) < count:
        raise fl.error(fl.f("start_area_cells"), f"holds only {len(starts)} free cells {min_sep} m apart "
                       f"for fleet.count = {count}", "a larger area or a smaller fleet.min_separation_m")
    uavs = tuple(replace(template, start_cell=c) for c in starts)
    return uavs[0], FleetSpec(uavs, min_sep, "start_area", (lo, hi))


def place_in_area(grid: GridSpec, fio: np.ndarray, lo: tuple[int, int, int], hi: tuple[int, int, int],
                  count: int, min_separation_m: float) -> list[tuple[int, int, int]]:
    """Up to ``count`` free in-grid cells of the box lo..hi (inclusive), each at least
    ``min_separation_m`` from the ones before, taken lowest layer first, then north, then east."""
    size = np.array(grid.size_cells)
    lo_c = np.clip(lo, 0, size - 1)
    hi_c = np.clip(hi, 0, size - 1)
    picked: list[np.ndarray] = []
    for z, y, x in itertools.product(*(range(int(lo_c[k]), int(hi_c[k]) + 1) for k in (2, 1, 0))):
        if len(picked) == count:
            break
        c = np.array([x, y, z])
        if fio[x, y, z]:
            continue
        p = grid.cell_to_enu(c)
        if all(np.linalg.norm(p - grid.cell_to_enu(q)) >= min_separation_m - 1e-9 for q in picked):
            picked.append(c)
    return [_cell(c) for c in picked]


def check_fleet(fleet: FleetSpec, grid: GridSpec, err: Any) -> None:
    """Starts at least ``min_separation_m`` apart (``err(field, message, expected)`` makes the error)."""
    pts = [grid.cell_to_enu(np.array(u.start_cell)) for u in fleet.uavs]
    for i, j in itertools.combinations(range(len(pts)), 2):
        d = float(np.linalg.norm(pts[i] - pts[j]))
        if d < fleet.min_separation_m - 1e-9:
            raise err(fleet.start_field(j), f"{list(fleet.uavs[j].start_cell)} is {d:.3g} m from vehicle "
                      f"{i}'s start {list(fleet.uavs[i].start_cell)}",
                      f"starts at least fleet.min_separation_m = {fleet.min_separation_m} m apart")
