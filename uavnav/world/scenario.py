"""Scenario files (``missions/*.toml``, documented field by field in ``missions/README.md``).

:func:`load_scenario` reads a file with :mod:`tomllib` and checks every field: an unknown key, a wrong
type, NaN/inf, a value out of range, a start or target outside the grid or inside a fixed obstacle
raises :class:`~uavnav.errors.ConfigError` naming the file, the field and what was expected. A
:class:`Scenario` can also be built in code (the benchmark varies density and seed with
:meth:`Scenario.with_changes`); :meth:`Scenario.build_world` makes the mutable :class:`World`.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from uavnav.errors import ConfigError
from uavnav.geo import GeoOrigin
from uavnav.planner_limits import check_planner_params
from uavnav.safe_parse import load_toml, read_bounded
from uavnav.world.grid import GridSpec
from uavnav.world.obstacles import (
    FRO_CAP,
    MAX_DENSITY,
    CuboidSpec,
    DensitySpec,
    DynamicSpec,
    FroSpec,
    ObstacleSpec,
)
from uavnav.world.scenario_fields import (  # noqa: F401  (the ranges are documented as this module's)
    _CELL,
    MAX_LIST,
    MAX_TARGETS,
    MAX_TIME_BUDGET_S,
    MAX_VEHICLES,
    SCENARIO_LIST_LIMITS,
    SCENARIO_RANGES,
    _Table,
    _vector,
    check_length,
)
from uavnav.world.targets import MOTIONS, TARGET_KINDS, JumpSpec, TargetSpec
from uavnav.world.vehicles import FLAVOURS, FleetSpec, UavSpec, check_fleet, parse_vehicles  # noqa: F401

if TYPE_CHECKING:
    from uavnav.world.state import World


@dataclass(frozen=True)
class PlannerSpec:
    """Which planner, its parameters (free-form, checked by the planner) and the cost constants.

    Cost (paper): C = k1 * C_length + k2 * C_turns + k3 * C_left.
    """

    algorithm: str = "hgso"
    params: dict[str, Any] = field(default_factory=dict, hash=False, compare=True)
    k1: float = 1.0
    k2: float = 1.0
    k3: float = 100.0


@dataclass(frozen=True)
class Scenario:
    """A whole scenario, immutable. ``source`` is the file it came from (or ``"<scenario>"``)."""

    name: str
    grid: GridSpec
    uav: UavSpec
    obstacles: ObstacleSpec = field(default_factory=ObstacleSpec)
    targets: tuple[TargetSpec, ...] = ()
    planner: PlannerSpec = field(default_factory=PlannerSpec)
    seed: int = 0
    time_budget_s: float = 600.0
    description: str = ""
    source: str = "<scenario>"
    fleet: FleetSpec = field(default_factory=FleetSpec)

    @property
    def uavs(self) -> tuple[UavSpec, ...]:
        """Every vehicle, the first being ``uav`` (a one-UAV scenario: just ``uav``)."""
        return self.fleet.uavs or (self.uav,)

    # Convenience views of the grid.
    @property
    def size_cells(self) -> tuple[int, int, int]:
        return self.grid.size_cells

    @property
    def cell_size_m(self) -> float:
        return self.grid.cell_size_m

    @property
    def origin(self) -> GeoOrigin:
        return self.grid.origin

    @property
    def goal_cell(self) -> tuple[int, int, int]:
        """The planning goal of the paper's map experiments: the first static target (else the first)."""
        for t in self.targets:
            if t.kind == "static":
                return t.cell
        if not self.targets:
            raise ConfigError("the scenario has no target to plan to", source=self.source, field="targets",
                              expected="at least one [[targets]] entry")
        return self.targets[0].cell

    def with_changes(self, *, density: float | None = None, seed: int | None = None,
                     **fields: Any) -> Scenario:
        """A copy with other fields; ``density`` sets (or with 0, removes) the density fill."""
        s = dataclasses.replace(self, **fields)
        if seed is not None:
            s = dataclasses.replace(s, seed=int(seed))
        if density is not None:
            fill = None if density == 0 else dataclasses.replace(s.obstacles.density or DensitySpec(),
                                                                 occupied_fraction=float(density))
            s = dataclasses.replace(s, obstacles=dataclasses.replace(s.obstacles, density=fill))
        validate(s)
        return s

    def build_world(self, seed: int | None = None) -> World:
        """Generate the run-time world (FRO, fill, dynamic obstacles, target tracks) from ``seed``
        (default: the scenario's). Raises WorldError/ConfigError if it cannot be built."""
        from uavnav.world.state import World

        validate(self)          # scenarios built in code get the same checks as files
        return World.build(self, self.seed if seed is None else seed)




