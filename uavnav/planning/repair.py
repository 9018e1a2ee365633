"""Local repair of blocked legs (below :func:`~uavnav.planning.api.plan`; :mod:`uavnav.planning.replan`
uses it above).

A path whose legs are mostly free but with some legs blocked (the swarm's result on a cluttered level,
or a good path after a new obstacle, a dynamic obstacle or a moved goal) is repaired *only where it is
blocked*: each blocked leg ``a -> b`` becomes a small problem for the same optimizer — one waypoint
``m`` near the leg, scored by the planner's cost with ``b`` as the goal, inside a box around the leg.
If ``a -> m -> b`` is free the leg is replaced; otherwise the leg is split at the best free ``m`` and
both halves are repaired the same way (recursive bisection, bounded depth). Free legs are never touched.

"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from uavnav.planning.cost import CostWeights, PathCost
from uavnav.planning.optim.base import IterState, Optimizer
from uavnav.planning.problem import Corridor
from uavnav.planning.traversal import Padded, _occupied, padded, path_blocked, segments_blocked


@dataclass(frozen=True)
class RepairOutcome:
    path: np.ndarray
    repaired_legs: int
    unrepaired_legs: int
    evaluations: int
    spans: tuple[tuple[int, int], ...] = ()  # (first, last) vertex index in ``path`` of each replaced leg


def _point_free(occ: np.ndarray, p: np.ndarray) -> bool:
    return not bool(segments_blocked(occ, p[None], p[None])[0])


class _LegRepairer:
    def __init__(self, occ: Padded, optimizer: Optimizer, rng: np.random.Generator,
                 weights: CostWeights, scale: float, visited: np.ndarray | None, max_depth: int,
                 evals_per_leg: int) -> None:
        self.occ, self.opt, self.rng, self.w = occ, optimizer, rng, weights
        self.scale, self.visited, self.max_depth, self.evals = scale, visited, max_depth, evals_per_leg
        self.nfev = 0
        self.polish_iters = 3
        self.shape = tuple(int(v) for v in occ.shape)
        self.max_extent = float(max(self.shape))

    def _attempt(self, a: np.ndarray, b: np.ndarray, lateral: float) -> tuple[np.ndarray, float, bool]:
        """One waypoint between a and b, laterally within ``lateral`` cells: (candidates best first,
        best cost, whether a -> best -> b is free)."""
        corridor = Corridor.straight(a, b, 1, self.shape, lateral=lateral)
        cost = PathCost(self.occ, b, self.w, scale=self.scale, visited=self.visited)

        seen = {"free_at": None}

        def objective(x: np.ndarray) -> np.ndarray:
            m = corridor.decode(x)
            p = len(m)
            terms = cost.terms(np.concatenate([np.broadcast_to(a, (p, 1, 3)), m,
                                               np.broadcast_to(b, (p, 1, 3))], 1))
            if seen["free_at"] is None and np.any(terms["collision"] == 0.0):
                seen["free_at"] = 0
            return terms["total"]

        def settle(state: IterState) -> bool:
            # Once a clear detour exists, a few more iterations polish it; the finish pulls it taut.
            if seen["free_at"] is None:
                return False
            seen["free_at"] += 1
            return seen["free_at"] > self.polish_iters

        res = self.opt.minimize(objective, corridor.bounds, rng=self.rng, max_evals=self.evals,
                                x0=np.zeros((1, corridor.dim)), callback=settle)
        self.nfev += res.nfev
        cands = np.concatenate([res.x[None], res.population]) if res.population.size else res.x[None]
        fits = np.concatenate([[res.fun], res.fitness]) if res.population.size else np.array([res.fun])
        order = np.argsort(fits, kind="stable")
        pts = corridor.decode(cands[order])[:, 0]
        for m in pts[:4]:
            if not path_blocked(self.occ, np.stack([a, m, b])).any():
                return m[None], float(res.fun), True
        return pts, float(res.fun), False

    def leg(self, a: np.ndarray, b: np.ndarray, depth: int = 0) -> tuple[list[np.ndarray], bool]:
        """A free polyline replacing the leg a -> b (without a), and whether it is free.

        The search box starts near the leg and doubles while nothing free is found (a wall needs a
        far-away window); then the leg is split at the best free candidate and both halves recurse.
        """
        if not segments_blocked(self.occ, a[None], b[None])[0]:
            return [b], True
        span = float(np.linalg.norm(b - a))
        lateral = max(2.0, 0.75 * span)
        best_pts, best_f = None, np.inf
        while True:
            pts, f, ok = self._attempt(a, b, lateral)
            if ok:
                return [pts[0], b], True
            if f < best_f:
                best_pts, best_f = pts, f
            if lateral >= self.max_extent or depth > 0:
                break
            lateral = min(2.0 * lateral, self.max_extent)
        if depth >= self.max_depth:
            return [b], False
        pts = best_pts
        # Split at the best candidate whose own cell is free and that is not one of the ends.
        free = ~_occupied(self.occ, np.floor(pts + 0.5))
        far = (np.linalg.norm(pts - a, axis=1) > 1e-6) & (np.linalg.norm(pts - b, axis=1) > 1e-6)
        ok = np.flatnonzero(free & far)
        if len(ok) == 0 or not _point_free(self.occ, pts[ok[0]]):
            return [b], False
        m = pts[ok[0]]
        first, ok1 = self.leg(a, m, depth + 1)
        second, ok2 = self.leg(m, b, depth + 1)
        return first + second, ok1 and ok2


def _entry_cell(occ: Padded, p: np.ndarray) -> np.ndarray | None:
    """A free cell centre joined to the point ``p`` by a strictly free segment (p's own cell first)."""
    base = np.floor(p + 0.5)
    corners = np.floor(p)[None] + np.array([[i, j, k] for i in (0, 1) for j in (0, 1) for k in (0, 1)])
    cands = np.concatenate([base[None], corners[np.argsort(np.linalg.norm(corners - p, axis=1))]])
    ok = ~segments_blocked(occ, np.repeat(p[None], len(cands), 0), cands)
    return cands[int(np.argmax(ok))].astype(np.int64) if ok.any() else None


def detour(occ: Padded, a: np.ndarray, b: np.ndarray, margin: float = 4.0) -> np.ndarray | None:
    """A strictly free polyline a -> b (a and b included) found by Lazy Theta* inside the box around the
    leg grown by ``margin`` cells (doubled once if that box holds no way round), or None."""
    from uavnav.planning.theta import lazy_theta

    ca, cb = _entry_cell(occ, a), _entry_cell(occ, b)
    if ca is None or cb is None:
        return None
    shape = np.asarray(occ.shape)
    for m in (margin, 2.0 * margin + 0.25 * float(np.linalg.norm(b - a))):
        lo = np.maximum(np.floor(np.minimum(a, b) - m).astype(int), 0)
        hi = np.minimum(np.ceil(np.maximum(a, b) + m).astype(int) + 1, shape)
        # The search runs on the box cut out of the grid: outside it counts as occupied.
        box = np.ascontiguousarray(occ.occ[lo[0]:hi[0], lo[1]:hi[1], lo[2]:hi[2]])
        res = lazy_theta(box, ca - lo, cb - lo)
        if res.reached:
            pts = [a] + ([ca.astype(float)] if not np.array_equal(ca, a) else [])
            pts += [(c + lo).astype(float) for c in res.path[1:-1]]
            pts += ([cb.astype(float)] if not np.array_equal(cb, b) else []) + [b]
            return np.array(pts)
    return None


def repair_path(occ: np.ndarray | Padded, path: np.ndarray, optimizer: Optimizer, *, rng: np.random.Generator,
                weights: CostWeights, scale: float = 1.0, visited: np.ndarray | None = None,
                max_depth: int = 5, evals_per_leg: int = 240) -> RepairOutcome:
    """Repair the blocked legs of ``path`` on ``occ``; free legs are kept as they are.

    Interior vertices inside occupied cells are dropped first (their legs are blocked anyway).
    """
    occ = padded(occ)
    path = np.asarray(path, dtype=float)
    keep = [0] + [i for i in range(1, len(path) - 1) if _point_free(occ, path[i])] + [len(path) - 1]
    path = path[keep]
    blocked = path_blocked(occ, path)
    if not blocked.any():
        return RepairOutcome(path, 0, 0, 0)
    rep = _LegRepairer(occ, optimizer, rng, weights, scale, visited, max_depth, evals_per_leg)
    out = [path[0]]
    fixed = failed = 0
    spans = []
    for i, is_blocked in enumerate(blocked):
        if not is_blocked:
            out.append(path[i + 1])
            continue
        first = len(out) - 1
        pts, ok = rep.leg(path[i], path[i + 1])
        out.extend(pts)
        spans.append((first, len(out) - 1))
        fixed += ok
        failed += not ok
    return RepairOutcome(np.array(out), fixed, failed, rep.nfev, tuple(spans))


def __getattr__(name: str) -> object:
    """``replan`` lived here before it moved above ``plan`` (uavnav.planning.replan); old imports work."""
    if name == "replan":
        from uavnav.planning.replan import replan

        return replan
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
