"""Tests of fosp_utils.moga: engines on problems with known fronts, operators, validation."""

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


def test_trim_population_shares():
    # 60 individuals, 30 kept. Front 1 (45 available) is allowed ceil(0.35*30) = 11;
    # front 2 (5) ceil(30 * 0.8 * 0.2 / (1 - 0.8**3)) = 10 -> only 5, carry 5;
    # front 3 (10) ceil(30 * 0.64 * 0.2 / 0.488) + 5 = 13 -> 10. Sum 26 <= 30, so
    # MATLAB's adjust pass grows front 1 to ceil(11 * 1.1) = 13, then
    # ceil(13 * 1.1) = 15 (sum 30, still <= 30), then ceil(15 * 1.1) = 17
    # (sum 32); the final cut drops the 2 worst of front 3.
    rank = np.array([1] * 45 + [2] * 5 + [3] * 10)
    crowd = np.arange(60, dtype=float)
    keep = moga.trim_population(rank, crowd, 30, 0.35)
    assert len(keep) == 30
    assert [np.count_nonzero(rank[keep] == r) for r in (1, 2, 3)] == [17, 5, 8]
    # the largest crowding distances survive within a front
    assert set(keep[rank[keep] == 1]) == set(range(28, 45))
    assert set(keep[rank[keep] == 3]) == set(range(52, 60))
    # many worse fronts: front 1 stays at the cap
    rank = np.repeat(np.arange(1, 7), 10)
    keep = moga.trim_population(rank, crowd, 30, 0.35)
    assert len(keep) == 30 and np.count_nonzero(rank[keep] == 1) == 10  # fewer than 11 exist
    rank = np.array([1] * 20 + list(np.repeat(np.arange(2, 10), 5)))
    keep = moga.trim_population(rank, crowd, 30, 0.35)
    assert np.count_nonzero(rank[keep] == 1) == 11


def test_children_respect_bounds_and_crossover_box():
    rng = np.random.default_rng(0)
    lo, hi = np.array([0.01, 0.001, 0.01]), np.array([20.0, 2.0, 1.99])
    X = lo + (hi - lo) * rng.random((30, 3))
    X[:5] = lo  # on the bounds: tangent-cone directions must still stay inside
    X[5:10] = hi
    parents = rng.integers(0, 30, size=48)
    kids = moga.crossover_intermediate(X, parents, rng)
    p1, p2 = X[parents[0::2]], X[parents[1::2]]
    assert np.all(kids >= np.minimum(p1, p2)) and np.all(kids <= np.maximum(p1, p2))
    for step in (1.0, 0.25, 1e-3, math.sqrt(np.finfo(float).eps)):
        m = moga.mutate_adaptfeasible(X, np.arange(30), lo, hi, step, rng)
        assert np.all(m >= lo) and np.all(m <= hi)
        assert np.any(m != X)  # some mutation actually happened
    u = moga.mutate_uniform(X, np.arange(30), lo, hi, 0.5, rng)
    assert np.all(u >= lo) and np.all(u <= hi)


@pytest.mark.parametrize("engine", ["gamultiobj", "nsga2"])
def test_every_evaluated_design_is_inside_the_box(engine):
    space = moga.PAPER_SPACE
    res = moga.run(lambda X: np.column_stack([X[:, 0], 1 / X[:, 1] + X[:, 2]]), space,
                   GASettings(engine=engine), seed=1)
    assert np.all(res.X_eval >= space.lo) and np.all(res.X_eval <= space.hi)
    assert res.X_eval.dtype == np.float64  # no complex genes from SBX
    assert len(res.F_eval) == GASettings().n_evaluations
    assert np.array_equal(np.bincount(res.gen_eval), [30] * 21)


