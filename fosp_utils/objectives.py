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

    # The objective is a pure function of the design, and a GA proposes the
    # same design more than once (a crossover of two copies of one parent, a
    # mutation clipped back to a bound): about 4 % of the paper sweep's
    # evaluations. Each distinct design is simulated once per job; the bytes
    # of its floats are the key, so only identical designs share a score.
    scores: dict[bytes, tuple[float, float]] = {}

    def f(X: NDArray[np.float64]) -> NDArray[np.float64]:
        X = np.asarray(X, dtype=float)
        keys = [row.tobytes() for row in np.ascontiguousarray(X[:, :3])]
        todo: dict[bytes, int] = {}
        for i, key in enumerate(keys):
            if key not in scores:
                todo.setdefault(key, i)
        if todo:
            rows = np.fromiter(todo.values(), dtype=np.intp, count=len(todo))
            designs = np.column_stack([X[rows, :3], np.full(len(rows), chi)])
            # One batched call per population: the engine shares the grid, plant
            # and model work across designs and gives each design the floats
            # evaluate() would, whatever the batch around it (tests/batch_test.py).
            try:
                evs = evaluate_batch(designs, plant=plant, model=model, method=method,
                                     scenario=scenario, approx_settings=approx)
            except Exception as e:
                raise RuntimeError(
                    f"evaluate_batch failed for {len(rows)} designs at chi={chi!r}, "
                    f"method={method!r}"
                ) from e
            for key, ev in zip(todo, evs, strict=True):
                scores[key] = ((getattr(ev, first), getattr(ev, second)) if ev.stable
                               else (math.inf, math.inf))
        return np.array([scores[key] for key in keys], dtype=float).reshape(len(keys), 2)

    return f
