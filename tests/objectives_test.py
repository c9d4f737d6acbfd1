"""The sweep's objective: one simulation per distinct design, the scores evaluate() gives."""

import math

import numpy as np

import fosp_utils.batch
from fosp_utils import Design, evaluate
from fosp_utils.experiment import job_grid
from fosp_utils.moga import GASettings
from fosp_utils.objectives import loop_objective


def test_a_repeated_design_is_simulated_once_and_scored_like_evaluate(monkeypatch):
    job = next(iter(job_grid([1.8], 1, settings=GASettings())))
    calls: list[int] = []
    real = fosp_utils.batch.evaluate_batch

    def counting(designs, **kw):
        calls.append(len(designs))
        return real(designs, **kw)

    monkeypatch.setattr(fosp_utils.batch, "evaluate_batch", counting)
    f = loop_objective(job)
    a, b, unstable = [1.5, 0.08, 1.2], [5.0, 0.3, 0.9], [5.0, 0.5, 1.9]
    F1 = f(np.array([a, b, a, unstable, b]))
    F2 = f(np.array([b, [1.5, 0.08, 1.2 + 1e-15], a]))
    assert calls == [3, 1]  # a, b, unstable; then only the perturbed a
    for X, F in (([a, b, a, unstable, b], F1), ([b, [1.5, 0.08, 1.2 + 1e-15], a], F2)):
        for x, (itae, energy) in zip(X, F, strict=True):
            ev = evaluate(Design(*x, job.chi))
            if ev.stable:
                assert (itae, energy) == (ev.itae, ev.energy)
            else:
                assert itae == energy == math.inf
    assert not evaluate(Design(*unstable, job.chi)).stable
