"""Obstacles of the paper's environments.

- FIO (fixed individual obstacles): cuboids given by their lowest cell and size, known in advance.
- Density fill: random cuboids added until the static occupied fraction reaches a requested value
  (the paper's Experiment 2 at 20 / 25 / 30 %).
- FRO (fixed random obstacles): small cubes generated from the seed, covering at most ``FRO_CAP`` of the
  nodes (paper, Table 1: 8 %); a share is present from the start, the rest appears during the run.
- Dynamic obstacles: point objects moving randomly, each strictly slower than the UAV, occupying the
  cell they are in.

Generation never covers the *keep-out* mask (around the UAV start and the targets' places and tracks),
so the start and the targets stay free.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from uavnav.errors import WorldError
from uavnav.world.grid import GridSpec
from uavnav.world.motion import ReflectingMotion

FRO_CAP = 0.08          # paper, Table 1: "Max percent of static obstacles: 8 percent" (of the nodes)
MAX_DENSITY = 0.6       # above this a random-block map has no free corridor left worth the name


@dataclass(frozen=True)
class CuboidSpec:
    """An axis-aligned block of cells: ``min_cell`` its lowest corner, ``size_cells`` its extent."""

    min_cell: tuple[int, int, int]
    size_cells: tuple[int, int, int]

    @property
    def max_cell(self) -> tuple[int, int, int]:
        """Exclusive upper corner."""
        return tuple(m + s for m, s in zip(self.min_cell, self.size_cells, strict=True))  # type: ignore[return-value]

    def slices(self) -> tuple[slice, slice, slice]:
        return tuple(slice(max(m, 0), m + s) for m, s in zip(self.min_cell, self.size_cells, strict=True))  # type: ignore[return-value]

    def contains(self, cell: np.ndarray) -> bool:
        c = np.asarray(cell)
        return bool(np.all(c >= np.array(self.min_cell)) and np.all(c < np.array(self.max_cell)))


@dataclass(frozen=True)
class FroSpec:
    """Fixed random obstacles: ``fraction`` of the nodes (≤ FRO_CAP) in cubes of side ``size_cells``."""

    fraction: float = 0.04
    initial_share: float = 0.5                  # share of the FRO cubes present at t = 0
    appear_window_s: tuple[float, float] = (10.0, 120.0)
    size_cells: tuple[int, int] = (1, 3)        # min, max cube side
    min_uav_distance_m: float = 0.0             # a due cube waits while the UAV is nearer than this


@dataclass(frozen=True)
class DynamicSpec:
    """``count`` point obstacles, speeds drawn in [0.5, 1] × ``speed_m_s`` (must be < the UAV's)."""

    count: int = 6
    speed_m_s: float = 2.0
    turn_sigma_rad_s: float = 0.6


@dataclass(frozen=True)
class DensitySpec:
    """Random blocks until the static occupied fraction (FIO + all FRO + fill) is ``occupied_fraction``."""

    occupied_fraction: float = 0.2
    block_size_cells: tuple[int, int] = (2, 8)  # min, max block side


@dataclass(frozen=True)
class ObstacleSpec:
    fio: tuple[CuboidSpec, ...] = ()
    density: DensitySpec | None = None
    fro: FroSpec | None = None
    dynamic: DynamicSpec | None = None


@dataclass(frozen=True)
class FroCube:
    """One generated FRO cube and the time it appears (0 = present from the start)."""

    cube: CuboidSpec
    appear_s: float


def rasterize(grid: GridSpec, cuboids: tuple[CuboidSpec, ...] | list[CuboidSpec]) -> np.ndarray:
    occ = grid.empty()
    for c in cuboids:
        occ[c.slices()] = True
    return occ


def _random_blocks(grid: GridSpec, rng: np.random.Generator, n: int, side: tuple[int, int]) -> np.ndarray:
    """(n, 2, 3) int: lowest corner and size of ``n`` random cubes-ish blocks inside the grid."""
    shape = np.array(grid.size_cells)
    sizes = rng.integers(side[0], side[1] + 1, size=(n, 3))
    sizes = np.minimum(sizes, shape)
    lows = (rng.random((n, 3)) * (shape - sizes + 1)).astype(np.intp)
    return np.stack([lows, sizes], axis=1)


def _block_ok(keep_out_cum: np.ndarray, low: np.ndarray, size: np.ndarray) -> bool:
    """True when the block does not touch the keep-out mask (3D summed-area table lookup)."""
    x0, y0, z0 = low
    x1, y1, z1 = low + size
    s = keep_out_cum
    total = (s[x1, y1, z1] - s[x0, y1, z1] - s[x1, y0, z1] - s[x1, y1, z0]
             + s[x0, y0, z1] + s[x0, y1, z0] + s[x1, y0, z0] - s[x0, y0, z0])
    return total == 0


def _summed_area(mask: np.ndarray) -> np.ndarray:
    s = np.zeros(tuple(n + 1 for n in mask.shape), dtype=np.int64)
    s[1:, 1:, 1:] = mask.astype(np.int64).cumsum(0).cumsum(1).cumsum(2)
    return s


def _new_cells(occ: np.ndarray, low: np.ndarray, size: np.ndarray) -> int:
    region = occ[tuple(slice(int(lo), int(lo + sz)) for lo, sz in zip(low, size, strict=True))]
    return int(region.size - region.sum())


def fill_density(grid: GridSpec, base: np.ndarray, spec: DensitySpec, keep_out: np.ndarray,
                 rng: np.random.Generator, field: str = "obstacles.density",
                 ) -> tuple[np.ndarray, list[CuboidSpec]]:
    """Add random blocks to ``base`` until its occupied fraction reaches ``spec.occupied_fraction``.

    Returns the filled occupancy and the blocks added. Raises WorldError naming ``field`` when the
    fraction cannot be reached (already exceeded by FIO and FRO, or the keep-out leaves too few
    cells) — a density no map can have.
    """
    target = spec.occupied_fraction
    n = grid.n_cells
    have = int(base.sum())
    if have > target * n + 0.5:
        raise WorldError(f"{field}.occupied_fraction: the FIO and FRO alone cover {have / n:.3f} of the "
                         f"grid, more than the requested {target:.3f}")
    available = n - int((keep_out & ~base).sum())
    if target * n > available:
        raise WorldError(f"{field}.occupied_fraction: {target:.3f} is impossible: at most "
                         f"{available / n:.3f} of the grid can be occupied with the start and targets free")
    occ = base.copy()
    cum = _summed_area(keep_out)
    blocks: list[CuboidSpec] = []
    want = round(target * n)
    tol = max(1, int(0.001 * n))
    tries = 0
    while have < want:
        batch = _random_blocks(grid, rng, 256, spec.block_size_cells)
        for low, size in batch:
            tries += 1
            if not _block_ok(cum, low, size):
                continue
            size = size.copy()
            new = _new_cells(occ, low, size)
            # Never overshoot by more than ``tol``: shrink the block's height until it fits.
            while new > 0 and have + new > want + tol and size[2] > 1:
                size[2] -= 1
                new = _new_cells(occ, low, size)
            if new == 0 or have + new > want + tol:
                continue
            occ[tuple(slice(int(lo), int(lo + sz)) for lo, sz in zip(low, size, strict=True))] = True
            have += new
            blocks.append(CuboidSpec(tuple(int(v) for v in low), tuple(int(v) for v in size)))
            if have >= want:
                break
        if tries > 200_000:
            raise WorldError(f"{field}.occupied_fraction: could not reach {target:.3f} "
                             f"(got {have / n:.3f}) with blocks of {spec.block_size_cells} cells")
    return occ, blocks


def generate_fro(grid: GridSpec, base: np.ndarray, spec: FroSpec, keep_out: np.ndarray,
                 rng: np.random.Generator) -> list[FroCube]:
    """Random FRO cubes covering ``spec.fraction`` of the nodes (never more than FRO_CAP), not on ``base``.

    The FRO cells are counted as cells they newly occupy (not already in ``base``). A share
    ``initial_share`` appears at t = 0, the rest at uniform times in ``appear_window_s``.
    """
    n = grid.n_cells
    cap = int(np.floor(min(spec.fraction, FRO_CAP) * n))
    occ = base.copy()
    fro_occ = grid.empty()
    cum = _summed_area(keep_out)
    cubes: list[CuboidSpec] = []
    count = 0
    tries = 0
    while count < cap and tries < 100_000:
        side = rng.integers(spec.size_cells[0], spec.size_cells[1] + 1, size=256)
        shape = np.array(grid.size_cells)
        for s in side:
            tries += 1
            size = np.minimum(np.array([s, s, s]), shape)
            low = (rng.random(3) * (shape - size + 1)).astype(np.intp)
            if not _block_ok(cum, low, size):
                continue
            sl = tuple(slice(int(lo), int(lo + sz)) for lo, sz in zip(low, size, strict=True))
            region = occ[sl]
            if region.any():        # FRO are separate small cubes: not on FIO, fill or other FRO
                continue
            new = int(region.size)
            if count + new > cap:
                continue
            occ[sl] = True
            fro_occ[sl] = True
            count += new
            cubes.append(CuboidSpec(tuple(int(v) for v in low), tuple(int(v) for v in size)))
            if count >= cap:
                break
    n_initial = round(spec.initial_share * len(cubes))
    t0, t1 = spec.appear_window_s
    times = np.sort(rng.uniform(t0, t1, size=len(cubes) - n_initial))
    return ([FroCube(c, 0.0) for c in cubes[:n_initial]]
            + [FroCube(c, float(t)) for c, t in zip(cubes[n_initial:], times, strict=True)])


class DynamicObstacle:
    """A point obstacle moving randomly (bouncing off the grid edges and the static obstacles)."""

    kind = "dynamic"

    def __init__(self, id: str, motion: ReflectingMotion) -> None:
        self.id = id
        self.motion = motion

    @property
    def speed_m_s(self) -> float:
        return self.motion.speed_m_s

    def position_enu_m(self, t_s: float) -> np.ndarray:
        return self.motion.position_enu_m(t_s)


def make_dynamic_obstacles(grid: GridSpec, static_all: np.ndarray, spec: DynamicSpec, keep_out: np.ndarray,
                           uav_speed_m_s: float, rng: np.random.Generator) -> list[DynamicObstacle]:
    """``spec.count`` obstacles at random free cells (not in the keep-out), strictly slower than the UAV."""
    if spec.speed_m_s >= uav_speed_m_s:
        raise WorldError(f"obstacles.dynamic.speed_m_s: {spec.speed_m_s} must be below the UAV speed "
                         f"{uav_speed_m_s} (the paper's dynamic obstacles are always slower)")
    free = np.argwhere(~static_all & ~keep_out)
    if len(free) < spec.count:
        raise WorldError(f"obstacles.dynamic.count: only {len(free)} free cells for {spec.count} obstacles")
    picks = free[rng.choice(len(free), size=spec.count, replace=False)]
    out = []
    for i, cell in enumerate(picks):
        speed = spec.speed_m_s * rng.uniform(0.5, 1.0)
        h = rng.normal(size=3)
        h[2] *= 0.3
        h /= np.linalg.norm(h) or 1.0
        motion = ReflectingMotion(grid, static_all, grid.cell_to_enu(cell), h * speed,
                                  turn_sigma_rad_s=spec.turn_sigma_rad_s,
                                  rng=np.random.default_rng(rng.integers(2**63)))
        out.append(DynamicObstacle(f"D{i + 1}", motion))
    return out
