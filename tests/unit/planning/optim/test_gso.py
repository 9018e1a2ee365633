"""GSO's rules, one at a time, against the equations in its docstring."""

from __future__ import annotations

import numpy as np

from tests.contract.problems import Recorder, sphere
from uavnav.planning.optim.gso import (
    GSO,
    choose_neighbours,
    luciferin_update,
    neighbour_weights,
    range_update,
)


def test_luciferin_decays_and_grows_with_minus_f() -> None:
    lum = luciferin_update(np.array([5.0, 5.0, 5.0]), np.array([1.0, 2.0, np.inf]), rho=0.4, gamma=0.6)
    # (1 - 0.4)*5 + 0.6*(-f); the inf stands in as the worst finite value (2.0)
    np.testing.assert_allclose(lum, [3.0 - 0.6, 3.0 - 1.2, 3.0 - 1.2])


def test_neighbours_are_closer_than_the_range_and_brighter() -> None:
    u = np.array([[0.0, 0.0], [0.1, 0.0], [0.0, 0.5], [0.05, 0.05]])
    lum = np.array([1.0, 2.0, 9.0, 0.5])
    nbr, w = neighbour_weights(u, lum, r_d=np.array([0.2, 0.2, 0.2, 1.0]))
    expected = np.array([
        [False, True, False, False],  # 2 is brighter but too far; 3 is near but dimmer
        [False, False, False, False],
        [False, False, False, False],  # the brightest has no neighbour
        [True, True, True, False],  # wide range: everyone brighter
    ])
    np.testing.assert_array_equal(nbr, expected)
    np.testing.assert_allclose(w[3], [0.5, 1.5, 8.5, 0.0])


def test_choice_frequencies_follow_p_ij() -> None:
    w = np.tile([0.0, 1.0, 3.0, 0.0, 6.0], (20000, 1))
    j, has = choose_neighbours(w, np.random.default_rng(0))
    assert has.all()
    freq = np.bincount(j, minlength=5) / j.size
    np.testing.assert_allclose(freq, [0.0, 0.1, 0.3, 0.0, 0.6], atol=0.015)
    _, none = choose_neighbours(np.zeros((3, 4)), np.random.default_rng(0))
    assert not none.any()


def test_range_update_is_clamped_to_zero_and_r_s() -> None:
    r = range_update(np.array([0.1, 0.5, 0.95]), np.array([20, 5, 0]), r_s=1.0, beta=0.08, n_t=5)
    np.testing.assert_allclose(r, [0.0, 0.5, 1.0])


def test_canonical_gso_moves_a_fixed_step_toward_brighter_neighbours() -> None:
    bounds = np.array([[-3.0, 3.0], [-3.0, 3.0]])
    gso = GSO.canonical(popsize=10)
    rec = Recorder(sphere, bounds)
    x0 = np.random.default_rng(1).uniform(-2.5, 2.5, (10, 2))
    gso.minimize(rec, bounds, rng=np.random.default_rng(2), max_evals=10 + 9, x0=x0,
                 callback=lambda s: s.nit == 1)
    moved = rec.calls[1]
    # Every moved glowworm is exactly s = 0.03 of the range width (6 · 0.03 = 0.18) from where it was,
    # and the brightest (lowest f) one stays put (it has no brighter neighbour).
    dist = np.linalg.norm(moved[:, None, :] - x0[None, :, :], axis=2)
    assert np.isclose(dist, 0.18, rtol=1e-9, atol=0.0).any(axis=1).all()
    assert moved.shape[0] <= 9
    assert not np.any(np.all(np.isclose(moved, x0[np.argmin(sphere(x0))]), axis=1))


def test_canonical_gso_stops_when_no_glowworm_can_move() -> None:
    # Two glowworms far apart with tiny ranges: neither has a neighbour, so nothing can happen.
    gso = GSO.canonical(popsize=2, sensor_range=1e-6)
    bounds = np.array([[0.0, 1.0]])
    res = gso.minimize(sphere, bounds, rng=np.random.default_rng(0), max_evals=100,
                       x0=np.array([[0.0], [1.0]]))
    assert res.nfev == 2 and res.message.startswith("converged")
