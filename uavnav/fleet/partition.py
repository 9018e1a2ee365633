"""Sharing the search out: which vehicle sweeps which chunks (uavnav.fleet.coverage), and the sweep
waypoints of each vehicle's share.

Partition (balanced boustrophedon stripes): the plan's columns (a lane's chunk, all layers) are put in
the lawnmower's order (lane by lane, alternately west-east and east-west), each weighing the length of
its chunks still to do; that sequence is cut into one contiguous piece per vehicle, and the pieces go
to the vehicles by their positions (scipy's ``linear_sum_assignment`` on the time from each vehicle to
where its sweep of each piece would begin: least total transit, and, at equal speeds and heights,
transit legs that do not cross). Each piece's work is the vehicle's speed times (T - its overhead), so
that all finish together at T; the overhead (transit to the piece, turns between lanes, climbs between
layers) is what the previous cut's sweeps took beyond their lanes. Cut, assignment and sweeps are
iterated eight times and the cut whose slowest vehicle finishes first is kept.

Contiguous in that order a piece is a band of whole lanes with ragged ends: few transits. The map's
shape enters through the work (a building's boxes hold no free cell, so no work). Calling
:func:`partition` again with the vehicles still searching re-shares what is left (a vehicle lost,
landed or chasing drops out; one back from a chase comes in).

Sweep (:func:`sweep_waypoints`): per layer, the lanes of the share from the end nearest the vehicle,
each lane's runs of chunks flown from its nearer end; the layers from the one nearest the vehicle's
altitude upwards (or downwards). A fleet of one with every chunk to do and one layer flies exactly
uavnav.runner.search's lawnmower.
"""

from __future__ import annotations

import math
from collections.abc import Hashable, Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np
from scipy.optimize import linear_sum_assignment

from uavnav.fleet.coverage import NEVER_S, CoverageMap, SweepPlan, chunks_to_do, sweep_plan
from uavnav.fleet.layers import SearchLayers, search_layers, target_band_m
from uavnav.world.grid import GridSpec
from uavnav.world.targets import TargetSpec

if TYPE_CHECKING:
    from uavnav.world.scenario import Scenario


@dataclass(frozen=True)
class Searcher:
    """A vehicle taking part in the search: its id, where it is, how fast it sweeps."""

    vehicle_id: Hashable
    pos_enu_m: np.ndarray
    speed_m_s: float = 1.0


def column_order(plan: SweepPlan) -> list[tuple[int, int]]:
    """The (lane, index) columns in the lawnmower's order."""
    out = []
    for j in range(len(plan.lane_y_m)):
        idx = range(plan.n_along) if j % 2 == 0 else range(plan.n_along - 1, -1, -1)
        out += [(j, i) for i in idx]
    return out


def _cut(work: np.ndarray, quotas: np.ndarray) -> list[np.ndarray]:
    """Cut the column sequence into len(quotas) contiguous pieces with about those shares of the work:
    column c goes to the piece its work's midpoint falls in."""
    total = float(work.sum())
    bounds = np.cumsum(quotas) / quotas.sum() * total
    mid = np.cumsum(work) - work / 2.0
    piece = np.minimum(np.searchsorted(bounds, mid, side="right"), len(quotas) - 1)
    return [np.flatnonzero(piece == p) for p in range(len(quotas))]


