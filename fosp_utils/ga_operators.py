"""The selection, crossover and mutation operators of MATLAB ``gamultiobj``.

The engine of :mod:`fosp_utils.moga` (which re-exports these names) calls
them once per generation; each draws only from the
:class:`numpy.random.Generator` it is given, so a run is reproducible from its
seed. Decision variables are rows of ``X`` inside the box ``[lo, hi]``.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray

__all__ = [
    "MUTATIONS",
    "tournament",
    "crossover_intermediate",
    "mutate_adaptfeasible",
    "mutate_uniform",
]

# gamultiobj's ConstraintTolerance default: a gene this close to a bound
# counts as "on the bound" when mutationadaptfeasible builds its directions.
_ACTIVE_TOL: float = 1e-3


def tournament(
    rank: NDArray[np.int64], crowding: NDArray[np.float64], n: int, rng: np.random.Generator,
    size: int = 2,
) -> NDArray[np.int64]:
    """``n`` winners of tournaments of ``size`` random players (with replacement).

    The lower rank wins; at equal rank the larger crowding distance; ties
    keep the earlier player (MATLAB ``selectiontournament``).
    """
    players = rng.integers(0, len(rank), size=(n, size))
    winner = players[:, 0].copy()
    for j in range(1, size):
        p = players[:, j]
        better = (rank[p] < rank[winner]) | (
            (rank[p] == rank[winner]) & (crowding[p] > crowding[winner])
        )
        winner = np.where(better, p, winner)
    return winner


def crossover_intermediate(
    X: NDArray[np.float64], parents: NDArray[np.int64], rng: np.random.Generator
) -> NDArray[np.float64]:
    """``crossoverintermediate`` with ratio 1: ``p1 + u (p2 - p1)``, ``u ~ U(0,1)`` per gene.

    ``parents`` holds consecutive pairs; one child per pair, inside the box
    with the two parents at opposite corners.
    """
    p1 = X[parents[0::2]]
    p2 = X[parents[1::2]]
    u = rng.random(p1.shape)
    return p1 + u * (p2 - p1)


def _matlab_round(x: NDArray[np.float64]) -> NDArray[np.float64]:
    # MATLAB rounds halves away from zero; numpy rounds them to even.
    return np.sign(x) * np.floor(np.abs(x) + 0.5)


def mutate_adaptfeasible(
    X: NDArray[np.float64],
    parents: NDArray[np.int64],
    lo: NDArray[np.float64],
    hi: NDArray[np.float64],
    step_size: float,
    rng: np.random.Generator,
) -> NDArray[np.float64]:
    """MATLAB ``mutationadaptfeasible`` for a box, without variable scaling.

    For each parent ``x`` a random MADS positive basis is drawn: a lower
    triangular matrix with diagonal ``+-1/sqrt(step_size)`` and integer
    entries in ``[0, 1/sqrt(step_size)]`` below it, rows and columns permuted;
    coordinate directions of bounds that ``x`` touches (within 1e-3) are
    added. The trial points ``x + step_size * d`` over these directions with
    both signs are tried in random order and the first one inside the box is
    the child; if none is, the child is a copy of ``x``.

    As in MATLAB the step is in absolute units (bound constraints alone do
    not trigger its log scaling), and the sign sequence is fixed (``+`` for
    the first half of the trials) while the direction order is random.
    Unlike MATLAB, which accepts trial points up to ConstraintTolerance
    outside the box, children here lie inside the box exactly.
    """
    n_var = X.shape[1]
    eye = np.eye(n_var)
    poll = 1.0 / math.sqrt(step_size)
    kids = np.empty((len(parents), n_var))
    for c, p in enumerate(parents):
        x = X[p]
        active = (np.abs(x - lo) <= _ACTIVE_TOL) | (np.abs(x - hi) <= _ACTIVE_TOL)
        tangent = eye[:, active]
        lower = np.tril(_matlab_round((poll + 1.0) * rng.random((n_var, n_var)) - 0.5), -1)
        diag = poll * np.sign(rng.random(n_var) - 0.5)
        diag[diag == 0] = poll  # probability zero; keeps the basis non-singular
        basis = lower + np.diag(diag)
        order = rng.permutation(n_var)
        basis = basis[np.ix_(order, order)]
        dirs = np.hstack([basis, tangent])
        nb, nt = basis.shape[1], tangent.shape[1]
        index = np.concatenate([np.arange(nb), np.arange(nb), nb + np.arange(nt),
                                nb + np.arange(nt)])
        sign = np.concatenate([np.ones(nb), -np.ones(nb), np.ones(nt), -np.ones(nt)])
        perm = rng.permutation(len(index))
        kids[c] = x
        for k in range(len(index)):
            trial = x + step_size * sign[k] * dirs[:, index[perm[k]]]
            if np.all(trial >= lo) and np.all(trial <= hi):
                kids[c] = trial
                break
    return kids


def mutate_uniform(
    X: NDArray[np.float64],
    parents: NDArray[np.int64],
    lo: NDArray[np.float64],
    hi: NDArray[np.float64],
    rate: float,
    rng: np.random.Generator,
) -> NDArray[np.float64]:
    """MATLAB ``mutationuniform``: each gene redrawn in its bounds with probability ``rate``."""
    kids = X[parents].copy()
    for c in range(len(kids)):
        hit = rng.random(X.shape[1]) < rate
        kids[c, hit] = lo[hit] + (hi[hit] - lo[hit]) * rng.random(int(hit.sum()))
    return kids


#: gamultiobj mutation operators by name.
MUTATIONS: dict[str, str] = {
    "adaptfeasible": "mutationadaptfeasible: adaptive MADS-like step, stays feasible",
    "uniform": "mutationuniform: per-gene redraw in the bounds with probability mutation_rate",
}


def _spread(
    crowding: NDArray[np.float64], rank: NDArray[np.int64], F: NDArray[np.float64],
    F_old: NDArray[np.float64],
) -> float:
    """MATLAB ``distanceAndSpread``: spread of front 1, drives the mutation step size."""
    d = crowding[rank == 1]
    d = d[np.isfinite(d)]
    if d.size:
        mean_d = float(d.mean())
        sd_d = float(np.linalg.norm(d - mean_d) / math.sqrt(d.size))
    else:
        mean_d = sd_d = 0.0
    ext_new = F[np.argmin(F, axis=0)]
    ext_old = F_old[np.argmin(F_old, axis=0)]
    # MATLAB lets inf - inf become NaN and then zeroes the sum; we skip the
    # subtraction instead.
    if np.isfinite(ext_new).all() and np.isfinite(ext_old).all():
        ext = float(np.linalg.norm(ext_old - ext_new, axis=1).sum())
    else:
        ext = 0.0
    if ext > 0 or sd_d > 0:
        return (ext + sd_d) / (ext + F.shape[1] * mean_d)
    return ext
