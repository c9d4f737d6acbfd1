"""evaluate_batch against evaluate, design by design (the reference is the one-design path)."""

import numpy as np
import pytest

from fosp_utils import Design, Plant, evaluate, evaluate_batch, simulate
from fosp_utils.exact import ExactSettings, exact_batch
from fosp_utils.metrics import step_metrics
from fosp_utils.scenario import PAPER_SCENARIO

CHI = np.round(np.arange(0.2, 1.81, 0.2), 1)


def ga_box(n, seed):
    rng = np.random.default_rng(seed)
    return np.column_stack([rng.uniform(0.01, 20, n), rng.uniform(0.001, 2, n),
                            rng.uniform(0.01, 1.99, n), rng.choice(CHI, n)])


def same(a, b):
    return (a.stable == b.stable and a.itae == b.itae and a.energy == b.energy
            and a.deviation_energy == b.deviation_energy and a.metrics == b.metrics
            and (a.error == b.error or not a.stable))


@pytest.mark.parametrize("plant, model", [(Plant(), None), (Plant(1.2, 22.0, 4.4), Plant())])
def test_batch_equals_evaluate_on_the_ga_box(plant, model):
    X = ga_box(60, seed=11 if model is None else 12)
    batch = evaluate_batch(X, plant, model)
    assert len(batch) == len(X)
    n_unstable = 0
    for x, b in zip(X, batch, strict=True):
        ref = evaluate(*x, plant=plant, model=model)
        assert same(b, ref), x
        if b.stable:
            assert b.itae == pytest.approx(ref.itae, rel=1e-12)
        else:
            n_unstable += 1
            assert b.itae == b.energy == b.deviation_energy == np.inf
    assert n_unstable < len(X)


def test_result_does_not_depend_on_chunk_or_input_form():
    X = ga_box(12, seed=3)
    a = evaluate_batch(X, chunk=1)
    b = evaluate_batch([Design(*x) for x in X], chunk=5)
    c = evaluate_batch(X.tolist(), chunk=64)
    assert all(same(p, q) and same(q, r) for p, q, r in zip(a, b, c, strict=True))


def test_exact_signals_equal_simulate():
    X = ga_box(10, seed=5)
    ds = [Design(*x) for x in X]
    ds = [d for d in ds if simulate(d.kp, d.ki, d.lam, d.chi).stable]
    res = exact_batch(ds, Plant(), Plant(), PAPER_SCENARIO, ExactSettings(), chunk=3)
    for d, r in zip(ds, res, strict=True):
        s = simulate(d.kp, d.ki, d.lam, d.chi)
        assert np.array_equal(r.y, s.y) and np.array_equal(r.u, s.u)


def test_exact_without_signals_keeps_their_step_metrics():
    ds = [Design(*x) for x in ga_box(10, seed=6)]
    ds = [d for d in ds if simulate(d.kp, d.ki, d.lam, d.chi).stable]
    args = (ds, Plant(), Plant(), PAPER_SCENARIO, ExactSettings())
    full, lean = exact_batch(*args, chunk=3), exact_batch(*args, chunk=4, signals=False)
    t = PAPER_SCENARIO.time()
    for a, b in zip(full, lean, strict=True):
        assert b.y is None and b.u is None
        assert b.metrics == step_metrics(t, a.y, PAPER_SCENARIO)
        assert a[2:6] == b[2:6]


def test_unstable_designs_score_inf_in_place():
    out = evaluate_batch([(5.0, 0.5, 1.9, 1.9), (0.5, 0.02, 1.0, 0.8)])
    assert not out[0].stable and out[0].itae == np.inf and out[0].energy == np.inf
    assert out[1].stable and np.isfinite(out[1].itae)


@pytest.mark.parametrize(
    "designs, match",
    [([(1.0, 0.1, 1.0, 1.0), (0.0, 0.1, 1.0, 1.0)], r"^designs\[1\]: kp must"),
     ([(1.0, 0.1, 1.0, 1.0)] * 3 + [(1.0, 0.1, 2.5, 1.0)], r"^designs\[3\]: lam must"),
     ([(1.0, 0.1, 1.0, 4.5)], r"^designs\[0\]: chi must"),
     ([(1.0, np.nan, 1.0, 1.0)], r"^designs\[0\]: ki must"),
     (np.ones((3, 3)), r"^designs must be an \(m, 4\) array"),
     ([("a", 1, 1, 1)], r"^designs must be")],
)
def test_bad_input_names_index_and_parameter(designs, match):
    with pytest.raises(ValueError, match=match):
        evaluate_batch(designs)


@pytest.mark.parametrize(
    "kwargs, name",
    [({"plant": "G"}, "plant"), ({"model": 1}, "model"), ({"method": "x"}, "method"),
     ({"scenario": None}, "scenario"), ({"settings": "x"}, "settings"), ({"chunk": 0}, "chunk")],
)
def test_bad_options_name_the_parameter(kwargs, name):
    with pytest.raises(ValueError, match=rf"^{name} must"):
        evaluate_batch([(1.0, 0.1, 1.0, 1.0)], **kwargs)


def test_approx_method_is_evaluate_per_design():
    x = (1.5, 0.08, 1.2, 0.8)
    [b] = evaluate_batch([x], method="approx")
    ref = evaluate(*x, method="approx")
    assert b.itae == ref.itae and b.energy == ref.energy