def partition(plan: SweepPlan, todo: np.ndarray, searchers: Sequence[Searcher]) -> dict[Hashable, np.ndarray]:
    """vehicle id -> the indices (into ``plan.chunks``) of the chunks still to do that it sweeps (see
    the module docstring). Every chunk to do goes to exactly one searcher; none when there is none."""
    if not searchers:
        return {}
    cols = column_order(plan)
    col_of = {c: n for n, c in enumerate(cols)}
    chunk_col = np.array([col_of[plan.column(k)] for k in range(len(plan.chunks))])
    length = np.array([c.length_m for c in plan.chunks])
    work = np.bincount(chunk_col[todo], weights=length[todo], minlength=len(cols))
    speeds = np.array([max(s.speed_m_s, 1e-6) for s in searchers])
    pos = np.array([np.asarray(s.pos_enu_m, dtype=float) for s in searchers])
    n = len(searchers)
    order = np.arange(n)                         # searcher of piece p (first guess: as given)
    overhead_s = np.zeros(n)                     # piece p's time beyond its lanes: transit, turns, climbs
    best: tuple[float, list[np.ndarray], np.ndarray] | None = None
    for _ in range(8):
        pieces = _cut(work, _quotas(float(work.sum()), speeds[order], overhead_s))
        chunks_of = [np.flatnonzero(todo & np.isin(chunk_col, c)) for c in pieces]
        gap = np.zeros((n, n))                   # searcher v -> where its sweep of piece p begins
        for p, mine in enumerate(chunks_of):
            for v in range(n):
                if len(mine):
                    gap[v, p] = float(np.linalg.norm(sweep_waypoints(plan, mine, pos[v])[0] - pos[v]))
        rows, cols_ = linear_sum_assignment(gap / speeds[:, None])
        order = np.empty_like(order)
        order[cols_] = rows
        # the time each piece takes its searcher, flown as sweep_waypoints flies it
        finish = np.array([_route_m(pos[order[p]], sweep_waypoints(plan, chunks_of[p], pos[order[p]]))
                           / speeds[order[p]] for p in range(n)])
        if best is None or finish.max() < best[0] - 1e-9:
            best = (float(finish.max()), pieces, order.copy())
        overhead_s = finish - np.array([work[c].sum() for c in pieces]) / speeds[order]
    assert best is not None
    _, pieces, order = best
    return {searchers[int(order[p])].vehicle_id: np.flatnonzero(todo & np.isin(chunk_col, cols_p))
            for p, cols_p in enumerate(pieces)}


def _route_m(start: np.ndarray, sweep: np.ndarray) -> float:
    """Length of the flight from ``start`` through the sweep's points."""
    pts = np.vstack([start, sweep]) if len(sweep) else start[None]
    return float(np.linalg.norm(np.diff(pts, axis=0), axis=1).sum())


def _quotas(total_m: float, speeds: np.ndarray, overhead_s: np.ndarray) -> np.ndarray:
    """Each piece's share of the work so that all finish together: speed · (T − overhead), T making the
    shares add up (a vehicle too far away for any share gets almost none)."""
    t = (total_m + float(speeds @ overhead_s)) / float(speeds.sum())
    return np.maximum(speeds * (t - overhead_s), 1e-6 * max(total_m, 1.0))


def _gap(runs: list[tuple[np.ndarray, np.ndarray]], p: np.ndarray) -> float:
    """How far a lane's runs begin or end from ``p``."""
    return min(float(np.linalg.norm(runs[0][0] - p)), float(np.linalg.norm(runs[-1][1] - p)))


def _older_first(keys: list[int], seen_s: dict[int, float], tie_s: float) -> list[int] | None:
    """``keys`` (in their order) reversed if the last was seen longer ago than the first by more than
    ``tie_s``, as they are if the first was; None when it is a tie or either end is mostly unseen (the
    first round: the nearest end first)."""
    a, b = seen_s[keys[0]], seen_s[keys[-1]]
    if abs(a - b) <= tie_s or min(a, b) <= NEVER_S / 2:
        return None
    return keys if a < b else keys[::-1]


