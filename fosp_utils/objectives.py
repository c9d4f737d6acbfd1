"""The simulator-based objectives of the sweep: a job's designs scored on its loop.

Registered in :data:`fosp_utils.experiment.OBJECTIVES`; a result file names
its objective, so the function here is part of what the result-code hash
covers.

Where the simulations run
-------------------------
By default in the calling thread. An executor that runs a job's GA in a
thread of its own process and the simulations in a pool of worker processes
(:class:`fosp_utils.executors.SharedPoolExecutor`) sets, for that thread, an
executor of populations (:func:`simulations_on`: an executor with a method
``parts(m)``): each population is then split into ``executor.parts(m)``
parts, scored by :func:`score_designs` in the workers. A design's scores depend only on the
design, never on the batch around it (tests/batch_test.py), so the job's
result is the same bit for bit wherever its simulations ran.
"""

from __future__ import annotations

import math
from collections.abc import Iterator, Sequence
from concurrent.futures import Executor
from contextlib import contextmanager
from contextvars import ContextVar

import numpy as np
from numpy.typing import NDArray

from fosp_utils.approx import ApproxSettings
from fosp_utils.experiment import Job
from fosp_utils.models import Plant
from fosp_utils.moga import ObjectiveFn
from fosp_utils.scenario import Scenario

__all__ = ["loop_objective", "score_designs", "simulations_on"]

_POPULATIONS: ContextVar[Executor | None] = ContextVar("fosp_utils_populations", default=None)


@contextmanager
def simulations_on(executor: Executor | None) -> Iterator[None]:
    """Within this block (this thread), objectives score their populations on ``executor``.

    ``None`` scores them here, as outside any such block.
    """
    token = _POPULATIONS.set(executor)
    try:
        yield
    finally:
        _POPULATIONS.reset(token)


def score_designs(
    designs: NDArray[np.float64], plant: Plant, model: Plant | None, method: str,
    scenario: Scenario, approx: ApproxSettings | None, measures: tuple[str, str],
) -> NDArray[np.float64]:
    """The two ``measures`` of each row ``kp, ki, lam, chi`` of ``designs``, shape ``(m, 2)``.

    One :func:`fosp_utils.batch.evaluate_batch` call; an unstable design
    scores ``inf`` in both columns.
    """
    # Imported here so that spawned workers pay for the simulator only when
    # a job uses it.
    from fosp_utils.batch import evaluate_batch

    first, second = measures
    evs = evaluate_batch(designs, plant=plant, model=model, method=method, scenario=scenario,
                         approx_settings=approx)
    return np.array([(getattr(ev, first), getattr(ev, second)) if ev.stable
                     else (math.inf, math.inf) for ev in evs], dtype=float).reshape(-1, 2)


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
    first, second = measures
    args = (job.plant, job.model, job.method, job.scenario, job.approx, (first, second))
    chi = job.chi
    where = _POPULATIONS.get()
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
            try:
                if where is None:
                    # One batched call per population: the engine shares the grid,
                    # plant and model work across designs.
                    F = score_designs(designs, *args)
                else:
                    futures = [where.submit(score_designs, p, *args)
                               for p in np.array_split(designs, where.parts(len(designs)))]
                    F = np.vstack([fut.result() for fut in futures])
            except Exception as e:
                raise RuntimeError(
                    f"evaluate_batch failed for {len(rows)} designs at chi={chi!r}, "
                    f"method={job.method!r}"
                ) from e
            for key, pair in zip(todo, F, strict=True):
                scores[key] = (float(pair[0]), float(pair[1]))
        return np.array([scores[key] for key in keys], dtype=float).reshape(len(keys), 2)

    return f
