"""The mutable simulation state: ground-truth occupancy now, obstacles, targets, time.

``World.occupancy`` is the truth at ``time_s``: FIO + density fill + the FRO cubes that have appeared +
the cells the dynamic obstacles are in. It is the level 0 of ``World.pyramid`` (the same array), and
:meth:`World.step` keeps every level current by updating only the cells that changed.
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np
from scipy import ndimage

from uavnav.errors import ConfigError, WorldError
from uavnav.geo import GeoOrigin
from uavnav.world.grid import GridSpec
from uavnav.world.obstacles import (
    CuboidSpec,
    DynamicObstacle,
    FroCube,
    fill_density,
    generate_fro,
    make_dynamic_obstacles,
    rasterize,
)
from uavnav.world.pyramid import IncrementalPyramid
from uavnav.world.targets import Target, make_target

if TYPE_CHECKING:
    from uavnav.world.scenario import Scenario

KEEP_OUT_CELLS = 2          # generated obstacles stay this many cells (Chebyshev) away from the take-off
                            # column and the targets
_BUILD_ATTEMPTS = 12        # re-draws when a random map cuts the start off from a target


@dataclass(frozen=True)
class TargetState:
    """The truth about one target at one time (for the evaluator and the picture, not the tracker)."""

    id: str
    kind: str
    pos_enu_m: np.ndarray
    present: bool


@dataclass(frozen=True)
class WorldChange:
    """What one :meth:`World.step` changed: the FRO cubes that appeared, every cell that may have flipped."""

    time_s: float
    appeared: tuple[FroCube, ...]
    changed_cells: np.ndarray      # (N, 3) int


def keep_out_mask(scenario: Scenario, radius_cells: int = KEEP_OUT_CELLS) -> np.ndarray:
    """Cells generated obstacles must not cover: around the UAV's take-off column (from the ground under
    the start cell up to the start cell and the take-off altitude: the vehicle climbs straight up there
    before the runner can steer, so an obstacle beside it is flown past at take-off whatever the
    planner does), every target place and track."""
    grid = scenario.grid
    mask = grid.empty()
    sx, sy, sz = scenario.uav.start_cell
    top = max(int(sz), int(np.floor(scenario.uav.takeoff_alt_m / grid.cell_size_m + 0.5)))
    pts = [np.array([sx, sy, z]) for z in range(0, top + 1)]
    for t in scenario.targets:
        places = t.places_cells()
        pts.extend(places)
        if t.motion == "waypoints":
            track = np.vstack([places[:1], np.array(t.waypoints_cells)])
            if t.loop:
                track = np.vstack([track, track[:1]])
            for a, b in itertools.pairwise(track):
                n = int(np.abs(b - a).max() * 2) + 2
                pts.extend(np.rint(a + np.linspace(0, 1, n)[:, None] * (b - a)).astype(np.intp))
    cells = np.array(pts, dtype=np.intp).reshape(-1, 3)
    cells = cells[grid.in_bounds(cells)]
    mask[cells[:, 0], cells[:, 1], cells[:, 2]] = True
    return ndimage.binary_dilation(mask, structure=np.ones((3, 3, 3), bool), iterations=radius_cells)


def _connected(free: np.ndarray, start: tuple[int, int, int], cells: np.ndarray) -> bool:
    labels, _ = ndimage.label(free)          # 6-connectivity: conservative (no corner squeezing)
    s = labels[start]
    return bool(s != 0 and np.all(labels[cells[:, 0], cells[:, 1], cells[:, 2]] == s))


class World:
    """Ground truth of one run. Build it with :meth:`Scenario.build_world` (or :meth:`World.build`)."""

    def __init__(self, scenario: Scenario, seed: int, static_base: np.ndarray, fill_blocks: list[CuboidSpec],
                 fro: list[FroCube], dynamic: list[DynamicObstacle], targets: list[Target]) -> None:
        self.scenario = scenario
        self.seed = seed
        self.grid: GridSpec = scenario.grid
        self.time_s = 0.0
        self.fio: tuple[CuboidSpec, ...] = scenario.obstacles.fio
        self.fio_occupancy = rasterize(self.grid, self.fio)          # known a priori (see KnownMap)
        self.fill_blocks = tuple(fill_blocks)
        self.fro: tuple[FroCube, ...] = tuple(fro)
        self.dynamic: list[DynamicObstacle] = dynamic
        self.targets: list[Target] = targets
        # Everything static that will ever exist (moving things are routed around it).
        self.static_all = static_base.copy()
        for c in self.fro:
            self.static_all[c.cube.slices()] = True
        self.static_all.setflags(write=False)
        self._fro_pending = [c for c in self.fro if c.appear_s > 0.0]
        fro_spec = scenario.obstacles.fro
        self._fro_min_uav_m = fro_spec.min_uav_distance_m if fro_spec is not None else 0.0
        self.fro_appeared: list[FroCube] = [c for c in self.fro if c.appear_s <= 0.0]
        self.static_occupancy = static_base.copy()                  # static truth now
        for c in self.fro_appeared:
            self.static_occupancy[c.cube.slices()] = True
        self._dyn_cells = self._dynamic_cells(0.0)
        occ = self.static_occupancy.copy()
        occ[self._dyn_cells[:, 0], self._dyn_cells[:, 1], self._dyn_cells[:, 2]] = True
        self.pyramid = IncrementalPyramid(occ)

    # ------------------------------------------------------------------ construction
    @classmethod
    def build(cls, scenario: Scenario, seed: int) -> World:
        if isinstance(seed, bool) or not isinstance(seed, int | np.integer) or seed < 0:
            raise ConfigError(f"{seed!r}", source=scenario.source, field="seed", expected="an integer >= 0")
        seed = int(seed)
        try:
            return cls._build(scenario, seed)
        except WorldError as exc:
            if str(exc).startswith(scenario.source):
                raise
            raise WorldError(f"{scenario.source}: {exc}") from None

    @classmethod
    def _build(cls, scenario: Scenario, seed: int) -> World:
        grid = scenario.grid
        obs = scenario.obstacles
        fio = rasterize(grid, obs.fio)
        keep_out = keep_out_mask(scenario)
        need = np.vstack([t.places_cells() for t in scenario.targets]) if scenario.targets else \
            np.zeros((0, 3), np.intp)
        for attempt in range(_BUILD_ATTEMPTS):
            rng = np.random.default_rng([seed, attempt])
            # FRO first, then the fill counts them: the density is FIO + FRO (all) + fill.
            fro = generate_fro(grid, fio, obs.fro, keep_out, rng) if obs.fro is not None else []
            fro_all = grid.empty()
            for c in fro:
                fro_all[c.cube.slices()] = True
            base, blocks = fio, []
            if obs.density is not None:
                filled, blocks = fill_density(grid, fio | fro_all, obs.density, keep_out, rng)
                base = filled & ~fro_all
            static_all = base | fro_all
            if _connected(~static_all, scenario.uav.start_cell, need):
                break
        else:
            raise WorldError(f"{scenario.source}: no map from seed {seed} connects uav.start_cell to every "
                             f"target in {_BUILD_ATTEMPTS} draws (obstacles too dense or fixed obstacles "
                             "wall a target off)")
        static_all.setflags(write=False)
        targets = [make_target(t, grid, static_all, rng) for t in scenario.targets]
        dynamic = []
        if obs.dynamic is not None and obs.dynamic.count:
            dynamic = make_dynamic_obstacles(grid, static_all, obs.dynamic, keep_out,
                                             scenario.uav.speed_m_s, rng)
        return cls(scenario, seed, base, blocks, fro, dynamic, targets)

    # ------------------------------------------------------------------ state
    @property
    def occupancy(self) -> np.ndarray:
        """(X, Y, Z) bool, True = occupied, the truth now: a read-only view of the pyramid's level 0
        (copy it to modify)."""
        view = self.pyramid.fine.view()
        view.flags.writeable = False
        return view

    @property
    def cell_size_m(self) -> float:
        return self.grid.cell_size_m

    @property
    def origin(self) -> GeoOrigin:
        return self.grid.origin

    @property
    def shape(self) -> tuple[int, int, int]:
        return self.grid.size_cells

    def _dynamic_cells(self, t_s: float) -> np.ndarray:
        if not self.dynamic:
            return np.zeros((0, 3), np.intp)
        pos = np.array([d.position_enu_m(t_s) for d in self.dynamic])
        cells = self.grid.enu_to_cell(pos)
        return np.clip(cells, 0, np.array(self.grid.size_cells) - 1)

    def dynamic_positions_enu_m(self, t_s: float | None = None) -> np.ndarray:
        """(N, 3) positions of the dynamic obstacles at ``t_s`` (default: now)."""
        t = self.time_s if t_s is None else t_s
        return np.array([d.position_enu_m(t) for d in self.dynamic]).reshape(-1, 3)

    def target_states(self, t_s: float | None = None) -> list[TargetState]:
        """Truth about every target at ``t_s`` (default: now)."""
        t = self.time_s if t_s is None else t_s
        return [TargetState(g.id, g.kind, g.position_enu_m(t), g.present(t)) for g in self.targets]

    def target(self, target_id: str) -> Target:
        for g in self.targets:
            if g.id == target_id:
                return g
        raise KeyError(target_id)

    def step(self, dt_s: float, uav_pos_enu_m: np.ndarray | None = None) -> WorldChange:
        """Advance time by ``dt_s``: move the dynamic obstacles, let due FRO cubes appear.

        A due FRO cube that would cover (or touch) the UAV's cell waits until the UAV has left it, so the
        world never drops an obstacle onto the vehicle; with ``obstacles.fro.min_uav_distance_m`` it
        waits while the UAV is nearer than that to it (run-time obstacles stand for ones found during
        the flight, which a sensor finds at range, not inside the vehicle's stopping distance).
        """
        if not dt_s >= 0:
            raise WorldError(f"World.step: dt_s must be >= 0, got {dt_s!r}")
        self.time_s += float(dt_s)
        t = self.time_s
        appeared: list[FroCube] = []
        changed: list[np.ndarray] = []
        uav_cell = None if uav_pos_enu_m is None else self.grid.enu_to_cell(uav_pos_enu_m)
        still: list[FroCube] = []
        for c in self._fro_pending:
            if c.appear_s > t:
                still.append(c)
                continue
            if uav_cell is not None:
                lo = np.array(c.cube.min_cell) - 1
                hi = np.array(c.cube.max_cell) + 1
                if (np.all(uav_cell >= lo) and np.all(uav_cell < hi)) or \
                        self._box_distance_m(c, uav_pos_enu_m) < self._fro_min_uav_m:
                    still.append(c)
                    continue
            appeared.append(c)
            self.static_occupancy[c.cube.slices()] = True
            lo = np.array(c.cube.min_cell)
            changed.append(np.argwhere(np.ones(c.cube.size_cells, bool)) + lo)
        self._fro_pending = still
        self.fro_appeared.extend(appeared)
        new_dyn = self._dynamic_cells(t)
        occ = self.pyramid.fine
        old = self._dyn_cells
        # Clear cells the obstacles left (back to the static truth), then mark the new ones.
        occ[old[:, 0], old[:, 1], old[:, 2]] = self.static_occupancy[old[:, 0], old[:, 1], old[:, 2]]
        for c in appeared:
            occ[c.cube.slices()] = True
        occ[new_dyn[:, 0], new_dyn[:, 1], new_dyn[:, 2]] = True
        self._dyn_cells = new_dyn
        changed.extend([old, new_dyn])
        cells = np.unique(np.vstack(changed), axis=0) if changed else np.zeros((0, 3), np.intp)
        self.pyramid.update(cells)
        return WorldChange(t, tuple(appeared), cells)

    def _box_distance_m(self, c: FroCube, p_enu_m: np.ndarray) -> float:
        """Distance from a point to a cube's box (0 inside)."""
        cs = self.grid.cell_size_m
        lo = np.array(c.cube.min_cell) * cs - cs / 2
        hi = np.array(c.cube.max_cell) * cs - cs / 2
        p = np.asarray(p_enu_m, dtype=float)
        return float(np.linalg.norm(np.maximum(np.maximum(lo - p, p - hi), 0.0)))

    # ------------------------------------------------------------------ coordinates
    def cell_to_enu(self, cells: np.ndarray) -> np.ndarray:
        return self.grid.cell_to_enu(cells)

    def enu_to_cell(self, enu_m: np.ndarray) -> np.ndarray:
        return self.grid.enu_to_cell(enu_m)

    def enu_to_lla(self, enu_m: np.ndarray) -> np.ndarray:
        return self.grid.enu_to_lla(enu_m)

    def lla_to_enu(self, lla: np.ndarray) -> np.ndarray:
        return self.grid.lla_to_enu(lla)

    def in_bounds(self, cells: np.ndarray) -> np.ndarray:
        return self.grid.in_bounds(cells)

    def is_free_enu(self, pos_enu_m: np.ndarray) -> bool:
        """The point is inside the grid and its cell is free now."""
        c = self.grid.enu_to_cell(pos_enu_m)
        return bool(self.grid.in_bounds(c) and not self.occupancy[tuple(c)])

    @property
    def start_enu_m(self) -> np.ndarray:
        return self.grid.cell_to_enu(self.scenario.uav.start_cell)

    def fro_fraction(self) -> float:
        """Share of the nodes covered by all FRO cubes (present and future)."""
        occ = self.grid.empty()
        for c in self.fro:
            occ[c.cube.slices()] = True
        return float(occ.sum() / self.grid.n_cells)
