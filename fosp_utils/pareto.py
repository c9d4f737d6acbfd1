"""Non-dominated sorting, crowding distance and trimming, as MATLAB ``gamultiobj`` does them.

Shared by the engines of :mod:`fosp_utils.moga` (which re-exports these
names) and by the book's analysis. Objectives are minimised; a row with a
non-finite entry (an unstable design) is set to ``(inf, inf)`` by
:func:`sanitize_objectives`, is dominated by every finite row, and two such
rows do not dominate each other. Only comparisons touch ``inf`` rows, so no
NaN arises.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import ArrayLike, NDArray

__all__ = [
    "sanitize_objectives",
    "nondominated_rank",
    "nondominated_mask",
    "crowding_distance",
    "trim_population",
]

# Geometric ratio of the front shares in MATLAB's trimPopulation.
_GP_RATIO: float = 0.8

def sanitize_objectives(F: ArrayLike, m: int) -> NDArray[np.float64]:
    """Return ``F`` as an ``(m, 2)`` float array with non-finite rows set to ``inf``.

    Raises
    ------
    ValueError
        If the shape is not ``(m, 2)``.
    """
    F = np.array(F, dtype=float)
    if F.shape != (m, 2):
        raise ValueError(f"objective must return an array of shape ({m}, 2), got {F.shape}")
    bad = ~np.isfinite(F).all(axis=1)
    F[bad] = np.inf
    return F


def _dominance_matrix(F: NDArray[np.float64]) -> NDArray[np.bool_]:
    # d[i, j]: i dominates j. Only comparisons, so inf rows are safe:
    # (inf, inf) <= (inf, inf) holds but < does not.
    le = (F[:, None, :] <= F[None, :, :]).all(axis=2)
    lt = (F[:, None, :] < F[None, :, :]).any(axis=2)
    return le & lt


def nondominated_rank(F: ArrayLike) -> NDArray[np.int64]:
    """Non-dominated sorting rank of each row of ``F`` (1 = Pareto front).

    Parameters
    ----------
    F : array_like, shape (m, k)
        Objectives, minimised; ``inf`` allowed, NaN not.

    Returns
    -------
    ndarray of int, shape (m,)
    """
    F = np.asarray(F, dtype=float)
    m = F.shape[0]
    dom = _dominance_matrix(F)
    n_dominators = dom.sum(axis=0)
    rank = np.zeros(m, dtype=np.int64)
    remaining = np.ones(m, dtype=bool)
    r = 0
    while remaining.any():
        r += 1
        current = remaining & (n_dominators == 0)
        rank[current] = r
        remaining &= ~current
        n_dominators = n_dominators - dom[current].sum(axis=0)
    return rank


def nondominated_mask(F: ArrayLike) -> NDArray[np.bool_]:
    """True for rows of ``F`` that no other row dominates (``inf`` allowed, NaN not).

    Two objectives take ``O(m log m)``: sorted by ``(f1, f2)``, a row is
    dominated exactly when a row before its group of identical rows has an
    ``f2`` no larger (every such row has ``f1`` no larger, and differs from
    it). Other shapes compare every pair. A GA job's archive (630 designs in
    the paper's sweep) took 25 ms by pairs.
    """
    F = np.asarray(F, dtype=float)
    if F.ndim != 2 or F.shape[1] != 2 or len(F) < 2:
        return ~_dominance_matrix(F.reshape(len(F), -1)).any(axis=0)
    order = np.lexsort((F[:, 1], F[:, 0]))
    f1, f2 = F[order, 0], F[order, 1]
    new = np.r_[True, (f1[1:] != f1[:-1]) | (f2[1:] != f2[:-1])]  # a group of identical rows
    group = np.cumsum(new) - 1
    starts = np.flatnonzero(new)
    best_before = np.r_[np.inf, np.minimum.accumulate(f2)[starts[1:] - 1]]
    # The first group has no earlier row; after it "<= inf" can dominate.
    dominated = (group > 0) & (best_before[group] <= f2)
    out = np.empty(len(F), dtype=bool)
    out[order] = ~dominated
    return out


def _front_crowding(data: NDArray[np.float64]) -> NDArray[np.float64]:
    # MATLAB distancecrowding: each column scaled by 1 + max|x|, ends get inf,
    # interior points add the gap between their sorted neighbours.
    n = data.shape[0]
    d = np.zeros(n)
    for col in data.T:
        col = col / (1.0 + np.max(np.abs(col)))
        order = np.argsort(col, kind="stable")
        d[order[0]] = np.inf
        d[order[-1]] = np.inf
        if n > 2:
            d[order[1:-1]] += col[order[2:]] - col[order[:-2]]
    return d


def crowding_distance(
    X: NDArray[np.float64], F: NDArray[np.float64], rank: NDArray[np.int64]
) -> NDArray[np.float64]:
    """Crowding distance of every individual within its front (MATLAB ``distancecrowding``).

    Objective space, each objective scaled by ``1 + max|f|`` over the front.
    A front containing non-finite objectives (unstable designs) is measured
    in decision space instead, as MATLAB does, so no ``inf - inf`` occurs.

    Returns
    -------
    ndarray, shape (m,)
        ``inf`` at the ends of each front.
    """
    d = np.zeros(len(rank))
    for r in np.unique(rank):
        idx = np.flatnonzero(rank == r)
        Fr = F[idx]
        data = Fr if np.isfinite(Fr).all() else X[idx]
        d[idx] = _front_crowding(data)
    return d


def trim_population(
    rank: NDArray[np.int64], crowding: NDArray[np.float64], n_keep: int, pareto_fraction: float
) -> NDArray[np.int64]:
    """Indices (ascending) of the ``n_keep`` survivors, MATLAB ``trimPopulation``.

    Front 1 keeps at most ``ceil(pareto_fraction * n_keep)``; front ``i``
    of ``K`` is allowed ``ceil(n_keep 0.8**(i-1) 0.2 / (1 - 0.8**K))`` plus
    what earlier fronts could not use. While fewer than ``n_keep`` are
    allowed, the allowances grow by about 10% from the last front backwards.
    Within a front the largest crowding distances survive (ties: lower
    index). A final cut drops the worst (rank, then smallest distance).
    """
    n = len(rank)
    if n <= n_keep:
        return np.arange(n)
    fronts = np.unique(rank)
    K = len(fronts)
    available = np.array([np.count_nonzero(rank == r) for r in fronts])
    retain = np.zeros(K, dtype=np.int64)
    retain[0] = min(math.ceil(n_keep * pareto_fraction), available[0])
    if K > 1:
        # MATLAB never resets the carry-over once set; kept for fidelity.
        carry = 0
        for i in range(1, K):
            allowed = (
                math.ceil(n_keep * _GP_RATIO**i * (1 - _GP_RATIO) / (1 - _GP_RATIO**K)) + carry
            )
            if allowed <= available[i]:
                retain[i] = allowed
            else:
                retain[i] = available[i]
                carry = allowed - available[i]
    front, increase = K - 1, 0.10
    for _ in range(100 * n + 100):  # terminates long before: each pass adds >= 1
        if retain.sum() > n_keep:
            break
        if retain[front] < available[front]:
            retain[front] = min(available[front], math.ceil(retain[front] * (1 + increase)))
            increase *= 0.95
        if front == 0:
            front, increase = K - 1, 0.10
        else:
            front -= 1
    keep = np.zeros(n, dtype=bool)
    for i, r in enumerate(fronts):
        idx = np.flatnonzero(rank == r)
        order = np.argsort(-crowding[idx], kind="stable")
        keep[idx[order[: retain[i]]]] = True
    kept = np.flatnonzero(keep)
    excess = len(kept) - n_keep
    if excess > 0:
        order = np.lexsort((-crowding[kept], rank[kept]))  # rank asc, distance desc
        kept = np.sort(kept[order[:n_keep]])
    return kept