def sweep_waypoints(plan: SweepPlan, chunk_ids: np.ndarray, pos_enu_m: np.ndarray,
                    seen_s: np.ndarray | None = None, *, tie_s: float = 30.0) -> np.ndarray:
    """(N, 3) ENU lane end points in flying order over the given chunks (see the module docstring);
    empty (0, 3) when there is nothing to sweep. ``seen_s`` (per chunk, when it was last seen: see
    :func:`~uavnav.fleet.coverage.chunk_seen_s`): start with the end of the share, and the layer, seen
    longest ago when that is more than ``tie_s`` older than the other (a repeat sweep looks first where
    a moving target has had longest to come), else with the nearest."""
    ids = np.asarray(chunk_ids, dtype=int)
    if len(ids) == 0:
        return np.zeros((0, 3))
    cur = np.asarray(pos_enu_m, dtype=float)
    layers = sorted({plan.chunks[k].layer for k in ids})
    alts = [plan.layers.alts_m[k] for k in layers]
    if cur[2] > (min(alts) + max(alts)) / 2.0:
        layers = layers[::-1]
    if seen_s is not None and len(layers) > 1:
        by_layer = {la: float(np.median([seen_s[k] for k in ids if plan.chunks[k].layer == la]))
                    for la in layers}
        layers = _older_first(sorted(layers), by_layer, tie_s) or layers
    pts: list[np.ndarray] = []
    for layer in layers:
        runs_by_lane: dict[int, list[tuple[np.ndarray, np.ndarray]]] = {}
        for k in sorted((k for k in ids if plan.chunks[k].layer == layer), key=lambda k: plan.column(k)):
            c = plan.chunks[k]
            runs = runs_by_lane.setdefault(c.lane, [])
            if runs and np.allclose(runs[-1][1], c.a_enu_m):
                runs[-1] = (runs[-1][0], c.b_enu_m)        # a run of neighbouring chunks: one leg
            else:
                runs.append((c.a_enu_m, c.b_enu_m))
        lanes = sorted(runs_by_lane)
        older = None
        if seen_s is not None and len(lanes) > 1:
            by_lane = {j: float(np.median([seen_s[k] for k in ids if plan.chunks[k].layer == layer
                                           and plan.chunks[k].lane == j])) for j in lanes}
            older = _older_first(lanes, by_lane, tie_s)
        if older is not None:
            lanes = older
        elif _gap(runs_by_lane[lanes[-1]], cur) < _gap(runs_by_lane[lanes[0]], cur):
            lanes = lanes[::-1]
        for j in lanes:
            runs = runs_by_lane[j]
            west, east = runs[0][0], runs[-1][1]
            if abs(cur[0] - west[0]) <= abs(cur[0] - east[0]):
                legs = runs
            else:
                legs = [(b, a) for a, b in reversed(runs)]
            for a, b in legs:
                pts += [a, b]
            cur = pts[-1]
    return np.array(pts, dtype=float)


def layers_for(targets: tuple[TargetSpec, ...], grid: GridSpec, sensor_radius_m: float,
               search_alt_m: float, clearance_m: float) -> SearchLayers:
    """The search layers of a scenario: its targets' heights, searched from ``search_alt_m`` (the take-off
    altitude) up to a layer ``clearance_m`` and a cell below the grid's top."""
    top = (grid.size_cells[2] - 1) * grid.cell_size_m
    return search_layers(target_band_m(targets, grid), sensor_radius_m, search_alt_m,
                         top - clearance_m - grid.cell_size_m)


def scenario_sweep_plan(scenario: Scenario, *, overlap: float = 0.8) -> SweepPlan:
    """The sweep plan of a scenario's fleet (one vehicle or several): its targets' heights, the smallest
    sensor radius, searched from the highest take-off altitude, the largest safety margin below the top."""
    uavs = scenario.uavs
    layers = layers_for(scenario.targets, scenario.grid, min(u.sensor_radius_m for u in uavs),
                        max(u.takeoff_alt_m for u in uavs), max(u.safety_margin_m for u in uavs))
    return sweep_plan(scenario.grid, layers, overlap=overlap)


def plan_sweeps(plan: SweepPlan, coverage: CoverageMap, known_occupied: np.ndarray | None,
                searchers: Sequence[Searcher], *, since_s: float = -math.inf,
                done_fraction: float = 0.95) -> dict[Hashable, np.ndarray]:
    """vehicle id -> its sweep waypoints (N, 3) over its share of what is still to do: the coordinator's
    one call (chunks_to_do, partition, sweep_waypoints). A vehicle with nothing left gets (0, 3)."""
    todo = chunks_to_do(plan, coverage, known_occupied, since_s=since_s, done_fraction=done_fraction)
    shares = partition(plan, todo, searchers)
    return {s.vehicle_id: sweep_waypoints(plan, shares.get(s.vehicle_id, np.zeros(0, int)), s.pos_enu_m)
            for s in searchers}


__all__ = ["Searcher", "column_order", "layers_for", "partition", "plan_sweeps", "scenario_sweep_plan",
           "sweep_plan", "sweep_waypoints"]
