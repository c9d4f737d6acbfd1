"""Picking one design from a set of evaluated designs: the best one under an energy budget.

Comparing structures or predictor orders is only fair at comparable control
effort. The book therefore reads fronts *at matched energy*: for a budget
``E`` on the control energy ``J2`` (s times input units squared), the design
of smallest ITAE ``J1`` (s^2) among those with ``J2 <= E``. Unstable designs
(``inf`` objectives) and rows with NaN are never picked. Ties in ITAE go to
the first row, so a pick is reproducible from a stored table.
"""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np
from numpy.typing import ArrayLike, NDArray

__all__ = ["best_under_budget", "best_itae_under_budget", "design_under_budget"]


def _objectives(itae: ArrayLike, energy: ArrayLike) -> tuple[NDArray, NDArray]:
    j1 = np.asarray(itae, dtype=float)
    j2 = np.asarray(energy, dtype=float)
    if j1.ndim != 1 or j1.shape != j2.shape:
        raise ValueError(f"itae and energy must be 1-D of equal length, got shapes "
                         f"{j1.shape} and {j2.shape}")
    return j1, j2


def _budget(budget: float) -> float:
    b = float(budget)
    if np.isnan(b):
        raise ValueError("budget must be a number (energy, s times input units squared), got nan")
    return b


def best_under_budget(itae: ArrayLike, energy: ArrayLike, budget: float) -> int | None:
    """Row index of the smallest ITAE among the rows with energy at most ``budget``.

    Parameters
    ----------
    itae, energy : array_like
        The two objectives of each design, 1-D and of equal length.
    budget : float
        Largest admitted control energy; ``inf`` admits every finite row.

    Returns
    -------
    int or None
        The first such row of smallest ITAE, or None if no finite row
        satisfies the budget.

    Examples
    --------
    >>> best_under_budget([3.0, 1.0, 2.0], [10.0, 30.0, 20.0], 25.0)
    2
    >>> best_under_budget([3.0], [10.0], 5.0) is None
    True
    """
    j1, j2 = _objectives(itae, energy)
    b = _budget(budget)
    ok = np.isfinite(j1) & np.isfinite(j2) & (j2 <= b)
    if not ok.any():
        return None
    rows = np.flatnonzero(ok)
    return int(rows[np.argmin(j1[ok])])


def best_itae_under_budget(itae: ArrayLike, energy: ArrayLike, budget: float) -> float | None:
    """The smallest ITAE reached with energy at most ``budget``, or None if none is.

    See :func:`best_under_budget`.
    """
    i = best_under_budget(itae, energy, budget)
    return None if i is None else float(np.asarray(itae, dtype=float)[i])


def design_under_budget(
    table: Mapping[str, ArrayLike], budget: float, *, chi: float | None = None
) -> tuple[float, float, float, float]:
    """The design ``(kp, ki, lam, chi)`` of smallest ITAE with energy at most ``budget``.

    Parameters
    ----------
    table : mapping
        Columns ``kp``, ``ki``, ``lam``, ``chi``, ``itae`` and ``energy``, e.g.
        :meth:`fosp_utils.results.Sweep.table`.
    budget : float
        Largest admitted control energy.
    chi : float, optional
        Only rows of this predictor order (matched to within 1e-12).

    Returns
    -------
    tuple of 4 floats
        ``(kp, ki, lam, chi)``, ready for :func:`fosp_utils.evaluate`.

    Raises
    ------
    ValueError
        If a column is missing, or no row (of that chi) meets the budget.
    """
    missing = [k for k in ("kp", "ki", "lam", "chi", "itae", "energy") if k not in table]
    if missing:
        raise ValueError(f"table lacks the column(s) {missing}")
    chis = np.asarray(table["chi"], dtype=float)
    rows = np.arange(len(chis)) if chi is None else np.flatnonzero(np.abs(chis - chi) <= 1e-12)
    if rows.size == 0:
        raise ValueError(f"table has no row with chi={chi!r}")
    i = best_under_budget(np.asarray(table["itae"], float)[rows],
                          np.asarray(table["energy"], float)[rows], budget)
    if i is None:
        where = "" if chi is None else f" with chi={chi!r}"
        raise ValueError(f"no stable design{where} has energy <= budget={budget!r}")
    r = rows[i]
    return tuple(float(np.asarray(table[k])[r]) for k in ("kp", "ki", "lam", "chi"))  # type: ignore[return-value]
