"""IWO's and BBO's rules against the equations in their docstrings."""

from __future__ import annotations

import math

import numpy as np
import pytest

from tests.contract.problems import Recorder, sphere
from uavnav.planning.optim import BBO, IWO


def test_iwo_seed_counts_are_linear_in_fitness() -> None:
    iwo = IWO(seeds_min=1, seeds_max=5)
    np.testing.assert_array_equal(iwo.seed_counts(np.array([0.0, 1.0, 2.0, 3.0, 4.0])), [5, 4, 3, 2, 1])
    np.testing.assert_array_equal(iwo.seed_counts(np.array([2.0, 2.0])), [5, 5])  # all equal: all best
    np.testing.assert_array_equal(iwo.seed_counts(np.array([0.0, np.inf, 1.0])), [5, 1, 1])


def test_iwo_sigma_follows_the_nonlinear_schedule() -> None:
    iwo = IWO(sigma_initial=0.3, sigma_final=0.01, modulation=3.0)
    assert iwo.sigma(0.0) == pytest.approx(0.3)
    assert iwo.sigma(1.0) == pytest.approx(0.01)
    assert iwo.sigma(0.5) == pytest.approx(0.5**3 * 0.29 + 0.01)


def test_iwo_seeds_spread_by_sigma_around_their_parents_and_colony_is_capped() -> None:
    bounds = np.tile([-100.0, 100.0], (3, 1))
    rec = Recorder(sphere, bounds)
    x0 = np.zeros((1, 3))
    iwo = IWO(popsize=1, max_popsize=3, seeds_min=0, seeds_max=4000, sigma_initial=0.01, sigma_final=0.01)
    res = iwo.minimize(rec, bounds, rng=np.random.default_rng(0), max_evals=4001, x0=x0)
    seeds = rec.calls[1]
    assert seeds.shape == (4000, 3)
    np.testing.assert_allclose(seeds.std(axis=0), 0.01 * 200.0, rtol=0.05)  # σ · range width
    assert res.population.shape == (3, 3)  # competitive exclusion to p_max


def test_bbo_rates_are_linear_in_rank_and_mutation_spares_middling_habitats() -> None:
    lam, mu, mut = BBO(popsize=10, mutation_max=0.1).rates()
    np.testing.assert_allclose(mu, np.arange(9, -1, -1) / 10)  # best emigrates most
    np.testing.assert_allclose(lam, np.arange(10) / 9)  # rescaled to [0, 1]: best never immigrates
    # m = m_max·(1 − P_k/max P_k) with P_k ∝ C(P, k) and k = P − rank = 9..0
    pk = np.array([math.comb(10, k) for k in range(9, -1, -1)], dtype=float)
    np.testing.assert_allclose(mut, 0.1 * (1.0 - pk / pk.max()))
    assert mut.argmin() == 4 and mut[-1] > mut[0] > mut[2]


def test_bbo_migration_copies_features_from_emigrating_habitats() -> None:
    # No mutation: every feature of every new habitat is a feature of some old habitat, same column.
    bounds = np.tile([0.0, 1.0], (4, 1))
    rec = Recorder(sphere, bounds)
    BBO(popsize=20, mutation_max=0.0).minimize(rec, bounds, rng=np.random.default_rng(3), max_evals=40)
    old, new = rec.calls
    for d in range(4):
        assert set(new[:, d]) <= set(old[:, d])
    assert not np.array_equal(np.sort(new, axis=0), np.sort(old, axis=0))


def test_bbo_keeps_its_elites() -> None:
    bounds = np.tile([-5.0, 5.0], (3, 1))
    best = []
    BBO(popsize=10, elites=2).minimize(sphere, bounds, rng=np.random.default_rng(1), max_evals=500,
                                       callback=lambda s: best.append(s.best_f))
    assert best == sorted(best, reverse=True)