def test_ranking_and_crowding_with_unstable_points():
    F = np.array([[1.0, 2.0], [2.0, 1.0], [np.inf, np.inf], [3.0, 3.0], [np.inf, np.inf]])
    X = np.arange(15, dtype=float).reshape(5, 3)
    rank = moga.nondominated_rank(F)
    assert rank.tolist() == [1, 1, 3, 2, 3]  # inf rows below every finite row
    with np.errstate(all="raise"):
        d = moga.crowding_distance(X, F, rank)
    assert not np.isnan(d).any()
    assert np.isinf(d[[0, 1, 3]]).all()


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


# --------------------------------------------------------------------------- independent oracles


def _random_objectives(seed: int, m: int = 40, k: int = 2) -> np.ndarray:
    # Small integers give many ties and duplicates; some rows are unstable (inf),
    # some have a single inf objective.
    rng = np.random.default_rng(seed)
    F = rng.integers(0, 6, size=(m, k)).astype(float)
    F[rng.random(m) < 0.15] = np.inf
    F[rng.random(m) < 0.1, 0] = np.inf
    return F


@pytest.mark.parametrize("seed", range(12))
@pytest.mark.parametrize("k", [2, 3])
def test_nondominated_rank_matches_moocore(seed, k):
    F = _random_objectives(seed, k=k)
    # Dominance depends only on the order of values, so inf may be replaced by
    # the largest double for the oracle. moocore 0.3.2's three-objective sort
    # mis-ranks rows holding inf (a brute-force sort agrees with the package
    # there); with two objectives it takes inf as is, and is tested so.
    G = F if k == 2 else np.where(np.isinf(F), np.finfo(float).max, F)
    assert np.array_equal(moga.nondominated_rank(F), moocore.pareto_rank(G) + 1)
    # keep_weakly: duplicates of a non-dominated point are all non-dominated
    assert np.array_equal(moga.nondominated_mask(F), moocore.is_nondominated(G, keep_weakly=True))


def _deap_crowding(values: np.ndarray) -> np.ndarray:
    from types import SimpleNamespace

    from deap.tools.emo import assignCrowdingDist

    inds = [SimpleNamespace(fitness=SimpleNamespace(values=tuple(v))) for v in values]
    assignCrowdingDist(inds)
    return np.array([i.fitness.crowding_dist for i in inds])


@pytest.mark.parametrize("seed", range(8))
def test_crowding_distance_matches_deap(seed):
    # DEAP normalises each objective by k * (max - min) over the front, MATLAB's
    # distancecrowding (the package) by 1 + max |f|. Per objective, DEAP's
    # one-objective distance gap / range times range / (1 + max|f|) is the
    # package's term; the sum over objectives is the package's distance.
    rng = np.random.default_rng(seed)
    m = 12
    F = np.round(rng.random((m, 2)) * 10, 1)  # rounded: ties included
    X = rng.random((m, 3))
    rank = np.ones(m, dtype=np.int64)  # one front: the measure, not the ranking, under test
    expected = np.zeros(m)
    for col in F.T:
        span = col.max() - col.min()
        term = _deap_crowding(col[:, None])
        finite = np.isfinite(term)
        term[finite] *= span / (1.0 + np.max(np.abs(col)))
        expected += term
    got = moga.crowding_distance(X, F, rank)
    assert np.array_equal(np.isinf(got), np.isinf(expected))
    assert np.allclose(got[np.isfinite(got)], expected[np.isfinite(expected)], rtol=1e-12)


def test_crowding_distance_equals_deap_when_each_objective_spans_zero_to_one():
    # Then DEAP's norm 2 * (1 - 0) equals MATLAB's 1 + max|f| = 2: same numbers.
    rng = np.random.default_rng(7)
    F = rng.random((10, 2))
    F[0] = 0.0, 1.0
    F[1] = 1.0, 0.0
    got = moga.crowding_distance(rng.random((10, 3)), F, np.ones(10, dtype=np.int64))
    assert np.allclose(got, _deap_crowding(F), rtol=1e-12)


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
