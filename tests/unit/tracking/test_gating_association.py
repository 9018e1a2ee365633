"""Chi-square gate and global nearest neighbour."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.spatial.distance import mahalanobis
from scipy.stats import chi2

from uavnav.errors import TrackingError
from uavnav.tracking import ChiSquareGate, GlobalNearestNeighbour
from uavnav.tracking.association import gnn_cost


def test_gate_threshold_is_the_chi_square_quantile() -> None:
    assert ChiSquareGate(0.99, 3).threshold == pytest.approx(chi2.ppf(0.99, 3))
    assert ChiSquareGate(0.999).threshold == pytest.approx(16.266, abs=1e-3)
    with pytest.raises(TrackingError, match="gate_prob"):
        ChiSquareGate(1.0)


@settings(max_examples=50, deadline=None)
@given(st.lists(st.floats(-20, 20), min_size=3, max_size=3), st.floats(0.2, 5.0), st.floats(-0.9, 0.9),
       st.integers(0, 10_000))
def test_gate_distance_is_the_mahalanobis_distance(z, sd, rho, seed) -> None:
    rng = np.random.default_rng(seed)
    s = np.diag([sd**2, 1.0, 2.0])
    s[0, 1] = s[1, 0] = rho * sd
    dets = np.vstack([np.asarray(z), rng.normal(0, 3, (4, 3))])
    d2, logdet = ChiSquareGate(0.9999).distances([(np.zeros(3), s)], dets)
    vi = np.linalg.inv(s)
    for j, zj in enumerate(dets):
        expected = mahalanobis(zj, np.zeros(3), vi) ** 2
        if expected <= chi2.ppf(0.9999, 3):
            assert d2[0, j] == pytest.approx(expected, rel=1e-9, abs=1e-9)
        else:
            assert d2[0, j] == np.inf
    assert logdet[0] == pytest.approx(np.log(np.linalg.det(s)))


def test_gnn_finds_the_global_optimum_where_greedy_fails() -> None:
    # greedy takes (0, 0) = 1 first and must then pay (1, 1) = 10; the optimum is 2 + 2
    cost = np.array([[1.0, 2.0], [2.0, 10.0]])
    assert sorted(GlobalNearestNeighbour().associate(cost)) == [(0, 1), (1, 0)]


def test_gnn_never_returns_a_gated_out_pair() -> None:
    cost = np.array([[np.inf, 3.0, np.inf], [np.inf, 1.0, np.inf]])
    pairs = GlobalNearestNeighbour().associate(cost)
    assert pairs == [(1, 1)]
    assert GlobalNearestNeighbour().associate(np.full((2, 2), np.inf)) == []
    assert GlobalNearestNeighbour().associate(np.zeros((0, 3))) == []


def test_gnn_cost_penalises_a_wide_covariance() -> None:
    # same d², but track 1's gate is wider: the detection goes to the sharper track 0
    d2 = np.array([[4.0], [4.0]])
    cost = gnn_cost(d2, np.array([np.log(1.0), np.log(1000.0)]))
    assert GlobalNearestNeighbour().associate(cost) == [(0, 0)]
