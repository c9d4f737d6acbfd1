"""Tests of fosp_utils.moga: engines on problems with known fronts, settings, validation."""

from __future__ import annotations

import math

import moocore
import numpy as np
import pytest

from fosp_utils import moga
from fosp_utils.moga import DesignSpace, GASettings

SCHAFFER_SPACE = DesignSpace(("x",), (-5.0,), (5.0,))
ZDT_SPACE = DesignSpace(("a", "b", "c"), (0.0, 0.0, 0.0), (1.0, 1.0, 1.0))


def schaffer(X):
    """Schaffer N.1: front x in [0, 2], f2 = (sqrt(f1) - 2)**2, f1 in [0, 4]."""
    x = X[:, 0]
    return np.column_stack([x**2, (x - 2.0) ** 2])


def zdt1(X):
    """ZDT1: front f2 = 1 - sqrt(f1), f1 in [0, 1], at all other genes = 0."""
    f1 = X[:, 0]
    g = 1.0 + 9.0 * X[:, 1:].mean(axis=1)
    return np.column_stack([f1, g * (1.0 - np.sqrt(f1 / g))])


def optimal_hv_schaffer(r1: float, r2: float) -> float:
    # Area between the front and the reference point (r1, r2 >= 4):
    # integral_0^4 (r2 - (2 - sqrt a)^2) da + (r1 - 4) r2, and the integral of
    # (2 - sqrt a)^2 over [0, 4] is 16 - 64/3 + 8 = 8/3.
    return 4.0 * r2 - 8.0 / 3.0 + (r1 - 4.0) * r2


def optimal_hv_zdt1(r1: float, r2: float) -> float:
    # integral_0^1 (r2 - 1 + sqrt a) da + (r1 - 1) r2, for r1, r2 >= 1.
    return r2 - 1.0 + 2.0 / 3.0 + (r1 - 1.0) * r2


def test_optimal_hv_formulas_against_a_dense_front():
    x = np.linspace(0.0, 2.0, 20001)
    hv = moocore.hypervolume(schaffer(x[:, None]), ref=[4.4, 4.4])
    assert hv == pytest.approx(optimal_hv_schaffer(4.4, 4.4), rel=1e-3)
    a = np.linspace(0.0, 1.0, 20001)
    hv = moocore.hypervolume(np.column_stack([a, 1 - np.sqrt(a)]), ref=[1.1, 1.1])
    assert hv == pytest.approx(optimal_hv_zdt1(1.1, 1.1), rel=1e-3)


@pytest.mark.parametrize(
    ("engine", "fraction"),
    # gamultiobj returns ~11 points (an 11-point set can reach at most 97.0%
    # of the continuous optimum here); NSGA-II returns all 30.
    [("gamultiobj", 0.85), ("nsga2", 0.95)],
)
def test_paper_settings_reach_schaffer_front(engine, fraction):
    opt = optimal_hv_schaffer(4.4, 4.4)
    for seed in range(3):
        res = moga.run(schaffer, SCHAFFER_SPACE, GASettings(engine=engine), seed=seed)
        assert moocore.hypervolume(res.front_F, ref=[4.4, 4.4]) >= fraction * opt
        # the archive keeps every non-dominated point seen, so it can only be better
        assert moocore.hypervolume(res.archive_F, ref=[4.4, 4.4]) >= moocore.hypervolume(
            res.front_F, ref=[4.4, 4.4]) - 1e-12


@pytest.mark.parametrize(("engine", "fraction"), [("gamultiobj", 0.8), ("nsga2", 0.95)])
def test_zdt1_three_variables(engine, fraction):
    # 100 generations: gamultiobj's absolute-unit mutation steps are coarse on
    # a unit box, so it needs far longer than NSGA-II (archive HV 0.84-0.96
    # of the optimum over seeds 0-7, against 0.97-0.98).
    opt = optimal_hv_zdt1(1.1, 1.1)
    for seed in range(1):
        res = moga.run(zdt1, ZDT_SPACE, GASettings(engine=engine, generations=100), seed=seed)
        assert moocore.hypervolume(res.archive_F, ref=[1.1, 1.1]) >= fraction * opt


@pytest.mark.parametrize("pop", [20, 30, 40])
def test_front1_is_capped_at_pareto_fraction(pop):
    s = GASettings(pop_size=pop, generations=15)
    res = moga.run(schaffer, SCHAFFER_SPACE, s, seed=3)
    cap = math.ceil(0.35 * pop)
    sizes = np.array([h.front1_size for h in res.history[1:]])
    # On Schaffer front 1 of parents + children holds far more than the cap,
    # so trimming holds it there; MATLAB lets it grow past the cap (by ~10%
    # steps) only when the worse fronts cannot fill the population.
    assert np.median(sizes) == cap, sizes
    assert sizes.max() <= math.ceil(math.ceil(cap * 1.1) * 1.1), sizes
    assert len(res.front_F) == sizes[-1]


