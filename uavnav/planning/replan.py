"""Replanning when the known map changes: a previous plan is repaired only where it is blocked.

``replan`` sits above :func:`~uavnav.planning.api.plan` (it falls back to it) and uses the local leg
repair below it (:mod:`uavnav.planning.repair`): a new obstacle, a dynamic obstacle's cells, a moved
goal or a UAV that has moved on change only the blocked legs; every other vertex is kept bit for bit,
and only the repaired stretches are pulled taut. If local repair cannot clear the path, the planner is
run again from the last free vertex before the first blocked leg and the free prefix is kept.
"""

from __future__ import annotations

import time

import numpy as np

from uavnav.errors import PlanningError
from uavnav.planning.api import REFERENCES, PlanResult, _split_params, finish_result, plan, resolve_algorithm
from uavnav.planning.optim import make_optimizer
from uavnav.planning.problem import PlanProblem
from uavnav.planning.repair import _point_free, detour, repair_path
from uavnav.planning.shortcut import tighten
from uavnav.planning.swarm import widen_blocked
from uavnav.planning.traversal import Padded, path_blocked, path_is_free


def _trim_to(path: np.ndarray, start: np.ndarray) -> np.ndarray:
    """The rest of ``path`` from its point nearest to ``start`` on, beginning at ``start``."""
    a, b = path[:-1], path[1:]
    ab = b - a
    den = np.maximum((ab * ab).sum(axis=1), 1e-12)
    t = np.clip(((start - a) * ab).sum(axis=1) / den, 0.0, 1.0)
    d = np.linalg.norm(a + t[:, None] * ab - start, axis=1)
    i = int(np.argmin(d))
    return np.vstack([start, path[i + 1:]])


def _detours(occ: Padded, path: np.ndarray) -> tuple[np.ndarray, list[tuple[int, int]], int]:
    """Each blocked leg replaced by a local Lazy Theta* detour (repair.detour); a leg without one stays
    (the swarm's repair takes it). Returns (path, spans of the replaced legs, legs replaced)."""
    blocked = path_blocked(occ, path)
    out = [path[0]]
    spans = []
    for i, is_blocked in enumerate(blocked):
        way = detour(occ, path[i], path[i + 1]) if is_blocked else None
        if way is None:
            out.append(path[i + 1])
            continue
        first = len(out) - 1
        out.extend(way[1:])
        spans.append((first, len(out) - 1))
    return np.array(out), spans, len(spans)


def replan(occupancy: np.ndarray, previous_path: np.ndarray, *, start: object = None, goal: object = None,
           algorithm: str = "hgso", seed: int = 0, hierarchical: bool | None = None,
           **params: object) -> PlanResult:
    """Repair a previous plan on a changed map; only the blocked part of the path changes.

    ``previous_path`` (N, 3) cell coordinates. ``start`` (optional): where the UAV is now, the path is
    cut to begin there. ``goal`` (optional): a moved goal replaces the last point. Blocked legs are
    repaired locally on the full-resolution grid with the optimizer of ``algorithm``; the repaired
    stretches (only those) are then pulled taut. If local repair cannot clear the path, the planner is
    run again from the last free vertex before the first blocked leg, keeping the free prefix.
    """
    t0 = time.perf_counter()
    prev = np.asarray(previous_path, dtype=float)
    if prev.ndim != 2 or prev.shape[1] != 3 or len(prev) < 1 or not np.all(np.isfinite(prev)):
        raise PlanningError(f"previous_path must be an (N, 3) array of finite cell coordinates, got shape "
                            f"{prev.shape}")
    if algorithm in REFERENCES:
        raise PlanningError(f"replan needs a swarm algorithm (gso, iwo, bbo, hgso, hiwo, hbbo); got "
                            f"{algorithm!r} (an exact search has no local repair: plan again)")
    base, _ = resolve_algorithm(algorithm, hierarchical)
    s = np.round(prev[0]).astype(int) if start is None else start
    g = np.round(prev[-1]).astype(int) if goal is None else goal
    problem = PlanProblem.create(occupancy, s, g)
    occ = problem.grid
    path = prev.copy()
    if start is not None:
        path = _trim_to(path, problem.start.astype(float)) if len(path) > 1 else problem.start[None] * 1.0
    path[0] = problem.start
    if goal is not None:
        path = np.vstack([path, problem.goal.astype(float)]) if len(path) == 1 else path
        path[-1] = problem.goal
    if len(path) == 1:
        path = np.vstack([path, path])
    weights, sp, opt_params = _split_params(algorithm, dict(params))
    optimizer = make_optimizer(base, **opt_params)
    rng = np.random.default_rng(int(seed))
    visited = None  # cells the swarm's repair examined (allocated only if it runs)
    evals = repaired = 0
    spans: list[tuple[int, int]] = []
    if not path_is_free(occ, path):
        path, spans, repaired = _detours(occ, path)
    for attempt in range(sp.repair_attempts):
        if path_is_free(occ, path):
            break
        if attempt > 0:
            path = widen_blocked(occ, path)
            spans = []
        if visited is None:
            visited = np.zeros(problem.occupancy.shape, dtype=bool)
        rep = repair_path(occ, path, optimizer, rng=rng, weights=weights, visited=visited)
        path, evals, repaired = rep.path, evals + rep.evaluations, repaired + rep.repaired_legs
        spans = list(rep.spans)
    detail = "repaired locally"
    if not path_is_free(occ, path):
        # Escalate: plan again from the last free vertex before the first blocked leg.
        i = int(np.argmax(path_blocked(occ, path)))
        cut = np.round(path[i]).astype(int)
        if i > 0 and not _point_free(occ, cut.astype(float)):
            i, cut = 0, problem.start
        full = plan(problem.occupancy, cut, problem.goal, algorithm=algorithm, seed=seed,
                    hierarchical=hierarchical, **params)
        joint = [] if np.array_equal(cut, path[i]) else [cut.astype(float)]
        path = np.vstack([path[: i + 1], *joint, full.path[1:]]) if len(full.path) > 1 else path[: i + 1]
        evals += full.evaluations
        detail = "replanned from the last free vertex"
    elif spans:
        # Pull only the repaired stretches taut (with one kept vertex either side as fixed ends).
        out = [path[: spans[0][0] + 1]]
        for k, (a, b) in enumerate(spans):
            piece = tighten(occ, path[a:b + 1])
            out.append(piece[1:])
            nxt = spans[k + 1][0] if k + 1 < len(spans) else len(path) - 1
            out.append(path[b + 1:nxt + 1])
        path = np.vstack(out)
    else:
        detail = "path still free, unchanged"
    return finish_result(problem, path, weights, algorithm=f"replan:{algorithm}", seed=int(seed),
                         expanded=0 if visited is None else int(visited.sum()), evaluations=evals,
                         t0=t0, repaired=repaired, detail=detail)
