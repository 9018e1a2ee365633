"""What the UAV can know: a range sensor and the map built from its observations (the paper's local
planning: "the robot senses the environment within its sensory range ... and plans its next steps").

- :class:`SensorModel` observes every cell whose centre lies within ``radius_m`` of the UAV (no
  occlusion: a deliberate simplification, the paper's sensing is range-only too) and detects each present
  target in range with probability ``p_detect``, its position blurred by isotropic Gaussian noise
  ``noise_sigma_m``. Detections carry no identity and come in random order; the true ids are kept in
  ``Observation.truth_ids`` for evaluation only (the tracker must not read them).
- :class:`KnownMap` is the UAV's occupancy belief with its own incremental pyramid. Default prior: the
  FIO are known in advance (they are the fixed, mapped structures of the scenario: buildings), FRO and
  dynamic obstacles only once sensed. Sensed cells take the sensed value, so a dynamic obstacle that moved
  on is cleared again.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass, field
from typing import TYPE_CHECKING

import numpy as np
from numba import njit

from uavnav.errors import ConfigError
from uavnav.world.grid import GridSpec
from uavnav.world.pyramid import IncrementalPyramid

if TYPE_CHECKING:
    from uavnav.world.scenario import UavSpec
    from uavnav.world.state import World


@dataclass(frozen=True)
class Detection:
    """One target detection: a noisy position, no identity."""

    pos_enu_m: np.ndarray
    time_s: float
    sigma_m: float


@dataclass(frozen=True)
class Observation:
    """One sensor sweep. ``cells``/``occupied``: every cell in range and whether it is occupied now."""

    time_s: float
    pos_enu_m: np.ndarray
    cells: np.ndarray                    # (N, 3) int
    occupied: np.ndarray                 # (N,) bool
    detections: tuple[Detection, ...]
    truth_ids: tuple[str, ...] = field(default=(), repr=False)   # parallel to detections; evaluation only

    @property
    def occupied_cells(self) -> np.ndarray:
        return self.cells[self.occupied]


@functools.lru_cache(maxsize=16)
def _ball_offsets(reach_cells: int) -> np.ndarray:
    r = np.arange(-reach_cells, reach_cells + 1)
    g = np.stack(np.meshgrid(r, r, r, indexing="ij"), axis=-1).reshape(-1, 3)
    keep = (np.abs(g) - 0.5).clip(0) ** 2 @ np.ones(3) <= reach_cells**2   # may touch the ball
    out = g[keep].astype(np.intp)
    out.setflags(write=False)
    return out


@njit(cache=True)
def _cells_within(centre: np.ndarray, offsets: np.ndarray, size: np.ndarray, cell_m: float,
                  pos: np.ndarray, r2: float) -> np.ndarray:
    """The cells ``centre + offsets`` inside the grid whose centre is within sqrt(r2) of ``pos``, in
    the offsets' order. Compiled: the loop senses once per track point, and the vectorised version
    (bounds, centres, distances of ~30,000 offsets) was the largest part of a step."""
    out = np.empty_like(offsets)
    n = 0
    for k in range(offsets.shape[0]):
        x, y, z = centre[0] + offsets[k, 0], centre[1] + offsets[k, 1], centre[2] + offsets[k, 2]
        if x < 0 or y < 0 or z < 0 or x >= size[0] or y >= size[1] or z >= size[2]:
            continue
        dx, dy, dz = x * cell_m - pos[0], y * cell_m - pos[1], z * cell_m - pos[2]
        if dx * dx + dy * dy + dz * dz <= r2:
            out[n, 0], out[n, 1], out[n, 2] = x, y, z
            n += 1
    return out[:n]


@dataclass(frozen=True)
class SensorModel:
    """Range sensor: ``radius_m``, target position noise ``noise_sigma_m``, detection probability."""

    radius_m: float
    noise_sigma_m: float = 0.0
    p_detect: float = 1.0

    def __post_init__(self) -> None:
        ok = (np.isfinite([self.radius_m, self.noise_sigma_m, self.p_detect]).all() and self.radius_m > 0
              and self.noise_sigma_m >= 0 and 0 < self.p_detect <= 1)
        if not ok:
            raise ConfigError(f"radius_m={self.radius_m}, noise_sigma_m={self.noise_sigma_m}, "
                              f"p_detect={self.p_detect}", source="SensorModel", field="parameters",
                              expected="radius_m > 0, noise_sigma_m >= 0, 0 < p_detect <= 1")

    @classmethod
    def from_uav(cls, uav: UavSpec) -> SensorModel:
        return cls(uav.sensor_radius_m, uav.sensor_noise_sigma_m, uav.p_detect)

    def cells_in_range(self, grid: GridSpec, pos_enu_m: np.ndarray) -> np.ndarray:
        """(N, 3) grid cells whose centre is within ``radius_m`` of ``pos_enu_m``."""
        pos = np.asarray(pos_enu_m, dtype=float)
        reach = int(np.ceil(self.radius_m / grid.cell_size_m)) + 1
        return _cells_within(grid.enu_to_cell(pos), _ball_offsets(reach), np.array(grid.size_cells),
                             float(grid.cell_size_m), pos, float(self.radius_m) ** 2)

    def sense(self, world: World, pos_enu_m: np.ndarray, rng: np.random.Generator) -> Observation:
        """Observe ``world`` now from ``pos_enu_m``."""
        pos = np.asarray(pos_enu_m, dtype=float)
        cells = self.cells_in_range(world.grid, pos)
        occupied = world.occupancy[cells[:, 0], cells[:, 1], cells[:, 2]]
        t = world.time_s
        dets: list[Detection] = []
        ids: list[str] = []
        for g in world.targets:
            if not g.present(t):
                continue
            p = g.position_enu_m(t)
            if np.linalg.norm(p - pos) > self.radius_m or rng.random() >= self.p_detect:
                continue
            noisy = p + rng.normal(0.0, self.noise_sigma_m, 3) if self.noise_sigma_m > 0 else p.copy()
            dets.append(Detection(noisy, t, self.noise_sigma_m))
            ids.append(g.id)
        order = rng.permutation(len(dets))           # the order must not give the identity away
        return Observation(t, pos, cells, occupied, tuple(dets[i] for i in order),
                           tuple(ids[i] for i in order))


def sense(world: World, pos_enu_m: np.ndarray, rng: np.random.Generator,
          sensor: SensorModel | None = None) -> Observation:
    """Sense with ``sensor`` (default: the scenario UAV's sensor)."""
    return (sensor or SensorModel.from_uav(world.scenario.uav)).sense(world, pos_enu_m, rng)


@dataclass(frozen=True)
class KnownUpdate:
    """What one observation changed in the known map."""

    new_occupied: np.ndarray      # (N, 3) cells now known occupied that were not
    cleared: np.ndarray           # (M, 3) cells known occupied before, seen free now


class KnownMap:
    """The UAV's occupancy belief (True = known occupied) with an incremental pyramid.

    ``observed`` marks cells sensed at least once, ``last_seen_s`` when (``-inf``: never).
    """

    def __init__(self, grid: GridSpec, prior: np.ndarray | None = None) -> None:
        self.grid = grid
        self.prior = grid.empty() if prior is None else np.asarray(prior, dtype=bool).copy()
        self.pyramid = IncrementalPyramid(self.prior)
        self.observed = grid.empty()
        self.last_seen_s = np.full(grid.size_cells, -np.inf, dtype=np.float32)
        assert self.observed.flags.c_contiguous and self.last_seen_s.flags.c_contiguous  # (integrate)

    @classmethod
    def from_world(cls, world: World, prior: str = "fio") -> KnownMap:
        """``prior``: ``"fio"`` (default: fixed obstacles known in advance), ``"none"`` or ``"static"``
        (everything static present at t = 0, e.g. for global planning as in the paper's Experiment 1)."""
        if prior == "fio":
            return cls(world.grid, world.fio_occupancy)
        if prior == "static":
            return cls(world.grid, world.static_occupancy)
        if prior == "none":
            return cls(world.grid)
        raise ValueError(f"prior must be 'fio', 'static' or 'none', got {prior!r}")

    @property
    def occupancy(self) -> np.ndarray:
        """(X, Y, Z) bool known occupancy: a read-only view of ``pyramid`` level 0."""
        view = self.pyramid.fine.view()
        view.flags.writeable = False
        return view

    def integrate(self, obs: Observation) -> KnownUpdate:
        """Take an observation in: sensed cells get the sensed value (the prior FIO stay occupied)."""
        c = obs.cells
        # flat indices: one conversion for the four look-ups and writes, each several times cheaper
        # than indexing with three index arrays
        flat = np.ravel_multi_index((c[:, 0], c[:, 1], c[:, 2]), self.prior.shape)
        new = obs.occupied | np.take(self.prior, flat)
        old = np.take(self.pyramid.fine, flat)
        flip = new != old
        self.pyramid.set_cells(c[flip], new[flip])
        self.observed.reshape(-1)[flat] = True        # (views: the grids are C-contiguous, __init__)
        self.last_seen_s.reshape(-1)[flat] = obs.time_s
        return KnownUpdate(c[flip & new], c[flip & ~new])

    def unknown_fraction(self) -> float:
        return float(1.0 - self.observed.mean())
