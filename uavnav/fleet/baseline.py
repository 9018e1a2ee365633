"""The fleet benchmark's baseline: what a fleet does with nothing shared.

Each vehicle sweeps a fixed stripe of the area (the lawnmower's columns cut into equal contiguous
pieces, one per vehicle in the order given, every layer of the 3D search), computed once: no shared
coverage, no re-sharing when a vehicle is lost or busy. Each chases the nearest track it knows of,
whether or not another vehicle chases it too.
"""

from __future__ import annotations

from collections.abc import Hashable, Sequence

import numpy as np

from uavnav.fleet.coverage import SweepPlan
from uavnav.fleet.partition import column_order, sweep_waypoints
from uavnav.tracking import TrackSnapshot, TrackStatus


def fixed_stripes(plan: SweepPlan, vehicle_ids: Sequence[Hashable]) -> dict[Hashable, np.ndarray]:
    """vehicle id -> the indices of the chunks of its stripe (equal numbers of columns, in order)."""
    cols = column_order(plan)
    pieces = np.array_split(np.arange(len(cols)), max(1, len(vehicle_ids)))
    col_index = {c: n for n, c in enumerate(cols)}
    chunk_col = np.array([col_index[plan.column(k)] for k in range(len(plan.chunks))])
    return {v: np.flatnonzero(np.isin(chunk_col, pieces[i])) for i, v in enumerate(vehicle_ids)}


def stripe_sweeps(plan: SweepPlan, starts_enu_m: dict[Hashable, np.ndarray]) -> dict[Hashable, np.ndarray]:
    """vehicle id -> the sweep waypoints of its fixed stripe from its start."""
    stripes = fixed_stripes(plan, list(starts_enu_m))
    return {v: sweep_waypoints(plan, stripes[v], p) for v, p in starts_enu_m.items()}


def nearest_track(pos_enu_m: np.ndarray, tracks: Sequence[TrackSnapshot]) -> int | None:
    """The id of the nearest confirmed track, or None."""
    conf = [t for t in tracks if t.status is TrackStatus.CONFIRMED]
    if not conf:
        return None
    p = np.asarray(pos_enu_m, dtype=float)
    return min(conf, key=lambda t: float(np.linalg.norm(t.pos_enu_m - p))).track_id