MAX_REACH_CELLS = 256    # a sensor radius or a margin at most this many cells (the work of a sensing step)
MAX_CELLS = 256**3       # 16 M cells: a bool grid of 16 MB plus its pyramid and the known map
MAX_SCENARIO_BYTES = 1024 * 1024  # the shipped scenarios are < 10 kB; 1,000 targets fit in ~200 kB

def _missions_dir() -> Path:
    """Shipped scenarios: <repo>/missions/ in a checkout, else the installed package uavnav.missions."""
    package = Path(__file__).resolve().parents[1]
    checkout = package.parent / "missions"
    return checkout if checkout.is_dir() else package / "missions"


MISSIONS_DIR = _missions_dir()


def shipped_scenarios() -> list[Path]:
    """The scenario files shipped in ``missions/`` (empty if the package was installed without them)."""
    return sorted(MISSIONS_DIR.glob("*.toml"))


def resolve_scenario_path(name_or_path: str | Path) -> Path:
    """A path as given if it exists, else a shipped scenario by name (``map5``, ``map5.toml`` or, from any
    directory, ``missions/map5.toml``)."""
    p = Path(name_or_path)
    if p.exists():
        return p
    stem = p.name[:-5] if p.name.endswith(".toml") else p.name
    shipped = MISSIONS_DIR / f"{stem}.toml"
    if p.parent in (Path("."), Path("missions")) and shipped.exists():
        return shipped
    names = ", ".join(q.stem for q in shipped_scenarios()) or "none found"
    raise ConfigError("no such file", source=str(name_or_path), field="<file>",
                      expected=f"a scenario .toml file or a shipped name ({names})")


def load_scenario(path: str | Path) -> Scenario:
    """Read and check a scenario file, or a shipped one by name (``"map5"``; see resolve_scenario_path);
    ConfigError (naming file, field, expected) on any bad input."""
    p = Path(path) if Path(path).exists() else resolve_scenario_path(path)
    source = str(path)
    raw = read_bounded(p, MAX_SCENARIO_BYTES, what="scenario .toml file")
    try:
        text = raw.decode("utf-8")
    except UnicodeDecodeError:
        raise ConfigError("not UTF-8 text", source=source, field="<file>", expected="a TOML file") from None
    data = load_toml(text, source=source)  # size, nesting, dotted keys and integer length checked first
    scenario = parse_scenario(data, source=source, default_name=p.stem)
    return scenario