@pytest.mark.parametrize("engine", ["gamultiobj", "nsga2"])
def test_every_evaluated_design_is_inside_the_box(engine):
    space = moga.PAPER_SPACE
    res = moga.run(lambda X: np.column_stack([X[:, 0], 1 / X[:, 1] + X[:, 2]]), space,
                   GASettings(engine=engine), seed=1)
    assert np.all(res.X_eval >= space.lo) and np.all(res.X_eval <= space.hi)
    assert res.X_eval.dtype == np.float64  # no complex genes from SBX
    assert len(res.F_eval) == GASettings().n_evaluations
    assert np.array_equal(np.bincount(res.gen_eval), [30] * 21)


@pytest.mark.parametrize("engine", ["gamultiobj", "nsga2"])
def test_unstable_designs_are_dominated_and_never_nan(engine):
    def half_unstable(X):
        F = schaffer(X)
        F[X[:, 0] > 1.0] = np.inf  # half of the front is "unstable"
        F[X[:, 0] < -4.0, 1] = np.nan  # a NaN objective counts as unstable too
        return F

    res = moga.run(half_unstable, SCHAFFER_SPACE, GASettings(engine=engine), seed=2)
    assert np.isfinite(res.front_F).all()
    assert not np.isnan(res.F_eval).any() and not np.isnan(res.crowding).any()
    assert (res.front_X[:, 0] <= 1.0).all()
    unstable = ~np.isfinite(res.F).all(axis=1)
    if unstable.any():
        assert res.rank[unstable].min() > res.rank[~unstable].max() - 1


def test_all_unstable_population_does_not_break():
    res = moga.run(lambda X: np.full((len(X), 2), np.inf), SCHAFFER_SPACE,
                   GASettings(generations=3), seed=0)
    assert res.archive_F.shape == (0, 2)
    assert (res.rank == 1).all() and not np.isnan(res.crowding).any()


@pytest.mark.parametrize("engine", ["gamultiobj", "nsga2"])
def test_same_seed_same_run_different_seed_different_run(engine):
    s = GASettings(engine=engine, generations=5)
    a = moga.run(schaffer, SCHAFFER_SPACE, s, seed=7)
    b = moga.run(schaffer, SCHAFFER_SPACE, s, seed=7)
    c = moga.run(schaffer, SCHAFFER_SPACE, s, seed=8)
    assert np.array_equal(a.X_eval, b.X_eval) and np.array_equal(a.F_eval, b.F_eval)
    assert not np.array_equal(a.X_eval, c.X_eval)


def test_objective_gets_one_batch_per_generation():
    calls = []

    def f(X):
        calls.append(X.shape)
        return schaffer(X)

    moga.run(f, SCHAFFER_SPACE, GASettings(generations=4), seed=0)
    assert calls == [(30, 1)] * 5


def test_objective_of_wrong_shape_is_rejected():
    with pytest.raises(ValueError, match=r"shape \(30, 2\)"):
        moga.run(lambda X: X, SCHAFFER_SPACE, GASettings(generations=1))


@pytest.mark.parametrize(
    ("kwargs", "name"),
    [
        ({"pop_size": 3}, "pop_size"),
        ({"pop_size": 30.0}, "pop_size"),
        ({"generations": -1}, "generations"),
        ({"engine": "ga"}, "engine"),
        ({"mutation": "gaussian"}, "mutation"),
        ({"crossover_fraction": 1.5}, "crossover_fraction"),
        ({"pareto_fraction": 0.0}, "pareto_fraction"),
    ],
)
def test_bad_settings_name_the_parameter(kwargs, name):
    with pytest.raises(ValueError, match=name):
        GASettings(**kwargs)


def test_bad_bounds_name_the_variable():
    with pytest.raises(ValueError, match="bounds of ki are reversed"):
        DesignSpace(("kp", "ki"), (0.1, 2.0), (1.0, 0.001))
    with pytest.raises(ValueError, match="bounds of kp must be finite"):
        DesignSpace(("kp",), (0.0,), (math.inf,))
    with pytest.raises(ValueError, match="equal length"):
        DesignSpace(("kp", "ki"), (0.0,), (1.0,))


def test_paper_space_is_inside_the_valid_domain():
    s = moga.PAPER_SPACE
    assert s.names == ("kp", "ki", "lam")
    assert s.lower[2] > 0.0 and s.upper[2] < 2.0  # lam in the open interval (0, 2)
    assert all(lo > 0 for lo in s.lower)  # kp, ki > 0 as Design requires


def test_nsga2_stream_is_private_to_the_run():
    """Another thread drawing from the global `random` (as a dask worker's event
    loop may) must not shift an nsga2 run; the run must not touch the global state."""
    import random

    def schaffer(X):
        return np.column_stack([X[:, 0] ** 2, (X[:, 0] - 2) ** 2])

    def noisy(X):
        for _ in range(7):  # draws interleaved with the run's, like a foreign thread
            random.random()
        return schaffer(X)

    space = moga.DesignSpace(("x",), (-5.0,), (5.0,))
    s = moga.GASettings(engine="nsga2", pop_size=12, generations=5)
    random.seed(1234)
    before = random.getstate()
    clean = moga.run(schaffer, space, s, seed=3)
    assert random.getstate() == before
    shifted = moga.run(noisy, space, s, seed=3)
    np.testing.assert_array_equal(clean.X_eval, shifted.X_eval)
    np.testing.assert_array_equal(clean.F_eval, shifted.F_eval)
