"""Performance indices of a simulated response.

Definitions (``e = r - y``, times in seconds; the scenario is in
:mod:`fosp_utils.scenario`):

``itae``
    ``J1 = integral_0^t_end |e(t)| t dt`` (paper, Eq. 10), in s^2 times
    output units.
``energy``
    ``J2 = integral_0^t_end u(t)^2 dt`` (paper, Eq. 11), ``u`` the controller
    output, in s times input units squared.
``iae``
    ``integral |e| dt`` over a part of the run.
``overshoot``
    Tracking part ``[t_r, t_d]`` (``y`` is continuous at ``t_d``, where the
    load enters at the plant input, so that sample belongs to both parts):
    ``100 (max y - r) / |r|`` percent, or 0 if ``y`` never exceeds ``r``.
``settling_time``
    Tracking part: time after ``t_r`` after which ``|e|`` stays within
    ``band`` times ``|r|`` until ``t_d``; ``inf`` if it never settles there.
``peak_deviation``
    Disturbance part ``[t_d, t_end]``: ``max |e|``.
``recovery_time``
    Disturbance part: time after ``t_d`` after which ``|e|`` stays within
    ``band`` times ``|r|`` until ``t_end``; ``inf`` if it never does.

The functions here integrate sampled signals by the trapezoidal rule; the
settling and recovery times follow ``control.step_info``'s rule (the first
grid time after the last sample outside the band). The
exact simulator refines the integrals of ITAE and energy near the set-point
step, where ``u`` can have a layer far thinner than any grid
(:func:`fosp_utils.simulate.evaluate`).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import NamedTuple

import numpy as np
from numpy.typing import NDArray

from fosp_utils.scenario import Scenario

__all__ = ["StepMetrics", "trapezoid", "itae", "energy", "step_metrics", "step_metrics_batch"]


def trapezoid(f: NDArray[np.float64], dx: float) -> float:
    """Trapezoidal integral of samples ``f`` with spacing ``dx``."""
    if f.size < 2:
        return 0.0
    return float(dx * (f.sum() - 0.5 * (f[0] + f[-1])))


def itae(t: NDArray[np.float64], y: NDArray[np.float64], scenario: Scenario) -> float:
    """ITAE ``integral |r - y| t dt`` on a uniform grid ``t`` (trapezoidal).

    The set point is taken right-continuous, so the step itself contributes
    the exact jump only to first order in the grid spacing; the exact
    simulator uses a refined rule instead.
    """
    e = np.abs(scenario.reference(t) - y) * t
    return trapezoid(e, float(t[1] - t[0]))


def energy(t: NDArray[np.float64], u: NDArray[np.float64]) -> float:
    """Control energy ``integral u^2 dt`` on a uniform grid ``t`` (trapezoidal)."""
    return trapezoid(u * u, float(t[1] - t[0]))


@dataclass(frozen=True)
class StepMetrics:
    """Tracking and disturbance-rejection indices; see the module docstring."""

    iae_tracking: float
    overshoot: float
    settling_time: float
    iae_disturbance: float
    peak_deviation: float
    recovery_time: float


class _Parts(NamedTuple):
    """What :func:`step_metrics` needs of the grid and scenario, shared by a batch."""

    t: NDArray[np.float64]
    dt: float
    ref: NDArray[np.float64]
    tol: float
    tr: slice | NDArray[np.intp]
    td: slice | NDArray[np.intp]


def _interval(mask: NDArray[np.bool_]) -> slice | NDArray[np.intp]:
    """The ``True`` samples of ``mask``: a slice when they form one run (increasing ``t``).

    A slice gives a view where the mask gives a copy: the same values.
    """
    idx = np.flatnonzero(mask)
    if idx.size == 0:
        return slice(0, 0)
    if idx[-1] - idx[0] + 1 == idx.size:
        return slice(int(idx[0]), int(idx[-1]) + 1)
    return idx


def _parts(t: NDArray[np.float64], scenario: Scenario, band: float) -> _Parts:
    if not 0 < band < 1:
        raise ValueError(f"band must lie in (0, 1), got {band!r}")
    tol = band * abs(scenario.r) if scenario.r != 0 else band * abs(scenario.d)
    return _Parts(t, float(t[1] - t[0]), scenario.reference(t), tol,
                  _interval((t >= scenario.t_r) & (t <= scenario.t_d)),
                  _interval(t >= scenario.t_d))


def _settle_rows(
    t: NDArray[np.float64], err: NDArray[np.float64], tol: float, t0: float
) -> list[float]:
    """Settling time of every row of ``err``: ``t`` after the last sample outside ``tol``.

    0 if no sample is outside, ``inf`` if the last one is.
    """
    m, k = err.shape
    if k == 0:
        return [0.0] * m
    outside = np.abs(err) > tol
    seen = outside.any(axis=-1)
    last = k - 1 - np.argmax(outside[:, ::-1], axis=-1)
    return [0.0 if not s else float("inf") if j == k - 1 else float(t[j + 1] - t0)
            for s, j in zip(seen.tolist(), last.tolist(), strict=True)]


def _trapezoid_rows(f: NDArray[np.float64], dx: float) -> NDArray[np.float64]:
    """:func:`trapezoid` of every row of ``f``: each sum runs along its own row."""
    if f.shape[-1] < 2:
        return np.zeros(f.shape[0])
    return dx * (f.sum(axis=-1) - 0.5 * (f[:, 0] + f[:, -1]))


def step_metrics(
    t: NDArray[np.float64],
    y: NDArray[np.float64],
    scenario: Scenario,
    band: float = 0.02,
) -> StepMetrics:
    """Tracking and disturbance indices of a response on the scenario grid.

    Parameters
    ----------
    t, y : ndarray
        Uniform time grid in seconds and the output on it.
    scenario : Scenario
    band : float
        Settling band as a fraction of ``|r|`` (default 2 %).
    """
    return step_metrics_batch(t, np.asarray(y, dtype=float)[None, :], scenario, band)[0]


def step_metrics_batch(
    t: NDArray[np.float64],
    ys: NDArray[np.float64],
    scenario: Scenario,
    band: float = 0.02,
) -> list[StepMetrics]:
    """:func:`step_metrics` of every row of ``ys``, each equal to it bit for bit.

    The grid's set point and parts are computed once and every operation runs
    on all rows at once; every sum runs along one row (numpy's pairwise sum of
    that row, as for a single response) and maxima and threshold tests are
    exact, so each row's indices do not depend on the other rows.

    Parameters
    ----------
    t : ndarray
        Uniform time grid in seconds.
    ys : ndarray, shape (m, len(t))
        The outputs on it, one per row.
    scenario : Scenario
    band : float
        Settling band as a fraction of ``|r|`` (default 2 %).
    """
    p = _parts(t, scenario, band)
    ys = np.asarray(ys, dtype=float)
    if ys.ndim != 2 or ys.shape[1] != np.shape(t)[0]:
        raise ValueError(f"ys must have shape (m, {np.shape(t)[0]}), got {ys.shape}")
    m = ys.shape[0]
    e = p.ref - ys
    e_tr, e_td = e[:, p.tr], e[:, p.td]
    overshoot = [0.0] * m
    if scenario.r != 0 and e_tr.shape[1]:
        top = np.max(-np.sign(scenario.r) * e_tr, axis=-1)
        overshoot = [max(0.0, v / abs(scenario.r) * 100.0) for v in top.tolist()]
    a_td = np.abs(e_td)
    peak = np.max(a_td, axis=-1).tolist() if e_td.shape[1] else [0.0] * m
    return [
        StepMetrics(*v) for v in zip(
            _trapezoid_rows(np.abs(e_tr), p.dt).tolist(), overshoot,
            _settle_rows(p.t[p.tr], e_tr, p.tol, scenario.t_r),
            _trapezoid_rows(a_td, p.dt).tolist(), peak,
            _settle_rows(p.t[p.td], e_td, p.tol, scenario.t_d), strict=True)
    ]
