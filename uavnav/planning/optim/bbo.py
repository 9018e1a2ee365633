"""Biogeography-Based Optimization (BBO), vectorised over the habitats.

Source: D. Simon, "Biogeography-based optimization", IEEE Transactions on Evolutionary Computation
12(6):702-713, 2008 (and the parameters of the author's reference MATLAB code that accompanies it).

Each habitat is a candidate solution; its habitat suitability index (HSI) is its fitness. With the P
habitats sorted best first (rank i = 1..P), per generation:

    species count   k_i = P − i                       (the best habitat holds the most species)
    immigration     λ_i = I·(1 − k_i/P)               emigration  μ_i = E·k_i/P
                    λ is rescaled to [λ_lower, λ_upper] by min-max before use
    migration       with probability p_modify a habitat is modified; then each of its features d
                    immigrates with probability λ_i: x_i,d ← x_j,d, j drawn by roulette with P(j) ∝ μ_j
    mutation        each feature of a habitat in the worse half is reset uniformly in its bounds with
                    probability m_i = m_max·(1 − P_{k_i}/max_k P_k)
    elitism         the n_elite best habitats of the previous generation replace the worst new ones

P_k is the probability that a habitat holds k species. Simon integrates dP_k/dt each generation; we use
the steady state of that birth-death model, P_k ∝ Π_{j=1..k} λ_{j−1}/μ_j, which for I = E and the
linear rates above is binomial, P_k = C(P, k)/2^P. So habitats with a very high or very low HSI
(improbable species counts) mutate most and middling ones least. No duplicate clearing (Simon's
``ClearDups``) is done.

Defaults (Simon's reference code): P = 50, p_modify = 1, m_max = 0.005, n_elite = 2, I = E = 1,
λ_lower = 0, λ_upper = 1. Minimising f, a lower f is a higher HSI. Migration draws all (P, D) roulette
choices with one ``searchsorted``; every new habitat is scored in one objective call per generation.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

import numpy as np
from scipy.special import gammaln

from uavnav.planning.optim.base import (
    Callback,
    Objective,
    OptimizeResult,
    Run,
    initial_population,
    require,
    uniform,
)


@dataclass(frozen=True)
class BBO:
    """Biogeography-Based Optimization; see the module docstring for the equations and defaults."""

    name: ClassVar[str] = "bbo"

    popsize: int = 50              # P habitats (and the maximum species count)
    modify_prob: float = 1.0       # p_modify, habitat modification probability
    mutation_max: float = 0.005    # m_max, per-feature mutation probability scale
    elites: int = 2                # n_elite habitats kept from one generation to the next
    immigration_max: float = 1.0   # I
    emigration_max: float = 1.0    # E
    lambda_lower: float = 0.0
    lambda_upper: float = 1.0

    def __post_init__(self) -> None:
        require(self.popsize >= 2, "BBO", "popsize", self.popsize, "an integer >= 2")
        require(0.0 <= self.modify_prob <= 1.0, "BBO", "modify_prob", self.modify_prob, "in [0, 1]")
        require(0.0 <= self.mutation_max <= 1.0, "BBO", "mutation_max", self.mutation_max, "in [0, 1]")
        require(0 <= self.elites < self.popsize, "BBO", "elites", self.elites, "0 <= elites < popsize")
        require(self.immigration_max > 0.0, "BBO", "immigration_max", self.immigration_max, "> 0")
        require(self.emigration_max > 0.0, "BBO", "emigration_max", self.emigration_max, "> 0")
        require(0.0 <= self.lambda_lower <= self.lambda_upper <= 1.0, "BBO", "lambda_lower/lambda_upper",
                (self.lambda_lower, self.lambda_upper), "0 <= lambda_lower <= lambda_upper <= 1")

    def rates(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(λ rescaled, μ, mutation rate m) per rank, best first, each (P,)."""
        p = self.popsize
        k = p - 1 - np.arange(p)  # species counts P − i for i = 1..P
        lam = self.immigration_max * (1.0 - k / p)
        mu = self.emigration_max * k / p
        lam = self.lambda_lower + (self.lambda_upper - self.lambda_lower) * (lam - lam.min()) / np.ptp(lam)
        log_pk = gammaln(p + 1) - gammaln(k + 1) - gammaln(p - k + 1)  # log C(P, k)
        prob = np.exp(log_pk - log_pk.max())
        return lam, mu, self.mutation_max * (1.0 - prob)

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
        p, d = self.popsize, run.dim

        x = initial_population(x0, p, run.low, run.high, rng)
        n0 = min(p, run.remaining)
        f = run.evaluate(x[:n0])
        if n0 < p:
            return run.result(x[:n0], f)
        order = np.argsort(f, kind="stable")
        x, f = x[order], f[order]

        lam, mu, mut = self.rates()
        cum_mu = np.cumsum(mu)
        worse_half = np.arange(p) >= int(np.round(p / 2)) - 1  # Simon mutates ranks round(P/2)..P
        cols = np.arange(d)

        while True:
            elite_x, elite_f = x[: self.elites].copy(), f[: self.elites].copy()

            # Migration: feature d of habitat i comes from habitat j ~ μ with probability λ_i.
            modify = rng.random(p) < self.modify_prob
            immigrate = (rng.random((p, d)) < lam[:, None]) & modify[:, None]
            src = np.searchsorted(cum_mu, rng.random((p, d)) * cum_mu[-1], side="left")
            src = np.minimum(src, p - 1)
            new = np.where(immigrate, x[src, cols[None, :]], x)

            # Mutation: uniform reset, worse half only, rate from the species-count probability.
            mutate = (rng.random((p, d)) < mut[:, None]) & worse_half[:, None]
            new = np.where(mutate, uniform(rng, p, run.low, run.high), new)

            n = min(p, run.remaining)
            f_new = run.evaluate(new[:n])
            if n < p:  # budget ends mid-generation: keep the old habitats that were not replaced
                new = np.vstack([new[:n], x[n:]])
                f_new = np.concatenate([f_new, f[n:]])

            # Elitism: last generation's best replace the worst of the new one.
            order = np.argsort(f_new, kind="stable")
            x, f = new[order], f_new[order]
            if self.elites:
                x[-self.elites:], f[-self.elites:] = elite_x, elite_f
                order = np.argsort(f, kind="stable")
                x, f = x[order], f[order]

            if run.end_iteration():
                return run.result(x, f)

