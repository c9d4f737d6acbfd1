"""The simulator-based objectives of the sweep: a job's designs scored on its loop.

Registered in :data:`fosp_utils.experiment.OBJECTIVES`; a result file names
its objective, so the function here is part of what the result-code hash
covers.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np
from numpy.typing import NDArray

from fosp_utils.experiment import Job
from fosp_utils.moga import ObjectiveFn

__all__ = ["loop_objective"]


def loop_objective(job: Job, *, measures: Sequence[str] = ("itae", "energy")) -> ObjectiveFn:
    """``f(X)``: two quantities of :func:`fosp_utils.simulate.evaluate` for each design,
    computed for the whole population by :func:`fosp_utils.batch.evaluate_batch`.

    Parameters
    ----------
    job : Job
        Gives chi, plant, model, scenario, method and approximation
        settings; the columns of ``X``
        are ``kp, ki, lam``.
    measures : pair of str
        Attributes of :class:`fosp_utils.simulate.Evaluation` returned as
        the two objectives, e.g. ``("itae", "energy")`` (the paper's ITAE in
        s^2 and control energy in s).

    Returns
    -------
    callable
        ``f(X) -> F`` of shape ``(m, 2)``; an unstable design scores ``inf``
        in both columns.
    """
    # Imported here so that spawned workers pay for the simulator only when
    # a job uses it.
    from fosp_utils.batch import evaluate_batch

    first, second = measures
    plant, model, chi, method, scenario = job.plant, job.model, job.chi, job.method, job.scenario
    approx = job.approx

    def f(X: NDArray[np.float64]) -> NDArray[np.float64]:
        # One batched call per population: the engine shares the grid, plant and
        # model work across designs and gives each design the floats evaluate()
        # would (tests/batch_test.py).
        X = np.asarray(X, dtype=float)
        designs = np.column_stack([X[:, :3], np.full(len(X), chi)])
        try:
            evs = evaluate_batch(designs, plant=plant, model=model, method=method,
                                 scenario=scenario, approx_settings=approx)
        except Exception as e:
            raise RuntimeError(
                f"evaluate_batch failed for {len(X)} designs at chi={chi!r}, method={method!r}"
            ) from e
        out = np.empty((len(X), 2))
        for i, ev in enumerate(evs):
            out[i] = ((getattr(ev, first), getattr(ev, second)) if ev.stable
                      else (math.inf, math.inf))
        return out

    return f