def parse_scenario(data: dict[str, Any], *, source: str = "<scenario>",
                   default_name: str = "scenario") -> Scenario:
    """Build and check a Scenario from an already-parsed TOML document."""
    top = _Table(data, source, "")
    name = top.string("name", default_name)
    description = top.string("description", "")
    seed = top.number("seed", 0, integer=True)
    budget = top.number("time_budget_s", 600.0)

    g = top.table("grid", required=True)
    assert g is not None
    size = g.vector("size_cells", 3, integer=True)
    cell = float(g.number("cell_size_m"))
    o = g.table("origin", required=True)
    assert o is not None
    origin = GeoOrigin(float(o.number("lat_deg")), float(o.number("lon_deg")),
                       float(o.number("alt_m", 0.0)))
    o.done()
    g.done()
    if size[0] * size[1] * size[2] > MAX_CELLS:
        raise g.error(g.f("size_cells"), f"{list(size)} is {size[0] * size[1] * size[2]} cells",
                      f"at most {MAX_CELLS} cells in all (e.g. 256 x 256 x 256)")
    grid = GridSpec(tuple(int(v) for v in size), cell, origin)  # type: ignore[arg-type]
    hi_cell = max(size) - 1

    ob = top.table("obstacles")
    obstacles = ObstacleSpec()
    if ob is not None:
        fio = []
        for t in ob.tables("fio"):
            fio.append(CuboidSpec(tuple(int(v) for v in t.vector("min_cell", 3, integer=True)),  # type: ignore[arg-type]
                                  tuple(int(v) for v in t.vector("size_cells", 3, integer=True))))  # type: ignore[arg-type]
            t.done()
        density = None
        if (d := ob.table("density")) is not None:
            lo_b, hi_b = d.vector("block_size_cells", 2, (2, 8), integer=True, lo=1, hi=hi_cell + 1)
            if lo_b > hi_b:
                raise d.error(d.f("block_size_cells"), f"[{lo_b}, {hi_b}]", "[min, max] with min <= max")
            density = DensitySpec(float(d.number("occupied_fraction")), (lo_b, hi_b))
            d.done()
        fro = None
        if (f := ob.table("fro")) is not None:
            lo_s, hi_s = f.vector("size_cells", 2, (1, 3), integer=True, lo=1, hi=hi_cell + 1)
            if lo_s > hi_s:
                raise f.error(f.f("size_cells"), f"[{lo_s}, {hi_s}]", "[min, max] with min <= max")
            w0, w1 = f.vector("appear_window_s", 2, (10.0, 120.0))
            if w0 > w1:
                raise f.error(f.f("appear_window_s"), f"[{w0}, {w1}]", "[start, end] with start <= end")
            fro = FroSpec(float(f.number("fraction", 0.04)),
                          float(f.number("initial_share", 0.5)),
                          (float(w0), float(w1)), (lo_s, hi_s),
                          float(f.number("min_uav_distance_m", 0.0)))
            f.done()
        dyn = None
        if (dy := ob.table("dynamic")) is not None:
            dyn = DynamicSpec(int(dy.number("count", 6, integer=True)),
                              float(dy.number("speed_m_s", 2.0)),
                              float(dy.number("turn_sigma_rad_s", 0.6)))
            dy.done()
        ob.done()
        obstacles = ObstacleSpec(tuple(fio), density, fro, dyn)
    from uavnav.world.obstacles import rasterize

    uav, fleet = parse_vehicles(top, grid, rasterize(grid, obstacles.fio))

    targets = []
    for t in top.tables("targets"):
        targets.append(_parse_target(t, hi_cell))
        t.done()

    pl = top.table("planner")
    planner = PlannerSpec()
    if pl is not None:
        params = pl.raw("params", {}, "a table")
        if not isinstance(params, dict):
            raise pl.error(pl.f("params"), f"is {params!r}", "a table of planner parameters")
        params = check_planner_params(params, source=source, prefix=pl.f("params"))
        planner = PlannerSpec(
            algorithm=pl.string("algorithm", "hgso", pattern=r"[a-z][a-z0-9_]*"),
            params=dict(params),
            k1=float(pl.number("k1", 1.0)),
            k2=float(pl.number("k2", 1.0)),
            k3=float(pl.number("k3", 100.0)),
        )
        pl.done()
    top.done()

    scenario = Scenario(name=name, grid=grid, uav=uav, obstacles=obstacles, targets=tuple(targets),
                        planner=planner, seed=int(seed), time_budget_s=float(budget),
                        description=description, source=source, fleet=fleet)
    validate(scenario)
    return scenario


