"""Cheap test problems for the sweep machinery (``--objective toy`` or ``zdt1``).

They exercise the GA, the store and the executors in milliseconds, without
the simulator; they are not part of the book's analysis. Registered in
:data:`fosp_utils.experiment.OBJECTIVES`.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from fosp_utils.experiment import Job
from fosp_utils.moga import DesignSpace, ObjectiveFn

__all__ = ["toy", "zdt1"]


def _unit(X: NDArray[np.float64], space: DesignSpace) -> NDArray[np.float64]:
    return (X - space.lo) / (space.hi - space.lo)


def zdt1(job: Job) -> ObjectiveFn:
    """ZDT1 on the box mapped to [0, 1]**n; its front does not depend on chi."""
    space, chi = job.space, job.chi

    def f(X: NDArray[np.float64]) -> NDArray[np.float64]:
        u = _unit(X, space)
        g = 1.0 + 9.0 * chi * u[:, 1:].mean(axis=1)
        return np.column_stack([u[:, 0], g * (1.0 - np.sqrt(u[:, 0] / g))])

    return f


def toy(job: Job) -> ObjectiveFn:
    """Cheap stand-in for the simulator: a chi-dependent trade-off with an unstable region.

    Designs with ``u_lam + chi / 2 > 1.2`` (``u`` the box-normalised design)
    are "unstable" and score ``inf``, like ``lam + chi`` too large in the
    real loop.
    """
    space, chi = job.space, job.chi

    def f(X: NDArray[np.float64]) -> NDArray[np.float64]:
        u = _unit(X, space)
        j1 = 1.0 / (0.05 + u[:, 0]) + chi * (u[:, 2] - 0.5) ** 2 + u[:, 1]
        j2 = (1.0 + u[:, 0]) ** 2 + (u[:, 1] - 0.3 * chi) ** 2
        F = np.column_stack([j1, j2])
        F[u[:, 2] + chi / 2 > 1.2] = np.inf
        return F

    return f
