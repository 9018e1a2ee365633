"""The 3D search's layers: which heights the targets can be at, and at which altitudes to sweep so that
a range sensor sees all of them.

The sensor sees a ball of radius R. Flying a lane at altitude h it sees, at a horizontal distance r
from the lane, the heights h ± √(R² − r²). With a swath half width r and a vertical reach
v = √(R² − r²), one layer covers the heights h ± v across its whole swath, so L layers spaced 2v apart
cover a band of height B = 2 L v. The sweep's length grows with L / r (L layers of lanes 2r apart):
:func:`search_layers` takes the L that minimises it (L = 1 and a band on the ground is the one-layer
lawnmower of uavnav.runner.search: h the search altitude, r = √(R² − h²)). Layers are kept between
the lowest and highest altitude the vehicle may search at; the reach is then what the widest gap needs.
"""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass

from uavnav.errors import ConfigError
from uavnav.runner.search import target_heights_m
from uavnav.world.grid import GridSpec
from uavnav.world.targets import TargetSpec

MAX_LAYERS = 12


@dataclass(frozen=True)
class SearchLayers:
    """Sweep altitudes (lowest first) with the swath half width and vertical reach they share."""

    alts_m: tuple[float, ...]
    half_width_m: float            # r: lanes see the whole band out to r either side
    vertical_reach_m: float        # v: each layer sees alt ± v across its swath
    band_m: tuple[float, float]    # the heights to cover (lowest, highest)

    @property
    def slabs_m(self) -> tuple[tuple[float, float], ...]:
        """The band cut at the midpoints between layers: the heights each layer answers for."""
        lo, hi = self.band_m
        cuts = [lo, *((a + b) / 2.0 for a, b in zip(self.alts_m, self.alts_m[1:], strict=False)), hi]
        return tuple((cuts[k], cuts[k + 1]) for k in range(len(self.alts_m)))


def target_band_m(targets: tuple[TargetSpec, ...], grid: GridSpec) -> tuple[float, float]:
    """(lowest, highest) height any target can be at: a static or time-varying target's cells (and
    jumps), a waypoint track's cells, a moving target's ``altitude_band_cells``, else (unbounded walks
    and constant-velocity targets reflect off the grid's faces) the grid's whole height; no targets: the
    ground. The runner's own search uses the same (uavnav.runner.search.target_heights_m)."""
    return target_heights_m(targets, grid)


def _layout(lo: float, hi: float, n: int, min_alt_m: float, max_alt_m: float) -> tuple[list[float], float]:
    """n altitudes evenly over [lo, hi] kept in [min_alt, max_alt]; -> (altitudes, reach they need)."""
    b = hi - lo
    alts = [min(max(lo + (2 * k + 1) * b / (2 * n), min_alt_m), max_alt_m) for k in range(n)]
    need = max(alts[0] - lo, hi - alts[-1], 0.0)
    for a, c in itertools.pairwise(alts):
        need = max(need, (c - a) / 2.0)
    return alts, need


def search_layers(band_m: tuple[float, float], sensor_radius_m: float, min_alt_m: float,
                  max_alt_m: float, *, max_layers: int = MAX_LAYERS) -> SearchLayers:
    """The layers that cover ``band_m`` with the shortest sweep (see the module docstring).

    ConfigError when no layout of up to ``max_layers`` reaches the band from altitudes in
    [min_alt_m, max_alt_m].
    """
    lo, hi = float(band_m[0]), float(band_m[1])
    if not (lo <= hi and sensor_radius_m > 0):
        raise ConfigError(f"band {band_m}, sensor radius {sensor_radius_m} m", field="search layers",
                          expected="lowest <= highest and a positive sensor radius")
    max_alt_m = max(min_alt_m, max_alt_m)
    best: SearchLayers | None = None
    best_cost = math.inf
    for n in range(1, max_layers + 1):
        alts, need = _layout(lo, hi, n, min_alt_m, max_alt_m)
        if need >= sensor_radius_m:
            continue
        r = math.sqrt(sensor_radius_m**2 - need**2)
        cost = n / r
        if cost < best_cost * (1.0 - 1e-9):
            best_cost = cost
            best = SearchLayers(tuple(alts), r, need, (lo, hi))
    if best is None:
        raise ConfigError(f"the sensor radius {sensor_radius_m} m cannot reach the heights "
                          f"{lo:.1f}-{hi:.1f} m from search altitudes {min_alt_m:.1f}-{max_alt_m:.1f} m",
                          field="uav.sensor_radius_m",
                          expected="a radius larger than the distance from the search altitudes to targets")
    return best
