"""Targets: static, moving (constant velocity, random walk, waypoint track), time-varying.

Every target has ``id``, ``kind`` (``"static" | "moving" | "time_varying"``), ``position_enu_m(t)`` and
``present(t)``; all are pure functions of time (moving tracks are sampled lazily from the seed, see
:mod:`uavnav.world.motion`), so the evaluator can ask for the truth at any time.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from uavnav.world.grid import GridSpec
from uavnav.world.motion import Motion, ReflectingMotion, WaypointMotion

TARGET_KINDS = ("static", "moving", "time_varying")
MOTIONS = ("constant_velocity", "random_walk", "waypoints")


@dataclass(frozen=True)
class JumpSpec:
    """At ``t_s`` a time-varying target moves to ``cell``."""

    t_s: float
    cell: tuple[int, int, int]


@dataclass(frozen=True)
class TargetSpec:
    """One target as the scenario file gives it. Fields not used by the kind keep their defaults.

    - static: ``cell``.
    - moving: ``cell`` (start) and ``motion``: ``constant_velocity`` (``velocity_m_s``), ``random_walk``
      (``speed_m_s``, ``turn_sigma_rad_s``) or ``waypoints`` (``waypoints_cells``, ``speed_m_s``, ``loop``);
      the first two optionally keep to ``altitude_band_cells`` (lowest, highest z cell).
    - time_varying: ``cell``; ``windows_s`` (present only inside these [start, end) windows; empty =
      always) and/or ``jumps`` (moves to a new cell at given times).
    """

    id: str
    kind: str
    cell: tuple[int, int, int]
    motion: str | None = None
    velocity_m_s: tuple[float, float, float] = (0.0, 0.0, 0.0)
    speed_m_s: float = 0.0
    turn_sigma_rad_s: float = 0.5
    waypoints_cells: tuple[tuple[int, int, int], ...] = ()
    loop: bool = True
    altitude_band_cells: tuple[int, int] | None = None
    windows_s: tuple[tuple[float, float], ...] = ()
    jumps: tuple[JumpSpec, ...] = ()

    def max_speed_m_s(self) -> float:
        if self.kind != "moving":
            return 0.0
        if self.motion == "constant_velocity":
            return float(np.linalg.norm(self.velocity_m_s))
        return self.speed_m_s

    def places_cells(self) -> np.ndarray:
        """Every cell this target is placed at by the file (start, waypoints, jump cells), (N, 3)."""
        cells = [self.cell, *self.waypoints_cells, *(j.cell for j in self.jumps)]
        return np.array(cells, dtype=np.intp).reshape(-1, 3)


class Target:
    """Base of the run-time targets."""

    id: str
    kind: str

    def position_enu_m(self, t_s: float) -> np.ndarray:
        raise NotImplementedError

    def present(self, t_s: float) -> bool:
        return True

    @property
    def speed_m_s(self) -> float:
        return 0.0


class StaticTarget(Target):
    kind = "static"

    def __init__(self, id: str, pos_enu_m: np.ndarray) -> None:
        self.id = id
        self._pos = np.asarray(pos_enu_m, dtype=float)

    def position_enu_m(self, t_s: float) -> np.ndarray:
        return self._pos.copy()


class MovingTarget(Target):
    kind = "moving"

    def __init__(self, id: str, motion: Motion, motion_name: str) -> None:
        self.id = id
        self.motion = motion
        self.motion_name = motion_name

    @property
    def speed_m_s(self) -> float:
        return self.motion.speed_m_s

    def position_enu_m(self, t_s: float) -> np.ndarray:
        return self.motion.position_enu_m(t_s)


class TimeVaryingTarget(Target):
    kind = "time_varying"

    def __init__(self, id: str, pos_enu_m: np.ndarray, windows_s: tuple[tuple[float, float], ...] = (),
                 jumps: tuple[tuple[float, np.ndarray], ...] = ()) -> None:
        self.id = id
        self._pos = np.asarray(pos_enu_m, dtype=float)
        self.windows_s = tuple(windows_s)
        self._jumps = sorted(((float(t), np.asarray(p, dtype=float)) for t, p in jumps), key=lambda j: j[0])

    def position_enu_m(self, t_s: float) -> np.ndarray:
        pos = self._pos
        for t, p in self._jumps:
            if t_s >= t:
                pos = p
        return pos.copy()

    def present(self, t_s: float) -> bool:
        return not self.windows_s or any(a <= t_s < b for a, b in self.windows_s)


def make_target(spec: TargetSpec, grid: GridSpec, static_all: np.ndarray, rng: np.random.Generator) -> Target:
    """Build the run-time target of a spec. Moving targets avoid ``static_all``."""
    start = grid.cell_to_enu(spec.cell)
    if spec.kind == "static":
        return StaticTarget(spec.id, start)
    if spec.kind == "time_varying":
        return TimeVaryingTarget(spec.id, start, spec.windows_s,
                                 tuple((j.t_s, grid.cell_to_enu(j.cell)) for j in spec.jumps))
    if spec.motion == "waypoints":
        wp = grid.cell_to_enu(np.array([spec.cell, *spec.waypoints_cells]))
        return MovingTarget(spec.id, WaypointMotion(wp, spec.speed_m_s, loop=spec.loop), "waypoints")
    band = None if spec.altitude_band_cells is None else \
        tuple(float(k) * grid.cell_size_m for k in spec.altitude_band_cells)
    if spec.motion == "constant_velocity":
        m = ReflectingMotion(grid, static_all, start, spec.velocity_m_s, z_band_m=band)
        return MovingTarget(spec.id, m, "constant_velocity")
    # random walk: a random initial heading, mostly level
    h = rng.normal(size=3)
    h[2] *= 0.3
    h /= np.linalg.norm(h) or 1.0
    m = ReflectingMotion(grid, static_all, start, h * spec.speed_m_s, turn_sigma_rad_s=spec.turn_sigma_rad_s,
                         z_band_m=band, rng=np.random.default_rng(rng.integers(2**63)))
    return MovingTarget(spec.id, m, "random_walk")
