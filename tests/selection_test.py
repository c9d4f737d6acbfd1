"""Tests of fosp_utils.selection, against hand-made cases and a brute-force loop."""

from __future__ import annotations

import math

import numpy as np
import pytest

from fosp_utils.selection import best_itae_under_budget, best_under_budget, design_under_budget


def _brute(itae, energy, budget):
    # the obviously correct reference: scan every row, keep the first strict improvement
    best = None
    for i, (a, b) in enumerate(zip(itae, energy, strict=True)):
        if math.isfinite(a) and math.isfinite(b) and b <= budget:
            if best is None or a < itae[best]:
                best = i
    return best


def test_hand_cases():
    itae = [5.0, 1.0, 3.0, 2.0]
    energy = [1.0, 9.0, 4.0, 6.0]
    assert best_under_budget(itae, energy, 0.5) is None
    assert best_under_budget(itae, energy, 1.0) == 0          # budget is inclusive
    assert best_under_budget(itae, energy, 5.0) == 2
    assert best_under_budget(itae, energy, 6.0) == 3
    assert best_under_budget(itae, energy, math.inf) == 1
    assert best_itae_under_budget(itae, energy, 6.0) == 2.0
    assert best_itae_under_budget(itae, energy, 0.5) is None


def test_unstable_and_nan_rows_are_never_picked():
    itae = [math.inf, math.nan, 4.0, 0.5]
    energy = [math.inf, 1.0, 2.0, math.nan]
    assert best_under_budget(itae, energy, math.inf) == 2
    assert best_under_budget([math.inf], [math.inf], math.inf) is None


def test_ties_go_to_the_first_row():
    assert best_under_budget([2.0, 1.0, 1.0], [1.0, 2.0, 1.5], 10.0) == 1


def test_agrees_with_brute_force():
    rng = np.random.default_rng(7)
    for _ in range(200):
        m = int(rng.integers(1, 30))
        itae = rng.choice([1.0, 2.0, 3.0, 4.0, math.inf], m)   # ties and unstable rows
        energy = np.where(np.isinf(itae), math.inf, rng.uniform(0, 10, m))
        budget = float(rng.uniform(-1, 11))
        assert best_under_budget(itae, energy, budget) == _brute(list(itae), list(energy), budget)


def test_design_under_budget_by_chi():
    table = {"kp": [1.0, 2.0, 3.0, 4.0], "ki": [0.1, 0.2, 0.3, 0.4],
             "lam": [0.5, 0.6, 0.7, 0.8], "chi": [0.2, 0.2, 1.0, 1.0],
             "itae": [10.0, 5.0, 1.0, 8.0], "energy": [1.0, 3.0, 9.0, 2.0]}
    assert design_under_budget(table, 2.0, chi=0.2) == (1.0, 0.1, 0.5, 0.2)
    assert design_under_budget(table, 5.0, chi=0.2) == (2.0, 0.2, 0.6, 0.2)
    assert design_under_budget(table, 5.0, chi=1.0) == (4.0, 0.4, 0.8, 1.0)
    assert design_under_budget(table, 9.0) == (3.0, 0.3, 0.7, 1.0)
    with pytest.raises(ValueError, match="budget"):
        design_under_budget(table, 1.5, chi=1.0)
    with pytest.raises(ValueError, match="chi"):
        design_under_budget(table, 5.0, chi=0.6)
    with pytest.raises(ValueError, match="energy"):
        design_under_budget({k: v for k, v in table.items() if k != "energy"}, 5.0)


def test_bad_input():
    with pytest.raises(ValueError, match="equal length"):
        best_under_budget([1.0, 2.0], [1.0], 1.0)
    with pytest.raises(ValueError, match="budget"):
        best_under_budget([1.0], [1.0], math.nan)
