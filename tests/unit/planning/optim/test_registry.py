"""The optimizer registry and the input checks every optimizer shares."""

from __future__ import annotations

import numpy as np
import pytest

from uavnav.errors import PlanningError
from uavnav.planning.optim import GSO, OPTIMIZERS, Optimizer, make_optimizer


def test_registry_builds_each_optimizer_with_checked_parameters() -> None:
    for name in OPTIMIZERS:
        opt = make_optimizer(name, popsize=12)
        assert isinstance(opt, Optimizer) and opt.name == name and opt.popsize == 12
    assert make_optimizer("gso", rho=0.3) == GSO(rho=0.3)


def test_unknown_name_is_named_in_the_error() -> None:
    with pytest.raises(PlanningError, match=r"unknown optimizer 'pso'.*gso"):
        make_optimizer("pso")


def test_unknown_parameters_are_named_in_the_error() -> None:
    with pytest.raises(PlanningError, match=r"no parameter\(s\) stepsize, zeta"):
        make_optimizer("gso", zeta=1, stepsize=0.1)


def test_invalid_parameter_value_is_named() -> None:
    with pytest.raises(PlanningError, match=r"rho=1\.5"):
        make_optimizer("gso", rho=1.5)


@pytest.mark.parametrize("name", sorted(OPTIMIZERS))
@pytest.mark.parametrize(
    ("bounds", "kw", "match"),
    [
        (np.array([0.0, 1.0]), {}, r"bounds has shape \(2,\)"),
        (np.array([[1.0, 0.0]]), {}, "low > high"),
        (np.array([[0.0, np.inf]]), {}, "NaN or infinite"),
        (np.array([[0.0, 1.0]]), {"max_evals": 0}, "max_evals is 0"),
        (np.array([[0.0, 1.0]]), {"x0": np.zeros((3, 2))}, r"x0 has shape \(3, 2\)"),
    ],
)
def test_bad_input_raises_planning_error(name: str, bounds, kw, match: str) -> None:
    kw = {"max_evals": 10, **kw}
    with pytest.raises(PlanningError, match=match):
        make_optimizer(name).minimize(lambda x: x[:, 0], bounds, rng=np.random.default_rng(0), **kw)


@pytest.mark.parametrize("name", sorted(OPTIMIZERS))
def test_objective_of_the_wrong_shape_is_reported(name: str) -> None:
    with pytest.raises(PlanningError, match=r"objective returned shape \(1,\)"):
        make_optimizer(name).minimize(lambda x: np.zeros(1), np.array([[0.0, 1.0]]),
                                      rng=np.random.default_rng(0), max_evals=10)


@pytest.mark.parametrize("name", sorted(OPTIMIZERS))
def test_nan_values_never_win(name: str) -> None:
    def f(x: np.ndarray) -> np.ndarray:
        return np.where(x[:, 0] < 0.5, np.nan, x[:, 0])

    res = make_optimizer(name).minimize(f, np.array([[0.0, 1.0]]), rng=np.random.default_rng(0),
                                        max_evals=200)
    assert res.x[0] >= 0.5 and np.isfinite(res.fun)