def _parse_target(t: _Table, hi_cell: int) -> TargetSpec:
    tid = t.string("id", pattern=r"[A-Za-z0-9_.-]+")
    kind = t.string("kind", choices=TARGET_KINDS)
    cell = tuple(int(v) for v in t.vector("cell", 3, integer=True))
    kw: dict[str, Any] = {}
    if kind == "moving":
        motion = t.string("motion", choices=MOTIONS)
        kw["motion"] = motion
        if motion == "constant_velocity":
            kw["velocity_m_s"] = tuple(float(v) for v in t.vector("velocity_m_s", 3))
            if not any(kw["velocity_m_s"]):
                raise t.error(t.f("velocity_m_s"), "is zero", "a non-zero velocity (use kind = \"static\")")
        else:
            kw["speed_m_s"] = float(t.number("speed_m_s"))
        if motion == "random_walk":
            kw["turn_sigma_rad_s"] = float(t.number("turn_sigma_rad_s", 0.5))
        if motion in ("random_walk", "constant_velocity") and t.raw("altitude_band_cells", None) is not None:
            band = tuple(int(v) for v in t.vector("altitude_band_cells", 2, integer=True, lo=0, hi=hi_cell))
            if not band[0] <= cell[2] <= band[1]:
                raise t.error(t.f("altitude_band_cells"), f"is {list(band)} with the start cell at z = "
                              f"{cell[2]}", "[lowest, highest] z cells with lowest <= cell z <= highest")
            kw["altitude_band_cells"] = band
        if motion == "waypoints":
            wps = t.raw("waypoints_cells", expected="an array of [x, y, z] cells")
            if not isinstance(wps, list) or not wps:
                raise t.error(t.f("waypoints_cells"), f"is {wps!r}", "a non-empty array of [x, y, z] cells")
            check_length(wps, t.f("waypoints_cells"), t)
            kw["waypoints_cells"] = tuple(
                tuple(int(v) for v in _vector(w, 3, f"{t.f('waypoints_cells')}[{i}]",
                                              "an array of 3 integers", t, True))
                for i, w in enumerate(wps))
            kw["loop"] = t.boolean("loop", True)
    if kind == "time_varying":
        wins = t.raw("windows_s", [], "an array of [start_s, end_s] pairs")
        if not isinstance(wins, list):
            raise t.error(t.f("windows_s"), f"is {wins!r}", "an array of [start_s, end_s] pairs")
        check_length(wins, t.f("windows_s"), t)
        windows = []
        for i, w in enumerate(wins):
            fld = f"{t.f('windows_s')}[{i}]"
            a, b = _vector(w, 2, fld, "[start_s, end_s] with 0 <= start_s < end_s", t, False)
            if not a < b:
                raise t.error(fld, f"is {w!r}", "[start_s, end_s] with 0 <= start_s < end_s")
            windows.append((float(a), float(b)))
        kw["windows_s"] = tuple(windows)
        jumps = []
        for i, j in enumerate(t.tables("jumps")):
            jumps.append(JumpSpec(float(j.number("t_s")),
                                  tuple(int(v) for v in j.vector("cell", 3, integer=True))))  # type: ignore[arg-type]
            j.done()
            del i
        kw["jumps"] = tuple(jumps)
    return TargetSpec(id=tid, kind=kind, cell=cell, **kw)  # type: ignore[arg-type]


