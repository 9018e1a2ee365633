"""Glowworm Swarm Optimization (GSO), vectorised over the swarm.

Source: K. N. Krishnanand and D. Ghose, "Detection of multiple source locations using a glowworm
metaphor with applications to collective robotics", IEEE Swarm Intelligence Symposium, 2005, and
"Glowworm swarm optimization for simultaneous capture of multiple local optima of multimodal
functions", Swarm Intelligence 3(2):87-124, 2009 (the equations and defaults below).

Each glowworm i has a position x_i, a luciferin level l_i and a decision range r_d,i. Per iteration t:

    luciferin   l_i(t)   = (1 − ρ)·l_i(t−1) + γ·J(x_i(t))
    neighbours  N_i(t)   = { j : ||x_j − x_i|| < r_d,i(t)  and  l_i(t) < l_j(t) }
    choice      p_ij(t)  = (l_j − l_i) / Σ_{k ∈ N_i} (l_k − l_i)
    movement    x_i(t+1) = x_i + s·(x_j − x_i)/||x_j − x_i||           (j drawn with p_ij)
    range       r_d,i(t+1) = min(r_s, max(0, r_d,i + β·(n_t − |N_i|)))

GSO maximises J; we minimise f and use the monotone transform **J = −f** (non-finite f are replaced
by the worst finite f of the current swarm so luciferin stays finite).

Scaling to the bounds: the swarm lives in the unit cube u = (x − low)/(high − low), and the literature
values (Krishnanand & Ghose 2009: ρ = 0.4, γ = 0.6, β = 0.08, n_t = 5, s = 0.03, l_0 = 5) are used
as printed, so every length (s, β) is a fraction of each coordinate's range width. The sensing range
r_s (and r_0 = r_s) is 0.35 of the cube's diagonal √D: the paper's r_s = 3 on [−3, 3]² is 0.35 of that
square's diagonal, and scaling by √D keeps its meaning in any dimension. :meth:`GSO.canonical` is
this algorithm with none of the improvements below.

Plain GSO is a multimodal peak finder, not a good minimiser (the best glowworm never moves; a fixed s
overshoots). Three well-known improvements are options, so the canonical rules stay visible and
testable; the defaults switch on the last two (the optimum is kept anyway: the result is the best
point ever evaluated):

- ``greedy``: elitist acceptance — a glowworm keeps a step only if it lowers f (else it stays put);
- ``step_final``: the step decays linearly with the used budget, s(τ) = s + (s_final − s)·τ with
  τ = nfev / max_evals (canonical: s_final = s, a constant step);
- ``explore_isolated``: a glowworm with no brighter neighbour (e.g. the current best) takes a step of
  size s in a uniformly random direction instead of standing still.

The whole swarm is updated with (P, P) matrix operations (distances, neighbour mask, roulette choice);
only the glowworms that moved are evaluated, in one objective call per iteration.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

import numpy as np

from uavnav.planning.optim.base import Callback, Objective, OptimizeResult, Run, initial_population, require


@dataclass(frozen=True)
class GSO:
    """Glowworm Swarm Optimization; see the module docstring for the equations.

    Defaults: popsize 50, ρ = 0.4, γ = 0.6, β = 0.08, n_t = 5, l_0 = 5, s = 0.03 (literature; lengths
    in unit-cube units), r_s = r_0 = 0.35·√D; improvements: s decays to 0.002 over the budget and
    isolated glowworms take random steps; greedy acceptance is off (it made Rastrigin worse).
    ``GSO.canonical()`` gives the unmodified algorithm.
    """

    name: ClassVar[str] = "gso"

    popsize: int = 50
    rho: float = 0.4          # luciferin decay ρ
    gamma: float = 0.6        # luciferin enhancement γ
    beta: float = 0.08        # range-update gain β (unit-cube length per neighbour)
    n_t: int = 5              # desired number of neighbours
    l0: float = 5.0           # initial luciferin
    step: float = 0.03        # s at the start (unit-cube length)
    step_final: float | None = 0.002  # s at the end of the budget; None = constant step (canonical)
    sensor_range: float = 0.35  # r_s as a fraction of the unit cube's diagonal √D
    initial_range: float | None = None  # r_0 as a fraction of √D; None = r_s
    greedy: bool = False
    explore_isolated: bool = True

    def __post_init__(self) -> None:
        require(self.popsize >= 2, "GSO", "popsize", self.popsize, "an integer >= 2")
        require(0.0 < self.rho <= 1.0, "GSO", "rho", self.rho, "0 < rho <= 1")
        require(self.gamma > 0.0, "GSO", "gamma", self.gamma, "gamma > 0")
        require(self.beta >= 0.0, "GSO", "beta", self.beta, "beta >= 0")
        require(self.n_t >= 1, "GSO", "n_t", self.n_t, "an integer >= 1")
        require(self.step > 0.0, "GSO", "step", self.step, "step > 0")
        require(self.step_final is None or self.step_final > 0.0, "GSO", "step_final", self.step_final,
                "None or > 0")
        require(self.sensor_range > 0.0, "GSO", "sensor_range", self.sensor_range, "> 0")
        require(self.initial_range is None or 0.0 < self.initial_range <= self.sensor_range, "GSO",
                "initial_range", self.initial_range, "None or 0 < initial_range <= sensor_range")

    @classmethod
    def canonical(cls, **overrides: object) -> GSO:
        """Krishnanand & Ghose's GSO with the literature parameters and none of the improvements
        (constant step s, isolated glowworms stand still, every step accepted)."""
        params: dict[str, object] = dict(step_final=None, greedy=False, explore_isolated=False)
        params.update(overrides)
        return cls(**params)  # type: ignore[arg-type]

    def minimize(
        self,
        objective: Objective,
        bounds: np.ndarray,
        *,
        rng: np.random.Generator,
        max_evals: int,
        x0: np.ndarray | None = None,
        callback: Callback | None = None,
    ) -> OptimizeResult:
        run = Run(objective, bounds, max_evals, callback)
        low, width = run.low, run.high - run.low
        safe_width = np.where(width > 0, width, 1.0)  # a fixed coordinate stays fixed; avoid 0/0
        p, d = self.popsize, run.dim

        x = initial_population(x0, p, run.low, run.high, rng)
        n0 = min(p, run.remaining)
        f = np.full(p, np.inf)
        f[:n0] = run.evaluate(x[:n0])
        if n0 < p:  # budget smaller than one swarm: nothing else can be done
            return run.result(x[:n0], f[:n0])
        u = (x - low) / safe_width

        r_s = self.sensor_range * np.sqrt(d)
        r_d = np.full(p, (self.initial_range or self.sensor_range) * np.sqrt(d))
        lum = np.full(p, self.l0)
        s_final = self.step if self.step_final is None else self.step_final
        rows = np.arange(p)

        while True:
            lum = luciferin_update(lum, f, self.rho, self.gamma)
            nbr, w = neighbour_weights(u, lum, r_d)
            j, has = choose_neighbours(w, rng)

            # Step of size s toward the chosen neighbour.
            s = self.step + (s_final - self.step) * run.progress
            delta = u[j] - u
            norm = np.linalg.norm(delta, axis=1)
            move = has & (norm > 0.0)
            direction = np.zeros_like(u)
            direction[move] = delta[move] / norm[move, None]
            if self.explore_isolated:
                lonely = ~move
                rnd = rng.standard_normal((p, d))
                rnd /= np.maximum(np.linalg.norm(rnd, axis=1, keepdims=True), 1e-300)
                direction[lonely] = rnd[lonely]
                move = move | lonely

            # Range update uses this iteration's neighbour counts.
            r_d = range_update(r_d, nbr.sum(axis=1), r_s, self.beta, self.n_t)

            idx = rows[move][: run.remaining]
            if idx.size == 0:  # canonical GSO with every glowworm at a local peak: nothing moves
                return run.result(run.clip(low + u * width), f,
                                  "converged: no glowworm has a brighter neighbour")
            u_new = np.clip(u[idx] + s * direction[idx], 0.0, 1.0)
            f_new = run.evaluate(low + u_new * width)
            keep = f_new < f[idx] if self.greedy else np.ones(idx.size, dtype=bool)
            u[idx[keep]] = u_new[keep]
            f[idx[keep]] = f_new[keep]

            if run.end_iteration():
                return run.result(run.clip(low + u * width), f)


def luciferin_update(lum: np.ndarray, f: np.ndarray, rho: float, gamma: float) -> np.ndarray:
    """l_i(t) = (1 − ρ)·l_i(t−1) + γ·J(x_i(t)) with J = −f; non-finite f count as the worst finite f."""
    finite = np.isfinite(f)
    worst = f[finite].max() if finite.any() else 0.0
    return (1.0 - rho) * lum + gamma * -np.where(finite, f, worst)


def neighbour_weights(u: np.ndarray, lum: np.ndarray, r_d: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The (P, P) neighbour mask N (row i: j with ||u_j − u_i|| < r_d,i and l_i < l_j) and the
    unnormalised choice weights w_ij = l_j − l_i on N (0 elsewhere), so p_ij = w_ij / Σ_k w_ik."""
    sq = np.einsum("ij,ij->i", u, u)
    dist = np.sqrt(np.maximum(sq[:, None] + sq[None, :] - 2.0 * (u @ u.T), 0.0))
    gain = lum[None, :] - lum[:, None]
    nbr = (dist < r_d[:, None]) & (gain > 0.0)
    return nbr, np.where(nbr, gain, 0.0)


def choose_neighbours(w: np.ndarray, rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
    """One roulette draw per row with P(j) = w_ij / Σ_k w_ik, all rows at once: (j, row has a choice)."""
    cum = np.cumsum(w, axis=1)
    total = cum[:, -1:]
    j = np.argmax(cum > rng.random(w.shape[0])[:, None] * total, axis=1)
    return j, total[:, 0] > 0.0


def range_update(r_d: np.ndarray, n_neighbours: np.ndarray, r_s: float, beta: float, n_t: int
                 ) -> np.ndarray:
    """r_d,i(t+1) = min(r_s, max(0, r_d,i(t) + β·(n_t − |N_i(t)|)))."""
    return np.minimum(r_s, np.maximum(0.0, r_d + beta * (n_t - n_neighbours)))

