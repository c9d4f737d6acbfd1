"""Tests of fosp_utils.pareto: trimming by hand, ranking against moocore, crowding against DEAP."""

from __future__ import annotations

import moocore
import numpy as np
import pytest

from fosp_utils import pareto


def test_trim_population_shares():
    # 60 individuals, 30 kept. Front 1 (45 available) is allowed ceil(0.35*30) = 11;
    # front 2 (5) ceil(30 * 0.8 * 0.2 / (1 - 0.8**3)) = 10 -> only 5, carry 5;
    # front 3 (10) ceil(30 * 0.64 * 0.2 / 0.488) + 5 = 13 -> 10. Sum 26 <= 30, so
    # MATLAB's adjust pass grows front 1 to ceil(11 * 1.1) = 13, then
    # ceil(13 * 1.1) = 15 (sum 30, still <= 30), then ceil(15 * 1.1) = 17
    # (sum 32); the final cut drops the 2 worst of front 3.
    rank = np.array([1] * 45 + [2] * 5 + [3] * 10)
    crowd = np.arange(60, dtype=float)
    keep = pareto.trim_population(rank, crowd, 30, 0.35)
    assert len(keep) == 30
    assert [np.count_nonzero(rank[keep] == r) for r in (1, 2, 3)] == [17, 5, 8]
    # the largest crowding distances survive within a front
    assert set(keep[rank[keep] == 1]) == set(range(28, 45))
    assert set(keep[rank[keep] == 3]) == set(range(52, 60))
    # many worse fronts: front 1 stays at the cap
    rank = np.repeat(np.arange(1, 7), 10)
    keep = pareto.trim_population(rank, crowd, 30, 0.35)
    assert len(keep) == 30 and np.count_nonzero(rank[keep] == 1) == 10  # fewer than 11 exist
    rank = np.array([1] * 20 + list(np.repeat(np.arange(2, 10), 5)))
    keep = pareto.trim_population(rank, crowd, 30, 0.35)
    assert np.count_nonzero(rank[keep] == 1) == 11


def test_ranking_and_crowding_with_unstable_points():
    F = np.array([[1.0, 2.0], [2.0, 1.0], [np.inf, np.inf], [3.0, 3.0], [np.inf, np.inf]])
    X = np.arange(15, dtype=float).reshape(5, 3)
    rank = pareto.nondominated_rank(F)
    assert rank.tolist() == [1, 1, 3, 2, 3]  # inf rows below every finite row
    with np.errstate(all="raise"):
        d = pareto.crowding_distance(X, F, rank)
    assert not np.isnan(d).any()
    assert np.isinf(d[[0, 1, 3]]).all()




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
    assert np.array_equal(pareto.nondominated_rank(F), moocore.pareto_rank(G) + 1)
    # keep_weakly: duplicates of a non-dominated point are all non-dominated
    assert np.array_equal(pareto.nondominated_mask(F), moocore.is_nondominated(G, keep_weakly=True))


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
    got = pareto.crowding_distance(X, F, rank)
    assert np.array_equal(np.isinf(got), np.isinf(expected))
    assert np.allclose(got[np.isfinite(got)], expected[np.isfinite(expected)], rtol=1e-12)


def test_crowding_distance_equals_deap_when_each_objective_spans_zero_to_one():
    # Then DEAP's norm 2 * (1 - 0) equals MATLAB's 1 + max|f| = 2: same numbers.
    rng = np.random.default_rng(7)
    F = rng.random((10, 2))
    F[0] = 0.0, 1.0
    F[1] = 1.0, 0.0
    got = pareto.crowding_distance(rng.random((10, 3)), F, np.ones(10, dtype=np.int64))
    assert np.allclose(got, _deap_crowding(F), rtol=1e-12)


@pytest.mark.parametrize("seed", range(40))
def test_two_objective_mask_equals_the_definition_with_ties_and_inf(seed):
    # The O(m log m) path against a double loop over the definition of dominance.
    rng = np.random.default_rng(seed)
    m = int(rng.integers(1, 60))
    F = rng.integers(0, 6, size=(m, 2)).astype(float)  # many ties
    F[rng.random(m) < 0.2] = np.inf  # unstable designs
    F[rng.random(m) < 0.1, 1] = np.inf
    ref = [not any(all(F[j] <= F[i]) and any(F[j] < F[i]) for j in range(m)) for i in range(m)]
    assert pareto.nondominated_mask(F).tolist() == ref
