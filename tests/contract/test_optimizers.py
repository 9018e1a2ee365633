"""The optimizer contract: every optimizer in ``OPTIMIZER_FACTORIES`` (conftest) must pass all of it."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from tests.contract.problems import Recorder, beats_random_search, rastrigin, sphere
from uavnav.planning.optim import IterState, OptimizeResult, RandomSearch

# Asymmetric bounds of different widths, one coordinate fixed (low == high), and the sphere's minimum
# (the origin) outside the box for coordinate 0, so the optimizer is pushed against a bound.
BOUNDS = np.array([[1.0, 4.0], [-2.0, 3.0], [-0.5, 0.5], [0.25, 0.25], [-10.0, 7.0]])


def _run(make, seed: int, max_evals: int = 600, f=sphere, bounds=BOUNDS, **kw) -> tuple[OptimizeResult,
                                                                                           Recorder]:
    rec = Recorder(f, bounds)
    res = make().minimize(rec, bounds, rng=np.random.default_rng(seed), max_evals=max_evals, **kw)
    return res, rec


def test_same_seed_gives_the_same_run(make_opt) -> None:
    a, rec_a = _run(make_opt, 7)
    b, rec_b = _run(make_opt, 7)
    assert a.fun == b.fun and a.nfev == b.nfev and a.nit == b.nit
    np.testing.assert_array_equal(a.x, b.x)
    assert len(rec_a.calls) == len(rec_b.calls)
    for ca, cb in zip(rec_a.calls, rec_b.calls, strict=True):
        np.testing.assert_array_equal(ca, cb)


def test_different_seeds_give_different_runs(make_opt) -> None:
    a, rec_a = _run(make_opt, 1)
    b, rec_b = _run(make_opt, 2)
    assert not np.array_equal(rec_a.calls[0], rec_b.calls[0])
    assert not np.array_equal(a.x, b.x)


def test_every_evaluated_point_is_inside_the_bounds(make_opt) -> None:
    # The Recorder asserts on every row; also check the reported best point and final population.
    res, rec = _run(make_opt, 3, max_evals=3000)
    assert rec.rows == res.nfev
    assert np.all(res.x >= BOUNDS[:, 0]) and np.all(res.x <= BOUNDS[:, 1])
    assert res.x[3] == 0.25
    # Pushed against the bound by the objective: coordinate 0 ends near its lower bound 1.0.
    assert res.x[0] < 1.5


@pytest.mark.parametrize("max_evals", [1, 7, 1037])
def test_evaluation_count_is_exact_and_within_the_budget(make_opt, max_evals: int) -> None:
    res, rec = _run(make_opt, 4, max_evals=max_evals)
    assert res.nfev == rec.rows == max_evals
    assert res.success and np.isfinite(res.fun)
    assert res.elapsed_s >= 0.0
    assert res.fun == pytest.approx(float(np.min(np.concatenate([sphere(c) for c in rec.calls]))))


def test_result_is_the_best_point_ever_evaluated(make_opt) -> None:
    res, rec = _run(make_opt, 5, max_evals=800, f=rastrigin)
    every = np.vstack(rec.calls)
    values = rastrigin(every)
    assert res.fun == values.min()
    np.testing.assert_array_equal(res.x, every[np.argmin(values)])


def test_callback_stops_the_run_at_the_asked_iteration(make_opt) -> None:
    seen: list[IterState] = []

    def stop_at_3(state: IterState) -> bool:
        seen.append(state)
        return state.nit == 3

    res, rec = _run(make_opt, 6, max_evals=100_000, callback=stop_at_3)
    assert [s.nit for s in seen] == [1, 2, 3]
    assert res.nit == 3 and res.message == "stopped by callback"
    assert res.nfev == rec.rows == seen[-1].nfev < 100_000
    assert seen[-1].best_f == res.fun
    best = [s.best_f for s in seen]
    assert best == sorted(best, reverse=True)  # best-so-far never gets worse


def test_callback_returning_none_does_not_stop(make_opt) -> None:
    calls = []
    res, _ = _run(make_opt, 6, max_evals=500, callback=lambda s: calls.append(s.nit))
    assert res.nfev == 500 and res.nit == len(calls) >= 1


def test_initial_population_is_used_first(make_opt) -> None:
    x0 = np.array([[2.0, 1.0, 0.1, 0.25, -3.0], [3.0, -1.0, -0.2, 0.25, 5.0]])
    _, rec = _run(make_opt, 8, x0=x0)
    np.testing.assert_array_equal(rec.calls[0][:2], x0)


def test_initial_population_larger_than_the_population_is_truncated(make_opt) -> None:
    rng = np.random.default_rng(0)
    x0 = BOUNDS[:, 0] + rng.random((500, BOUNDS.shape[0])) * (BOUNDS[:, 1] - BOUNDS[:, 0])
    _, rec = _run(make_opt, 8, x0=x0)
    first = rec.calls[0]
    assert first.shape[0] < 500
    np.testing.assert_array_equal(first, x0[: first.shape[0]])


def test_initial_population_with_the_optimum_is_at_least_as_good(make_opt) -> None:
    opt = np.array([[1.0, 0.0, 0.0, 0.25, 0.0]])  # the minimum of sphere inside BOUNDS
    res, _ = _run(make_opt, 9, max_evals=300, f=rastrigin, x0=opt)
    assert res.fun <= float(rastrigin(opt)[0])


@pytest.mark.parametrize(("problem", "dim"), [("sphere", 5), ("sphere", 10), ("rastrigin", 5),
                                              ("rastrigin", 10)])
def test_beats_random_search_at_equal_budget(make_opt, problem: str, dim: int) -> None:
    ok, opt, base = beats_random_search(make_opt, problem, dim, max_evals=1000 * dim)
    assert ok, f"median best {opt:.4g} vs random search {base:.4g}"


class _Maximiser:
    """A deliberately broken optimizer: the wrapped one pointed the wrong way (it maximises)."""

    def __init__(self, inner) -> None:
        self.inner = inner
        self.name = "broken-" + inner.name

    def minimize(self, objective, bounds, **kw) -> OptimizeResult:
        return self.inner.minimize(lambda x: -objective(x), bounds, **kw)


@pytest.mark.parametrize("problem", ["sphere", "rastrigin"])
def test_the_random_search_judge_rejects_broken_optimizers(make_opt, problem: str) -> None:
    assert not beats_random_search(lambda: _Maximiser(make_opt()), problem, 5, max_evals=1500)[0]
    assert not beats_random_search(RandomSearch, problem, 5, max_evals=1500)[0]


@st.composite
def _problems(draw):
    dim = draw(st.integers(1, 6))
    low = np.array(draw(st.lists(st.floats(-1e3, 1e3), min_size=dim, max_size=dim)))
    width = np.array(draw(st.lists(st.floats(0.0, 1e3), min_size=dim, max_size=dim)))
    bounds = np.column_stack([low, low + width])
    n0 = draw(st.integers(0, 70))
    seed = draw(st.integers(0, 2**32 - 1))
    x0 = None
    if n0:
        x0 = bounds[:, 0] + np.random.default_rng(seed).random((n0, dim)) * width
        x0 = np.clip(x0, bounds[:, 0], bounds[:, 1])
    return bounds, x0, draw(st.integers(1, 400)), seed


@settings(max_examples=15, deadline=None)
@given(problem=_problems())
def test_property_budget_bounds_and_x0_on_random_problems(make_opt, problem) -> None:
    bounds, x0, max_evals, seed = problem
    rec = Recorder(lambda x: np.sum(np.sin(x) + 1e-3 * x * x, axis=1), bounds)  # asserts bounds
    res = make_opt().minimize(rec, bounds, rng=np.random.default_rng(seed), max_evals=max_evals, x0=x0)
    assert res.nfev == rec.rows == max_evals
    if x0 is not None:
        first = rec.calls[0]
        k = min(first.shape[0], x0.shape[0])
        np.testing.assert_array_equal(first[:k], x0[:k])
    assert np.all((res.x >= bounds[:, 0]) & (res.x <= bounds[:, 1]))


def test_initial_population_outside_the_bounds_is_clipped_into_them(make_opt) -> None:
    x0 = np.array([[9.0, -9.0, 0.0, 0.0, 0.0]])
    _, rec = _run(make_opt, 10, x0=x0)
    np.testing.assert_array_equal(rec.calls[0][0], [4.0, -2.0, 0.0, 0.25, 0.0])


def test_an_objective_that_is_infinite_everywhere_is_not_a_success(make_opt) -> None:
    res, rec = _run(make_opt, 11, max_evals=200, f=lambda x: np.full(x.shape[0], np.inf))
    assert not res.success and res.fun == np.inf and res.nfev == rec.rows == 200
    assert np.all((res.x >= BOUNDS[:, 0]) & (res.x <= BOUNDS[:, 1]))
