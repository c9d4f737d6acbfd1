"""Tests of fosp_utils.ga_operators: children stay in the box, crossover in its parents' box."""

from __future__ import annotations

import math

import numpy as np

from fosp_utils import ga_operators as ops


def test_children_respect_bounds_and_crossover_box():
    rng = np.random.default_rng(0)
    lo, hi = np.array([0.01, 0.001, 0.01]), np.array([20.0, 2.0, 1.99])
    X = lo + (hi - lo) * rng.random((30, 3))
    X[:5] = lo  # on the bounds: tangent-cone directions must still stay inside
    X[5:10] = hi
    parents = rng.integers(0, 30, size=48)
    kids = ops.crossover_intermediate(X, parents, rng)
    p1, p2 = X[parents[0::2]], X[parents[1::2]]
    assert np.all(kids >= np.minimum(p1, p2)) and np.all(kids <= np.maximum(p1, p2))
    for step in (1.0, 0.25, 1e-3, math.sqrt(np.finfo(float).eps)):
        m = ops.mutate_adaptfeasible(X, np.arange(30), lo, hi, step, rng)
        assert np.all(m >= lo) and np.all(m <= hi)
        assert np.any(m != X)  # some mutation actually happened
    u = ops.mutate_uniform(X, np.arange(30), lo, hi, 0.5, rng)
    assert np.all(u >= lo) and np.all(u <= hi)
