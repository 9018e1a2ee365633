"""The fleet referee's separation figure: the closest any two vehicles came, over their true tracks.

Each track is ``[t_s, e_m, n_m, u_m]`` rows (the report's ``vehicles[].track``, or the mock's record of
the true flight). Every pair is compared at common times ``dt_s`` apart over the span both tracks
cover, each track linearly interpolated; nothing is extrapolated beyond a track's ends.
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Hashable, Mapping
from dataclasses import dataclass

import numpy as np

from uavnav.errors import UavnavError


@dataclass(frozen=True)
class ClosestPair:
    """The two vehicles that came closest, how close and when (inf and no pair with < 2 tracks)."""

    distance_m: float
    t_s: float
    pair: tuple[Hashable, Hashable] | None


def _checked(track: np.ndarray, name: Hashable) -> np.ndarray:
    a = np.asarray(track, dtype=float)
    if a.ndim != 2 or a.shape[1] != 4 or len(a) == 0 or not np.all(np.isfinite(a)) \
            or np.any(np.diff(a[:, 0]) < 0):
        raise UavnavError(f"track of vehicle {name}: expected [t_s, e_m, n_m, u_m] rows at non-decreasing "
                          f"times, got shape {a.shape}")
    return a


def closest_pair(tracks: Mapping[Hashable, np.ndarray], dt_s: float = 0.1) -> ClosestPair:
    """The closest pair over the tracks sampled every ``dt_s`` (see the module docstring)."""
    tr = {k: _checked(v, k) for k, v in tracks.items()}
    best = ClosestPair(math.inf, math.nan, None)
    for (i, a), (j, b) in itertools.combinations(tr.items(), 2):
        t0, t1 = max(a[0, 0], b[0, 0]), min(a[-1, 0], b[-1, 0])
        if t1 < t0:
            continue                      # never flying at the same time
        t = np.append(np.arange(t0, t1, dt_s), t1)
        pa = np.column_stack([np.interp(t, a[:, 0], a[:, k]) for k in (1, 2, 3)])
        pb = np.column_stack([np.interp(t, b[:, 0], b[:, k]) for k in (1, 2, 3)])
        d = np.linalg.norm(pa - pb, axis=1)
        m = int(np.argmin(d))
        if d[m] < best.distance_m:
            best = ClosestPair(float(d[m]), float(t[m]), (i, j))
    return best