def validate(s: Scenario) -> None:
    """Checks across fields: cells inside the grid and not in a fixed obstacle, speeds below the UAV's,
    unique target ids. Raises ConfigError naming the field."""
    src = s.source
    grid = s.grid

    def err(fld: str, msg: str, expected: str) -> ConfigError:
        return ConfigError(msg, source=src, field=fld, expected=expected)

    inside = f"a cell inside the grid 0..{tuple(n - 1 for n in grid.size_cells)}"
    for i, c in enumerate(s.obstacles.fio):
        if not (grid.in_bounds(np.array(c.min_cell)) and np.all(np.array(c.max_cell) <= grid.size_cells)):
            raise err(f"obstacles.fio[{i}]", f"cuboid {c.min_cell}+{c.size_cells} leaves the grid",
                      f"min_cell + size_cells <= {grid.size_cells}")
    from uavnav.world.obstacles import rasterize

    fio = rasterize(grid, s.obstacles.fio)

    def check_cell(fld: str, cell: tuple[int, ...]) -> None:
        if not grid.in_bounds(np.array(cell)):
            raise err(fld, f"{list(cell)} is outside the grid", inside)
        if fio[cell]:
            k = next(k for k, c in enumerate(s.obstacles.fio) if c.contains(np.array(cell)))
            raise err(fld, f"{list(cell)} is inside obstacle obstacles.fio[{k}]", "a free cell")

    if s.fleet.uavs and s.fleet.uavs[0] != s.uav:
        raise err("uav", "differs from the fleet's first vehicle", "Scenario.uav == Scenario.fleet.uavs[0]")
    for i, u in enumerate(s.uavs):
        check_cell(s.fleet.start_field(i), u.start_cell)
        # the work a run does grows with these reaches in cells (the sensor's sphere is sensed cell by
        # cell, the margin is a dilation): bounded, so a tiny cell fails here, not as a MemoryError
        fld = s.fleet.start_field(i).rsplit(".", 1)[0]
        for name, reach_m, most in (("sensor_radius_m", u.sensor_radius_m, MAX_REACH_CELLS),
                                    ("safety_margin_m", u.safety_margin_m, MAX_REACH_CELLS)):
            if reach_m / grid.cell_size_m > most:
                raise err(f"{fld}.{name}", f"is {reach_m:g} m, {reach_m / grid.cell_size_m:.3g} cells of "
                          f"{grid.cell_size_m:g} m", f"at most {most} cells (a larger grid.cell_size_m)")
    check_fleet(s.fleet, grid, err)
    slowest = min(s.uavs, key=lambda u: u.speed_m_s)
    seen: set[str] = set()
    for i, t in enumerate(s.targets):
        base = f"targets[{i}]"
        if t.id in seen:
            raise err(f"{base}.id", f"{t.id!r} is used twice", "unique target ids")
        seen.add(t.id)
        check_cell(f"{base}.cell", t.cell)
        if t.altitude_band_cells is not None and t.altitude_band_cells[1] >= grid.size_cells[2]:
            raise err(f"{base}.altitude_band_cells", f"{list(t.altitude_band_cells)} leaves the grid",
                      f"z cells in 0..{grid.size_cells[2] - 1}")
        for k, w in enumerate(t.waypoints_cells):
            check_cell(f"{base}.waypoints_cells[{k}]", w)
        for k, j in enumerate(t.jumps):
            check_cell(f"{base}.jumps[{k}].cell", j.cell)
        if t.max_speed_m_s() >= slowest.speed_m_s:
            fld = f"{base}.velocity_m_s" if t.motion == "constant_velocity" else f"{base}.speed_m_s"
            raise err(fld, f"speed {t.max_speed_m_s():.3g} m/s is not below the UAV's "
                      f"{slowest.speed_m_s} m/s",
                      "a target slower than the UAV (paper's assumption)")
        if t.motion == "waypoints":
            pts = grid.cell_to_enu(np.array([t.cell, *t.waypoints_cells]))
            for k in range(len(pts) - 1):
                n = max(2, int(np.linalg.norm(pts[k + 1] - pts[k]) / (0.25 * grid.cell_size_m)) + 2)
                seg = grid.enu_to_cell(pts[k] + np.linspace(0, 1, n)[:, None] * (pts[k + 1] - pts[k]))
                if fio[seg[:, 0], seg[:, 1], seg[:, 2]].any():
                    raise err(f"{base}.waypoints_cells[{k}]",
                              "the track to this waypoint crosses a fixed obstacle",
                              "a track through free cells")
    dyn = s.obstacles.dynamic
    if dyn is not None and dyn.speed_m_s >= slowest.speed_m_s:
        raise err("obstacles.dynamic.speed_m_s",
                  f"{dyn.speed_m_s} m/s is not below the UAV's {slowest.speed_m_s} m/s",
                  "dynamic obstacles slower than the UAV (paper's assumption)")
    if s.obstacles.fro is not None and s.obstacles.fro.fraction > FRO_CAP:
        raise err("obstacles.fro.fraction", f"{s.obstacles.fro.fraction} exceeds the cap", f"<= {FRO_CAP}")
    if s.obstacles.density is not None:
        frac = s.obstacles.density.occupied_fraction
        if not 0 <= frac <= MAX_DENSITY:
            raise err("obstacles.density.occupied_fraction", f"{frac} is out of range",
                      f"in [0, {MAX_DENSITY}]")
        have = fio.sum() / grid.n_cells
        if have > frac + 1e-9:
            raise err("obstacles.density.occupied_fraction",
                      f"{frac} is impossible: the fixed obstacles alone cover {have:.3f}",
                      f"a fraction >= {have:.3f} (FIO) and <= {MAX_DENSITY}")
